//! The device thread: frames from the simulated subject (`phalanx_synth`)
//! or from a Liberty on a serial port (`phalanx_liberty::driver`), at the
//! device's rate, with live statistics.

use anyhow::Context;
use phalanx_core::capture::{DeviceSettings, JointPositions, Truth};
use phalanx_core::sample::{Frame, Hand, Segment, Station, StationMap};
use phalanx_liberty::bringup::Progress;
use phalanx_liberty::driver::{Driver, DriverConfig, Link};
use phalanx_liberty::settings::Settings;
use phalanx_synth::Activity;
use std::sync::mpsc::{Receiver, Sender, SyncSender};

mod liberty;
mod simulated;

use liberty::run_liberty;
pub use simulated::SIMULATED_HAND_STATIONS;
use simulated::{Simulated, run_simulated};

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
    /// The simulated subject becomes a whole hand (`phalanx_synth::hand::HandLive`,
    /// made once, on a 16-station unit) whose stations carry `map`: the dorsum,
    /// the nails, the stylus and the roaming pairs where the pass has them. Sent
    /// again with another map, the same hand's receivers move (ignored by a real
    /// tracker, whose receivers are where the user taped them).
    SimulateHand {
        /// Right or left.
        hand: Hand,
        /// Which station carries which receiver.
        map: Vec<(Station, phalanx_synth::hand::Carrier)>,
    },
    /// What the simulated hand should do (ignored by a real tracker and by a
    /// simulated single finger).
    HandActivity(phalanx_synth::hand::HandActivity),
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

/// Forwards commands to a device thread, ignoring one that has ended.
pub fn send(commands: &Sender<DeviceCommand>, command: DeviceCommand) {
    let _ = commands.send(command);
}
