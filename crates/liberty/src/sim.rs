//! [`SimulatedLiberty`]: a Liberty a driver cannot tell from hardware, as far as
//! LIBERTY.md knows hardware. It answers the command set of LIBERTY.md over any
//! [`Transport`] (one end of a pseudo-terminal, an in-memory pipe), starts in the
//! power-on state, and streams frames pulled from a [`FrameSource`].

use crate::protocol::{
    self, BIT_ERRORS, ErrorCode, Format, Item, OutputList, REINITIALIZE, RESET_ALIGNMENT, Rate,
    STATION_ENABLE, Target, UNBORESIGHT, Units, WHO_AM_I,
};
use crate::record::{self, DataRecord, StationMaps, Values};
use crate::source::SharedSource;
use crate::transport::{Transport, TransportError};
use phalanx_core::math::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, MAX_STATION, Station};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const STATIONS: usize = MAX_STATION as usize;
/// Longest command line accepted before error 16 (command too long).
pub const MAX_COMMAND_LEN: usize = 128;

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
    /// Neither read nor write for a while (then resume as if nothing happened).
    Silent(Duration),
    /// From now on damage outgoing bytes: each byte independently, with this
    /// probability, gets a random byte inserted before it, is flipped, or is dropped.
    Corrupt(f64),
    /// Close the link (a pulled cable): the simulator's thread ends.
    Disconnect,
}

/// The simulated unit's configuration.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Stations with a receiver plugged in.
    pub detected: Vec<Station>,
    /// Output pacing.
    pub pacing: Pacing,
    /// How long `^Y` keeps the unit silent (about 10 s on hardware).
    pub reinit_silence: Duration,
    /// The serial number in the `WhoAmI` text.
    pub serial: String,
    /// Seed of the fault generator.
    pub seed: u64,
}

impl SimConfig {
    /// Receivers on these stations, real-time pacing.
    pub fn new(detected: impl IntoIterator<Item = Station>) -> Self {
        Self {
            detected: detected.into_iter().collect(),
            pacing: Pacing::RealTime,
            reinit_silence: Duration::from_secs(10),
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
    /// Commands refused with an error record.
    pub errors: u64,
    /// Frames whose write the link did not take (it stayed full).
    pub frames_not_sent: u64,
}

#[derive(Debug, Clone)]
struct StationState {
    list: OutputList,
    hemisphere: Vector3,
    tracking: bool,
    last_reported: Option<Vector3>,
    boresight: Option<Rotation3>,
    alignment: Option<(Rotation3, Vector3)>,
    stylus_mode: u8,
    last_true: Option<Pose>,
}

impl StationState {
    fn power_on() -> Self {
        Self {
            list: OutputList::power_on(),
            hemisphere: Vector3::x(),
            tracking: false,
            last_reported: None,
            boresight: None,
            alignment: None,
            stylus_mode: 0,
            last_true: None,
        }
    }
}

#[derive(Debug, Clone)]
struct State {
    format: Format,
    units: Units,
    rate: Rate,
    stations: Vec<StationState>,
    active: u32,
    continuous: bool,
    position_filter: [f64; 4],
    attitude_filter: [f64; 4],
}

impl State {
    fn power_on(detected: u32) -> Self {
        Self {
            format: Format::Ascii,
            units: Units::Inches,
            rate: Rate::Hz240,
            stations: vec![StationState::power_on(); STATIONS],
            active: detected,
            continuous: false,
            position_filter: [0.2, 0.2, 0.8, 0.95],
            attitude_filter: [0.2, 0.2, 0.8, 0.95],
        }
    }
}

#[derive(Debug, Clone)]
struct Clock {
    pacing: Pacing,
    epoch: Instant,
    base: u64,
    rate_hz: u32,
    fast_count: u64,
}

impl Clock {
    fn new(pacing: Pacing, rate: Rate) -> Self {
        Self {
            pacing,
            epoch: Instant::now(),
            base: 0,
            rate_hz: rate.hz(),
            fast_count: 0,
        }
    }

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
        let periods = count + 1 - self.base.min(count + 1);
        self.epoch + Duration::from_secs_f64(periods as f64 / f64::from(self.rate_hz))
    }

    fn reset(&mut self) {
        self.epoch = Instant::now();
        self.base = 0;
        self.fast_count = 0;
    }

    fn set_rate(&mut self, rate: Rate) {
        let now = Instant::now();
        self.base = self.count(now);
        self.epoch = now;
        self.rate_hz = rate.hz();
    }

    fn timestamp_ms(&self, count: u64) -> u32 {
        #[allow(clippy::cast_possible_truncation)]
        let ms = (u128::from(count) * 1000 / u128::from(self.rate_hz)) as u32;
        ms
    }
}

/// A simulated Liberty. Build it, then [`SimulatedLiberty::spawn`] it on a transport
/// (or use [`serve_on_pty`]).
///
/// To steer a live subject while it runs, keep the concrete source and hand the
/// simulator a clone:
///
/// ```no_run
/// use phalanx_core::synth::{Activity, LiveSubject, SimConfig as Synth, Subject};
/// use phalanx_liberty::{sim, source};
/// let live = source::shared(LiveSubject::new(Subject::from_id("A", 1), Synth::default()));
/// let (handle, device) = sim::serve_on_pty(sim::SimConfig::new(1..=5), live.clone()).unwrap();
/// live.lock().unwrap().set_activity(Activity::Grasp);
/// ```
pub struct SimulatedLiberty {
    config: SimConfig,
    detected: u32,
    source: SharedSource,
    state: State,
    clock: Clock,
    line: Vec<u8>,
    last_frame: Option<Frame>,
    held: Option<Frame>,
    last_emitted: Option<u64>,
    ended: bool,
    drop_station: [u64; STATIONS],
    flip_station: [u64; STATIONS],
    silent_until: Option<Instant>,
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

fn bitmap(stations: &[Station]) -> u32 {
    stations
        .iter()
        .filter(|s| protocol::station_in_range(u32::from(**s)))
        .fold(0, |m, s| m | 1 << (s - 1))
}

enum Reply {
    Bytes(Vec<u8>),
    None,
}

/// The fields of a command line after its letter.
struct Args {
    target: Option<Target>,
    params: Vec<f64>,
}

impl SimulatedLiberty {
    /// A unit in the power-on state of LIBERTY.md, its frames from `source`.
    pub fn new(config: SimConfig, source: SharedSource) -> Self {
        let detected = bitmap(&config.detected);
        Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            detected,
            source,
            state: State::power_on(detected),
            clock: Clock::new(config.pacing, Rate::Hz240),
            line: Vec::new(),
            last_frame: None,
            held: None,
            last_emitted: None,
            ended: false,
            drop_station: [0; STATIONS],
            flip_station: [0; STATIONS],
            silent_until: None,
            corrupt: 0.0,
            pending_garbage: 0,
            report: SimReport::default(),
            config,
        }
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
            let timeout = if self.state.continuous {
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
            }
            if self.state.continuous && self.silent_until.is_none() {
                match self.config.pacing {
                    Pacing::RealTime => {
                        // Every period gets its frame; a simulator more than a second
                        // late (a stalled host) skips ahead as a unit's buffer would.
                        let count = self.clock.count(Instant::now());
                        let mut next = self.last_emitted.map_or(count, |l| l + 1);
                        if count.saturating_sub(next) > u64::from(self.clock.rate_hz) {
                            let skipped = count - next;
                            self.pull(skipped);
                            self.report.frames_not_sent += skipped;
                            next = count;
                        }
                        while next <= count && self.state.continuous {
                            self.emit(transport, b'C', next, 1)?;
                            next += 1;
                        }
                    }
                    Pacing::AsFastAsLinkAllows => {
                        for _ in 0..32 {
                            if !self.state.continuous {
                                break;
                            }
                            let count = self.clock.fast_count;
                            if self.emit(transport, b'C', count, 1)? {
                                self.clock.fast_count += 1;
                            }
                        }
                    }
                }
            }
        }
        Ok(self.report)
    }

    #[allow(clippy::needless_pass_by_value)]
    fn apply_fault(&mut self, fault: Fault) -> bool {
        let idx = |s: Station| usize::from(s.clamp(1, MAX_STATION) - 1);
        match fault {
            Fault::Garbage(n) => self.pending_garbage += n,
            Fault::DropStation { station, frames } => self.drop_station[idx(station)] = frames,
            Fault::HemisphereFlip { station, frames } => self.flip_station[idx(station)] = frames,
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

    fn feed(&mut self, byte: u8, transport: &mut dyn Transport) -> Result<(), TransportError> {
        if self.line.is_empty() && (byte == b'P' || byte == b'p') {
            self.report.commands += 1;
            self.state.continuous = false;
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
                    let reply = self.execute(&line);
                    if let Reply::Bytes(b) = reply {
                        self.send(transport, &b)?;
                    }
                }
            }
            b'\n' if self.line.is_empty() => {}
            _ => {
                if self.line.len() >= MAX_COMMAND_LEN {
                    let cmd = self.line[0];
                    self.line.clear();
                    self.report.commands += 1;
                    let reply = self.error(cmd, 1, ErrorCode::CommandTooLong);
                    if let Reply::Bytes(b) = reply {
                        self.send(transport, &b)?;
                    }
                } else {
                    self.line.push(byte);
                }
            }
        }
        Ok(())
    }

    fn reply(&self, command: u8, binary: &[u8], ascii: &str) -> Reply {
        match self.state.format {
            Format::Binary => Reply::Bytes(record::encode_record(1, command, 0, binary)),
            Format::Ascii => Reply::Bytes(ascii.as_bytes().to_vec()),
        }
    }

    fn error(&mut self, command: u8, station: Station, code: ErrorCode) -> Reply {
        self.report.errors += 1;
        match self.state.format {
            Format::Binary => {
                Reply::Bytes(record::encode_record(station, command, code.byte(), &[]))
            }
            Format::Ascii => Reply::Bytes(
                format!(
                    "{station:2}{}E{:03} {}\r\n",
                    char::from(command),
                    code.byte(),
                    code.describe()
                )
                .into_bytes(),
            ),
        }
    }

    fn who_am_i(&self) -> String {
        let n = self.detected.count_ones();
        format!(
            "\r\nPOLHEMUS LIBERTY 16 (phalanx simulated)\r\n\
             System serial number: {}\r\n\
             Firmware version: 3.0.sim\r\n\
             Sensors detected: {n} of {MAX_STATION}\r\n\
             Source: TX4 standard\r\n\
             Protocol: LIBERTY.md as of phalanx 0.1\r\n\
             Copyright phalanx contributors, MIT OR Apache-2.0\r\n",
            self.config.serial
        )
    }

    fn parse_args(rest: &str, with_station: bool) -> Result<Args, ErrorCode> {
        let mut tokens: Vec<&str> = rest.split(',').map(str::trim).collect();
        if tokens.len() == 1 && tokens[0].is_empty() {
            tokens.clear();
        }
        let mut target = None;
        if with_station {
            let first = if tokens.is_empty() {
                ""
            } else {
                tokens.remove(0)
            };
            target = Some(match first {
                "" | "*" => Target::All,
                s => {
                    let n: u32 = s.parse().map_err(|_| ErrorCode::StationOutOfRange)?;
                    if !protocol::station_in_range(n) {
                        return Err(ErrorCode::StationOutOfRange);
                    }
                    Target::One(u8::try_from(n).map_err(|_| ErrorCode::StationOutOfRange)?)
                }
            });
        }
        let params = tokens
            .iter()
            .map(|t| t.parse::<f64>().map_err(|_| ErrorCode::InvalidParameter))
            .collect::<Result<Vec<_>, _>>()?;
        if params.iter().any(|p| !p.is_finite()) {
            return Err(ErrorCode::InvalidParameter);
        }
        Ok(Args { target, params })
    }

    fn count_params(params: &[f64], n: usize) -> Result<(), ErrorCode> {
        match params.len().cmp(&n) {
            std::cmp::Ordering::Less => Err(ErrorCode::TooFewParameters),
            std::cmp::Ordering::Greater => Err(ErrorCode::TooManyParameters),
            std::cmp::Ordering::Equal => Ok(()),
        }
    }

    fn one_of(params: &[f64], allowed: &[u8]) -> Result<u8, ErrorCode> {
        Self::count_params(params, 1)?;
        let v = params[0];
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let code = (v.fract() == 0.0 && (0.0..=255.0).contains(&v)).then_some(v as u8);
        code.filter(|c| allowed.contains(c))
            .ok_or(ErrorCode::InvalidParameter)
    }

    fn stations_of(target: Option<Target>) -> impl Iterator<Item = usize> {
        let t = target.unwrap_or(Target::All);
        (1..=MAX_STATION)
            .filter(move |s| t.includes(*s))
            .map(|s| usize::from(s - 1))
    }

    fn execute(&mut self, line: &[u8]) -> Reply {
        let first = line[0];
        let (command, control) = if (0x01..=0x1A).contains(&first) {
            (first, true)
        } else {
            (first.to_ascii_uppercase(), false)
        };
        let rest = String::from_utf8_lossy(&line[1..]).into_owned();
        let station_of = |rest: &str| -> Station {
            rest.split(',')
                .next()
                .and_then(|s| s.trim().parse::<u8>().ok())
                .filter(|s| protocol::station_in_range(u32::from(*s)))
                .unwrap_or(1)
        };
        let has_station = matches!(command, b'O' | b'H' | b'B' | b'A' | b'L')
            || (control && matches!(command, UNBORESIGHT | RESET_ALIGNMENT | STATION_ENABLE));
        let asked = if has_station { station_of(&rest) } else { 1 };
        match self.execute_checked(command, control, &rest) {
            Ok(reply) => reply,
            Err(code) => self.error(command, asked, code),
        }
    }

    fn execute_checked(
        &mut self,
        command: u8,
        control: bool,
        rest: &str,
    ) -> Result<Reply, ErrorCode> {
        let letter = if control { command | 0x40 } else { command };
        let with_station = matches!(letter, b'O' | b'H' | b'B' | b'A' | b'L')
            || (control && matches!(command, UNBORESIGHT | RESET_ALIGNMENT));
        if control && command == STATION_ENABLE {
            if rest.trim() == "0" {
                let maps = StationMaps {
                    detected: self.detected,
                    active: self.state.active,
                };
                return Ok(self.reply(STATION_ENABLE, &maps.to_payload(), &maps.to_ascii()));
            }
            let args = Self::parse_args(rest, true)?;
            let on = Self::one_of(&args.params, &[0, 1])? == 1;
            for i in Self::stations_of(args.target) {
                if on {
                    self.state.active |= 1 << i;
                } else {
                    self.state.active &= !(1 << i);
                }
            }
            return Ok(Reply::None);
        }
        let known = if control {
            matches!(
                command,
                WHO_AM_I | BIT_ERRORS | REINITIALIZE | UNBORESIGHT | RESET_ALIGNMENT
            )
        } else {
            matches!(
                letter,
                b'C' | b'F' | b'U' | b'R' | b'O' | b'H' | b'B' | b'A' | b'X' | b'Y' | b'L' | b'Q'
            )
        };
        if !known {
            return Err(ErrorCode::InvalidCommand);
        }
        let args = Self::parse_args(rest, with_station)?;
        let p = &args.params;
        let targets: Vec<usize> = Self::stations_of(args.target).collect();
        match (control, letter) {
            (true, _) if command == WHO_AM_I => {
                let text = self.who_am_i();
                return Ok(self.reply(WHO_AM_I, text.as_bytes(), &text));
            }
            (true, _) if command == BIT_ERRORS => {
                return Ok(self.reply(BIT_ERRORS, b"No BIT errors", "No BIT errors\r\n"));
            }
            (true, _) if command == REINITIALIZE => {
                self.state = State::power_on(self.detected);
                self.clock = Clock::new(self.config.pacing, Rate::Hz240);
                self.last_emitted = None;
                self.silent_until = Some(Instant::now() + self.config.reinit_silence);
            }
            (true, _) if command == UNBORESIGHT => {
                for i in targets.iter().copied() {
                    self.state.stations[i].boresight = None;
                }
            }
            (true, _) => {
                for i in targets.iter().copied() {
                    self.state.stations[i].alignment = None;
                }
            }
            (false, b'C') => {
                Self::count_params(p, 0)?;
                self.state.continuous = !self.ended;
                // The stream starts at the current period, not at the last `P`.
                self.last_emitted = None;
            }
            (false, b'F') => {
                if p.is_empty() {
                    let code = u8::from(self.state.format == Format::Binary);
                    return Ok(self.reply(b'F', &[code], &format!("{code}\r\n")));
                }
                self.state.format = if Self::one_of(p, &[0, 1])? == 1 {
                    Format::Binary
                } else {
                    Format::Ascii
                };
            }
            (false, b'U') => {
                self.state.units = if Self::one_of(p, &[0, 1])? == 1 {
                    Units::Centimetres
                } else {
                    Units::Inches
                };
            }
            (false, b'R') => {
                Self::count_params(p, 1)?;
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let code = p[0] as u8;
                let rate = Rate::from_code(code)
                    .filter(|_| p[0].fract() == 0.0)
                    .ok_or(ErrorCode::InvalidParameter)?;
                self.state.rate = rate;
                self.clock.set_rate(rate);
            }
            (false, b'O') => {
                if p.is_empty() {
                    return Err(ErrorCode::TooFewParameters);
                }
                if p.len() > 20 {
                    return Err(ErrorCode::TooManyParameters);
                }
                let items = p
                    .iter()
                    .map(|c| {
                        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                        let code = *c as u32;
                        Item::from_code(code)
                            .filter(|i| {
                                c.fract() == 0.0
                                    && !matches!(i, Item::ExternalSync | Item::DigitalIo)
                            })
                            .ok_or(ErrorCode::InvalidParameter)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                let list = OutputList::new(items);
                for i in targets.iter().copied() {
                    self.state.stations[i].list = list.clone();
                }
            }
            (false, b'H') => {
                Self::count_params(p, 3)?;
                let h = Vector3::new(p[0], p[1], p[2]);
                for i in targets.iter().copied() {
                    let s = &mut self.state.stations[i];
                    if h == Vector3::zeros() {
                        s.tracking = true;
                        s.last_reported = None;
                    } else {
                        s.tracking = false;
                        s.hemisphere = h;
                    }
                }
            }
            (false, b'B') => {
                Self::count_params(p, 3)?;
                let reference = Euler::from_deg(p[0], p[1], p[2]).to_rotation();
                for i in targets.iter().copied() {
                    let s = &mut self.state.stations[i];
                    let current = s.last_true.map_or(Rotation3::identity(), |p| p.rotation);
                    s.boresight = Some(reference * current.inverse());
                }
            }
            (false, b'A') => {
                Self::count_params(p, 9)?;
                let mm = self.state.units.mm_per_unit();
                let o = Vector3::new(p[0], p[1], p[2]) * mm;
                let x = Vector3::new(p[3], p[4], p[5]) * mm - o;
                let y = Vector3::new(p[6], p[7], p[8]) * mm - o;
                let x = x.try_normalize(1e-9).ok_or(ErrorCode::InvalidParameter)?;
                let y = (y - x * x.dot(&y))
                    .try_normalize(1e-9)
                    .ok_or(ErrorCode::InvalidParameter)?;
                let r =
                    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]));
                for i in targets.iter().copied() {
                    self.state.stations[i].alignment = Some((r, o));
                }
            }
            (false, b'X' | b'Y') => {
                Self::count_params(p, 4)?;
                let f = [p[0], p[1], p[2], p[3]];
                if letter == b'X' {
                    self.state.position_filter = f;
                } else {
                    self.state.attitude_filter = f;
                }
            }
            (false, b'L') => {
                let m = Self::one_of(p, &[0, 1])?;
                for i in targets.iter().copied() {
                    self.state.stations[i].stylus_mode = m;
                }
            }
            (false, b'Q') => {
                Self::count_params(p, 0)?;
                self.clock.reset();
                self.last_emitted = None;
            }
            _ => return Err(ErrorCode::InvalidCommand),
        }
        Ok(Reply::None)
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
            self.state.continuous = false;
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
        #[allow(clippy::cast_possible_truncation)]
        let frame_count = count as u32;
        let timestamp = self.clock.timestamp_ms(count);
        let mut out = Vec::new();
        for station in 1..=MAX_STATION {
            let i = usize::from(station - 1);
            if (self.detected & self.state.active) & (1 << i) == 0 {
                continue;
            }
            let Some(sample) = frame.sample(station) else {
                continue;
            };
            if let Some(s) = self.state.stations.get_mut(i) {
                s.last_true = Some(sample.pose);
            }
            if self.drop_station[i] > 0 {
                self.drop_station[i] -= 1;
                continue;
            }
            let flip = self.flip_station[i] > 0;
            self.flip_station[i] = self.flip_station[i].saturating_sub(1);
            let values = self.values(i, &sample.pose, flip, frame_count, timestamp);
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
                Format::Ascii => out.extend(record::encode_ascii(&rec, list).into_bytes()),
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
    ) -> Values {
        let s = &mut self.state.stations[i];
        let mut p = true_pose.translation;
        let mut r = true_pose.rotation;
        if let Some((ra, o)) = s.alignment {
            p = ra.inverse() * (p - o);
            r = ra.inverse() * r;
        }
        if let Some(b) = s.boresight {
            r = b * r;
        }
        // The field cannot tell p from -p: report the solution in the hemisphere.
        let reference = if s.tracking {
            s.last_reported.unwrap_or(s.hemisphere)
        } else {
            s.hemisphere
        };
        if p.dot(&reference) < 0.0 {
            p = -p;
        }
        s.last_reported = Some(p);
        if flip {
            p = -p;
        }
        let p = p / self.state.units.mm_per_unit();
        let e = Euler::from_rotation(&r).to_deg();
        let q = UnitQuaternion::from_rotation_matrix(&r);
        let m = r.matrix();
        let list = &s.list;
        Values {
            position: Some([p.x as f32, p.y as f32, p.z as f32]),
            euler_deg: Some([e[0] as f32, e[1] as f32, e[2] as f32]),
            direction_cosines: list
                .contains(Item::DirectionCosines)
                .then(|| std::array::from_fn(|k| m[(k / 3, k % 3)] as f32)),
            quaternion: Some([q.w as f32, q.i as f32, q.j as f32, q.k as f32]),
            timestamp_ms: Some(timestamp),
            frame_count: Some(frame_count),
            stylus: Some(0),
            distortion: Some(0),
            external_sync: None,
            digital_io: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Decoder, Event};
    use crate::source::{ReplaySource, shared};
    use crate::transport::{PipeEnd, pipe_pair};
    use phalanx_core::sample::Frame;

    fn unit(stations: &[Station]) -> (SimHandle, PipeEnd) {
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
        let sim = SimulatedLiberty::new(
            SimConfig::new(stations.iter().copied()),
            shared(ReplaySource::new(vec![f; 1000])),
        );
        (sim.spawn(a).unwrap(), b)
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
        let mut d = Decoder::new();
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
        let who = ask(&mut t, b"\x16\r");
        let text = String::from_utf8(who).unwrap();
        assert!(text.contains("LIBERTY") && text.ends_with("\r\n"), "{text}");
        let p = String::from_utf8(ask(&mut t, b"P")).unwrap();
        let lines: Vec<&str> = p.split_terminator("\r\n").collect();
        assert_eq!(lines.len(), 2, "{p:?}");
        let r = record::parse_ascii(lines[1], &OutputList::power_on()).unwrap();
        assert_eq!(r.station, 3);
        assert_eq!(r.command, b'P');
        // 254 mm is 10 inches at power-on.
        assert_eq!(r.values.position, Some([10.0, -1.0, 2.0]));
        assert_eq!(r.values.euler_deg, Some([10.0, 20.0, 30.0]));
        let maps =
            StationMaps::from_ascii(&String::from_utf8(ask(&mut t, b"\x150\r")).unwrap()).unwrap();
        assert_eq!(maps.detected_stations(), vec![1, 3]);
    }

    #[test]
    fn binary_mode_units_and_refusals() {
        let (_sim, mut t) = unit(&[2]);
        assert!(ask(&mut t, b"F1\rU1\r").is_empty(), "setters are silent");
        let e = events(&ask(&mut t, b"P"));
        let [Event::Data(r)] = e.as_slice() else {
            panic!("{e:?}")
        };
        assert_eq!(r.values.position, Some([25.4, -2.54, 5.08]));
        let refused = |t: &mut PipeEnd, cmd: &[u8]| match events(&ask(t, cmd)).as_slice() {
            [
                Event::Error {
                    code,
                    command,
                    station,
                },
            ] => (*command, *station, *code),
            other => panic!("{cmd:?}: {other:?}"),
        };
        assert_eq!(
            refused(&mut t, b"R7\r"),
            (b'R', 1, ErrorCode::InvalidParameter)
        );
        assert_eq!(
            refused(&mut t, b"Z\r"),
            (b'Z', 1, ErrorCode::InvalidCommand)
        );
        assert_eq!(
            refused(&mut t, b"O2,2,12\r"),
            (b'O', 2, ErrorCode::InvalidParameter)
        );
        assert_eq!(
            refused(&mut t, b"O17,2\r"),
            (b'O', 1, ErrorCode::StationOutOfRange)
        );
        assert_eq!(
            refused(&mut t, b"H2,1,0\r"),
            (b'H', 2, ErrorCode::TooFewParameters)
        );
        assert_eq!(
            refused(&mut t, b"U1,1\r"),
            (b'U', 1, ErrorCode::TooManyParameters)
        );
        let e = events(&ask(&mut t, b"F\r"));
        assert!(matches!(&e[..], [Event::Reply { command: b'F', payload, .. }] if payload == &[1]));
    }

    #[test]
    fn reinitialise_is_silent_then_back_at_power_on() {
        let (a, mut t) = pipe_pair();
        let mut config = SimConfig::new([1]);
        config.reinit_silence = Duration::from_millis(300);
        let mut f = Frame::new(0, 0.0);
        f.insert(1, Pose::identity(), None);
        let _sim = SimulatedLiberty::new(config, shared(ReplaySource::new(vec![f])))
            .spawn(a)
            .unwrap();
        ask(&mut t, b"F1\rU1\r\x19\r");
        assert!(
            ask(&mut t, b"\x16\r").is_empty(),
            "silent while re-initialising"
        );
        std::thread::sleep(Duration::from_millis(300));
        let text = String::from_utf8(ask(&mut t, b"\x16\r")).unwrap();
        assert!(text.contains("LIBERTY"), "ASCII again after ^Y: {text:?}");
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
        let text = String::from_utf8(bytes).unwrap();
        let end = text.rfind("\r\n").unwrap();
        let lines: Vec<&str> = text[..end].split_terminator("\r\n").collect();
        assert!(lines.len() > 5, "{text:?}");
        for l in lines {
            let r = record::parse_ascii(l, &OutputList::power_on()).unwrap();
            assert_eq!((r.station, r.command), (1, b'C'));
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(cases(300)))]
        #[test]
        fn random_commands_never_panic(
            lines in proptest::collection::vec(
                proptest::collection::vec(proptest::prelude::any::<u8>(), 0..24), 0..20),
            texts in proptest::collection::vec("[A-Za-z^*0-9,.\\-]{0,20}", 0..10),
        ) {
            let (mut a, _b) = pipe_pair();
            let mut f = Frame::new(0, 0.0);
            f.insert(2, Pose::identity(), Some('u'));
            let mut sim = SimulatedLiberty::new(
                SimConfig::new([1, 2, 16]),
                shared(ReplaySource::new(vec![f; 3])),
            );
            for line in lines.iter().chain(texts.iter().map(|t| t.as_bytes().to_vec()).collect::<Vec<_>>().iter()) {
                for &byte in line.iter().chain(b"\r") {
                    sim.feed(byte, &mut a).unwrap();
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
        let [Event::Reply { payload, .. }] = maps.as_slice() else {
            panic!()
        };
        let maps = StationMaps::from_payload(payload).unwrap();
        assert_eq!((maps.detected, maps.active), (0b11, 0b01));
    }
}
