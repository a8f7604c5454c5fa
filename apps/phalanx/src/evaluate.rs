//! `phalanx evaluate`: both models and the thesis-style tables (METHODS §10); with
//! `truth.json`, the errors against the truth too. A session with the target task
//! (`target_N` landmarks and `trials/targets.csv`) also gets the fingertip-versus-notch
//! table of thesis 4-2-4 (`phalanx_core::metrics::targets`) and a `targets` object in
//! the JSON.

use crate::evaluate_ik::evaluate_ik;
use phalanx_core::metrics::evaluate;
use phalanx_core::metrics::targets::{TargetOptions, evaluate_targets};
use phalanx_core::model::{AxesKind, AxisMethod, BuildOptions, build_model};
use std::path::PathBuf;

/// Arguments of `phalanx evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The session folder.
    pub session: PathBuf,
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

/// Runs `phalanx evaluate`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let capture = crate::model::read_capture(&args.session)?;
    let truth = phalanx_session::read_truth(&args.session)?;
    let options = args.estimator.apply(BuildOptions {
        axis_method: match args.axis_method {
            crate::model::AxisMethodArg::Sara => AxisMethod::Sara,
            crate::model::AxisMethodArg::Thesis => AxisMethod::Thesis,
        },
        ..BuildOptions::default()
    });
    let eval = evaluate(
        &capture,
        truth.as_ref().map(|(t, r)| (t, r.as_slice())),
        &options,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", args.session.display()))?;
    // Chapter 5: the thesis IK runs on the orthogonal-axis model, user-axis on the user model.
    let build = |axes| {
        build_model(&capture, &BuildOptions { axes, ..options })
            .map_err(|e| anyhow::anyhow!("{}: {e}", args.session.display()))
    };
    let user = build(AxesKind::User)?;
    let orthogonal = build(AxesKind::Orthogonal)?;
    let ik = evaluate_ik(
        &capture,
        &user,
        &orthogonal,
        truth.as_ref().map(|(_, r)| r.as_slice()),
    )?;
    // Thesis 4-2-4. A session without the task has none; a broken one loses only this
    // table, not the figures above.
    let targets = evaluate_targets(
        &capture,
        &user,
        &orthogonal,
        truth.as_ref().map(|(_, r)| r.as_slice()),
        &TargetOptions::default(),
    )
    .unwrap_or_else(|e| {
        eprintln!(
            "phalanx: warning: {}: no target evaluation: {e}",
            args.session.display()
        );
        None
    });
    if args.json {
        let mut value = serde_json::to_value(&eval)?;
        if let Some(obj) = value.as_object_mut() {
            obj.insert("ik".to_owned(), ik.to_json());
            if let Some(t) = &targets {
                obj.insert("targets".to_owned(), serde_json::to_value(t)?);
            }
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print!("{}", eval.to_table());
        println!();
        print!("{}", ik.to_table());
        if let Some(t) = &targets {
            println!();
            print!("{}", t.to_table());
        }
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

    /// Issue 3 on the five sessions under `data/` (stored at 30 frames a second, B with
    /// hyperextension), default estimators, against their truth. The figures are the
    /// issue's, except the PIP and DIP axes: the receivers' soft-tissue turn is not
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
