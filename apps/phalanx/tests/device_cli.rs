//! `phalanx device probe` and `device record` as other programs meet them:
//! against `phalanx device sim --pty` in each state a lab finds a unit in — one
//! self-testing for 6 s after power-on, one left streaming by another program,
//! one left in ASCII (streaming, echo on), one started from a saved
//! configuration in centimetres at 120 Hz — and one that refuses a setting.
//! Each ends with the settings read back and recorded, or one line naming the
//! setting.
#![allow(clippy::unwrap_used, clippy::missing_panics_doc)]

use phalanx_core::capture::{FilterSetting, HemisphereSetting};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const PHALANX: &str = env!("CARGO_BIN_EXE_phalanx");

/// A `phalanx device sim --pty` process and the device path it printed.
struct Sim {
    child: Child,
    path: String,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn sim(args: &[&str]) -> Sim {
    let mut child = Command::new(PHALANX)
        .args(["device", "sim", "--pty", "--subject", "A"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let path = line.trim().to_owned();
    assert!(path.starts_with("/dev/"), "{path:?}");
    Sim { child, path }
}

fn phalanx(args: &[&str]) -> Output {
    Command::new(PHALANX).args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn probe(sim: &Sim) -> (String, String) {
    let out = phalanx(&["device", "probe", &sim.path]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "probe failed:\n{stderr}");
    assert!(stdout.contains("Polhemus LIBERTY"), "{stdout}");
    assert!(stdout.contains("\nstations: 1,2,3,4,5\n"), "{stdout}");
    (stdout, stderr)
}

/// A session folder with its `session.json`, for `record` to update.
fn session_folder(dir: &Path) {
    let meta = phalanx_core::capture::SessionMeta {
        subject: "A".into(),
        hand: phalanx_core::sample::Hand::Right,
        finger: "index".into(),
        rate_hz: 240.0,
        stations: phalanx_core::sample::StationMap::standard(),
        created: "2026-12-13T10:00:00Z".into(),
        device: "a Liberty".into(),
        device_settings: None,
    };
    phalanx_session::write_session_meta(&dir.join("session.json"), &meta).unwrap();
}

fn record(sim: &Sim, dir: &Path, extra: &[&str]) -> (Output, String) {
    let out = dir.join("grasp.csv");
    let mut args = vec!["device", "record", &sim.path, "--seconds", "0.5", "-o"];
    let out_text = out.to_string_lossy().into_owned();
    args.push(&out_text);
    args.extend_from_slice(extra);
    let o = phalanx(&args);
    let stderr = text(&o.stderr);
    (o, stderr)
}

fn recorded_settings(dir: &Path) -> phalanx_core::capture::DeviceSettings {
    *phalanx_session::read_session_meta(&dir.join("session.json"))
        .unwrap()
        .device_settings
        .expect("device_settings recorded")
}

fn check_recording(dir: &Path, rate_hz: f64) {
    let (frames, warnings) = phalanx_session::read_recording(&dir.join("grasp.csv"), None).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert!(
        frames.len() as f64 >= 0.5 * rate_hz - 2.0,
        "{} frames",
        frames.len()
    );
    assert!(frames.iter().all(|f| f.samples.len() == 5));
    let dt = frames[1].t_s - frames[0].t_s;
    // The CSV's 6 decimals of t_s.
    assert!((dt - 1.0 / rate_hz).abs() < 1e-6, "frame step {dt} s");
}

#[test]
fn a_unit_self_testing_for_6_s_is_probed_once_it_is_ready() {
    let unit = sim(&["--boot-s", "6"]);
    let t0 = Instant::now();
    let (stdout, stderr) = probe(&unit);
    let waited = t0.elapsed();
    // The probe waited through the self-test with a countdown, and no longer.
    assert!(waited > Duration::from_secs(5), "{waited:?}");
    assert!(waited < Duration::from_secs(12), "{waited:?}");
    assert!(
        stderr.contains("waiting for the unit (self-test after power-on)"),
        "{stderr}"
    );
    assert!(stderr.contains("LIBERTY Ready!"), "{stderr}");
    // The factory configuration, as the unit was found.
    for line in [
        "format: ascii",
        "units: in",
        "rate_hz: 240",
        "output_list 1: 2,4,1",
        "hemisphere 1: 1,0,0",
        "position_filter: 0.2,0.2,0.8,0.95",
        "usb_buffering: on",
    ] {
        assert!(stdout.contains(line), "{line:?} in\n{stdout}");
    }
    assert!(
        stdout.contains("device_settings: {\"link\":\"pty\""),
        "{stdout}"
    );
}

#[test]
fn a_unit_self_testing_for_6_s_is_recorded_once_it_is_ready() {
    let unit = sim(&["--boot-s", "6", "--fast"]);
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("s left"), "a countdown: {stderr}");
    check_recording(dir.path(), 240.0);
    let s = recorded_settings(dir.path());
    assert_eq!(s.link, "pty");
    assert_eq!(s.units.as_deref(), Some("cm"));
    assert_eq!(s.rate_hz, Some(240.0));
    assert_eq!(s.output_list, Some(vec![9, 8, 2, 4, 11]));
    assert_eq!(
        s.hemisphere,
        Some(HemisphereSetting::Zenith([1.0, 0.0, 0.0]))
    );
    assert_eq!(
        s.position_filter,
        Some(FilterSetting::On([0.2, 0.2, 0.8, 0.95]))
    );
    assert_eq!(
        s.attitude_filter,
        Some(FilterSetting::On([0.2, 0.2, 0.8, 0.95]))
    );
    assert_eq!(s.usb_buffering, Some(true));
    assert!(s.whoami.unwrap().contains("Polhemus LIBERTY"));
    // The distortion column holds the unit's level for every row.
    let csv = std::fs::read_to_string(dir.path().join("grasp.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().ends_with(",flags,distortion"));
    assert!(lines.all(|l| l.ends_with(",0")), "{csv}");
}

#[test]
fn a_unit_left_streaming_binary_is_stopped_probed_and_recorded() {
    let unit = sim(&["--left-streaming", "--left-format", "binary"]);
    // Let it stream a while into the pseudo-terminal nobody reads.
    std::thread::sleep(Duration::from_millis(300));
    let (stdout, stderr) = probe(&unit);
    assert!(stdout.contains("format: binary"), "{stdout}");
    assert!(stderr.contains("stopped output left running"), "{stderr}");
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(o.status.success(), "{stderr}");
    check_recording(dir.path(), 240.0);
    assert_eq!(recorded_settings(dir.path()).units.as_deref(), Some("cm"));
}

#[test]
fn a_unit_left_streaming_ascii_with_echo_on_is_brought_to_binary() {
    let unit = sim(&["--left-streaming", "--left-format", "ascii", "--left-echo"]);
    std::thread::sleep(Duration::from_millis(300));
    let (stdout, _) = probe(&unit);
    assert!(stdout.contains("format: ascii"), "{stdout}");
    assert!(stdout.contains("echo: on"), "{stdout}");
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let (o, stderr) = record(&unit, dir.path(), &["--distortion", "off"]);
    assert!(o.status.success(), "{stderr}");
    check_recording(dir.path(), 240.0);
    assert_eq!(
        recorded_settings(dir.path()).output_list,
        Some(vec![9, 8, 2, 4])
    );
}

#[test]
fn a_unit_started_from_a_saved_configuration_in_cm_at_120_hz() {
    let unit = sim(&["--saved-units", "cm", "--saved-rate", "120", "--fast"]);
    let (stdout, _) = probe(&unit);
    assert!(stdout.contains("units: cm"), "{stdout}");
    assert!(stdout.contains("rate_hz: 120"), "{stdout}");
    // The lab's choice wins over the saved configuration, and is what is recorded.
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(o.status.success(), "{stderr}");
    check_recording(dir.path(), 240.0);
    assert_eq!(recorded_settings(dir.path()).rate_hz, Some(240.0));
    let (o, stderr) = record(
        &unit,
        dir.path(),
        &[
            "--rate",
            "120",
            "--hemisphere",
            "tracking",
            "--filters",
            "off",
            "--usb-buffering",
            "off",
        ],
    );
    assert!(o.status.success(), "{stderr}");
    check_recording(dir.path(), 120.0);
    let s = recorded_settings(dir.path());
    assert_eq!(s.rate_hz, Some(120.0));
    assert_eq!(s.hemisphere, Some(HemisphereSetting::Tracking));
    assert_eq!(s.position_filter, Some(FilterSetting::Off));
    assert_eq!(s.attitude_filter, Some(FilterSetting::Off));
    assert_eq!(s.usb_buffering, Some(false));
}

#[test]
fn a_refused_setting_ends_in_one_line_naming_it_and_its_fix() {
    let unit = sim(&["--refuse", "O"]);
    let dir = tempfile::tempdir().unwrap();
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(!o.status.success());
    let last = stderr.lines().last().unwrap();
    assert!(last.starts_with("phalanx: "), "{last}");
    assert!(
        last.contains("output list: the unit refused O*,9,8,2,4,11 with error 1 (Invalid Command)"),
        "{last}"
    );
    assert!(last.contains("--distortion off"), "the fix: {last}");
    assert!(!dir.path().join("grasp.csv").exists());
    // A unit that does not know @B is fine with buffering on (its default).
    let unit = sim(&["--refuse", "@B", "--fast"]);
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("USB buffering: the unit refused @B"),
        "{stderr}"
    );
}

#[test]
fn the_distortion_level_is_recorded() {
    let unit = sim(&["--distortion", "2", "--fast"]);
    let dir = tempfile::tempdir().unwrap();
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("reports distortion level 2"), "{stderr}");
    let csv = std::fs::read_to_string(dir.path().join("grasp.csv")).unwrap();
    assert!(csv.lines().skip(1).all(|l| l.ends_with(",2")), "{csv}");
}

/// A unit that ignores a command arriving while it still executes the one
/// before (the manual gives no time for a command to take effect): 150 ms, far
/// beyond the gap between a reply and the next command, so that every setter
/// sent right after a read-back, and `C` right after `Q0`, is missed at first.
/// The bring-up learns to leave time between commands, confirms `Q0` and `C` by
/// what the unit sends, and the recording is whole.
#[test]
fn a_unit_still_busy_with_the_last_command_is_recorded() {
    let unit = sim(&["--busy-ms", "150", "--fast"]);
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let t0 = Instant::now();
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("ms between commands from now on"),
        "the bring-up slowed down: {stderr}"
    );
    assert!(stderr.contains("clock reset: frame count"), "{stderr}");
    check_recording(dir.path(), 240.0);
    let s = recorded_settings(dir.path());
    assert_eq!(s.units.as_deref(), Some("cm"));
    assert_eq!(s.output_list, Some(vec![9, 8, 2, 4, 11]));
    // Bounded: a dozen settings at about a third of a second each, not the
    // 24 s of a driver that never hears its stream.
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
}

/// A unit that refuses `C` (an error response) ends in one line naming the
/// stream, at once.
#[test]
fn a_unit_that_refuses_to_stream_ends_in_one_line() {
    let unit = sim(&["--refuse", "C"]);
    let dir = tempfile::tempdir().unwrap();
    let (o, stderr) = record(&unit, dir.path(), &[]);
    assert!(!o.status.success());
    let last = stderr.lines().last().unwrap();
    assert!(last.starts_with("phalanx: "), "{last}");
    assert!(
        last.contains(": streaming: the unit refused C with error 1 (Invalid Command)"),
        "{last}"
    );
    assert!(!dir.path().join("grasp.csv").exists());
}
