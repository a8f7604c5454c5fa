//! The whole hand's API on a single finger: a one-digit hand is the finger's model
//! and the finger's tracking, to the last bit (HAND.md: "the single finger is a
//! one-digit hand").

// The helper unwraps what the test asserts exists.
#![allow(clippy::unwrap_used)]

use phalanx_core::hand::{HandModel, HandModelFileError};

use phalanx_core::capture::Capture;
use phalanx_core::hand::{HandBuildOptions, HandCapture, HandTracker};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::tracker::Tracker;
use phalanx_core::model::{BuildOptions, build_model};
use phalanx_synth::{SimConfig, Subject, TWO_RECEIVER_TRIAL, simulate_session};

fn session() -> Capture {
    simulate_session(&Subject::preset("A").unwrap(), &SimConfig::default()).capture
}

#[test]
fn a_single_finger_is_a_one_digit_hand() {
    let capture = session();
    let finger = build_model(&capture, &BuildOptions::default()).unwrap();
    let hand = HandModel::build(
        &HandCapture::single(capture.clone()),
        &HandBuildOptions::default(),
    )
    .unwrap();
    // The same model, to the last bit (its file's text), and the same hand.
    let digit = hand.digit(phalanx_core::digit::Digit::Index).unwrap();
    assert_eq!(digit.chain.to_json().unwrap(), finger.to_json().unwrap());
    assert!(digit.cmc.is_none());
    let text = hand.to_json().unwrap();
    // As a finger's model, the hand holds no stylus (model.json has none).
    let as_hand = HandModel::from_finger(finger.clone());
    assert_eq!(as_hand.digits, hand.digits);
    assert_eq!(as_hand.stations.distal, hand.stations.distal);
    assert_eq!(hand.stations.stylus, Some(5));
    // A hand's model.json reads back (serde_json's floats to within an ulp); a
    // finger's reads as a one-digit hand.
    assert!(HandModel::is_hand_json(&text));
    let back = HandModel::from_json(&text).unwrap();
    assert_eq!(back.digit_list(), hand.digit_list());
    assert_eq!(back.stations, hand.stations);
    let pip = |h: &HandModel| {
        h.digit(phalanx_core::digit::Digit::Index)
            .unwrap()
            .chain
            .reference
            .pip
    };
    assert!((pip(&back) - pip(&hand)).norm() < 1e-9);
    let from_finger = HandModel::from_json(&finger.to_json().unwrap()).unwrap();
    assert!((pip(&from_finger) - pip(&hand)).norm() < 1e-9);
    assert!(!HandModel::is_hand_json(&finger.to_json().unwrap()));
    assert!(matches!(
        HandModel::from_json(r#"{"format":"nope"}"#),
        Err(HandModelFileError::Format { .. })
    ));

    // The hand tracker places the finger exactly as the finger's tracker does.
    let trial = &capture.trial(TWO_RECEIVER_TRIAL).unwrap().frames;
    let mut single = Tracker::new(&finger, IkMethod::UserAxis).unwrap();
    let mut whole = HandTracker::new(&hand).unwrap();
    for frame in trial.iter().take(200) {
        let a = single.feed(frame);
        let b = whole.feed(frame);
        assert_eq!(b.digits.len(), 1);
        assert_eq!(&b.digits[0].1, &a);
        let rows = b.joint_samples();
        if a.tracked().is_some() {
            assert_eq!(rows.len(), 4);
            assert_eq!(rows[1].name(), "index.pip");
        }
    }
}

/// The thumb of a simulated hand (`phalanx-synth`'s whole-hand simulator, `basic`
/// errors): the two-axis CMC fitted to its pass's circumduction, opposition and
/// grasp against the true axes, within HAND.md's targets (≤ 3° in direction, ≤ 2 mm
/// in place, set for the harsher `thesis` preset).
#[test]
fn the_cmc_of_a_simulated_thumb_is_fitted_within_the_targets() {
    use phalanx_core::digit::Digit;
    use phalanx_core::model::{CmcHints, CmcOptions, fit_cmc};
    use phalanx_core::pose::{Pose, mean_pose};
    use phalanx_core::sample::Segment;
    use phalanx_synth::hand::{HandSubject, simulate_hand};
    let subject = HandSubject::random("H1", 3);
    let sim = simulate_hand(
        &subject,
        &SimConfig::default(),
        &[Digit::Thumb, Digit::Index],
    );
    let pass = sim.capture.pass(Digit::Thumb).unwrap();
    let st = &pass.capture.meta.stations;
    let (sd, sm) = (
        st.station(Segment::Dorsum).unwrap(),
        st.station(Segment::Proximal).unwrap(),
    );
    let rel = |f: &phalanx_core::sample::Frame| Some(f.pose(sm)?.relative_to(f.pose(sd)?));
    let motions: Vec<Pose> = phalanx_core::hand::CMC_RECORDINGS
        .iter()
        .filter_map(|name| pass.recording(name))
        .flat_map(|frames| frames.iter().filter_map(rel))
        .collect();
    let dorsum_ref = mean_pose(
        &pass
            .capture
            .reference
            .iter()
            .filter_map(|f| f.pose(sd).copied())
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let reference = mean_pose(
        &pass
            .capture
            .reference
            .iter()
            .filter_map(rel)
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let truth = sim
        .truth
        .digits
        .iter()
        .find(|d| d.digit == Digit::Thumb)
        .unwrap();
    let cmc_truth = truth.cmc.unwrap();
    // The hints a build takes from the grasp and the landmarks, here from the truth.
    let hints = CmcHints {
        flexion_in_dorsum: dorsum_ref.inverse_transform_vector(&cmc_truth.flexion_axis),
        bone_in_dorsum: dorsum_ref
            .inverse_transform_vector(&(truth.reference.pip - truth.reference.mp)),
        hand: sim.capture.meta.hand,
    };
    let cmc = fit_cmc(&motions, &reference, &hints, &CmcOptions::default()).unwrap();
    let a1 = dorsum_ref.transform_vector(&cmc.flexion_in_dorsum.direction);
    let a2 = dorsum_ref.transform_vector(&cmc.abduction_in_dorsum().direction);
    let centre = dorsum_ref.transform_point(&cmc.centre_in_dorsum_mm);
    let deg = |a: &phalanx_core::math::Vector3, b: &phalanx_core::math::Vector3| {
        a.dot(b).abs().min(1.0).acos().to_degrees()
    };
    let e1 = deg(&a1, &cmc_truth.flexion_axis);
    let e2 = deg(&a2, &cmc_truth.abduction_axis);
    let ec = (centre - cmc_truth.centre()).norm();
    eprintln!(
        "thumb CMC over {} frames: flexion axis {e1:.2}°, abduction axis {e2:.2}°, centre {ec:.2} mm; \
         separation {:.2} mm (true {:.2}), angle {:.1}° (true {:.1}); {:?}",
        motions.len(),
        cmc.separation_mm,
        cmc_truth.separation_mm(),
        cmc.angle_between_deg,
        cmc_truth.angle_deg(),
        cmc.quality
    );
    assert!(e1 < 3.0 && e2 < 3.0 && ec < 2.0, "{e1} {e2} {ec}");
}

/// A simulated hand (`phalanx-synth`'s whole-hand simulator, `basic` errors), thumb,
/// index and middle: every digit built from its own pass (the thumb with its CMC's
/// two-axis fit, METHODS §17) and tracked from the six-receiver trial against the
/// truth.
#[test]
fn a_simulated_thumb_index_and_middle_are_built_and_tracked() {
    use phalanx_core::digit::Digit;
    use phalanx_synth::hand::{HandSubject, SIX_RECEIVER_TRIAL, simulate_hand};
    let subject = HandSubject::random("H1", 3);
    let sim = simulate_hand(
        &subject,
        &SimConfig::default(),
        &[Digit::Thumb, Digit::Index, Digit::Middle],
    );
    let model = HandModel::build(&sim.capture, &HandBuildOptions::default()).unwrap();
    assert_eq!(
        model.digit_list(),
        vec![Digit::Thumb, Digit::Index, Digit::Middle]
    );
    // What the build reads (HAND_BUILD_READS) is all it uses: the same model, to the
    // last bit, from the capture with the rest left out; leaving out the metacarpal
    // receiver of the thumb's motions, which the CMC fit does use, changes it.
    let build_reads = phalanx_core::hand::HAND_BUILD_READS;
    let projected = HandModel::build(
        &build_reads.project(&sim.capture),
        &HandBuildOptions::default(),
    )
    .unwrap();
    assert_eq!(projected.to_json().unwrap(), model.to_json().unwrap());
    let without_metacarpal = phalanx_core::hand::HandRequest {
        motions: phalanx_core::capture::Receivers::Only(&[phalanx_core::sample::Segment::Dorsum]),
        ..build_reads
    };
    let fewer = HandModel::build(
        &without_metacarpal.project(&sim.capture),
        &HandBuildOptions::default(),
    );
    match fewer {
        // No metacarpal pose in the motions: the CMC fit has no frames.
        Err(e) => assert!(e.to_string().contains("thumb"), "{e}"),
        Ok(m) => assert_ne!(m.to_json().unwrap(), model.to_json().unwrap()),
    }
    let thumb = model.digit(Digit::Thumb).unwrap();
    let selection = thumb.chain.quality.selection.as_ref().unwrap();
    assert_eq!(selection.centre.mp, phalanx_core::model::CentreMethod::Cmc);

    // Six-receiver tracking: every digit against the truth.
    let trial = &sim.capture.trial(SIX_RECEIVER_TRIAL).unwrap().frames;
    let truth_rows = &sim
        .truth_joints
        .iter()
        .find(|r| r.name == SIX_RECEIVER_TRIAL && r.digit.is_none())
        .unwrap()
        .joints;
    let mut tracker = HandTracker::new(&model).unwrap();
    let mut sq = std::collections::BTreeMap::<String, (f64, usize)>::new();
    for frame in trial {
        for row in tracker.feed(frame).joint_samples() {
            let t = truth_rows
                .iter()
                .find(|t| t.frame == row.frame && t.digit == row.digit && t.joint == row.joint)
                .unwrap();
            let e = sq.entry(row.name()).or_default();
            e.0 += (row.position - t.position).norm_squared();
            e.1 += 1;
        }
    }
    for (name, (s, n)) in &sq {
        let rms = (s / *n as f64).sqrt();
        eprintln!("{name}: {rms:.2} mm RMS over {n} frames");
        // The basic preset's two-receiver IK puts the PIP 0.32 mm from the truth on
        // average and 0.54 mm at worst over 40 single-finger sessions (README's
        // table); each finger here is such a finger on the same dorsum, so twice
        // that worst bounds every joint of one session. The thumb's MP and IP sit
        // on their axes under their landmarks, up to d·sin τ = 9 mm · sin 15° =
        // 2.3 mm along the axis (METHODS §17), plus that IK error.
        let bound = if name.starts_with("thumb.") {
            2.3 + 0.54
        } else {
            1.1
        };
        assert!(rms < bound, "{name}: {rms}");
    }
}
