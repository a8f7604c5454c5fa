//! `phalanx evaluate` on a hand: a simulated hand session folder (every pass's
//! tables, the hand model and its tracking against the truth) and the study of
//! simulated hands (`--subjects N --digits …`).
#![allow(clippy::unwrap_used)]

#[allow(unused_imports)]
mod support;

use serde_json::Value;
use std::path::Path;
use support::{run_ok, s};

fn simulate(out: &Path, digits: &str, realism: &str) {
    run_ok(&[
        "simulate",
        "--subject",
        "H",
        "--seed",
        "5",
        "--digits",
        digits,
        "--realism",
        realism,
        "--created",
        "2026-12-20T10:00:00Z",
        "--out",
        s(out),
    ]);
}

fn json_of(args: &[&str]) -> Value {
    let out = run_ok(args);
    serde_json::from_slice(&out.stdout).unwrap()
}

fn named<'a>(list: &'a Value, key: &str, name: &str) -> &'a Value {
    list.as_array()
        .unwrap()
        .iter()
        .find(|v| v[key] == name)
        .unwrap_or_else(|| panic!("no {name} in {list}"))
}

/// A finger-only hand at the basic preset. Every finger of a hand is built by the
/// single finger's build on its pass (METHODS §17), so the hand's figures against the
/// truth are exactly the pass's own (`passes.DIGIT.truth`, the thesis tables' user
/// model), to rounding; and within the single finger's tolerances
/// (`metrics::tolerances`, as `evaluate.rs`'s data tests: centres ≤ 1.0 mm at PIP/DIP,
/// ≤ 1.5 mm at MP, axes ≤ 3° at MP and ≤ 1.5° at PIP/DIP, lengths ≤ 0.8 mm). The
/// six-receiver tracking places every frame (no dropouts simulated) within HAND.md's
/// finger target, 3 mm RMS.
#[test]
fn a_finger_only_hand_evaluates_per_digit_and_tracks_every_joint() {
    let dir = tempfile::tempdir().unwrap();
    let hand = dir.path().join("hand");
    simulate(&hand, "index,middle", "basic");
    let table = String::from_utf8(run_ok(&["evaluate", s(&hand)]).stdout).unwrap();
    for heading in [
        "== index pass ==",
        "== middle pass ==",
        "Hand model vs truth",
        "Six-receiver tracking vs truth",
    ] {
        assert!(table.contains(heading), "{heading}\n{table}");
    }
    let j = json_of(&["evaluate", s(&hand), "--json"]);
    assert_eq!(j["format"], "phalanx-hand-evaluation/1");
    assert_eq!(j["digits"], serde_json::json!(["index", "middle"]));
    let truth = &j["truth"];
    assert!(truth["cmc"].is_null() && truth["pinch"].is_null());
    for digit in ["index", "middle"] {
        let pass = &j["passes"][digit]["truth"];
        let d = named(&truth["digits"], "digit", digit);
        let bounds = [1.5, 1.0, 1.0];
        for (k, joint) in ["mp", "pip", "dip"].into_iter().enumerate() {
            let name = format!("{digit}.{joint}");
            let c = named(&d["centre_mm"], "name", &name)["value"]
                .as_f64()
                .unwrap();
            let same = pass["centre_mm"][joint].as_f64().unwrap();
            assert!((c - same).abs() < 1e-9, "{name}: {c} vs the pass's {same}");
            assert!(c <= bounds[k], "{name}: centre {c} mm");
            let a = named(&d["axis_deg"], "name", &name);
            let limit = if joint == "mp" { 3.0 } else { 1.5 };
            assert!(a["deg"].as_f64().unwrap() <= limit, "{name}: {a}");
            assert_eq!(a["sign_right"], true, "{name}");
        }
        for l in d["length_mm"].as_array().unwrap() {
            assert!(l["value"].as_f64().unwrap().abs() <= 0.8, "{l}");
        }
    }
    let six = &truth["six_receiver"];
    let frames = six["frames"].as_u64().unwrap();
    assert!(frames > 1000, "{six}");
    for p in six["placed"].as_array().unwrap() {
        assert_eq!(p["frames"].as_u64().unwrap(), frames, "{p}");
    }
    let joints = six["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 8);
    for jt in joints {
        assert_eq!(jt["frames"].as_u64().unwrap(), frames, "{jt}");
        assert!(jt["rms_mm"].as_f64().unwrap() <= 3.0, "{jt}");
    }

    // Without its truth the hand still gets every pass's tables, and nothing against
    // a truth.
    std::fs::remove_file(hand.join("truth.json")).unwrap();
    std::fs::remove_dir_all(hand.join("truth")).unwrap();
    let j = json_of(&["evaluate", s(&hand), "--json"]);
    assert!(j["truth"].is_null(), "{}", j["truth"]);
    assert!(j["passes"]["index"]["truth"].is_null());
    assert!(j["passes"]["middle"]["cycles"].is_object());
}

/// The study of two finger-only hands: its summary counts every joint of every hand
/// (2 hands × 2 fingers × MP, PIP, DIP), its per-joint lines every hand, and its
/// figures are the hands' own: the worst is the largest of the sessions' RMS.
#[test]
fn the_hand_study_summarises_every_hand() {
    let j = json_of(&[
        "evaluate",
        "--subjects",
        "1",
        "--digits",
        "index,middle",
        "--realism",
        "basic",
        "--json",
    ]);
    assert_eq!(j["format"], "phalanx-hand-study/1");
    let sessions = j["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 2);
    let mut rms = Vec::new();
    for sess in sessions {
        let joints = sess["figures"]["six_receiver"]["joints"]
            .as_array()
            .unwrap();
        rms.extend(
            joints
                .iter()
                .filter(|jt| jt["name"].as_str().unwrap().split_once('.').unwrap().1 != "tip")
                .map(|jt| jt["rms_mm"].as_f64().unwrap()),
        );
    }
    let line = named(
        &j["summary"],
        "figure",
        "six-receiver finger MP/PIP/DIP, RMS",
    );
    assert_eq!(line["n"], 12);
    let worst = rms.iter().copied().fold(0.0, f64::max);
    assert!(
        (line["worst"].as_f64().unwrap() - worst).abs() < 1e-12,
        "{line}"
    );
    let mean = rms.iter().sum::<f64>() / rms.len() as f64;
    assert!(
        (line["mean"].as_f64().unwrap() - mean).abs() < 1e-12,
        "{line}"
    );
    assert_eq!(j["six_receiver_joints"].as_array().unwrap().len(), 8);
    let table = String::from_utf8(
        run_ok(&[
            "evaluate",
            "--subjects",
            "1",
            "--hand",
            "right",
            "--digits",
            "index",
        ])
        .stdout,
    )
    .unwrap();
    assert!(table.contains("1 hands (1 subjects"), "{table}");
}

/// A hand with the thumb at the basic preset (`thumb,index`): the thumb's pass has no
/// thesis tables (a finger's), the hand model has its CMC, and the figures are
/// within HAND.md's targets (stated for the harder thesis preset: each CMC axis ≤ 3°
/// in direction and ≤ 2 mm in place, thumb joints ≤ 4 mm RMS and the fingers' ≤ 3 mm
/// tracked from six receivers, the pinch ≤ 3 mm). The CMC's centre error is the
/// thumb's `cmc` point's (one model point, one truth point). The pinch touches each
/// fingertip twice, holding 1.5 s of each 2.5 s reach: at least 2 × 1.5 s × 240 Hz
/// contact frames.
#[test]
fn a_hand_with_the_thumb_evaluates_its_cmc_tracking_and_pinch() {
    let dir = tempfile::tempdir().unwrap();
    let hand = dir.path().join("hand");
    simulate(&hand, "thumb,index", "basic");
    let j = json_of(&["evaluate", s(&hand), "--json"]);
    assert_eq!(j["digits"], serde_json::json!(["thumb", "index"]));
    assert!(
        j["passes"]["thumb"]["error"].is_string(),
        "{}",
        j["passes"]["thumb"]
    );
    assert!(j["passes"]["index"]["truth"].is_object());
    let truth = &j["truth"];
    let cmc = &truth["cmc"];
    for axis in ["flexion", "abduction"] {
        let a = &cmc[axis];
        assert!(a["direction_deg"].as_f64().unwrap() <= 3.0, "{axis}: {a}");
        assert!(a["place_mm"].as_f64().unwrap() <= 2.0, "{axis}: {a}");
        assert_eq!(a["sign_right"], true, "{axis}");
    }
    let thumb = named(&truth["digits"], "digit", "thumb");
    let centre = named(&thumb["centre_mm"], "name", "thumb.cmc")["value"]
        .as_f64()
        .unwrap();
    assert!((centre - cmc["centre_mm"].as_f64().unwrap()).abs() < 1e-9);
    for jt in truth["six_receiver"]["joints"].as_array().unwrap() {
        let name = jt["name"].as_str().unwrap();
        let limit = if name.starts_with("thumb.") { 4.0 } else { 3.0 };
        assert!(jt["rms_mm"].as_f64().unwrap() <= limit, "{jt}");
    }
    let pinch = truth["pinch"].as_array().unwrap();
    assert_eq!(pinch.len(), 1);
    let p = &pinch[0];
    assert_eq!(p["finger"], "index");
    assert!(p["frames"].as_u64().unwrap() >= 720, "{p}");
    assert!(p["error_rms_mm"].as_f64().unwrap() <= 3.0, "{p}");
    let table = String::from_utf8(run_ok(&["evaluate", s(&hand)]).stdout).unwrap();
    for heading in [
        "Thumb CMC axes vs truth",
        "Pinch vs truth",
        "== thumb pass ==",
    ] {
        assert!(table.contains(heading), "{heading}\n{table}");
    }
}

/// The hand study with the thumb: HAND.md's seven figures, each counting its units
/// (one hand: two CMC axes, the thumb's three joints, the index's three, one finger's
/// pinch), the worst never below the mean.
#[test]
fn the_hand_study_with_the_thumb_has_every_target_figure() {
    let j = json_of(&[
        "evaluate",
        "--subjects",
        "1",
        "--hand",
        "right",
        "--digits",
        "thumb,index",
        "--realism",
        "basic",
        "--json",
    ]);
    let sessions = j["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 1);
    assert!(sessions[0]["figures"].is_object(), "{}", sessions[0]);
    let summary = j["summary"].as_array().unwrap();
    let n: Vec<(&str, u64)> = summary
        .iter()
        .map(|l| (l["figure"].as_str().unwrap(), l["n"].as_u64().unwrap()))
        .collect();
    assert_eq!(
        n,
        [
            ("thumb CMC flexion axis, direction", 1),
            ("thumb CMC flexion axis, place", 1),
            ("thumb CMC abduction axis, direction", 1),
            ("thumb CMC abduction axis, place", 1),
            ("six-receiver finger MP/PIP/DIP, RMS", 3),
            ("six-receiver thumb CMC/MP/IP, RMS", 3),
            ("pinch thumb tip to fingertip at contact, RMS error", 1),
        ]
    );
    for l in summary {
        assert!(
            l["worst"].as_f64().unwrap() >= l["mean"].as_f64().unwrap(),
            "{l}"
        );
    }
}
