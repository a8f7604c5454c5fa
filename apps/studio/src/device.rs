//! The device thread: frames from the simulated subject (`phalanx_synth`)
//! or from a Liberty on a serial port (`phalanx_liberty::driver`), at the
//! device's rate, with live statistics.

use anyhow::Context;
use phalanx_core::capture::{DeviceSettings, JointPositions, Truth};
use phalanx_core::sample::{Frame, Hand, Sample, Segment, Station, StationMap};
use phalanx_liberty::bringup::Progress;
use phalanx_liberty::driver::{Driver, DriverConfig, DriverEvent, Link};
use phalanx_liberty::settings::Settings;
use phalanx_synth::{Activity, LiveSubject, SimConfig, Subject};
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
    /// A Liberty on a port.
    Port {
        /// The port (`usb`, `usb:BUS:ADDR`, `/dev/ttyS0`, a pseudo-terminal), as
        /// `phalanx_liberty::port::open` takes it.
        path: String,
        /// The link kind: RS-232 carries the baud it is opened at (and checked against).
        link: Link,
        /// The baud the setup step shows; the link's is the one used.
        baud: u32,
        /// What the lab chose of the unit (rate, hemisphere, filters, buffering,
        /// the distortion item).
        settings: Settings,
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
    /// The unit's distortion level per station (output item 11), as last reported.
    pub distortion: Vec<(Station, u8)>,
}

impl DeviceStats {
    /// The worst distortion level reported, and its first station.
    pub fn worst_distortion(&self) -> Option<(Station, u8)> {
        self.distortion
            .iter()
            .copied()
            .fold(None, |w: Option<(Station, u8)>, (s, l)| match w {
                Some((_, wl)) if wl >= l => w,
                _ => Some((s, l)),
            })
    }
}

/// What the device thread sends.
#[derive(Debug, Clone)]
pub enum DeviceEvent {
    /// One frame, with the simulator's true joints when simulated.
    Frame(Frame, Option<JointPositions>),
    /// A device came up after a [`DeviceCommand::Switch`] or a
    /// [`DeviceCommand::Simulate`]: what the session records from now on.
    Opened(Box<DeviceInfo>),
    /// Updated statistics.
    Stats(DeviceStats),
    /// The device failed (a pulled cable, a port that would not open). The thread
    /// stays, waiting for a [`DeviceCommand::Switch`] or [`DeviceCommand::Stop`].
    Failed(String),
    /// A step of a Liberty's bring-up after a [`DeviceCommand::Switch`] (the
    /// self-test countdown, each setting confirmed).
    Progress(String),
}

/// Commands to the device thread.
#[derive(Debug, Clone, PartialEq)]
pub enum DeviceCommand {
    /// What the simulated subject should do (ignored by a real tracker).
    Activity(Activity),
    /// The simulated subject becomes a `hand` hand whose receivers stream as
    /// `stations` (ignored by a real tracker, whose receivers are where they are plugged).
    Simulate {
        /// Right or left.
        hand: Hand,
        /// Which station carries which role.
        stations: StationMap,
    },
    /// Close the device and open this one instead; if it cannot be opened, the
    /// previous device is opened again and the failure reported.
    Switch(DeviceChoice),
    /// Stop streaming and end the thread.
    Stop,
}

/// The device as the session sees it before it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceInfo {
    /// What it is.
    pub kind: DeviceKind,
    /// Its name for `session.json`.
    pub name: String,
    /// Its rate, Hz.
    pub rate_hz: f64,
    /// The station roles it streams by default.
    pub stations: StationMap,
    /// The simulator's truth, when simulated.
    pub truth: Option<Truth>,
    /// The simulated subject's hand (a real tracker does not know).
    pub hand: Option<Hand>,
    /// What the unit was found and left at (`session.json` `device_settings`).
    pub settings: Option<DeviceSettings>,
}

/// What a device is, for what only a simulated one can do (be told the
/// subject's hand and station roles).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceKind {
    /// The simulated Liberty, in process.
    Simulated,
    /// A Liberty on a port.
    Liberty,
}

/// An opened device, ready to stream.
// One lives at a time, on the device thread: its size does not matter.
#[allow(clippy::large_enum_variant)]
enum Opened {
    Simulated(Box<Simulated>),
    Liberty {
        driver: Driver,
        name: String,
        link: Link,
    },
}

/// The simulated subject and what it was made from, so that it can be remade
/// for another hand or other stations.
struct Simulated {
    hand: LiveSubject,
    subject: String,
    seed: u64,
    speed: f64,
}

/// The simulated subject's grasp starts on the metronome's first beat: the
/// studio's metronome starts with the grasp recording (see `Metronome`).
const SIMULATED_GRASP_LEAD_S: f64 = 0.0;

impl Simulated {
    fn new(subject: &str, seed: u64, speed: f64, hand: Hand, stations: StationMap) -> Self {
        let config = SimConfig {
            seed,
            hand,
            stations,
            ..SimConfig::default()
        };
        let live = LiveSubject::new(Subject::from_id(subject, seed), config)
            .with_grasp_lead(SIMULATED_GRASP_LEAD_S);
        Self {
            hand: live,
            subject: subject.to_owned(),
            seed,
            speed,
        }
    }

    fn info(&self) -> DeviceInfo {
        DeviceInfo {
            kind: DeviceKind::Simulated,
            name: "simulated".into(),
            rate_hz: self.hand.config().rate_hz,
            stations: self.hand.config().stations.clone(),
            truth: Some(self.hand.truth()),
            hand: Some(self.hand.config().hand),
            settings: Some(DeviceSettings {
                link: "simulated".to_owned(),
                rate_hz: Some(self.hand.config().rate_hz),
                ..DeviceSettings::default()
            }),
        }
    }
}

fn open(
    choice: &DeviceChoice,
    progress: &mut dyn FnMut(&Progress),
) -> anyhow::Result<(DeviceInfo, Opened)> {
    match choice {
        DeviceChoice::Simulated {
            subject,
            seed,
            speed,
        } => {
            let sim = Simulated::new(subject, *seed, *speed, Hand::Right, StationMap::standard());
            Ok((sim.info(), Opened::Simulated(Box::new(sim))))
        }
        DeviceChoice::Port {
            path,
            link,
            settings,
            ..
        } => {
            let transport = phalanx_liberty::port::open(path, *link)
                .with_context(|| format!("{path}: cannot open the Liberty's port"))?;
            let config = DriverConfig {
                link: *link,
                settings: *settings,
                ..DriverConfig::default()
            };
            let driver = Driver::start_with_progress(transport, config, progress)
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
                kind: DeviceKind::Liberty,
                name: format!("{path} ({})", driver.info().who_am_i().model),
                rate_hz: f64::from(driver.info().settings.rate.hz()),
                stations,
                truth: None,
                hand: None,
                settings: Some(driver.info().device_settings()),
            };
            Ok((
                info,
                Opened::Liberty {
                    driver,
                    name: path.clone(),
                    link: *link,
                },
            ))
        }
    }
}

/// How a device's streaming ended.
enum Exit {
    /// Stop, or the session has gone.
    Stop,
    /// Open another device.
    Switch(DeviceChoice),
    /// The device failed; wait for the user.
    Failed,
}

/// Keeps the frame counter and clock of the session moving forward across a
/// change of device (each starts its own from zero): a later frame is never
/// numbered or timed before an earlier one.
#[derive(Debug, Default)]
struct Clock {
    /// Frames and seconds added to the current device's.
    shift_frames: u64,
    shift_s: f64,
    /// The next frame number and time the session expects, once a frame was sent.
    next: Option<(u64, f64)>,
    /// Whether the current device's shift is fixed (at its first frame).
    fixed: bool,
}

impl Clock {
    fn new_device(&mut self) {
        self.fixed = false;
    }

    fn stamp(&mut self, mut frame: Frame, rate_hz: f64) -> Frame {
        if !self.fixed {
            self.fixed = true;
            (self.shift_frames, self.shift_s) = match self.next {
                Some((n, t)) if frame.frame < n || frame.t_s < t => {
                    (n.saturating_sub(frame.frame), t - frame.t_s)
                }
                _ => (0, 0.0),
            };
        }
        frame.frame += self.shift_frames;
        frame.t_s += self.shift_s;
        for s in &mut frame.samples {
            s.frame = frame.frame;
            s.t_s = frame.t_s;
        }
        self.next = Some((frame.frame + 1, frame.t_s + 1.0 / rate_hz.max(1.0)));
        frame
    }
}

/// Starts the device thread (named `device`). Frames go to `events` through a
/// bounded channel: when paced in real time a full channel counts a dropped frame
/// (as a real tracker would lose it); unpaced, the simulator waits instead.
/// The first device is opened here, so that a port that will not open is an
/// error before any window appears (its bring-up steps go to stderr).
pub fn spawn(
    choice: &DeviceChoice,
    events: SyncSender<DeviceEvent>,
    commands: Receiver<DeviceCommand>,
) -> anyhow::Result<(DeviceInfo, std::thread::JoinHandle<()>)> {
    let (info, opened) = open(choice, &mut |p| eprintln!("bring-up: {p}"))?;
    let choice = choice.clone();
    let rate_hz = info.rate_hz;
    let handle = std::thread::Builder::new()
        .name("device".into())
        .spawn(move || run(choice, opened, rate_hz, &events, &commands))?;
    Ok((info, handle))
}

/// The device thread: streams the open device until told to switch or stop.
fn run(
    mut choice: DeviceChoice,
    mut opened: Opened,
    mut rate_hz: f64,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) {
    let mut clock = Clock::default();
    loop {
        clock.new_device();
        let exit = match opened {
            Opened::Simulated(sim) => run_simulated(*sim, &mut clock, events, commands),
            Opened::Liberty { driver, name, link } => {
                run_liberty(driver, &name, link, rate_hz, &mut clock, events, commands)
            }
        };
        let mut next = match exit {
            Exit::Stop => return,
            Exit::Switch(to) => to,
            Exit::Failed => match wait_for_switch(commands) {
                Some(to) => to,
                None => return,
            },
        };
        loop {
            let mut progress = |p: &Progress| {
                let _ = events.try_send(DeviceEvent::Progress(p.to_string()));
            };
            match open(&next, &mut progress) {
                Ok((info, device)) => {
                    rate_hz = info.rate_hz;
                    choice = next;
                    opened = device;
                    if events.send(DeviceEvent::Opened(Box::new(info))).is_err() {
                        return;
                    }
                    break;
                }
                Err(e) => {
                    if events.send(DeviceEvent::Failed(format!("{e:#}"))).is_err() {
                        return;
                    }
                    if next == choice {
                        // The device that was running will not open again either.
                        next = match wait_for_switch(commands) {
                            Some(to) => to,
                            None => return,
                        };
                    } else {
                        next = choice.clone();
                    }
                }
            }
        }
    }
}

/// After a failure: the next device the user chooses, `None` to end.
fn wait_for_switch(commands: &Receiver<DeviceCommand>) -> Option<DeviceChoice> {
    loop {
        match commands.recv() {
            Ok(DeviceCommand::Switch(to)) => return Some(to),
            Ok(DeviceCommand::Stop) | Err(_) => return None,
            Ok(_) => {}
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
    rate_hz: f64,
    clock: &mut Clock,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) -> Exit {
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
                // A real hand does what it likes, and its receivers are where they are.
                Ok(DeviceCommand::Activity(_) | DeviceCommand::Simulate { .. }) => {}
                Ok(DeviceCommand::Switch(to)) => {
                    driver.stop();
                    return Exit::Switch(to);
                }
                Ok(DeviceCommand::Stop) | Err(TryRecvError::Disconnected) => {
                    driver.stop();
                    return Exit::Stop;
                }
                Err(TryRecvError::Empty) => break,
            }
        }
        match driver.events().recv_timeout(Duration::from_millis(20)) {
            Ok(DriverEvent::Sample(s)) => {
                if current.as_ref().is_some_and(|f| f.frame != s.frame)
                    && let Some(done) = current.take()
                    && !push(
                        events,
                        clock.stamp(done, rate_hz),
                        &mut stats,
                        &mut consumer_dropped,
                    )
                {
                    driver.stop();
                    return Exit::Stop;
                }
                add(&mut current, &s);
            }
            Ok(DriverEvent::Distortion { station, level, .. }) => {
                if let Some(slot) = stats.distortion.iter_mut().find(|(s, _)| *s == station) {
                    slot.1 = level;
                } else {
                    stats.distortion.push((station, level));
                    stats.distortion.sort_unstable();
                }
            }
            Ok(DriverEvent::Silent { since_last_byte }) => {
                stats.link = format!("{link}, silent for {} ms", since_last_byte.as_millis());
            }
            Ok(DriverEvent::Resumed) => stats.link = format!("{link}, streaming"),
            Ok(DriverEvent::Disconnected { reason, .. }) => {
                // Everything received before the disconnect was delivered: the
                // last frame is complete as far as it will ever be.
                if let Some(done) = current.take() {
                    push(
                        events,
                        clock.stamp(done, rate_hz),
                        &mut stats,
                        &mut consumer_dropped,
                    );
                }
                return failed(
                    events,
                    &mut stats,
                    &driver,
                    consumer_dropped,
                    link,
                    format!("{name}: disconnected ({reason})"),
                );
            }
            Ok(_) | Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                // The reader thread ended without a word: treat as a disconnect.
                return failed(
                    events,
                    &mut stats,
                    &driver,
                    consumer_dropped,
                    link,
                    format!("{name}: the Liberty driver stopped"),
                );
            }
        }
        if last_stats.elapsed() >= STATS_EVERY {
            last_stats = Instant::now();
            update(&mut stats, &driver, consumer_dropped);
            if events.send(DeviceEvent::Stats(stats.clone())).is_err() {
                driver.stop();
                return Exit::Stop;
            }
        }
    }
}

/// Reports a Liberty that stopped streaming.
fn failed(
    events: &SyncSender<DeviceEvent>,
    stats: &mut DeviceStats,
    driver: &Driver,
    consumer_dropped: u64,
    link: Link,
    message: String,
) -> Exit {
    update(stats, driver, consumer_dropped);
    stats.rate_hz = 0.0;
    stats.link = format!("{link}, disconnected");
    let _ = events.send(DeviceEvent::Stats(stats.clone()));
    if events.send(DeviceEvent::Failed(message)).is_err() {
        return Exit::Stop;
    }
    Exit::Failed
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
    mut sim: Simulated,
    clock: &mut Clock,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) -> Exit {
    let speed = sim.speed;
    let paced = speed.is_finite() && speed > 0.0;
    let mut rate_hz = sim.hand.config().rate_hz;
    let mut stats = DeviceStats {
        name: "simulated".into(),
        link: "simulated, in process".into(),
        ..DeviceStats::default()
    };
    // Pacing restarts from `start` whenever the subject is remade.
    let mut start = Instant::now();
    let mut paced_frames = 0u64;
    let mut window_start = start;
    let mut window_frames = 0u64;
    loop {
        loop {
            match commands.try_recv() {
                Ok(DeviceCommand::Activity(a)) => sim.hand.set_activity(a),
                Ok(DeviceCommand::Simulate { hand, stations }) => {
                    sim = Simulated::new(&sim.subject, sim.seed, speed, hand, stations);
                    rate_hz = sim.hand.config().rate_hz;
                    clock.new_device();
                    start = Instant::now();
                    paced_frames = 0;
                    if events
                        .send(DeviceEvent::Opened(Box::new(sim.info())))
                        .is_err()
                    {
                        return Exit::Stop;
                    }
                }
                Ok(DeviceCommand::Switch(to)) => return Exit::Switch(to),
                Ok(DeviceCommand::Stop) | Err(TryRecvError::Disconnected) => return Exit::Stop,
                Err(TryRecvError::Empty) => break,
            }
        }
        let frame = clock.stamp(sim.hand.next_frame(), rate_hz);
        let truth = sim.hand.true_joints();
        stats.frames += 1;
        paced_frames += 1;
        window_frames += 1;
        let event = DeviceEvent::Frame(frame, Some(truth));
        if paced {
            match events.try_send(event) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => stats.dropped += 1,
                Err(TrySendError::Disconnected(_)) => return Exit::Stop,
            }
        } else if events.send(event).is_err() {
            return Exit::Stop;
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
                return Exit::Stop;
            }
        }
        if paced {
            // Deadline pacing from the start, so sleep jitter does not accumulate.
            let period = Duration::from_secs_f64(1.0 / (rate_hz * speed));
            let due = start + period.mul_f64(paced_frames as f64);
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
