//! The device thread: frames from the simulated subject (`phalanx_core::synth`;
//! later a Liberty on a serial port) at the device's rate, with live statistics.

use phalanx_core::capture::{JointPositions, Truth};
use phalanx_core::sample::{Frame, StationMap};
use phalanx_core::synth::{Activity, LiveSubject, SimConfig, Subject};
use std::sync::mpsc::{Receiver, Sender, SyncSender, TryRecvError, TrySendError};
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
    Port(String),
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
        DeviceChoice::Port(path) => anyhow::bail!(
            "{path}: the Liberty serial driver (phalanx-liberty) is not wired into the studio yet; run without --port for the simulated device"
        ),
    }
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
