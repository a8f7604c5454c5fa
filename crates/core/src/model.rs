//! `FingerModel`: the skeletal finger model of one subject (thesis 4-1-4, METHODS §7),
//! serialised as `model.json` (FORMATS.md). The file alone drives `fk` and `ik`.
//!
//! The data layout below is the contract between model building and kinematics;
//! building it from a session is the job of this module's builder.

use crate::capture::{JointAxes, JointPositions, SegmentLengths};
use crate::math::{Point3, Rotation3, Vector3};
use crate::pose::Pose;
use crate::sample::{Hand, StationMap};
use serde::{Deserialize, Serialize};

/// Which axes a model uses (thesis 4-1-4-1 and 4-1-4-2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxesKind {
    /// The estimated joint axes.
    User,
    /// Axes orthogonal to the bones: the sagittal plane's normal (the comparison model).
    Orthogonal,
}

/// One joint as seen from its two adjacent receivers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointInReceivers {
    /// The joint centre in the parent (proximal-side) receiver's frame, mm.
    pub centre_in_parent_mm: Point3,
    /// The joint centre in the child (distal-side) receiver's frame, mm.
    pub centre_in_child_mm: Point3,
    /// The model's axis (of `axes_kind`) in the parent receiver's frame, unit, positive = flexion.
    pub axis_in_parent: Vector3,
    /// The same axis in the child receiver's frame.
    pub axis_in_child: Vector3,
}

/// The three joints in receiver frames: MP (dorsum → proximal), PIP (proximal → middle),
/// DIP (middle → distal).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelJoints {
    /// Metacarpophalangeal: parent dorsum, child proximal.
    pub mp: JointInReceivers,
    /// Proximal interphalangeal: parent proximal, child middle.
    pub pip: JointInReceivers,
    /// Distal interphalangeal: parent middle, child distal.
    pub dip: JointInReceivers,
}

/// One value per receiver of the finger.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PerReceiver<T> {
    /// The dorsum receiver's.
    pub dorsum: T,
    /// The proximal receiver's.
    pub proximal: T,
    /// The middle receiver's.
    pub middle: T,
    /// The distal (fingertip) receiver's.
    pub distal: T,
}

/// The skeletal finger model: everything `fk` and `ik` need, and the quality of each step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FingerModel {
    /// Subject identifier.
    pub subject: String,
    /// Which hand.
    pub hand: Hand,
    /// Which finger.
    pub finger: String,
    /// Estimated (`user`) or orthogonal axes.
    pub axes_kind: AxesKind,
    /// The finger's receivers (dorsum, proximal, middle, distal).
    pub stations: StationMap,
    /// Joint centres and fingertip, world frame, at the reference posture.
    pub reference: JointPositions,
    /// The model's axes, world frame, at the reference posture.
    pub axes: JointAxes,
    /// Bone lengths.
    pub lengths_mm: SegmentLengths,
    /// The mean receiver poses at the reference posture.
    pub reference_receivers: PerReceiver<Pose>,
    /// Receiver-to-segment rotations `R_SSeg` (advanced calibration, METHODS §2).
    pub segment_in_receiver: PerReceiver<Rotation3>,
    /// The joints in their adjacent receivers' frames.
    pub joints: ModelJoints,
    /// The fingertip in the distal receiver's frame, mm.
    pub tip_in_distal_mm: Point3,
    /// Per-step quality figures (pivot RMS, centre-to-axis distances, cycles used, ...).
    pub quality: serde_json::Value,
}
