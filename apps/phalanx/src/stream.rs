//! `phalanx stream`: the live finger out over OpenIGTLink (FORMATS.md, "Streaming out
//! live"), from a Liberty on a port or a simulated one, both through the real driver.
//!
//! One thread owns the capture: it takes each device frame from the driver, streams it
//! to the recording (`--record`), runs the model's kinematics (forward kinematics when
//! the frame carries every finger receiver, the two-receiver IK otherwise), streams the
//! joints (`--joints`) and hands the frame's messages to the OpenIGTLink server, which
//! never blocks it (`phalanx_igtl::server`): clients come and go, a slow one is dropped,
//! the capture goes on. A hand model streams every digit ([`hand`]).

mod hand;

use anyhow::{Context as _, bail};
use phalanx_core::kinematics::fk::{fk_frame, joint_samples};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::segments::{SegmentFrames, segments_fk, segments_ik};
use phalanx_core::kinematics::tracker::{FrameOutcome, Tracker};
use phalanx_core::model::FingerModel;
use phalanx_core::sample::{Frame, Segment, Station};
use phalanx_igtl::finger::{DeviceClock, frame_messages};
use phalanx_igtl::hand::hand_frame_messages;
use phalanx_igtl::{Server, ServerConfig};
use phalanx_liberty::driver::{Driver, DriverConfig, DriverEvent};
use phalanx_liberty::sim::{SimConfig, SimHandle};
use phalanx_liberty::source;
use phalanx_liberty::transport::Transport;
use phalanx_session::{JointsWriter, RecordingWriter};
use phalanx_synth as synth;
use std::collections::VecDeque;
use std::io::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What the simulated subject does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ActivityArg {
    /// The two-receiver trial: only the dorsum and distal receivers (the IK).
    Trial,
    /// Grasps on the two-second beat with every receiver on (forward kinematics).
    Grasp,
}

/// Arguments of `phalanx stream`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A Liberty's port: `usb` (the only Liberty on USB), `usb:BUS:ADDR`, or a device
    /// path (e.g. /dev/ttyS0, or the path `phalanx device sim` printed).
    #[arg(long, conflicts_with = "sim", required_unless_present = "sim")]
    pub port: Option<String>,
    /// A simulated Liberty with this subject (A-E or any id), on a pseudo-terminal;
    /// with a hand model, a simulated hand of that id (as `phalanx simulate --digits`
    /// draws it) moving freely with the model's six receivers on.
    #[arg(long)]
    pub sim: Option<String>,
    /// The simulated subject's seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// What the simulated subject does.
    #[arg(long, value_enum, default_value = "trial")]
    pub activity: ActivityArg,
    /// The model (model.json from `phalanx model build`): a finger's, or a hand's
    /// (`phalanx-hand-model/1`: every digit from the dorsum and its distal receiver).
    #[arg(long)]
    pub model: PathBuf,
    /// The OpenIGTLink port (18944 is the protocol's; 0 takes any free port). The
    /// address listened on is the first line on stdout.
    #[arg(long)]
    pub igtl: u16,
    /// The address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
    /// Stop after this many seconds of device time (default: until Enter is pressed or
    /// the device goes away).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Stream the device's frames to this recording CSV.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Stream the joints (MP, PIP, DIP, tip) to this joints.csv.
    #[arg(long)]
    pub joints: Option<PathBuf>,
    /// Write the run's figures (messages, clients, latency) to this JSON file.
    #[arg(long = "stats-json")]
    pub stats_json: Option<PathBuf>,
    #[command(flatten)]
    pub link: crate::device::LinkArgs,
    /// What the unit is set to (and read back) at bring-up, as for `device record`.
    #[command(flatten)]
    pub settings: crate::device::SettingsArgs,
}

/// The device, as the stream sees it: frames from the driver (the only glue between
/// the driver's samples and this command; see [`Device::next_frame`]).
struct Device {
    driver: Driver,
    /// The simulated unit, when simulated (it runs until dropped).
    _sim: Option<SimHandle>,
    /// Stations that stream: a frame is complete once they have all arrived.
    stations: usize,
    current: Option<Frame>,
    ready: VecDeque<(Frame, Instant)>,
    name: String,
}

/// Why the device stopped giving frames.
enum DeviceEnd {
    Disconnected(String),
}

impl Device {
    /// A Liberty on a port, or a simulated one served on a pseudo-terminal (the
    /// simulated subject doing `activity`, only the receivers it wears plugged in).
    fn open(
        args: &Args,
        hand_model: Option<&phalanx_core::hand::HandModel>,
    ) -> anyhow::Result<Self> {
        let link = args.link.link();
        let (transport, sim, name): (Box<dyn Transport>, _, _) = match (&args.port, &args.sim) {
            (Some(port), _) => (
                crate::device::open(port, &args.link)
                    .with_context(|| format!("{port}: cannot open the Liberty's port"))?,
                None,
                port.clone(),
            ),
            (None, Some(subject)) if hand_model.is_some() => {
                if args.activity != ActivityArg::Trial {
                    bail!(
                        "--activity {:?}: a simulated hand streams its six receivers' free motion (--activity trial)",
                        args.activity
                    );
                }
                let model = hand_model.ok_or_else(|| anyhow::anyhow!("no hand model"))?;
                let (plugged, mut live) = hand::simulated_hand(model, subject, args.seed);
                let (handle, device) = phalanx_liberty::sim::serve_on_pty(
                    SimConfig::new(plugged),
                    source::shared(source::FnSource::new(move |_| Some(live.next_frame()))),
                )?;
                let name = format!("simulated hand {subject} on {}", device.name());
                (Box::new(device), Some(handle), name)
            }
            (None, Some(subject)) => {
                let config = synth::SimConfig {
                    seed: args.seed,
                    grasp_cycles: usize::MAX,
                    ..synth::SimConfig::default()
                };
                let (activity, worn) = match args.activity {
                    ActivityArg::Trial => (
                        synth::Activity::TwoReceiverTrial,
                        vec![Segment::Dorsum, Segment::Distal],
                    ),
                    ActivityArg::Grasp => (
                        synth::Activity::Grasp,
                        vec![
                            Segment::Dorsum,
                            Segment::Proximal,
                            Segment::Middle,
                            Segment::Distal,
                            Segment::Stylus,
                        ],
                    ),
                };
                let plugged: Vec<Station> = worn
                    .iter()
                    .filter_map(|s| config.stations.station(*s))
                    .collect();
                let mut live =
                    synth::LiveSubject::new(synth::Subject::from_id(subject, args.seed), config);
                live.set_activity(activity);
                let (handle, device) = phalanx_liberty::sim::serve_on_pty(
                    SimConfig::new(plugged),
                    source::shared(source::FnSource::new(move |_| Some(live.next_frame()))),
                )?;
                let name = format!("simulated {subject} on {}", device.name());
                (Box::new(device), Some(handle), name)
            }
            (None, None) => bail!("give --port DEV or --sim SUBJECT"),
        };
        let config = DriverConfig {
            link,
            settings: args.settings.settings(),
            ..DriverConfig::default()
        };
        let driver = Driver::start_with_progress(transport, config, &mut |p| {
            eprintln!("bring-up: {p}");
        })
        .with_context(|| format!("{name}: the Liberty did not come up"))?;
        let stations = driver.info().stations().len();
        Ok(Self {
            driver,
            _sim: sim,
            stations,
            current: None,
            ready: VecDeque::new(),
            name,
        })
    }

    /// The next complete frame and when it was completed, waiting at most `wait`. A
    /// frame is complete when every streaming station has arrived, or (a station
    /// dropped out) when a sample of the next frame arrives.
    fn next_frame(&mut self, wait: Duration) -> Result<Option<(Frame, Instant)>, DeviceEnd> {
        let deadline = Instant::now() + wait;
        loop {
            if let Some(f) = self.ready.pop_front() {
                return Ok(Some(f));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.driver.events().recv_timeout(left) {
                Ok(DriverEvent::Sample(s)) => {
                    if self.current.as_ref().is_some_and(|f| f.frame != s.frame)
                        && let Some(done) = self.current.take()
                    {
                        self.ready.push_back((done, Instant::now()));
                    }
                    let f = self
                        .current
                        .get_or_insert_with(|| Frame::new(s.frame, s.t_s));
                    f.insert(s.station, s.pose, s.flag);
                    if f.samples.len() >= self.stations
                        && let Some(done) = self.current.take()
                    {
                        self.ready.push_back((done, Instant::now()));
                    }
                }
                Ok(DriverEvent::Disconnected { reason, .. }) => {
                    if let Some(done) = self.current.take() {
                        self.ready.push_back((done, Instant::now()));
                    }
                    if let Some(f) = self.ready.pop_front() {
                        return Ok(Some(f));
                    }
                    return Err(DeviceEnd::Disconnected(reason));
                }
                Ok(_) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => return Ok(None),
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(DeviceEnd::Disconnected("the driver stopped".into()));
                }
            }
        }
    }
}

/// The model's kinematics of one frame: the segment frames and the joints.
struct Kinematics<'a> {
    model: &'a FingerModel,
    tracker: Tracker,
    stations: [Option<Station>; 4],
}

impl<'a> Kinematics<'a> {
    fn new(model: &'a FingerModel) -> anyhow::Result<Self> {
        let st = |s| model.stations.station(s);
        Ok(Self {
            model,
            tracker: Tracker::new(model, IkMethod::UserAxis)?,
            stations: [
                st(Segment::Dorsum),
                st(Segment::Proximal),
                st(Segment::Middle),
                st(Segment::Distal),
            ],
        })
    }

    /// FK when the frame carries every finger receiver (each segment measured), else
    /// the two-receiver IK (nothing for a frame without the dorsum or distal receiver).
    fn frame(&mut self, frame: &Frame) -> (SegmentFrames, Vec<phalanx_core::capture::JointSample>) {
        let all = self
            .stations
            .iter()
            .all(|s| s.is_some_and(|s| frame.pose(s).is_some()));
        if all {
            let segments = segments_fk(self.model, frame);
            let joints = joint_samples(&[fk_frame(self.model, frame)]);
            return (segments, joints);
        }
        match self.tracker.feed(frame) {
            FrameOutcome::Tracked(t) => {
                let pose = |s: Option<Station>| s.and_then(|s| frame.pose(s)).copied();
                let (Some(dorsum), Some(distal)) = (pose(self.stations[0]), pose(self.stations[3]))
                else {
                    return (SegmentFrames::default(), Vec::new());
                };
                (
                    segments_ik(self.model, &dorsum, &distal, &t.solution),
                    t.joint_samples().to_vec(),
                )
            }
            _ => (SegmentFrames::default(), Vec::new()),
        }
    }
}

/// The live kinematics: a finger's model or a hand's.
enum Live<'a> {
    Finger(Box<Kinematics<'a>>),
    Hand(hand::HandKinematics),
}

/// Where `--joints` goes: a finger's joints.csv or a hand's (`DIGIT.JOINT`).
enum JointsOut {
    Finger(JointsWriter),
    Hand(hand::HandJointsWriter),
}

/// Stops on a line from standard input (Enter), not on its end: a stream started with
/// its input closed runs on.
fn stop_on_enter() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let _ = std::thread::Builder::new()
        .name("stdin".into())
        .spawn(move || {
            let mut line = String::new();
            if matches!(std::io::stdin().read_line(&mut line), Ok(n) if n > 0) {
                flag.store(true, Ordering::Relaxed);
            }
        });
    stop
}

/// Runs `phalanx stream`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--seconds {s}: expected a positive number");
    }
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("{}: cannot read", args.model.display()))?;
    let (finger, hand_model) = if phalanx_core::hand::HandModel::is_hand_json(&text) {
        let m = phalanx_core::hand::HandModel::from_json(&text)
            .with_context(|| args.model.display().to_string())?;
        (None, Some(m))
    } else {
        (Some(crate::fk::read_model(&args.model)?), None)
    };
    let what = || args.model.display().to_string();
    let mut live = match (&finger, &hand_model) {
        (Some(model), _) => Live::Finger(Box::new(Kinematics::new(model).with_context(what)?)),
        (None, Some(model)) => {
            Live::Hand(hand::HandKinematics::new(model.clone()).with_context(what)?)
        }
        (None, None) => bail!("{}: no model", args.model.display()),
    };
    let server = Server::bind((args.bind.as_str(), args.igtl), ServerConfig::default())
        .with_context(|| format!("cannot listen on {}:{}", args.bind, args.igtl))?;
    let mut stdout = std::io::stdout();
    writeln!(stdout, "igtl: listening on {}", server.local_addr())?;
    stdout.flush()?;
    let mut device = Device::open(args, hand_model.as_ref())?;
    eprintln!("{}: {} stations streaming", device.name, device.stations);
    let mut recording = args
        .record
        .as_deref()
        .map(RecordingWriter::create)
        .transpose()?;
    let mut joints_out = match (&args.joints, &live) {
        (None, _) => None,
        (Some(path), Live::Finger(_)) => Some(JointsOut::Finger(JointsWriter::create(path)?)),
        (Some(path), Live::Hand(_)) => Some(JointsOut::Hand(hand::HandJointsWriter::create(path)?)),
    };
    let stop = stop_on_enter();
    let mut clock = DeviceClock::default();
    let started = Instant::now();
    let mut frames = 0u64;
    let mut last_frame: Option<u64> = None;
    let mut gaps = 0u64;
    let mut last_status = Instant::now();
    let mut ended = None;
    loop {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let (frame, born) = match device.next_frame(Duration::from_millis(100)) {
            Ok(Some(f)) => f,
            Ok(None) => continue,
            Err(DeviceEnd::Disconnected(reason)) => {
                ended = Some(reason);
                break;
            }
        };
        if args.seconds.is_some_and(|s| frame.t_s >= s) {
            break;
        }
        if let Some(w) = recording.as_mut() {
            w.write_frame(&frame)?;
        }
        let first = clock.epoch_s().is_none();
        let messages = match &mut live {
            Live::Finger(kinematics) => {
                let (segments, joints) = kinematics.frame(&frame);
                if let Some(JointsOut::Finger(w)) = joints_out.as_mut()
                    && !joints.is_empty()
                {
                    w.write_frame(&joints)?;
                }
                frame_messages(&mut clock, born, &frame, &segments)
            }
            Live::Hand(kinematics) => {
                let (digits, joints) = kinematics.frame(&frame);
                if let Some(JointsOut::Hand(w)) = joints_out.as_mut()
                    && !joints.is_empty()
                {
                    w.write_frame(&joints)?;
                }
                hand_frame_messages(&mut clock, born, &frame, &digits)
            }
        };
        server.publish(messages);
        if first && let Some(epoch) = clock.epoch_s() {
            writeln!(
                stdout,
                "igtl: time stamps are {epoch:.6} s since 1970 plus the device's t_s"
            )?;
            stdout.flush()?;
        }
        frames += 1;
        if let Some(prev) = last_frame {
            gaps += frame.frame.saturating_sub(prev + 1);
        }
        last_frame = Some(frame.frame);
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            let s = server.stats();
            eprint!(
                "\r{:7.1} s  {frames} frames  {} clients  {} messages sent  {} dropped  ",
                frame.t_s, s.clients, s.messages_sent, s.dropped_slow
            );
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    device.driver.stop();
    let driver = device.driver.stats();
    let recorded = recording.map(RecordingWriter::finish).transpose()?;
    let joints_path = match joints_out {
        None => None,
        Some(JointsOut::Finger(w)) => Some(w.finish()?),
        Some(JointsOut::Hand(w)) => Some(w.finish()?),
    };
    let stats = server.shutdown();
    let latency = stats.latency.unwrap_or_default();
    eprintln!(
        "\nstream: {frames} frames in {wall_s:.1} s ({:.1} Hz), {} frame-counter gaps, driver dropped {}; \
         igtl: {} clients ({} dropped as slow, {} left), {} messages sent ({:.0}/s), \
         device frame to socket p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        frames as f64 / wall_s,
        gaps,
        driver.dropped_frames,
        stats.accepted,
        stats.dropped_slow,
        stats.left,
        stats.messages_sent,
        stats.messages_sent as f64 / wall_s,
        latency.p50_us,
        latency.p99_us,
        latency.max_us,
    );
    if let Some(path) = &args.stats_json {
        let json = serde_json::json!({
            "frames": frames,
            "wall_s": wall_s,
            "frame_counter_gaps": gaps,
            "driver_dropped_frames": driver.dropped_frames,
            "recording": recorded.as_ref().map(|p| p.display().to_string()),
            "joints": joints_path.as_ref().map(|p| p.display().to_string()),
            "igtl": {
                "clients_accepted": stats.accepted,
                "clients_dropped_slow": stats.dropped_slow,
                "clients_left": stats.left,
                "frames_published": stats.frames,
                "messages_sent": stats.messages_sent,
                "bytes_sent": stats.bytes_sent,
                "messages_per_s": stats.messages_sent as f64 / wall_s,
                "latency_us": {
                    "samples": latency.samples,
                    "p50": latency.p50_us,
                    "p99": latency.p99_us,
                    "max": latency.max_us,
                },
            },
        });
        phalanx_session::atomic::write_atomic(
            path,
            serde_json::to_string_pretty(&json)?.as_bytes(),
        )?;
    }
    if let Some(reason) = ended {
        bail!(
            "{}: disconnected ({reason}) after {frames} frames",
            device.name
        );
    }
    Ok(())
}
