//! Every session under the repository's `data/` reads through the public
//! readers: `read_capture` without a warning, and `read_truth` with a truth
//! recording for every recording of the session; a hand folder (`data/G`, `data/H`)
//! through `read_hand`, each of its passes then being such a single-digit session.

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_session::hand::{is_hand_folder, read_hand, read_hand_truth};
use phalanx_session::{read_capture, read_truth};
use std::path::{Path, PathBuf};

/// The single-digit session folders (those holding a `session.json`) under `dir`, at
/// any depth, each with whether it carries its own truth (a hand's pass does not: its
/// hand does, checked here).
fn sessions(dir: &Path, out: &mut Vec<(PathBuf, bool)>) {
    if is_hand_folder(dir) {
        let (hand, warnings) = read_hand(dir).unwrap_or_else(|e| panic!("{e}"));
        assert!(warnings.is_empty(), "{}: {warnings:?}", dir.display());
        assert!(!hand.passes.is_empty(), "{}", dir.display());
        // A simulated hand carries its truth at the hand's level: a recording for
        // each trial and for each pass's recordings.
        let (_, truth) = read_hand_truth(dir)
            .unwrap_or_else(|e| panic!("{e}"))
            .unwrap_or_else(|| panic!("{}: simulated hands carry truth.json", dir.display()));
        for trial in &hand.trials {
            assert!(
                truth
                    .iter()
                    .any(|t| t.name == trial.name && t.digit.is_none()),
                "{}: no truth for the trial {}",
                dir.display(),
                trial.name
            );
        }
        for pass in &hand.passes {
            assert!(
                truth
                    .iter()
                    .any(|t| t.digit == Some(pass.digit) && t.name == "grasp"),
                "{}: no truth for the {} pass's grasp",
                dir.display(),
                pass.digit
            );
            out.push((dir.join(pass.digit.name()), false));
        }
        return;
    }
    if dir.join("session.json").is_file() {
        out.push((dir.to_owned(), true));
        return;
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    entries.sort();
    for entry in entries {
        sessions(&entry, out);
    }
}

#[test]
fn every_session_under_data_reads() {
    let data = phalanx_testkit::data_root();
    let mut found = Vec::new();
    sessions(&data, &mut found);
    assert!(
        found.len() >= 5,
        "expected the sessions A-E under {}, found {found:?}",
        data.display()
    );
    for (dir, own_truth) in &found {
        let (capture, warnings) = read_capture(dir).unwrap_or_else(|e| panic!("{e}"));
        assert!(warnings.is_empty(), "{}: {warnings:?}", dir.display());
        assert!(!capture.stylus_pivot.is_empty(), "{}", dir.display());
        assert!(!capture.reference.is_empty(), "{}", dir.display());
        assert!(!capture.landmarks.is_empty(), "{}", dir.display());
        assert!(!capture.grasp.is_empty(), "{}", dir.display());
        // Every frame carries only stations session.json maps.
        let mapped: Vec<u8> = capture.meta.stations.stations().collect();
        for frame in capture.grasp.iter().chain(&capture.reference) {
            assert!(frame.stations().all(|s| mapped.contains(&s)));
        }

        if !own_truth {
            continue;
        }
        let (_, truth) = read_truth(dir)
            .unwrap_or_else(|e| panic!("{e}"))
            .unwrap_or_else(|| panic!("{}: simulated sessions carry truth.json", dir.display()));
        let names: Vec<&str> = truth.iter().map(|t| t.name.as_str()).collect();
        let mut expected = vec!["grasp", "landmarks", "reference", "stylus_pivot"];
        expected.extend(capture.trials.iter().map(|t| t.name.as_str()));
        expected.sort_unstable();
        assert_eq!(names, expected, "{}", dir.display());
        // The truth covers every frame the grasp recording holds.
        let grasp_truth = truth.iter().find(|t| t.name == "grasp").unwrap();
        let mut truth_frames: Vec<u64> = grasp_truth.joints.iter().map(|j| j.frame).collect();
        truth_frames.dedup();
        for frame in &capture.grasp {
            assert!(
                truth_frames.binary_search(&frame.frame).is_ok(),
                "frame {}",
                frame.frame
            );
        }
    }
}
