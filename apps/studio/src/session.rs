//! The session thread: owns the [`Protocol`] and the tracker (its
//! [`SessionState`], in `live.rs`), feeds them the device's frames and the
//! user's commands, hands its records to the recorder, publishes the snapshots
//! the UI draws ([`Live`], in `snapshot.rs`), and tells the simulated subject
//! what to do.

use crate::device::{DeviceCommand, DeviceEvent, DeviceKind};
use crate::recorder::RecorderMsg;
use phalanx_core::capture::SessionMeta;
use phalanx_core::digit::Digit;
use phalanx_core::hand::HandModel;
use phalanx_core::math::Rotation3;
use phalanx_core::model::{BuildOptions, FingerModel, build_model};
use phalanx_core::sample::{Hand, Segment, StationMap};
use phalanx_igtl::finger::{DeviceClock, frame_messages};
use phalanx_igtl::hand::hand_frame_messages;
use phalanx_igtl::{Server, ServerConfig};
use phalanx_session::protocol::hand::HandRecord;
use phalanx_session::protocol::hand::{HandStep, StationRole};
use phalanx_session::protocol::resume::{Resumed, reopen};
use phalanx_session::protocol::{Gates, ModelFailure, Phase, Protocol, Record, Step};
use phalanx_synth::Activity;
use std::path::Path;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

pub use crate::live::{DigitLive, HISTORY_S, IgtlStatus, SessionState, TrialIk};
use crate::live::{reference_relatives, restore_model, update_live};
pub use crate::snapshot::{Live, PUBLISH_EVERY, Snapshots};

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
    /// The setup's digit choice: several start the whole-hand session, one is
    /// the single-finger session (setup only).
    SetDigits(Vec<Digit>),
    /// Go back to a step of the whole-hand session.
    RedoHand(HandStep),
    /// Put a role of the whole hand's station plan on a station (its setup
    /// only); refused when another role has it. A simulated hand streams the
    /// new plan.
    SetHandStation(StationRole, u32),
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

/// What the UI and the model thread send to the session thread.
#[derive(Debug)]
pub enum Input {
    /// From the UI.
    Command(Command),
    /// From the model thread.
    Model(Box<Result<FingerModel, ModelFailure>>),
    /// From the hand model's thread.
    HandModel(Box<Result<HandModel, String>>),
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
pub fn restore(l: &mut SessionState, resumed: &Resumed, recorder: &Sender<RecorderMsg>) {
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
/// button acts within a frame; a snapshot is published at once after a
/// command and otherwise at most every [`PUBLISH_EVERY`]. Ends when the
/// device's channel closes, with a last snapshot.
pub fn run(
    mut state: SessionState,
    snapshots: &Snapshots,
    frames: &Receiver<DeviceEvent>,
    inputs: &Receiver<Input>,
    inputs_tx: &Sender<Input>,
    recorder: &Sender<RecorderMsg>,
    device: &Sender<DeviceCommand>,
) {
    let mut activity = None;
    let mut hand_map = None;
    let mut hand_activity = None;
    let mut reference_rel: Option<[Rotation3; 3]> = None;
    let mut igtl: Option<(Server, DeviceClock)> = None;
    let mut igtl_shown = Instant::now();
    let mut published = Instant::now();
    loop {
        let mut pending: Vec<Input> = inputs.try_iter().collect();
        let event = match frames.recv_timeout(std::time::Duration::from_millis(20)) {
            Ok(e) => Some(e),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        pending.extend(inputs.try_iter());
        let l = &mut state;
        let commanded = pending.iter().any(|i| matches!(i, Input::Command(_)));
        let mut records = Vec::new();
        let mut hand_records = Vec::new();
        for input in pending {
            if matches!(input, Input::Command(_)) {
                l.commands_taken += 1;
            }
            match input {
                Input::Command(Command::Igtl(request)) => {
                    igtl = switch_igtl(l, igtl.take(), request);
                }
                Input::Command(Command::SetDigits(digits)) => {
                    match crate::hand_session::set_digits(l, digits) {
                        Ok(()) => l.message = None,
                        Err(e) => l.message = Some(e),
                    }
                }
                Input::Command(cmd) if l.hand.is_some() => {
                    match crate::hand_session::apply_hand(l, &cmd, inputs_tx) {
                        Ok(r) => {
                            hand_records.extend(r);
                            l.message = None;
                        }
                        Err(e) => l.message = Some(e),
                    }
                }
                Input::Command(cmd) => match apply(l, cmd.clone(), inputs_tx) {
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
                Input::Model(result) => model_built(l, *result, recorder),
                Input::HandModel(result) => {
                    if let Some(text) = crate::hand_session::hand_model_built(l, *result) {
                        let _ = recorder.send(RecorderMsg::Model(text));
                    }
                }
            }
        }
        match event {
            Some(DeviceEvent::Frame(frame, truth)) => {
                let born = Instant::now();
                l.frames_received += 1;
                if let Some(h) = l.hand.as_mut() {
                    hand_records.extend(h.protocol.push(&frame));
                    let digits = h.update_live(&frame, igtl.is_some());
                    if let Some((server, clock)) = igtl.as_mut() {
                        // Every digit placed, `DIGIT.SEGMENT`, as `phalanx stream` on a hand.
                        server.publish(hand_frame_messages(clock, born, &frame, &digits));
                        show_igtl(l, server, &mut igtl_shown);
                    }
                    l.true_joints = truth;
                    l.frame = Some(frame);
                } else {
                    records.extend(l.protocol.push(&frame));
                    if !l.protocol.is_done(Step::Reference) {
                        reference_rel = None;
                    } else if reference_rel.is_none() {
                        reference_rel = reference_relatives(&l.protocol);
                    }
                    let segments = update_live(l, &frame, reference_rel.as_ref(), igtl.is_some());
                    if let Some((server, clock)) = igtl.as_mut() {
                        // Hands the frame to the server's client queues and returns: a
                        // slow client is dropped, never waited for.
                        server.publish(frame_messages(clock, born, &frame, &segments));
                        show_igtl(l, server, &mut igtl_shown);
                    }
                    l.true_joints = truth;
                    l.frame = Some(frame);
                }
            }
            Some(DeviceEvent::Opened(info)) => device_opened(l, *info, device),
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
        for r in hand_records {
            if matches!(
                r,
                HandRecord::Pass(_, Record::Frame { .. }) | HandRecord::Hand(Record::Frame { .. })
            ) {
                l.frames_recorded += 1;
            }
            let _ = recorder.send(RecorderMsg::Hand(r));
        }
        if l.hand.is_none() && hand_map.take().is_some() {
            // Back to one finger at the setup: the simulated finger streams again.
            hand_activity = None;
            let meta = l.protocol.meta();
            let _ = device.send(DeviceCommand::Simulate {
                hand: meta.hand,
                stations: meta.stations.clone(),
            });
        }
        if let Some(h) = &l.hand
            && l.device_kind == Some(DeviceKind::Simulated)
        {
            // The simulated hand's receivers where the pass wants them, and doing
            // what the step asks.
            let map = h.carriers();
            if hand_map.as_ref() != Some(&map) {
                let _ = device.send(DeviceCommand::SimulateHand {
                    hand: h.protocol.setup().hand,
                    map: map.clone(),
                });
                hand_map = Some(map);
            }
            let wanted = h.activity();
            if hand_activity.as_ref() != Some(&wanted) {
                let _ = device.send(DeviceCommand::HandActivity(wanted.clone()));
                hand_activity = Some(wanted);
            }
        }
        let wanted = activity_for(&l.protocol);
        if commanded || published.elapsed() >= PUBLISH_EVERY {
            snapshots.publish(Live::of(l));
            published = Instant::now();
        }
        if activity.as_ref() != Some(&wanted) {
            let _ = device.send(DeviceCommand::Activity(wanted.clone()));
            activity = Some(wanted);
        }
    }
    snapshots.publish(Live::of(&state));
}

fn model_built(
    l: &mut SessionState,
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
        l.digits.clear();
    }
    if let Err(e) = l.protocol.set_model(result) {
        l.message = Some(e.to_string());
    }
}

fn apply(
    l: &mut SessionState,
    cmd: Command,
    inputs_tx: &Sender<Input>,
) -> Result<Vec<Record>, String> {
    if cmd == Command::Start && l.protocol.current() == Step::Trials {
        // A new trial: its own figures, and the alarm of a slip in the last one
        // (latched in the tracker) released once the receiver has been re-taped.
        l.ik_trial = TrialIk::default();
        l.ik_quality = None;
        for digit in &mut l.digits {
            digit.reset();
        }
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
                l.digits.clear();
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
        Command::Igtl(_) | Command::SetDigits(_) | Command::RedoHand(_) => return Ok(Vec::new()),
        Command::SetHandStation(..) => {
            return Err("the station plan is a whole-hand session's: choose several digits".into());
        }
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
fn device_opened(
    l: &mut SessionState,
    info: crate::device::DeviceInfo,
    device: &Sender<DeviceCommand>,
) {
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

/// How often the UI's OpenIGTLink figures are refreshed.
const IGTL_STATUS_EVERY: Duration = Duration::from_millis(250);

/// The server's figures for the UI, every [`IGTL_STATUS_EVERY`].
fn show_igtl(l: &mut SessionState, server: &Server, shown: &mut Instant) {
    if shown.elapsed() >= IGTL_STATUS_EVERY {
        *shown = Instant::now();
        l.igtl = Some(IgtlStatus {
            address: server.local_addr(),
            stats: server.stats(),
        });
    }
}

/// Starts, restarts or stops the OpenIGTLink server; its failure to listen is the
/// message the UI shows.
fn switch_igtl(
    l: &mut SessionState,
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
