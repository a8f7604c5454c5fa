//! `phalanx evaluate`: both models and the thesis-style tables (METHODS §10); with
//! `truth.json`, the errors against the truth too. A session with the target task
//! (`target_N` landmarks and `trials/targets.csv`) also gets the fingertip-versus-notch
//! table of thesis 4-2-4 (`phalanx_core::metrics::targets`) and a `targets` object in
//! the JSON. A hand session folder gets every pass's tables and the hand's figures
//! ([`hand`]); `--subjects N --digits …` a study of simulated hands ([`hand_study`]).

pub mod hand;
mod hand_study;
mod hand_truth;

use crate::evaluate_ik::evaluate_ik;
use anyhow::Context as _;
use phalanx_core::capture::{Capture, Truth, TruthRecording};
use phalanx_core::metrics::evaluate;
use phalanx_core::metrics::targets::{TargetEvaluation, TargetOptions, evaluate_targets};
use phalanx_core::model::{AxesKind, AxisMethod, BuildOptions, build_model};
use std::path::PathBuf;

/// Arguments of `phalanx evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The session folder (or, instead, `--subjects N` for a study of simulated ones).
    #[arg(required_unless_present = "subjects")]
    pub session: Option<PathBuf>,
    /// Instead of a session: simulate this many subjects (each with both hands unless
    /// `--hand` says one) and print the thesis's figures by the thesis's method and by
    /// ours, and every method against the truth (`phalanx_synth::study`).
    #[arg(long, conflicts_with = "session")]
    pub subjects: Option<usize>,
    /// The study's realism: `thesis` (as hard as the thesis's sessions) or `basic`.
    #[arg(long, default_value = "thesis")]
    pub realism: phalanx_synth::Realism,
    /// The study's hands: `both`, `right` or `left`.
    #[arg(long, default_value = "both")]
    pub hand: String,
    /// The study's device rate, Hz.
    #[arg(long, default_value_t = 240.0)]
    pub rate: f64,
    /// The study's first seed (subject k has seed + k).
    #[arg(long = "first-seed", default_value_t = 1000)]
    pub first_seed: u64,
    /// The study's digits: `all`, or names such as `thumb,index,middle`. Without it the
    /// study simulates the index finger alone (the thesis's study); with it, whole
    /// hands (`phalanx_synth::hand`) and HAND.md's figures.
    #[arg(long, requires = "subjects")]
    pub digits: Option<String>,
    /// Print the figures as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Axis method of the user model.
    #[arg(long = "axis-method", value_enum, default_value = "sara")]
    pub axis_method: crate::model::AxisMethodArg,
    /// Centre and MP-axis estimators.
    #[command(flatten)]
    pub estimator: crate::model::EstimatorArgs,
}

/// Everything `phalanx evaluate` prints, for one session.
pub struct Report {
    /// Chapter 4's figures (both models).
    pub eval: phalanx_core::metrics::Evaluation,
    /// Chapter 5's (both IK methods).
    pub ik: crate::evaluate_ik::IkEvaluation,
    /// Thesis 4-2-4 (fingertip against the target notches), when the session has the task.
    pub targets: Option<TargetEvaluation>,
}

impl Report {
    /// The `--json` document: chapter 4's figures, with `ik` and, for a session with
    /// the target task, `targets` added.
    pub fn to_json(&self) -> anyhow::Result<serde_json::Value> {
        let mut value = serde_json::to_value(&self.eval)?;
        if let Some(obj) = value.as_object_mut() {
            obj.insert("ik".to_owned(), self.ik.to_json());
            if let Some(t) = &self.targets {
                obj.insert("targets".to_owned(), serde_json::to_value(t)?);
            }
        }
        Ok(value)
    }

    /// The tables, in the thesis's order.
    pub fn to_table(&self) -> String {
        let mut s = self.eval.to_table();
        s.push('\n');
        s.push_str(&self.ik.to_table());
        if let Some(t) = &self.targets {
            s.push('\n');
            s.push_str(&t.to_table());
        }
        s
    }
}

/// Computes the report of a read session (`name` labels the errors).
pub fn report(
    name: &str,
    capture: &Capture,
    truth: Option<&(Truth, Vec<TruthRecording>)>,
    options: &BuildOptions,
) -> anyhow::Result<Report> {
    let eval = evaluate(capture, truth.map(|(t, r)| (t, r.as_slice())), options)
        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    // Chapter 5: the thesis IK runs on the orthogonal-axis model, user-axis on the user model.
    let build = |axes| {
        build_model(capture, &BuildOptions { axes, ..*options })
            .map_err(|e| anyhow::anyhow!("{name}: {e}"))
    };
    let user = build(AxesKind::User)?;
    let orthogonal = build(AxesKind::Orthogonal)?;
    let recordings = truth.map(|(_, r)| r.as_slice());
    let ik = evaluate_ik(capture, &user, &orthogonal, recordings)?;
    // Thesis 4-2-4. A session without the task has none; a broken one loses only this
    // table, not the figures above.
    let targets = evaluate_targets(
        capture,
        &user,
        &orthogonal,
        recordings,
        &TargetOptions::default(),
    )
    .unwrap_or_else(|e| {
        eprintln!("phalanx: warning: {name}: no target evaluation: {e}");
        None
    });
    Ok(Report { eval, ik, targets })
}

/// Runs the `--subjects N` study.
fn run_study(args: &Args, subjects: usize, options: BuildOptions) -> anyhow::Result<()> {
    use phalanx_core::sample::Hand;
    use phalanx_synth::study::{StudyOptions, run_study};
    let hands = match args.hand.as_str() {
        "both" => vec![Hand::Right, Hand::Left],
        other => vec![
            other
                .parse::<Hand>()
                .map_err(|e| anyhow::anyhow!("--hand: {e} (or both)"))?,
        ],
    };
    if !(args.rate.is_finite() && args.rate > 0.0) {
        anyhow::bail!("--rate {} is not a positive number", args.rate);
    }
    if let Some(digits) = &args.digits {
        let digits = crate::simulate::parse_digits(digits).context("--digits")?;
        return run_hand_study(args, subjects, hands, digits, options);
    }
    let study_options = StudyOptions {
        subjects,
        realism: args.realism,
        hands,
        first_seed: args.first_seed,
        rate_hz: args.rate,
        keep_every: 1,
        build: options,
    };
    let progress = study_progress(
        subjects * study_options.hands.len(),
        "simulating and evaluating",
    );
    let study = run_study(&study_options, |_| progress.inc(1))?;
    progress.finish_and_clear();
    print_study(args.json, &study, || study.to_table())
}

/// The progress bar of a study of `total` sessions.
fn study_progress(total: usize, message: &'static str) -> indicatif::ProgressBar {
    let progress = indicatif::ProgressBar::new(total as u64).with_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} [{bar:20}] {pos}/{len}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    progress.set_message(message);
    progress
}

/// Prints a study as JSON or as its tables.
fn print_study(
    json: bool,
    study: &impl serde::Serialize,
    table: impl FnOnce() -> String,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(study)?);
    } else {
        print!("{}", table());
    }
    Ok(())
}

/// Runs the `--subjects N --digits …` study of whole hands.
fn run_hand_study(
    args: &Args,
    subjects: usize,
    hands: Vec<phalanx_core::sample::Hand>,
    digits: Vec<phalanx_core::digit::Digit>,
    options: BuildOptions,
) -> anyhow::Result<()> {
    let study_options = hand_study::HandStudyOptions {
        subjects,
        realism: args.realism,
        hands,
        first_seed: args.first_seed,
        rate_hz: args.rate,
        digits,
        build: phalanx_core::hand::HandBuildOptions {
            finger: options,
            ..phalanx_core::hand::HandBuildOptions::default()
        },
    };
    let progress = study_progress(
        subjects * study_options.hands.len(),
        "simulating and evaluating hands",
    );
    let study = hand_study::run_hand_study(&study_options, || progress.inc(1));
    progress.finish_and_clear();
    print_study(args.json, &study, || study.to_table())
}

/// Runs `phalanx evaluate`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let options = args.estimator.apply(BuildOptions {
        axis_method: match args.axis_method {
            crate::model::AxisMethodArg::Sara => AxisMethod::Sara,
            crate::model::AxisMethodArg::Thesis => AxisMethod::Thesis,
        },
        ..BuildOptions::default()
    });
    let session = match (&args.session, args.subjects) {
        (_, Some(n)) => return run_study(args, n, options),
        (Some(session), None) => session,
        (None, None) => anyhow::bail!("give a session folder or --subjects N"),
    };
    if phalanx_session::hand::is_hand_folder(session) {
        let report = hand::hand_report(session, &options)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&report.to_json()?)?);
        } else {
            print!("{}", report.to_table());
        }
        return Ok(());
    }
    let capture = crate::model::read_capture(session)?;
    let truth = phalanx_session::read_truth(session)?;
    let name = session.display().to_string();
    let report = report(&name, &capture, truth.as_ref(), &options)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report.to_json()?)?);
    } else {
        print!("{}", report.to_table());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    // Test code: a failed unwrap is a failed test.
    #![allow(clippy::unwrap_used)]

    use phalanx_core::metrics::evaluate;
    use phalanx_core::model::BuildOptions;
    use std::path::Path;

    /// The model's tolerances (`metrics::tolerances`) on the five sessions under `data/` (stored at 30 frames a second, B with
    /// hyperextension), default estimators, against their truth. The figures are
    /// those, except the PIP and DIP axes: the receivers' soft-tissue turn is not
    /// separable from the joint's own rotation and tilts a hinge axis by up to 1.4°
    /// (PIP) and 1.2° (DIP); see `crates/core/tests/model_synth.rs` for the derivation.
    #[test]
    fn data_sessions_meet_the_issue_figures() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
        for id in ["A", "B", "C", "D", "E"] {
            let dir = data.join(id);
            let capture = crate::model::read_capture(&dir).unwrap();
            let (truth, recordings) = phalanx_session::read_truth(&dir).unwrap().unwrap();
            let eval = evaluate(
                &capture,
                Some((&truth, recordings.as_slice())),
                &BuildOptions::default(),
            )
            .unwrap();
            let e = eval.truth.as_ref().unwrap();
            let line = format!("{id}: {e:?}");
            println!("{line}");
            assert!(e.centre_mm.pip <= 1.0 && e.centre_mm.dip <= 1.0, "{line}");
            assert!(e.centre_mm.mp <= 1.5, "{line}");
            assert!(e.axis_deg.mp <= 3.0, "{line}");
            assert!(e.axis_deg.pip <= 1.5 && e.axis_deg.dip <= 1.5, "{line}");
            assert!(e.length_mm.iter().all(|l| l.abs() <= 0.8), "{line}");
            assert!(e.stylus_tip_mm <= 0.2, "{line}");
            assert!(
                e.axis_sign_right.mp && e.axis_sign_right.pip && e.axis_sign_right.dip,
                "{line}"
            );
            let c = &eval.cycles;
            assert!(
                c.mp == 10 && c.pip == 10 && c.dip == 10,
                "{id}: cycles {c:?}"
            );
            // Thesis 4-2-3 on the tilted subjects (B, D, E: 6-12°), the middle receiver's
            // drift taken out (the thesis's own figure carries its slide at full flexion).
            if ["B", "D", "E"].contains(&id) {
                let (u, o) = (
                    eval.fingertip_user_drift_mm.unwrap(),
                    eval.fingertip_orthogonal_drift_mm.unwrap(),
                );
                assert!(
                    u.mean <= 0.5 * o.mean,
                    "{id}: fingertip user {u} vs orthogonal {o}"
                );
            }
        }
    }
}

#[cfg(test)]
mod realistic_tests {
    // Test code: a failed unwrap is a failed test.
    #![allow(clippy::unwrap_used)]

    use phalanx_core::metrics::truth_errors;
    use phalanx_core::model::{BuildOptions, CentreMethod, build_model_report};
    use std::path::Path;

    /// `data/F` is the `thesis` realism preset (the Liberty's systematic error at its
    /// published accuracy, data/README.md): its stylus pivot shows it (the residual well
    /// above the thesis's 0.5 (0.3) mm lower bound, and above its own noise floor), so the
    /// default build takes plain SCoRE at every joint and says why; its centres are then
    /// within what plain SCoRE gets on that preset (the 40-session study: worst 9.3 mm,
    /// mean 3-4 mm), never the drifting offset's centimetre.
    #[test]
    fn data_f_is_realistic_and_the_default_says_why_it_takes_plain_score() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/F");
        let capture = crate::model::read_capture(&dir).unwrap();
        let (truth, recordings) = phalanx_session::read_truth(&dir).unwrap().unwrap();
        let (model, q) = build_model_report(&capture, &BuildOptions::default()).unwrap();
        assert!(q.pivot.systematic_mm() > 0.2, "{:?}", q.pivot);
        let sel = q.selection.as_ref().unwrap();
        for c in [sel.centre.mp, sel.centre.pip, sel.centre.dip] {
            assert_eq!(c, CentreMethod::Chain, "{:?}", sel.reasons);
        }
        assert!(
            matches!(
                sel.reasons[0].made(),
                Some(phalanx_core::model::SelectionReason::TrackerError { .. })
            ),
            "{:?}",
            sel.reasons
        );
        let e = truth_errors(&model, &q, &truth, &recordings, &capture.grasp);
        println!("F: {e:?}");
        for c in [e.centre_mm.mp, e.centre_mm.pip, e.centre_mm.dip] {
            assert!(c < 10.0, "{e:?}");
        }
    }
}

#[cfg(test)]
mod target_tests {
    // Test code: a failed unwrap is a failed test.
    #![allow(clippy::unwrap_used)]

    use super::report;
    use phalanx_core::model::BuildOptions;
    use phalanx_synth::{SimConfig, Subject, simulate_session};
    use std::path::Path;

    /// Thesis 4-2-4 on the five sessions under `data/` (30 frames a second, no dropouts),
    /// through what `phalanx evaluate` prints, against `truth/targets.joints.csv`. The
    /// bounds are those of `crates/core/tests/targets.rs` (derived there from the
    /// simulated noise and artefact): every notch held for 80-100 % of its 1.5 s; the
    /// true tip within the stylus calibration error `e_q` (+ 0.05 mm of averaged noise)
    /// of the notch; the distal receiver's fingertip within 0.1 + 2 e_q + 0.05 mm; the
    /// user model's within 2.5 mm; the IK's the distal receiver's; user-axis better than
    /// orthogonal on D and E.
    #[test]
    fn data_sessions_score_the_target_task() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
        for id in ["A", "B", "C", "D", "E"] {
            let dir = data.join(id);
            let capture = crate::model::read_capture(&dir).unwrap();
            let truth = phalanx_session::read_truth(&dir).unwrap().unwrap();
            let r = report(id, &capture, Some(&truth), &BuildOptions::default()).unwrap();
            let table = r.to_table();
            assert!(
                table.contains("Fingertip vs target positions (thesis 4-2-4"),
                "{table}"
            );
            let json = r.to_json().unwrap();
            assert!(json["ik"].is_object() && json["subject"] == id);
            let t = r.targets.as_ref().unwrap();
            assert_eq!(json["targets"]["notches"].as_array().unwrap().len(), 6);
            println!("{id}\n{}", t.to_table());
            let e_q = r.eval.truth.as_ref().unwrap().stylus_tip_mm;
            assert_eq!(t.notches.len(), 6);
            for n in &t.notches {
                let d = &n.distance_mm;
                let line = format!("{id} {}: {d:?}, truth {:?}", n.label, n.truth_mm);
                assert!(
                    n.frames_held >= 36 && n.frames_held <= 47,
                    "{line}: {} frames",
                    n.frames_held
                );
                assert_eq!(n.frames_used, n.frames_held, "{line}");
                assert!(n.truth_mm.unwrap().mean <= e_q + 0.05, "{line}");
                let distal = d.distal_receiver.unwrap().mean;
                assert!(distal <= 0.1 + 2.0 * e_q + 0.05, "{line}");
                assert!(d.user_model.unwrap().mean <= 2.5, "{line}");
                for ik in [d.ik_user_axis, d.ik_thesis] {
                    assert!((ik.unwrap().mean - distal).abs() < 1e-9, "{line}");
                }
            }
            if ["D", "E"].contains(&id) {
                let (u, o) = (
                    t.all.user_model.of_notch_means,
                    t.all.orthogonal_model.of_notch_means,
                );
                assert!(u.mean < o.mean, "{id}: user {u} vs orthogonal {o}");
            }
        }
    }

    /// A session without the target task prints nothing new and has no `targets` key.
    #[test]
    fn no_task_no_table() {
        let s = simulate_session(
            &Subject::preset("A").unwrap(),
            &SimConfig {
                keep_every: 8,
                two_receiver_s: 2.0,
                ..SimConfig::default()
            },
        );
        let r = report("A", &s.capture, None, &BuildOptions::default()).unwrap();
        assert!(r.targets.is_none());
        assert!(!r.to_table().contains("thesis 4-2-4"));
        assert!(r.to_json().unwrap().get("targets").is_none());
    }
}
