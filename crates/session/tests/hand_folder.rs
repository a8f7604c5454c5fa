//! The session folder of a hand: written, read back, and every bad folder refused
//! with one line naming the pass, the file and what is wrong.
#![allow(clippy::unwrap_used)]

use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::{HandCapture, parse_joint_name};
use phalanx_session::hand::{
    HandError, is_hand_folder, read_hand, read_hand_for, read_hand_truth, write_hand,
    write_hand_truth,
};
use phalanx_synth::SimConfig;
use phalanx_synth::hand::{HandSubject, SimulatedHand, simulate_hand};
use std::path::Path;

fn small_hand(digits: &[Digit]) -> SimulatedHand {
    let config = SimConfig {
        rate_hz: 20.0,
        grasp_cycles: 2,
        pivot_s: 1.0,
        reference_s: 0.5,
        landmark_s: 0.3,
        two_receiver_s: 2.0,
        ..SimConfig::default()
    };
    simulate_hand(&HandSubject::random("A", 11), &config, digits)
}

fn written(dir: &Path, digits: &[Digit]) -> SimulatedHand {
    let s = small_hand(digits);
    write_hand(dir, &s.capture).unwrap();
    write_hand_truth(dir, &s.truth, &s.truth_joints).unwrap();
    s
}

/// Replaces `from` by `to` in a file, asserting it was there.
fn edit(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.contains(from),
        "{}: {from:?} not in\n{text}",
        path.display()
    );
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

fn refused(dir: &Path) -> String {
    let err = read_hand(dir).unwrap_err();
    let msg = err.to_string();
    assert!(!msg.contains('\n'), "one line: {msg}");
    msg
}

#[test]
fn a_hand_folder_reads_back_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let s = written(dir.path(), &Digit::ALL);
    assert!(is_hand_folder(dir.path()));
    assert!(!is_hand_folder(&dir.path().join("index")));
    let (back, warnings) = read_hand(dir.path()).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    // Positions and angles go through 6 decimals: compare the structure, and the
    // numbers to the files' precision.
    let same = |a: &HandCapture, b: &HandCapture| {
        assert_eq!(a.meta, b.meta);
        assert_eq!(a.passes.len(), b.passes.len());
        for (p, q) in a.passes.iter().zip(&b.passes) {
            assert_eq!(p.digit, q.digit);
            assert_eq!(p.capture.meta, q.capture.meta);
            assert_eq!(p.capture.grasp.len(), q.capture.grasp.len());
            assert_eq!(p.extra.len(), q.extra.len());
            let (x, y) = (
                &p.capture.grasp[3].samples[1],
                &q.capture.grasp[3].samples[1],
            );
            assert!((x.pose.translation - y.pose.translation).norm() < 1e-5);
        }
        assert_eq!(a.trials.len(), b.trials.len());
    };
    same(&s.capture, &back);
    // What a hand model build reads: exactly what projecting the whole read gives
    // (only the receivers it uses, no trials), and less than all of it.
    let build_reads = phalanx_core::hand::HAND_BUILD_READS;
    let (projected, w) = read_hand_for(dir.path(), &build_reads).unwrap();
    assert!(w.is_empty(), "{w:?}");
    assert_eq!(projected, build_reads.project(&back));
    assert!(projected.trials.is_empty() && !back.trials.is_empty());
    let samples = |h: &HandCapture| -> usize {
        h.passes
            .iter()
            .flat_map(|p| {
                p.capture
                    .grasp
                    .iter()
                    .chain(p.extra.iter().flat_map(|t| &t.frames))
            })
            .map(|f| f.samples.len())
            .sum()
    };
    assert!(samples(&projected) < samples(&back));
    // The thumb pass names its stations for its bones; the index pass is a
    // single-finger session as ever.
    let thumb = std::fs::read_to_string(dir.path().join("thumb/session.json")).unwrap();
    assert!(thumb.contains("\"metacarpal\": 7") && !thumb.contains("\"middle\""));
    let index = phalanx_session::read_capture(&dir.path().join("index"))
        .unwrap()
        .0;
    assert_eq!(index.meta.finger, "index");
    let (truth, recordings) = read_hand_truth(dir.path()).unwrap().unwrap();
    assert_eq!(truth.digits.len(), 5);
    let cmc = truth.digits[0].cmc.unwrap();
    let c = s.truth.digits[0].cmc.unwrap();
    assert!((cmc.flexion_axis - c.flexion_axis).norm() < 1e-12);
    assert_eq!(recordings.len(), s.truth_joints.len());
    let six = recordings
        .iter()
        .find(|r| r.name == "six_receiver")
        .unwrap();
    assert_eq!(six.digit, None);
    assert_eq!(
        six.joints.len(),
        s.truth_joints
            .iter()
            .find(|r| r.name == "six_receiver")
            .unwrap()
            .joints
            .len()
    );
    // The joints file names every point DIGIT.JOINT.
    let text = std::fs::read_to_string(dir.path().join("truth/six_receiver.joints.csv")).unwrap();
    for line in text.lines().skip(1).take(40) {
        let name = line.split(',').nth(2).unwrap();
        assert!(parse_joint_name(name).is_some(), "{name}");
    }
}

#[test]
fn a_pass_whose_dorsum_or_distal_station_differs_is_named_with_both_numbers() {
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Thumb, Digit::Index, Digit::Middle]);
    // Stations: dorsum 1, thumb 2, index 3, middle 4, roaming 5 and 6, stylus 7.
    edit(
        &dir.path().join("index/session.json"),
        "\"dorsum\": 1",
        "\"dorsum\": 9",
    );
    let msg = refused(dir.path());
    assert!(msg.starts_with("pass index: "), "{msg}");
    assert!(msg.contains("index/session.json"), "{msg}");
    assert!(
        msg.contains("station dorsum is 9, the hand's dorsum is 1"),
        "{msg}"
    );

    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Thumb, Digit::Index, Digit::Middle]);
    edit(
        &dir.path().join("middle/session.json"),
        "\"distal\": 4",
        "\"distal\": 3",
    );
    let msg = refused(dir.path());
    assert!(
        msg.contains("pass middle") && msg.contains("middle/session.json"),
        "{msg}"
    );
    assert!(
        msg.contains("station distal is 3, the hand's middle.distal is 4"),
        "{msg}"
    );
}

#[test]
fn a_missing_pass_is_named() {
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Thumb, Digit::Index, Digit::Middle]);
    std::fs::remove_dir_all(dir.path().join("middle")).unwrap();
    let msg = refused(dir.path());
    assert!(msg.starts_with("pass middle: "), "{msg}");
    assert!(
        msg.contains("middle/session.json") && msg.contains("missing"),
        "{msg}"
    );
    // A thumb pass without its circumduction.
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Thumb, Digit::Index]);
    std::fs::remove_file(dir.path().join("thumb/circumduction.csv")).unwrap();
    let msg = refused(dir.path());
    assert!(
        msg.contains("pass thumb") && msg.contains("thumb/circumduction.csv"),
        "{msg}"
    );
}

#[test]
fn a_thumb_pass_with_finger_station_names_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Thumb, Digit::Index]);
    // Roaming 4 and 5: the thumb's metacarpal 4, proximal 5.
    let path = dir.path().join("thumb/session.json");
    edit(
        &path,
        "\"metacarpal\": 4,\n    \"proximal\": 5",
        "\"proximal\": 4,\n    \"middle\": 5",
    );
    let msg = refused(dir.path());
    assert!(msg.starts_with("pass thumb: "), "{msg}");
    assert!(msg.contains("thumb/session.json"), "{msg}");
    assert!(msg.contains("finger's station name \"middle\""), "{msg}");
    // And a finger pass naming the thumb's metacarpal.
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Thumb, Digit::Index]);
    edit(
        &dir.path().join("index/session.json"),
        "\"proximal\"",
        "\"metacarpal\"",
    );
    let msg = refused(dir.path());
    assert!(
        msg.contains("pass index") && msg.contains("\"metacarpal\""),
        "{msg}"
    );
}

#[test]
fn a_pass_from_another_subject_or_hand_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Index, Digit::Ring]);
    edit(
        &dir.path().join("ring/session.json"),
        "\"subject\": \"A\"",
        "\"subject\": \"B\"",
    );
    let msg = refused(dir.path());
    assert!(
        msg.contains("pass ring") && msg.contains("ring/session.json"),
        "{msg}"
    );
    assert!(
        msg.contains("another subject: subject \"B\", the hand's is \"A\""),
        "{msg}"
    );

    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Index, Digit::Ring]);
    edit(
        &dir.path().join("index/session.json"),
        "\"right\"",
        "\"left\"",
    );
    let msg = refused(dir.path());
    assert!(
        msg.contains("pass index") && msg.contains("another hand: hand left, the hand's is right"),
        "{msg}"
    );
    // A pass in the wrong folder.
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Index, Digit::Ring]);
    edit(
        &dir.path().join("ring/session.json"),
        "\"finger\": \"ring\"",
        "\"finger\": \"index\"",
    );
    let msg = refused(dir.path());
    assert!(
        msg.contains("pass ring") && msg.contains("its finger is \"index\""),
        "{msg}"
    );
}

#[test]
fn a_bad_hand_session_json_names_its_line() {
    let dir = tempfile::tempdir().unwrap();
    written(dir.path(), &[Digit::Index, Digit::Ring]);
    edit(
        &dir.path().join("session.json"),
        "\"ring\"\n",
        "\"pinky\"\n",
    );
    let err = read_hand(dir.path()).unwrap_err();
    assert!(matches!(err, HandError::Hand(_)), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("session.json:") && msg.contains("pinky"),
        "{msg}"
    );
}

/// `created` and `device` are metadata: a folder another tool wrote without them (the
/// hand's or a pass's `session.json`) reads, they read as empty, and the folder is
/// written back without them. Present, they must be text.
#[test]
fn created_and_device_are_optional() {
    let dir = tempfile::tempdir().unwrap();
    let s = written(dir.path(), &[Digit::Thumb, Digit::Index]);
    for file in ["session.json", "index/session.json"] {
        let path = dir.path().join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let kept: Vec<&str> = text
            .lines()
            .filter(|l| !l.contains("\"created\"") && !l.contains("\"device\""))
            .collect();
        // The key before them now ends the object: no trailing comma.
        let json = kept.join("\n").replace("},\n}", "}\n}");
        std::fs::write(&path, json).unwrap();
    }
    let (back, _) = read_hand(dir.path()).unwrap();
    assert_eq!(back.meta.created, "");
    assert_eq!(back.meta.device, "");
    assert_eq!(back.passes.len(), s.capture.passes.len());
    let index = back
        .passes
        .iter()
        .find(|p| p.digit == Digit::Index)
        .unwrap();
    assert_eq!(index.capture.meta.created, "");
    let again = tempfile::tempdir().unwrap();
    write_hand(again.path(), &back).unwrap();
    for file in ["session.json", "index/session.json"] {
        let text = std::fs::read_to_string(again.path().join(file)).unwrap();
        assert!(
            !text.contains("created") && !text.contains("device"),
            "{text}"
        );
    }
    let (twice, _) = read_hand(again.path()).unwrap();
    assert_eq!(twice.meta, back.meta);
    // Present, `created` must be a string.
    edit(
        &dir.path().join("session.json"),
        "\"stations\"",
        "\"created\": 5,\n  \"stations\"",
    );
    let msg = refused(dir.path());
    assert!(
        msg.contains("session.json:") && msg.contains("field created"),
        "{msg}"
    );
}
