//! A hand model and its tracking against a simulated hand's truth (FORMATS.md, "The
//! evaluation of a hand"): per digit its points at the reference, axes and bone
//! lengths; the thumb CMC's two axes; the six-receiver trial tracked by
//! [`HandTracker`] per `DIGIT.JOINT`; the pinch trial's thumb-tip to fingertip
//! distances at the moments of contact. `phalanx evaluate HANDDIR` and the hand study
//! (`--subjects N --digits …`) both report these figures.

use phalanx_core::capture::{Truth, TruthRecording};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandCapture, HandJointSample, HandModel, HandTracker};
use phalanx_core::hand_capture::{CmcTruth, DigitTruth, HandTruth, HandTruthRecording};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::model::{AxisInFrame, CmcModel, FingerModel};
use phalanx_core::sample::{Frame, Joint};
use serde::Serialize;
use std::collections::HashMap;

/// A contact frame of the pinch trial: the true thumb-tip to fingertip distance within
/// this of its smallest over the trial, mm. The simulated pinch holds each contact for
/// 1.5 s of its 2.5 s reach (`phalanx_synth::live::REACH_S`); 1 mm keeps the hold and
/// the last millimetre of the approach, never the finger's other reaches.
pub const CONTACT_BAND_MM: f64 = 1.0;

/// The name of the hand's free-motion trial (FORMATS.md).
pub const SIX_RECEIVER: &str = "six_receiver";
/// The name of the hand's pinch trial (FORMATS.md).
pub const PINCH: &str = "pinch";

/// One point's error, mm, by its `DIGIT.JOINT` name.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NamedValue {
    /// `DIGIT.JOINT` (a point) or `DIGIT.BONE` (a length).
    pub name: String,
    /// The value.
    pub value: f64,
}

/// One joint axis's error against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisError {
    /// `DIGIT.JOINT`.
    pub name: String,
    /// The angle between the model's axis and the true one, degrees (a wrong sign
    /// shows as near 180°).
    pub deg: f64,
    /// Whether the model's axis points the truth's way (positive into flexion).
    pub sign_right: bool,
}

/// One digit's model against its truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DigitTruthErrors {
    /// The digit.
    pub digit: Digit,
    /// Each point at the reference posture, model − truth distance, mm, proximal to
    /// distal (the thumb's `cmc` is the midpoint of the CMC axes' common perpendicular).
    pub centre_mm: Vec<NamedValue>,
    /// The three joint axes (the thumb's first is the CMC flexion axis).
    pub axis_deg: Vec<AxisError>,
    /// Bone lengths, model − truth, mm (a finger's proximal, middle, distal phalanx;
    /// the thumb's metacarpal, proximal, distal).
    pub length_mm: Vec<NamedValue>,
}

/// One CMC axis against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CmcAxisError {
    /// Angle between the model's line and the true one, degrees (0-90: the lines'
    /// directions, whichever way each points).
    pub direction_deg: f64,
    /// Whether the model's axis points the truth's way (positive into the motion it
    /// names).
    pub sign_right: bool,
    /// The line's place: the distance from the true axis's foot on the common
    /// perpendicular to the model's line, mm (across the axis).
    pub place_mm: f64,
    /// The model's foot against the true foot, mm (across and along the axis).
    pub foot_mm: f64,
}

/// The thumb CMC's two axes against the truth (world frame at the reference).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CmcErrors {
    /// The flexion-extension axis (fixed in the dorsum).
    pub flexion: CmcAxisError,
    /// The abduction-adduction axis (fixed in the metacarpal), at the reference.
    pub abduction: CmcAxisError,
    /// The model's reported `cmc` (the common perpendicular's midpoint) to the
    /// true one, mm.
    pub centre_mm: f64,
    /// The common perpendicular's length, model and truth, mm.
    pub separation_mm: [f64; 2],
    /// The angle between the two axes, model and truth, degrees.
    pub angle_between_deg: [f64; 2],
}

/// One joint tracked over a trial against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackedJoint {
    /// `DIGIT.JOINT`.
    pub name: String,
    /// Frames the tracker placed it and the truth has it.
    pub frames: usize,
    /// RMS of the distance to the true position, mm (`None` without frames).
    pub rms_mm: Option<f64>,
    /// The largest distance, mm.
    pub max_mm: Option<f64>,
}

/// How many frames of a trial placed one digit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DigitFrames {
    /// The digit.
    pub digit: Digit,
    /// Frames placed.
    pub frames: usize,
}

/// The six-receiver trial tracked by [`HandTracker`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackingErrors {
    /// Frames of the trial.
    pub frames: usize,
    /// Per digit, the frames it was placed in.
    pub placed: Vec<DigitFrames>,
    /// Every joint, digit by digit (thumb first), proximal to distal.
    pub joints: Vec<TrackedJoint>,
}

/// The pinch trial for one finger: the tracked thumb tip to its fingertip against
/// the true distance, at the moments of contact ([`CONTACT_BAND_MM`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PinchFinger {
    /// The finger.
    pub finger: Digit,
    /// Contact frames with both tips tracked.
    pub frames: usize,
    /// The true distance at contact, mean, mm.
    pub true_mm: Option<f64>,
    /// The tracked distance at contact, mean, mm.
    pub tracked_mm: Option<f64>,
    /// Tracked − true, mean (signed), mm.
    pub error_mean_mm: Option<f64>,
    /// RMS of tracked − true, mm.
    pub error_rms_mm: Option<f64>,
    /// The largest |tracked − true|, mm.
    pub error_max_mm: Option<f64>,
}

/// Everything of a hand against its truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandTruthFigures {
    /// Per digit, thumb first.
    pub digits: Vec<DigitTruthErrors>,
    /// The thumb CMC, when the hand has a thumb.
    pub cmc: Option<CmcErrors>,
    /// `trials/six_receiver.csv`, when recorded with its truth.
    pub six_receiver: Option<TrackingErrors>,
    /// `trials/pinch.csv`, when recorded with its truth, per finger.
    pub pinch: Option<Vec<PinchFinger>>,
}

fn angle_deg(a: &Vector3, b: &Vector3) -> f64 {
    let c = a.dot(b) / (a.norm() * b.norm());
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

/// A digit's truth as a single finger's [`Truth`] (its chain slots).
pub fn finger_truth(d: &DigitTruth, stylus_tip_in_sensor_mm: Vector3) -> Truth {
    Truth {
        reference: d.reference,
        axes: phalanx_core::capture::JointAxes {
            mp: d.axes[0],
            pip: d.axes[1],
            dip: d.axes[2],
        },
        lengths_mm: d.lengths_mm,
        stylus_tip_in_sensor_mm,
    }
}

/// A pass's truth recordings as a single finger's.
pub fn finger_recordings(digit: Digit, recordings: &[HandTruthRecording]) -> Vec<TruthRecording> {
    recordings
        .iter()
        .filter(|r| r.digit == Some(digit))
        .map(|r| TruthRecording {
            name: r.name.clone(),
            joints: r
                .joints
                .iter()
                .filter(|s| s.digit == digit)
                .map(|s| phalanx_core::capture::JointSample {
                    frame: s.frame,
                    t_s: s.t_s,
                    joint: s.joint,
                    position: s.position,
                })
                .collect(),
        })
        .collect()
}

/// One digit's chain against its truth.
pub fn digit_errors(digit: Digit, chain: &FingerModel, truth: &DigitTruth) -> DigitTruthErrors {
    let names = digit.joint_names();
    let (r, t) = (&chain.reference, &truth.reference);
    let centre_mm = Joint::ALL
        .iter()
        .zip(names)
        .map(|(&j, n)| NamedValue {
            name: digit.qualified(n),
            value: (r.get(j) - t.get(j)).norm(),
        })
        .collect();
    let model_axes = [chain.axes.mp, chain.axes.pip, chain.axes.dip];
    let axis_deg = model_axes
        .iter()
        .zip(&truth.axes)
        .zip(names)
        .map(|((m, t), n)| AxisError {
            name: digit.qualified(n),
            deg: angle_deg(m, t),
            sign_right: m.dot(t) > 0.0,
        })
        .collect();
    let bones = if digit.is_thumb() {
        ["metacarpal", "proximal", "distal"]
    } else {
        ["proximal", "middle", "distal"]
    };
    let (lm, lt) = (&chain.lengths_mm, &truth.lengths_mm);
    let length_mm = bones
        .into_iter()
        .zip([
            lm.proximal - lt.proximal,
            lm.middle - lt.middle,
            lm.distal - lt.distal,
        ])
        .map(|(b, v)| NamedValue {
            name: digit.qualified(b),
            value: v,
        })
        .collect();
    DigitTruthErrors {
        digit,
        centre_mm,
        axis_deg,
        length_mm,
    }
}

/// A model's CMC axis (dorsum receiver's frame) against the true one (world).
fn cmc_axis_error(
    axis: &AxisInFrame,
    dorsum: &phalanx_core::pose::Pose,
    true_axis: &Vector3,
    true_foot: &Point3,
) -> CmcAxisError {
    let direction = dorsum.transform_vector(&axis.direction).normalize();
    let foot = dorsum.transform_point(&axis.point_mm);
    let d = true_foot - foot;
    let deg = angle_deg(&direction, true_axis);
    CmcAxisError {
        direction_deg: deg.min(180.0 - deg),
        sign_right: direction.dot(true_axis) > 0.0,
        place_mm: (d - direction * d.dot(&direction)).norm(),
        foot_mm: d.norm(),
    }
}

/// The thumb's two fitted axes against the truth; `dorsum` is the dorsum receiver's
/// pose at the thumb pass's reference (the model's `reference_receivers.dorsum`).
pub fn cmc_errors(cmc: &CmcModel, dorsum: &phalanx_core::pose::Pose, t: &CmcTruth) -> CmcErrors {
    let centre = dorsum.transform_point(&cmc.centre_in_dorsum_mm);
    CmcErrors {
        flexion: cmc_axis_error(
            &cmc.flexion_in_dorsum,
            dorsum,
            &t.flexion_axis,
            &t.flexion_point,
        ),
        abduction: cmc_axis_error(
            &cmc.abduction_in_dorsum(),
            dorsum,
            &t.abduction_axis,
            &t.abduction_point,
        ),
        centre_mm: (centre - t.centre()).norm(),
        separation_mm: [cmc.separation_mm, t.separation_mm()],
        angle_between_deg: [cmc.angle_between_deg, t.angle_deg()],
    }
}

/// Every tracked point of a trial, by frame, digit and joint.
type Placed = HashMap<(u64, Digit, Joint), Point3>;

fn track(model: &HandModel, frames: &[Frame]) -> anyhow::Result<(Placed, Vec<DigitFrames>)> {
    let mut tracker = HandTracker::new(model).map_err(|e| anyhow::anyhow!("hand tracker: {e}"))?;
    let mut placed = HashMap::new();
    let mut counts: Vec<DigitFrames> = tracker
        .digits()
        .into_iter()
        .map(|digit| DigitFrames { digit, frames: 0 })
        .collect();
    for frame in frames {
        let out = tracker.feed(frame);
        for c in &mut counts {
            if out.digit(c.digit).is_some_and(|o| o.tracked().is_some()) {
                c.frames += 1;
            }
        }
        for s in out.joint_samples() {
            placed.insert((s.frame, s.digit, s.joint), s.position);
        }
    }
    Ok((placed, counts))
}

fn truth_of<'a>(recordings: &'a [HandTruthRecording], name: &str) -> Option<&'a [HandJointSample]> {
    recordings
        .iter()
        .find(|r| r.digit.is_none() && r.name == name)
        .map(|r| r.joints.as_slice())
}

/// The six-receiver trial tracked and compared joint by joint.
fn six_receiver(
    model: &HandModel,
    frames: &[Frame],
    truth: &[HandJointSample],
) -> anyhow::Result<TrackingErrors> {
    let (placed, counts) = track(model, frames)?;
    let mut joints = Vec::new();
    for digit in model.digit_list() {
        for joint in Joint::ALL {
            let d: Vec<f64> = truth
                .iter()
                .filter(|s| s.digit == digit && s.joint == joint)
                .filter_map(|s| {
                    placed
                        .get(&(s.frame, digit, joint))
                        .map(|p| (p - s.position).norm())
                })
                .collect();
            let n = d.len();
            joints.push(TrackedJoint {
                name: digit.qualified_joint(joint),
                frames: n,
                rms_mm: (n > 0).then(|| (d.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt()),
                max_mm: d.iter().copied().reduce(f64::max),
            });
        }
    }
    Ok(TrackingErrors {
        frames: frames.len(),
        placed: counts,
        joints,
    })
}

/// The pinch trial: per finger, the tracked against the true tip-to-tip distance at
/// the frames of contact.
fn pinch(
    model: &HandModel,
    frames: &[Frame],
    truth: &[HandJointSample],
) -> anyhow::Result<Vec<PinchFinger>> {
    let (placed, _) = track(model, frames)?;
    let tips: HashMap<(u64, Digit), Point3> = truth
        .iter()
        .filter(|s| s.joint == Joint::Tip)
        .map(|s| ((s.frame, s.digit), s.position))
        .collect();
    let mut frame_ids: Vec<u64> = truth.iter().map(|s| s.frame).collect();
    frame_ids.dedup();
    let mut out = Vec::new();
    for finger in model.digit_list().into_iter().filter(|d| !d.is_thumb()) {
        let true_d: Vec<(u64, f64)> = frame_ids
            .iter()
            .filter_map(|&f| {
                let (a, b) = (tips.get(&(f, Digit::Thumb))?, tips.get(&(f, finger))?);
                Some((f, (a - b).norm()))
            })
            .collect();
        let Some(min) = true_d.iter().map(|&(_, d)| d).reduce(f64::min) else {
            continue;
        };
        let pairs: Vec<(f64, f64)> = true_d
            .iter()
            .filter(|&&(_, d)| d <= min + CONTACT_BAND_MM)
            .filter_map(|&(f, d)| {
                let a = placed.get(&(f, Digit::Thumb, Joint::Tip))?;
                let b = placed.get(&(f, finger, Joint::Tip))?;
                Some((d, (a - b).norm()))
            })
            .collect();
        let n = pairs.len();
        let mean = |v: &mut dyn Iterator<Item = f64>| (n > 0).then(|| v.sum::<f64>() / n as f64);
        out.push(PinchFinger {
            finger,
            frames: n,
            true_mm: mean(&mut pairs.iter().map(|p| p.0)),
            tracked_mm: mean(&mut pairs.iter().map(|p| p.1)),
            error_mean_mm: mean(&mut pairs.iter().map(|p| p.1 - p.0)),
            error_rms_mm: mean(&mut pairs.iter().map(|p| (p.1 - p.0).powi(2))).map(f64::sqrt),
            error_max_mm: pairs.iter().map(|p| (p.1 - p.0).abs()).reduce(f64::max),
        });
    }
    Ok(out)
}

/// Every figure of a hand model against the truth of its simulated session.
pub fn hand_truth_figures(
    capture: &HandCapture,
    model: &HandModel,
    truth: &HandTruth,
    recordings: &[HandTruthRecording],
) -> anyhow::Result<HandTruthFigures> {
    let mut digits = Vec::new();
    let mut cmc = None;
    for (&digit, m) in &model.digits {
        let t = truth
            .digits
            .iter()
            .find(|t| t.digit == digit)
            .ok_or_else(|| anyhow::anyhow!("truth.json: digits: no {digit} (the model has it)"))?;
        digits.push(digit_errors(digit, &m.chain, t));
        if let (Some(c), Some(tc)) = (&m.cmc, &t.cmc) {
            cmc = Some(cmc_errors(c, &m.chain.reference_receivers.dorsum, tc));
        }
    }
    let trial = |name: &str| {
        let frames = capture.trial(name)?;
        Some((frames.frames.as_slice(), truth_of(recordings, name)?))
    };
    let six_receiver = trial(SIX_RECEIVER)
        .map(|(f, t)| six_receiver(model, f, t))
        .transpose()?;
    let pinch = match trial(PINCH) {
        Some((f, t)) if model.digits.contains_key(&Digit::Thumb) => Some(pinch(model, f, t)?),
        _ => None,
    };
    Ok(HandTruthFigures {
        digits,
        cmc,
        six_receiver,
        pinch,
    })
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.decimals$}"))
}

impl HandTruthFigures {
    /// The tables: the model per digit, the thumb CMC, the six-receiver tracking and
    /// the pinch, each against the truth.
    pub fn to_table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "Hand model vs truth (reference posture)");
        let _ = writeln!(
            s,
            "{:<12} {:>10} {:>9} {:>6}",
            "joint", "centre mm", "axis deg", "sign"
        );
        for d in &self.digits {
            for (k, c) in d.centre_mm.iter().enumerate() {
                let (axis, sign) = d.axis_deg.get(k).map_or(("-".to_owned(), "-"), |a| {
                    (
                        format!("{:.2}", a.deg),
                        if a.sign_right { "ok" } else { "WRONG" },
                    )
                });
                let _ = writeln!(
                    s,
                    "{:<12} {:>10.2} {:>9} {:>6}",
                    c.name, c.value, axis, sign
                );
            }
        }
        let _ = writeln!(s, "{:<18} {:>16}", "bone", "length error mm");
        for d in &self.digits {
            for l in &d.length_mm {
                let _ = writeln!(s, "{:<18} {:>+16.2}", l.name, l.value);
            }
        }
        if let Some(c) = &self.cmc {
            let _ = writeln!(s, "\nThumb CMC axes vs truth");
            let _ = writeln!(
                s,
                "{:<10} {:>14} {:>9} {:>8} {:>6}",
                "axis", "direction deg", "place mm", "foot mm", "sign"
            );
            for (name, a) in [("flexion", &c.flexion), ("abduction", &c.abduction)] {
                let _ = writeln!(
                    s,
                    "{name:<10} {:>14.2} {:>9.2} {:>8.2} {:>6}",
                    a.direction_deg,
                    a.place_mm,
                    a.foot_mm,
                    if a.sign_right { "ok" } else { "WRONG" }
                );
            }
            let _ = writeln!(
                s,
                "cmc centre {:.2} mm; axes {:.2} mm apart (truth {:.2}), at {:.1}° (truth {:.1})",
                c.centre_mm,
                c.separation_mm[0],
                c.separation_mm[1],
                c.angle_between_deg[0],
                c.angle_between_deg[1]
            );
        }
        if let Some(t) = &self.six_receiver {
            let placed: Vec<String> = t
                .placed
                .iter()
                .map(|p| format!("{} {}", p.digit, p.frames))
                .collect();
            let _ = writeln!(
                s,
                "\nSix-receiver tracking vs truth (trials/six_receiver.csv, {} frames; placed: {})",
                t.frames,
                placed.join(", ")
            );
            let _ = writeln!(
                s,
                "{:<12} {:>7} {:>8} {:>8}",
                "joint", "frames", "RMS mm", "max mm"
            );
            for j in &t.joints {
                let _ = writeln!(
                    s,
                    "{:<12} {:>7} {:>8} {:>8}",
                    j.name,
                    j.frames,
                    opt(j.rms_mm, 2),
                    opt(j.max_mm, 2)
                );
            }
        }
        if let Some(p) = &self.pinch {
            let _ = writeln!(
                s,
                "\nPinch vs truth (trials/pinch.csv): thumb tip to fingertip at contact (true distance within {CONTACT_BAND_MM} mm of its least)"
            );
            let _ = writeln!(
                s,
                "{:<8} {:>7} {:>8} {:>11} {:>9} {:>9} {:>9}",
                "finger", "frames", "true mm", "tracked mm", "error mm", "RMS mm", "max mm"
            );
            for f in p {
                let _ = writeln!(
                    s,
                    "{:<8} {:>7} {:>8} {:>11} {:>9} {:>9} {:>9}",
                    f.finger.name(),
                    f.frames,
                    opt(f.true_mm, 2),
                    opt(f.tracked_mm, 2),
                    opt(f.error_mean_mm, 2),
                    opt(f.error_rms_mm, 2),
                    opt(f.error_max_mm, 2)
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use phalanx_core::math::Rotation3;
    use phalanx_core::pose::Pose;

    /// A model axis 2° off the true one, its foot 1.5 mm across the axis and 2 mm
    /// along it, in a dorsum frame turned and shifted in the world: the direction
    /// error is 2° (and 2° again with its sign flipped, the sign then wrong), the
    /// place 1.5 mm, the foot 2.5 mm.
    #[test]
    fn a_cmc_axis_error_is_its_direction_place_and_foot() {
        let dorsum = Pose::new(
            Rotation3::from_euler_angles(0.3, -0.2, 1.1),
            Vector3::new(100.0, -20.0, 35.0),
        );
        let true_axis = Vector3::new(0.0, 0.0, 1.0);
        let true_foot = Point3::new(10.0, 5.0, -3.0);
        let turn = Rotation3::from_axis_angle(&Vector3::x_axis(), 2f64.to_radians());
        let world_dir = turn * true_axis;
        let world_foot = true_foot + Vector3::new(0.0, 1.5, 0.0) + true_axis * 2.0;
        let axis = AxisInFrame {
            point_mm: dorsum.inverse_transform_point(&world_foot),
            direction: dorsum.inverse_transform_vector(&world_dir),
        };
        let e = cmc_axis_error(&axis, &dorsum, &true_axis, &true_foot);
        assert!((e.direction_deg - 2.0).abs() < 1e-9, "{e:?}");
        assert!(e.sign_right);
        // The model's line passes 1.5 mm from the true foot, less the 2° tilt's
        // 2 mm × sin 2° along it.
        assert!(
            (e.place_mm - 1.5).abs() < 2.0 * 2f64.to_radians().sin() + 1e-9,
            "{e:?}"
        );
        assert!((e.foot_mm - 2.5).abs() < 1e-9, "{e:?}");
        let flipped = AxisInFrame {
            direction: -axis.direction,
            ..axis
        };
        let f = cmc_axis_error(&flipped, &dorsum, &true_axis, &true_foot);
        assert!(
            (f.direction_deg - 2.0).abs() < 1e-9 && !f.sign_right,
            "{f:?}"
        );
    }
}
