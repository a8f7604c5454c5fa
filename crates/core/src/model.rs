//! `FingerModel`: the skeletal finger model of one subject (thesis 4-1-4, METHODS §7),
//! serialised as `model.json` (FORMATS.md). The file alone drives `fk` and `ik`.
//!
//! The data layout below is the contract between model building and kinematics;
//! building it from a session is the job of this module's builder.

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::capture::{Capture, JointAxes, JointPositions, SegmentLengths};
use crate::cycles::{CycleError, CycleOptions, extract_cycles};
use crate::joint::{
    DriftFit, JointError, distance_to_line, fit_line, flexion_axis_at_reference, flexion_sign,
    motion_in_parent, relative_rotation, sara_axis, score, score_with_drift, thesis_axis,
    twist_angle,
};
use crate::math::{Matrix3, Point3, Rotation3, Vector3};
use crate::pivot::{
    LandmarkError, LandmarkFit, PivotError, PivotFit, StylusCorrection, fit_pivot,
    locate_landmark_with,
};
use crate::pose::{Pose, angle_between, mean_pose, rotation_angle};
use crate::sample::{Frame, Hand, Joint, Segment, Station, StationMap};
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
    pub quality: ModelQuality,
}

/// The `format` tag of `model.json`.
pub const MODEL_FORMAT: &str = "phalanx-model/1";

impl FingerModel {
    /// `model.json` text (FORMATS.md): the model with its `format` tag first.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        let mut value = serde_json::to_value(self)?;
        let mut tagged = serde_json::Map::new();
        tagged.insert("format".into(), MODEL_FORMAT.into());
        if let serde_json::Value::Object(map) = &mut value {
            tagged.append(map);
        }
        serde_json::to_string_pretty(&serde_json::Value::Object(tagged))
    }

    /// Parses `model.json` text, checking its `format` tag.
    pub fn from_json(text: &str) -> Result<Self, ModelFileError> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(ModelFileError::Json)?;
        match value.get("format").and_then(serde_json::Value::as_str) {
            Some(MODEL_FORMAT) => {}
            other => {
                return Err(ModelFileError::Format {
                    found: other.map(str::to_owned),
                });
            }
        }
        serde_json::from_value(value).map_err(ModelFileError::Json)
    }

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

/// A `model.json` that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelFileError {
    /// Not JSON, or a field is missing or mistyped.
    #[error("model.json: {0}")]
    Json(serde_json::Error),
    /// The `format` tag is missing or unknown.
    #[error("model.json: format is {found:?}, expected \"phalanx-model/1\"")]
    Format {
        /// The tag found.
        found: Option<String>,
    },
}

/// One value per hinge-like joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerJoint<T> {
    /// Metacarpophalangeal.
    pub mp: T,
    /// Proximal interphalangeal.
    pub pip: T,
    /// Distal interphalangeal.
    pub dip: T,
}

impl<T> PerJoint<T> {
    /// The value of a joint (`tip` has none).
    pub fn get(&self, joint: Joint) -> Option<&T> {
        match joint {
            Joint::Mp => Some(&self.mp),
            Joint::Pip => Some(&self.pip),
            Joint::Dip => Some(&self.dip),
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
    /// notches. Off by default: issue 14's study of what it buys is in
    /// `synth::study` (it moves the landmarks by a fraction of a millimetre).
    #[serde(default)]
    pub stylus_correction: bool,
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
}

impl CentreMethod {
    /// `score` or `drift` (the values of `--centre`).
    pub fn name(self) -> &'static str {
        match self {
            CentreMethod::Score => "score",
            CentreMethod::Drift => "drift",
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
    /// One sentence per decision, with the figures it rests on.
    pub reasons: Vec<String>,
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
    /// Why the thesis axis is undefined, if it is.
    pub thesis_axis_error: Option<String>,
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
    /// The bone lengths outside the adult human range ([`crate::anthropometry`]), in words;
    /// empty when all are plausible.
    #[serde(default)]
    pub length_warnings: Vec<String>,
    /// The stylus correction the landmarks were digitised with, when asked for
    /// ([`BuildOptions::stylus_correction`]).
    #[serde(default)]
    pub stylus_correction: Option<crate::pivot::StylusCorrection>,
}

/// One value per joint and the fingertip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointPositionsOf<T> {
    /// MP.
    pub mp: T,
    /// PIP.
    pub pip: T,
    /// DIP.
    pub dip: T,
    /// Fingertip.
    pub tip: T,
}

/// Why a model could not be built: each names what to record again.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// `session.json` maps no station to a segment the model needs.
    #[error(
        "session.json maps no station to the {segment} receiver; the model needs dorsum, proximal, middle, distal and stylus"
    )]
    MissingStation {
        /// The segment.
        segment: Segment,
    },
    /// A receiver is absent from a whole recording.
    #[error(
        "{recording}: the {segment} receiver (station {station}) is in {frames} frames (need at least {needed}); check it is plugged in and record {recording} again"
    )]
    StationAbsent {
        /// The recording's file name.
        recording: String,
        /// The segment.
        segment: Segment,
        /// The station.
        station: Station,
        /// Frames where it is present.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The stylus calibration failed.
    #[error(transparent)]
    Pivot(#[from] PivotError),
    /// A landmark was not digitised.
    #[error("landmarks.csv: no {label} landmark; digitise the {label} landmark with the stylus")]
    MissingLandmark {
        /// The label.
        label: String,
    },
    /// A landmark could not be located.
    #[error(transparent)]
    Landmark(#[from] LandmarkError),
    /// The landmarks do not define a sagittal plane.
    #[error(
        "landmarks.csv: the mp, pip, dip and tip landmarks do not define a sagittal plane (their line is {angle_from_vertical_deg:.1}° from vertical, spread {spread_mm:.2} mm); digitise them again with the hand flat"
    )]
    PlaneUndefined {
        /// Angle between the landmark line and the world Z axis, degrees.
        angle_from_vertical_deg: f64,
        /// RMS spread of the landmarks along their line, mm.
        spread_mm: f64,
    },
    /// Cycle extraction failed.
    #[error("grasp.csv: {0}")]
    Cycles(#[from] CycleError),
    /// A joint solve failed.
    #[error("grasp.csv: {0}")]
    Joint(#[from] JointError),
    /// An axis lies (nearly) in the sagittal plane, so it does not cross it.
    #[error(
        "{joint}: the estimated axis is {angle_deg:.1}° from the sagittal plane's normal and does not cross the plane; record grasp.csv again with pure flexion and extension"
    )]
    AxisInPlane {
        /// The joint.
        joint: Joint,
        /// Angle between the axis and the plane normal, degrees.
        angle_deg: f64,
    },
}

const MIN_REFERENCE_FRAMES: usize = 5;
const MIN_LANDMARK_FRAMES: usize = 1;

/// The receivers on either side of a joint.
pub fn joint_segments(joint: Joint) -> Option<(Segment, Segment)> {
    match joint {
        Joint::Mp => Some((Segment::Dorsum, Segment::Proximal)),
        Joint::Pip => Some((Segment::Proximal, Segment::Middle)),
        Joint::Dip => Some((Segment::Middle, Segment::Distal)),
        Joint::Tip => None,
    }
}

/// The receiver a landmark is averaged in: the segment whose dorsal skin carries it.
/// The skin crease over a joint moves with the proximal bone of the joint.
pub fn landmark_carrier(joint: Joint) -> Segment {
    match joint {
        Joint::Mp => Segment::Dorsum,
        Joint::Pip => Segment::Proximal,
        Joint::Dip => Segment::Middle,
        Joint::Tip => Segment::Distal,
    }
}

fn station_of(map: &StationMap, segment: Segment) -> Result<Station, ModelError> {
    map.station(segment)
        .ok_or(ModelError::MissingStation { segment })
}

fn poses_of(
    frames: &[Frame],
    recording: &str,
    segment: Segment,
    station: Station,
    needed: usize,
) -> Result<Vec<Pose>, ModelError> {
    let poses: Vec<Pose> = frames
        .iter()
        .filter_map(|f| f.pose(station).copied())
        .collect();
    if poses.len() < needed {
        return Err(ModelError::StationAbsent {
            recording: recording.to_owned(),
            segment,
            station,
            frames: poses.len(),
            needed,
        });
    }
    Ok(poses)
}

/// Which of a joint's two receivers have their drift solved in its centre fit (parent,
/// child).
///
/// The proximal and middle receivers sit on the soft dorsal skin of the phalanges, which
/// the flexion of the joints at both ends of the bone stretches and folds; the dorsum
/// receiver sits over the metacarpals, which the finger's flexion does not deform, and
/// the fingertip receiver on the nail, which is fixed to the distal phalanx: MP solves the
/// proximal receiver's drift against the rigid dorsum, DIP the middle receiver's against
/// the rigid nail. The PIP has a sliding receiver on both sides, and solving both drifts
/// is ill-conditioned (a shift of the centre balanced by opposite drifts shows only at
/// third order in the angle, with one side at second: `score_with_drift`), so it takes
/// the middle receiver's drift from the DIP solve, carried over the short middle phalanx
/// (~25 mm, so a receiver turn of 1° moves it by < 0.5 mm between the two centres), and
/// solves the proximal receiver's.
pub fn drifting_receivers(joint: Joint) -> (bool, bool) {
    match joint {
        Joint::Mp => (false, true),
        Joint::Pip | Joint::Dip | Joint::Tip => (true, false),
    }
}

/// The white-noise part of a SCoRE fit's residual, mm (3-D RMS), from runs of
/// consecutive frames.
///
/// The residual `r_i = t_P + R_P c_P − t_C − R_C c_C` of a fit holds the receivers'
/// white noise and whatever the model does not describe (soft-tissue artefact, the
/// tracker's systematic error); the latter is smooth in time, the noise is not. The
/// second difference `r_{i+1} − 2 r_i + r_{i−1}` of white noise has six times its
/// variance and takes out anything smooth, so `√(mean |Δ²r|² / 6)` is the noise alone
/// (to the extent that the smooth part does not bend within three frames: at 30 frames a
/// second during a grasp, 4° of flexion per frame, it is a few percent of it).
/// `None` with fewer than 10 second differences.
pub fn residual_noise_floor_mm(
    fit: &crate::joint::ScoreFit,
    runs: &[Vec<(Pose, Pose)>],
) -> Option<f64> {
    let residual = |(p, c): &(Pose, Pose)| {
        p.translation + p.rotation * fit.centre_in_parent.coords
            - c.translation
            - c.rotation * fit.centre_in_child.coords
    };
    let mut sum = 0.0;
    let mut n = 0usize;
    for run in runs {
        let r: Vec<Vector3> = run.iter().map(residual).collect();
        for w in r.windows(3) {
            sum += (w[2] - 2.0 * w[1] + w[0]).norm_squared();
            n += 1;
        }
    }
    (n >= 10).then(|| (sum / n as f64 / 6.0).sqrt())
}

/// One joint's estimate in its parent receiver's frame.
struct JointEstimate {
    /// The drifting-offset solve, when made.
    drift: Option<DriftFit>,
    /// The relative rotation at the reference and the axis the drift's angle is taken about.
    angle_frame: (Rotation3, Vector3),
    point_in_parent: Point3,
    /// The direction along which `point_in_parent` is undetermined: the centre at the
    /// reference is where the line along it crosses the sagittal plane.
    line_in_parent: Vector3,
    axis_in_parent: Vector3,
    sara_axis_in_parent: Vector3,
    thesis_axis_in_parent: Option<Vector3>,
    quality: JointQuality,
}

/// Estimates one joint from the grasp (thesis 4-1-2, METHODS §4-6).
fn estimate_joint(
    joint: Joint,
    grasp: &[Frame],
    stations: (Station, Station),
    segments: (Segment, Segment),
    reference: (&Pose, &Pose),
    options: &BuildOptions,
    known: &dyn Fn(&Frame) -> Option<(Vector3, Vector3)>,
) -> Result<JointEstimate, ModelError> {
    let name = joint.name();
    let series: Vec<(f64, Pose, Pose, usize)> = grasp
        .iter()
        .enumerate()
        .filter_map(|(k, f)| Some((f.t_s, *f.pose(stations.0)?, *f.pose(stations.1)?, k)))
        .collect();
    if series.len() < 20 {
        let (segment, station) = if grasp.iter().all(|f| f.pose(stations.0).is_none()) {
            (segments.0, stations.0)
        } else {
            (segments.1, stations.1)
        };
        return Err(ModelError::StationAbsent {
            recording: "grasp.csv".into(),
            segment,
            station,
            frames: series.len(),
            needed: 20,
        });
    }
    let rel_ref = relative_rotation(reference.0, reference.1);
    let motions: Vec<Rotation3> = series
        .iter()
        .map(|(_, p, c, _)| motion_in_parent(&relative_rotation(p, c), &rel_ref))
        .collect();
    let t: Vec<f64> = series.iter().map(|s| s.0).collect();
    let angle: Vec<f64> = motions.iter().map(rotation_angle).collect();
    let cycles = extract_cycles(name, &t, &angle, &options.cycles)?;
    let pair = |i: usize| (series[i].1, series[i].2);
    let all_dynamic: Vec<(Pose, Pose)> = cycles
        .cycles
        .iter()
        .flat_map(|c| c.dynamic.iter().map(|&i| pair(i)))
        .collect();
    let fit = score(name, &all_dynamic, true)?;
    let sara = sara_axis(&fit);
    let sara_dir = sara.dir_in_parent * flexion_sign(&sara.dir_in_parent, &motions);
    let mut cycle_centres = Vec::with_capacity(cycles.cycles.len());
    let mut cycle_residual_rms_mm = Vec::with_capacity(cycles.cycles.len());
    for c in &cycles.cycles {
        let pairs: Vec<(Pose, Pose)> = c.dynamic.iter().map(|&i| pair(i)).collect();
        let f = score(name, &pairs, false)?;
        cycle_centres.push(f.centre_in_parent);
        cycle_residual_rms_mm.push(f.residual_rms_mm);
    }
    let thesis = thesis_axis(name, &cycle_centres);
    let thesis_line = thesis
        .as_ref()
        .ok()
        .map(|(e, a)| (*e, a * flexion_sign(a, &motions)));
    let (mut point, mut dir, used) = match (options.axis_method, thesis_line) {
        (AxisMethod::Thesis, Some((e, a))) => (e, a, AxisMethod::Thesis),
        _ => (sara.point_in_parent, sara_dir, AxisMethod::Sara),
    };
    let mut line = dir;
    let reference_axis = if joint == Joint::Mp {
        flexion_axis_at_reference(&motions, &dir)
    } else {
        None
    };
    let reference_axis_from_hinge_deg = reference_axis.map(|a| a.angle(&dir).to_degrees());
    if options.mp_reference_axis
        && let Some(a) = reference_axis
    {
        dir = a;
    }
    // Runs of consecutive frames within each cycle's dynamic period, for the noise floor.
    let mut runs: Vec<Vec<(Pose, Pose)>> = Vec::new();
    for c in &cycles.cycles {
        let mut last: Option<usize> = None;
        for &i in &c.dynamic {
            if last.is_none_or(|l| i != l + 1) {
                runs.push(Vec::new());
            }
            if let Some(run) = runs.last_mut() {
                run.push(pair(i));
            }
            last = Some(i);
        }
    }
    let noise_floor = residual_noise_floor_mm(&fit, &runs);
    let mut drift_fit = None;
    let mut drift_diagnostics = None;
    if options.artefact_drift {
        // The signed flexion of each dynamic frame (the twist about the flexion axis),
        // and what the neighbouring joints already know of the receivers' drift.
        let mut pairs = Vec::with_capacity(all_dynamic.len());
        let mut angles = Vec::with_capacity(all_dynamic.len());
        let mut known_offsets = Vec::with_capacity(all_dynamic.len());
        let mut cycle_of = Vec::with_capacity(all_dynamic.len());
        for (k_cycle, c) in cycles.cycles.iter().enumerate() {
            for &i in &c.dynamic {
                if let Some(k) = known(&grasp[series[i].3]) {
                    pairs.push(pair(i));
                    angles.push(twist_angle(&motions[i], &dir));
                    known_offsets.push(k);
                    cycle_of.push(k_cycle);
                }
            }
        }
        let drift = score_with_drift(
            name,
            &pairs,
            &angles,
            drifting_receivers(joint),
            &known_offsets,
        )?;
        // The same two solves on the even and on the odd cycles alone: how far each
        // centre moves with the data it is given.
        let half = |parity: usize| -> Option<(Point3, Point3)> {
            let keep: Vec<usize> = (0..pairs.len())
                .filter(|&i| cycle_of[i] % 2 == parity)
                .collect();
            let p: Vec<(Pose, Pose)> = keep.iter().map(|&i| pairs[i]).collect();
            let a: Vec<f64> = keep.iter().map(|&i| angles[i]).collect();
            let k: Vec<(Vector3, Vector3)> = keep.iter().map(|&i| known_offsets[i]).collect();
            let d = score_with_drift(name, &p, &a, drifting_receivers(joint), &k).ok()?;
            let s = score(name, &p, true).ok()?;
            Some((d.centre_in_parent, s.centre_in_parent))
        };
        let off_axis = |a: &Point3, b: &Point3| {
            let v = a - b;
            (v - sara_dir * v.dot(&sara_dir)).norm()
        };
        let (split, plain_split) = match (half(0), half(1)) {
            (Some(even), Some(odd)) => (
                Some(off_axis(&even.0, &odd.0)),
                Some(off_axis(&even.1, &odd.1)),
            ),
            _ => (None, None),
        };
        let ratio = drift.residual_rms_mm / fit.residual_rms_mm.max(1e-12);
        drift_diagnostics = Some(DriftDiagnostics {
            residual_rms_mm: drift.residual_rms_mm,
            explained_fraction: (1.0 - ratio * ratio).clamp(0.0, 1.0),
            drift_per_90deg_mm: [
                drift.drift_in_parent.norm() * std::f64::consts::FRAC_PI_2,
                drift.drift_in_child.norm() * std::f64::consts::FRAC_PI_2,
            ],
            centre_shift_mm: off_axis(&drift.centre_in_parent, &sara.point_in_parent),
            split_shift_mm: split,
            plain_split_shift_mm: plain_split,
        });
        point = drift.centre_in_parent;
        line = drift.undetermined_in_parent;
        drift_fit = Some(drift);
    }
    let to_world = |v: &Vector3| reference.0.rotation * v;
    let quality = JointQuality {
        cycles: cycles
            .cycles
            .iter()
            .map(|c| CycleTimes {
                start_s: t[c.start],
                peak_s: t[c.peak],
                end_s: t[c.end],
                dynamic_frames: c.dynamic.len(),
            })
            .collect(),
        range_deg: cycles.range_deg,
        score_residual_rms_mm: fit.residual_rms_mm,
        singular_values: fit.singular_values,
        sara_axis: to_world(&sara_dir),
        thesis_axis: thesis_line.map(|(_, a)| to_world(&a)),
        thesis_axis_error: thesis.as_ref().err().map(ToString::to_string),
        sara_thesis_angle_deg: thesis_line.map(|(_, a)| a.angle(&sara_dir).to_degrees()),
        axis_method_used: used,
        cycle_centre_to_sara_axis_mm: cycle_centres
            .iter()
            .map(|c| distance_to_line(c, &sara.point_in_parent, &sara_dir))
            .collect(),
        cycle_centre_to_thesis_axis_mm: thesis_line.map(|(e, a)| {
            cycle_centres
                .iter()
                .map(|c| distance_to_line(c, &e, &a))
                .collect()
        }),
        cycle_residual_rms_mm,
        tilt_from_plane_normal_deg: 0.0,
        drift: drift_diagnostics,
        residual_noise_floor_mm: noise_floor,
        reference_axis_from_hinge_deg,
    };
    Ok(JointEstimate {
        drift: drift_fit,
        angle_frame: (rel_ref, dir),
        point_in_parent: point,
        line_in_parent: line,
        axis_in_parent: dir,
        sara_axis_in_parent: sara_dir,
        thesis_axis_in_parent: thesis_line.map(|(_, a)| a),
        quality,
    })
}

/// The sagittal plane through the landmarks and the world vertical (METHODS §7).
fn sagittal_plane(landmarks: &[Point3; 4]) -> Result<SagittalPlane, ModelError> {
    let Some((point, dir, along, across)) = fit_line(landmarks) else {
        return Err(ModelError::PlaneUndefined {
            angle_from_vertical_deg: 0.0,
            spread_mm: 0.0,
        });
    };
    // From the fingertip towards the MP.
    let towards_mp = landmarks[0] - landmarks[3];
    let dir = if dir.dot(&towards_mp) < 0.0 {
        -dir
    } else {
        dir
    };
    let normal = dir.cross(&Vector3::z());
    let angle_from_vertical_deg = dir.angle(&Vector3::z()).to_degrees();
    if !(along > 1.0) || !(normal.norm() > 0.1) {
        return Err(ModelError::PlaneUndefined {
            angle_from_vertical_deg,
            spread_mm: along,
        });
    }
    Ok(SagittalPlane {
        point,
        normal: normal.normalize(),
        line_direction: dir,
        line_rms_mm: across,
    })
}

/// The segment frame of the advanced calibration (thesis eq. 2.5-2.7, METHODS §2):
/// `x` along the bone towards its proximal end, `y` the plane normal, `z = x × y`.
fn segment_frame(towards_proximal: &Vector3, y: &Vector3) -> Rotation3 {
    let x = (towards_proximal - y * y.dot(towards_proximal))
        .try_normalize(1e-12)
        .unwrap_or_else(|| y.cross(&Vector3::z()).normalize());
    let z = x.cross(y);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, *y, z]))
}

/// Builds the skeletal finger model of a session (thesis 4-1, METHODS §2-7).
///
/// Steps: stylus pivot (3-1-1), reference posture, landmarks in their receivers'
/// frames, sagittal plane (4-1-3), per joint the grasp cycles, SCoRE centre and
/// SARA / line-fit axis (4-1-2), centres as axis ∩ plane, bone lengths, advanced
/// calibration (2-2-3-2) and the user- or orthogonal-axis model (4-1-4).
/// Never reads the truth.
///
/// Two departures from the thesis, both allowed by default ([`BuildOptions`]) and both
/// exact on noise-free data, each used only where the data bear it out
/// ([`choose_estimators`]; `quality.selection` says which and why): on data with the
/// Liberty's systematic error (a real tracker) the centres are plain SCoRE, as the
/// thesis's. The centres may come from SCoRE with the skin receivers' offsets
/// drifting linearly with the joint angle, evaluated at the reference posture
/// ([`crate::joint::score_with_drift`], [`drifting_receivers`]: MP and DIP against the
/// rigid dorsum and nail receivers, then the PIP with the middle receiver's drift from
/// the DIP), because the proximal and middle receivers slide on the skin as the finger
/// flexes and plain SCoRE averages that slide into the centre; and the MP, which
/// abducts as it flexes, gets its flexion axis at the reference posture
/// ([`crate::joint::flexion_axis_at_reference`]) rather than the grasp's mean hinge.
pub fn build_model(capture: &Capture, options: &BuildOptions) -> Result<FingerModel, ModelError> {
    build_model_report(capture, options).map(|(model, _)| model)
}

/// [`build_model`], with a copy of its quality report alongside.
pub fn build_model_report(
    capture: &Capture,
    options: &BuildOptions,
) -> Result<(FingerModel, ModelQuality), ModelError> {
    build_model_with_drifts(capture, options).map(|(model, quality, _)| (model, quality))
}

/// [`build_model_report`], with each joint's drifting-offset centre solve alongside
/// (`None` without [`BuildOptions::artefact_drift`]): how the sliding receivers' offsets
/// move with the joint angles, for figures that compensate it.
pub fn build_model_with_drifts(
    capture: &Capture,
    options: &BuildOptions,
) -> Result<(FingerModel, ModelQuality, PerJoint<Option<DriftFit>>), ModelError> {
    let asked = PerJoint {
        mp: options.artefact_drift,
        pip: options.artefact_drift,
        dip: options.artefact_drift,
    };
    let method = |on: bool| {
        if on {
            CentreMethod::Drift
        } else {
            CentreMethod::Score
        }
    };
    let mp_axis = |on: bool| {
        if on {
            MpAxisMethod::Reference
        } else {
            MpAxisMethod::Hinge
        }
    };
    let first = build_with(capture, options, &asked, options.mp_reference_axis)?;
    if !options.choose_centres_from_data && !options.choose_mp_axis_from_data {
        let (model, mut quality, drifts) = first;
        quality.selection = Some(ModelSelection {
            from_data: false,
            mp_axis_from_data: false,
            centre: PerJoint {
                mp: method(asked.mp),
                pip: method(asked.pip),
                dip: method(asked.dip),
            },
            mp_axis: mp_axis(options.mp_reference_axis),
            reasons: vec!["as asked (the data did not choose)".to_owned()],
        });
        return Ok(finish(model, quality, drifts));
    }
    let mut choice = choose_estimators(&first.1, options);
    // The evidence the choice rests on stays in the report even where the drifting-offset
    // solve is not used in the end.
    let evidence = PerJoint {
        mp: first.1.joints.mp.drift,
        pip: first.1.joints.pip.drift,
        dip: first.1.joints.dip.drift,
    };
    if !options.choose_centres_from_data {
        choice.drift = asked.clone();
        choice.reasons.retain(|r| r.starts_with("mp axis"));
        choice.reasons.insert(0, "centres as asked".to_owned());
    }
    if !options.choose_mp_axis_from_data {
        choice.mp_reference_axis = options.mp_reference_axis;
        choice.reasons.retain(|r| !r.starts_with("mp axis"));
        choice.reasons.push("mp axis as asked".to_owned());
    }
    let (model, quality, drifts) =
        if choice.drift == asked && choice.mp_reference_axis == options.mp_reference_axis {
            first
        } else {
            build_with(capture, options, &choice.drift, choice.mp_reference_axis)?
        };
    let mut reasons = choice.reasons;
    let mut drift = choice.drift;
    let (model, quality, drifts) = if options.choose_centres_from_data
        && (drift.mp || drift.pip || drift.dip)
        && !crate::anthropometry::lengths_plausible(&model.lengths_mm)
    {
        // The last guard: a bone outside the human range with a drifting-offset centre
        // in it, where plain SCoRE gives plausible lengths, is the drift fitting
        // something that is not skin.
        let none = PerJoint {
            mp: false,
            pip: false,
            dip: false,
        };
        let plain = build_with(capture, options, &none, choice.mp_reference_axis)?;
        if crate::anthropometry::lengths_plausible(&plain.0.lengths_mm) {
            reasons.push(format!(
                "the drifting-offset centres give bone lengths {:.1} / {:.1} / {:.1} mm, outside the human range, plain SCoRE's are plausible: plain SCoRE everywhere",
                model.lengths_mm.proximal, model.lengths_mm.middle, model.lengths_mm.distal
            ));
            drift = none;
            plain
        } else {
            reasons.push(
                "plain SCoRE's bone lengths are outside the human range too: kept the choice above"
                    .to_owned(),
            );
            (model, quality, drifts)
        }
    } else {
        (model, quality, drifts)
    };
    let mut quality = quality;
    for (q, e) in [
        (&mut quality.joints.mp, evidence.mp),
        (&mut quality.joints.pip, evidence.pip),
        (&mut quality.joints.dip, evidence.dip),
    ] {
        q.drift = q.drift.or(e);
    }
    quality.selection = Some(ModelSelection {
        from_data: options.choose_centres_from_data,
        mp_axis_from_data: options.choose_mp_axis_from_data,
        centre: PerJoint {
            mp: method(drift.mp),
            pip: method(drift.pip),
            dip: method(drift.dip),
        },
        mp_axis: mp_axis(choice.mp_reference_axis),
        reasons,
    });
    Ok(finish(model, quality, drifts))
}

/// The model's copy of the quality report made equal to the returned one.
fn finish(
    mut model: FingerModel,
    quality: ModelQuality,
    drifts: PerJoint<Option<DriftFit>>,
) -> (FingerModel, ModelQuality, PerJoint<Option<DriftFit>>) {
    model.quality = quality.clone();
    (model, quality, drifts)
}

/// Below this, a residual structure is immaterial whatever the noise, mm.
const IMMATERIAL_RESIDUAL_MM: f64 = 0.02;

/// A skin-mounted receiver cannot slide on its bone by more than the dorsal skin over the
/// joint lengthens: its depth over the joint centre (at most about 10 mm, at the MP)
/// times the angle, i.e. 10 mm per radian, 16 mm per 90°.
pub const MAX_DRIFT_PER_90DEG_MM: f64 = 10.0 * std::f64::consts::FRAC_PI_2;

/// The MP's coupled abduction turns its flexion axis at the reference posture away from
/// the grasp's mean hinge axis by a few degrees (thesis 4-2-2, Fig. 4.14: the MP's
/// adduction in the grasp); beyond this the expansion is fitting something else.
pub const MAX_REFERENCE_AXIS_FROM_HINGE_DEG: f64 = 10.0;

/// Which estimators the data support ([`choose_estimators`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorChoice {
    /// Per joint, whether its centre is the drifting-offset solve.
    pub drift: PerJoint<bool>,
    /// Whether the MP takes its flexion axis at the reference posture.
    pub mp_reference_axis: bool,
    /// Why, one sentence per decision.
    pub reasons: Vec<String>,
}

/// Chooses, from a build's quality figures, between the artefact-aware estimators and the
/// thesis's plain ones, joint by joint (issue 14 item 0: never worse than plain SCoRE +
/// SARA on data harder than our simulator). Nothing here knows which estimator is closer
/// to the truth; it asks whether the data bear the extra model out.
///
/// The drifting-offset centre ([`crate::joint::score_with_drift`]) extrapolates: it finds
/// the centre at the reference posture from how the offset moves over the grasp. That
/// is right when the receivers' offsets really move linearly with the angle (skin
/// sliding) and the rest is white noise; it is wrong, by centimetres, when the residual
/// holds smooth errors the slide model does not describe (the Liberty's systematic
/// error is a smooth function of each receiver's orientation, repeatable cycle after
/// cycle): its extra freedom then fits them and the extrapolation amplifies them. So a
/// joint keeps the drifting-offset centre only when
///
/// 0. the tracker is clean: the stylus pivot's residual is at its own noise floor (the
///    stylus is rigid and its tip fixed, so whatever it holds beyond white noise is the
///    tracker's systematic error, [`PivotFit::systematic_mm`]); a Liberty at its
///    published accuracy (0.76 mm, 0.15° RMS) shows it at once, and the same smooth
///    error in the finger's receivers is what the drift would fit;
/// 1. the model is adequate: what its residual holds beyond the white noise (measured
///    from the data, [`residual_noise_floor_mm`]), `√(r² − r_noise²)`, is no larger than
///    the noise itself (or [`IMMATERIAL_RESIDUAL_MM`]): the slide model then describes
///    every systematic part of the data;
/// 2. the drift is physically possible: no receiver slides more than
///    [`MAX_DRIFT_PER_90DEG_MM`] per 90°;
/// 3. for the PIP, the DIP kept its drifting-offset centre too (the PIP's solve takes
///    the middle receiver's drift from the DIP's).
///
/// The MP keeps its flexion axis at the reference posture unless it is more than
/// [`MAX_REFERENCE_AXIS_FROM_HINGE_DEG`] from the grasp's hinge axis. After the build,
/// [`build_model_with_drifts`] also falls back to plain SCoRE when a drifting-offset
/// centre puts a bone outside the human range and plain SCoRE does not.
pub fn choose_estimators(quality: &ModelQuality, options: &BuildOptions) -> EstimatorChoice {
    let mut reasons = Vec::new();
    let j = &quality.joints;
    let pivot = &quality.pivot;
    let systematic = pivot.systematic_mm();
    let pivot_noise = pivot.noise_floor_mm.unwrap_or(0.0);
    let device_clean = systematic <= pivot_noise.max(IMMATERIAL_RESIDUAL_MM);
    if options.artefact_drift && !device_clean {
        reasons.push(format!(
            "the stylus pivot's residual ({:.3} mm RMS) holds {systematic:.3} mm of systematic tracker error beyond its noise floor ({pivot_noise:.3} mm): the receivers carry it too, a smooth function of their pose that a drifting offset would fit; plain SCoRE at every joint",
            pivot.rms_mm
        ));
    }
    let mut adequate = |name: &str, q: &JointQuality| -> bool {
        if !options.artefact_drift {
            return false;
        }
        let Some(d) = q.drift else {
            reasons.push(format!("{name}: no drifting-offset solve: plain SCoRE"));
            return false;
        };
        let noise = q.residual_noise_floor_mm.unwrap_or(0.0);
        let beyond = (d.residual_rms_mm.powi(2) - noise * noise).max(0.0).sqrt();
        let slide = d.drift_per_90deg_mm[0].max(d.drift_per_90deg_mm[1]);
        if !(slide <= MAX_DRIFT_PER_90DEG_MM) {
            reasons.push(format!(
                "{name}: the drifting-offset solve slides a receiver {slide:.1} mm per 90° of flexion, more than skin can ({MAX_DRIFT_PER_90DEG_MM:.0} mm): plain SCoRE"
            ));
            return false;
        }
        if beyond <= noise.max(IMMATERIAL_RESIDUAL_MM) {
            reasons.push(format!(
                "{name}: with the slide model the residual ({:.3} mm) is at the noise floor ({noise:.3} mm; {beyond:.3} mm beyond it): the drifting-offset centre",
                d.residual_rms_mm
            ));
            true
        } else {
            reasons.push(format!(
                "{name}: with the slide model {beyond:.3} mm of the residual ({:.3} mm) is systematic, {:.1}× the noise floor ({noise:.3} mm): the slide model does not describe these data and its extrapolation would fit the rest; plain SCoRE",
                d.residual_rms_mm,
                beyond / noise.max(IMMATERIAL_RESIDUAL_MM)
            ));
            false
        }
    };
    let mp = device_clean && adequate("mp", &j.mp);
    let dip = device_clean && adequate("dip", &j.dip);
    let mut pip = device_clean && adequate("pip", &j.pip);
    if pip && !dip {
        reasons.push(
            "pip: its drifting-offset solve takes the middle receiver's drift from the DIP's, which is not used: plain SCoRE".to_owned(),
        );
        pip = false;
    }
    let mp_reference_axis = options.mp_reference_axis
        && match j.mp.reference_axis_from_hinge_deg {
            Some(a) if a <= MAX_REFERENCE_AXIS_FROM_HINGE_DEG => {
                reasons.push(format!(
                    "mp axis: the flexion axis at the reference posture is {a:.1}° from the grasp's hinge axis (a coupled abduction): the reference-posture axis"
                ));
                true
            }
            Some(a) => {
                reasons.push(format!(
                    "mp axis: the flexion axis at the reference posture is {a:.1}° from the grasp's hinge axis, more than a coupled abduction turns it ({MAX_REFERENCE_AXIS_FROM_HINGE_DEG:.0}°): the hinge axis"
                ));
                false
            }
            None => {
                reasons.push(
                    "mp axis: the expansion at the reference posture is undefined: the hinge axis"
                        .to_owned(),
                );
                false
            }
        };
    EstimatorChoice {
        drift: PerJoint { mp, pip, dip },
        mp_reference_axis,
        reasons,
    }
}

/// The model with the given estimators, joint by joint.
fn build_with(
    capture: &Capture,
    options: &BuildOptions,
    drift: &PerJoint<bool>,
    mp_reference_axis: bool,
) -> Result<(FingerModel, ModelQuality, PerJoint<Option<DriftFit>>), ModelError> {
    let map = &capture.meta.stations;
    let st = |s| station_of(map, s);
    let (s_dorsum, s_prox, s_mid, s_dist, s_stylus) = (
        st(Segment::Dorsum)?,
        st(Segment::Proximal)?,
        st(Segment::Middle)?,
        st(Segment::Distal)?,
        st(Segment::Stylus)?,
    );

    // Stylus (3-1-1).
    let stylus_poses = poses_of(
        &capture.stylus_pivot,
        "stylus_pivot.csv",
        Segment::Stylus,
        s_stylus,
        crate::pivot::MIN_PIVOT_FRAMES,
    )?;
    let pivot = fit_pivot(&stylus_poses)?;
    let stylus_correction = if options.stylus_correction {
        StylusCorrection::fit(&stylus_poses, &pivot)
    } else {
        None
    };

    // Reference posture: mean receiver poses.
    let mut sway = 0.0f64;
    let mut reference_pose = |segment: Segment, station: Station| -> Result<Pose, ModelError> {
        let poses = poses_of(
            &capture.reference,
            "reference.csv",
            segment,
            station,
            MIN_REFERENCE_FRAMES,
        )?;
        let mean = mean_pose(&poses).ok_or(ModelError::StationAbsent {
            recording: "reference.csv".into(),
            segment,
            station,
            frames: 0,
            needed: MIN_REFERENCE_FRAMES,
        })?;
        for p in &poses {
            sway = sway.max(angle_between(&p.rotation, &mean.rotation).to_degrees());
        }
        Ok(mean)
    };
    let reference_receivers = PerReceiver {
        dorsum: reference_pose(Segment::Dorsum, s_dorsum)?,
        proximal: reference_pose(Segment::Proximal, s_prox)?,
        middle: reference_pose(Segment::Middle, s_mid)?,
        distal: reference_pose(Segment::Distal, s_dist)?,
    };
    let reference_frames = capture.reference.len();
    let ref_of = |segment: Segment| match segment {
        Segment::Dorsum => (reference_receivers.dorsum, s_dorsum),
        Segment::Proximal => (reference_receivers.proximal, s_prox),
        Segment::Middle => (reference_receivers.middle, s_mid),
        Segment::Distal | Segment::Stylus => (reference_receivers.distal, s_dist),
    };

    // Landmarks, each in the receiver of its segment, then into the reference posture.
    let tip_q = pivot.tip_in_sensor_mm;
    let landmark = |joint: Joint| -> Result<(LandmarkFit, Point3, Segment), ModelError> {
        let label = joint.name();
        let rec = capture
            .landmark(label)
            .filter(|r| r.frames.len() >= MIN_LANDMARK_FRAMES)
            .ok_or_else(|| ModelError::MissingLandmark {
                label: label.to_owned(),
            })?;
        let carrier = landmark_carrier(joint);
        let (pose, station) = ref_of(carrier);
        let tip = |s: &Pose| {
            stylus_correction.as_ref().map_or_else(
                || s.transform_point(&Point3::from(tip_q)),
                |c| c.tip(s, &tip_q),
            )
        };
        let fit = locate_landmark_with(label, &rec.frames, s_stylus, carrier, station, &tip)?;
        Ok((fit, pose.transform_point(&fit.in_receiver_mm), carrier))
    };
    let lm = [
        landmark(Joint::Mp)?,
        landmark(Joint::Pip)?,
        landmark(Joint::Dip)?,
        landmark(Joint::Tip)?,
    ];
    let mut plane = sagittal_plane(&[lm[0].1, lm[1].1, lm[2].1, lm[3].1])?;

    // Joints (4-1-2).
    let refs = &reference_receivers;
    let none = |_: &Frame| Some((Vector3::zeros(), Vector3::zeros()));
    let estimate = |joint: Joint,
                    segs: (Segment, Segment),
                    sts: (Station, Station),
                    poses: (&Pose, &Pose),
                    known: &dyn Fn(&Frame) -> Option<(Vector3, Vector3)>| {
        let joint_options = BuildOptions {
            artefact_drift: drift.get(joint).copied().unwrap_or(false),
            mp_reference_axis,
            ..*options
        };
        estimate_joint(
            joint,
            &capture.grasp,
            sts,
            segs,
            poses,
            &joint_options,
            known,
        )
    };
    let mp = estimate(
        Joint::Mp,
        (Segment::Dorsum, Segment::Proximal),
        (s_dorsum, s_prox),
        (&refs.dorsum, &refs.proximal),
        &none,
    )?;
    let dip = estimate(
        Joint::Dip,
        (Segment::Middle, Segment::Distal),
        (s_mid, s_dist),
        (&refs.middle, &refs.distal),
        &none,
    )?;
    // The PIP's receivers both slide; the DIP solve, against the rigid nail receiver,
    // has already measured how the middle receiver drifts (`drifting_receivers`).
    let neighbour_drift = |e: &JointEstimate,
                           f: &Frame,
                           sts: (Station, Station),
                           in_child: bool|
     -> Option<Vector3> {
        let Some(d) = &e.drift else {
            return Some(Vector3::zeros());
        };
        let (p, c) = (f.pose(sts.0)?, f.pose(sts.1)?);
        let motion = motion_in_parent(&relative_rotation(p, c), &e.angle_frame.0);
        let theta = twist_angle(&motion, &e.angle_frame.1);
        Some(
            theta
                * if in_child {
                    d.drift_in_child
                } else {
                    d.drift_in_parent
                },
        )
    };
    let pip_known = |f: &Frame| -> Option<(Vector3, Vector3)> {
        Some((
            Vector3::zeros(),
            neighbour_drift(&dip, f, (s_mid, s_dist), false)?,
        ))
    };
    let pip = estimate(
        Joint::Pip,
        (Segment::Proximal, Segment::Middle),
        (s_prox, s_mid),
        (&refs.proximal, &refs.middle),
        &pip_known,
    )?;

    // The plane's normal, oriented like the flexion axes.
    let user_world = |e: &JointEstimate, parent: &Pose| parent.rotation * e.axis_in_parent;
    let axes_user = JointAxes {
        mp: user_world(&mp, &refs.dorsum),
        pip: user_world(&pip, &refs.proximal),
        dip: user_world(&dip, &refs.middle),
    };
    if plane
        .normal
        .dot(&(axes_user.mp + axes_user.pip + axes_user.dip))
        < 0.0
    {
        plane.normal = -plane.normal;
    }

    // Centres at the reference posture: axis ∩ sagittal plane (4-1-3).
    let centre = |joint: Joint, e: &JointEstimate, parent: &Pose| -> Result<Point3, ModelError> {
        let p0 = parent.transform_point(&e.point_in_parent);
        let a = parent.rotation * e.line_in_parent;
        let cos = a.dot(&plane.normal);
        if cos.abs() < 0.5 {
            return Err(ModelError::AxisInPlane {
                joint,
                angle_deg: cos.abs().acos().to_degrees(),
            });
        }
        Ok(p0 + a * ((plane.point - p0).dot(&plane.normal) / cos))
    };
    let reference = JointPositions {
        mp: centre(Joint::Mp, &mp, &refs.dorsum)?,
        pip: centre(Joint::Pip, &pip, &refs.proximal)?,
        dip: centre(Joint::Dip, &dip, &refs.middle)?,
        tip: lm[3].1,
    };
    let lengths_mm = SegmentLengths {
        proximal: (reference.mp - reference.pip).norm(),
        middle: (reference.pip - reference.dip).norm(),
        distal: (reference.dip - reference.tip).norm(),
    };

    // Advanced calibration (2-2-3-2).
    let y = plane.normal;
    let seg_world = PerReceiver {
        dorsum: segment_frame(&plane.line_direction, &y),
        proximal: segment_frame(&(reference.mp - reference.pip), &y),
        middle: segment_frame(&(reference.pip - reference.dip), &y),
        distal: segment_frame(&(reference.dip - reference.tip), &y),
    };
    let segment_in_receiver = PerReceiver {
        dorsum: refs.dorsum.rotation.inverse() * seg_world.dorsum,
        proximal: refs.proximal.rotation.inverse() * seg_world.proximal,
        middle: refs.middle.rotation.inverse() * seg_world.middle,
        distal: refs.distal.rotation.inverse() * seg_world.distal,
    };

    // The model's axes (4-1-4-1 / 4-1-4-2).
    let axes = match options.axes {
        AxesKind::User => axes_user,
        AxesKind::Orthogonal => JointAxes {
            mp: y,
            pip: y,
            dip: y,
        },
    };
    let in_receivers =
        |centre: &Point3, axis: &Vector3, parent: &Pose, child: &Pose| JointInReceivers {
            centre_in_parent_mm: parent.inverse_transform_point(centre),
            centre_in_child_mm: child.inverse_transform_point(centre),
            axis_in_parent: parent.inverse_transform_vector(axis),
            axis_in_child: child.inverse_transform_vector(axis),
        };
    let joints = ModelJoints {
        mp: in_receivers(&reference.mp, &axes.mp, &refs.dorsum, &refs.proximal),
        pip: in_receivers(&reference.pip, &axes.pip, &refs.proximal, &refs.middle),
        dip: in_receivers(&reference.dip, &axes.dip, &refs.middle, &refs.distal),
    };
    let tip_in_distal_mm = lm[3].0.in_receiver_mm;

    let tilt = |a: &Vector3| a.angle(&plane.normal).to_degrees();
    let mut jq = PerJoint {
        mp: mp.quality,
        pip: pip.quality,
        dip: dip.quality,
    };
    jq.mp.tilt_from_plane_normal_deg = tilt(&axes_user.mp);
    jq.pip.tilt_from_plane_normal_deg = tilt(&axes_user.pip);
    jq.dip.tilt_from_plane_normal_deg = tilt(&axes_user.dip);
    let _ = (
        mp.sara_axis_in_parent,
        mp.thesis_axis_in_parent,
        pip.sara_axis_in_parent,
        dip.thesis_axis_in_parent,
    );
    let lq = |i: usize| LandmarkQuality {
        carrier: lm[i].2,
        fit: lm[i].0,
        world: lm[i].1,
        plane_distance_mm: (lm[i].1 - plane.point).dot(&plane.normal).abs(),
    };
    let quality = ModelQuality {
        axis_method: options.axis_method,
        pivot,
        landmarks: JointPositionsOf {
            mp: lq(0),
            pip: lq(1),
            dip: lq(2),
            tip: lq(3),
        },
        sagittal_plane: plane,
        joints: jq,
        reference_frames,
        reference_sway_deg: sway,
        selection: None,
        length_warnings: crate::anthropometry::check_lengths(&lengths_mm)
            .into_iter()
            .map(|w| w.message)
            .collect(),
        stylus_correction,
    };
    let drifts = PerJoint {
        mp: mp.drift,
        pip: pip.drift,
        dip: dip.drift,
    };
    let stations = StationMap::new([
        (Segment::Dorsum, u32::from(s_dorsum)),
        (Segment::Proximal, u32::from(s_prox)),
        (Segment::Middle, u32::from(s_mid)),
        (Segment::Distal, u32::from(s_dist)),
    ])
    .unwrap_or_else(|_| map.without(Segment::Stylus));
    let model = FingerModel {
        subject: capture.meta.subject.clone(),
        hand: capture.meta.hand,
        finger: capture.meta.finger.clone(),
        axes_kind: options.axes,
        stations,
        reference,
        axes,
        lengths_mm,
        reference_receivers,
        segment_in_receiver,
        joints,
        tip_in_distal_mm,
        quality: quality.clone(),
    };
    Ok((model, quality, drifts))
}
