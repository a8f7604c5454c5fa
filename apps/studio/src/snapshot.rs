//! What the UI draws: a snapshot of the session thread's state, published by
//! that thread (at most every [`PUBLISH_EVERY`], and at once after a command)
//! and read by the UI without holding any lock while it draws. The protocol is
//! seen through [`ProtocolView`], its answers computed once per snapshot: the
//! protocol itself, with every recorded frame, stays on the session thread.

use crate::device::{DeviceKind, DeviceStats};
use crate::digits::DigitLive;
use crate::live::{IgtlStatus, SessionState, TrialIk};
use crate::recorder::RecorderStats;
use crate::report::ModelReport;
use phalanx_core::capture::{JointPositions, SessionMeta, Truth};
use phalanx_core::kinematics::tracker::Quality as IkQuality;
use phalanx_core::math::Point3;
use phalanx_core::model::FingerModel;
use phalanx_core::sample::Frame;
use phalanx_session::protocol::figures::Metronome;
use phalanx_session::protocol::{
    Gates, LandmarkStatus, ModelFailure, Phase, Protocol, Quality, Step, StepStatus,
};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

/// The longest a snapshot waits behind the session thread: 100 per second,
/// faster than any display draws.
pub const PUBLISH_EVERY: Duration = Duration::from_millis(10);

/// The protocol's answers the panels ask for, as they stood when the snapshot
/// was taken. The methods have the protocol's names, so that a panel reads
/// `p.current()` whichever it is given.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtocolView {
    meta: SessionMeta,
    gates: Gates,
    current: Step,
    phase: Phase,
    statuses: Vec<(Step, StepStatus)>,
    done: Vec<Step>,
    quality: Option<Quality>,
    frames: Vec<(Step, usize)>,
    cycles: usize,
    metronome: Option<Metronome>,
    pivot_swing_deg: f64,
    stylus_tip: Option<Point3>,
    capturing_landmark: Option<&'static str>,
    next_landmark: Option<&'static str>,
    landmark_statuses: Vec<LandmarkStatus>,
    model: Option<Result<FingerModel, ModelFailure>>,
    trials: Vec<String>,
    next_trial_name: String,
    instructions: String,
}

impl ProtocolView {
    /// The protocol's answers now; the stylus tip at `frame`, the latest.
    pub fn of(p: &Protocol, frame: Option<&Frame>) -> Self {
        Self {
            meta: p.meta().clone(),
            gates: p.gates().clone(),
            current: p.current(),
            phase: p.phase(),
            statuses: Step::ALL.into_iter().map(|s| (s, p.status(s))).collect(),
            done: Step::ALL.into_iter().filter(|&s| p.is_done(s)).collect(),
            quality: p.quality(),
            frames: Step::ALL.into_iter().map(|s| (s, p.frames(s))).collect(),
            cycles: p.cycles(),
            metronome: p.metronome(),
            pivot_swing_deg: p.pivot_swing_deg(),
            stylus_tip: frame.and_then(|f| p.stylus_tip(f)),
            capturing_landmark: p.capturing_landmark(),
            next_landmark: p.next_landmark(),
            landmark_statuses: if p.current() == Step::Landmarks {
                p.landmark_statuses()
            } else {
                Vec::new()
            },
            model: p.model().cloned(),
            trials: p.trials().to_vec(),
            next_trial_name: p.next_trial_name(),
            instructions: p.instructions(),
        }
    }

    /// The session's description.
    pub fn meta(&self) -> &SessionMeta {
        &self.meta
    }
    /// The gates' limits.
    pub fn gates(&self) -> &Gates {
        &self.gates
    }
    /// The current step.
    pub fn current(&self) -> Step {
        self.current
    }
    /// Where the current step's recording is.
    pub fn phase(&self) -> Phase {
        self.phase
    }
    /// How a step stands.
    pub fn status(&self, step: Step) -> StepStatus {
        self.statuses
            .iter()
            .find(|(s, _)| *s == step)
            .map_or(StepStatus::Current, |(_, st)| st.clone())
    }
    /// Whether a step has been accepted.
    pub fn is_done(&self, step: Step) -> bool {
        self.done.contains(&step)
    }
    /// The current step's live quality figure.
    pub fn quality(&self) -> Option<Quality> {
        self.quality
    }
    /// Frames recorded for a step.
    pub fn frames(&self, step: Step) -> usize {
        self.frames
            .iter()
            .find(|(s, _)| *s == step)
            .map_or(0, |(_, n)| *n)
    }
    /// Grasp cycles counted.
    pub fn cycles(&self) -> usize {
        self.cycles
    }
    /// The metronome, while the grasp records.
    pub fn metronome(&self) -> Option<Metronome> {
        self.metronome
    }
    /// How far the stylus has swung in the pivot recording, degrees.
    pub fn pivot_swing_deg(&self) -> f64 {
        self.pivot_swing_deg
    }
    /// The stylus tip in the world at the latest frame, once the pivot is known.
    pub fn stylus_tip(&self) -> Option<Point3> {
        self.stylus_tip
    }
    /// The label being captured, while a landmark records.
    pub fn capturing_landmark(&self) -> Option<&'static str> {
        self.capturing_landmark
    }
    /// The first landmark not yet captured.
    pub fn next_landmark(&self) -> Option<&'static str> {
        self.next_landmark
    }
    /// Every landmark's capture (during the landmarks step; empty otherwise).
    pub fn landmark_statuses(&self) -> &[LandmarkStatus] {
        &self.landmark_statuses
    }
    /// The model, once built or failed.
    pub fn model(&self) -> Option<&Result<FingerModel, ModelFailure>> {
        self.model.as_ref()
    }
    /// The trials recorded.
    pub fn trials(&self) -> &[String] {
        &self.trials
    }
    /// The next trial's name.
    pub fn next_trial_name(&self) -> String {
        self.next_trial_name.clone()
    }
    /// What the user should do now.
    pub fn instructions(&self) -> &str {
        &self.instructions
    }
}

/// What the UI draws: the session thread's state as it stood at one instant
/// (every figure of one snapshot is of the same frame).
#[derive(Debug, Clone)]
pub struct Live {
    /// The protocol's answers.
    pub protocol: ProtocolView,
    /// The latest frame.
    pub frame: Option<Frame>,
    /// The simulator's true joints at the latest frame.
    pub true_joints: Option<JointPositions>,
    /// Joint angles (MP, PIP, DIP), degrees, over the last seconds: `(t_s, angles)`.
    pub angles: VecDeque<(f64, [Option<f64>; 3])>,
    /// The current step's quality figure over the last seconds.
    pub quality: VecDeque<(f64, f64)>,
    /// The kind of device streaming (`None` before one has opened).
    pub device_kind: Option<DeviceKind>,
    /// The device's figures.
    pub device: DeviceStats,
    /// The device's failure, if it failed.
    pub device_error: Option<String>,
    /// The last step of a Liberty's bring-up while one is coming up.
    pub bring_up: Option<String>,
    /// The last refusal of a gate or an action, in words.
    pub message: Option<String>,
    /// A model build is running.
    pub building: bool,
    /// The model's report, once built.
    pub report: Option<ModelReport>,
    /// The finger skeleton at the latest frame, once a model exists.
    pub skeleton: Option<[Option<Point3>; 4]>,
    /// Each digit's live figures (one today: the session's finger).
    pub digits: Vec<DigitLive>,
    /// The simulator's truth, when simulated.
    pub truth: Option<Truth>,
    /// The session folder.
    pub dir: PathBuf,
    /// Frames the session thread received.
    pub frames_received: u64,
    /// Frames handed to the recorder.
    pub frames_recorded: u64,
    /// The recorder's figures when the snapshot was taken.
    pub recorder: RecorderStats,
    /// Two-receiver tracking is ready (a model exists and its tracker was made).
    pub tracking: bool,
    /// The IK's quality at the latest tracked frame (residual, its level, alarm).
    pub ik_quality: Option<IkQuality>,
    /// The live IK over the trial being recorded, or the last one.
    pub ik_trial: TrialIk,
    /// What reopening the session folder found, when it was reopened.
    pub resumed: Option<String>,
    /// The OpenIGTLink stream, while on.
    pub igtl: Option<IgtlStatus>,
    /// Commands the session thread has taken from the UI, in all (a command sent
    /// as the `n`th shows its effect in the first snapshot with `n` or more).
    pub commands_taken: u64,
    /// The whole-hand session, when one runs: then `protocol` is its current
    /// pass's (the first pass's before the passes begin).
    pub hand: Option<crate::hand::HandView>,
}

impl Live {
    /// The snapshot of a fresh session state (a test's hand-built state).
    pub fn new(protocol: Protocol, dir: PathBuf, truth: Option<Truth>) -> Self {
        Self::of(&SessionState::new(protocol, dir, truth))
    }

    /// The snapshot of the session thread's state now.
    pub fn of(s: &SessionState) -> Self {
        Self {
            protocol: ProtocolView::of(
                s.hand
                    .as_ref()
                    .and_then(|h| h.protocol.current_pass())
                    .unwrap_or(&s.protocol),
                s.frame.as_ref(),
            ),
            frame: s.frame.clone(),
            true_joints: s.true_joints,
            angles: s.angles.clone(),
            quality: s.quality.clone(),
            device_kind: s.device_kind,
            device: s.device.clone(),
            device_error: s.device_error.clone(),
            bring_up: s.bring_up.clone(),
            message: s.message.clone(),
            building: s.building,
            report: s.report.clone(),
            skeleton: match &s.hand {
                // The scene draws the digits once a model places them.
                Some(h)
                    if h.digits
                        .iter()
                        .any(|d| d.joints.iter().any(Option::is_some)) =>
                {
                    Some([None; 4])
                }
                Some(_) => None,
                None => s.skeleton,
            },
            digits: s
                .hand
                .as_ref()
                .map_or_else(|| s.digits.clone(), |h| h.digits.clone()),
            truth: s.truth.clone(),
            dir: s.dir.clone(),
            frames_received: s.frames_received,
            frames_recorded: s.frames_recorded,
            recorder: s
                .recorder
                .lock()
                .map_or_else(|e| e.into_inner().clone(), |r| r.clone()),
            tracking: s.tracker.is_some(),
            ik_quality: s.ik_quality,
            ik_trial: s.ik_trial,
            resumed: s.resumed.clone(),
            igtl: s.igtl,
            commands_taken: s.commands_taken,
            hand: s.hand.as_ref().map(crate::hand::HandView::of),
        }
    }
}

/// Where the session thread leaves its snapshots and the UI takes the latest.
/// The lock is held only to swap or clone an `Arc`, never while anything is drawn.
#[derive(Debug, Clone)]
pub struct Snapshots(Arc<Mutex<Arc<Live>>>);

impl Snapshots {
    /// A board holding a first snapshot.
    pub fn new(first: Live) -> Self {
        Self(Arc::new(Mutex::new(Arc::new(first))))
    }

    /// The latest snapshot.
    pub fn latest(&self) -> Arc<Live> {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Replaces the latest snapshot; the one replaced is freed after the lock is let go.
    pub fn publish(&self, next: Live) {
        let next = Arc::new(next);
        let old = std::mem::replace(
            &mut *self.0.lock().unwrap_or_else(PoisonError::into_inner),
            next,
        );
        drop(old);
    }
}
