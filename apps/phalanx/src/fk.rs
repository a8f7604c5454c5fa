//! `phalanx fk`: joint positions from the receivers on every segment (METHODS §8).

use anyhow::Context as _;
use phalanx_core::kinematics::fk::{fk_recording, joint_samples};
use phalanx_core::model::FingerModel;
use phalanx_core::plausibility::{FK_LIMIT_MM, Plausibility, judge_fk};
use std::path::PathBuf;

/// Arguments of `phalanx fk`.
#[derive(Debug, clap::Args)]
#[command(after_help = PLAUSIBILITY_HELP)]
pub struct Args {
    /// The model (model.json from `phalanx model build`).
    #[arg(long)]
    pub model: PathBuf,
    /// The recording (recording CSV).
    pub recording: PathBuf,
    /// Where to write joints.csv.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Write the joints even when the result cannot be right (see below).
    #[arg(long = "allow-implausible")]
    pub allow_implausible: bool,
    /// With a hand model: the digit the recording's roaming receivers were on (by
    /// default the one whose receivers on every segment appear together).
    #[arg(long)]
    pub digit: Option<phalanx_core::digit::Digit>,
}

/// The help's note on results that cannot be right (FORMATS.md), shared by `fk` and `ik`.
pub const PLAUSIBILITY_HELP: &str = "\
Results that cannot be right: when the median over frames of the figure exceeds its \
limit, the command prints one line with the figure and the likely causes, writes nothing \
and exits 3 (unless --allow-implausible). fk: the worst disagreement, per frame, between \
a joint placed from its parent and from its child receiver; limit 10 mm. A right model's \
joints disagree by the two receivers' error (the Liberty's 0.03 in RMS per axis: 1.9 mm \
between two), the skin sliding under them (a few mm at full flexion) and the model's own \
centre error (1-2 mm): about 7 mm added up, and the median stays below that. ik: the \
two-receiver chain's misfit to the fingertip receiver (position at the DIP, plus \
160 mm/rad times the orientation misfit), from the user-axis chain whatever --method \
(the thesis method's own figure cannot see a wrong unit); limit 20 mm: the same 7 mm, \
plus a few degrees of axis error at 160 mm/rad (2.8 mm per degree). A model of another \
subject, another station map or positions in other units (inches or cm read as mm) miss \
by tens to hundreds of millimetres from the first frame; a model whose dorsum and distal \
stations never appear together in the recording exits 3 too.";

/// A result beyond anything a right model gives (FORMATS.md): `main` exits 3 on it.
#[derive(Debug)]
pub enum CannotBeRight {
    /// The figure is beyond the limit.
    Figure(Plausibility),
    /// No frame holds the receivers the model needs.
    NoReceivers(String),
    /// One digit of a hand model: its figure is beyond the limit.
    Digit(phalanx_core::digit::Digit, Plausibility),
}

impl std::fmt::Display for CannotBeRight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CannotBeRight::Figure(p) => write!(f, "{p}")?,
            CannotBeRight::NoReceivers(what) => write!(f, "{what}")?,
            CannotBeRight::Digit(digit, p) => write!(f, "{digit}: {p}")?,
        }
        write!(
            f,
            " (nothing written; --allow-implausible writes it anyway)"
        )
    }
}

impl std::error::Error for CannotBeRight {}

/// Reads a model.json.
pub fn read_model(path: &std::path::Path) -> anyhow::Result<FingerModel> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    FingerModel::from_json(&text).with_context(|| format!("{}", path.display()))
}

/// Runs `phalanx fk`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = match crate::hand_track::read_any_model(&args.model)? {
        crate::hand_track::AnyModel::Hand(hand) => return crate::hand_track::fk(args, &hand),
        crate::hand_track::AnyModel::Finger(model) => *model,
    };
    if let Some(d) = args.digit {
        anyhow::bail!(
            "--digit {d}: {} is a single finger's model (phalanx-model/1); --digit names a digit of a hand model",
            args.model.display()
        );
    }
    let (frames, warnings) = phalanx_session::read_recording(&args.recording, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    let fk = fk_recording(&model, &frames);
    let judged = judge_fk(&fk, FK_LIMIT_MM);
    if judged.implausible() && !args.allow_implausible {
        return Err(CannotBeRight::Figure(judged).into());
    }
    phalanx_session::write_joints(&args.output, &joint_samples(&fk))?;
    eprintln!(
        "fk: {} frames; largest disagreement between adjacent receivers {:.3} mm (median of the worst per frame {:.3} mm)",
        fk.len(),
        judged.max_mm,
        judged.median_mm,
    );
    if judged.implausible() {
        eprintln!("phalanx: warning: written anyway (--allow-implausible): {judged}");
    }
    Ok(())
}
