//! The default model build against plain SCoRE + SARA and against the drifting-offset
//! centres everywhere, on easy and on realistic data, both hands (`model::choose_estimators`: never worse than plain SCoRE + SARA).
//!
//! What is asserted, and why:
//! - On every session the default's worst centre error is within [`MARGIN_MM`] of the
//!   better of the two candidates' worst, and never a centimetre. The default chooses
//!   from the data (`model::choose_estimators`), which cannot tell a linear skin slide
//!   from the part of the tracker's systematic error that is linear in the angle: where
//!   the stylus pivot shows a systematic error it takes plain SCoRE everywhere, and can
//!   then lose to the drifting offset by what plain SCoRE's artefact bias is, the slide
//!   at the grasp's mean angle. The `thesis` preset's largest full-grasp slide is 5 mm
//!   (3 mm per 90° over MP + PIP, about 150°), its value at the mean angle about half of
//!   that; 3 mm allows for the cycle-to-cycle part. The drifting offset forced on the same
//!   data is up to 35 mm off (the 40-session study).
//! - On the basic simulator (white noise, no systematic error) the drifting offset is
//!   better at every joint (`model_synth`): the default must take it there.
//! - On the `thesis` preset the stylus pivot shows the Liberty's systematic error, and the
//!   default says so in `quality.selection`.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use phalanx_core::metrics::truth_errors;
use phalanx_core::model::{BuildOptions, CentreMethod, SelectionReason, build_model_report};
use phalanx_core::sample::Hand;
use phalanx_synth::{Realism, SimConfig, SimulatedSession, Subject, simulate_session};

/// How much worse than the better candidate the default may be, mm (module docs).
const MARGIN_MM: f64 = 3.0;

fn worst_centre_mm(s: &SimulatedSession, options: &BuildOptions) -> (f64, BuildOutcome) {
    let (model, q) = build_model_report(&s.capture, options)
        .unwrap_or_else(|e| panic!("{} ({}): {e}", s.capture.meta.subject, s.capture.meta.hand));
    let e = truth_errors(&model, &q, &s.truth, &s.truth_joints, &s.capture.grasp);
    let worst = [e.centre_mm.mp, e.centre_mm.pip, e.centre_mm.dip]
        .into_iter()
        .fold(0.0, f64::max);
    (worst, BuildOutcome { quality: q })
}

struct BuildOutcome {
    quality: phalanx_core::model::ModelQuality,
}

fn sessions() -> Vec<(Realism, SimulatedSession)> {
    let mut out = Vec::new();
    let mut add = |realism: Realism, subject: Subject, seed: u64, hand: Hand| {
        let config = realism.config(SimConfig {
            seed,
            hand,
            rate_hz: 60.0,
            two_receiver_s: 2.0,
            ..SimConfig::default()
        });
        out.push((realism, simulate_session(&subject, &config)));
    };
    for (k, id) in ["A", "B", "C", "D", "E"].iter().enumerate() {
        let hand = if k % 2 == 0 { Hand::Right } else { Hand::Left };
        for realism in [Realism::Basic, Realism::Thesis] {
            add(realism, realism.subject(id, 0), k as u64 + 1, hand);
        }
    }
    for seed in [301u64, 302, 303] {
        for hand in [Hand::Right, Hand::Left] {
            add(
                Realism::Thesis,
                Realism::Thesis.subject("r", seed),
                seed,
                hand,
            );
        }
    }
    for seed in [401u64, 402] {
        add(Realism::Basic, Subject::random(seed), seed, Hand::Left);
    }
    out
}

#[test]
fn the_default_is_never_much_worse_than_the_better_candidate() {
    let plain = BuildOptions {
        artefact_drift: false,
        mp_reference_axis: false,
        choose_centres_from_data: false,
        choose_mp_axis_from_data: false,
        ..BuildOptions::default()
    };
    let drift = BuildOptions {
        choose_centres_from_data: false,
        ..BuildOptions::default()
    };
    let mut lines = Vec::new();
    let mut failures = Vec::new();
    for (realism, s) in sessions() {
        let name = format!(
            "{} {} ({})",
            realism, s.capture.meta.subject, s.capture.meta.hand
        );
        let (p, _) = worst_centre_mm(&s, &plain);
        let (d, _) = worst_centre_mm(&s, &drift);
        let (a, outcome) = worst_centre_mm(&s, &BuildOptions::default());
        let sel = outcome.quality.selection.clone().unwrap();
        let chosen = [sel.centre.mp, sel.centre.pip, sel.centre.dip].map(CentreMethod::name);
        let line = format!(
            "{name:<22} worst centre: plain {p:.2}  drift {d:.2}  default {a:.2} mm  {chosen:?}"
        );
        if a > p.min(d) + MARGIN_MM || a >= 10.0 {
            failures.push(line.clone());
        }
        assert!(sel.from_data && !sel.reasons.is_empty(), "{line}");
        match realism {
            Realism::Basic => assert!(
                [sel.centre.mp, sel.centre.pip, sel.centre.dip]
                    .iter()
                    .all(|c| *c == CentreMethod::Drift),
                "{line}: {:?}",
                sel.reasons
            ),
            Realism::Thesis => assert!(
                sel.reasons
                    .iter()
                    .any(|r| matches!(r.made(), Some(SelectionReason::TrackerError { .. }))),
                "{line}: {:?}",
                sel.reasons
            ),
        }
        lines.push(line);
    }
    println!("{}", lines.join("\n"));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// `quality.selection` and the length warnings reach model.json.
#[test]
fn the_choice_is_in_model_json() {
    let s = simulate_session(
        &Subject::preset("C").unwrap(),
        &SimConfig {
            rate_hz: 60.0,
            two_receiver_s: 1.0,
            ..SimConfig::default()
        },
    );
    let (model, _) = build_model_report(&s.capture, &BuildOptions::default()).unwrap();
    let json: serde_json::Value = serde_json::from_str(&model.to_json().unwrap()).unwrap();
    let sel = &json["quality"]["selection"];
    assert_eq!(sel["centre"]["pip"], "drift", "{sel}");
    assert_eq!(sel["mp_axis"], "reference", "{sel}");
    assert!(sel["reasons"].as_array().unwrap().len() >= 3, "{sel}");
    assert_eq!(
        json["quality"]["length_warnings"].as_array().unwrap().len(),
        0
    );
    let back = phalanx_core::model::FingerModel::from_json(&model.to_json().unwrap()).unwrap();
    assert_eq!(back.quality.selection, model.quality.selection);
}
