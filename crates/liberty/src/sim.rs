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
//!
//! Where the manual is silent the choices are listed in the crate README.

use crate::ascii;
use crate::protocol::{
    self, BIT_ERRORS, CONFIG_ID, ECHO, ErrorCode, Format, Item, MAP_INFO, MAX_ITEMS,
    MAX_RECORD_LEN, OutputList, READ_CONFIG, REINITIALIZE, RESET_ALIGNMENT, RS232_CONFIG, Rate,
    SAVE_CONFIG, SET_STARTUP_CONFIG, STATION_ENABLE, UNBORESIGHT, USB_BUFFERING, Units, WHO_AM_I,
};
use crate::record::{self, DataRecord, Values, ascii_letter};
use crate::reply::StationMaps;
use crate::source::SharedSource;
use crate::transport::{Transport, TransportError};
use phalanx_core::math::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, MAX_STATION, Station};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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
}

/// One station's part of a configuration.
#[derive(Debug, Clone, PartialEq)]
struct StationCfg {
    list: OutputList,
    /// The hemisphere zenith; zero turns on hemisphere tracking.
    hemisphere: [f64; 3],
    boresight_ref: [f64; 3],
    boresight: Option<Rotation3>,
    /// `A`'s parameters as given (origin, +X point, +Y point; p. 24).
    alignment: [f64; 9],
    /// The alignment frame they make (rotation, origin in mm).
    alignment_frame: Option<(Rotation3, Vector3)>,
    stylus_mode: u8,
    tip_offset: [f64; 3],
}

const DEFAULT_ALIGNMENT: [f64; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

impl StationCfg {
    fn factory() -> Self {
        Self {
            list: OutputList::power_on(),
            hemisphere: [1.0, 0.0, 0.0],
            boresight_ref: [0.0; 3],
            boresight: None,
            alignment: DEFAULT_ALIGNMENT,
            alignment_frame: None,
            stylus_mode: 0,
            tip_offset: [0.0; 3],
        }
    }
}

/// What `^K` saves and `^W`/`^Y` restore (the fields of table 2-58).
#[derive(Debug, Clone, PartialEq)]
struct Config {
    id: String,
    format: Format,
    units: Units,
    rate: Rate,
    sync: bool,
    compensation: u8,
    enabled: u16,
    echo: bool,
    buffering: bool,
    position_filter: [f64; 4],
    attitude_filter: [f64; 4],
    mounting: [f64; 3],
    baud_code: u8,
    parity: u8,
    stations: Vec<StationCfg>,
}

impl Config {
    fn factory() -> Self {
        Self {
            id: "Default".to_owned(),
            format: Format::Ascii,
            units: Units::Inches,
            rate: Rate::Hz240,
            sync: false,
            compensation: 0,
            enabled: 0xFFFF,
            echo: false,
            buffering: true,
            position_filter: FACTORY_FILTER,
            attitude_filter: FACTORY_FILTER,
            mounting: [0.0; 3],
            baud_code: 7,
            parity: 0,
            stations: vec![StationCfg::factory(); STATIONS],
        }
    }
}

#[derive(Debug, Clone)]
struct Clock {
    pacing: Pacing,
    epoch: Instant,
    /// Periods counted before the last rate change.
    base: u64,
    /// Milliseconds elapsed before the last rate change.
    base_ms: u64,
    rate_hz: u32,
    fast_count: u64,
    frame_zero: u64,
    time_zero_ms: u64,
}

impl Clock {
    fn new(pacing: Pacing, rate: Rate) -> Self {
        Self {
            pacing,
            epoch: Instant::now(),
            base: 0,
            base_ms: 0,
            rate_hz: rate.hz(),
            fast_count: 0,
            frame_zero: 0,
            time_zero_ms: 0,
        }
    }

    /// Sampling periods since power-on.
    fn count(&self, now: Instant) -> u64 {
        match self.pacing {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            Pacing::RealTime => {
                self.base
                    + (now.saturating_duration_since(self.epoch).as_secs_f64()
                        * f64::from(self.rate_hz)) as u64
            }
            Pacing::AsFastAsLinkAllows => self.fast_count,
        }
    }

    fn next_due(&self, count: u64) -> Instant {
        let periods = (count + 1).saturating_sub(self.base);
        self.epoch + Duration::from_secs_f64(periods as f64 / f64::from(self.rate_hz))
    }

    fn ms_at(&self, count: u64) -> u64 {
        self.base_ms + count.saturating_sub(self.base) * 1000 / u64::from(self.rate_hz)
    }

    fn set_rate(&mut self, rate: Rate) {
        let now = Instant::now();
        let count = self.count(now);
        self.base_ms = self.ms_at(count);
        self.base = count;
        self.epoch = now;
        self.rate_hz = rate.hz();
    }

    fn reset(&mut self, frames: bool, time: bool) {
        let count = self.count(Instant::now());
        if frames {
            self.frame_zero = count;
        }
        if time {
            self.time_zero_ms = self.ms_at(count);
        }
    }

    #[allow(clippy::cast_possible_truncation)]
    fn frame_count(&self, count: u64) -> u32 {
        count.wrapping_sub(self.frame_zero) as u32
    }

    #[allow(clippy::cast_possible_truncation)]
    fn timestamp_ms(&self, count: u64) -> u32 {
        self.ms_at(count).wrapping_sub(self.time_zero_ms) as u32
    }
}

/// A simulated Liberty. Build it, then [`SimulatedLiberty::spawn`] it on a transport
/// (or use [`serve_on_pty`]).
///
/// To steer a live subject while it runs, keep the concrete source and hand the
/// simulator a clone:
///
/// ```no_run
/// use phalanx_synth::{Activity, LiveSubject, SimConfig as Synth, Subject};
/// use phalanx_liberty::{sim, source};
/// let live = source::shared(LiveSubject::new(Subject::from_id("A", 1), Synth::default()));
/// let (handle, device) = sim::serve_on_pty(sim::SimConfig::new(1..=5), live.clone()).unwrap();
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

fn bitmap(stations: &[Station]) -> u16 {
    stations
        .iter()
        .filter(|s| protocol::station_in_range(u32::from(**s)))
        .fold(0, |m, s| m | 1 << (s - 1))
}

#[allow(clippy::cast_possible_truncation)]
fn f32s(values: &[f64]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| (*v as f32).to_le_bytes())
        .collect()
}

fn i32s(values: &[i32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

#[allow(clippy::cast_possible_truncation)]
fn fixed(out: &mut String, values: &[f64], width: usize, decimals: usize, blank: bool) {
    for v in values {
        ascii::fixed(out, *v as f32, width, decimals);
        if blank {
            out.push(' ');
        }
    }
}

/// A refusal: the code and the station to name in the error header (0: none).
type Refusal = (ErrorCode, Station);

/// A parsed command line.
struct Line {
    /// The reply byte: upper-case letter, control code or `'@'`.
    code: u8,
    /// The parameters after the command letter(s), as text.
    rest: String,
    /// The line as received (for the echo).
    raw: Vec<u8>,
}

fn parse_line(bytes: &[u8]) -> Result<Line, u8> {
    let first = bytes[0];
    let (code, rest) = match first {
        0x01..=0x1A => (first, &bytes[1..]),
        b'@' => match bytes.get(1) {
            Some(b'B' | b'b') => (USB_BUFFERING, &bytes[2..]),
            _ => return Err(first),
        },
        b if b.is_ascii_alphabetic() => (b.to_ascii_uppercase(), &bytes[1..]),
        other => return Err(other),
    };
    Ok(Line {
        code,
        rest: String::from_utf8_lossy(rest).into_owned(),
        raw: bytes.to_vec(),
    })
}

/// The comma-separated fields after the command, trimmed; none for an empty rest.
fn fields(rest: &str) -> Vec<&str> {
    if rest.trim().is_empty() {
        return Vec::new();
    }
    rest.split(',').map(str::trim).collect()
}

/// A number field (p. 18: `3`, `3.`, `3.0`, `3.0E+00`); `None` when omitted.
fn number(field: &str) -> Result<Option<f64>, ErrorCode> {
    if field.is_empty() {
        return Ok(None);
    }
    let v: f64 = field.parse().map_err(|_| ErrorCode::InvalidParameter)?;
    if v.is_finite() {
        Ok(Some(v))
    } else {
        Err(ErrorCode::InvalidParameter)
    }
}

/// Fields as numbers, each omitted one keeping `current` (p. 18: default parameters).
fn numbers<const N: usize>(fields: &[&str], current: [f64; N]) -> Result<[f64; N], ErrorCode> {
    if fields.len() > N {
        return Err(ErrorCode::TooManyParameters);
    }
    let mut out = current;
    for (o, f) in out.iter_mut().zip(fields) {
        if let Some(v) = number(f)? {
            *o = v;
        }
    }
    Ok(out)
}

/// One whole-number parameter among `allowed`.
fn choice(fields: &[&str], allowed: std::ops::RangeInclusive<i64>) -> Result<i64, ErrorCode> {
    match fields {
        [] => Err(ErrorCode::TooFewParameters),
        [f] => {
            let v = number(f)?.ok_or(ErrorCode::TooFewParameters)?;
            #[allow(clippy::cast_possible_truncation)]
            let n = v as i64;
            if v.fract() != 0.0 {
                Err(ErrorCode::InvalidParameter)
            } else if n < *allowed.start() {
                Err(ErrorCode::ParameterBelowLimit)
            } else if n > *allowed.end() {
                Err(ErrorCode::ParameterAboveLimit)
            } else {
                Ok(n)
            }
        }
        _ => Err(ErrorCode::TooManyParameters),
    }
}

/// The stations a station field names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stations {
    All,
    One(Station),
}

impl Stations {
    fn indices(self) -> Vec<usize> {
        match self {
            Stations::All => (0..STATIONS).collect(),
            Stations::One(s) => vec![usize::from(s - 1)],
        }
    }

    fn header(self) -> Station {
        match self {
            Stations::All => 0,
            Stations::One(s) => s,
        }
    }
}

fn station_field(field: &str) -> Result<Stations, ErrorCode> {
    match field {
        "*" => Ok(Stations::All),
        s => {
            let n: u32 = s.parse().map_err(|_| ErrorCode::InvalidStation)?;
            if protocol::station_in_range(n) {
                Ok(Stations::One(
                    u8::try_from(n).map_err(|_| ErrorCode::InvalidStation)?,
                ))
            } else {
                Err(ErrorCode::InvalidStation)
            }
        }
    }
}

/// A reply the unit sends, or a setter it executed (echoed in echo mode).
enum Outcome {
    Reply(Vec<u8>),
    Set,
    Quiet,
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

    fn apply_left_state(&mut self) {
        let left = self.config.left;
        if let Some(f) = left.format {
            self.state.format = f;
        }
        self.state.echo |= left.echo;
        self.continuous = left.streaming;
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

    fn stream(&mut self, transport: &mut dyn Transport) -> Result<(), TransportError> {
        match self.config.pacing {
            Pacing::RealTime => {
                // Every period gets its frame; a simulator more than a second late (a
                // stalled host) skips ahead as a unit's buffer would.
                let count = self.clock.count(Instant::now());
                let mut next = self.last_emitted.map_or(count, |l| l + 1);
                if count.saturating_sub(next) > u64::from(self.clock.rate_hz) {
                    let skipped = count - next;
                    self.pull(skipped);
                    self.report.frames_not_sent += skipped;
                    next = count;
                }
                while next <= count && self.continuous {
                    self.emit(transport, b'C', next, 1)?;
                    next += 1;
                }
            }
            Pacing::AsFastAsLinkAllows => {
                for _ in 0..32 {
                    if !self.continuous {
                        break;
                    }
                    let count = self.clock.fast_count;
                    if self.emit(transport, b'C', count, 1)? {
                        self.clock.fast_count += 1;
                    }
                }
            }
        }
        Ok(())
    }

    #[allow(clippy::needless_pass_by_value)]
    fn apply_fault(&mut self, fault: Fault) -> bool {
        let idx = |s: Station| usize::from(s.clamp(1, MAX_STATION) - 1);
        match fault {
            Fault::Garbage(n) => self.pending_garbage += n,
            Fault::DropStation { station, frames } => self.drop_station[idx(station)] = frames,
            Fault::HemisphereFlip { station, frames } => self.flip_station[idx(station)] = frames,
            Fault::Distortion {
                station,
                level,
                frames,
            } => self.distortion[idx(station)] = (level.min(2), frames),
            Fault::Silent(d) => self.silent_until = Some(Instant::now() + d),
            Fault::Corrupt(p) => self.corrupt = p.clamp(0.0, 1.0),
            Fault::Disconnect => return true,
        }
        false
    }

    fn send(
        &mut self,
        transport: &mut dyn Transport,
        bytes: &[u8],
    ) -> Result<bool, TransportError> {
        let mut out;
        let bytes = if self.corrupt > 0.0 {
            out = Vec::with_capacity(bytes.len() + 8);
            for &b in bytes {
                if self.rng.random_bool(self.corrupt) {
                    match self.rng.random_range(0..3) {
                        0 => {
                            out.push(self.rng.random());
                            out.push(b);
                        }
                        1 => out.push(b ^ self.rng.random_range(1..=255u8)),
                        _ => {}
                    }
                } else {
                    out.push(b);
                }
            }
            &out[..]
        } else {
            bytes
        };
        match transport.write_all(bytes) {
            Ok(()) => {
                self.report.bytes += bytes.len() as u64;
                Ok(true)
            }
            // A full link drops output, as a unit streaming to nobody does.
            Err(TransportError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::TimedOut =>
            {
                Ok(false)
            }
            Err(e) => Err(e),
        }
    }

    /// Takes one received byte: `P` at the start of a line acts at once (p. 63),
    /// CR completes a line, LF and a lone CR are ignored.
    pub fn feed(&mut self, byte: u8, transport: &mut dyn Transport) -> Result<(), TransportError> {
        if self.line.is_empty() && (byte == b'P' || byte == b'p') {
            self.report.commands += 1;
            self.continuous = false;
            // The answer to `P` is a new sampling period, never the last one again.
            let count = self
                .clock
                .count(Instant::now())
                .max(self.last_emitted.map_or(0, |l| l + 1));
            if self.emit(transport, b'P', count, 1)?
                && self.config.pacing == Pacing::AsFastAsLinkAllows
            {
                self.clock.fast_count += 1;
            }
            return Ok(());
        }
        match byte {
            b'\r' => {
                if !self.line.is_empty() {
                    let line = std::mem::take(&mut self.line);
                    self.report.commands += 1;
                    let out = self.execute(&line);
                    if !out.is_empty() {
                        self.send(transport, &out)?;
                    }
                }
            }
            b'\n' if self.line.is_empty() => {}
            _ => {
                if self.line.len() >= MAX_COMMAND_LEN {
                    let cmd = self.line[0];
                    self.line.clear();
                    self.report.commands += 1;
                    let out = self.error(cmd, 0, ErrorCode::CommandTooLong);
                    self.send(transport, &out)?;
                } else {
                    self.line.push(byte);
                }
            }
        }
        Ok(())
    }

    /// A query reply in the current format: binary header and body, or the ASCII
    /// header (station, letter, blank error indicator, blank), body and CR LF.
    fn reply(&self, code: u8, station: Station, binary: &[u8], ascii_body: &str) -> Vec<u8> {
        match self.state.format {
            Format::Binary => record::encode_record(station, code, 0, binary),
            Format::Ascii => {
                let mut s = ascii::header(station, ascii_letter(code), 0);
                s.push_str(ascii_body);
                s.push_str("\r\n");
                s.into_bytes()
            }
        }
    }

    fn error(&mut self, code: u8, station: Station, error: ErrorCode) -> Vec<u8> {
        self.report.errors += 1;
        match self.state.format {
            Format::Binary => record::encode_error(station, code, error),
            Format::Ascii => format!("{}\r\n", error.text()).into_bytes(),
        }
    }

    fn execute(&mut self, bytes: &[u8]) -> Vec<u8> {
        let line = match parse_line(bytes) {
            Ok(l) => l,
            Err(code) => return self.error(code, 0, ErrorCode::InvalidCommand),
        };
        if self.config.refuse.contains(&line.code) {
            return self.error(line.code, 0, ErrorCode::InvalidCommand);
        }
        match self.execute_line(&line) {
            Ok(Outcome::Reply(b)) => b,
            Ok(Outcome::Set) if self.state.echo => {
                let raw = &line.raw;
                match self.state.format {
                    Format::Binary => record::encode_record(0, line.code, 0, raw),
                    Format::Ascii => {
                        let mut out = raw.clone();
                        out.extend_from_slice(b"\r\n");
                        out
                    }
                }
            }
            Ok(Outcome::Set | Outcome::Quiet) => Vec::new(),
            Err((code, station)) => self.error(line.code, station, code),
        }
    }

    #[allow(clippy::too_many_lines)]
    fn execute_line(&mut self, line: &Line) -> Result<Outcome, Refusal> {
        let f = fields(&line.rest);
        let plain = |e: ErrorCode| (e, 0);
        match line.code {
            b'C' => {
                if !f.is_empty() {
                    return Err(plain(ErrorCode::TooManyParameters));
                }
                self.continuous = !self.ended;
                // The stream starts at the current period, not at the last `P`.
                self.last_emitted = None;
                Ok(Outcome::Quiet)
            }
            b'F' => {
                if f.is_empty() {
                    let v = i32::from(self.state.format == Format::Binary);
                    return Ok(Outcome::Reply(self.reply(
                        b'F',
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                self.state.format = if choice(&f, 0..=1).map_err(plain)? == 1 {
                    Format::Binary
                } else {
                    Format::Ascii
                };
                Ok(Outcome::Set)
            }
            b'U' => {
                if f.is_empty() {
                    let v = i32::from(self.state.units.code());
                    return Ok(Outcome::Reply(self.reply(
                        b'U',
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                let v = choice(&f, 0..=1).map_err(plain)?;
                self.state.units = if v == 1 {
                    Units::Centimetres
                } else {
                    Units::Inches
                };
                Ok(Outcome::Set)
            }
            b'R' => {
                if f.is_empty() {
                    let v = i32::from(self.state.rate.code());
                    return Ok(Outcome::Reply(self.reply(
                        b'R',
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                let v = choice(&f, 3..=4).map_err(|e| {
                    plain(match e {
                        ErrorCode::ParameterBelowLimit | ErrorCode::ParameterAboveLimit => {
                            ErrorCode::InvalidParameter
                        }
                        other => other,
                    })
                })?;
                let rate = Rate::from_code(v).unwrap_or_default();
                self.state.rate = rate;
                self.clock.set_rate(rate);
                Ok(Outcome::Set)
            }
            b'O' => self.output_list(&f),
            b'H' => self.hemisphere(&f),
            b'X' | b'Y' => self.filter(line.code, &f),
            b'B' => self.boresight(&f),
            b'A' => self.alignment(&f),
            b'G' => {
                if f.is_empty() {
                    let g = self.state.mounting;
                    let mut a = String::new();
                    fixed(&mut a, &g, 8, 3, true);
                    return Ok(Outcome::Reply(self.reply(b'G', 0, &f32s(&g), &a)));
                }
                self.state.mounting = numbers(&f, self.state.mounting).map_err(plain)?;
                Ok(Outcome::Set)
            }
            b'L' => {
                let (st, rest) = Self::station_and_rest(&f)?;
                if rest.is_empty() {
                    let i = st.indices()[0];
                    let m = i32::from(self.state.stations[i].stylus_mode);
                    return Ok(Outcome::Reply(self.reply(
                        b'L',
                        st.header(),
                        &i32s(&[m]),
                        &m.to_string(),
                    )));
                }
                let m = choice(rest, 0..=1).map_err(|e| (e, st.header()))?;
                for i in st.indices() {
                    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                    let m = m as u8;
                    self.state.stations[i].stylus_mode = m;
                }
                Ok(Outcome::Set)
            }
            b'N' => {
                let (st, rest) = Self::station_and_rest(&f)?;
                let i = st.indices()[0];
                if rest.is_empty() {
                    let t = self.state.stations[i].tip_offset;
                    let mut a = String::new();
                    fixed(&mut a, &t, 6, 3, true);
                    return Ok(Outcome::Reply(self.reply(b'N', st.header(), &f32s(&t), &a)));
                }
                for i in st.indices() {
                    let t = numbers(rest, self.state.stations[i].tip_offset)
                        .map_err(|e| (e, st.header()))?;
                    self.state.stations[i].tip_offset = t;
                }
                Ok(Outcome::Set)
            }
            b'Z' => {
                if f.is_empty() {
                    let v = i32::from(self.state.sync);
                    return Ok(Outcome::Reply(self.reply(
                        b'Z',
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                self.state.sync = choice(&f, 0..=1).map_err(plain)? == 1;
                Ok(Outcome::Set)
            }
            b'D' => {
                if f.is_empty() {
                    let v = i32::from(self.state.compensation);
                    return Ok(Outcome::Reply(self.reply(
                        b'D',
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                // No compensation map is stored in the simulated unit.
                match choice(&f, 0..=3).map_err(plain)? {
                    0 => {
                        self.state.compensation = 0;
                        Ok(Outcome::Set)
                    }
                    _ => Err(plain(ErrorCode::Map)),
                }
            }
            b'Q' => {
                let which = if f.is_empty() {
                    0
                } else {
                    choice(&f, 0..=2).map_err(plain)?
                };
                self.clock.reset(which != 2, which != 1);
                if self.config.pacing == Pacing::AsFastAsLinkAllows && which != 2 {
                    self.last_emitted = None;
                }
                Ok(Outcome::Quiet)
            }
            USB_BUFFERING => {
                if f.is_empty() {
                    let v = i32::from(self.state.buffering);
                    return Ok(Outcome::Reply(self.reply(
                        USB_BUFFERING,
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                self.state.buffering = choice(&f, 0..=1).map_err(plain)? == 1;
                Ok(Outcome::Set)
            }
            ECHO => {
                if f.is_empty() {
                    let v = i32::from(self.state.echo);
                    return Ok(Outcome::Reply(self.reply(
                        ECHO,
                        0,
                        &i32s(&[v]),
                        &v.to_string(),
                    )));
                }
                self.state.echo = choice(&f, 0..=1).map_err(plain)? == 1;
                Ok(Outcome::Set)
            }
            RS232_CONFIG => self.rs232(&f),
            STATION_ENABLE => self.station_enable(&f),
            UNBORESIGHT | RESET_ALIGNMENT => {
                let (st, rest) = Self::station_and_rest(&f)?;
                if !rest.is_empty() {
                    return Err((ErrorCode::TooManyParameters, st.header()));
                }
                for i in st.indices() {
                    let s = &mut self.state.stations[i];
                    if line.code == UNBORESIGHT {
                        s.boresight = None;
                    } else {
                        s.alignment = DEFAULT_ALIGNMENT;
                        s.alignment_frame = None;
                    }
                }
                Ok(Outcome::Set)
            }
            WHO_AM_I => self.who_am_i(&f),
            BIT_ERRORS => match f.as_slice() {
                [] => {
                    let words = [0u32; 18];
                    let binary: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
                    Ok(Outcome::Reply(self.reply(
                        BIT_ERRORS,
                        0,
                        &binary,
                        &bit_text(&words),
                    )))
                }
                ["0"] => Ok(Outcome::Set),
                _ => Err(plain(ErrorCode::InvalidParameter)),
            },
            CONFIG_ID => self.config_id(&line.rest),
            SAVE_CONFIG => {
                let n = choice(&f, 1..=3).map_err(plain)?;
                let slot = usize::try_from(n).unwrap_or(1);
                self.slots[slot] = Some(self.state.clone());
                Ok(Outcome::Set)
            }
            SET_STARTUP_CONFIG => {
                let n = choice(&f, 0..=3).map_err(plain)?;
                let slot = usize::try_from(n).unwrap_or(0);
                if self.slots[slot].is_none() {
                    return Err(plain(ErrorCode::InvalidParameter));
                }
                self.startup = u8::try_from(slot).unwrap_or(0);
                Ok(Outcome::Set)
            }
            READ_CONFIG => {
                let slot = match f.as_slice() {
                    [] => None,
                    _ => Some(usize::try_from(choice(&f, 0..=3).map_err(plain)?).unwrap_or(0)),
                };
                let config = match slot {
                    None => self.state.clone(),
                    Some(s) => self.slots[s]
                        .clone()
                        .ok_or(plain(ErrorCode::InvalidParameter))?,
                };
                Ok(Outcome::Reply(self.config_reply(&config)))
            }
            MAP_INFO => match f.as_slice() {
                ["1"] => Ok(Outcome::Reply(self.reply(MAP_INFO, 0, &i32s(&[0]), "0"))),
                [] | ["0"] => {
                    let binary = vec![0u8; 48];
                    let text =
                        "\r\n  1.                \r\n  2.                \r\n  3.                ";
                    Ok(Outcome::Reply(self.reply(MAP_INFO, 0, &binary, text)))
                }
                _ => Err(plain(ErrorCode::InvalidParameter)),
            },
            REINITIALIZE => {
                if !f.is_empty() {
                    return Err(plain(ErrorCode::TooManyParameters));
                }
                self.reinitialise();
                Ok(Outcome::Quiet)
            }
            _ => Err(plain(ErrorCode::InvalidCommand)),
        }
    }

    /// `^Y` (p. 74): the start-up configuration, after a self-test.
    fn reinitialise(&mut self) {
        self.state = self.slots[usize::from(self.startup)]
            .clone()
            .unwrap_or_else(Config::factory);
        self.continuous = false;
        self.last_reported = [None; STATIONS];
        self.last_emitted = None;
        self.self_test_until = Some(Instant::now() + self.config.reinit_silence);
        self.config.left = LeftState::default();
    }

    /// The station field of a station command and the fields after it.
    fn station_and_rest<'a, 'b>(f: &'a [&'b str]) -> Result<(Stations, &'a [&'b str]), Refusal> {
        let Some((first, rest)) = f.split_first() else {
            return Err((ErrorCode::InvalidStation, 0));
        };
        let st = station_field(first).map_err(|e| (e, 0))?;
        Ok((st, rest))
    }

    fn output_list(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        // `O` alone, or `O,items`: every station (the station is optional, p. 39).
        let (st, rest) = match f.split_first() {
            None => (Stations::All, &f[..0]),
            Some((&"", rest)) => (Stations::All, rest),
            Some(_) => Self::station_and_rest(f)?,
        };
        if rest.is_empty() {
            let mut out = Vec::new();
            for i in st.indices() {
                let codes: Vec<i32> = self.state.stations[i]
                    .list
                    .items()
                    .iter()
                    .map(|it| i32::from(it.code()))
                    .chain([-1])
                    .collect();
                let text: Vec<String> = self.state.stations[i]
                    .list
                    .items()
                    .iter()
                    .map(|it| it.code().to_string())
                    .collect();
                #[allow(clippy::cast_possible_truncation)]
                let station = i as u8 + 1;
                out.extend(self.reply(b'O', station, &i32s(&codes), &text.join(" ")));
            }
            return Ok(Outcome::Reply(out));
        }
        let station = st.header();
        if rest.len() > MAX_ITEMS {
            return Err((ErrorCode::TooManyParameters, station));
        }
        let mut items = Vec::with_capacity(rest.len());
        for field in rest {
            let v = number(field)
                .map_err(|e| (e, station))?
                .ok_or((ErrorCode::InvalidParameter, station))?;
            #[allow(clippy::cast_possible_truncation)]
            let item = Item::from_code(v as i64)
                .filter(|_| v.fract() == 0.0)
                .ok_or((ErrorCode::InvalidParameter, station))?;
            items.push(item);
        }
        let list = OutputList::new(items);
        if list.record_len() > MAX_RECORD_LEN {
            return Err((ErrorCode::ParameterAboveLimit, station));
        }
        for i in st.indices() {
            self.state.stations[i].list = list.clone();
        }
        Ok(Outcome::Set)
    }

    fn hemisphere(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let (st, rest) = Self::station_and_rest(f)?;
        if rest.is_empty() {
            let mut out = Vec::new();
            for i in st.indices() {
                let h = self.state.stations[i].hemisphere;
                let mut a = String::new();
                fixed(&mut a, &h, 7, 3, false);
                #[allow(clippy::cast_possible_truncation)]
                let station = i as u8 + 1;
                out.extend(self.reply(b'H', station, &f32s(&h), &a));
            }
            return Ok(Outcome::Reply(out));
        }
        for i in st.indices() {
            let h =
                numbers(rest, self.state.stations[i].hemisphere).map_err(|e| (e, st.header()))?;
            let s = &mut self.state.stations[i];
            s.hemisphere = h;
            self.last_reported[i] = None;
        }
        Ok(Outcome::Set)
    }

    fn filter(&mut self, code: u8, f: &[&str]) -> Result<Outcome, Refusal> {
        let current = if code == b'X' {
            self.state.position_filter
        } else {
            self.state.attitude_filter
        };
        if f.is_empty() {
            let [s, low, high, factor] = current;
            // Table 2-27 lists the position filter's high value before its low
            // one; table 2-29 and the ASCII tables list low first.
            let binary = if code == b'X' {
                [s, high, low, factor]
            } else {
                current
            };
            let mut a = String::new();
            fixed(&mut a, &current, 6, 3, true);
            return Ok(Outcome::Reply(self.reply(code, 0, &f32s(&binary), &a)));
        }
        let v = numbers(f, current).map_err(|e| (e, 0))?;
        let [s, low, high, factor] = v;
        // FLow 1 disables the filter (p. 44), whatever the others say.
        let off = (low - 1.0).abs() < 1e-9;
        let limit = |ok_low: bool, ok_high: bool| {
            if !ok_low {
                Err((ErrorCode::ParameterBelowLimit, 0))
            } else if !ok_high {
                Err((ErrorCode::ParameterAboveLimit, 0))
            } else {
                Ok(())
            }
        };
        if !off {
            limit(s > 0.0, s < 1.0)?;
            limit(low > 0.0, low < high)?;
            limit(high > low, high < 1.0)?;
            limit(factor > 0.0, factor < 1.0)?;
        }
        if code == b'X' {
            self.state.position_filter = v;
        } else {
            self.state.attitude_filter = v;
        }
        Ok(Outcome::Set)
    }

    fn boresight(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let (st, rest) = Self::station_and_rest(f)?;
        if rest.is_empty() {
            let b = self.state.stations[st.indices()[0]].boresight_ref;
            let mut a = String::new();
            fixed(&mut a, &b, 7, 2, true);
            return Ok(Outcome::Reply(self.reply(b'B', st.header(), &f32s(&b), &a)));
        }
        if rest.len() > 4 {
            return Err((ErrorCode::TooManyParameters, st.header()));
        }
        for i in st.indices() {
            let angles = numbers(
                &rest[..rest.len().min(3)],
                self.state.stations[i].boresight_ref,
            )
            .map_err(|e| (e, st.header()))?;
            let s = &mut self.state.stations[i];
            s.boresight_ref = angles;
            let reference = Euler::from_deg(angles[0], angles[1], angles[2]).to_rotation();
            let current = self.last_true[i].map_or(Rotation3::identity(), |p| p.rotation);
            s.boresight = Some(reference * current.inverse());
        }
        Ok(Outcome::Set)
    }

    fn alignment(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let (st, rest) = Self::station_and_rest(f)?;
        if rest.is_empty() {
            let a = self.state.stations[st.indices()[0]].alignment;
            let mut text = String::new();
            for row in a.chunks(3) {
                fixed(&mut text, row, 7, 2, false);
                text.push_str("\r\n");
            }
            let text = text.trim_end_matches("\r\n").to_owned();
            return Ok(Outcome::Reply(self.reply(
                b'A',
                st.header(),
                &f32s(&a),
                &text,
            )));
        }
        for i in st.indices() {
            let p =
                numbers(rest, self.state.stations[i].alignment).map_err(|e| (e, st.header()))?;
            let mm = self.state.units.mm_per_unit();
            let o = Vector3::new(p[0], p[1], p[2]) * mm;
            let x = Vector3::new(p[3], p[4], p[5]) * mm - o;
            let y = Vector3::new(p[6], p[7], p[8]) * mm - o;
            let bad = (ErrorCode::InvalidParameter, st.header());
            let x = x.try_normalize(1e-9).ok_or(bad)?;
            let y = (y - x * x.dot(&y)).try_normalize(1e-9).ok_or(bad)?;
            let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]));
            let s = &mut self.state.stations[i];
            // Each alignment is relative to the frame before (p. 24).
            s.alignment_frame = Some(match s.alignment_frame {
                Some((r0, o0)) => (r0 * r, o0 + r0 * o),
                None => (r, o),
            });
            s.alignment = p;
        }
        Ok(Outcome::Set)
    }

    fn rs232(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        if f.is_empty() {
            let baud = match self.state.baud_code {
                5 => 38_400,
                6 => 57_600,
                _ => 115_200,
            };
            let binary = i32s(&[
                i32::from(self.state.baud_code),
                i32::from(self.state.parity),
            ]);
            let text = format!("{baud:>6} {}", self.state.parity);
            return Ok(Outcome::Reply(self.reply(RS232_CONFIG, 0, &binary, &text)));
        }
        // The example of p. 52 sends four parameters; only the first two are defined.
        let rate = number(f[0]).map_err(|e| (e, 0))?;
        if let Some(rate) = rate {
            #[allow(clippy::cast_possible_truncation)]
            let code = match rate as i64 {
                384 => 5,
                576 => 6,
                1152 => 7,
                _ => return Err((ErrorCode::InvalidParameter, 0)),
            };
            self.state.baud_code = code;
        }
        if let Some(p) = f.get(1)
            && let Some(p) = number(p).map_err(|e| (e, 0))?
        {
            self.state.parity = match p {
                v if v.fract() == 0.0 && (0.0..=2.0).contains(&v) => {
                    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                    let v = v as u8;
                    v
                }
                _ => return Err((ErrorCode::InvalidParameter, 0)),
            };
        }
        Ok(Outcome::Set)
    }

    fn station_maps(&self) -> StationMaps {
        StationMaps {
            detected: self.detected,
            active: self.detected & self.state.enabled,
        }
    }

    fn station_enable(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let maps = self.station_maps();
        let query = |sim: &Self, station: Station, sixteen: bool| {
            let text = if sixteen {
                (0..16)
                    .map(|i| {
                        if maps.active & (1 << i) != 0 {
                            '1'
                        } else {
                            '0'
                        }
                    })
                    .collect::<String>()
            } else {
                format!("{:04X}{:04X}", maps.detected, maps.active)
            };
            Outcome::Reply(sim.reply(STATION_ENABLE, station, &maps.to_payload(), &text))
        };
        match f {
            ["0"] => Ok(query(self, 0, false)),
            ["0", hex] => {
                let map =
                    u32::from_str_radix(hex, 16).map_err(|_| (ErrorCode::InvalidParameter, 0))?;
                #[allow(clippy::cast_possible_truncation)]
                let map = map as u16;
                self.state.enabled = map;
                Ok(Outcome::Set)
            }
            [st] => {
                let st = station_field(st).map_err(|e| (e, 0))?;
                Ok(query(self, st.header(), true))
            }
            [st, state] => {
                let st = station_field(st).map_err(|e| (e, 0))?;
                let on = choice(&[state], 0..=1).map_err(|e| (e, st.header()))? == 1;
                for i in st.indices() {
                    if on {
                        self.state.enabled |= 1 << i;
                    } else {
                        self.state.enabled &= !(1 << i);
                    }
                }
                Ok(Outcome::Set)
            }
            [] => Err((ErrorCode::TooFewParameters, 0)),
            _ => Err((ErrorCode::TooManyParameters, 0)),
        }
    }

    fn who_am_i(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        match f {
            [] => {
                let text = format!(
                    "Polhemus LIBERTY {MAX_STATION} Stations\r\n\r\n\
                     Boot Loader Version: 1.0 (phalanx simulated)\r\n\
                     System Controller Version: 3.0 (phalanx simulated)\r\n\
                     Source Controller Version: 1.0\r\n\
                     Sensor Processor Version: 1.0\r\n\
                     I/O Processor Version: 1.0\r\n\r\n\
                     Firmware Packet Load: phalanx-sim-revH"
                );
                let mut binary = vec![MAX_STATION, 0, 0];
                binary.extend_from_slice(text.as_bytes());
                binary.extend_from_slice(b"\r\n");
                let ascii = format!("\r\n{text}");
                Ok(Outcome::Reply(self.reply(WHO_AM_I, 0, &binary, &ascii)))
            }
            [st] => {
                let Stations::One(s) = station_field(st).map_err(|e| (e, 0))? else {
                    return Err((ErrorCode::InvalidStation, 0));
                };
                let serial = format!("{}-{s:02}", self.config.serial);
                let mut binary = i32s(&[1]);
                binary.extend_from_slice(serial.as_bytes());
                let text = format!("Station {s} ID: RX2\r\nStation {s} Serial Number: {serial}");
                Ok(Outcome::Reply(self.reply(WHO_AM_I, s, &binary, &text)))
            }
            _ => Err((ErrorCode::TooManyParameters, 0)),
        }
    }

    fn id16(id: &str) -> [u8; 16] {
        let mut out = [0u8; 16];
        for (o, b) in out.iter_mut().zip(id.bytes().take(15)) {
            *o = b;
        }
        out
    }

    fn config_id(&mut self, rest: &str) -> Result<Outcome, Refusal> {
        let id = rest.trim();
        if id.is_empty() {
            let slot_id =
                |s: &Option<Config>| s.as_ref().map_or(UNDEFINED_ID.to_owned(), |c| c.id.clone());
            let ids = [
                self.state.id.clone(),
                slot_id(&self.slots[0]),
                slot_id(&self.slots[1]),
                slot_id(&self.slots[2]),
                slot_id(&self.slots[3]),
                slot_id(&self.slots[usize::from(self.startup)]),
            ];
            let binary: Vec<u8> = ids.iter().flat_map(|i| Self::id16(i)).collect();
            let mut text = String::new();
            for i in [&ids[0], &ids[2], &ids[3], &ids[4]] {
                let _ = write!(text, "{:<16} ", i.chars().take(15).collect::<String>());
            }
            return Ok(Outcome::Reply(self.reply(
                CONFIG_ID,
                0,
                &binary,
                text.trim_end(),
            )));
        }
        if id.len() > 15 {
            return Err((ErrorCode::ParameterAboveLimit, 0));
        }
        id.clone_into(&mut self.state.id);
        Ok(Outcome::Set)
    }

    /// `^Z`: table 2-58 (binary) or 2-57 (ASCII).
    fn config_reply(&self, c: &Config) -> Vec<u8> {
        match self.state.format {
            Format::Binary => {
                let mut b = Vec::with_capacity(2376);
                b.extend_from_slice(&Self::id16(&c.id));
                let port = u32::from(c.baud_code) | u32::from(c.parity) << 3;
                b.extend_from_slice(&port.to_le_bytes());
                let mode = u32::from(self.continuous)
                    | u32::from(c.format == Format::Binary) << 1
                    | u32::from(c.units == Units::Centimetres) << 2
                    | u32::from(c.sync) << 3
                    | u32::from(c.compensation) << 8
                    | u32::from(c.enabled) << 10
                    | u32::from(c.echo) << 26
                    | u32::from(c.buffering) << 27;
                b.extend_from_slice(&mode.to_le_bytes());
                b.extend(f32s(&c.attitude_filter));
                b.extend(f32s(&c.position_filter));
                b.extend(f32s(&c.mounting));
                b.extend(i32s(&[i32::from(c.rate.code())]));
                for s in &c.stations {
                    b.extend(f32s(&s.alignment));
                    b.extend(f32s(&s.hemisphere));
                    b.extend(f32s(&s.boresight_ref));
                    b.extend(i32s(&[i32::from(s.stylus_mode)]));
                }
                for s in &c.stations {
                    let mut codes: Vec<i32> =
                        s.list.items().iter().map(|i| i32::from(i.code())).collect();
                    codes.resize(MAX_ITEMS, -1);
                    b.extend(i32s(&codes));
                }
                record::encode_record(0, READ_CONFIG, 0, &b)
            }
            Format::Ascii => {
                let yes = |v: bool| if v { "Yes" } else { "No" };
                let on = |v: bool| if v { "On" } else { "Off" };
                let baud = match c.baud_code {
                    5 => 384,
                    6 => 576,
                    _ => 1152,
                };
                let mut s = format!("00z {}\r\n\r\n", c.id);
                let _ = write!(
                    s,
                    "Binary: {}\r\nMetric: {}\r\nSync Mode: {}\r\nFrame Rate: {}\r\n\
                     Verbosity Level: 1\r\nEcho Mode: {}\r\n\r\n\
                     RS-232 Baud Rate: {baud}\r\nRS-232 Parity: {}\r\n\r\n",
                    yes(c.format == Format::Binary),
                    yes(c.units == Units::Centimetres),
                    u8::from(c.sync),
                    c.rate.code(),
                    on(c.echo),
                    c.parity
                );
                for (name, filt) in [
                    ("Position", c.position_filter),
                    ("Attitude", c.attitude_filter),
                ] {
                    for (label, v) in [
                        "Filter Sensitivity",
                        "Filter Low Value",
                        "Filter High Value",
                        "Transition Rate Maximum Value",
                    ]
                    .iter()
                    .zip(filt)
                    {
                        let mut n = String::new();
                        fixed(&mut n, &[v], 6, 3, false);
                        let _ = write!(s, "{name} {label}: {n}\r\n");
                    }
                    s.push_str("\r\n");
                }
                let mut g = String::new();
                fixed(&mut g, &c.mounting, 8, 3, true);
                let _ = write!(
                    s,
                    "Mounting Frame Angle: {g}\r\n\r\nCompensation: {}\r\n\r\nBuffering: {}\r\n",
                    c.compensation,
                    on(c.buffering)
                );
                for (i, st) in c.stations.iter().enumerate() {
                    let list: Vec<String> = st.list.codes().iter().map(u8::to_string).collect();
                    let mut h = String::new();
                    fixed(&mut h, &st.hemisphere, 6, 3, true);
                    let mut b = String::new();
                    fixed(&mut b, &st.boresight_ref, 6, 2, true);
                    let rows: Vec<String> = st
                        .alignment
                        .chunks(3)
                        .map(|r| {
                            let mut t = String::new();
                            fixed(&mut t, r, 7, 2, true);
                            t
                        })
                        .collect();
                    let _ = write!(
                        s,
                        "Station {}\r\nOutput List: {} \r\nHemisphere: {h}\r\n\
                         Boresight Reference Angles: {b}\r\nStylus Function: {}\r\n\
                         Alignment Coordinates:\r\nOrigin Coordinates: {}\r\n\
                         Pos X-Axis: {}\r\nPos Y-Axis: {}\r\n",
                        i + 1,
                        list.join(" "),
                        if st.stylus_mode == 0 {
                            "Marker"
                        } else {
                            "Point/Track Mode"
                        },
                        rows[0],
                        rows[1],
                        rows[2]
                    );
                }
                s.into_bytes()
            }
        }
    }

    /// Pulls the frame for this output: `periods` source frames (a live subject
    /// moves on in real time), the last one kept.
    fn pull(&mut self, periods: u64) -> Option<Frame> {
        if let Some(f) = self.held.take() {
            self.last_frame = Some(f);
            return self.last_frame.clone();
        }
        if !self.ended {
            let mut source = self.source.lock().unwrap_or_else(PoisonError::into_inner);
            for _ in 0..periods.clamp(1, 240) {
                if let Some(f) = source.next_frame() {
                    self.last_frame = Some(f);
                } else {
                    self.ended = true;
                    break;
                }
            }
        }
        self.last_frame.clone()
    }

    fn emit(
        &mut self,
        transport: &mut dyn Transport,
        command: u8,
        count: u64,
        periods: u64,
    ) -> Result<bool, TransportError> {
        let ended_before = self.ended;
        let frame = if command == b'P' {
            // A single record shows the current pose without moving the source on,
            // so that a driver's start-up `P` costs a replay no frame.
            if self.last_frame.is_none() && self.held.is_none() {
                self.held = self.pull(1);
                self.held.clone()
            } else {
                self.held.clone().or_else(|| self.last_frame.clone())
            }
        } else {
            self.pull(periods)
        };
        if self.ended && !ended_before && command == b'C' {
            // A recording played out: stop streaming, keep answering commands.
            self.continuous = false;
            return Ok(false);
        }
        self.last_emitted = Some(count);
        if self.pending_garbage > 0 {
            let garbage: Vec<u8> = (0..std::mem::take(&mut self.pending_garbage))
                .map(|_| self.rng.random())
                .collect();
            self.send(transport, &garbage)?;
        }
        let Some(frame) = frame else {
            return Ok(false);
        };
        let frame_count = self.clock.frame_count(count);
        let timestamp = self.clock.timestamp_ms(count);
        let active = self.detected & self.state.enabled;
        let mut out = Vec::new();
        for station in 1..=MAX_STATION {
            let i = usize::from(station - 1);
            if active & (1 << i) == 0 {
                continue;
            }
            let Some(sample) = frame.sample(station) else {
                continue;
            };
            self.last_true[i] = Some(sample.pose);
            if self.drop_station[i] > 0 {
                self.drop_station[i] -= 1;
                continue;
            }
            let flip = self.flip_station[i] > 0;
            self.flip_station[i] = self.flip_station[i].saturating_sub(1);
            let distortion = match &mut self.distortion[i] {
                (level, n) if *n > 0 => {
                    *n -= 1;
                    *level
                }
                _ => self.config.distortion.min(2),
            };
            let values = self.values(i, &sample.pose, flip, frame_count, timestamp, distortion);
            let rec = DataRecord {
                station,
                command,
                flag: sample
                    .flag
                    .filter(|c| u8::try_from(*c).is_ok_and(protocol::is_runtime_letter)),
                values,
            };
            let list = &self.state.stations[i].list;
            match self.state.format {
                Format::Binary => out.extend(record::encode_data(&rec, list)),
                Format::Ascii => out.extend(ascii::encode_record(&rec, list).into_bytes()),
            }
        }
        self.report.frames += 1;
        if !self.send(transport, &out)? {
            self.report.frames_not_sent += 1;
        }
        Ok(true)
    }

    #[allow(clippy::cast_possible_truncation)]
    fn values(
        &mut self,
        i: usize,
        true_pose: &Pose,
        flip: bool,
        frame_count: u32,
        timestamp: u32,
        distortion: u8,
    ) -> Values {
        let s = &self.state.stations[i];
        let mut r = true_pose.rotation;
        let mut p = true_pose.translation
            + r * (Vector3::from(s.tip_offset) * self.state.units.mm_per_unit());
        if let Some((ra, o)) = s.alignment_frame {
            p = ra.inverse() * (p - o);
            r = ra.inverse() * r;
        }
        if let Some(b) = s.boresight {
            r = b * r;
        }
        let [az, el, roll] = self.state.mounting;
        r = Euler::from_deg(az, el, roll).to_rotation().inverse() * r;
        // The field cannot tell p from -p: report the solution in the hemisphere,
        // or, tracking (a zero zenith), the one nearest the last reported.
        let zenith = Vector3::from(s.hemisphere);
        let reference = if zenith == Vector3::zeros() {
            self.last_reported[i].unwrap_or_else(Vector3::x)
        } else {
            zenith
        };
        if p.dot(&reference) < 0.0 {
            p = -p;
        }
        self.last_reported[i] = Some(p);
        if flip {
            p = -p;
        }
        let p = p / self.state.units.mm_per_unit();
        let e = Euler::from_rotation(&r).to_deg();
        let q = UnitQuaternion::from_rotation_matrix(&r);
        let m = r.matrix();
        Values {
            position: Some([p.x as f32, p.y as f32, p.z as f32]),
            euler_deg: Some([e[0] as f32, e[1] as f32, e[2] as f32]),
            // The sensor's x, y, z axes in turn: the columns of R (p. 10).
            direction_cosines: Some(std::array::from_fn(|k| m[(k % 3, k / 3)] as f32)),
            quaternion: Some([q.w as f32, q.i as f32, q.j as f32, q.k as f32]),
            timestamp_ms: Some(timestamp),
            frame_count: Some(frame_count),
            stylus: Some(0),
            distortion: Some(i32::from(distortion)),
            external_sync: Some(0),
        }
    }
}

/// `^T`'s ASCII body (table 2-50): word 0, then the channels four to a line.
fn bit_text(words: &[u32; 18]) -> String {
    let w = |i: usize| format!("0x{:08X}", words[i]);
    let line = |from: usize| -> String { (from..from + 4).map(&w).collect::<Vec<_>>().join(" ") };
    format!(
        "{}\r\n{}\r\n{}\r\n{}\r\n{}\r\n{}",
        w(0),
        line(1),
        line(5),
        w(9),
        line(10),
        line(14)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Decoder, Event};
    use crate::source::{ReplaySource, shared};
    use crate::transport::{PipeEnd, pipe_pair};

    fn unit_with(config: SimConfig, stations: &[Station]) -> (SimHandle, PipeEnd) {
        let mut f = Frame::new(0, 0.0);
        for &s in stations {
            f.insert(
                s,
                Pose::from_liberty(
                    Vector3::new(254.0, -25.4, 50.8),
                    Euler::from_deg(10.0, 20.0, 30.0),
                ),
                None,
            );
        }
        let (a, b) = pipe_pair();
        let sim = SimulatedLiberty::new(config, shared(ReplaySource::new(vec![f; 1000])));
        (sim.spawn(a).unwrap(), b)
    }

    fn unit(stations: &[Station]) -> (SimHandle, PipeEnd) {
        unit_with(SimConfig::new(stations.iter().copied()), stations)
    }

    fn ask(t: &mut PipeEnd, bytes: &[u8]) -> Vec<u8> {
        t.write_all(bytes).unwrap();
        let mut out = Vec::new();
        let mut buf = [0u8; 4096];
        loop {
            let n = t.read(&mut buf, Duration::from_millis(60)).unwrap();
            if n == 0 {
                return out;
            }
            out.extend_from_slice(&buf[..n]);
        }
    }

    fn events(bytes: &[u8]) -> Vec<Event> {
        let mut d = Decoder::auto();
        d.set_all_output_lists(&OutputList::power_on());
        d.push(bytes);
        let mut out = Vec::new();
        while let Some(e) = d.next_event().or_else(|| d.next_event_at_pause()) {
            out.push(e);
        }
        out
    }

    #[test]
    fn power_on_state_is_ascii_inches_2_4_1() {
        let (_sim, mut t) = unit(&[1, 3]);
        let text = String::from_utf8(ask(&mut t, b"\x16\r")).unwrap();
        assert!(text.starts_with("00v  \r\nPolhemus LIBERTY"), "{text}");
        let p = String::from_utf8(ask(&mut t, b"P")).unwrap();
        let lines: Vec<&str> = p.split_terminator("\r\n").collect();
        assert_eq!(lines.len(), 2, "{p:?}");
        let second = &p.as_bytes()[lines[0].len() + 2..];
        let ascii::Parsed::Record(r, _) =
            ascii::parse_record(second, &OutputList::power_on(), true)
        else {
            panic!("{p:?}")
        };
        assert_eq!(r.station, 3);
        assert_eq!(r.command, b'P');
        // 254 mm is 10 inches at power-on.
        assert_eq!(r.values.position, Some([10.0, -1.0, 2.0]));
        assert_eq!(ask(&mut t, b"\x150\r"), b"00u  00050005\r\n");
    }

    #[test]
    fn binary_mode_units_and_refusals_with_their_text() {
        let (_sim, mut t) = unit(&[2]);
        assert!(ask(&mut t, b"F1\rU1\r").is_empty(), "setters are silent");
        let mut d = Decoder::new();
        d.set_all_output_lists(&OutputList::power_on());
        d.push(&ask(&mut t, b"P"));
        let Some(Event::Data(r)) = d.next_event_at_pause() else {
            panic!()
        };
        assert_eq!(r.values.position, Some([25.4, -2.54, 5.08]));
        let refused = |t: &mut PipeEnd, cmd: &[u8]| match events(&ask(t, cmd)).as_slice() {
            [Event::Error(e)] => (e.command, e.station, e.code, e.text.clone()),
            other => panic!("{cmd:?}: {other:?}"),
        };
        assert_eq!(
            refused(&mut t, b"R7\r"),
            (
                Some(b'R'),
                0,
                ErrorCode::InvalidParameter,
                "Invalid Parameter".into()
            )
        );
        assert_eq!(refused(&mut t, b"W\r").2, ErrorCode::InvalidCommand);
        assert_eq!(refused(&mut t, b"O2,2,13\r").1, 2);
        assert_eq!(refused(&mut t, b"O17,2\r").2, ErrorCode::InvalidStation);
        assert_eq!(
            refused(&mut t, b"H2,1,0,0,0\r").2,
            ErrorCode::TooManyParameters
        );
        assert_eq!(refused(&mut t, b"U1,1\r").2, ErrorCode::TooManyParameters);
        assert_eq!(
            refused(&mut t, b"X0.2,0.9,0.8,0.95\r").2,
            ErrorCode::ParameterAboveLimit
        );
        let e = events(&ask(&mut t, b"F\r"));
        assert!(
            matches!(&e[..], [Event::Reply(r)] if r.command == b'F' && r.body == 1i32.to_le_bytes())
        );
    }

    #[test]
    fn self_test_silence_then_ready_and_the_saved_configuration() {
        let config = SimConfig::new([1])
            .with_boot(Duration::from_millis(300))
            .with_saved(SavedStart::new(Units::Centimetres, Rate::Hz120));
        let (_sim, mut t) = unit_with(config, &[1]);
        assert!(ask(&mut t, b"U\r").is_empty(), "silent while self-testing");
        std::thread::sleep(Duration::from_millis(300));
        let mut got = ask(&mut t, b"");
        got.extend(ask(&mut t, b"U\rR\r"));
        assert_eq!(
            String::from_utf8(got).unwrap(),
            "LIBERTY Ready!\r\n00U  1\r\n00R  3\r\n"
        );
    }

    #[test]
    fn saved_configurations_echo_and_reinitialise() {
        let mut config = SimConfig::new([1]);
        config.reinit_silence = Duration::from_millis(200);
        let (_sim, mut t) = unit_with(config, &[1]);
        assert!(ask(&mut t, b"U1\rR3\r\x18mine\r\x0b2\r\x172\r").is_empty());
        assert_eq!(
            ask(&mut t, b"\x051\rU0\r"),
            b"\x051\r\nU0\r\n",
            "echoes of setters"
        );
        ask(&mut t, b"\x050\r\x19\r");
        std::thread::sleep(Duration::from_millis(250));
        assert_eq!(
            ask(&mut t, b"U\rR\r\x05\r"),
            b"00U  1\r\n00R  3\r\n00e  0\r\n"
        );
        let ids = String::from_utf8(ask(&mut t, b"\x18\r")).unwrap();
        assert!(ids.starts_with("00x  mine "), "{ids:?}");
        assert!(ids.contains(UNDEFINED_ID), "{ids:?}");
    }

    #[test]
    fn ascii_continuous_output_streams_text_records() {
        let (_sim, mut t) = unit(&[1]);
        t.write_all(b"C\r").unwrap();
        let mut bytes = Vec::new();
        let mut buf = [0u8; 4096];
        let until = Instant::now() + Duration::from_millis(100);
        while Instant::now() < until {
            let n = t.read(&mut buf, Duration::from_millis(10)).unwrap();
            bytes.extend_from_slice(&buf[..n]);
        }
        ask(&mut t, b"P");
        let data: Vec<DataRecord> = events(&bytes)
            .into_iter()
            .filter_map(|e| match e {
                Event::Data(r) => Some(r),
                _ => None,
            })
            .collect();
        assert!(data.len() > 5, "{}", data.len());
        assert!(data.iter().all(|r| (r.station, r.command) == (1, b'C')));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(cases(300)))]
        #[test]
        fn random_commands_never_panic(
            lines in proptest::collection::vec(
                proptest::collection::vec(proptest::prelude::any::<u8>(), 0..24), 0..20),
            texts in proptest::collection::vec("[A-Za-z@^*0-9,.\\-]{0,20}", 0..10),
            binary in proptest::prelude::any::<bool>(),
        ) {
            let (mut a, _b) = pipe_pair();
            let mut f = Frame::new(0, 0.0);
            f.insert(2, Pose::identity(), Some('u'));
            let mut sim = SimulatedLiberty::new(
                SimConfig::new([1, 2, 16]),
                shared(ReplaySource::new(vec![f; 3])),
            );
            if binary {
                for &byte in b"F1\r" {
                    sim.feed(byte, &mut a).unwrap();
                }
            }
            let controls: Vec<Vec<u8>> = texts
                .iter()
                .map(|t| t.replace('^', "\x15").into_bytes())
                .collect();
            for line in lines.iter().chain(texts.iter().map(|t| t.as_bytes().to_vec()).collect::<Vec<_>>().iter()).chain(controls.iter()) {
                for &byte in line.iter().chain(b"\r") {
                    if byte != 0x19 {
                        sim.feed(byte, &mut a).unwrap();
                    }
                }
            }
            sim.feed(b'P', &mut a).unwrap();
        }
    }

    fn cases(default: u32) -> u32 {
        std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    }

    #[test]
    fn hemisphere_output_list_and_station_enable() {
        let (_sim, mut t) = unit(&[1, 2]);
        ask(&mut t, b"F1\rU1\rH*,-1,0,0\r\x152,0\rO1,9,2\r");
        let mut d = Decoder::new();
        d.set_output_list(1, Some(OutputList::new([Item::FrameCount, Item::Position])));
        d.push(&ask(&mut t, b"P"));
        let Some(Event::Data(r)) = d.next_event_at_pause() else {
            panic!()
        };
        assert_eq!(
            r.values.position,
            Some([-25.4, 2.54, -5.08]),
            "mirrored into the -x hemisphere"
        );
        assert!(d.next_event_at_pause().is_none(), "station 2 is disabled");
        let maps = events(&ask(&mut t, b"\x150\r"));
        let [Event::Reply(reply)] = maps.as_slice() else {
            panic!("{maps:?}")
        };
        let maps = StationMaps::parse(reply).unwrap();
        assert_eq!((maps.detected, maps.active), (0b11, 0b01));
    }
}
