//! Why a gate or an action does not pass ([`Blocked`]), and the message that
//! tells the user what to do about it (thesis 3-2: every step of the protocol is
//! checked before the next one is reached).

use super::Step;
use phalanx_core::sample::{Joint, Segment, Station};

/// Why a gate or an action does not pass. Every message says what to do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Blocked {
    /// The station map lacks a role the protocol needs.
    #[error("no station is assigned to the {segment} receiver: assign one in the setup")]
    RoleUnmapped {
        /// The role.
        segment: Segment,
    },
    /// No frame has come from the device.
    #[error("no frame from the device yet: check that it is connected and streaming")]
    NoFrames,
    /// Mapped stations that have not been seen recently.
    #[error("receivers not seen in the last {within_s} s: {}; check their cables", list_stations(.missing))]
    StationsNotSeen {
        /// `(role, station)` of each receiver missing.
        missing: Vec<(Segment, Station)>,
        /// The window, seconds.
        within_s: f64,
    },
    /// The action belongs to another step.
    #[error("{action} belongs to {step}, but the current step is {current}")]
    NotCurrent {
        /// What was asked.
        action: &'static str,
        /// The step it belongs to.
        step: Step,
        /// The current step.
        current: Step,
    },
    /// A step cannot be entered before the one it follows is done.
    #[error("{step} waits for {waits_for}")]
    Waiting {
        /// The step asked for.
        step: Step,
        /// The step it waits for.
        waits_for: Step,
    },
    /// Nothing recorded yet.
    #[error("nothing recorded yet for {step}: press Start")]
    NothingRecorded {
        /// The step.
        step: Step,
    },
    /// Too few frames.
    #[error("only {got} frames recorded, {needed} needed: keep going")]
    TooFewFrames {
        /// Frames recorded.
        got: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The stylus was not swung enough.
    #[error(
        "the stylus swung only {swing_deg:.1}°, {needed_deg:.0}° needed: swing it wider, tip still in the dimple"
    )]
    TooLittleSwing {
        /// Largest swing seen, degrees.
        swing_deg: f64,
        /// Swing needed, degrees.
        needed_deg: f64,
    },
    /// The pivot system is singular.
    #[error("the pivot is not determined yet: swing the stylus in a cone, tip still in the dimple")]
    PivotUndetermined,
    /// The pivot residual is too high.
    #[error(
        "pivot RMS {rms_mm:.2} mm is above {limit_mm:.2} mm: keep the tip fixed in the dimple and redo"
    )]
    PivotRms {
        /// The RMS, mm.
        rms_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// The hand moved during the reference posture.
    #[error(
        "the hand moved: stillness {stillness_mm:.2} mm is above {limit_mm:.2} mm; rest the hand flat, keep still and redo"
    )]
    HandMoving {
        /// Worst receiver's RMS deviation, mm.
        stillness_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// A recording is still running.
    #[error("{step} is still recording: wait for it to finish or press Stop")]
    StillRecording {
        /// The step.
        step: Step,
    },
    /// Landmarks not captured.
    #[error("landmarks not captured yet: {}", list_joints(.labels))]
    LandmarkMissing {
        /// The landmarks still missing, in protocol order.
        labels: Vec<Joint>,
    },
    /// A landmark that is not one of the protocol's.
    #[error("unknown landmark {label:?} (expected tip, dip, pip or mp)")]
    UnknownLandmark {
        /// The label asked for.
        label: String,
    },
    /// A landmark captured with too much spread.
    #[error(
        "landmark {label} spread {repeatability_mm:.2} mm, above {limit_mm:.2} mm: hold the stylus still on it and capture it again"
    )]
    LandmarkRepeatability {
        /// The landmark.
        label: Joint,
        /// Its RMS spread, mm.
        repeatability_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// A landmark whose frames lacked the stylus or its receiver.
    #[error(
        "landmark {label}: the stylus or the {segment} receiver was missing from every frame; capture it again"
    )]
    LandmarkUnseen {
        /// The landmark.
        label: Joint,
        /// The receiver the landmark is expressed in.
        segment: Segment,
    },
    /// Too few grasp cycles.
    #[error("only {cycles} of {needed} grasp cycles: redo the grasp and follow the metronome")]
    TooFewCycles {
        /// Cycles counted.
        cycles: usize,
        /// Cycles needed.
        needed: usize,
    },
    /// The model has not been built.
    #[error("the model has not been built yet: press Build model")]
    NoModel,
    /// The model failed to build.
    #[error("the model could not be built: {reason}")]
    ModelFailed {
        /// The builder's message.
        reason: String,
    },
}

fn list_joints(joints: &[Joint]) -> String {
    joints
        .iter()
        .map(|j| j.name())
        .collect::<Vec<_>>()
        .join(", ")
}

fn list_stations(missing: &[(Segment, Station)]) -> String {
    missing
        .iter()
        .map(|(seg, st)| format!("{seg} (station {st})"))
        .collect::<Vec<_>>()
        .join(", ")
}
