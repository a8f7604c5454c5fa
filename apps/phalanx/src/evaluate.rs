//! `phalanx evaluate`: both models and the thesis-style tables (METHODS §10); with
//! `truth.json`, the errors against the truth too.

use phalanx_core::metrics::evaluate;
use phalanx_core::model::{AxisMethod, BuildOptions};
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
}

/// Runs `phalanx evaluate`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let capture = crate::model::read_capture(&args.session)?;
    let truth = phalanx_session::read_truth(&args.session)?;
    let options = BuildOptions {
        axis_method: match args.axis_method {
            crate::model::AxisMethodArg::Sara => AxisMethod::Sara,
            crate::model::AxisMethodArg::Thesis => AxisMethod::Thesis,
        },
        ..BuildOptions::default()
    };
    let eval = evaluate(
        &capture,
        truth.as_ref().map(|(t, r)| (t, r.as_slice())),
        &options,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", args.session.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&eval)?);
    } else {
        print!("{}", eval.to_table());
    }
    Ok(())
}
