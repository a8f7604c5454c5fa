//! A simulated session written to a folder and read back: what the simulator
//! made is what the readers return, within the written precision (6 decimals).

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_core::capture::TruthRecording;
use phalanx_core::sample::{Frame, Hand, Segment, StationMap};
use phalanx_session::{read_capture, read_truth, write_capture, write_truth};
use phalanx_synth::{SimConfig, Subject, simulate_session};
use phalanx_testkit::Tolerance;

/// Six decimals are written: a value is off by at most half a unit of the 6th.
const WRITTEN_TOL: f64 = 5.0e-7 + 1e-9;
/// Three angles each off by at most 5e-7° move the rotation by at most their sum.
const ROTATION_TOL_RAD: f64 = 3.0 * 5.0e-7 * std::f64::consts::PI / 180.0 + 1e-12;

/// What six written decimals leave of a frame (the simulator numbers its samples
/// as their frames, so frame numbers are compared too).
const WRITTEN: Tolerance = Tolerance::new(WRITTEN_TOL, WRITTEN_TOL, ROTATION_TOL_RAD);

fn assert_frames_close(what: &str, written: &[Frame], read: &[Frame]) {
    phalanx_testkit::assert_frames_close(what, written, read, &WRITTEN);
}

fn assert_joints_close(written: &[TruthRecording], read: &[TruthRecording]) {
    let mut written: Vec<&TruthRecording> = written.iter().collect();
    written.sort_by(|a, b| a.name.cmp(&b.name));
    assert_eq!(written.len(), read.len());
    for (w, r) in written.iter().zip(read) {
        assert_eq!(w.name, r.name);
        assert_eq!(w.joints.len(), r.joints.len(), "{}", w.name);
        for (a, b) in w.joints.iter().zip(&r.joints) {
            assert_eq!((a.frame, a.joint), (b.frame, b.joint));
            assert!((a.t_s - b.t_s).abs() <= WRITTEN_TOL);
            assert!((a.position - b.position).amax() <= WRITTEN_TOL);
        }
    }
}

#[test]
fn a_simulated_session_reads_back_as_simulated() {
    let subject = Subject::preset("C").unwrap();
    let config = SimConfig {
        hand: Hand::Left,
        stations: StationMap::new([
            (Segment::Dorsum, 9),
            (Segment::Proximal, 3),
            (Segment::Middle, 12),
            (Segment::Distal, 1),
            (Segment::Stylus, 16),
        ])
        .unwrap(),
        rate_hz: 120.0,
        dropout_prob: 0.02,
        seed: 7,
        grasp_cycles: 3,
        pivot_s: 2.0,
        two_receiver_s: 3.0,
        ..SimConfig::default()
    };
    let sim = simulate_session(&subject, &config);
    let dir = tempfile::tempdir().unwrap();
    write_capture(dir.path(), &sim.capture).unwrap();
    write_truth(dir.path(), &sim.truth, &sim.truth_joints).unwrap();

    let (capture, warnings) = read_capture(dir.path()).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(capture.meta, sim.capture.meta);
    assert_frames_close(
        "stylus_pivot",
        &sim.capture.stylus_pivot,
        &capture.stylus_pivot,
    );
    assert_frames_close("reference", &sim.capture.reference, &capture.reference);
    assert_frames_close("grasp", &sim.capture.grasp, &capture.grasp);
    assert_eq!(capture.landmarks.len(), sim.capture.landmarks.len());
    for (w, r) in sim.capture.landmarks.iter().zip(&capture.landmarks) {
        assert_eq!(w.label, r.label);
        assert_frames_close(&w.label, &w.frames, &r.frames);
    }
    assert_eq!(capture.trials.len(), sim.capture.trials.len());
    for w in &sim.capture.trials {
        assert_frames_close(&w.name, &w.frames, &capture.trial(&w.name).unwrap().frames);
    }
    // Dropouts survive the round trip as dropouts.
    let missing = |frames: &[Frame]| frames.iter().filter(|f| f.samples.len() < 5).count();
    assert!(missing(&capture.grasp) > 0);
    assert_eq!(missing(&capture.grasp), missing(&sim.capture.grasp));

    let (truth, joints) = read_truth(dir.path()).unwrap().unwrap();
    assert_eq!(truth, sim.truth);
    assert_joints_close(&sim.truth_joints, &joints);
}
