//! The session thread: owns the [`Protocol`], feeds it the device's frames and
//! the user's commands, hands its records to the recorder, keeps the live
//! figures the UI draws, and tells the simulated subject what to do.

use crate::device::{DeviceCommand, DeviceEvent, DeviceKind, DeviceStats};
use crate::recorder::{RecorderMsg, RecorderStats};
use crate::report::ModelReport;
use phalanx_core::capture::SessionMeta;
use phalanx_core::capture::{JointPositions, Truth};
use phalanx_core::kinematics::angles::{AngleMethod, JointCoordinateSystems, ik_angles};
use phalanx_core::kinematics::fk;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::segments::{SegmentFrames, segments_ik, segments_of_fk};
use phalanx_core::kinematics::tracker::{Quality as IkQuality, Tracker};
use phalanx_core::math::{Point3, Rotation3};
use phalanx_core::model::{BuildOptions, FingerModel, build_model};
use phalanx_core::pose::{angle_between, mean_rotation};
use phalanx_core::sample::{Frame, Hand, Joint, Segment, StationMap};
use phalanx_igtl::finger::{DeviceClock, frame_messages};
use phalanx_igtl::{Server, ServerConfig, ServerStats};
use phalanx_session::protocol::resume::{Resumed, reopen};
use phalanx_session::protocol::{Gates, ModelFailure, Phase, Protocol, Record, Step};
use phalanx_synth::Activity;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// A user action, as the buttons name it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// Start the current step's recording (or a trial).
    Start,
    /// Stop the current recording.
    Stop,
    /// Capture a landmark.
    Capture(&'static str),
    /// Accept the current step (its gate decides).
    Next,
    /// Go back to a step.
    Redo(Step),
    /// Build the model on a worker thread.
    BuildModel,
    /// Change the session's subject (setup only).
    SetSubject(String),
    /// Change the hand (setup only); a simulated subject becomes that hand.
    SetHand(Hand),
    /// Put a role on a station (setup only); a role already on that station
    /// swaps to this role's old station. A simulated subject streams the new roles.
    SetStation(Segment, u32),
    /// Start (`Some`) or stop (`None`) streaming the live finger over OpenIGTLink, at
    /// any step, recording or not.
    Igtl(Option<IgtlRequest>),
}

/// Where the OpenIGTLink server listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IgtlRequest {
    /// The TCP port (18944 is the protocol's; 0 takes any free port).
    pub port: u16,
    /// Listen on every interface (other computers, a 3D Slicer elsewhere), not only
    /// this computer's loopback.
    pub all_interfaces: bool,
}

/// The OpenIGTLink server's state, for the UI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IgtlStatus {
    /// Where it listens.
    pub address: std::net::SocketAddr,
    /// Its figures (clients, messages, latency).
    pub stats: ServerStats,
}

/// What the UI and the model thread send to the session thread.
#[derive(Debug)]
pub enum Input {
    /// From the UI.
    Command(Command),
    /// From the model thread.
    Model(Box<Result<FingerModel, ModelFailure>>),
}

/// How many seconds of history the plots show.
pub const HISTORY_S: f64 = 10.0;
/// Plot samples per device second (every fourth frame at 240 Hz).
const HISTORY_EVERY: u64 = 4;

/// The state the UI draws, shared behind a mutex.
#[derive(Debug)]
pub struct Live {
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
}

impl Live {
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
        }
    }
}

/// Opens the session folder: a folder that holds a `session.json` is reopened
/// where it stopped (its own description kept, `fresh` ignored); any other
/// starts a new session described by `fresh`.
pub fn open(
    dir: &Path,
    fresh: SessionMeta,
    gates: Gates,
) -> anyhow::Result<(Protocol, Option<Resumed>)> {
    match reopen(dir, gates.clone())? {
        Some(resumed) => Ok((resumed.protocol.clone(), Some(resumed))),
        None => Ok((Protocol::new(fresh, gates), None)),
    }
}

/// Brings a reopened session's live state up: the recovered partial
/// recordings rewritten (through the recorder, before anything else), the
/// model's report and two-receiver tracking restored.
pub fn restore(l: &mut Live, resumed: &Resumed, recorder: &Sender<RecorderMsg>) {
    for r in &resumed.records {
        if matches!(r, Record::Frame { .. }) {
            l.frames_recorded += 1;
        }
        let _ = recorder.send(RecorderMsg::Record(r.clone()));
    }
    if let Some(Ok(model)) = l.protocol.model() {
        let model = model.clone();
        restore_model(l, &model);
    }
    l.resumed = Some(format!(
        "Reopened {}: {}",
        l.dir.display(),
        resumed.summary()
    ));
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

/// The report and the tracker of a model.
fn restore_model(l: &mut Live, model: &FingerModel) {
    l.report = ModelReport::new(model, l.truth.as_ref());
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

/// Locks the shared state, recovering it if a thread panicked while holding it
/// (the data is plain figures: better shown than lost).
pub fn lock(live: &Mutex<Live>) -> MutexGuard<'_, Live> {
    live.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// What the simulated subject does at this point of the protocol.
pub fn activity_for(protocol: &Protocol) -> Activity {
    match protocol.current() {
        Step::Setup | Step::Model => Activity::Rest,
        Step::StylusPivot => Activity::StylusPivot,
        Step::Reference => Activity::Reference,
        Step::Landmarks => match protocol.capturing_landmark().or(protocol.next_landmark()) {
            Some(label) => Activity::Landmark(label.to_owned()),
            None => Activity::Reference,
        },
        Step::Grasp => {
            if protocol.phase() == Phase::Recording {
                Activity::Grasp
            } else {
                Activity::Reference
            }
        }
        Step::Trials => Activity::TwoReceiverTrial,
    }
}

/// The session thread's loop: commands are taken between frames, so that a
/// button acts within a frame. Ends when the device's channel closes.
pub fn run(
    live: &Arc<Mutex<Live>>,
    frames: &Receiver<DeviceEvent>,
    inputs: &Receiver<Input>,
    inputs_tx: &Sender<Input>,
    recorder: &Sender<RecorderMsg>,
    device: &Sender<DeviceCommand>,
) {
    let mut activity = None;
    let mut reference_rel: Option<[Rotation3; 3]> = None;
    let mut igtl: Option<(Server, DeviceClock)> = None;
    let mut igtl_shown = Instant::now();
    loop {
        let mut pending: Vec<Input> = inputs.try_iter().collect();
        let event = match frames.recv_timeout(std::time::Duration::from_millis(20)) {
            Ok(e) => Some(e),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        pending.extend(inputs.try_iter());
        let mut l = lock(live);
        let mut records = Vec::new();
        for input in pending {
            match input {
                Input::Command(Command::Igtl(request)) => {
                    igtl = switch_igtl(&mut l, igtl.take(), request);
                }
                Input::Command(cmd) => match apply(&mut l, cmd.clone(), inputs_tx) {
                    Ok(r) => {
                        records.extend(r);
                        l.message = None;
                        if matches!(cmd, Command::SetHand(_) | Command::SetStation(..))
                            && l.device_kind == Some(DeviceKind::Simulated)
                        {
                            let meta = l.protocol.meta();
                            let _ = device.send(DeviceCommand::Simulate {
                                hand: meta.hand,
                                stations: meta.stations.clone(),
                            });
                        }
                    }
                    Err(e) => l.message = Some(e),
                },
                Input::Model(result) => model_built(&mut l, *result, recorder),
            }
        }
        match event {
            Some(DeviceEvent::Frame(frame, truth)) => {
                let born = Instant::now();
                l.frames_received += 1;
                records.extend(l.protocol.push(&frame));
                if !l.protocol.is_done(Step::Reference) {
                    reference_rel = None;
                } else if reference_rel.is_none() {
                    reference_rel = reference_relatives(&l.protocol);
                }
                let segments = update_live(&mut l, &frame, reference_rel.as_ref(), igtl.is_some());
                if let Some((server, clock)) = igtl.as_mut() {
                    // Hands the frame to the server's client queues and returns: a
                    // slow client is dropped, never waited for.
                    server.publish(frame_messages(clock, born, &frame, &segments));
                    if igtl_shown.elapsed() >= IGTL_STATUS_EVERY {
                        igtl_shown = Instant::now();
                        l.igtl = Some(IgtlStatus {
                            address: server.local_addr(),
                            stats: server.stats(),
                        });
                    }
                }
                l.true_joints = truth;
                l.frame = Some(frame);
            }
            Some(DeviceEvent::Opened(info)) => device_opened(&mut l, *info, device),
            Some(DeviceEvent::Stats(stats)) => l.device = stats,
            Some(DeviceEvent::Failed(e)) => {
                l.bring_up = None;
                l.device_error = Some(e);
            }
            Some(DeviceEvent::Progress(p)) => l.bring_up = Some(p),
            None => {}
        }
        for r in records {
            if matches!(r, Record::Frame { .. }) {
                l.frames_recorded += 1;
            }
            let _ = recorder.send(RecorderMsg::Record(r));
        }
        let wanted = activity_for(&l.protocol);
        drop(l);
        if activity.as_ref() != Some(&wanted) {
            let _ = device.send(DeviceCommand::Activity(wanted.clone()));
            activity = Some(wanted);
        }
    }
}

fn model_built(
    l: &mut Live,
    result: Result<FingerModel, ModelFailure>,
    recorder: &Sender<RecorderMsg>,
) {
    l.building = false;
    if let Ok(model) = &result {
        restore_model(l, model);
        match model.to_json() {
            Ok(text) => {
                let _ = recorder.send(RecorderMsg::Model(text));
            }
            Err(e) => l.message = Some(format!("model.json: {e}")),
        }
    } else {
        l.report = None;
    }
    if let Err(e) = l.protocol.set_model(result) {
        l.message = Some(e.to_string());
    }
}

fn apply(l: &mut Live, cmd: Command, inputs_tx: &Sender<Input>) -> Result<Vec<Record>, String> {
    if cmd == Command::Start && l.protocol.current() == Step::Trials {
        // A new trial: its own figures, and the alarm of a slip in the last one
        // (latched in the tracker) released once the receiver has been re-taped.
        l.ik_trial = TrialIk::default();
        l.ik_quality = None;
        if let Some(tracker) = l.tracker.as_mut() {
            tracker.reset();
        }
    }
    let p = &mut l.protocol;
    let out = match cmd {
        Command::Start => p.start(),
        Command::Stop => Ok(p.stop()),
        Command::Capture(label) => p.capture_landmark(label),
        Command::Next => p.accept(),
        Command::Redo(step) => {
            let r = p.redo(step);
            if r.is_ok() && step != Step::Trials {
                l.report = None;
                l.skeleton = None;
                l.tracker = None;
                l.jcs = None;
            }
            r
        }
        Command::SetSubject(subject) => {
            let mut meta = p.meta().clone();
            meta.subject = subject;
            p.set_meta(meta).map(|()| Vec::new())
        }
        Command::SetHand(hand) => {
            let mut meta = p.meta().clone();
            meta.hand = hand;
            p.set_meta(meta).map(|()| Vec::new())
        }
        Command::SetStation(segment, station) => {
            let mut meta = p.meta().clone();
            meta.stations = with_station(&meta.stations, segment, station)?;
            p.set_meta(meta).map(|()| Vec::new())
        }
        Command::Igtl(_) => return Ok(Vec::new()),
        Command::BuildModel => {
            if p.current() != Step::Model {
                return Err("Build model belongs to the Model step".into());
            }
            if l.building {
                return Ok(Vec::new());
            }
            l.building = true;
            let capture = p.capture();
            let tx = inputs_tx.clone();
            std::thread::Builder::new()
                .name("model".into())
                .spawn(move || {
                    // A builder that panics must still end the build, or the
                    // step would show "building" for ever.
                    let result = std::panic::catch_unwind(|| {
                        build_model(&capture, &BuildOptions::default())
                    })
                    .map_err(|panic| ModelFailure::Worker(panic_message(&*panic)))
                    .and_then(|built| built.map_err(ModelFailure::Build));
                    let _ = tx.send(Input::Model(Box::new(result)));
                })
                .map_err(|e| format!("cannot start the model thread: {e}"))?;
            return Ok(Vec::new());
        }
    };
    out.map_err(|e| e.to_string())
}

/// What a panic said, when it said it with a string.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "it stopped without a message".to_owned())
}

/// `stations` with `segment` on `station`; a role already there takes
/// `segment`'s old station (or is unmapped if `segment` had none).
pub fn with_station(
    stations: &StationMap,
    segment: Segment,
    station: u32,
) -> Result<StationMap, String> {
    let old = stations.station(segment);
    let pairs = Segment::ALL.into_iter().filter_map(|seg| {
        if seg == segment {
            return Some((seg, station));
        }
        let st = stations.station(seg)?;
        if u32::from(st) == station {
            old.map(|o| (seg, u32::from(o)))
        } else {
            Some((seg, u32::from(st)))
        }
    });
    StationMap::new(pairs).map_err(|e| e.to_string())
}

/// A device came up (another device chosen, or the simulated subject remade):
/// the session records its name and rate, and keeps the roles the user set.
fn device_opened(l: &mut Live, info: crate::device::DeviceInfo, device: &Sender<DeviceCommand>) {
    l.device_error = None;
    l.bring_up = None;
    let meta = l.protocol.meta();
    if info.hand.is_some_and(|h| h != meta.hand)
        || info.truth.is_some() && info.stations != meta.stations
    {
        // A simulated subject made afresh: make it the hand and roles the user set.
        let _ = device.send(DeviceCommand::Simulate {
            hand: meta.hand,
            stations: meta.stations.clone(),
        });
    }
    l.device_kind = Some(info.kind);
    l.truth = info.truth;
    let mut meta = l.protocol.meta().clone();
    meta.device = info.name;
    meta.rate_hz = info.rate_hz;
    meta.device_settings = info.settings.map(Box::new);
    if meta != *l.protocol.meta()
        && let Err(e) = l.protocol.set_meta(meta)
    {
        l.message = Some(format!("the device changed after the setup: {e}"));
    }
}

/// The adjacent-receiver relative rotations (dorsum→proximal, proximal→middle,
/// middle→distal) averaged over the reference posture.
fn reference_relatives(protocol: &Protocol) -> Option<[Rotation3; 3]> {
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
fn update_live(
    l: &mut Live,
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

/// How often the UI's OpenIGTLink figures are refreshed.
const IGTL_STATUS_EVERY: Duration = Duration::from_millis(250);

/// Starts, restarts or stops the OpenIGTLink server; its failure to listen is the
/// message the UI shows.
fn switch_igtl(
    l: &mut Live,
    running: Option<(Server, DeviceClock)>,
    request: Option<IgtlRequest>,
) -> Option<(Server, DeviceClock)> {
    if let Some((server, _)) = running {
        server.shutdown();
    }
    l.igtl = None;
    let request = request?;
    let host = if request.all_interfaces {
        "0.0.0.0"
    } else {
        "127.0.0.1"
    };
    match Server::bind((host, request.port), ServerConfig::default()) {
        Ok(server) => {
            l.igtl = Some(IgtlStatus {
                address: server.local_addr(),
                stats: server.stats(),
            });
            l.message = None;
            Some((server, DeviceClock::default()))
        }
        Err(e) => {
            l.message = Some(format!(
                "OpenIGTLink: cannot listen on {host}:{}: {e}",
                request.port
            ));
            None
        }
    }
}
