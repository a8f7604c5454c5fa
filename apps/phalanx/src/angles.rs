//! `phalanx angles`: joint angles of a recording (FORMATS.md, angles.csv), by the ISB
//! joint coordinate system for the hand (`phalanx_core::kinematics::angles`).

use anyhow::{Context as _, bail};
use phalanx_core::kinematics::angles::{AngleMethod, JointCoordinateSystems, fk_angles, ik_angles};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::tracker::{FrameOutcome, Tracker};
use phalanx_core::model::FingerModel;
use phalanx_core::sample::{Frame, Segment};
use phalanx_export::angles_csv::{AnglesRow, rows_of, write_angles};
use std::path::{Path, PathBuf};

/// The convention, as `phalanx angles --help` states it.
pub const LONG_ABOUT: &str = "\
Joint angles of a recording: flexion, abduction and axial rotation of the MP, PIP and \
DIP joints, one row per joint per frame (angles.csv: frame,t_s,joint,flexion_deg,\
abduction_deg,rotation_deg).

The convention is the joint coordinate system (JCS) of the ISB recommendation for \
the hand (Wu et al. 2005, J Biomech 38:981-992). For each joint, from its proximal \
segment P to its distal segment D (MP: dorsum -> proximal phalanx; PIP: proximal -> \
middle; DIP: middle -> distal):
  e1, fixed in P: the model's flexion axis of the joint (a positive turn is flexion);
  e3, fixed in D: D's long axis, pointing proximally, square to e1 at the reference;
  e2 = e3 x e1: the floating axis (palmar at the reference posture).
D relative to P is the Cardan sequence e1, e2, e3 (ISB's Z-X-Y for the fingers):
  flexion   = the turn about e1: positive flexion, negative hyperextension;
  abduction = the turn about e2, positive towards the thumb (radial) for either hand;
  rotation  = the turn about e3, positive in pronation (the nail turning towards the \
thumb) for either hand.
A left hand's angles are those of the right hand it mirrors. Every angle is 0 at the \
session's reference posture (hand flat, finger stretched), the neutral of the JCS.

--method fk uses every receiver: each segment's orientation is measured, so all \
three angles of every joint are written. --method ik uses the dorsum and distal \
receivers alone (the two-receiver IK, user-axis): the PIP and DIP are the model's \
hinges, so their abduction and rotation are not estimated and are left empty (never \
0); the MP's three angles come from the dorsum and the chain's proximal phalanx. \
--method auto (the default) is fk when the recording carries the proximal and middle \
receivers, ik when it has only the dorsum and distal.

With a hand model (phalanx-hand-model/1) the rows are every digit's, joints named \
DIGIT.JOINT (index.pip, thumb.cmc): by ik every digit from the dorsum and its distal \
receiver; by fk one digit (--digit, or the one whose receivers on every segment are \
there). The fingers' angles are the above. The thumb's cmc is flexion and abduction \
about its two fitted CMC axes, 0 at the reference, rotation empty: the first \
metacarpal relative to the dorsum, measured on the skin, not trapeziometacarpal \
angles (skin-based thumb angles overestimate the bone's CMC rotation by about 10°). \
The thumb's mp and ip are its chain's hinges, as a finger's PIP and DIP.

INPUT must be a recording (receiver poses). A joints.csv is refused: joint positions \
alone cannot give these angles (a chain of points does not tell flexion from \
hyperextension, nor show a bone's turn about itself); give the recording it came from.";

/// Where the angles come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// fk when the recording has the proximal and middle receivers, ik otherwise.
    Auto,
    /// Forward kinematics from every receiver: all three angles of every joint.
    Fk,
    /// The two-receiver IK (dorsum and distal): MP's three angles, PIP and DIP flexion.
    Ik,
}

/// Arguments of `phalanx angles`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model (model.json from `phalanx model build`).
    #[arg(long)]
    pub model: PathBuf,
    /// The recording (recording CSV).
    pub input: PathBuf,
    /// Where to write angles.csv.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// fk (every receiver), ik (dorsum and distal), or auto.
    #[arg(long, value_enum, default_value = "auto")]
    pub method: MethodArg,
    /// With a hand model: only this digit (fk: the digit the roaming receivers were
    /// on; by default the one whose receivers on every segment appear together).
    #[arg(long)]
    pub digit: Option<phalanx_core::digit::Digit>,
}

/// Refuses a `joints.csv` (or anything that is not a recording) by its header.
pub fn check_is_recording(path: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let header = text.lines().next().unwrap_or("");
    if header.starts_with("frame,t_s,joint,") {
        bail!(
            "{}:1: field joint: this is a joints.csv (joint positions); joint angles need the receivers' orientations (a chain of points does not tell flexion from hyperextension): give the recording it came from",
            path.display()
        );
    }
    Ok(())
}

/// The method for a recording: `auto` is fk when any frame carries both the proximal
/// and middle receivers.
pub fn resolve(method: MethodArg, model: &FingerModel, frames: &[Frame]) -> AngleMethod {
    match method {
        MethodArg::Fk => AngleMethod::Fk,
        MethodArg::Ik => AngleMethod::Ik,
        MethodArg::Auto => {
            let st = |s| model.stations.station(s);
            let four = match (st(Segment::Proximal), st(Segment::Middle)) {
                (Some(p), Some(m)) => frames
                    .iter()
                    .any(|f| f.pose(p).is_some() && f.pose(m).is_some()),
                _ => false,
            };
            if four {
                AngleMethod::Fk
            } else {
                AngleMethod::Ik
            }
        }
    }
}

/// The angle rows of a recording by a method (the IK: the default user-axis chain,
/// frame by frame through the tracker, as `phalanx ik`).
pub fn angles_of(
    model: &FingerModel,
    frames: &[Frame],
    method: AngleMethod,
) -> anyhow::Result<Vec<AnglesRow>> {
    let jcs = JointCoordinateSystems::new(model)?;
    let mut rows = Vec::with_capacity(frames.len() * 3);
    match method {
        AngleMethod::Fk => {
            for f in frames {
                rows.extend(rows_of(f.frame, f.t_s, &fk_angles(&jcs, model, f)));
            }
        }
        AngleMethod::Ik => {
            let mut tracker = Tracker::new(model, IkMethod::UserAxis)?;
            for f in frames {
                if let FrameOutcome::Tracked(t) = tracker.feed(f)
                    && let Some(a) = ik_angles(&jcs, model, f, &t)
                {
                    rows.extend(rows_of(f.frame, f.t_s, &a));
                }
            }
        }
    }
    Ok(rows)
}

/// `min..max` of each joint's flexion, for the summary line.
fn ranges(rows: &[AnglesRow]) -> String {
    ["mp", "pip", "dip"]
        .iter()
        .map(|name| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.joint.name() == *name)
                .filter_map(|r| r.angles_deg[0])
                .collect();
            if v.is_empty() {
                format!("{name} -")
            } else {
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                format!("{name} {lo:.1}..{hi:.1}°")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs `phalanx angles`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = match crate::hand_track::read_any_model(&args.model)? {
        crate::hand_track::AnyModel::Hand(hand) => {
            check_is_recording(&args.input)?;
            return crate::hand_angles::run(args, &hand);
        }
        crate::hand_track::AnyModel::Finger(model) => *model,
    };
    if let Some(d) = args.digit {
        bail!(
            "--digit {d}: {} is a single finger's model (phalanx-model/1); --digit names a digit of a hand model",
            args.model.display()
        );
    }
    check_is_recording(&args.input)?;
    let (frames, warnings) = phalanx_session::read_recording(&args.input, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    let method = resolve(args.method, &model, &frames);
    let rows =
        angles_of(&model, &frames, method).with_context(|| format!("{}", args.model.display()))?;
    write_angles(&args.output, &rows)?;
    let with_angles = rows.chunk_by(|a, b| a.frame == b.frame).count();
    eprintln!(
        "angles ({method}): {with_angles} of {} frames; flexion {}",
        frames.len(),
        ranges(&rows)
    );
    Ok(())
}
