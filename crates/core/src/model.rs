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
use crate::pivot::{LandmarkError, LandmarkFit, PivotError, PivotFit, fit_pivot, locate_landmark};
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
        }
    }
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
    if joint == Joint::Mp
        && options.mp_reference_axis
        && let Some(a) = flexion_axis_at_reference(&motions, &dir)
    {
        dir = a;
    }
    let mut drift_fit = None;
    if options.artefact_drift {
        // The signed flexion of each dynamic frame (the twist about the flexion axis),
        // and what the neighbouring joints already know of the receivers' drift.
        let mut pairs = Vec::with_capacity(all_dynamic.len());
        let mut angles = Vec::with_capacity(all_dynamic.len());
        let mut known_offsets = Vec::with_capacity(all_dynamic.len());
        for &i in cycles.cycles.iter().flat_map(|c| c.dynamic.iter()) {
            if let Some(k) = known(&grasp[series[i].3]) {
                pairs.push(pair(i));
                angles.push(twist_angle(&motions[i], &dir));
                known_offsets.push(k);
            }
        }
        let drift = score_with_drift(
            name,
            &pairs,
            &angles,
            drifting_receivers(joint),
            &known_offsets,
        )?;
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
/// Two departures from the thesis, both on by default ([`BuildOptions`]) and both exact
/// on noise-free data: the centres come from SCoRE with the skin receivers' offsets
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
        let fit = locate_landmark(label, &rec.frames, s_stylus, carrier, station, &tip_q)?;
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
        estimate_joint(joint, &capture.grasp, sts, segs, poses, options, known)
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
