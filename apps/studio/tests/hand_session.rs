//! The whole-hand session without a window (`phalanx-studio --headless
//! --digits …`): the simulated hand walked by the autopilot through the
//! setup, the pivot, each digit's pass (the roaming pair placed and checked,
//! reference, landmarks, grasp; the thumb's circumduction and opposition),
//! the hand model and a six-receiver trial. The folder is a hand folder that
//! `read_hand` accepts and `HandModel::build` builds, and a session stopped
//! after its pivot reopens there and completes.

// The helpers are test code outside `#[test]` functions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_session::hand::read_hand;
use std::path::Path;
use std::process::Command;

/// Runs the headless studio on `dir` until `until`; its stdout lines.
fn headless(dir: &Path, digits: &str, until: &str) -> Vec<String> {
    let out = Command::new(env!("CARGO_BIN_EXE_phalanx-studio"))
        .args([
            "--headless",
            "--speed",
            "25",
            "--subject",
            "H",
            "--seed",
            "5",
        ])
        .args(["--digits", digits, "--until", until, "--out"])
        .arg(dir)
        .output()
        .expect("phalanx-studio runs");
    let lines: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.starts_with("status"))
        .map(str::to_owned)
        .collect();
    assert!(
        out.status.success(),
        "{lines:#?}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    lines
}

/// No `.partial` left anywhere under `dir`.
fn partials(dir: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        if p.is_dir() {
            found.extend(partials(&p));
        } else if p.to_string_lossy().ends_with(".partial") {
            found.push(p.display().to_string());
        }
    }
    found
}

fn check_hand_folder(dir: &Path, digits: &[Digit]) {
    let (capture, _) = read_hand(dir).expect("read_hand accepts the studio's folder");
    assert_eq!(capture.meta.digits, digits);
    assert_eq!(capture.passes.len(), digits.len());
    assert!(capture.trials.iter().any(|t| t.name == "six_receiver"));
    // The trial holds only the staying receivers: the dorsum and the nails.
    let staying = 1 + digits.len();
    assert!(
        capture.trials[0]
            .frames
            .iter()
            .all(|f| f.samples.len() <= staying)
    );
    for pass in &capture.passes {
        assert!(
            pass.capture.stylus_pivot.len() >= 480,
            "{}: the session's pivot",
            pass.digit
        );
        assert_eq!(pass.capture.landmarks.len(), 4);
    }
    let built =
        HandModel::build(&capture, &HandBuildOptions::default()).expect("the folder builds");
    let saved = HandModel::from_json(&std::fs::read_to_string(dir.join("model.json")).unwrap())
        .expect("model.json is a hand model");
    assert_eq!(saved.digit_list(), built.digit_list());
    assert!(partials(dir).is_empty(), "{:?}", partials(dir));
}

#[test]
fn headless_walks_index_and_middle_to_a_hand_model_and_a_six_receiver_trial() {
    let dir = tempfile::tempdir().unwrap();
    let out = headless(dir.path(), "index,middle", "trials");
    for step in [
        "index: Place the roaming pair",
        "middle: Grasp",
        "Hand model",
        "Trials",
    ] {
        assert!(out.contains(&format!("step {step}")), "{out:#?}");
    }
    assert!(
        out.iter()
            .any(|l| l.starts_with("digit middle lengths_mm=")),
        "{out:#?}"
    );
    check_hand_folder(dir.path(), &[Digit::Index, Digit::Middle]);
}

#[test]
fn a_hand_session_stopped_after_its_pivot_reopens_there_and_completes() {
    let dir = tempfile::tempdir().unwrap();
    let out = headless(dir.path(), "index,middle", "pivot");
    assert!(
        out.last()
            .unwrap()
            .starts_with("finished step=index: Place"),
        "{out:#?}"
    );
    // Reopened with other digits asked for: the folder's own are kept.
    let out = headless(dir.path(), "all", "trials");
    assert!(out.iter().any(|l| l.starts_with("resumed ")), "{out:#?}");
    assert!(!out.contains(&"step Stylus pivot".to_owned()), "{out:#?}");
    check_hand_folder(dir.path(), &[Digit::Index, Digit::Middle]);
}

/// Thumb, index and middle: on the simulated 16-station unit one pass
/// instruments all three (three roaming pairs); the thumb's pass adds its
/// circumduction and opposition, and its model has the CMC's two axes.
#[test]
fn headless_walks_thumb_index_and_middle_with_the_thumbs_motions() {
    let dir = tempfile::tempdir().unwrap();
    let out = headless(dir.path(), "thumb,index,middle", "trials");
    for step in ["thumb: Circumduction", "thumb: Opposition", "Hand model"] {
        assert!(out.contains(&format!("step {step}")), "{out:#?}");
    }
    assert!(
        out.iter()
            .any(|l| l.starts_with("thumb cmc separation_mm=")),
        "{out:#?}"
    );
    for file in ["circumduction.csv", "opposition.csv"] {
        assert!(dir.path().join("thumb").join(file).is_file(), "{file}");
    }
    check_hand_folder(dir.path(), &[Digit::Thumb, Digit::Index, Digit::Middle]);
}
