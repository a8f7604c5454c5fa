//! The model builder (thesis 4-1, METHODS §2-7): from a session's recordings to the
//! [`FingerModel`], step by step — stylus pivot (3-1-1), reference posture, landmarks in
//! their receivers' frames, the sagittal plane (`sagittal`, 4-1-3), each joint
//! from the grasp (`joint_fit`, 4-1-2), centres as axis ∩ plane, bone lengths,
//! the segment frames (`segment_frames`, 2-2-3-2) and the user- or
//! orthogonal-axis model (4-1-4) — then the estimators the data support
//! (`choose`) and, if they differ from the first build's, the build again.

use super::Finding;
use super::cmc::{CmcError, CmcModel};
use super::joint_fit::{JointEstimate, estimate_joint};
use super::sagittal::{centre_on_plane, distance_from_plane, orient_like_flexion, sagittal_plane};
use super::segment_frames::segment_in_receiver;
use super::thumb::{ThumbCmc, cmc_estimate, fit_thumb_cmc};
use super::{
    AxesKind, BuildOptions, CentreMethod, FingerModel, JointInReceivers, JointPositionsOf,
    LandmarkQuality, ModelJoints, ModelQuality, ModelSelection, MpAxisMethod, PerJoint,
    PerReceiver, SelectionReason, choose_estimators,
};
use crate::capture::{
    Capture, CaptureRequest, JointAxes, JointPositions, Receivers, SegmentLengths,
};
use crate::cycles::CycleError;
use crate::joint::{DriftFit, JointError, motion_in_parent, relative_rotation, twist_angle};
use crate::math::{Point3, Vector3};
use crate::pivot::{
    LandmarkError, LandmarkFit, PivotError, StylusCorrection, fit_pivot, locate_landmark_with,
};
use crate::pose::{Pose, angle_between, mean_pose};
use crate::sample::{Frame, Joint, Segment, Station, StationMap};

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
    /// The thumb's CMC two-axis fit failed.
    #[error(transparent)]
    Cmc(#[from] CmcError),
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

const FINGER_RECEIVERS: [Segment; 4] = [
    Segment::Dorsum,
    Segment::Proximal,
    Segment::Middle,
    Segment::Distal,
];

/// What [`build_model`] and the other builds read of a capture: of the stylus pivot
/// the stylus alone (the pivot fit), of the reference and the grasp the four finger
/// receivers (their mean poses, the joints), of the landmarks every receiver (the
/// stylus and each landmark's carrier), and no trials. A reader may leave the rest
/// out: the model is the same (`crates/core/tests/model_build_reads.rs`), and
/// `phalanx_session::read_capture_steps` does.
pub const BUILD_READS: CaptureRequest = CaptureRequest {
    stylus_pivot: Receivers::Only(&[Segment::Stylus]),
    reference: Receivers::Only(&FINGER_RECEIVERS),
    landmarks: Receivers::All,
    grasp: Receivers::Only(&FINGER_RECEIVERS),
    trials: false,
};

/// The digit a session names in `finger`; a name phalanx does not know (another
/// tool's label) is checked as the index finger, the thesis's.
pub(super) fn digit_of(finger: &str) -> crate::digit::Digit {
    finger.parse().unwrap_or(crate::digit::Digit::Index)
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
///
/// ```
/// use phalanx_core::model::{BuildOptions, build_model};
/// use phalanx_synth::{SimConfig, Subject, simulate_session};
/// // A simulated session of the thesis's subject A, on the easy (`basic`) simulator.
/// let session = simulate_session(&Subject::preset("A").unwrap(), &SimConfig::default());
/// let model = build_model(&session.capture, &BuildOptions::default())?;
/// // On `basic` data the centres are within a few tenths of a millimetre of the truth
/// // (README: 0.43 mm at worst over 20 sessions, the PIP).
/// for (est, truth) in [
///     (model.reference.mp, session.truth.reference.mp),
///     (model.reference.pip, session.truth.reference.pip),
///     (model.reference.dip, session.truth.reference.dip),
/// ] {
///     assert!((est - truth).norm() < 1.0, "{}", (est - truth).norm());
/// }
/// // The file `fk` and `ik` read (its numbers to the last digit or so: serde_json
/// // parses floats to within an ulp, not always exactly):
/// let json = model.to_json().unwrap();
/// let back = phalanx_core::model::FingerModel::from_json(&json).unwrap();
/// assert!((back.reference.pip - model.reference.pip).norm() < 1e-9);
/// # Ok::<(), phalanx_core::model::ModelError>(())
/// ```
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
    build_chain(capture, options, None).map(|b| (b.model, b.quality, b.drifts))
}

/// The thumb's chain (METHODS §17): a capture whose landmarks are in the finger's
/// slots (`cmc` as `mp`, `mp` as `pip`, `ip` as `dip`) and whose `proximal` and
/// `middle` receivers are the metacarpal and proximal ones; its `mp` slot the CMC of
/// the two-axis fit over `thumb`'s recordings, its MP and IP plain SCoRE with SARA
/// from the grasp.
pub(crate) fn build_thumb_chain(
    capture: &Capture,
    options: &BuildOptions,
    thumb: &ThumbCmc<'_>,
) -> Result<(FingerModel, ModelQuality, CmcModel), ModelError> {
    // The thumb's joints move too little in its grasp for the drifting-offset solve's
    // evidence, and the chain fit's priors are a finger's (METHODS §6b): plain SCoRE.
    let options = BuildOptions {
        artefact_drift: false,
        mp_reference_axis: false,
        choose_centres_from_data: false,
        choose_mp_axis_from_data: false,
        chain_fit: false,
        ..*options
    };
    let built = build_chain(capture, &options, Some(thumb))?;
    let cmc = built.cmc.ok_or(ModelError::Cmc(CmcError::TooFewFrames {
        frames: 0,
        needed: thumb.options.min_frames,
    }))?;
    Ok((built.model, built.quality, cmc))
}

/// One chain's build, finished: the model, its quality report, each joint's
/// drifting-offset solve, the thumb's CMC.
struct Built {
    model: FingerModel,
    quality: ModelQuality,
    drifts: PerJoint<Option<DriftFit>>,
    cmc: Option<CmcModel>,
}

fn build_chain(
    capture: &Capture,
    options: &BuildOptions,
    thumb: Option<&ThumbCmc<'_>>,
) -> Result<Built, ModelError> {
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
    let (first, cmc) = build_with(capture, options, &asked, options.mp_reference_axis, thumb)?;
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
            reasons: vec![SelectionReason::AsAsked.into()],
        });
        if let Some(c) = &cmc {
            let sel = quality.selection.as_mut().map(|s| {
                s.centre.mp = CentreMethod::Cmc;
                &mut s.reasons
            });
            if let Some(reasons) = sel {
                *reasons = vec![
                    SelectionReason::ThumbCmc {
                        frames: c.quality.frames,
                        separation_mm: c.separation_mm,
                        angle_deg: c.angle_between_deg,
                        position_rms_mm: c.quality.position_rms_mm,
                    }
                    .into(),
                ];
            }
        }
        return Ok(finish(model, quality, drifts, cmc.as_ref()));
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
        choice.reasons.retain(SelectionReason::concerns_mp_axis);
        choice.reasons.insert(0, SelectionReason::CentresAsAsked);
    }
    if !options.choose_mp_axis_from_data {
        choice.mp_reference_axis = options.mp_reference_axis;
        choice.reasons.retain(|r| !r.concerns_mp_axis());
        choice.reasons.push(SelectionReason::MpAxisAsAsked);
    }
    let (model, quality, drifts) =
        if choice.drift == asked && choice.mp_reference_axis == options.mp_reference_axis {
            first
        } else {
            build_with(
                capture,
                options,
                &choice.drift,
                choice.mp_reference_axis,
                thumb,
            )?
            .0
        };
    let mut reasons = choice.reasons;
    let mut drift = choice.drift;
    let (model, quality, drifts) = if options.choose_centres_from_data
        && (drift.mp || drift.pip || drift.dip)
        && !crate::anthropometry::check_digit_lengths(
            digit_of(&capture.meta.finger),
            &model.lengths_mm,
        )
        .is_empty()
    {
        // The last guard: a bone outside the human range with a drifting-offset centre
        // in it, where plain SCoRE gives plausible lengths, is the drift fitting
        // something that is not skin.
        let none = PerJoint {
            mp: false,
            pip: false,
            dip: false,
        };
        let plain = build_with(capture, options, &none, choice.mp_reference_axis, thumb)?.0;
        if crate::anthropometry::check_digit_lengths(
            digit_of(&capture.meta.finger),
            &plain.0.lengths_mm,
        )
        .is_empty()
        {
            reasons.push(SelectionReason::DriftLengthsImplausible {
                lengths_mm: [
                    model.lengths_mm.proximal,
                    model.lengths_mm.middle,
                    model.lengths_mm.distal,
                ],
            });
            drift = none;
            plain
        } else {
            reasons.push(SelectionReason::PlainLengthsImplausibleToo);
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
    let mut centre = PerJoint {
        mp: method(drift.mp),
        pip: method(drift.pip),
        dip: method(drift.dip),
    };
    // The whole-chain fit where plain SCoRE was chosen (METHODS §6b); a build that chose
    // no plain SCoRE says nothing of it.
    let model = if options.chain_fit
        && options.choose_centres_from_data
        && !(drift.mp && drift.pip && drift.dip)
    {
        let chain = super::chain_fit::apply_chain(
            capture,
            model,
            &quality,
            [!drift.mp, !drift.pip, !drift.dip],
        );
        for (c, used) in [&mut centre.mp, &mut centre.pip, &mut centre.dip]
            .into_iter()
            .zip(chain.used)
        {
            if used {
                *c = CentreMethod::Chain;
            }
        }
        reasons.push(chain.reason);
        quality
            .length_warnings
            .clone_from(&chain.model.quality.length_warnings);
        chain.model
    } else {
        model
    };
    quality.selection = Some(ModelSelection {
        from_data: options.choose_centres_from_data,
        mp_axis_from_data: options.choose_mp_axis_from_data,
        centre,
        mp_axis: mp_axis(choice.mp_reference_axis),
        reasons: reasons.into_iter().map(Finding::Made).collect(),
    });
    Ok(finish(model, quality, drifts, cmc.as_ref()))
}

/// The model's copy of the quality report made equal to the returned one.
fn finish(
    mut model: FingerModel,
    quality: ModelQuality,
    drifts: PerJoint<Option<DriftFit>>,
    cmc: Option<&CmcModel>,
) -> Built {
    model.quality = quality.clone();
    Built {
        model,
        quality,
        drifts,
        cmc: cmc.copied(),
    }
}

/// The thumb's MP and IP centres (METHODS §17): the point of the joint's line nearest
/// its landmark. The thumb's bones do not lie in one plane as a finger's do (its
/// phalanges turn ulnarly from the metacarpal), so no sagittal plane places them; the
/// skin crease over a hinge lies square to its axis, so the foot of the perpendicular
/// from the crease's landmark is the centre but for the axis's tilt from the crease.
fn under_landmark(landmark: &Point3, e: &JointEstimate, parent: &Pose) -> Point3 {
    let p0 = parent.transform_point(&e.point_in_parent);
    let a = (parent.rotation * e.line_in_parent).normalize();
    p0 + a * (landmark - p0).dot(&a)
}

/// A build's model, quality report and drifting-offset solves.
type Chain = (FingerModel, ModelQuality, PerJoint<Option<DriftFit>>);

/// The model with the given estimators, joint by joint.
fn build_with(
    capture: &Capture,
    options: &BuildOptions,
    drift: &PerJoint<bool>,
    mp_reference_axis: bool,
    thumb: Option<&ThumbCmc<'_>>,
) -> Result<(Chain, Option<CmcModel>), ModelError> {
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
    // A finger's MP from the grasp; the thumb's CMC (its `mp` slot) from its two-axis
    // fit over the thumb's motions (METHODS §17).
    let (mp, cmc) = match thumb {
        None => (
            estimate(
                Joint::Mp,
                (Segment::Dorsum, Segment::Proximal),
                (s_dorsum, s_prox),
                (&refs.dorsum, &refs.proximal),
                &none,
            )?,
            None,
        ),
        Some(t) => {
            let bone = lm[1].1 - lm[0].1;
            let cmc = fit_thumb_cmc(t, (s_dorsum, s_prox), refs, &bone, capture.meta.hand)?;
            (cmc_estimate(&cmc, refs), Some(cmc))
        }
    };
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
    orient_like_flexion(&mut plane, &axes_user);

    // Centres at the reference posture: axis ∩ sagittal plane (4-1-3).
    let centre =
        |joint: Joint, e: &JointEstimate, parent: &Pose| centre_on_plane(&plane, joint, e, parent);
    let reference = JointPositions {
        mp: match &cmc {
            None => centre(Joint::Mp, &mp, &refs.dorsum)?,
            Some(c) => refs.dorsum.transform_point(&c.centre_in_dorsum_mm),
        },
        pip: match &cmc {
            None => centre(Joint::Pip, &pip, &refs.proximal)?,
            Some(_) => under_landmark(&lm[1].1, &pip, &refs.proximal),
        },
        dip: match &cmc {
            None => centre(Joint::Dip, &dip, &refs.middle)?,
            Some(_) => under_landmark(&lm[2].1, &dip, &refs.middle),
        },
        tip: lm[3].1,
    };
    let lengths_mm = SegmentLengths {
        proximal: (reference.mp - reference.pip).norm(),
        middle: (reference.pip - reference.dip).norm(),
        distal: (reference.dip - reference.tip).norm(),
    };

    // Advanced calibration (2-2-3-2).
    let y = plane.normal;
    let segment_in_receiver = segment_in_receiver(&plane.line_direction, &y, &reference, refs);

    // The model's axes (4-1-4-1 / 4-1-4-2).
    let axes = match options.axes {
        AxesKind::User => axes_user,
        AxesKind::Orthogonal => JointAxes {
            // The thumb's CMC keeps its flexion axis: no plane normal describes a saddle.
            mp: if cmc.is_some() { axes_user.mp } else { y },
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
    let lq = |i: usize| LandmarkQuality {
        carrier: lm[i].2,
        fit: lm[i].0,
        world: lm[i].1,
        plane_distance_mm: distance_from_plane(&plane, &lm[i].1),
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
        length_warnings: crate::anthropometry::check_digit_lengths(
            digit_of(&capture.meta.finger),
            &lengths_mm,
        )
        .into_iter()
        .map(Finding::Made)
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
    Ok(((model, quality, drifts), cmc))
}
