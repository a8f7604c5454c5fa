//! Reopening a session folder in the window (FORMATS.md, the `.partial` rule:
//! it resumes where it stopped): the folder's finished recordings make
//! their steps done, an unfinished one comes back as a recording waiting to be
//! accepted, and the current step is the one the user reads.

// The helpers are test code outside `#[test]` functions: a failed step should
// stop the test where it happened.
#![allow(clippy::unwrap_used)]

use egui_kittest::kittest::Queryable;
use phalanx_core::sample::Frame;
use phalanx_session::protocol::{Phase, Step};
use phalanx_session::{RecordingWriter, partial_path};
use phalanx_synth::{SimConfig, Subject};
use phalanx_testkit::simulated_folder_edited;

mod support;
use support::{SIZE, click, current, wait};

const SUBJECT: &str = "B";
const SEED: u64 = 7;

/// A simulated session folder, as `phalanx simulate` writes it (no trials), and
/// its grasp recording.
fn simulated_folder() -> (tempfile::TempDir, Vec<Frame>) {
    let config = SimConfig {
        seed: SEED,
        ..SimConfig::default()
    };
    let (dir, session) = simulated_folder_edited(&Subject::from_id(SUBJECT, SEED), &config, |s| {
        s.capture.trials.clear();
    });
    (dir, session.capture.grasp)
}

/// Every recording finished: the steps they stand for are done, the model is
/// current; building it and reopening again lands on the trials with the
/// model's report back.
#[test]
fn a_folder_with_every_recording_reopens_at_the_model_then_at_the_trials() {
    let (dir, _) = simulated_folder();
    let mut h = support::harness(dir.path(), SUBJECT, SEED, 25.0, SIZE);
    h.run_steps(3);
    // The current step's heading and instructions, and the summary.
    h.get_by_label_contains("Press Build model");
    h.get_by_label_contains("resumes at Model");
    h.get_by_label("Redo Grasp");
    assert_eq!(current(h.state()), Step::Model);
    click(&mut h, "Build model");
    wait(&mut h, "model built", |s| {
        s.live().protocol.model().is_some()
    });
    assert!(
        matches!(h.state().live().protocol.model(), Some(Ok(_))),
        "model builds from the reopened folder"
    );
    let mut studio = h.into_state();
    studio.shutdown();
    drop(studio);

    let mut h = support::harness(dir.path(), SUBJECT, SEED, 25.0, SIZE);
    h.run_steps(3);
    h.get_by_label("Start trial");
    h.get_by_label_contains("resumes at Trials");
    h.get_by_label("Model report");
    assert_eq!(current(h.state()), Step::Trials);
    let mut studio = h.into_state();
    studio.shutdown();
}

/// Stopped mid-grasp: the grasp is current with its recovered frames and
/// cycles; Next refuses in words, Start records it again, ten cycles pass.
#[test]
fn a_folder_stopped_mid_grasp_reopens_at_the_grasp_which_can_be_redone() {
    let (dir, grasp) = simulated_folder();
    let path = dir.path().join("grasp.csv");
    std::fs::remove_file(&path).unwrap();
    // The first seven seconds reached the disk before the interruption, the
    // last row of them cut in the middle.
    let mut w = RecordingWriter::create(&path).unwrap();
    for f in grasp.iter().take(7 * 240) {
        w.write_frame(f).unwrap();
    }
    drop(w);
    let partial = partial_path(&path);
    let mut bytes = std::fs::read(&partial).unwrap();
    bytes.extend_from_slice(b"99999,7.01,1,25");
    std::fs::write(&partial, bytes).unwrap();

    let mut h = support::harness(dir.path(), SUBJECT, SEED, 25.0, SIZE);
    h.run_steps(3);
    let (cycles, frames) = {
        let l = h.state().live();
        (l.protocol.cycles(), l.protocol.frames(Step::Grasp))
    };
    assert_eq!(frames, 7 * 240);
    assert!(cycles > 0 && cycles < 10, "{cycles}");
    assert_eq!(current(h.state()), Step::Grasp);
    h.get_by_label_contains("Press Start, then close and open the finger");
    h.get_by_label(&format!("Cycles: {cycles} of 10"));
    h.get_by_label_contains("Grasp: 1680 frames recovered");
    click(&mut h, "Next");
    wait(&mut h, "refusal", |s| s.live().message.is_some());
    h.get_by_label_contains(&format!("only {cycles} of 10 grasp cycles"));
    assert_eq!(current(h.state()), Step::Grasp);

    click(&mut h, "Start");
    wait(&mut h, "ten cycles", |s| {
        let l = s.live();
        l.protocol.cycles() >= 10 && l.protocol.phase() == Phase::Recorded
    });
    click(&mut h, "Next");
    wait(&mut h, "model step", |s| current(s) == Step::Model);
    let mut studio = h.into_state();
    studio.shutdown();
    let (capture, warnings) = phalanx_session::read_capture(dir.path()).expect("session reads");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert!(capture.grasp.len() > 18 * 240);
    assert!(!partial.exists());
}
