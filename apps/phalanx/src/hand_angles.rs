//! `phalanx angles` with a hand model (FORMATS.md, "angles.csv of a hand"): per digit,
//! one row per joint per frame named `DIGIT.JOINT`.
//!
//! - Fingers (`mp`, `pip`, `dip`): exactly the single finger's angles (the ISB joint
//!   coordinate system, `phalanx_core::kinematics::angles`) on the digit's chain.
//! - The thumb's `cmc`: flexion and abduction about its two fitted axes (METHODS §17),
//!   0 at the reference posture; the rotation is empty (the two-axis model has no
//!   third). They are the first metacarpal relative to the dorsum, skin receivers on
//!   both: not trapeziometacarpal angles (skin-based thumb angles overestimate the
//!   bone's CMC rotation by about 10°).
//! - The thumb's `mp` and `ip`: the finger's PIP and DIP (hinges of the chain): with
//!   `ik` their flexion alone, abduction and rotation empty; with `fk` all three from
//!   the measured segments (the ISB JCS of each hinge).
//!
//! `--method ik` (and `auto` without `--digit`) tracks every digit from the dorsum and
//! its distal receiver; a digit without its distal receiver in a frame has no rows
//! there. `--method fk` takes one digit from the receivers on its segments
//! (`hand_track`'s rule: `--digit`, or the digit whose receivers appear together).

use crate::angles::{MethodArg, resolve};
use anyhow::Context as _;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{DigitModel, HandModel, HandTracker};
use phalanx_core::kinematics::angles::{
    ANGLE_JOINTS, AngleMethod, FingerAngles, JointCoordinateSystems, fk_angles, ik_angles,
};
use phalanx_core::kinematics::tracker::{FrameOutcome, TrackedFrame};
use phalanx_core::sample::{Frame, Joint, Segment};
use phalanx_session::{HandAnglesRow, HandAnglesWriter, HandJoint};
use std::collections::BTreeMap;

/// One digit's angles, frame by frame.
enum DigitAngles {
    /// A finger: its joint coordinate systems.
    Finger(JointCoordinateSystems),
    /// The thumb: its MP and IP joint coordinate systems, and the CMC's last angles
    /// (the start of the next frame's solve).
    Thumb(JointCoordinateSystems, [f64; 2]),
}

impl DigitAngles {
    fn new(model: &DigitModel) -> anyhow::Result<Self> {
        let jcs = JointCoordinateSystems::new(&model.chain)?;
        Ok(if model.cmc.is_some() {
            Self::Thumb(jcs, [0.0; 2])
        } else {
            Self::Finger(jcs)
        })
    }
}

/// The rows of one digit's angles in a frame.
fn rows(
    frame: &Frame,
    digit: Digit,
    angles: &FingerAngles,
    cmc: Option<[f64; 2]>,
) -> Vec<HandAnglesRow> {
    ANGLE_JOINTS
        .into_iter()
        .filter_map(|joint| {
            let angles_deg = match (joint, cmc) {
                (Joint::Mp, Some([f, a])) => [Some(f.to_degrees()), Some(a.to_degrees()), None],
                _ => angles.get(joint)?.to_deg(),
            };
            Some(HandAnglesRow {
                frame: frame.frame,
                t_s: frame.t_s,
                joint: HandJoint { digit, joint },
                angles_deg,
            })
        })
        .collect()
}

/// One digit's rows of a frame the IK tracked.
fn ik_rows(
    state: &mut DigitAngles,
    model: &DigitModel,
    digit: Digit,
    frame: &Frame,
    tracked: &TrackedFrame,
) -> Vec<HandAnglesRow> {
    match state {
        DigitAngles::Finger(jcs) => ik_angles(jcs, &model.chain, frame, tracked)
            .map(|a| rows(frame, digit, &a, None))
            .unwrap_or_default(),
        DigitAngles::Thumb(..) => {
            // The thumb's chain solves its four angles about the model's own axes: the
            // CMC's two in the `mp` slot, the MP and IP hinges in `pip` and `dip`.
            let q = tracked.solution.angles;
            let hinge = |v: f64| {
                Some(phalanx_core::kinematics::angles::JcsAngles {
                    flexion_rad: Some(v),
                    abduction_rad: None,
                    rotation_rad: None,
                })
            };
            let angles = FingerAngles {
                mp: None,
                pip: hinge(q.pip_rad),
                dip: hinge(q.dip_rad),
            };
            rows(
                frame,
                digit,
                &angles,
                Some([q.mp_flexion_rad, q.mp_abduction_rad]),
            )
        }
    }
}

/// One digit's rows of a frame by forward kinematics (every receiver measured).
fn fk_rows(
    state: &mut DigitAngles,
    model: &DigitModel,
    digit: Digit,
    frame: &Frame,
) -> Vec<HandAnglesRow> {
    match state {
        DigitAngles::Finger(jcs) => rows(frame, digit, &fk_angles(jcs, &model.chain, frame), None),
        DigitAngles::Thumb(jcs, last) => {
            let mut angles = fk_angles(jcs, &model.chain, frame);
            angles.mp = None;
            let st = |s| model.chain.stations.station(s).and_then(|s| frame.pose(s));
            let cmc = match (&model.cmc, st(Segment::Dorsum), st(Segment::Proximal)) {
                (Some(cmc), Some(d), Some(m)) => {
                    let (theta, _, _) = cmc.angles(&m.relative_to(d), *last);
                    let ok = theta.iter().all(|v| v.is_finite());
                    if ok {
                        *last = theta;
                    }
                    ok.then_some(theta)
                }
                _ => None,
            };
            let mut out = rows(frame, digit, &angles, cmc);
            if cmc.is_none() {
                out.retain(|r| r.joint.joint != Joint::Mp);
            }
            out
        }
    }
}

/// `min..max` of one joint's flexion, for the summary.
fn range(rows: &[(Joint, f64)], joint: Joint) -> Option<(f64, f64)> {
    rows.iter()
        .filter(|(j, _)| *j == joint)
        .map(|&(_, v)| v)
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((f64::min(lo, v), f64::max(hi, v))),
        })
}

/// The angle rows of `digits` frame by frame (each frame's rows, possibly none, to
/// `sink`): by the IK, every digit tracked from the dorsum and its distal receiver;
/// by fk, from the receivers on every segment.
pub fn each_frame(
    model: &HandModel,
    digits: &[Digit],
    method: AngleMethod,
    frames: &[Frame],
    mut sink: impl FnMut(Vec<HandAnglesRow>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut states = BTreeMap::new();
    for &d in digits {
        let m = model.digit(d).context("the digit's model")?;
        states.insert(d, DigitAngles::new(m).with_context(|| format!("{d}"))?);
    }
    let mut tracker = match method {
        AngleMethod::Ik => {
            let mut only = model.clone();
            only.digits.retain(|d, _| digits.contains(d));
            Some(HandTracker::new(&only)?)
        }
        AngleMethod::Fk => None,
    };
    for frame in frames {
        let mut out = Vec::new();
        match tracker.as_mut() {
            Some(t) => {
                for (digit, outcome) in t.feed(frame).digits {
                    if let (FrameOutcome::Tracked(tf), Some(state), Some(m)) =
                        (&outcome, states.get_mut(&digit), model.digit(digit))
                    {
                        out.extend(ik_rows(state, m, digit, frame, tf));
                    }
                }
            }
            None => {
                for (digit, state) in &mut states {
                    if let Some(m) = model.digit(*digit) {
                        out.extend(fk_rows(state, m, *digit, frame));
                    }
                }
            }
        }
        sink(out)?;
    }
    Ok(())
}

/// Runs `phalanx angles` with a hand model.
pub fn run(args: &crate::angles::Args, model: &HandModel) -> anyhow::Result<()> {
    let (frames, warnings) = phalanx_session::read_recording(&args.input, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    // fk takes one digit (the roaming receivers say whose only with their distal).
    let fk_digit = match args.method {
        MethodArg::Fk => Some(crate::hand_track::fk_digit(
            model,
            &args.model,
            &args.input,
            &frames,
            args.digit,
        )?),
        MethodArg::Auto | MethodArg::Ik => None,
    };
    let chosen = fk_digit.or(args.digit);
    if let Some(d) = chosen
        && model.digit(d).is_none()
    {
        anyhow::bail!(
            "--digit {d}: {} models {}, not {d}",
            args.model.display(),
            crate::hand_track::names(&model.digit_list())
        );
    }
    let method = match (args.method, chosen) {
        (MethodArg::Fk, _) => AngleMethod::Fk,
        (MethodArg::Auto, Some(d)) => {
            let chain = &model.digit(d).context("the digit's model")?.chain;
            resolve(MethodArg::Auto, chain, &frames)
        }
        _ => AngleMethod::Ik,
    };
    let digits: Vec<Digit> = match chosen {
        Some(d) => vec![d],
        None => model.digit_list(),
    };
    let mut flexion: BTreeMap<Digit, Vec<(Joint, f64)>> = BTreeMap::new();
    let mut with_angles = 0usize;
    let mut writer = HandAnglesWriter::create(&args.output)?;
    let written = each_frame(model, &digits, method, &frames, |out| {
        for r in &out {
            if let Some(f) = r.angles_deg[0] {
                flexion
                    .entry(r.joint.digit)
                    .or_default()
                    .push((r.joint.joint, f));
            }
        }
        with_angles += usize::from(!out.is_empty());
        writer.write_frame(&out).map_err(Into::into)
    })
    .with_context(|| format!("{}", args.model.display()));
    if let Err(e) = written {
        writer.discard();
        return Err(e);
    }
    writer.finish()?;
    eprintln!(
        "angles ({method}): {with_angles} of {} frames with a digit's angles",
        frames.len()
    );
    for d in &digits {
        let v = flexion.remove(d).unwrap_or_default();
        let names = d.joint_names();
        let text = ANGLE_JOINTS
            .iter()
            .zip(names)
            .map(|(&j, n)| match range(&v, j) {
                Some((lo, hi)) => format!("{n} {lo:.1}..{hi:.1}°"),
                None => format!("{n} -"),
            })
            .collect::<Vec<_>>()
            .join(", ");
        eprintln!("angles: {d}: flexion {text}");
    }
    Ok(())
}
