//! Write → read round trips within the written precision, whole session
//! folders, and recovery of a recording whose writer never finished.

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_core::capture::{
    Capture, JointAxes, JointPositions, JointSample, LandmarkRecording, SegmentLengths,
    SessionMeta, Trial, Truth, TruthRecording,
};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, Hand, Joint, Segment, StationMap};
use phalanx_session::{
    LandmarksWriter, Problem, RecordingWriter, SessionError, Warning, partial_path, read_capture,
    read_joints, read_landmarks, read_partial_recording, read_recording, read_session_meta,
    read_truth, recover_recording, write_capture, write_joints, write_recording,
    write_session_meta, write_truth,
};
use phalanx_testkit::Tolerance;
use proptest::prelude::*;
use std::path::Path;

/// Six decimals are written: a value is off by at most half a unit of the 6th.
const WRITTEN_TOL: f64 = 5.0e-7 + 1e-12;
/// Three angles each off by at most 5e-7° move the rotation by at most their sum.
const ROTATION_TOL_RAD: f64 = 3.0 * 5.0e-7 * std::f64::consts::PI / 180.0 + 1e-12;

/// What six written decimals leave of a frame.
const WRITTEN: Tolerance = Tolerance::new(WRITTEN_TOL, WRITTEN_TOL, ROTATION_TOL_RAD);

fn assert_frames_close(written: &[Frame], read: &[Frame]) {
    phalanx_testkit::assert_frames_close("read back", written, read, &WRITTEN);
}

prop_compose! {
    fn pose()(x in -900.0..900.0f64, y in -900.0..900.0f64, z in -900.0..900.0f64,
              az in -180.0..180.0f64, el in -90.0..90.0f64, roll in -180.0..180.0f64) -> Pose {
        Pose::from_liberty(Vector3::new(x, y, z), Euler::from_deg(az, el, roll))
    }
}

fn frames(max_frames: usize) -> impl Strategy<Value = Vec<Frame>> {
    let frame = (
        1u64..40,
        proptest::collection::vec(
            (
                1u8..=16,
                pose(),
                prop::option::of(prop::char::range('a', 'z')),
            ),
            1..6,
        ),
    );
    (
        0u64..1_000_000,
        proptest::collection::vec(frame, 0..max_frames),
    )
        .prop_map(|(start, steps)| {
            let mut number = start;
            let mut out = Vec::new();
            for (step, samples) in steps {
                number += step;
                let mut frame = Frame::new(number, (number - start) as f64 / 240.0);
                for (station, pose, flag) in samples {
                    frame.insert(station, pose, flag);
                }
                out.push(frame);
            }
            out
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn recordings_round_trip_within_written_precision(written in frames(40)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("grasp.csv");
        write_recording(&path, &written).unwrap();
        let (read, warnings) = read_recording(&path, None).unwrap();
        prop_assert!(warnings.is_empty());
        assert_frames_close(&written, &read);
        prop_assert!(!partial_path(&path).exists());
    }

    #[test]
    fn joints_round_trip_within_written_precision(
        rows in proptest::collection::vec((1u64..5, proptest::sample::subsequence(Joint::ALL.to_vec(), 1..=4),
                                           -900.0..900.0f64, -900.0..900.0f64, -900.0..900.0f64), 0..30)
    ) {
        let mut frame = 0;
        let mut written = Vec::new();
        for (step, joints, x, y, z) in rows {
            frame += step;
            for (i, joint) in joints.into_iter().enumerate() {
                written.push(JointSample { frame, t_s: frame as f64 / 120.0, joint,
                    position: Point3::new(x + i as f64, y, z) });
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("joints.csv");
        write_joints(&path, &written).unwrap();
        let read = read_joints(&path).unwrap();
        prop_assert_eq!(read.len(), written.len());
        for (w, r) in written.iter().zip(&read) {
            prop_assert_eq!(w.frame, r.frame);
            prop_assert_eq!(w.joint, r.joint);
            prop_assert!((w.t_s - r.t_s).abs() <= WRITTEN_TOL);
            prop_assert!((w.position - r.position).amax() <= WRITTEN_TOL);
        }
    }
}

fn meta() -> SessionMeta {
    SessionMeta {
        subject: "A".to_owned(),
        hand: Hand::Left,
        finger: "index".to_owned(),
        rate_hz: 240.0,
        stations: StationMap::new([
            (Segment::Dorsum, 3),
            (Segment::Proximal, 7),
            (Segment::Middle, 1),
            (Segment::Distal, 16),
            (Segment::Stylus, 2),
        ])
        .unwrap(),
        created: "2026-12-13T10:00:00Z".to_owned(),
        device: "simulated".to_owned(),
        device_settings: None,
    }
}

/// A small deterministic recording on the stations of `meta()`.
fn recording(first: u64, n: u64, stations: &[u8]) -> Vec<Frame> {
    recording_timed(first, n, stations, first)
}

/// As `recording`, with device time 0 at frame `origin` (landmarks share one clock).
fn recording_timed(first: u64, n: u64, stations: &[u8], origin: u64) -> Vec<Frame> {
    (0..n)
        .map(|i| {
            // Whole frames lost now and then: the numbers jump.
            let number = first + i + i / 7;
            let mut frame = Frame::new(number, (number - origin) as f64 / 240.0);
            for (k, &s) in stations.iter().enumerate() {
                // A dropout every so often.
                if (i + k as u64) % 11 == 5 {
                    continue;
                }
                let a = (i as f64) * 0.37 + k as f64;
                let pose = Pose::from_liberty(
                    Vector3::new(200.0 + a, -10.0 * a.sin(), 40.0 + a.cos()),
                    Euler::from_deg(170.0 * a.sin(), 80.0 * (0.3 * a).cos(), -179.9 + 3.0 * a),
                );
                frame.insert(s, pose, (i % 13 == 0).then_some('u'));
            }
            frame
        })
        .collect()
}

fn capture() -> Capture {
    let all = [3, 7, 1, 16, 2];
    Capture {
        meta: meta(),
        stylus_pivot: recording(5, 50, &all),
        reference: recording(900, 30, &all),
        landmarks: vec![
            LandmarkRecording {
                label: "tip".to_owned(),
                frames: recording_timed(2000, 10, &all, 2000),
            },
            LandmarkRecording {
                label: "dip".to_owned(),
                frames: recording_timed(2100, 10, &all, 2000),
            },
            LandmarkRecording {
                label: "target_120".to_owned(),
                frames: recording_timed(2200, 5, &all, 2000),
            },
        ],
        grasp: recording(0, 200, &all),
        trials: vec![
            Trial {
                name: "two_receiver".to_owned(),
                frames: recording(10, 40, &[3, 16]),
            },
            Trial {
                name: "a_first".to_owned(),
                frames: recording(10, 4, &[3, 16]),
            },
        ],
    }
}

#[test]
fn a_session_folder_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let written = capture();
    write_capture(dir.path(), &written).unwrap();
    let (read, warnings) = read_capture(dir.path()).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(read.meta, written.meta);
    assert_frames_close(&written.stylus_pivot, &read.stylus_pivot);
    assert_frames_close(&written.reference, &read.reference);
    assert_frames_close(&written.grasp, &read.grasp);
    assert_eq!(read.landmarks.len(), 3);
    for (w, r) in written.landmarks.iter().zip(&read.landmarks) {
        assert_eq!(w.label, r.label);
        assert_frames_close(&w.frames, &r.frames);
    }
    // Trials come sorted by name.
    let names: Vec<&str> = read.trials.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["a_first", "two_receiver"]);
    assert_frames_close(
        &written.trials[0].frames,
        &read.trial("two_receiver").unwrap().frames,
    );
    // Nothing left under a temporary name.
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        assert!(!name.ends_with(".partial"), "{name} left behind");
    }
}

#[test]
fn read_capture_filters_unmapped_stations_and_names_missing_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut written = capture();
    // Station 9 is in the grasp file but not in session.json.
    for frame in &mut written.grasp {
        frame.insert(9, Pose::identity(), None);
    }
    write_capture(dir.path(), &written).unwrap();
    let (read, warnings) = read_capture(dir.path()).unwrap();
    assert!(read.grasp.iter().all(|f| f.pose(9).is_none()));
    assert_eq!(warnings.len(), 1);
    assert!(matches!(
        &warnings[0],
        Warning::UnmappedStation {
            station: 9,
            rows: 200,
            ..
        }
    ));

    std::fs::remove_file(dir.path().join("reference.csv")).unwrap();
    let err = read_capture(dir.path()).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}: required file is missing",
            dir.path().join("reference.csv").display()
        )
    );
}

#[test]
fn session_meta_round_trips_exactly_and_carries_its_format_tag() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("session.json");
    write_session_meta(&path, &meta()).unwrap();
    assert_eq!(read_session_meta(&path).unwrap(), meta());
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"format\": \"phalanx-session/1\""), "{text}");
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(value["stations"]["distal"], 16);
}

fn truth() -> Truth {
    let axis = |x: f64, y: f64, z: f64| Vector3::new(x, y, z).normalize();
    Truth {
        reference: JointPositions {
            mp: Point3::new(250.123_456_789, -10.5, 40.0),
            pip: Point3::new(290.1, -9.25, 38.0),
            dip: Point3::new(315.0, -8.0, 36.5),
            tip: Point3::new(335.2, -7.0, 35.0),
        },
        axes: JointAxes {
            mp: axis(0.02, 1.0, 0.01),
            pip: axis(-0.1, 1.0, 0.05),
            dip: axis(0.13, 0.99, -0.04),
        },
        lengths_mm: SegmentLengths {
            proximal: 40.1,
            middle: 25.3,
            distal: 20.2,
        },
        stylus_tip_in_sensor_mm: Vector3::new(121.5, 0.3, -2.0),
    }
}

#[test]
fn truth_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    assert!(read_truth(dir.path()).unwrap().is_none());
    let joints = |name: &str, frames: u64| TruthRecording {
        name: name.to_owned(),
        joints: (0..frames)
            .flat_map(|f| {
                Joint::ALL.into_iter().map(move |joint| JointSample {
                    frame: f,
                    t_s: f as f64 / 240.0,
                    joint,
                    position: Point3::new(f as f64 * 0.1, 2.0, 3.0),
                })
            })
            .collect(),
    };
    let recordings = vec![joints("grasp", 20), joints("two_receiver", 5)];
    write_truth(dir.path(), &truth(), &recordings).unwrap();
    let (read, read_recordings) = read_truth(dir.path()).unwrap().unwrap();
    // truth.json is written in full precision.
    assert_eq!(read, truth());
    assert_eq!(read_recordings.len(), 2);
    for (w, r) in recordings.iter().zip(&read_recordings) {
        assert_eq!(w.name, r.name);
        assert_eq!(w.joints.len(), r.joints.len());
        for (a, b) in w.joints.iter().zip(&r.joints) {
            assert_eq!((a.frame, a.joint), (b.frame, b.joint));
            assert!((a.position - b.position).amax() <= WRITTEN_TOL);
        }
    }
}

#[test]
fn a_recording_interrupted_by_a_crash_keeps_every_complete_row() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grasp.csv");
    let frames = recording(100, 60, &[1, 2, 3]);
    let mut writer = RecordingWriter::create(&path).unwrap();
    for frame in &frames {
        writer.write_frame(frame).unwrap();
    }
    // A crash: no destructor runs, nothing more is flushed.
    std::mem::forget(writer);
    assert!(
        !path.exists(),
        "an unfinished recording must not appear as finished"
    );
    let partial = partial_path(&path);
    let (read, warnings) = read_partial_recording(&partial, None).unwrap();
    assert!(warnings.is_empty());
    assert_frames_close(&frames, &read);

    // The crash cut the row being written in half.
    let mut bytes = std::fs::read(&partial).unwrap();
    bytes.extend_from_slice(b"161,0.250000,1,12.3");
    std::fs::write(&partial, &bytes).unwrap();
    // Reading it as a finished file refuses the cut line ...
    let err = read_recording(&partial, None).unwrap_err();
    assert!(
        matches!(err.problem(), Some(Problem::TruncatedRow { fields: 4, .. })),
        "{err}"
    );
    // ... a session folder reports the partial in place of the missing file ...
    let err = read_capture_missing_grasp(dir.path(), &path);
    assert!(
        err.to_string()
            .contains("grasp.csv.partial holds an unfinished recording"),
        "{err}"
    );
    // ... and recovery drops the cut line and renames the rest into place.
    let (recovered, warnings) = recover_recording(&path).unwrap();
    assert_frames_close(&frames, &recovered);
    let rows = frames.iter().map(|f| f.samples.len() as u64).sum::<u64>();
    assert_eq!(
        warnings,
        vec![Warning::DroppedCutLine {
            path: partial.clone(),
            line: rows + 2
        }]
    );
    assert!(!partial.exists());
    let (read, warnings) = read_recording(&path, None).unwrap();
    assert!(warnings.is_empty());
    assert_frames_close(&frames, &read);
}

/// A `"` in a row before the last one opens a field that would swallow the rest
/// of the file: the partial's readers refuse it, naming the row, instead of
/// taking everything after it for a line cut by the crash (recovering the rows
/// before it and then losing the rest when the recovery is accepted).
#[test]
fn an_unclosed_quote_in_a_partial_is_damage_not_a_cut_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grasp.csv");
    let header = "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg\n";
    let row =
        |f: u32| format!("{f},0.000000,1,1.000000,2.000000,3.000000,0.000000,0.000000,0.000000\n");
    let mut text = header.to_owned();
    for f in 0..5 {
        text += &row(f);
    }
    text += "5,0.000000,1,\".000000,2.000000,3.000000,0.000000,0.000000,0.000000\n";
    for f in 6..9 {
        text += &row(f);
    }
    let partial = partial_path(&path);
    std::fs::write(&partial, &text).unwrap();
    for err in [
        read_partial_recording(&partial, None).unwrap_err(),
        recover_recording(&path).unwrap_err(),
        read_recording(&partial, None).unwrap_err(),
    ] {
        assert_eq!(err.problem(), Some(&Problem::UnclosedQuote), "{err}");
        assert_eq!(err.line(), Some(7), "{err}");
        assert_eq!(err.field(), Some("x_mm"), "{err}");
    }
    assert_eq!(
        std::fs::read_to_string(&partial).unwrap(),
        text,
        "left as it was"
    );
    assert!(!path.exists());
    // A quote opened in the last line, which has no line end, is still a cut line.
    let cut = format!("{}{}9,0.000000,1,\"1.0", header, row(0));
    std::fs::write(&partial, &cut).unwrap();
    let (frames, warnings) = read_partial_recording(&partial, None).unwrap();
    assert_eq!(frames.len(), 1);
    assert!(matches!(
        warnings[..],
        [Warning::DroppedCutLine { line: 3, .. }]
    ));
}

/// Builds a session around a grasp that only exists as a partial and reads it.
fn read_capture_missing_grasp(dir: &Path, grasp: &Path) -> SessionError {
    let mut c = capture();
    c.trials.clear();
    c.meta.stations = StationMap::standard();
    let session = dir.join("session");
    write_capture(&session, &c).unwrap();
    std::fs::remove_file(session.join("grasp.csv")).unwrap();
    std::fs::copy(partial_path(grasp), session.join("grasp.csv.partial")).unwrap();
    read_capture(&session).unwrap_err()
}

#[test]
fn a_dropped_writer_leaves_a_readable_partial_and_the_folder_warns() {
    let dir = tempfile::tempdir().unwrap();
    write_capture(dir.path(), &capture()).unwrap();
    let trial = dir.path().join("trials/live.csv");
    {
        let mut writer = RecordingWriter::create(&trial).unwrap();
        writer.write_frame(&recording(0, 3, &[3, 16])[0]).unwrap();
    }
    let (read, warnings) = read_capture(dir.path()).unwrap();
    assert!(read.trial("live").is_none());
    assert_eq!(
        warnings,
        vec![Warning::UnfinishedRecording {
            path: partial_path(&trial)
        }]
    );
    let (frames, _) = read_partial_recording(&partial_path(&trial), None).unwrap();
    assert_eq!(frames.len(), 1);
}

#[test]
fn writers_refuse_what_readers_would_refuse() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    let mut writer = RecordingWriter::create(&path).unwrap();
    let mut frame = Frame::new(10, 0.5);
    frame.insert(1, Pose::identity(), None);
    writer.write_frame(&frame).unwrap();
    let mut back = Frame::new(9, 0.6);
    back.insert(1, Pose::identity(), None);
    let err = writer.write_frame(&back).unwrap_err();
    assert!(matches!(
        err.problem(),
        Some(Problem::FrameBackwards {
            frame: 9,
            previous: 10,
            ..
        })
    ));
    let mut zero = Frame::new(11, 0.6);
    zero.insert(0, Pose::identity(), None);
    let err = writer.write_frame(&zero).unwrap_err();
    assert_eq!(err.field(), Some("station"));
    let mut nan = Frame::new(12, 0.7);
    nan.insert(
        2,
        Pose::from_liberty(Vector3::new(f64::NAN, 0.0, 0.0), Euler::default()),
        None,
    );
    assert_eq!(writer.write_frame(&nan).unwrap_err().field(), Some("x_mm"));
    writer.finish().unwrap();
    // What was accepted reads back.
    let (read, _) = read_recording(&path, None).unwrap();
    assert_eq!(read.len(), 1);

    let mut lw = LandmarksWriter::create(&dir.path().join("l.csv")).unwrap();
    lw.write_frame("tip", &frame).unwrap();
    let mut next = Frame::new(11, 0.6);
    next.insert(1, Pose::identity(), None);
    lw.write_frame("dip", &next).unwrap();
    let mut again = Frame::new(12, 0.7);
    again.insert(1, Pose::identity(), None);
    let err = lw.write_frame("tip", &again).unwrap_err();
    assert!(
        matches!(
            err.problem(),
            Some(Problem::LabelRepeated { first_line: 2, .. })
        ),
        "{err}"
    );
    assert!(lw.write_frame("a,b", &again).is_err());
    let path = lw.finish().unwrap();
    let (landmarks, _) = read_landmarks(&path, None).unwrap();
    assert_eq!(landmarks.len(), 2);

    let bad = Trial {
        name: "../escape".to_owned(),
        frames: Vec::new(),
    };
    let mut c = capture();
    c.trials = vec![bad];
    assert!(matches!(
        write_capture(dir.path(), &c),
        Err(SessionError::BadTrialName { .. })
    ));
}

#[test]
fn a_folder_read_side_by_side_gives_what_reading_in_order_gives() {
    let dir = tempfile::tempdir().unwrap();
    let mut written = capture();
    // Warnings from two files (unmapped stations): in file order, whichever thread
    // read which file.
    for frame in written.stylus_pivot.iter_mut().chain(&mut written.grasp) {
        frame.insert(9, Pose::identity(), None);
    }
    write_capture(dir.path(), &written).unwrap();
    let (_, warnings) = read_capture(dir.path()).unwrap();
    let files: Vec<String> = warnings
        .iter()
        .map(|w| match w {
            Warning::UnmappedStation { path, .. } => {
                path.file_name().unwrap().to_string_lossy().into_owned()
            }
            other => panic!("unexpected {other}"),
        })
        .collect();
    assert_eq!(files, ["stylus_pivot.csv", "grasp.csv"]);

    // The steps alone: no trials, and an unfinished trial is not reported.
    std::fs::write(dir.path().join("trials/late.csv.partial"), "frame\n").unwrap();
    let (steps, step_warnings) = phalanx_session::read_capture_steps(dir.path()).unwrap();
    assert!(steps.trials.is_empty());
    assert_eq!(step_warnings, warnings);
    let (all, all_warnings) = read_capture(dir.path()).unwrap();
    assert_eq!(all.trials.len(), 2);
    // Of the steps, only the receivers a model build reads; the landmarks whole.
    let expected = phalanx_testkit::build_reads(&all);
    assert_eq!(steps.grasp, expected.grasp);
    assert_eq!(steps.reference, expected.reference);
    assert_eq!(steps.stylus_pivot, expected.stylus_pivot);
    assert_eq!(steps.landmarks, all.landmarks);
    assert_eq!(steps, expected);
    assert!(steps.grasp.len() == all.grasp.len() && steps.grasp[0].samples.len() == 4);
    assert!(steps.stylus_pivot[0].samples.len() == 1);
    assert_eq!(steps.meta, all.meta);
    assert!(matches!(
        all_warnings.last(),
        Some(Warning::UnfinishedRecording { .. })
    ));

    // Two broken files: the error is the first one's in file order (reference.csv
    // before grasp.csv), whichever thread finished first.
    let garbage = "frame,t_s\nnot,a number\n";
    std::fs::write(dir.path().join("grasp.csv"), garbage).unwrap();
    std::fs::write(dir.path().join("reference.csv"), garbage).unwrap();
    let err = read_capture(dir.path()).unwrap_err();
    assert_eq!(
        err.path().and_then(|p| p.file_name()),
        Some(std::ffi::OsStr::new("reference.csv")),
        "{err}"
    );
}

#[test]
fn the_steps_check_the_rows_of_the_receivers_they_leave_out() {
    let dir = tempfile::tempdir().unwrap();
    write_capture(dir.path(), &capture()).unwrap();
    // The stylus (station 2) is not kept of grasp.csv: a bad row of it is still an error,
    // on its line, as reading the whole session gives.
    let path = dir.path().join("grasp.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let at = lines
        .iter()
        .position(|l| l.split(',').nth(2) == Some("2"))
        .unwrap();
    let mut fields: Vec<&str> = lines[at].split(',').collect();
    fields[4] = "1.5.5";
    lines[at] = fields.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let steps = phalanx_session::read_capture_steps(dir.path()).unwrap_err();
    let all = read_capture(dir.path()).unwrap_err();
    assert_eq!(steps.to_string(), all.to_string());
    assert!(
        matches!(&steps, SessionError::Invalid { line, field, .. } if *line == at as u64 + 1 && field == "y_mm"),
        "{steps}"
    );
}
