//! Forward kinematics from every receiver (thesis 4-2-2, 4-2-3; METHODS §8).
//!
//! Each joint centre is fixed in both adjacent receivers' frames: per frame it is
//! placed from each, and their disagreement is the quality figure that flags sensor
//! slip or magnetic distortion. The model fingertip is the DIP centre plus the distal
//! bone rotated about the model's DIP axis by the DIP angle (the twist of the
//! distal-to-middle rotation about that axis), as in thesis 3-1-3 and 4-2-3.

use crate::capture::JointSample;
use crate::joint::{motion_in_parent, relative_rotation, twist_angle};
use crate::math::{Point3, Rotation3};
use crate::model::{FingerModel, joint_segments};
use crate::pose::Pose;
use crate::sample::{Frame, Joint, Segment};
use nalgebra::Unit;
use serde::{Deserialize, Serialize};

/// One joint in one frame, placed from each adjacent receiver present.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlacedJoint {
    /// From the parent (proximal-side) receiver.
    pub from_parent: Option<Point3>,
    /// From the child (distal-side) receiver.
    pub from_child: Option<Point3>,
}

impl PlacedJoint {
    /// The joint position: the mean of the placements available.
    pub fn position(&self) -> Option<Point3> {
        match (self.from_parent, self.from_child) {
            (Some(a), Some(b)) => Some(nalgebra::center(&a, &b)),
            (Some(a), None) | (None, Some(a)) => Some(a),
            (None, None) => None,
        }
    }

    /// `|from_parent − from_child|`, mm, when both receivers are present.
    pub fn disagreement_mm(&self) -> Option<f64> {
        Some((self.from_parent? - self.from_child?).norm())
    }
}

/// Forward kinematics of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FkFrame {
    /// The device frame counter.
    pub frame: u64,
    /// Device time, s.
    pub t_s: f64,
    /// MP.
    pub mp: PlacedJoint,
    /// PIP.
    pub pip: PlacedJoint,
    /// DIP.
    pub dip: PlacedJoint,
    /// The reference fingertip: the tip point fixed in the distal receiver.
    pub tip: Option<Point3>,
    /// The model fingertip by the DIP twist (needs the middle and distal receivers).
    pub model_tip: Option<Point3>,
    /// The model's DIP angle, radians (positive = flexion).
    pub dip_angle_rad: Option<f64>,
}

impl FkFrame {
    /// The placed joint for `mp`, `pip` or `dip`.
    pub fn joint(&self, joint: Joint) -> Option<&PlacedJoint> {
        match joint {
            Joint::Mp => Some(&self.mp),
            Joint::Pip => Some(&self.pip),
            Joint::Dip => Some(&self.dip),
            Joint::Tip => None,
        }
    }

    /// The position of a joint (for `tip`, the reference fingertip).
    pub fn position(&self, joint: Joint) -> Option<Point3> {
        match joint {
            Joint::Tip => self.tip,
            j => self.joint(j).and_then(PlacedJoint::position),
        }
    }
}

fn receiver_pose(model: &FingerModel, frame: &Frame, segment: Segment) -> Option<Pose> {
    frame.pose(model.stations.station(segment)?).copied()
}

fn reference_pose(model: &FingerModel, segment: Segment) -> Pose {
    let r = &model.reference_receivers;
    match segment {
        Segment::Dorsum => r.dorsum,
        Segment::Proximal => r.proximal,
        Segment::Middle => r.middle,
        Segment::Distal | Segment::Stylus => r.distal,
    }
}

/// The model's angle of a joint (radians, positive = flexion): the twist about the
/// model's axis of the child's rotation relative to the parent since the reference.
pub fn joint_angle(model: &FingerModel, joint: Joint, parent: &Pose, child: &Pose) -> Option<f64> {
    let (ps, cs) = joint_segments(joint)?;
    let j = model.joint(joint)?;
    let rel_ref = relative_rotation(&reference_pose(model, ps), &reference_pose(model, cs));
    let motion = motion_in_parent(&relative_rotation(parent, child), &rel_ref);
    Some(twist_angle(&motion, &j.axis_in_parent))
}

/// The model fingertip from the middle receiver and the DIP angle (thesis 3-1-3):
/// the distal bone of the reference posture rotated about the model's DIP axis.
pub fn model_fingertip(model: &FingerModel, middle: &Pose, distal: &Pose) -> Option<Point3> {
    let theta = joint_angle(model, Joint::Dip, middle, distal)?;
    let dip = &model.joints.dip;
    let tip_in_middle = model
        .reference_receivers
        .middle
        .inverse_transform_point(&model.reference.tip);
    let axis = Unit::try_new(dip.axis_in_parent, 1e-12)?;
    let bone = Rotation3::from_axis_angle(&axis, theta) * (tip_in_middle - dip.centre_in_parent_mm);
    Some(middle.transform_point(&(dip.centre_in_parent_mm + bone)))
}

/// Forward kinematics of one frame from every receiver present.
///
/// ```
/// use phalanx_core::kinematics::fk::fk_frame;
/// use phalanx_core::model::{BuildOptions, build_model};
/// use phalanx_synth::{SimConfig, Subject, simulate_session};
/// let session = simulate_session(&Subject::preset("A").unwrap(), &SimConfig::default());
/// let model = build_model(&session.capture, &BuildOptions::default()).unwrap();
/// // Every grasp frame's PIP against the truth: the model's centre error (tenths of a
/// // millimetre on `basic` data) plus the receivers' noise and skin slide.
/// let truth = &session.truth_joints.iter().find(|r| r.name == "grasp").unwrap().joints;
/// let mut worst = 0.0f64;
/// for frame in &session.capture.grasp {
///     let pip = fk_frame(&model, frame).pip.position().unwrap();
///     let true_pip = truth
///         .iter()
///         .find(|s| s.frame == frame.frame && s.joint == phalanx_core::sample::Joint::Pip)
///         .unwrap()
///         .position;
///     worst = worst.max((pip - true_pip).norm());
/// }
/// assert!(worst < 3.0, "{worst}");
/// ```
pub fn fk_frame(model: &FingerModel, frame: &Frame) -> FkFrame {
    let pose = |s| receiver_pose(model, frame, s);
    let (dorsum, proximal, middle, distal) = (
        pose(Segment::Dorsum),
        pose(Segment::Proximal),
        pose(Segment::Middle),
        pose(Segment::Distal),
    );
    let place = |j: &crate::model::JointInReceivers, parent: Option<Pose>, child: Option<Pose>| {
        PlacedJoint {
            from_parent: parent.map(|p| p.transform_point(&j.centre_in_parent_mm)),
            from_child: child.map(|c| c.transform_point(&j.centre_in_child_mm)),
        }
    };
    let (model_tip, dip_angle_rad) = match (middle, distal) {
        (Some(m), Some(d)) => (
            model_fingertip(model, &m, &d),
            joint_angle(model, Joint::Dip, &m, &d),
        ),
        _ => (None, None),
    };
    FkFrame {
        frame: frame.frame,
        t_s: frame.t_s,
        mp: place(&model.joints.mp, dorsum, proximal),
        pip: place(&model.joints.pip, proximal, middle),
        dip: place(&model.joints.dip, middle, distal),
        tip: distal.map(|d| d.transform_point(&model.tip_in_distal_mm)),
        model_tip,
        dip_angle_rad,
    }
}

/// Forward kinematics of a whole recording.
pub fn fk_recording(model: &FingerModel, frames: &[Frame]) -> Vec<FkFrame> {
    frames.iter().map(|f| fk_frame(model, f)).collect()
}

/// The rows of `joints.csv`: one per joint per frame where a receiver carrying it is present.
pub fn joint_samples(frames: &[FkFrame]) -> Vec<JointSample> {
    frames
        .iter()
        .flat_map(|f| {
            Joint::ALL.into_iter().filter_map(move |joint| {
                Some(JointSample {
                    frame: f.frame,
                    t_s: f.t_s,
                    joint,
                    position: f.position(joint)?,
                })
            })
        })
        .collect()
}
