//! `phalanx ik`: joint positions from the dorsum and distal receivers alone (thesis
//! chapter 5, METHODS §9).

use anyhow::Context as _;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::tracker::{FrameOutcome, Tracker};
use std::path::PathBuf;

/// The IK method on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// Algorithm 5.1 of the thesis, on orthogonal axes.
    Thesis,
    /// The model's estimated axes (more accurate).
    UserAxis,
}

impl From<MethodArg> for IkMethod {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Thesis => IkMethod::Thesis,
            MethodArg::UserAxis => IkMethod::UserAxis,
        }
    }
}

/// Arguments of `phalanx ik`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model (model.json from `phalanx model build`).
    #[arg(long)]
    pub model: PathBuf,
    /// `user-axis` (the model's estimated axes) or `thesis` (algorithm 5.1).
    #[arg(long, value_enum, default_value = "user-axis")]
    pub method: MethodArg,
    /// The recording (recording CSV); only its dorsum and distal receivers are used.
    pub recording: PathBuf,
    /// Where to write joints.csv.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Runs `phalanx ik`: a frame is written only when both the dorsum and the distal
/// receivers are present in it.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = crate::fk::read_model(&args.model)?;
    let method = IkMethod::from(args.method);
    let mut tracker =
        Tracker::new(&model, method).with_context(|| format!("{}", args.model.display()))?;
    let (frames, warnings) =
        phalanx_session::read_recording(&args.recording, Some(&model.stations))?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    let mut samples = Vec::with_capacity(frames.len() * 4);
    let mut residuals = Vec::with_capacity(frames.len());
    let mut first_failure = None;
    for frame in &frames {
        match tracker.feed(frame) {
            FrameOutcome::Tracked(t) => {
                samples.extend(t.joint_samples());
                residuals.push(t.quality.residual_mm);
            }
            FrameOutcome::Failed { frame, error } => {
                first_failure.get_or_insert((frame, error));
            }
            FrameOutcome::Skipped { .. } => {}
        }
    }
    phalanx_session::write_joints(&args.output, &samples)?;
    let stats = tracker.stats();
    residuals.sort_by(f64::total_cmp);
    let median = residuals.get(residuals.len() / 2).copied().unwrap_or(0.0);
    eprintln!(
        "ik ({method}): {} of {} frames solved; skipped {} without dorsum, {} without distal; \
         {} unsolvable; {} suspect; median residual {median:.3} mm",
        stats.tracked,
        stats.frames,
        stats.missing_dorsum,
        stats.missing_distal,
        stats.failed,
        stats.suspect,
    );
    if let Some((frame, error)) = first_failure {
        eprintln!("phalanx: warning: frame {frame} (first unsolvable): {error}");
    }
    Ok(())
}
