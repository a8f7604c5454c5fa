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
