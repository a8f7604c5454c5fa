//! `build_model` on simulated subjects against their ground truth (`metrics::tolerances`).
//!
//! Where the tolerances come from. The simulator adds (a) Gaussian noise, 0.05 mm and
//! 0.05° per receiver reading, and (b) a soft-tissue artefact (STA) on the proximal and
//! middle receivers that grows with flexion to 0.3-1 mm of slide and 0.3-1° of turn.
//! - Noise-free, every centre, length and hinge axis is exact (1e-6), the MP flexion
//!   axis too (its expansion about the reference posture holds a pure hinge exactly and
//!   the coupled abduction to third order).
//! - Noise alone: the plain SCoRE centre averages it out to ~0.01 mm over ~4800 grasp
//!   frames. The drifting-offset centre (`joint::score_with_drift`) pays for the STA
//!   model with variance: a drift is told from a centre offset only by the curvature of
//!   the centre's path, so noise alone moves the centres by up to ~0.1 mm (measured:
//!   0.06 MP, 0.08 PIP, 0.10 DIP on these 25). Axes stay at hundredths of a degree.
//!   Checked against `tolerances::NOISE_ONLY` and 0.2 mm.
//! - Noise and STA: the STA is modelled to first order (each sliding receiver's offset
//!   linear in the joint angle, `model::drifting_receivers`), so centres and lengths meet
//!   the tolerances (measured worst: 0.08 MP, 0.43 PIP, 0.18 DIP, 0.48 mm length). Its turn is not separable from the joint's
//!   own rotation: a receiver turning by `w` at full flexion `θ_f` as the joint turns
//!   about `a` makes the relative rotation turn about `a + w/θ_f` (to first order), a
//!   hinge as good as the true one. It tilts a hinge axis by up to |w|/θ_f per sliding
//!   receiver, in radians: the PIP has two (the proximal's turn is spread over MP + PIP
//!   flexion, the middle's over PIP + DIP, so per radian of PIP each is ≤ 1°/84°), up to
//!   2 × 0.68° = 1.4°; the DIP has one (≤ 1°/49°, the smallest DIP peak), up to 1.2°. The
//!   hinge-axis bounds with STA are therefore the identifiability bound's, 1.5° PIP and
//!   1.25° DIP (`metrics::tolerances::WITH_ARTEFACT`), and the subjects over the 1.0° of
//!   noise alone are printed.
//! - MP is not a hinge: the simulator couples 1.5-3.5° of abduction (quadratic in the
//!   flexion) to it. The MP axis is the flexion axis at the reference posture
//!   (`joint::flexion_axis_at_reference`), which is what `truth.json` holds (the pure
//!   flexion axis, the instantaneous axis at zero flexion): the 3° of the tolerances holds.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use phalanx_core::metrics::tolerances::{self, TruthTolerances};
use phalanx_core::metrics::{ModelTruthErrors, evaluate, truth_errors};
use phalanx_core::model::{AxesKind, AxisMethod, BuildOptions, ModelError, build_model_report};
use phalanx_core::sample::Hand;
use phalanx_synth::{SimConfig, SimulatedSession, Subject, simulate_session};

fn simulate(subject: &Subject, config: &SimConfig) -> SimulatedSession {
    simulate_session(subject, config)
}

fn errors(s: &SimulatedSession, method: AxisMethod) -> ModelTruthErrors {
    let options = BuildOptions {
        axis_method: method,
        ..BuildOptions::default()
    };
    let (model, q) = build_model_report(&s.capture, &options)
        .unwrap_or_else(|e| panic!("{}: {e}", s.capture.meta.subject));
    for j in [&q.joints.mp, &q.joints.pip, &q.joints.dip] {
        assert_eq!(j.cycles.len(), 10, "{}: cycles", s.capture.meta.subject);
    }
    truth_errors(&model, &q, &s.truth, &s.truth_joints, &s.capture.grasp)
}

fn report(name: &str, e: &ModelTruthErrors) -> String {
    format!(
        "{name:>8}  centre mp {:.3} pip {:.3} dip {:.3} tip {:.3} | axis mp {:.3} pip {:.3} dip {:.3} | len {:+.3} {:+.3} {:+.3} | stylus {:.3}",
        e.centre_mm.mp,
        e.centre_mm.pip,
        e.centre_mm.dip,
        e.tip_mm,
        e.axis_deg.mp,
        e.axis_deg.pip,
        e.axis_deg.dip,
        e.length_mm[0],
        e.length_mm[1],
        e.length_mm[2],
        e.stylus_tip_mm
    )
}

/// The five presets and twenty random subjects, each with its own simulation seed.
fn subjects() -> Vec<(String, Subject, u64)> {
    let mut v: Vec<(String, Subject, u64)> = ["A", "B", "C", "D", "E"]
        .iter()
        .map(|id| ((*id).to_owned(), Subject::preset(id).unwrap(), 0))
        .collect();
    for seed in 100..120u64 {
        v.push((format!("seed{seed}"), Subject::random(seed), seed));
    }
    v
}

fn check(name: &str, e: &ModelTruthErrors, b: &TruthTolerances) {
    let line = report(name, e);
    let over = b.exceeded(e);
    assert!(over.is_empty(), "{line}: {over:?}");
    assert!(
        e.axis_sign_right.mp && e.axis_sign_right.pip && e.axis_sign_right.dip,
        "{line}"
    );
}

#[test]
fn noise_only_meets_the_issue_tolerances() {
    let b = tolerances::NOISE_ONLY;
    for (name, subject, seed) in subjects() {
        let config = SimConfig {
            soft_tissue: 0.0,
            seed,
            ..SimConfig::default()
        };
        let e = errors(&simulate(&subject, &config), AxisMethod::Sara);
        check(&name, &e, &b);
        // Far inside: about a tenth of a millimetre for the centres, hundredths of a
        // degree for the hinge axes (module docs).
        assert!(
            e.centre_mm.mp < 0.2
                && e.centre_mm.pip < 0.2
                && e.centre_mm.dip < 0.2
                && e.axis_deg.pip < 0.1
                && e.axis_deg.dip < 0.1,
            "{}",
            report(&name, &e)
        );
    }
}

#[test]
fn default_noise_and_artefact_stay_within_the_artefact_bounds() {
    // The artefact's turn, not separable from the joint's rotation (module docs): the
    // hinge axes within the identifiability bound.
    let b = tolerances::WITH_ARTEFACT;
    let mut over_issue = Vec::new();
    for (name, subject, seed) in subjects() {
        let s = simulate(
            &subject,
            &SimConfig {
                seed,
                ..SimConfig::default()
            },
        );
        let e = errors(&s, AxisMethod::Sara);
        check(&name, &e, &b);
        if !tolerances::NOISE_ONLY.exceeded(&e).is_empty() {
            over_issue.push(report(&name, &e));
        }
    }
    println!(
        "hinge axes over the 1.0° of noise alone (the artefact's turn):\n{}",
        over_issue.join("\n")
    );
}

#[test]
fn noise_free_is_exact() {
    for (name, subject, seed) in subjects().into_iter().step_by(3) {
        let s = simulate(
            &subject,
            &SimConfig {
                seed,
                ..SimConfig::noiseless()
            },
        );
        let e = errors(&s, AxisMethod::Sara);
        let line = report(&name, &e);
        assert!(
            e.centre_mm.mp < 1e-6 && e.centre_mm.pip < 1e-6 && e.centre_mm.dip < 1e-6,
            "{line}"
        );
        assert!(e.tip_mm < 1e-6, "{line}");
        assert!(e.length_mm.iter().all(|l| l.abs() < 1e-6), "{line}");
        assert!(e.axis_deg.pip < 1e-6 && e.axis_deg.dip < 1e-6, "{line}");
        assert!(e.axis_deg.mp < 0.05, "{line}");
        assert!(e.stylus_tip_mm < 1e-6, "{line}");
        // The line fit is undefined on exact data: the model says so and uses SARA.
        let (_, q) = build_model_report(
            &s.capture,
            &BuildOptions {
                axis_method: AxisMethod::Thesis,
                ..BuildOptions::default()
            },
        )
        .unwrap();
        assert_eq!(q.joints.pip.axis_method_used, AxisMethod::Sara, "{name}");
        assert!(q.joints.pip.thesis_axis_error.is_some(), "{name}");
    }
}

#[test]
fn left_hands_get_flexion_axes_too() {
    for (name, subject, seed) in subjects().into_iter().step_by(4) {
        let config = SimConfig {
            hand: Hand::Left,
            seed,
            ..SimConfig::default()
        };
        let s = simulate(&subject, &config);
        assert_eq!(s.capture.meta.hand, Hand::Left);
        let e = errors(&s, AxisMethod::Sara);
        assert!(
            e.axis_sign_right.mp && e.axis_sign_right.pip && e.axis_sign_right.dip,
            "{}",
            report(&name, &e)
        );
        assert!(
            e.axis_deg.pip < tolerances::PIP_AXIS_BOUND_DEG && e.centre_mm.dip < 1.5,
            "{}",
            report(&name, &e)
        );
    }
}

/// Thesis 4-2-3: the user-axis fingertip at maximal flexion at most half the orthogonal
/// model's on every subject whose PIP or DIP axis is tilted 5° or more; and the
/// SARA-versus-line-fit table.
#[test]
fn user_axes_beat_orthogonal_axes_and_sara_versus_line_fit() {
    println!(
        "subject   tilt pip/dip [deg]  tip user / ortho [mm] (middle receiver's drift taken out, no STA)   axis err pip/dip sara | thesis [deg]   centre-to-axis dip sara | thesis [mm]"
    );
    let mut sara_total = 0.0;
    let mut thesis_total = 0.0;
    let mut tilted = 0;
    let mut not_halved = Vec::new();
    let mut below_floor = Vec::new();
    for (name, subject, seed) in subjects() {
        let s = simulate(
            &subject,
            &SimConfig {
                seed,
                ..SimConfig::default()
            },
        );
        let eval = evaluate(
            &s.capture,
            Some((&s.truth, s.truth_joints.as_slice())),
            &BuildOptions::default(),
        )
        .unwrap();
        let (_, ortho) = build_model_report(
            &s.capture,
            &BuildOptions {
                axes: AxesKind::Orthogonal,
                ..BuildOptions::default()
            },
        )
        .unwrap();
        let normal = ortho.sagittal_plane.normal;
        let tilt_pip = s.truth.axes.pip.angle(&normal).to_degrees();
        let tilt_dip = s.truth.axes.dip.angle(&normal).to_degrees();
        // The same subject without the artefact: the comparison of the axes alone.
        let clean = simulate(
            &subject,
            &SimConfig {
                seed,
                soft_tissue: 0.0,
                ..SimConfig::default()
            },
        );
        let clean_eval = evaluate(&clean.capture, None, &BuildOptions::default()).unwrap();
        let (user_drift, ortho_drift) = (
            eval.fingertip_user_drift_mm.unwrap(),
            eval.fingertip_orthogonal_drift_mm.unwrap(),
        );
        if tilt_pip >= 5.0 || tilt_dip >= 5.0 {
            // The comparison is only meaningful where the orthogonal model's error stands
            // clear of the user model's own floor (0.09-0.15 mm measured here, noise
            // through the DIP twist): halving needs 0.3 mm or more. A tilt about the
            // bone's own direction barely moves the fingertip.
            if clean_eval.fingertip_orthogonal_mm.mean < 0.3 {
                below_floor.push(name.clone());
            } else {
                tilted += 1;
                assert!(
                    clean_eval.fingertip_user_mm.mean
                        <= 0.5 * clean_eval.fingertip_orthogonal_mm.mean,
                    "{name} (no artefact): user {} vs orthogonal {}",
                    clean_eval.fingertip_user_mm,
                    clean_eval.fingertip_orthogonal_mm
                );
                // With the artefact, the thesis's figure carries the middle receiver's
                // slide at full flexion (up to ~1 mm, which the orthogonal model's tilt
                // error may even cancel): only reported. With that slide taken out as the
                // DIP solve measured it, the halving holds with the artefact too.
                assert!(
                    user_drift.mean <= 0.5 * ortho_drift.mean,
                    "{name} (artefact, drift taken out): user {user_drift} vs orthogonal {ortho_drift}"
                );
                if eval.fingertip_user_mm.mean > 0.5 * eval.fingertip_orthogonal_mm.mean {
                    not_halved.push(name.clone());
                }
            }
        }
        let [sara, thesis] = [&eval.methods[0], &eval.methods[1]];
        assert!(sara.defined && thesis.defined, "{name}");
        let (st, tt) = (sara.truth.as_ref().unwrap(), thesis.truth.as_ref().unwrap());
        sara_total += st.axis_deg.pip + st.axis_deg.dip;
        thesis_total += tt.axis_deg.pip + tt.axis_deg.dip;
        println!(
            "{name:<8}  {tilt_pip:>5.1} / {tilt_dip:>5.1}      {:>5.2} / {:>5.2} (drift out {:.2} / {:.2}, no STA {:.2} / {:.2})   {:.2}/{:.2} | {:.2}/{:.2}                {:.3} | {:.3}",
            eval.fingertip_user_mm.mean,
            eval.fingertip_orthogonal_mm.mean,
            user_drift.mean,
            ortho_drift.mean,
            clean_eval.fingertip_user_mm.mean,
            clean_eval.fingertip_orthogonal_mm.mean,
            st.axis_deg.pip,
            st.axis_deg.dip,
            tt.axis_deg.pip,
            tt.axis_deg.dip,
            sara.centre_to_axis_mm.dip.mean,
            thesis.centre_to_axis_mm.dip.mean,
        );
    }
    let n = subjects().len() as f64 * 2.0;
    println!(
        "mean PIP/DIP axis error: SARA {:.3}°, line fit {:.3}°",
        sara_total / n,
        thesis_total / n
    );
    println!(
        "tilted subjects {tilted} (and {below_floor:?} whose orthogonal error is below 0.3 mm); thesis figure with the artefact not halved: {not_halved:?}"
    );
    assert!(tilted >= 5);
}

#[test]
fn degenerate_simulated_sessions_say_what_to_redo() {
    let subject = Subject::preset("B").unwrap();
    let config = SimConfig {
        rate_hz: 120.0,
        ..SimConfig::default()
    };
    let base = simulate(&subject, &config).capture;
    let build = |c: &phalanx_core::capture::Capture| {
        build_model_report(c, &BuildOptions::default()).map(|_| ())
    };

    let two = simulate(
        &subject,
        &SimConfig {
            grasp_cycles: 2,
            ..config.clone()
        },
    )
    .capture;
    let err = build(&two).unwrap_err();
    assert!(matches!(err, ModelError::Cycles(_)), "{err}");

    let mut still = base.clone();
    still.grasp = base.reference.iter().cycle().take(2400).cloned().collect();
    let err = build(&still).unwrap_err();
    assert!(err.to_string().contains("grasp.csv"), "{err}");

    let mut absent = base.clone();
    let middle = base
        .meta
        .stations
        .station(phalanx_core::sample::Segment::Middle)
        .unwrap();
    for f in &mut absent.grasp {
        f.samples.retain(|s| s.station != middle);
    }
    let err = build(&absent).unwrap_err();
    assert!(matches!(err, ModelError::StationAbsent { .. }), "{err}");

    let mut no_tip = base.clone();
    no_tip.landmarks.retain(|l| l.label != "tip");
    let err = build(&no_tip).unwrap_err();
    assert!(matches!(err, ModelError::MissingLandmark { .. }), "{err}");

    let mut rigid = base.clone();
    let first = base.stylus_pivot[0].clone();
    rigid.stylus_pivot = vec![first; 500];
    let err = build(&rigid).unwrap_err();
    assert!(err.to_string().contains("swing"), "{err}");
}
