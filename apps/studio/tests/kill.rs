//! Killing the studio mid-grasp (FORMATS.md, the `.partial` rule: the session
//! folder reopens, with every recording complete up to the kill): the real session pipeline runs without a window
//! (`phalanx-studio --headless`: device, session and recorder threads, an
//! autopilot pressing the buttons), the process is killed with SIGKILL while
//! the grasp records, and the folder is read back, reopened and completed.

// The helpers are test code outside `#[test]` functions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use phalanx_core::sample::Frame;
use phalanx_session::protocol::resume::{Source, reopen};
use phalanx_session::protocol::{Gates, Phase, Step};
use phalanx_session::{Warning, partial_path};
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

/// Grasp frames on disk before the kill: five seconds at 240 Hz.
const KILL_AFTER_FRAMES: usize = 5 * 240;

fn studio(dir: &Path, until: &str) -> (Child, Receiver<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_phalanx-studio"))
        .args([
            "--headless",
            "--speed",
            "10",
            "--subject",
            "B",
            "--seed",
            "7",
        ])
        .args(["--until", until, "--out"])
        .arg(dir)
        .stdout(Stdio::piped())
        .spawn()
        .expect("phalanx-studio starts");
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx)
}

/// The `key=value` fields of a status line.
fn fields(line: &str) -> HashMap<&str, &str> {
    line.split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .collect()
}

fn number(fields: &HashMap<&str, &str>, key: &str) -> usize {
    fields[key].parse().unwrap()
}

fn count(frames: &[Frame]) -> usize {
    frames.len()
}

#[test]
fn sigkill_mid_grasp_leaves_a_folder_that_reopens_at_the_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, lines) = studio(dir.path(), "trials");
    let partial = partial_path(&dir.path().join("grasp.csv"));

    // Wait for the grasp to be recording, with frames on disk.
    let start = Instant::now();
    let last_status = loop {
        let line = lines
            .recv_timeout(Duration::from_secs(30))
            .expect("the studio reports");
        if !line.starts_with("status ") {
            continue;
        }
        let f = fields(&line);
        if f["step"] == "grasp"
            && f["phase"] == "Recording"
            && number(&f, "step_frames") >= KILL_AFTER_FRAMES
            && std::fs::metadata(&partial).is_ok_and(|m| m.len() > 0)
        {
            break line;
        }
        assert!(
            start.elapsed() < Duration::from_mins(1),
            "no grasp recording: {line}"
        );
    };
    // SIGKILL on Unix: no destructor, no flush, no rename runs.
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "killed, not exited: {status:?}");
    // The status lines printed up to the kill: the last is the latest figure
    // from before it.
    let last_status = lines
        .iter()
        .filter(|l| l.starts_with("status "))
        .last()
        .unwrap_or(last_status);
    let last = fields(&last_status);

    // Every step before the grasp is complete, under its final name, and
    // passes the session readers.
    let meta = phalanx_session::read_session_meta(&dir.path().join("session.json")).unwrap();
    assert_eq!(meta.subject, "B");
    let stations = Some(&meta.stations);
    let read = |name: &str| phalanx_session::read_recording(&dir.path().join(name), stations);
    let (pivot, w1) = read("stylus_pivot.csv").unwrap();
    let (reference, w2) = read("reference.csv").unwrap();
    let (landmarks, w3) =
        phalanx_session::read_landmarks(&dir.path().join("landmarks.csv"), stations).unwrap();
    assert!(w1.is_empty() && w2.is_empty() && w3.is_empty());
    assert!(count(&pivot) >= 4 * 240 - 12, "{}", count(&pivot));
    assert_eq!(count(&reference), 480);
    let labels: Vec<&str> = landmarks.iter().map(|l| l.label.as_str()).collect();
    assert_eq!(labels, ["tip", "dip", "pip", "mp"]);
    for name in ["stylus_pivot.csv", "reference.csv", "landmarks.csv"] {
        assert!(!partial_path(&dir.path().join(name)).exists(), "{name}");
    }

    // The grasp holds every frame up to the kill: no cut row after the last,
    // every frame complete (all five receivers), frame counters contiguous.
    assert!(!dir.path().join("grasp.csv").exists());
    let bytes = std::fs::read(&partial).unwrap();
    assert_eq!(bytes.last(), Some(&b'\n'), "no torn row beyond the last");
    let (grasp, warnings) = phalanx_session::read_partial_recording(&partial, stations).unwrap();
    assert!(
        !warnings
            .iter()
            .any(|w| matches!(w, Warning::DroppedCutLine { .. })),
        "{warnings:?}"
    );
    assert!(grasp.iter().all(|f| f.samples.len() == 5));
    assert!(
        grasp.windows(2).all(|w| w[1].frame == w[0].frame + 1),
        "frame counters contiguous"
    );
    // Frames on disk against the figures the studio printed at most 100 ms
    // before the kill: the recorder had then written `written` frames in all,
    // of which the earlier files hold theirs.
    let before_grasp =
        count(&pivot) + count(&reference) + landmarks.iter().map(|l| l.frames.len()).sum::<usize>();
    let written_then = number(&last, "written") - before_grasp;
    let handed_then = number(&last, "step_frames");
    assert_eq!(number(&last, "dropped"), 0);
    assert!(
        grasp.len() >= written_then,
        "{} on disk < {written_then} written",
        grasp.len()
    );
    eprintln!(
        "kill: grasp frames on disk {} (contiguous {}..={}); last status before the kill: \
         {handed_then} grasp frames handed to the recorder, {written_then} written",
        grasp.len(),
        grasp[0].frame,
        grasp[grasp.len() - 1].frame,
    );

    // Reopened, the session resumes at the grasp with every frame on disk.
    let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
    assert_eq!(r.protocol.current(), Step::Grasp, "{}", r.summary());
    assert_eq!(r.protocol.phase(), Phase::Recorded);
    for step in [
        Step::Setup,
        Step::StylusPivot,
        Step::Reference,
        Step::Landmarks,
    ] {
        assert!(r.protocol.is_done(step), "{step}");
    }
    assert_eq!(
        r.step(Step::Grasp).unwrap().source,
        Source::Partial {
            frames: grasp.len()
        }
    );
    assert!(r.protocol.cycles() < 10);

    // The studio reopens it (the same command line) at the grasp, records it
    // again and finishes it; the folder then passes the session readers.
    let (mut child, lines) = studio(dir.path(), "grasp");
    let ok = child.wait().unwrap();
    let out: Vec<String> = lines.iter().collect();
    assert!(ok.success(), "{out:?}");
    let resumed = out.iter().find(|l| l.starts_with("resumed ")).unwrap();
    assert!(resumed.contains("resumes at Grasp"), "{resumed}");
    assert!(
        resumed.contains(&format!("Grasp: {} frames recovered", grasp.len())),
        "{resumed}"
    );
    let (capture, warnings) = phalanx_session::read_capture(dir.path()).expect("session reads");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert!(capture.grasp.len() > 18 * 240);
    assert_eq!(capture.stylus_pivot.len(), pivot.len());
}

/// Without a kill, the headless pipeline walks the whole protocol (the model
/// built, one trial recorded) and exits; the folder passes the readers and
/// reopens at the trials with the model restored.
#[test]
fn headless_walks_the_whole_session_and_the_folder_reopens_at_the_trials() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, lines) = studio(dir.path(), "trials");
    let ok = child.wait().unwrap();
    let out: Vec<String> = lines.iter().collect();
    assert!(ok.success(), "{out:?}");
    let finished = fields(out.last().unwrap());
    assert_eq!(finished["recorded"], finished["written"], "{out:?}");
    assert_eq!(finished["dropped"], "0");
    let (capture, warnings) = phalanx_session::read_capture(dir.path()).expect("session reads");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(capture.trials.len(), 1);
    assert_eq!(capture.trials[0].name, "two_receiver");
    let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
    assert_eq!(r.protocol.current(), Step::Trials, "{}", r.summary());
    assert!(matches!(r.protocol.model(), Some(Ok(_))));
    assert!(Step::ALL[..6].iter().all(|&s| r.protocol.is_done(s)));
    assert_eq!(r.protocol.next_trial_name(), "two_receiver_2");
}

/// A simulated session keeps its seed in the folder (`simulator.json`): reopened
/// with another `--seed`, the studio says so and goes on with the session's own,
/// so that a random subject stays the same subject.
#[test]
fn a_reopened_simulated_session_keeps_its_seed() {
    let dir = tempfile::tempdir().unwrap();
    let run = |seed: &str| {
        Command::new(env!("CARGO_BIN_EXE_phalanx-studio"))
            .args(["--headless", "--speed", "10", "--subject", "random-s"])
            .args(["--seed", seed, "--until", "setup", "--out"])
            .arg(dir.path())
            .output()
            .expect("phalanx-studio runs")
    };
    let first = run("9");
    assert!(first.status.success(), "{first:?}");
    let saved = std::fs::read_to_string(dir.path().join("simulator.json")).unwrap();
    assert_eq!(saved.trim(), r#"{"seed":9}"#);
    let second = run("3");
    assert!(second.status.success(), "{second:?}");
    let said = String::from_utf8_lossy(&second.stderr);
    assert!(
        said.contains("reopening the session simulated with seed 9, not 3"),
        "{said}"
    );
    let kept = std::fs::read_to_string(dir.path().join("simulator.json")).unwrap();
    assert_eq!(kept, saved);
}
