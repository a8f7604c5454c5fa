//! Segment frames: where each finger bone is, frame by frame, as an anatomical frame
//! in the world (METHODS §2's advanced calibration carried through time).
//!
//! A segment's frame is the model's `R_WSeg = R_WS · R_SSeg` (`x` along the bone
//! towards its proximal end, `y` the sagittal plane's normal oriented so that a
//! positive turn about it is flexion, `z = x × y` palmar), with its origin at the
//! segment's proximal joint: the MP for the proximal phalanx, the PIP for the middle,
//! the DIP for the distal. The dorsum (the metacarpal) has no modelled proximal joint;
//! its origin is the MP, the one joint of it the model knows.
//!
//! - [`segments_fk`]: every receiver present gives its segment (thesis 4-2-2).
//! - [`segments_ik`]: the dorsum and distal receivers give theirs; the middle and
//!   proximal phalanges follow from the distal one by turning back about the model's
//!   DIP and PIP axes by the IK's angles (the chain's hinges, thesis chapter 5).
//!
//! Joint angles ([`crate::kinematics::angles`]) and the live stream out of the
//! application (OpenIGTLink) are both computed from these frames.

use crate::kinematics::fk::{FkFrame, fk_frame};
use crate::kinematics::ik::IkSolution;
use crate::math::{Point3, Rotation3, Vector3};
use crate::model::{FingerModel, PerReceiver};
use crate::pose::Pose;
use crate::sample::{Frame, Segment};
use nalgebra::Unit;

/// The four finger segments, in chain order.
pub const FINGER_SEGMENTS: [Segment; 4] = [
    Segment::Dorsum,
    Segment::Proximal,
    Segment::Middle,
    Segment::Distal,
];

/// Each finger segment's frame in the world at one device frame (`None`: not known in
/// this frame, e.g. its receiver dropped out). The pose's rotation is the segment
/// frame `R_WSeg`, its translation the segment's origin (its proximal joint), mm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentFrames {
    /// The hand dorsum (metacarpal); origin at the MP.
    pub dorsum: Option<Pose>,
    /// The proximal phalanx; origin at the MP.
    pub proximal: Option<Pose>,
    /// The middle phalanx; origin at the PIP.
    pub middle: Option<Pose>,
    /// The distal phalanx; origin at the DIP.
    pub distal: Option<Pose>,
}

impl SegmentFrames {
    /// The frame of one finger segment (`stylus` has none).
    pub fn get(&self, segment: Segment) -> Option<&Pose> {
        match segment {
            Segment::Dorsum => self.dorsum.as_ref(),
            Segment::Proximal => self.proximal.as_ref(),
            Segment::Middle => self.middle.as_ref(),
            Segment::Distal => self.distal.as_ref(),
            Segment::Stylus => None,
        }
    }

    /// `(segment, frame)` for each of [`FINGER_SEGMENTS`] that is known.
    pub fn known(&self) -> impl Iterator<Item = (Segment, &Pose)> + '_ {
        FINGER_SEGMENTS
            .into_iter()
            .filter_map(|s| self.get(s).map(|p| (s, p)))
    }
}

/// The receiver-to-segment rotation `R_SSeg` of a finger segment.
fn segment_in_receiver(model: &FingerModel, segment: Segment) -> Option<Rotation3> {
    let r = &model.segment_in_receiver;
    match segment {
        Segment::Dorsum => Some(r.dorsum),
        Segment::Proximal => Some(r.proximal),
        Segment::Middle => Some(r.middle),
        Segment::Distal => Some(r.distal),
        Segment::Stylus => None,
    }
}

/// The segment frames at the reference posture, world: `R_WS(ref) · R_SSeg`.
pub(crate) fn reference_segment_rotations(model: &FingerModel) -> PerReceiver<Rotation3> {
    let (r, s) = (&model.reference_receivers, &model.segment_in_receiver);
    PerReceiver {
        dorsum: r.dorsum.rotation * s.dorsum,
        proximal: r.proximal.rotation * s.proximal,
        middle: r.middle.rotation * s.middle,
        distal: r.distal.rotation * s.distal,
    }
}

fn receiver(model: &FingerModel, frame: &Frame, segment: Segment) -> Option<Pose> {
    frame.pose(model.stations.station(segment)?).copied()
}

fn segment_pose(model: &FingerModel, segment: Segment, receiver: &Pose, origin: Point3) -> Pose {
    let r_sseg = segment_in_receiver(model, segment).unwrap_or_else(Rotation3::identity);
    Pose::new(receiver.rotation * r_sseg, origin.coords)
}

/// The segment frames of one frame from every receiver present (forward kinematics,
/// thesis 4-2-2): a segment is known when its receiver is in the frame. Its origin is
/// its proximal joint as [`crate::kinematics::fk`] places it (the mean of the
/// placements from the two receivers that carry the joint), so the origins are the
/// joints of `joints.csv`.
pub fn segments_fk(model: &FingerModel, frame: &Frame) -> SegmentFrames {
    segments_of_fk(model, frame, &fk_frame(model, frame))
}

/// [`segments_fk`] from the frame's forward kinematics already computed (the studio
/// needs both every frame and computes them once).
pub fn segments_of_fk(model: &FingerModel, frame: &Frame, fk: &FkFrame) -> SegmentFrames {
    let mp = fk.mp.position();
    let pip = fk.pip.position();
    let dip = fk.dip.position();
    let seg = |segment: Segment, origin: Option<Point3>| {
        let r = receiver(model, frame, segment)?;
        Some(segment_pose(model, segment, &r, origin?))
    };
    SegmentFrames {
        dorsum: seg(Segment::Dorsum, mp),
        proximal: seg(Segment::Proximal, mp),
        middle: seg(Segment::Middle, pip),
        distal: seg(Segment::Distal, dip),
    }
}

/// `R(axis, angle)`, `None` for a degenerate axis.
fn turn(axis: &Vector3, angle_rad: f64) -> Option<Rotation3> {
    let axis = Unit::try_new(*axis, 1e-12)?;
    angle_rad
        .is_finite()
        .then(|| Rotation3::from_axis_angle(&axis, angle_rad))
}

/// The segment frames of one frame from the two-receiver IK (thesis chapter 5): the
/// dorsum and distal frames from their receivers; the middle phalanx is the distal one
/// turned back about the model's DIP axis by the IK's DIP angle, the proximal the
/// middle one turned back about the PIP axis by the PIP angle (the chain's hinges:
/// `S_distal = S_middle · R(a_dip, θ_dip)` for the motions `S` since the reference,
/// the axes at the reference). Origins: the IK's MP, PIP and DIP.
pub fn segments_ik(
    model: &FingerModel,
    dorsum: &Pose,
    distal: &Pose,
    solution: &IkSolution,
) -> SegmentFrames {
    let reference = reference_segment_rotations(model);
    let joints = &solution.joints;
    let distal_motion = distal.rotation * model.reference_receivers.distal.rotation.inverse();
    let middle_motion = turn(&model.axes.dip, -solution.angles.dip_rad).map(|r| distal_motion * r);
    let proximal_motion =
        middle_motion.and_then(|m| turn(&model.axes.pip, -solution.angles.pip_rad).map(|r| m * r));
    SegmentFrames {
        dorsum: Some(segment_pose(model, Segment::Dorsum, dorsum, joints.mp)),
        proximal: proximal_motion.map(|m| Pose::new(m * reference.proximal, joints.mp.coords)),
        middle: middle_motion.map(|m| Pose::new(m * reference.middle, joints.pip.coords)),
        distal: Some(segment_pose(model, Segment::Distal, distal, joints.dip)),
    }
}
