//! `phalanx simulate --digits`: the session folder of a hand, and the single
//! finger's folder unchanged by the option.
#![allow(clippy::unwrap_used)]

#[allow(unused_imports)]
mod support;

use phalanx_core::digit::Digit;
use support::{files, phalanx, run_ok, s};

#[test]
fn digits_index_is_todays_folder_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let common = [
        "simulate",
        "--subject",
        "C",
        "--seed",
        "3",
        "--rate",
        "60",
        "--keep-every",
        "4",
        "--created",
        "2026-12-13T10:00:00Z",
    ];
    let mut with = common.to_vec();
    with.extend(["--out", s(&a), "--digits", "index"]);
    run_ok(&with);
    let mut without = common.to_vec();
    without.extend(["--out", s(&b)]);
    run_ok(&without);
    let (fa, fb) = (files(&a), files(&b));
    assert!(fa.iter().any(|(n, _)| n == "truth.json"));
    assert_eq!(fa, fb);
}

#[test]
fn digits_all_writes_a_hand_folder_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hand");
    run_ok(&[
        "simulate",
        "--subject",
        "G",
        "--seed",
        "9",
        "--rate",
        "30",
        "--keep-every",
        "2",
        "--digits",
        "all",
        "--realism",
        "thesis",
        "--hand",
        "left",
        "--created",
        "2026-12-20T10:00:00Z",
        "--out",
        s(&out),
    ]);
    assert!(!phalanx_session::partial_path(&out).exists());
    let (hand, warnings) = phalanx_session::hand::read_hand(&out).unwrap();
    assert!(warnings.is_empty());
    assert_eq!(hand.meta.digits, Digit::ALL.to_vec());
    assert_eq!(hand.meta.stations.stylus, Some(9));
    assert!(hand.trial("six_receiver").is_some() && hand.trial("pinch").is_some());
    let (truth, recordings) = phalanx_session::hand::read_hand_truth(&out)
        .unwrap()
        .unwrap();
    assert!(truth.digits[0].cmc.is_some());
    assert!(
        recordings
            .iter()
            .any(|r| r.name == "pinch" && r.digit.is_none())
    );
    assert!(
        recordings
            .iter()
            .any(|r| r.name == "circumduction" && r.digit == Some(Digit::Thumb))
    );
    // The same seed writes the same folder.
    let again = dir.path().join("again");
    run_ok(&[
        "simulate",
        "--subject",
        "G",
        "--seed",
        "9",
        "--rate",
        "30",
        "--keep-every",
        "2",
        "--digits",
        "all",
        "--realism",
        "thesis",
        "--hand",
        "left",
        "--created",
        "2026-12-20T10:00:00Z",
        "--out",
        s(&again),
    ]);
    assert_eq!(files(&out), files(&again));
}

#[test]
fn bad_digits_are_refused_in_one_line_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    for bad in ["thumb,pinky", "index,index", ""] {
        let o = phalanx()
            .args([
                "simulate",
                "--subject",
                "A",
                "--digits",
                bad,
                "--out",
                s(&out),
            ])
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--digits"), "{err}");
        assert!(!out.exists());
    }
}
