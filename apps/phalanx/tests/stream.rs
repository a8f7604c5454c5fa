//! `phalanx stream` end to end, as a lab would use it: a simulated Liberty through the
//! real driver, the model's live IK, and a real OpenIGTLink client (pyigtl) on
//! loopback receiving every frame at 240 Hz for over 10 s with the poses of the run's
//! own joints.csv and recording, while a second client connects, stalls and
//! disconnects, and others come and go. And a hand model: a simulated hand (its six
//! receivers), every digit placed live, one `TRANSFORM` per segment of every digit
//! (`dorsum` once, `DIGIT.SEGMENT`) beside the raw receivers. Every wait is bounded.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

mod support;

use phalanx_core::math::Rotation3;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use support::{data, python, run_ok, s, script};

/// Device seconds streamed.
const SECONDS: f64 = 14.0;

/// Device seconds a hand streams.
const HAND_SECONDS: f64 = 4.0;

/// Waits for a child at most `limit`, killing it after that.
fn wait(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let end = Instant::now() + limit;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("{what} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The lines a child prints on stdout, as they come.
fn lines(child: &mut Child) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    let out = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// `phalanx stream ARGS` started: the child, its stdout lines after the first, its
/// stderr once it ends, and the OpenIGTLink port its first line names.
fn start_stream(
    args: &[&str],
) -> (
    Child,
    mpsc::Receiver<String>,
    std::thread::JoinHandle<String>,
    String,
) {
    let mut stream = support::phalanx()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stream_err = stream.stderr.take().unwrap();
    let err_text =
        std::thread::spawn(move || std::io::read_to_string(stream_err).unwrap_or_default());
    let out = lines(&mut stream);
    let first = out.recv_timeout(Duration::from_secs(20)).unwrap();
    assert!(
        first.starts_with("igtl: listening on 127.0.0.1:"),
        "{first}"
    );
    let port = first.rsplit(':').next().unwrap().trim().to_owned();
    (stream, out, err_text, port)
}

fn python_client(python: &Path, args: &[&str]) -> (Child, mpsc::Receiver<String>) {
    let mut child = Command::new(python)
        .arg(script("igtl_client.py"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines(&mut child);
    (child, rx)
}

#[derive(Debug, Clone, Copy)]
struct Joints {
    mp: [f64; 3],
    pip: [f64; 3],
    dip: [f64; 3],
}

/// `t_s → (frame, joints)` of a joints.csv.
fn read_joints(path: &Path) -> BTreeMap<u64, (f64, Joints)> {
    let mut out: BTreeMap<u64, (f64, Joints)> = BTreeMap::new();
    for s in phalanx_session::read_joints(path).unwrap() {
        let e = out.entry(s.frame).or_insert((
            s.t_s,
            Joints {
                mp: [f64::NAN; 3],
                pip: [f64::NAN; 3],
                dip: [f64::NAN; 3],
            },
        ));
        let p = [s.position.x, s.position.y, s.position.z];
        match s.joint.name() {
            "mp" => e.1.mp = p,
            "pip" => e.1.pip = p,
            "dip" => e.1.dip = p,
            _ => {}
        }
    }
    out
}

#[test]
fn pyigtl_receives_every_frame_with_the_runs_poses_while_other_clients_stall_and_leave() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.json");
    run_ok(&["model", "build", s(&data("B")), "-o", s(&model)]);
    let (rec, joints, stats) = (
        dir.path().join("stream.csv"),
        dir.path().join("stream.joints.csv"),
        dir.path().join("stream.json"),
    );
    let seconds = SECONDS.to_string();
    let (mut stream, out, err_text, port) = start_stream(&[
        "stream",
        "--sim",
        "B",
        "--seed",
        "2",
        "--model",
        s(&model),
        "--igtl",
        "0",
        "--seconds",
        &seconds,
        "--record",
        s(&rec),
        "--joints",
        s(&joints),
        "--stats-json",
        s(&stats),
    ]);

    let received = dir.path().join("received.json");
    let (mut receiver, ready) = python_client(&python, &["receive", &port, "40", s(&received)]);
    assert_eq!(
        ready.recv_timeout(Duration::from_secs(30)).unwrap(),
        "connected"
    );
    // A second client connects, stalls 4 s (a small receive buffer, never reading)
    // and disconnects; more come and go.
    let stalled = dir.path().join("stalled.json");
    let (mut staller, ready) = python_client(&python, &["stall", &port, "4", s(&stalled)]);
    assert_eq!(
        ready.recv_timeout(Duration::from_secs(30)).unwrap(),
        "connected"
    );
    let (mut blinker, _) = python_client(&python, &["blink", &port, "10"]);

    let epoch_line = out.recv_timeout(Duration::from_secs(30)).unwrap();
    let epoch: f64 = epoch_line
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{epoch_line}"));
    let status = wait(&mut stream, Duration::from_secs(90), "phalanx stream");
    let err_text = err_text.join().unwrap();
    assert!(status.success(), "{err_text}");
    for (child, what) in [
        (&mut receiver, "receiver"),
        (&mut staller, "staller"),
        (&mut blinker, "blinker"),
    ] {
        assert!(
            wait(child, Duration::from_mins(1), what).success(),
            "{what}"
        );
    }

    // The capture lost nothing: every device frame recorded, every one tracked.
    let (frames, _) = phalanx_session::read_recording(&rec, None).unwrap();
    let n = frames.len();
    assert!(n as f64 >= (SECONDS - 0.1) * 240.0, "{n} frames recorded");
    assert!(
        frames.windows(2).all(|w| w[1].frame == w[0].frame + 1),
        "a device frame lost"
    );
    let joints = read_joints(&joints);
    assert_eq!(joints.len(), n, "every frame tracked");
    let by_time: Vec<(f64, u64)> = joints.iter().map(|(f, (t, _))| (*t, *f)).collect();
    let recorded: BTreeMap<u64, &phalanx_core::sample::Frame> =
        frames.iter().map(|f| (f.frame, f)).collect();

    // What pyigtl received, grouped by frame (the time stamp is the device's clock).
    let rows: Vec<(String, f64, Vec<f64>)> =
        serde_json::from_str(&std::fs::read_to_string(&received).unwrap()).unwrap();
    let mut got: BTreeMap<u64, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    for (device, ts, values) in rows {
        let t = ts - epoch;
        let k = by_time.partition_point(|(tt, _)| *tt < t - 5e-5);
        let (tt, frame) = by_time[k.min(by_time.len() - 1)];
        assert!(
            (tt - t).abs() < 5e-5,
            "{device}: time stamp {t:.6} s is no device frame's"
        );
        assert!(
            got.entry(frame)
                .or_default()
                .insert(device, values)
                .is_none(),
            "a message twice"
        );
    }
    let first_frame = *got.keys().next().unwrap();
    let expected: Vec<u64> = joints
        .keys()
        .copied()
        .filter(|&f| f >= first_frame)
        .collect();
    let received_frames: Vec<u64> = got.keys().copied().collect();
    assert_eq!(received_frames, expected, "pyigtl missed frames");
    assert!(
        expected.len() >= 2400,
        "{} frames received: under 10 s",
        expected.len()
    );
    let devices = [
        "dorsum",
        "distal",
        "distal",
        "middle",
        "proximal",
        "station_1",
        "station_4",
    ];
    for (frame, messages) in &got {
        let names: Vec<&str> = messages.keys().map(String::as_str).collect();
        assert_eq!(
            names,
            [
                "distal",
                "dorsum",
                "middle",
                "proximal",
                "station_1",
                "station_4"
            ],
            "frame {frame}"
        );
        let (_, j) = joints[frame];
        let near = |v: &[f64], p: [f64; 3]| (0..3).all(|i| (v[9 + i] - p[i]).abs() < 1e-3);
        assert!(
            near(&messages["dorsum"], j.mp),
            "frame {frame}: dorsum origin"
        );
        assert!(
            near(&messages["proximal"], j.mp),
            "frame {frame}: proximal origin"
        );
        assert!(
            near(&messages["middle"], j.pip),
            "frame {frame}: middle origin"
        );
        assert!(
            near(&messages["distal"], j.dip),
            "frame {frame}: distal origin"
        );
        for (name, station) in [("station_1", 1u8), ("station_4", 4)] {
            let v = &messages[name];
            let pose = recorded[frame].pose(station).unwrap();
            let t = pose.translation;
            assert!(near(v, [t.x, t.y, t.z]), "frame {frame}: {name} position");
            let m = pose.rotation.matrix();
            for c in 0..3 {
                for r in 0..3 {
                    assert!(
                        (v[3 * c + r] - m[(r, c)]).abs() < 1e-5,
                        "frame {frame}: {name} rotation"
                    );
                }
            }
        }
        for name in &devices[..5] {
            let v = &messages[*name];
            let m = phalanx_core::math::Matrix3::new(
                v[0], v[3], v[6], v[1], v[4], v[7], v[2], v[5], v[8],
            );
            let r = Rotation3::from_matrix_unchecked(m);
            assert!(
                (r.matrix().transpose() * r.matrix() - phalanx_core::math::Matrix3::identity())
                    .norm()
                    < 1e-5
            );
        }
    }

    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let stalled: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stalled).unwrap()).unwrap();
    let igtl = &stats["igtl"];
    eprintln!(
        "stream: {n} frames; pyigtl received {} frames ({} messages); the staller was {}; igtl: {} clients accepted, {} dropped as slow, {} left; {:.0} messages/s sent; device frame to socket p50 {} µs, p99 {} µs, max {} µs",
        expected.len(),
        expected.len() * 6,
        if stalled["dropped"] == true {
            "dropped by the server"
        } else {
            "kept"
        },
        igtl["clients_accepted"],
        igtl["clients_dropped_slow"],
        igtl["clients_left"],
        igtl["messages_per_s"].as_f64().unwrap(),
        igtl["latency_us"]["p50"],
        igtl["latency_us"]["p99"],
        igtl["latency_us"]["max"],
    );
    assert_eq!(stats["frame_counter_gaps"], 0);
    assert_eq!(stats["driver_dropped_frames"], 0);
    assert!(igtl["clients_accepted"].as_u64().unwrap() >= 12);
    // The staller stopped reading for 4 s: its kernel buffers (128 kB asked) filled in
    // under 2 s at ~150 kB/s, then its write blocked past the half-second timeout.
    assert_eq!(stalled["dropped"], true, "{stalled}");
    assert!(igtl["clients_dropped_slow"].as_u64().unwrap() >= 1);
    assert!(igtl["latency_us"]["p99"].as_f64().unwrap() < 20_000.0);
}

/// A hand model of `phalanx simulate --subject H --seed 5 --digits thumb,index`,
/// built by the library (`HandModel::build`) and written as `phalanx-hand-model/1`.
fn hand_model(dir: &Path) -> std::path::PathBuf {
    let hand = dir.join("hand");
    run_ok(&[
        "simulate",
        "--subject",
        "H",
        "--seed",
        "5",
        "--digits",
        "thumb,index",
        "--created",
        "2026-12-20T10:00:00Z",
        "--out",
        s(&hand),
    ]);
    let (capture, _) = phalanx_session::hand::read_hand(&hand).unwrap();
    let model = phalanx_core::hand::HandModel::build(
        &capture,
        &phalanx_core::hand::HandBuildOptions::default(),
    )
    .unwrap();
    let path = dir.join("model.json");
    std::fs::write(&path, model.to_json().unwrap()).unwrap();
    path
}

#[test]
fn a_hand_model_streams_every_digits_segments_to_pyigtl() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let model = hand_model(dir.path());
    let (rec, joints) = (
        dir.path().join("hand.csv"),
        dir.path().join("hand.joints.csv"),
    );
    let seconds = HAND_SECONDS.to_string();
    let (mut stream, out, err_text, port) = start_stream(&[
        "stream",
        "--sim",
        "H",
        "--seed",
        "5",
        "--model",
        s(&model),
        "--igtl",
        "0",
        "--seconds",
        &seconds,
        "--record",
        s(&rec),
        "--joints",
        s(&joints),
    ]);
    let received = dir.path().join("received.json");
    let (mut receiver, ready) = python_client(&python, &["receive", &port, "20", s(&received)]);
    assert_eq!(
        ready.recv_timeout(Duration::from_secs(30)).unwrap(),
        "connected"
    );
    let epoch_line = out.recv_timeout(Duration::from_secs(30)).unwrap();
    let epoch: f64 = epoch_line
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{epoch_line}"));
    let status = wait(&mut stream, Duration::from_secs(90), "phalanx stream");
    let err_text = err_text.join().unwrap();
    assert!(status.success(), "{err_text}");
    assert!(wait(&mut receiver, Duration::from_mins(1), "receiver").success());

    // Every device frame recorded with the six receivers' three (dorsum 1, distal 2
    // and 3), and every digit placed in every frame.
    let (frames, _) = phalanx_session::read_recording(&rec, None).unwrap();
    let n = frames.len();
    assert!(
        n as f64 >= (HAND_SECONDS - 0.1) * 240.0,
        "{n} frames recorded"
    );
    let recorded: BTreeMap<u64, &phalanx_core::sample::Frame> =
        frames.iter().map(|f| (f.frame, f)).collect();
    let rows = phalanx_session::hand::read_hand_joints(&joints).unwrap();
    assert_eq!(rows.len(), 8 * n, "every digit in every frame");
    let mut points: BTreeMap<u64, (f64, BTreeMap<String, [f64; 3]>)> = BTreeMap::new();
    for r in &rows {
        let e = points.entry(r.frame).or_insert((r.t_s, BTreeMap::new()));
        let p = r.position;
        e.1.insert(r.name(), [p.x, p.y, p.z]);
    }
    let by_time: Vec<(f64, u64)> = points.iter().map(|(f, (t, _))| (*t, *f)).collect();

    let got_rows: Vec<(String, f64, Vec<f64>)> =
        serde_json::from_str(&std::fs::read_to_string(&received).unwrap()).unwrap();
    let mut got: BTreeMap<u64, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    for (device, ts, values) in got_rows {
        let t = ts - epoch;
        let k = by_time.partition_point(|(tt, _)| *tt < t - 5e-5);
        let (tt, frame) = by_time[k.min(by_time.len() - 1)];
        assert!((tt - t).abs() < 5e-5, "{device}: {t:.6} s is no frame's");
        assert!(
            got.entry(frame)
                .or_default()
                .insert(device, values)
                .is_none()
        );
    }
    assert!(
        got.len() as f64 >= 0.5 * n as f64,
        "{} frames received of {n}",
        got.len()
    );
    let names = [
        "dorsum",
        "index.distal",
        "index.middle",
        "index.proximal",
        "station_1",
        "station_2",
        "station_3",
        "thumb.distal",
        "thumb.metacarpal",
        "thumb.proximal",
    ];
    // A segment's origin is its proximal joint (FORMATS.md): the joints.csv point to
    // its 6 decimals, the TRANSFORM's 32-bit float (1e-3 mm at 300 mm).
    let near = |v: &[f64], p: [f64; 3]| (0..3).all(|i| (v[9 + i] - p[i]).abs() < 1e-3);
    for (frame, messages) in &got {
        let have: Vec<&str> = messages.keys().map(String::as_str).collect();
        assert_eq!(have, names, "frame {frame}");
        let j = &points[frame].1;
        assert!(
            near(&messages["dorsum"], j["index.mp"]),
            "frame {frame}: dorsum"
        );
        // The thumb's metacarpal starts at its CMC, its proximal phalanx at its MP.
        for (segment, joint) in [
            ("index.proximal", "index.mp"),
            ("index.middle", "index.pip"),
            ("index.distal", "index.dip"),
            ("thumb.metacarpal", "thumb.cmc"),
            ("thumb.proximal", "thumb.mp"),
            ("thumb.distal", "thumb.ip"),
        ] {
            assert!(
                near(&messages[segment], j[joint]),
                "frame {frame}: {segment} origin"
            );
        }
        for (name, station) in [("station_1", 1u8), ("station_2", 2), ("station_3", 3)] {
            let t = recorded[frame].pose(station).unwrap().translation;
            assert!(
                near(&messages[name], [t.x, t.y, t.z]),
                "frame {frame}: {name}"
            );
        }
    }
}

/// A simulated hand moves freely: `--activity grasp` (a finger's four receivers) is
/// refused in one line saying what to give instead.
#[test]
fn a_hand_model_refuses_the_grasp_activity() {
    let dir = tempfile::tempdir().unwrap();
    let model = hand_model(dir.path());
    let out = support::phalanx()
        .args([
            "stream",
            "--sim",
            "H",
            "--model",
            s(&model),
            "--igtl",
            "0",
            "--seconds",
            "1",
            "--activity",
            "grasp",
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--activity trial"), "{err}");
}
