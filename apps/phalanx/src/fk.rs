//! `phalanx fk`: joint positions from the receivers on every segment (METHODS §8).

use anyhow::Context as _;
use phalanx_core::kinematics::fk::{fk_recording, joint_samples};
use phalanx_core::model::FingerModel;
use std::path::PathBuf;

/// Arguments of `phalanx fk`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model (model.json from `phalanx model build`).
    #[arg(long)]
    pub model: PathBuf,
    /// The recording (recording CSV).
    pub recording: PathBuf,
    /// Where to write joints.csv.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Reads a model.json.
pub fn read_model(path: &std::path::Path) -> anyhow::Result<FingerModel> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    FingerModel::from_json(&text).with_context(|| format!("{}", path.display()))
}

/// Runs `phalanx fk`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = read_model(&args.model)?;
    let (frames, warnings) = phalanx_session::read_recording(&args.recording, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    let fk = fk_recording(&model, &frames);
    phalanx_session::write_joints(&args.output, &joint_samples(&fk))?;
    let worst = fk
        .iter()
        .flat_map(|f| [f.mp, f.pip, f.dip])
        .filter_map(|j| j.disagreement_mm())
        .fold(0.0, f64::max);
    eprintln!(
        "fk: {} frames; largest disagreement between adjacent receivers {worst:.3} mm",
        fk.len()
    );
    Ok(())
}
