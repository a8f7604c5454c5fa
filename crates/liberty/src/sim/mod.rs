//! [`SimulatedLiberty`]: a LIBERTY 240/16 as its manual (Rev. H) describes it,
//! over any [`Transport`] (one end of a pseudo-terminal, an in-memory pipe),
//! streaming frames pulled from a [`FrameSource`].
//!
//! What it does, with the manual's pages:
//!
//! - **Power-on** (p. 86): silent for the self-test ([`SimConfig::boot`]; input
//!   is lost meanwhile), then `LIBERTY Ready!` when [`SimConfig::ready_message`]
//!   (RS-232 sends it, USB does not), then the start-up configuration: the
//!   factory one (ASCII, inches, 240 Hz, `O*,2,4,1`, hemisphere +X, filters
//!   0.2/0.2/0.8/0.95, echo off, USB buffering on) or a saved one (`^W`).
//! - **Commands** (pp. 23-78): every command of the summary on p. 21 with its
//!   query form and both reply formats; setters answer nothing (p. 23) unless echo
//!   is on (`^E1`, p. 50); omitted parameters keep their values (p. 18); `*` is
//!   every station; commands and letters are not case sensitive; `P` needs no CR.
//! - **Errors** (pp. 20, 22): binary, a header with the code and the manual's text
//!   as body; ASCII, the text alone.
//! - **Saved configurations**: `^X` names the current one, `^K` saves it into
//!   slot 1-3, `^W` chooses the start-up slot, `^Y` re-initialises into it (a
//!   self-test again), `^Z` reads one.
//! - **Pacing**: commands may come a byte at a time with any gap or many in one
//!   write; a line is complete at its CR.
//! - **A busy unit** ([`SimConfig::busy`], off by default): for a while after
//!   each command it executes, a command that arrives is ignored. The manual
//!   gives no time for a command to take effect; this is how a host that does
//!   not confirm what it sent is tested.
//!
//! Where the manual is silent the choices are listed in the crate README.
//!
//! The code is split by concern: `commands` (what the host sends), `parameters`
//! (the parameter-record commands), `replies` (what the unit sends back), `state`
//! (settings and saved configurations) and `stream` (the clock, output and faults).

mod commands;
mod parameters;
mod replies;
mod state;
mod stream;
#[cfg(test)]
mod tests;

use crate::protocol::{Format, Rate, Units};
use crate::source::SharedSource;
use crate::transport::{Transport, TransportError};
use phalanx_core::math::Vector3;
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, MAX_STATION, Station};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use state::{Config, bitmap};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use stream::Clock;

const STATIONS: usize = MAX_STATION as usize;
/// Longest command line accepted before error 16 (excessive command characters).
pub const MAX_COMMAND_LEN: usize = 128;
/// The text a unit on RS-232 sends when its self-test is over (p. 86).
pub const READY_MESSAGE: &str = "LIBERTY Ready!\r\n";
/// The factory filter: F, FLow, FHigh, FACTOR (pp. 45, 47).
pub const FACTORY_FILTER: [f64; 4] = [0.2, 0.2, 0.8, 0.95];
/// An undefined configuration's ID (p. 57): 15 asterisks.
pub const UNDEFINED_ID: &str = "***************";

/// How output is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pacing {
    /// One frame per sampling period of the wall clock (240 or 120 Hz): the frame
    /// counter runs whether or not the unit streams, as on hardware.
    #[default]
    RealTime,
    /// As fast as the link takes the bytes; the frame counter advances one per frame.
    AsFastAsLinkAllows,
}

/// A fault to inject, on request.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Fault {
    /// Send this many random bytes now, between two records.
    Garbage(usize),
    /// Leave a station out of the next `frames` frames (a receiver dropping out).
    DropStation {
        /// The station.
        station: Station,
        /// How many frames.
        frames: u64,
    },
    /// Report a station's position mirrored (`−p`) for the next `frames` frames, as a
    /// receiver that crossed the hemisphere boundary.
    HemisphereFlip {
        /// The station.
        station: Station,
        /// How many frames.
        frames: u64,
    },
    /// A station reports this distortion level (output item 11) for `frames` frames.
    Distortion {
        /// The station.
        station: Station,
        /// 0, 1 or 2.
        level: u8,
        /// How many frames.
        frames: u64,
    },
    /// Neither read nor write for a while (then resume as if nothing happened).
    Silent(Duration),
    /// From now on damage outgoing bytes: each byte independently, with this
    /// probability, gets a random byte inserted before it, is flipped, or is dropped.
    Corrupt(f64),
    /// Close the link (a pulled cable): the simulator's thread ends.
    Disconnect,
}

/// The state another program left the unit in, applied once its self-test is over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LeftState {
    /// The output format (the start-up configuration's when `None`).
    pub format: Option<Format>,
    /// Streaming continuously.
    pub streaming: bool,
    /// Echo mode on.
    pub echo: bool,
}

/// A saved configuration (slot 1) that the unit starts up in (`^K1`, `^W1`).
#[derive(Debug, Clone, PartialEq)]
pub struct SavedStart {
    /// Its units.
    pub units: Units,
    /// Its rate.
    pub rate: Rate,
    /// Its output format.
    pub format: Format,
    /// Its ID (`^X`).
    pub id: String,
}

impl SavedStart {
    /// A saved start-up configuration in these units at this rate, ASCII output.
    pub fn new(units: Units, rate: Rate) -> Self {
        Self {
            units,
            rate,
            format: Format::Ascii,
            id: "lab saved".to_owned(),
        }
    }
}

/// The simulated unit's configuration.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Stations with a receiver plugged in.
    pub detected: Vec<Station>,
    /// Output pacing.
    pub pacing: Pacing,
    /// The self-test after power-on, silent (5-10 s on hardware, p. 86).
    pub boot: Duration,
    /// The self-test after `^Y` (p. 74).
    pub reinit_silence: Duration,
    /// Whether the end of a self-test is announced with `LIBERTY Ready!` (RS-232, p. 86).
    pub ready_message: bool,
    /// What another program left the unit at.
    pub left: LeftState,
    /// A saved configuration the unit starts up in.
    pub saved: Option<SavedStart>,
    /// The distortion level every station reports (output item 11).
    pub distortion: u8,
    /// Commands this unit does not know (answered `Invalid Command`), by their
    /// reply byte (`b'@'` for `@B`, control codes for `^E` and the like): a unit
    /// of older firmware, to test what a driver says when a setting is refused.
    pub refuse: Vec<u8>,
    /// The serial number of the receivers in `^V{station}`.
    pub serial: String,
    /// Seed of the fault generator.
    pub seed: u64,
    /// A unit still busy with a command: for this long after it executes one, a
    /// command that arrives (its CR, or `P`) is ignored, as if never sent. The
    /// manual gives no time for a command to take effect; zero (the default) is a
    /// unit always ready.
    pub busy: Duration,
}

impl SimConfig {
    /// Receivers on these stations, real-time pacing, booted, factory configuration.
    pub fn new(detected: impl IntoIterator<Item = Station>) -> Self {
        Self {
            detected: detected.into_iter().collect(),
            pacing: Pacing::RealTime,
            boot: Duration::ZERO,
            reinit_silence: Duration::from_secs(8),
            ready_message: false,
            left: LeftState::default(),
            saved: None,
            distortion: 0,
            refuse: Vec::new(),
            serial: "SIM-0001".to_owned(),
            seed: 1,
            busy: Duration::ZERO,
        }
    }

    /// The same, with another pacing.
    #[must_use]
    pub fn with_pacing(mut self, pacing: Pacing) -> Self {
        self.pacing = pacing;
        self
    }

    /// The same, silent for this self-test at power-on, then `LIBERTY Ready!`.
    #[must_use]
    pub fn with_boot(mut self, boot: Duration) -> Self {
        self.boot = boot;
        self.ready_message = true;
        self
    }

    /// The same, left by another program in this state.
    #[must_use]
    pub fn left(mut self, left: LeftState) -> Self {
        self.left = left;
        self
    }

    /// The same, busy for this long after each command it executes: a command
    /// arriving meanwhile is ignored ([`SimConfig::busy`]).
    #[must_use]
    pub fn with_busy(mut self, busy: Duration) -> Self {
        self.busy = busy;
        self
    }

    /// The same, starting up in a saved configuration.
    #[must_use]
    pub fn with_saved(mut self, saved: SavedStart) -> Self {
        self.saved = Some(saved);
        self
    }
}

/// What a simulator did, when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimReport {
    /// Frames output (continuous and single).
    pub frames: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Commands executed (including refused ones).
    pub commands: u64,
    /// Commands refused with an error response.
    pub errors: u64,
    /// Frames whose write the link did not take (it stayed full).
    pub frames_not_sent: u64,
    /// Bytes received while the unit was self-testing (lost, as on hardware).
    pub bytes_lost_in_self_test: u64,
    /// Commands ignored because they arrived while the unit was still busy with
    /// the one before ([`SimConfig::busy`]).
    pub ignored_busy: u64,
}

/// A simulated Liberty. Build it, then [`SimulatedLiberty::spawn`] it on a transport
/// (or use [`serve_on_pty`]).
///
/// To steer a live subject while it runs, keep it shared and hand the simulator a
/// closure that reads its next frame:
///
/// ```no_run
/// use phalanx_synth::{Activity, LiveSubject, SimConfig as Synth, Subject};
/// use phalanx_liberty::{sim, source};
/// use std::sync::{Arc, Mutex};
/// let live = Arc::new(Mutex::new(LiveSubject::new(Subject::from_id("A", 1), Synth::default())));
/// let frames = Arc::clone(&live);
/// let src = source::shared(source::FnSource::new(move |_| {
///     Some(frames.lock().unwrap().next_frame())
/// }));
/// let (handle, device) = sim::serve_on_pty(sim::SimConfig::new(1..=5), src).unwrap();
/// live.lock().unwrap().set_activity(Activity::Grasp);
/// ```
pub struct SimulatedLiberty {
    config: SimConfig,
    detected: u16,
    source: SharedSource,
    state: Config,
    slots: [Option<Config>; 4],
    startup: u8,
    continuous: bool,
    last_reported: [Option<Vector3>; STATIONS],
    last_true: [Option<Pose>; STATIONS],
    clock: Clock,
    line: Vec<u8>,
    last_frame: Option<Frame>,
    held: Option<Frame>,
    last_emitted: Option<u64>,
    ended: bool,
    drop_station: [u64; STATIONS],
    flip_station: [u64; STATIONS],
    distortion: [(u8, u64); STATIONS],
    silent_until: Option<Instant>,
    self_test_until: Option<Instant>,
    /// Commands arriving before this are ignored ([`SimConfig::busy`]).
    busy_until: Option<Instant>,
    corrupt: f64,
    pending_garbage: usize,
    rng: ChaCha8Rng,
    report: SimReport,
}

/// A running simulator: inject faults, reach its source, stop it.
pub struct SimHandle {
    stop: Arc<AtomicBool>,
    faults: mpsc::Sender<Fault>,
    source: SharedSource,
    thread: Option<JoinHandle<Result<SimReport, TransportError>>>,
}

impl std::fmt::Debug for SimHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimHandle").finish_non_exhaustive()
    }
}

impl SimHandle {
    /// Injects a fault (ignored once the simulator has ended).
    pub fn inject(&self, fault: Fault) {
        let _ = self.faults.send(fault);
    }

    /// The frame source the simulator pulls from (lock it to steer a live subject).
    pub fn source(&self) -> SharedSource {
        self.source.clone()
    }

    /// Whether the simulator's thread has ended (stopped, disconnected, or failed).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Stops the simulator and waits for it; its report, or the link error that ended it.
    pub fn stop(mut self) -> Result<SimReport, TransportError> {
        self.stop.store(true, Ordering::Relaxed);
        self.join()
    }

    /// Waits for the simulator to end on its own (a `Disconnect` fault, or a link error).
    pub fn join(&mut self) -> Result<SimReport, TransportError> {
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| Ok(SimReport::default())),
            None => Ok(SimReport::default()),
        }
    }
}

impl Drop for SimHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Why a simulator could not be started on a pseudo-terminal.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServeError {
    /// No pseudo-terminal.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// No thread.
    #[error("cannot start the simulator thread: {0}")]
    Spawn(#[from] std::io::Error),
}

/// Starts a simulated Liberty on a new pseudo-terminal. Returns its handle and the
/// device end: pass that to a driver, or its [`Transport::name`] (the device path)
/// to another program; keeping it open keeps the pseudo-terminal alive between clients.
pub fn serve_on_pty(
    config: SimConfig,
    source: SharedSource,
) -> Result<(SimHandle, crate::transport::SerialTransport), ServeError> {
    let (controller, device) = crate::transport::SerialTransport::pty_pair()?;
    let handle = SimulatedLiberty::new(config, source)
        .spawn(controller.with_write_stall(Duration::from_millis(50)))?;
    Ok((handle, device))
}

impl SimulatedLiberty {
    /// A unit powered on now: self-testing for [`SimConfig::boot`], then in its
    /// start-up configuration, its frames from `source`.
    pub fn new(config: SimConfig, source: SharedSource) -> Self {
        let detected = bitmap(&config.detected);
        let mut slots: [Option<Config>; 4] = [Some(Config::factory()), None, None, None];
        let mut startup = 0;
        if let Some(saved) = &config.saved {
            let mut c = Config::factory();
            c.units = saved.units;
            c.rate = saved.rate;
            c.format = saved.format;
            c.id.clone_from(&saved.id);
            slots[1] = Some(c);
            startup = 1;
        }
        let state = slots[usize::from(startup)]
            .clone()
            .unwrap_or_else(Config::factory);
        let now = Instant::now();
        let mut sim = Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            detected,
            source,
            clock: Clock::new(config.pacing, state.rate),
            state,
            slots,
            startup,
            continuous: false,
            last_reported: [None; STATIONS],
            last_true: [None; STATIONS],
            line: Vec::new(),
            last_frame: None,
            held: None,
            last_emitted: None,
            ended: false,
            drop_station: [0; STATIONS],
            flip_station: [0; STATIONS],
            distortion: [(0, 0); STATIONS],
            silent_until: None,
            self_test_until: (!config.boot.is_zero()).then(|| now + config.boot),
            busy_until: None,
            corrupt: 0.0,
            pending_garbage: 0,
            report: SimReport::default(),
            config,
        };
        if sim.self_test_until.is_none() {
            sim.apply_left_state();
        }
        sim
    }

    /// Runs the simulator on its own thread (named `liberty-sim`) until stopped,
    /// disconnected by a fault, or the link fails.
    pub fn spawn<T: Transport + 'static>(self, transport: T) -> std::io::Result<SimHandle> {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel();
        let source = self.source.clone();
        let thread_stop = stop.clone();
        let mut sim = self;
        let thread = std::thread::Builder::new()
            .name("liberty-sim".to_owned())
            .spawn(move || {
                let mut transport = transport;
                sim.serve(&mut transport, &thread_stop, &rx)
            })?;
        Ok(SimHandle {
            stop,
            faults: tx,
            source,
            thread: Some(thread),
        })
    }

    /// Serves commands and streams frames on a transport until `stop` is set or a
    /// `Disconnect` fault arrives (the transport is then dropped by the caller).
    pub fn serve(
        &mut self,
        transport: &mut dyn Transport,
        stop: &AtomicBool,
        faults: &mpsc::Receiver<Fault>,
    ) -> Result<SimReport, TransportError> {
        let mut buf = [0u8; 512];
        while !stop.load(Ordering::Relaxed) {
            while let Ok(fault) = faults.try_recv() {
                if self.apply_fault(fault) {
                    return Ok(self.report);
                }
            }
            let now = Instant::now();
            if let Some(until) = self.self_test_until {
                // Self-testing: what arrives is lost (p. 86: operation is not possible).
                let n = transport.read(
                    &mut buf,
                    (until - now.min(until)).min(Duration::from_millis(10)),
                )?;
                self.report.bytes_lost_in_self_test += n as u64;
                if Instant::now() >= until {
                    self.self_test_until = None;
                    self.line.clear();
                    self.clock = Clock::new(self.config.pacing, self.state.rate);
                    self.last_emitted = None;
                    self.apply_left_state();
                    if self.config.ready_message {
                        self.send(transport, READY_MESSAGE.as_bytes())?;
                    }
                }
                continue;
            }
            if let Some(until) = self.silent_until {
                if now < until {
                    std::thread::sleep((until - now).min(Duration::from_millis(10)));
                    continue;
                }
                self.silent_until = None;
                // Whatever was sent while silent was not heard.
                transport.clear_input()?;
                self.line.clear();
            }
            let timeout = if self.continuous {
                match self.config.pacing {
                    Pacing::RealTime => {
                        let due = self.clock.next_due(self.clock.count(now));
                        due.saturating_duration_since(now)
                            .min(Duration::from_millis(10))
                    }
                    Pacing::AsFastAsLinkAllows => Duration::ZERO,
                }
            } else {
                Duration::from_millis(10)
            };
            let n = transport.read(&mut buf, timeout)?;
            for &b in &buf[..n] {
                self.feed(b, transport)?;
                if self.self_test_until.is_some() {
                    break;
                }
            }
            if self.continuous && self.silent_until.is_none() && self.self_test_until.is_none() {
                self.stream(transport)?;
            }
        }
        Ok(self.report)
    }
}
