//! The device thread: frames from the simulated subject (`phalanx_core::synth`)
//! or from a Liberty on a serial port (`phalanx_liberty::driver`), at the
//! device's rate, with live statistics.

use anyhow::Context;
use phalanx_core::capture::{JointPositions, Truth};
use phalanx_core::sample::{Frame, Sample, Segment, StationMap};
use phalanx_core::synth::{Activity, LiveSubject, SimConfig, Subject};
use phalanx_liberty::driver::{Driver, DriverConfig, DriverEvent, Link};
use phalanx_liberty::transport::SerialTransport;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, SyncSender, TryRecvError, TrySendError};
use std::time::{Duration, Instant};

/// Where frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum DeviceChoice {
    /// The simulated subject; `speed` is the multiple of real time (∞: as fast as consumed).
    Simulated {
        /// The subject: `A`-`E` are the presets, any other name a random subject from `seed`.
        subject: String,
        /// Noise seed.
        seed: u64,
        /// Multiple of real time.
        speed: f64,
    },
    /// A Liberty on a serial port.
    Port {
        /// The serial device (`/dev/ttyUSB0`, a pseudo-terminal).
        path: String,
        /// The link kind, for the bandwidth check (RS-232 carries its baud).
        link: Link,
        /// The baud rate the port is opened at (ignored by USB and pseudo-terminals).
        baud: u32,
    },
}

/// The device's live figures, for the status bar.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeviceStats {
    /// What the device is (`simulated`, a port path).
    pub name: String,
    /// Frames produced.
    pub frames: u64,
    /// Frames per second of device time achieved over the last second of wall time.
    pub rate_hz: f64,
    /// Frames the consumer could not take in time (dropped between device and session).
    pub dropped: u64,
    /// Resynchronisations of the record decoder.
    pub resyncs: u64,
    /// Link state in words.
    pub link: String,
}

/// What the device thread sends.
#[derive(Debug, Clone)]
pub enum DeviceEvent {
    /// One frame, with the simulator's true joints when simulated.
    Frame(Frame, Option<JointPositions>),
    /// Updated statistics.
    Stats(DeviceStats),
    /// The device failed; the thread ends.
    Failed(String),
}

/// Commands to the device thread.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DeviceCommand {
    /// What the simulated subject should do (ignored by a real tracker).
    Activity(Activity),
    /// Stop streaming and end the thread.
    Stop,
}

/// The device as the session sees it before it starts.
pub struct DeviceInfo {
    /// Its name for `session.json`.
    pub name: String,
    /// Its rate, Hz.
    pub rate_hz: f64,
    /// The station roles it streams by default.
    pub stations: StationMap,
    /// The simulator's truth, when simulated.
    pub truth: Option<Truth>,
}

/// Starts the device thread (named `device`). Frames go to `events` through a
/// bounded channel: when paced in real time a full channel counts a dropped frame
/// (as a real tracker would lose it); unpaced, the simulator waits instead.
pub fn spawn(
    choice: &DeviceChoice,
    events: SyncSender<DeviceEvent>,
    commands: Receiver<DeviceCommand>,
) -> anyhow::Result<(DeviceInfo, std::thread::JoinHandle<()>)> {
    match choice {
        DeviceChoice::Simulated {
            subject,
            seed,
            speed,
        } => {
            let config = SimConfig {
                seed: *seed,
                ..SimConfig::default()
            };
            let rate_hz = config.rate_hz;
            let stations = config.stations.clone();
            let hand = LiveSubject::new(Subject::from_id(subject, *seed), config);
            let info = DeviceInfo {
                name: "simulated".into(),
                rate_hz,
                stations,
                truth: Some(hand.truth()),
            };
            let speed = *speed;
            let handle = std::thread::Builder::new()
                .name("device".into())
                .spawn(move || run_simulated(hand, rate_hz, speed, &events, &commands))?;
            Ok((info, handle))
        }
        DeviceChoice::Port { path, link, baud } => {
            let transport = SerialTransport::open(path, *baud)
                .with_context(|| format!("{path}: cannot open the Liberty's port"))?;
            let config = DriverConfig {
                link: *link,
                ..DriverConfig::default()
            };
            let driver = Driver::start(Box::new(transport), config)
                .with_context(|| format!("{path}: the Liberty did not come up"))?;
            let streaming = driver.info().stations();
            // The standard role numbering, kept for the stations that stream:
            // a role whose receiver is not plugged in stays unmapped.
            let standard = StationMap::standard();
            let stations = StationMap::new(Segment::ALL.into_iter().filter_map(|seg| {
                standard
                    .station(seg)
                    .filter(|st| streaming.contains(st))
                    .map(|st| (seg, u32::from(st)))
            }))?;
            let info = DeviceInfo {
                name: format!("{path} ({})", driver.info().who_am_i.model),
                rate_hz: f64::from(driver.config().rate.hz()),
                stations,
                truth: None,
            };
            let name = path.clone();
            let link = *link;
            let handle = std::thread::Builder::new()
                .name("device".into())
                .spawn(move || run_liberty(driver, &name, link, &events, &commands))?;
            Ok((info, handle))
        }
    }
}

/// How often the status bar hears from a Liberty.
const STATS_EVERY: Duration = Duration::from_millis(500);

/// Streams a running Liberty: its samples grouped into frames (a frame is
/// complete when a sample of a later frame arrives, since the unit sends a
/// frame's stations back to back), sent without waiting: a full channel loses the
/// frame, as the unit does not wait either.
fn run_liberty(
    mut driver: Driver,
    name: &str,
    link: Link,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) {
    let mut stats = DeviceStats {
        name: name.to_owned(),
        link: format!("{link}, streaming"),
        ..DeviceStats::default()
    };
    let mut consumer_dropped = 0u64;
    let mut current: Option<Frame> = None;
    let mut last_stats = Instant::now();
    loop {
        loop {
            match commands.try_recv() {
                // A real hand does what it likes.
                Ok(DeviceCommand::Activity(_)) => {}
                Ok(DeviceCommand::Stop) | Err(TryRecvError::Disconnected) => {
                    driver.stop();
                    return;
                }
                Err(TryRecvError::Empty) => break,
            }
        }
        match driver.events().recv_timeout(Duration::from_millis(20)) {
            Ok(DriverEvent::Sample(s)) => {
                if current.as_ref().is_some_and(|f| f.frame != s.frame)
                    && let Some(done) = current.take()
                    && !push(events, done, &mut stats, &mut consumer_dropped)
                {
                    driver.stop();
                    return;
                }
                add(&mut current, &s);
            }
            Ok(DriverEvent::Silent { since_last_byte }) => {
                stats.link = format!("{link}, silent for {} ms", since_last_byte.as_millis());
            }
            Ok(DriverEvent::Resumed) => stats.link = format!("{link}, streaming"),
            Ok(DriverEvent::Disconnected { reason, .. }) => {
                // Everything received before the disconnect was delivered: the
                // last frame is complete as far as it will ever be.
                if let Some(done) = current.take() {
                    push(events, done, &mut stats, &mut consumer_dropped);
                }
                update(&mut stats, &driver, consumer_dropped);
                stats.rate_hz = 0.0;
                stats.link = format!("{link}, disconnected");
                let _ = events.send(DeviceEvent::Stats(stats.clone()));
                let _ = events.send(DeviceEvent::Failed(format!(
                    "{name}: disconnected ({reason})"
                )));
                return;
            }
            Ok(_) | Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                // The reader thread ended without a word: treat as a disconnect.
                update(&mut stats, &driver, consumer_dropped);
                stats.rate_hz = 0.0;
                stats.link = format!("{link}, disconnected");
                let _ = events.send(DeviceEvent::Stats(stats.clone()));
                let _ = events.send(DeviceEvent::Failed(format!(
                    "{name}: the Liberty driver stopped"
                )));
                return;
            }
        }
        if last_stats.elapsed() >= STATS_EVERY {
            last_stats = Instant::now();
            update(&mut stats, &driver, consumer_dropped);
            if events.send(DeviceEvent::Stats(stats.clone())).is_err() {
                driver.stop();
                return;
            }
        }
    }
}

/// Sends a frame without waiting; `false` when the session has gone.
fn push(
    events: &SyncSender<DeviceEvent>,
    frame: Frame,
    stats: &mut DeviceStats,
    consumer_dropped: &mut u64,
) -> bool {
    stats.frames += 1;
    match events.try_send(DeviceEvent::Frame(frame, None)) {
        Ok(()) => true,
        Err(TrySendError::Full(_)) => {
            *consumer_dropped += 1;
            true
        }
        Err(TrySendError::Disconnected(_)) => false,
    }
}

/// The driver's figures into the status bar's: frames the unit's counter says
/// are missing plus the frames the session could not take.
fn update(stats: &mut DeviceStats, driver: &Driver, consumer_dropped: u64) {
    let s = driver.stats();
    stats.rate_hz = s.rate_hz;
    stats.dropped = s.dropped_frames + consumer_dropped;
    stats.resyncs = s.resyncs;
}

fn add(current: &mut Option<Frame>, s: &Sample) {
    current
        .get_or_insert_with(|| Frame::new(s.frame, s.t_s))
        .insert(s.station, s.pose, s.flag);
}

fn run_simulated(
    mut hand: LiveSubject,
    rate_hz: f64,
    speed: f64,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) {
    let paced = speed.is_finite() && speed > 0.0;
    let period = if paced {
        Duration::from_secs_f64(1.0 / (rate_hz * speed))
    } else {
        Duration::ZERO
    };
    let mut stats = DeviceStats {
        name: "simulated".into(),
        link: "simulated, in process".into(),
        ..DeviceStats::default()
    };
    let start = Instant::now();
    let mut window_start = start;
    let mut window_frames = 0u64;
    loop {
        loop {
            match commands.try_recv() {
                Ok(DeviceCommand::Activity(a)) => hand.set_activity(a),
                Ok(DeviceCommand::Stop) | Err(TryRecvError::Disconnected) => return,
                Err(TryRecvError::Empty) => break,
            }
        }
        let frame = hand.next_frame();
        let truth = hand.true_joints();
        stats.frames += 1;
        window_frames += 1;
        let event = DeviceEvent::Frame(frame, Some(truth));
        if paced {
            match events.try_send(event) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => stats.dropped += 1,
                Err(TrySendError::Disconnected(_)) => return,
            }
        } else if events.send(event).is_err() {
            return;
        }
        let now = Instant::now();
        let elapsed = now.duration_since(window_start);
        if elapsed >= Duration::from_millis(500) {
            // Device frames per wall second, divided by the speed-up: the rate
            // the device would show in real time.
            let per_s = window_frames as f64 / elapsed.as_secs_f64();
            stats.rate_hz = if paced { per_s / speed } else { per_s };
            window_start = now;
            window_frames = 0;
            if events.send(DeviceEvent::Stats(stats.clone())).is_err() {
                return;
            }
        }
        if paced {
            // Deadline pacing from the start, so sleep jitter does not accumulate.
            let due = start + period.mul_f64(stats.frames as f64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
    }
}

/// Forwards commands to a device thread, ignoring one that has ended.
pub fn send(commands: &Sender<DeviceCommand>, command: DeviceCommand) {
    let _ = commands.send(command);
}
