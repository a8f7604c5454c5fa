//! `phalanx evaluate`: both models and the thesis-style tables (METHODS §10); with
//! `truth.json`, the errors against the truth too.

use crate::evaluate_ik::evaluate_ik;
use phalanx_core::metrics::evaluate;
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
    if args.json {
        let mut value = serde_json::to_value(&eval)?;
        if let Some(obj) = value.as_object_mut() {
            obj.insert("ik".to_owned(), ik.to_json());
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print!("{}", eval.to_table());
        println!();
        print!("{}", ik.to_table());
    }
    Ok(())
}
