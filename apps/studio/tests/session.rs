//! The whole guided session on the simulated device, driven through the window
//! by the labels a user reads: setup → pivot → reference → landmarks → ten
//! grasps → model (scored against the simulated truth) → one two-receiver
//! trial; then the session folder on disk must pass the session readers.

use egui_kittest::kittest::Queryable;
use phalanx_core::model::FingerModel;
use phalanx_session::protocol::{Phase, Step};
use std::time::Duration;

mod support;
use support::{SIZE, click, current, wait_device, wait_until};

/// The simulated device runs this many times faster than real time.
const SPEED: f64 = 25.0;

#[test]
fn a_whole_session_on_the_simulated_device() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness(dir.path(), "B", 7, SPEED, SIZE);
    let long = Duration::from_mins(1);

    // Setup: wait for the receivers, then Next.
    wait_device(&mut h, 1.0);
    assert!(h.query_all_by_label("Setup").count() >= 1);
    click(&mut h, "Next");
    wait_until(&mut h, "pivot step", long, |s| {
        current(s) == Step::StylusPivot
    });

    // Pivot: the subject puts the stylus in the dimple; Start, swing, Next.
    wait_device(&mut h, 1.0);
    click(&mut h, "Start");
    wait_device(&mut h, 4.0);
    click(&mut h, "Next");
    wait_until(&mut h, "reference step", long, |s| {
        current(s) == Step::Reference
    });

    // Reference: wait for the stillness figure to pass, Start, let it run out, Next.
    wait_device(&mut h, 1.5);
    wait_until(&mut h, "stillness", long, |s| {
        s.live().protocol.quality().is_some_and(|q| q.passes())
    });
    click(&mut h, "Start");
    wait_until(&mut h, "reference recorded", long, |s| {
        s.live().protocol.phase() == Phase::Recorded
    });
    click(&mut h, "Next");
    wait_until(&mut h, "landmarks step", long, |s| {
        current(s) == Step::Landmarks
    });

    // Landmarks: for each, let the stylus reach it, then Capture.
    for label in ["tip", "dip", "pip", "mp"] {
        wait_device(&mut h, 1.0);
        click(&mut h, &format!("Capture {label}"));
        wait_until(&mut h, "landmark captured", long, |s| {
            let l = s.live();
            l.protocol.capturing_landmark().is_none()
                && l.protocol
                    .landmark_statuses()
                    .iter()
                    .any(|x| x.label == label && x.frames > 0)
        });
    }
    click(&mut h, "Next");
    wait_until(&mut h, "grasp step", long, |s| current(s) == Step::Grasp);

    // Grasp: Start; the recording stops by itself at ten cycles.
    wait_device(&mut h, 1.0);
    click(&mut h, "Start");
    h.get_by_label_contains("Cycles:");
    wait_until(&mut h, "ten cycles", long, |s| {
        let l = s.live();
        l.protocol.cycles() >= 10 && l.protocol.phase() == Phase::Recorded
    });
    click(&mut h, "Next");
    wait_until(&mut h, "model step", long, |s| current(s) == Step::Model);

    // Model: build it; its errors against the simulated truth must be within
    // the model issue's tolerances.
    click(&mut h, "Build model");
    wait_until(&mut h, "model built", Duration::from_mins(2), |s| {
        s.live().protocol.model().is_some()
    });
    {
        let l = h.state().live();
        if let Some(Err(e)) = l.protocol.model() {
            panic!("model failed: {e}");
        }
        let r = l.report.clone().expect("a report");
        // The tolerances against the simulated truth, the PIP and DIP axes within
        // the identifiability bound of the simulator's skin turn (a receiver turning
        // on the skin with flexion tilts the measured hinge, which no two-receiver
        // data can undo: METHODS §16), as `within_tolerances` checks them.
        let t = &phalanx_core::metrics::tolerances::WITH_ARTEFACT;
        assert!(r.stylus_tip_error_mm.unwrap() <= t.stylus_tip_mm, "{r:#?}");
        assert!(
            r.length_errors_mm
                .unwrap()
                .iter()
                .all(|e| e.abs() <= t.length_mm),
            "{r:#?}"
        );
        for j in &r.joints {
            assert_eq!(j.cycles, 10, "{r:#?}");
            assert!(j.centre_error_mm.unwrap() <= t.centre_of(j.joint), "{r:#?}");
            assert!(j.axis_error_deg.unwrap() <= t.axis_of(j.joint), "{r:#?}");
        }
    }
    h.step();
    h.get_by_label("Model report");
    click(&mut h, "Next");
    wait_until(&mut h, "trials step", long, |s| current(s) == Step::Trials);

    // One two-receiver trial, tracked live by the IK.
    wait_device(&mut h, 1.0);
    click(&mut h, "Start trial");
    wait_device(&mut h, 3.0);
    click(&mut h, "Stop trial");
    wait_until(&mut h, "trial recorded", long, |s| {
        s.live().protocol.trials().len() == 1
    });
    let (dropped, recorded, trial_ik) = {
        let l = h.state().live();
        assert!(
            l.skeleton.is_some_and(|j| j.iter().all(Option::is_some)),
            "IK skeleton"
        );
        (l.device.dropped, l.frames_recorded, l.ik_trial)
    };
    // The live IK over the trial, in the window: every frame solved (nothing
    // drops out in the simulation), no slip. The residual's bound: device noise of
    // 0.05 mm and 0.05° per axis on each of the two receivers is 0.07 mm and
    // 0.07° (× 160 mm/rad = 0.2 mm) per axis between them, at most 0.37 mm over
    // the six; the model's error (< 0.5 mm at the joints) moves the fit by less.
    h.step();
    h.get_by_label_contains("this trial:");
    assert!(trial_ik.frames > 0);
    assert_eq!(trial_ik.tracked, trial_ik.frames, "{trial_ik:?}");
    assert_eq!(trial_ik.alarm_since_frame, None, "{trial_ik:?}");
    assert!(trial_ik.mean_residual_mm().unwrap() < 0.5, "{trial_ik:?}");

    // Stop every thread, so the recorder has written everything.
    let mut studio = h.into_state();
    studio.shutdown();
    let written = studio.recorder_stats().frames_written;
    assert_eq!(
        written, recorded,
        "every frame handed to the recorder is on disk"
    );
    assert_eq!(dropped, 0, "no frame dropped between device and session");

    let (capture, warnings) = phalanx_session::read_capture(dir.path()).expect("session reads");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(capture.meta.subject, "B");
    assert_eq!(capture.landmarks.len(), 4);
    assert_eq!(capture.reference.len(), 480);
    assert!(capture.grasp.len() > 18 * 240);
    assert_eq!(capture.trials.len(), 1);
    assert_eq!(capture.trials[0].name, "two_receiver");
    // The IK counted the frames the recorder wrote.
    assert_eq!(trial_ik.frames, capture.trials[0].frames.len());
    let text = std::fs::read_to_string(dir.path().join("model.json")).unwrap();
    FingerModel::from_json(&text).expect("model.json reads");
}

#[test]
fn a_gate_refusal_is_shown_in_words_and_the_step_stays() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness(dir.path(), "B", 7, SPEED, SIZE);
    wait_device(&mut h, 0.5);
    click(&mut h, "Next");
    wait_until(&mut h, "pivot step", Duration::from_secs(20), |s| {
        current(s) == Step::StylusPivot
    });
    // Next without recording: refused, with what to do.
    click(&mut h, "Next");
    wait_until(&mut h, "refusal", Duration::from_secs(20), |s| {
        s.live().message.is_some()
    });
    h.step();
    h.get_by_label_contains("nothing recorded yet");
    assert_eq!(current(h.state()), Step::StylusPivot);
    // The setup step, done, offers nothing to redo; the pivot is current.
    assert!(h.query_by_label("Redo Setup").is_none());
}
