//! The data contract of the skeletal finger model (thesis 4-1-4, METHODS §7): what
//! `model.json` holds (FORMATS.md) and what `fk` and `ik` read, plus the build's options
//! and quality figures. Plain data: the builder is in `build`, the file in
//! `file`.

use super::{Finding, SelectionReason};
use crate::capture::{JointAxes, JointPositions, SegmentLengths};
pub use crate::capture::{JointPositionsOf, PerJoint};
use crate::cycles::CycleOptions;
use crate::math::{Point3, Rotation3, Vector3};
use crate::pivot::{LandmarkFit, PivotFit};
use crate::pose::Pose;
use crate::sample::{Hand, Joint, Segment, StationMap};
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
pub type ModelJoints = PerJoint<JointInReceivers>;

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
    pub quality: ModelQuality,
}

impl FingerModel {
    /// The quality report (a copy of `quality`).
    pub fn quality_report(&self) -> Option<ModelQuality> {
        Some(self.quality.clone())
    }

    /// The joint's receivers and its data, MP (dorsum → proximal), PIP, DIP.
    pub fn joint(&self, joint: Joint) -> Option<&JointInReceivers> {
        match joint {
            Joint::Mp => Some(&self.joints.mp),
            Joint::Pip => Some(&self.joints.pip),
            Joint::Dip => Some(&self.joints.dip),
            Joint::Tip => None,
        }
    }
}

/// How the joint axes are estimated (METHODS §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AxisMethod {
    /// Symmetrical axis of rotation approach (Ehrig et al. 2007): one solve, all cycles.
    #[default]
    Sara,
    /// The thesis's line fit through the per-cycle centres (eq. 4.1).
    Thesis,
}

impl AxisMethod {
    /// `sara` or `thesis`.
    pub fn name(self) -> &'static str {
        match self {
            AxisMethod::Sara => "sara",
            AxisMethod::Thesis => "thesis",
        }
    }
}

/// Options of [`build_model`].
// Each switch is an independent choice of the build, serialised as a flag; an enum per
// pair would only rename them.
#[allow(clippy::struct_excessive_bools)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BuildOptions {
    /// Estimated (`user`) or orthogonal axes.
    pub axes: AxesKind,
    /// How to estimate the axes.
    pub axis_method: AxisMethod,
    /// The grasp cycle extraction.
    pub cycles: CycleOptions,
    /// Solve each joint centre with the receivers' offsets drifting linearly with the
    /// joint angle ([`crate::joint::score_with_drift`]), taking the offset at the
    /// reference posture: the first-order soft-tissue-artefact model. `false` is plain
    /// SCoRE over the grasp (the thesis's centre).
    #[serde(default = "yes")]
    pub artefact_drift: bool,
    /// Give the MP its flexion axis at the reference posture
    /// ([`crate::joint::flexion_axis_at_reference`]) rather than the mean hinge axis of
    /// the grasp: the MP abducts as it flexes, so it is not a hinge.
    #[serde(default = "yes")]
    pub mp_reference_axis: bool,
    /// Let the data decide, joint by joint, whether the drifting-offset centre
    /// ([`BuildOptions::artefact_drift`], then only *allowed*) is used: see
    /// [`choose_estimators`]. `false` uses it wherever it is asked for, as before this
    /// option existed.
    #[serde(default = "yes")]
    pub choose_centres_from_data: bool,
    /// The same for the MP's reference-posture axis ([`BuildOptions::mp_reference_axis`]).
    #[serde(default = "yes")]
    pub choose_mp_axis_from_data: bool,
    /// Correct the stylus tip for the tracker's systematic error as the pivot measured it
    /// ([`crate::pivot::StylusCorrection`]) when digitising the landmarks and the target
    /// notches. Off by default: the study of what it buys is in
    /// `synth::study` (it moves the landmarks by a fraction of a millimetre).
    #[serde(default)]
    pub stylus_correction: bool,
    /// Where the data chose plain SCoRE ([`BuildOptions::choose_centres_from_data`]), take
    /// the whole-chain fit's centres instead (METHODS §6b: SCoRE over every grasp frame,
    /// fused with the landmark priors where the two agree within their measured
    /// uncertainties).
    #[serde(default = "yes")]
    pub chain_fit: bool,
}

fn yes() -> bool {
    true
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            axes: AxesKind::User,
            axis_method: AxisMethod::default(),
            cycles: CycleOptions::default(),
            artefact_drift: true,
            mp_reference_axis: true,
            choose_centres_from_data: true,
            choose_mp_axis_from_data: true,
            stylus_correction: false,
            chain_fit: true,
        }
    }
}

/// How a joint centre was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CentreMethod {
    /// Plain SCoRE over the grasp (the thesis's centre).
    Score,
    /// SCoRE with the sliding receivers' offsets drifting with the joint angle.
    Drift,
    /// The whole-chain fit (METHODS §6b): SCoRE over every grasp frame, with the
    /// landmark priors where they agree with it.
    Chain,
    /// The thumb's CMC: the midpoint of its two axes' common perpendicular, from the
    /// two-axis fit over the thumb's motions (METHODS §17), never the grasp's SCoRE.
    Cmc,
}

impl CentreMethod {
    /// `score`, `drift`, `chain` or `cmc`.
    pub fn name(self) -> &'static str {
        match self {
            CentreMethod::Score => "score",
            CentreMethod::Drift => "drift",
            CentreMethod::Chain => "chain",
            CentreMethod::Cmc => "cmc",
        }
    }
}

/// How the MP axis was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MpAxisMethod {
    /// The mean hinge axis of the grasp (the thesis's).
    Hinge,
    /// The flexion axis at the reference posture.
    Reference,
}

impl MpAxisMethod {
    /// `hinge` or `reference` (the values of `--mp-axis`).
    pub fn name(self) -> &'static str {
        match self {
            MpAxisMethod::Hinge => "hinge",
            MpAxisMethod::Reference => "reference",
        }
    }
}

/// Which estimators a model was built with, and why (`quality.selection` in model.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSelection {
    /// Whether the data chose the centres ([`BuildOptions::choose_centres_from_data`]) or
    /// the options did.
    pub from_data: bool,
    /// Whether the data chose the MP axis.
    #[serde(default)]
    pub mp_axis_from_data: bool,
    /// The centre solve of each joint.
    pub centre: PerJoint<CentreMethod>,
    /// The MP axis.
    pub mp_axis: MpAxisMethod,
    /// One per decision, with the figures it rests on (in model.json, its sentence).
    pub reasons: Vec<Finding<SelectionReason>>,
}

/// One landmark's quality.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkQuality {
    /// The receiver whose frame the landmark was averaged in.
    pub carrier: Segment,
    /// The fit (position in the carrier frame, spread, frames).
    pub fit: LandmarkFit,
    /// The landmark in the world at the reference posture, mm.
    pub world: Point3,
    /// Its distance from the sagittal plane, mm.
    pub plane_distance_mm: f64,
}

/// The sagittal plane (FORMATS.md, METHODS §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SagittalPlane {
    /// A point of the plane (the landmarks' mean), world, mm.
    pub point: Point3,
    /// Unit normal, oriented so that positive rotation about it is flexion.
    pub normal: Vector3,
    /// The landmark line's direction, from the fingertip towards the MP.
    pub line_direction: Vector3,
    /// RMS distance of the landmarks from their line, mm.
    pub line_rms_mm: f64,
}

/// One grasp cycle of a joint, in recording time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleTimes {
    /// The trough before the flexion, s.
    pub start_s: f64,
    /// The most flexed frame, s.
    pub peak_s: f64,
    /// The trough after the extension, s.
    pub end_s: f64,
    /// Dynamic frames used.
    pub dynamic_frames: usize,
}

/// Quality of one joint's estimation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointQuality {
    /// The grasp cycles found.
    pub cycles: Vec<CycleTimes>,
    /// Range of motion in the grasp, degrees.
    pub range_deg: f64,
    /// SCoRE over all dynamic frames: residual RMS, mm.
    pub score_residual_rms_mm: f64,
    /// SCoRE singular values, largest first.
    pub singular_values: [f64; 6],
    /// The SARA axis, world at the reference posture, flexion-positive.
    pub sara_axis: Vector3,
    /// The thesis line-fit axis, when defined.
    pub thesis_axis: Option<Vector3>,
    /// Why the thesis axis is undefined, if it is (in model.json, the error's sentence).
    pub thesis_axis_error: Option<Finding<crate::joint::JointError>>,
    /// Angle between the SARA and thesis axes, degrees.
    pub sara_thesis_angle_deg: Option<f64>,
    /// The method whose axis the user model uses (SARA when the thesis fit is undefined).
    pub axis_method_used: AxisMethod,
    /// Each cycle's SCoRE centre distance to the SARA axis, mm.
    pub cycle_centre_to_sara_axis_mm: Vec<f64>,
    /// Each cycle's SCoRE centre distance to the thesis axis, mm.
    pub cycle_centre_to_thesis_axis_mm: Option<Vec<f64>>,
    /// Each cycle's SCoRE residual RMS, mm.
    pub cycle_residual_rms_mm: Vec<f64>,
    /// Angle between the estimated axis and the sagittal plane's normal, degrees.
    pub tilt_from_plane_normal_deg: f64,
    /// The artefact-aware (drifting-offset) centre solve, when it was made (also where it
    /// was then not used, [`ModelSelection`]): how much of plain SCoRE's residual it
    /// explains and how far it moves the centre.
    #[serde(default)]
    pub drift: Option<DriftDiagnostics>,
    /// The white-noise part of plain SCoRE's residual, mm (3-D RMS), from its second
    /// differences between consecutive frames ([`residual_noise_floor_mm`]): the residual a
    /// model that describes everything but the noise would leave.
    #[serde(default)]
    pub residual_noise_floor_mm: Option<f64>,
    /// MP: the angle between the flexion axis at the reference posture and the grasp's
    /// mean hinge axis, degrees (when the expansion is defined).
    #[serde(default)]
    pub reference_axis_from_hinge_deg: Option<f64>,
}

/// What the drifting-offset centre solve ([`crate::joint::score_with_drift`]) of one joint
/// did, against plain SCoRE over the same frames: the evidence for and against it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriftDiagnostics {
    /// Residual RMS with the drift, mm (plain SCoRE's is [`JointQuality::score_residual_rms_mm`]).
    pub residual_rms_mm: f64,
    /// The part of plain SCoRE's residual variance the drift explains, `1 − (r_drift / r_plain)²`.
    pub explained_fraction: f64,
    /// How far the (parent, child) receiver's offset drifts per 90° of the joint's flexion, mm.
    pub drift_per_90deg_mm: [f64; 2],
    /// Distance across the axis between the drifting-offset centre at the reference and
    /// plain SCoRE's centre line, mm.
    pub centre_shift_mm: f64,
    /// Distance across the axis between the drifting-offset centres solved on the even
    /// and on the odd cycles alone, mm.
    pub split_shift_mm: Option<f64>,
    /// The same for plain SCoRE's centres, mm.
    pub plain_split_shift_mm: Option<f64>,
}

/// Every quality figure of a model build.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelQuality {
    /// The axis method asked for.
    pub axis_method: AxisMethod,
    /// Stylus pivot calibration.
    pub pivot: PivotFit,
    /// Landmarks, in order mp, pip, dip, tip.
    pub landmarks: JointPositionsOf<LandmarkQuality>,
    /// The sagittal plane.
    pub sagittal_plane: SagittalPlane,
    /// Per joint.
    pub joints: PerJoint<JointQuality>,
    /// Reference frames averaged per receiver.
    pub reference_frames: usize,
    /// Largest rotation of any receiver from its mean during the reference recording, degrees.
    pub reference_sway_deg: f64,
    /// Which centre and MP-axis estimators were used, and why.
    #[serde(default)]
    pub selection: Option<ModelSelection>,
    /// The bone lengths outside the adult human range ([`crate::anthropometry`]; in
    /// model.json, in words); empty when all are plausible.
    #[serde(default)]
    pub length_warnings: Vec<Finding<crate::anthropometry::LengthWarning>>,
    /// The stylus correction the landmarks were digitised with, when asked for
    /// ([`BuildOptions::stylus_correction`]).
    #[serde(default)]
    pub stylus_correction: Option<crate::pivot::StylusCorrection>,
}
