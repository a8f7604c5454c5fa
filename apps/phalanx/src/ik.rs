//! `phalanx ik`: joint positions from the dorsum and distal receivers alone (thesis
//! chapter 5, METHODS §9).

use crate::fk::{CannotBeRight, PLAUSIBILITY_HELP};
use anyhow::Context as _;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::tracker::{FrameOutcome, Tracker};
use phalanx_core::plausibility::{IK_LIMIT_MM, judge_ik};
use phalanx_core::sample::Segment;
use std::collections::BTreeMap;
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
#[command(after_help = PLAUSIBILITY_HELP)]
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
    /// Write the joints even when the result cannot be right (see below).
    #[arg(long = "allow-implausible")]
    pub allow_implausible: bool,
}

/// Runs `phalanx ik`: a frame is written only when both the dorsum and the distal
/// receivers are present in it (with a hand model, each digit's: `hand_track::ik`).
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = match crate::hand_track::read_any_model(&args.model)? {
        crate::hand_track::AnyModel::Hand(hand) => return crate::hand_track::ik(args, &hand),
        crate::hand_track::AnyModel::Finger(model) => *model,
    };
    let method = IkMethod::from(args.method);
    let mut tracker =
        Tracker::new(&model, method).with_context(|| format!("{}", args.model.display()))?;
    // Every station is read: the tracker takes the model's dorsum and distal and
    // ignores the rest, and the note below names the map's real source (model.json).
    let (mut frames, warnings) = phalanx_session::read_recording(&args.recording, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    let mut unmapped: BTreeMap<u8, usize> = BTreeMap::new();
    for f in &mut frames {
        f.samples.retain(|s| {
            let mapped = model.stations.segment(s.station).is_some();
            if !mapped {
                *unmapped.entry(s.station).or_default() += 1;
            }
            mapped
        });
    }
    frames.retain(|f| !f.samples.is_empty());
    note_unmapped(
        &args.recording,
        &args.model,
        &unmapped,
        "is not in the station map of",
        model.stations.iter().map(|(seg, st)| format!("{seg} {st}")),
    );
    // The judge: the user-axis chain's residual, whatever the method (the thesis
    // method's figure, the MP's distance from its plane, does not grow with a wrong unit).
    let mut judge = match method {
        IkMethod::UserAxis => None,
        IkMethod::Thesis => Some(
            Tracker::new(&model, IkMethod::UserAxis)
                .with_context(|| format!("{}", args.model.display()))?,
        ),
    };
    let mut samples = Vec::with_capacity(frames.len() * 4);
    let mut residuals = Vec::with_capacity(frames.len());
    let mut judged_residuals = Vec::new();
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
        if let Some(j) = judge.as_mut()
            && let FrameOutcome::Tracked(t) = j.feed(frame)
        {
            judged_residuals.push(t.quality.residual_mm);
        }
    }
    let judged = judge_ik(
        if judge.is_some() {
            &judged_residuals
        } else {
            &residuals
        },
        IK_LIMIT_MM,
    );
    if !args.allow_implausible {
        if judged.implausible() {
            return Err(CannotBeRight::Figure(judged).into());
        }
        let s = tracker.stats();
        if s.frames > 0 && s.tracked == 0 && s.failed == 0 {
            return Err(CannotBeRight::NoReceivers(format!(
                "no frame of {} holds both the dorsum (station {}) and the distal (station {}) receiver of {}: \
                 likely another station map",
                args.recording.display(),
                model.stations.station(Segment::Dorsum).unwrap_or_default(),
                model.stations.station(Segment::Distal).unwrap_or_default(),
                args.model.display()
            ))
            .into());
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
    if judged.implausible() {
        eprintln!("phalanx: warning: written anyway (--allow-implausible): {judged}");
    }
    Ok(())
}

/// A note per station of `recording` that `model`'s map leaves out (`is_not`: how the
/// station stands to it), with its row count and the map (`map`, an entry each).
pub(crate) fn note_unmapped(
    recording: &std::path::Path,
    model: &std::path::Path,
    unmapped: &BTreeMap<u8, usize>,
    is_not: &str,
    map: impl Iterator<Item = String>,
) {
    let map: Vec<String> = map.collect();
    for (station, rows) in unmapped {
        eprintln!(
            "phalanx: note: {}: station {station} {is_not} {} ({}); its {rows} rows are not used",
            recording.display(),
            model.display(),
            map.join(", ")
        );
    }
}
