//! The session thread's own state: the protocol, the latest frame, the plots'
//! history, the model's report and tracker, the IK figures, each digit's
//! figures; and its update from each device frame (angles, skeleton, segment
//! frames). Only the session thread holds it; the UI draws the snapshots it
//! publishes ([`crate::snapshot::Live`]).

use crate::device::{DeviceKind, DeviceStats};
pub use crate::digits::DigitLive;
use crate::digits::witness_floors;
use crate::recorder::RecorderStats;
use crate::report::ModelReport;
use phalanx_core::capture::{JointPositions, Truth};
use phalanx_core::kinematics::angles::{AngleMethod, JointCoordinateSystems, ik_angles};
use phalanx_core::kinematics::fk;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::segments::{SegmentFrames, segments_ik, segments_of_fk};
use phalanx_core::kinematics::tracker::{Quality as IkQuality, Tracker};
use phalanx_core::math::{Point3, Rotation3};
use phalanx_core::model::FingerModel;
use phalanx_core::pose::{angle_between, mean_rotation};
use phalanx_core::sample::{Frame, Joint, Segment};
use phalanx_igtl::ServerStats;
use phalanx_session::protocol::{Phase, Protocol, Step};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The OpenIGTLink server's state, for the UI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IgtlStatus {
    /// Where it listens.
    pub address: std::net::SocketAddr,
    /// Its figures (clients, messages, latency).
    pub stats: ServerStats,
}

/// How many seconds of history the plots show.
pub const HISTORY_S: f64 = 10.0;
/// Plot samples per device second (every fourth frame at 240 Hz).
const HISTORY_EVERY: u64 = 4;

/// The session thread's state.
#[derive(Debug)]
pub struct SessionState {
    /// The protocol.
    pub protocol: Protocol,
    /// The latest frame.
    pub frame: Option<Frame>,
    /// The simulator's true joints at the latest frame.
    pub true_joints: Option<JointPositions>,
    /// Joint angles (MP, PIP, DIP), degrees, over the last seconds: `(t_s, angles)`.
    pub angles: VecDeque<(f64, [Option<f64>; 3])>,
    /// The current step's quality figure over the last seconds.
    pub quality: VecDeque<(f64, f64)>,
    /// The step the quality history belongs to.
    pub quality_step: Step,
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
    /// The simulator's truth, when simulated.
    pub truth: Option<Truth>,
    /// The session folder.
    pub dir: PathBuf,
    /// Frames the session thread received.
    pub frames_received: u64,
    /// Frames handed to the recorder.
    pub frames_recorded: u64,
    /// The recorder's figures.
    pub recorder: Arc<Mutex<RecorderStats>>,
    /// Two-receiver tracking, once a model exists (trials).
    pub tracker: Option<Tracker>,
    /// The IK's quality at the latest tracked frame (residual, its level, alarm).
    pub ik_quality: Option<IkQuality>,
    /// The live IK over the trial being recorded, or the last one.
    pub ik_trial: TrialIk,
    /// What reopening the session folder found, when it was reopened.
    pub resumed: Option<String>,
    /// The joint coordinate systems of the model, once built (the angles' plot).
    pub jcs: Option<JointCoordinateSystems>,
    /// The OpenIGTLink stream, while on.
    pub igtl: Option<IgtlStatus>,
    /// Each digit's live figures (one today: the session's finger).
    pub digits: Vec<DigitLive>,
    /// Commands taken from the UI, in all.
    pub commands_taken: u64,
    /// The whole-hand session, when the setup chose several digits (or a hand
    /// folder was reopened): it takes the frames and commands instead of
    /// `protocol`, which then stands for the single-finger session unchosen.
    pub hand: Option<crate::hand::HandSession>,
}

impl SessionState {
    /// A fresh state.
    pub fn new(protocol: Protocol, dir: PathBuf, truth: Option<Truth>) -> Self {
        Self {
            protocol,
            frame: None,
            true_joints: None,
            angles: VecDeque::new(),
            quality: VecDeque::new(),
            quality_step: Step::Setup,
            device_kind: None,
            device: DeviceStats::default(),
            device_error: None,
            bring_up: None,
            message: None,
            building: false,
            report: None,
            skeleton: None,
            truth,
            dir,
            frames_received: 0,
            frames_recorded: 0,
            recorder: Arc::new(Mutex::new(RecorderStats::default())),
            tracker: None,
            ik_quality: None,
            ik_trial: TrialIk::default(),
            resumed: None,
            jcs: None,
            igtl: None,
            digits: Vec::new(),
            commands_taken: 0,
            hand: None,
        }
    }
}

impl SessionState {
    /// Takes a model as the session thread does once one is built or reopened:
    /// its report, joint coordinate systems, tracker and digits' figures.
    pub fn take_model(&mut self, model: &FingerModel) {
        restore_model(self, model);
    }

    /// Takes one device frame's live figures as the session thread does (the
    /// protocol is not fed: a hand-built state for a drawing).
    pub fn take_frame(&mut self, frame: &Frame) {
        let _ = update_live(self, frame, None, false);
        self.frame = Some(frame.clone());
    }
}

/// How the two-receiver IK did over a trial's recorded frames (chapter 5's
/// residual; the tracker's suspect flags and alarm).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrialIk {
    /// Frames recorded.
    pub frames: usize,
    /// Of them, frames the IK solved.
    pub tracked: usize,
    /// Of the solved, frames whose residual jumped above its level.
    pub suspect: usize,
    /// The sum of the solved frames' residuals, mm.
    pub residual_sum_mm: f64,
    /// The frame from which the residual stayed high (a slipped receiver).
    pub alarm_since_frame: Option<u64>,
}

impl TrialIk {
    /// The mean residual over the solved frames, mm.
    pub fn mean_residual_mm(&self) -> Option<f64> {
        (self.tracked > 0).then(|| self.residual_sum_mm / self.tracked as f64)
    }
}

/// The report, the tracker and the digits' figures of a model.
pub(crate) fn restore_model(l: &mut SessionState, model: &FingerModel) {
    l.report = ModelReport::new(model, l.truth.as_ref());
    let outside = l.report.as_ref().and_then(ModelReport::within_tolerances) == Some(false);
    l.digits = vec![DigitLive::of_finger(
        model,
        witness_floors(model, &l.protocol.capture()),
        outside,
    )];
    l.jcs = match JointCoordinateSystems::new(model) {
        Ok(j) => Some(j),
        Err(e) => {
            l.message = Some(format!("joint angles unavailable: {e}"));
            None
        }
    };
    l.tracker = match Tracker::new(model, IkMethod::UserAxis) {
        Ok(t) => Some(t),
        Err(e) => {
            l.message = Some(format!("two-receiver tracking unavailable: {e}"));
            None
        }
    };
}

/// The adjacent-receiver relative rotations (dorsum→proximal, proximal→middle,
/// middle→distal) averaged over the reference posture.
pub(crate) fn reference_relatives(protocol: &Protocol) -> Option<[Rotation3; 3]> {
    let capture = protocol.capture();
    let st = |s| protocol.meta().stations.station(s);
    let chain = [
        (st(Segment::Dorsum)?, st(Segment::Proximal)?),
        (st(Segment::Proximal)?, st(Segment::Middle)?),
        (st(Segment::Middle)?, st(Segment::Distal)?),
    ];
    let mut out = [Rotation3::identity(); 3];
    for (k, (a, b)) in chain.into_iter().enumerate() {
        let rel: Vec<Rotation3> = capture
            .reference
            .iter()
            .filter_map(|f| Some(f.pose(a)?.rotation.inverse() * f.pose(b)?.rotation))
            .collect();
        out[k] = mean_rotation(&rel)?;
    }
    Some(out)
}

/// Updates the live figures from one frame; returns the frame's segment frames (FK
/// with a model outside the trials, the IK in them; none before a model), which the
/// OpenIGTLink stream sends, when `streaming`.
///
/// This runs on every device frame, up to 25 times faster than real time in the
/// tests, so it does only what is used: the angles only on the frames the plot's
/// history keeps, the segment frames only while streaming, the FK once.
pub(crate) fn update_live(
    l: &mut SessionState,
    frame: &Frame,
    reference_rel: Option<&[Rotation3; 3]>,
    streaming: bool,
) -> SegmentFrames {
    let meta = l.protocol.meta().clone();
    let pose = |s| frame.pose(meta.stations.station(s)?);
    let model = match l.protocol.model() {
        Some(Ok(m)) => Some(m),
        _ => None,
    };
    let pairs = [
        (Segment::Dorsum, Segment::Proximal),
        (Segment::Proximal, Segment::Middle),
        (Segment::Middle, Segment::Distal),
    ];
    let mut angles = [None; 3];
    let mut segments = SegmentFrames::default();
    let history = frame.frame.is_multiple_of(HISTORY_EVERY);
    let trials = l.protocol.current() == Step::Trials;
    if trials && let Some(tracker) = l.tracker.as_mut() {
        // Two receivers: the joints and angles come from the IK (chapter 5).
        let tracked = tracker.feed(frame).tracked().copied();
        l.ik_quality = tracked.map(|t| t.quality);
        if l.protocol.phase() == Phase::Recording {
            let trial = &mut l.ik_trial;
            trial.frames += 1;
            if let Some(t) = &tracked {
                trial.tracked += 1;
                trial.suspect += usize::from(t.quality.suspect);
                trial.residual_sum_mm += t.quality.residual_mm;
                trial.alarm_since_frame = trial.alarm_since_frame.or(t.quality.alarm_since_frame);
            }
        }
        l.skeleton = tracked.map(|t| Joint::ALL.map(|j| Some(t.joints().get(j))));
        if let (Some(digit), Some(m)) = (l.digits.first_mut(), model) {
            digit.joints = l.skeleton.map_or_else(|| vec![None; 4], |s| s.to_vec());
            digit.ik_residual_mm = tracked.map(|t| (t.quality.residual_mm, t.quality.baseline_mm));
            digit.ik_alarm = tracked.is_some_and(|t| t.quality.alarm_since_frame.is_some());
            // The witness wherever the receivers between the ends are still worn.
            digit.update_fk(m, frame, &fk::fk_frame(m, frame));
        }
        if let (Some(t), Some(m), Some(jcs)) = (tracked, model, l.jcs.as_ref())
            && history
        {
            // The same angles as `phalanx angles --method ik`.
            if let Some(a) = ik_angles(jcs, m, frame, &t) {
                angles = a.flexion_deg();
            }
        }
        if let (Some(t), Some(m), true) = (tracked, model, streaming) {
            let (d, p) = (pose(Segment::Dorsum), pose(Segment::Distal));
            if let (Some(d), Some(p)) = (d, p) {
                segments = segments_ik(m, d, p, &t.solution);
            }
        }
    } else if let Some(m) = model {
        let fk = fk::fk_frame(m, frame);
        if !trials {
            l.skeleton = Some(Joint::ALL.map(|j| fk.position(j)));
            if let Some(digit) = l.digits.first_mut() {
                digit.joints = Joint::ALL.map(|j| fk.position(j)).to_vec();
                digit.update_fk(m, frame, &fk);
            }
        }
        if streaming || history {
            segments = segments_of_fk(m, frame, &fk);
        }
        if let (Some(jcs), true) = (l.jcs.as_ref(), history) {
            // The same angles as `phalanx angles --method fk` (its `fk_angles`): the
            // ISB JCS's flexion.
            angles = jcs.method_angles(AngleMethod::Fk, &segments).flexion_deg();
        }
    } else if history {
        for (k, (a, b)) in pairs.into_iter().enumerate() {
            let (Some(pa), Some(pb)) = (pose(a), pose(b)) else {
                continue;
            };
            // Before the model: the magnitude of the relative rotation since the
            // reference posture (METHODS §6), unsigned.
            angles[k] = reference_rel
                .map(|r| angle_between(&r[k], &(pa.rotation.inverse() * pb.rotation)).to_degrees());
        }
    }
    if !trials && model.is_none() {
        l.skeleton = None;
    }
    if history {
        let t = frame.t_s;
        l.angles.push_back((t, angles));
        while l.angles.front().is_some_and(|(t0, _)| t - t0 > HISTORY_S) {
            l.angles.pop_front();
        }
        let step = l.protocol.current();
        if step != l.quality_step {
            l.quality.clear();
            l.quality_step = step;
        }
        if let Some(q) = l.protocol.quality() {
            l.quality.push_back((t, q.value));
        }
        while l
            .quality
            .front()
            .is_some_and(|(t0, _)| t - t0 > HISTORY_S * 2.0)
        {
            l.quality.pop_front();
        }
    }
    segments
}
