//! [`Driver`]: brings a Liberty from any state to continuous binary output
//! (LIBERTY.md, "Pitfalls"), then decodes its records on a named background
//! thread and sends [`Sample`]s in millimetres over a channel, with live figures.

use crate::frames::{Assembler, MotionCheck, Plausibility, Verdict};
use crate::protocol::{
    Command, ErrorCode, Format, OutputList, Rate, STATION_ENABLE, Target, Units, WHO_AM_I,
};
use crate::record::{self, Decoder, Event, RecordError, StationMaps, WhoAmI};
use crate::transport::{Transport, TransportError};
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, Sample, Station};
use std::collections::VecDeque;
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The share of a serial link's capacity a configuration may use.
pub const USABLE_SHARE: f64 = 0.9;

/// The link to the unit, as the user states it (LIBERTY.md, "Bandwidth").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Link {
    /// USB (or a pseudo-terminal): no bandwidth limit that matters here.
    #[default]
    Usb,
    /// RS-232 at a baud rate (8N1: 10 bits a byte).
    Rs232 {
        /// Baud.
        baud: u32,
    },
}

impl fmt::Display for Link {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Link::Usb => f.write_str("USB"),
            Link::Rs232 { baud } => write!(f, "RS-232 at {baud} baud"),
        }
    }
}

/// A configuration the link cannot carry, and what to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{stations} stations at {rate_hz} Hz with {record_len}-byte records need {demand_bytes_s:.0} B/s, \
     but {link} carries {capacity_bytes_s:.0} B/s ({usable_pct:.0} % usable: {usable_bytes_s:.0} B/s); {advice}"
)]
pub struct BandwidthError {
    /// The link.
    pub link: Link,
    /// Streaming stations.
    pub stations: usize,
    /// Sampling rate.
    pub rate_hz: u32,
    /// Bytes of one station's record, header included.
    pub record_len: usize,
    /// Bytes per second the configuration needs.
    pub demand_bytes_s: f64,
    /// Bytes per second the link carries.
    pub capacity_bytes_s: f64,
    /// Bytes per second the driver lets a configuration use.
    pub usable_bytes_s: f64,
    /// The share usable, percent.
    pub usable_pct: f64,
    /// What to change.
    pub advice: String,
}

/// Bytes per second a configuration needs: stations × rate × record length.
pub fn demand_bytes_s(stations: usize, rate: Rate, list: &OutputList) -> f64 {
    (stations * list.record_len()) as f64 * f64::from(rate.hz())
}

/// Checks a configuration against the link; the demand in bytes per second when it fits.
///
/// ```
/// use phalanx_liberty::driver::{check_bandwidth, Link};
/// use phalanx_liberty::protocol::{OutputList, Rate};
/// let list = OutputList::capture();
/// assert!(check_bandwidth(Link::Rs232 { baud: 115_200 }, 16, Rate::Hz240, &list).is_err());
/// assert!(check_bandwidth(Link::Usb, 16, Rate::Hz240, &list).is_ok());
/// ```
pub fn check_bandwidth(
    link: Link,
    stations: usize,
    rate: Rate,
    list: &OutputList,
) -> Result<f64, BandwidthError> {
    let demand = demand_bytes_s(stations, rate, list);
    let Link::Rs232 { baud } = link else {
        return Ok(demand);
    };
    let capacity = f64::from(baud) / 10.0;
    let usable = capacity * USABLE_SHARE;
    if demand <= usable {
        return Ok(demand);
    }
    let per_station = |r: Rate| (list.record_len() as f64 * f64::from(r.hz())).max(1.0);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let fit = |r: Rate| (usable / per_station(r)).floor() as usize;
    let mut advice = vec![format!(
        "use at most {} stations at {} Hz",
        fit(rate),
        rate.hz()
    )];
    if rate == Rate::Hz240 {
        advice.push(format!(
            "or 120 Hz (R3) for up to {} stations",
            fit(Rate::Hz120)
        ));
    }
    if list.record_len()
        > OutputList::new([
            crate::protocol::Item::Position,
            crate::protocol::Item::Euler,
        ])
        .record_len()
    {
        advice.push("or fewer output items".to_owned());
    }
    let needed_baud = demand * 10.0 / USABLE_SHARE;
    advice.push(format!(
        "or a faster link (at least {needed_baud:.0} baud; the USB link: --link usb)"
    ));
    Err(BandwidthError {
        link,
        stations,
        rate_hz: rate.hz(),
        record_len: list.record_len(),
        demand_bytes_s: demand,
        capacity_bytes_s: capacity,
        usable_bytes_s: usable,
        usable_pct: USABLE_SHARE * 100.0,
        advice: advice.join(", "),
    })
}

/// Why the driver could not bring the unit up or keep it running.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DriverError {
    /// The link failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The unit did not answer.
    #[error(
        "no answer to {what} after {attempts} attempts (is the unit on, and re-initialising after ^Y takes about 10 s?)"
    )]
    NoReply {
        /// The command asked.
        what: &'static str,
        /// Attempts made.
        attempts: u32,
    },
    /// The unit answered something unreadable.
    #[error("unreadable reply: {0}")]
    BadReply(#[from] RecordError),
    /// The unit refused a configuration command.
    #[error("the unit refused {command:?} (station {station}): {code}")]
    Rejected {
        /// The command, as sent.
        command: String,
        /// The station of the error record.
        station: Station,
        /// The error.
        code: ErrorCode,
    },
    /// The link cannot carry the configuration.
    #[error(transparent)]
    Bandwidth(#[from] BandwidthError),
    /// No station is both detected and active.
    #[error(
        "no receiver is plugged in and enabled (station maps: detected {detected:#010x}, active {active:#010x})"
    )]
    NoStations {
        /// Detected map.
        detected: u32,
        /// Active map.
        active: u32,
    },
    /// The reader thread could not be started.
    #[error("cannot start the reader thread: {0}")]
    Spawn(std::io::Error),
}

/// How to bring the unit up.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// The link, for the bandwidth check.
    pub link: Link,
    /// Sampling rate.
    pub rate: Rate,
    /// Hemisphere zenith for every station; `[0, 0, 0]` turns on hemisphere tracking.
    pub hemisphere: [f64; 3],
    /// Identification attempts.
    pub identify_attempts: u32,
    /// How long to wait for a reply.
    pub reply_timeout: Duration,
    /// The pause after the configuration, before `C` (LIBERTY.md: at least 50 ms).
    pub settle: Duration,
    /// Silence after which a streaming unit is reported silent (the disconnect of
    /// an RS-232 cable shows only as silence).
    pub silence_limit: Duration,
    /// Bounds of receiver motion; `None` turns the check off.
    pub plausibility: Option<Plausibility>,
}

impl Default for DriverConfig {
    fn default() -> Self {
        Self {
            link: Link::Usb,
            rate: Rate::Hz240,
            hemisphere: [1.0, 0.0, 0.0],
            identify_attempts: 3,
            reply_timeout: Duration::from_millis(300),
            settle: Duration::from_millis(100),
            silence_limit: Duration::from_millis(100),
            plausibility: Some(Plausibility::default()),
        }
    }
}

/// What the bring-up learned of the unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnitInfo {
    /// The `WhoAmI` text.
    pub who_am_i: WhoAmI,
    /// The station maps.
    pub maps: StationMaps,
}

impl UnitInfo {
    /// Stations detected and active: the ones that stream.
    pub fn stations(&self) -> Vec<Station> {
        self.maps.streaming_stations()
    }
}

/// What the reader thread reports.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum DriverEvent {
    /// A receiver's pose, millimetres, transmitter frame.
    Sample(Sample),
    /// A station's position jumped to its mirror image: a hemisphere flip.
    HemisphereFlip {
        /// The station.
        station: Station,
        /// The frame of the jump.
        frame: u64,
    },
    /// The unit sent an error record (a command refused while streaming).
    DeviceError {
        /// The initiating command byte.
        command: u8,
        /// The station.
        station: Station,
        /// The error.
        code: ErrorCode,
    },
    /// A reply to a command sent while streaming.
    Reply {
        /// The initiating command byte.
        command: u8,
        /// The payload.
        payload: Vec<u8>,
    },
    /// Nothing arrived for [`DriverConfig::silence_limit`] while streaming.
    Silent {
        /// Time since the last byte.
        since_last_byte: Duration,
    },
    /// Bytes arrive again after a silence.
    Resumed,
    /// The link went away; nothing more will come. Everything received before was sent.
    Disconnected {
        /// What the link said.
        reason: String,
        /// Time from the last byte received to the report.
        since_last_byte: Duration,
    },
}

/// Live figures of a running driver.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Bytes received.
    pub bytes: u64,
    /// Records accepted by the decoder.
    pub records: u64,
    /// Decoder resynchronisations.
    pub resyncs: u64,
    /// Bytes skipped while resynchronising.
    pub skipped_bytes: u64,
    /// Frames passed on.
    pub frames: u64,
    /// Samples sent.
    pub samples: u64,
    /// Frames missing by the frame counter.
    pub dropped_frames: u64,
    /// Records refused by the frame checks (clock, station order, counter).
    pub rejected_records: u64,
    /// Samples refused as implausible motion.
    pub implausible: u64,
    /// Hemisphere flips flagged.
    pub hemisphere_flips: u64,
    /// Samples the unit marked suspect (a runtime error letter).
    pub suspect: u64,
    /// Error records received while streaming.
    pub device_errors: u64,
    /// Frames per second over the last second of wall time.
    pub rate_hz: f64,
    /// Seconds since streaming started.
    pub elapsed_s: f64,
}

/// A running Liberty: samples arrive on [`Driver::events`].
pub struct Driver {
    info: UnitInfo,
    config: DriverConfig,
    events: Receiver<DriverEvent>,
    stats: Arc<Mutex<Stats>>,
    stop: Arc<AtomicBool>,
    commands: Sender<Vec<u8>>,
    thread: Option<JoinHandle<Box<dyn Transport>>>,
}

impl fmt::Debug for Driver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Driver")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

fn send(t: &mut dyn Transport, c: &Command) -> Result<(), TransportError> {
    t.write_all(&c.to_bytes())
}

/// Reads for `window`, or until `done` says the bytes so far are enough.
fn read_for(
    t: &mut dyn Transport,
    window: Duration,
    mut done: impl FnMut(&[u8]) -> bool,
) -> Result<Vec<u8>, TransportError> {
    let deadline = Instant::now() + window;
    let mut got = Vec::new();
    let mut buf = [0u8; 1024];
    loop {
        let now = Instant::now();
        if now >= deadline {
            return Ok(got);
        }
        let n = t.read(&mut buf, (deadline - now).min(Duration::from_millis(20)))?;
        got.extend_from_slice(&buf[..n]);
        if n == 0 && !got.is_empty() && done(&got) {
            return Ok(got);
        }
    }
}

/// Stops any stream, discards what is in flight (LIBERTY.md: `P`, `\r`, flush).
fn quiesce(t: &mut dyn Transport) -> Result<(), TransportError> {
    t.write_all(b"P\r")?;
    // Let the one last frame and anything in flight arrive, then drop it.
    let _ = read_for(t, Duration::from_millis(60), |_| false)?;
    t.clear_input()
}

fn binary_reply(bytes: &[u8], command: u8) -> Option<Result<Vec<u8>, (u8, Station, ErrorCode)>> {
    let mut d = Decoder::new();
    d.push(bytes);
    while let Some(e) = d.next_event().or_else(|| d.next_event_at_pause()) {
        match e {
            Event::Reply {
                command: c,
                payload,
                ..
            } if c == command => return Some(Ok(payload)),
            Event::Error {
                command: c,
                station,
                code,
            } if c == command => return Some(Err((c, station, code))),
            _ => {}
        }
    }
    None
}

/// Identifies the unit, accepting a binary or a text reply, with retries.
pub fn identify(
    t: &mut dyn Transport,
    attempts: u32,
    timeout: Duration,
) -> Result<WhoAmI, DriverError> {
    for _ in 0..attempts.max(1) {
        send(t, &Command::WhoAmI)?;
        let bytes = read_for(t, timeout, |b| {
            binary_reply(b, WHO_AM_I).is_some() || b.ends_with(b"\r\n")
        })?;
        if bytes.is_empty() {
            continue;
        }
        match binary_reply(&bytes, WHO_AM_I) {
            Some(Ok(payload)) => return Ok(record::parse_who_am_i(&payload)?),
            Some(Err(_)) => {}
            None => {
                if let Ok(w) = record::parse_who_am_i(&bytes) {
                    return Ok(w);
                }
            }
        }
        t.clear_input()?;
    }
    Err(DriverError::NoReply {
        what: "WhoAmI (^V)",
        attempts,
    })
}

/// Asks for the station maps in binary mode (sets `F1` first).
pub fn station_maps(
    t: &mut dyn Transport,
    attempts: u32,
    timeout: Duration,
) -> Result<StationMaps, DriverError> {
    send(t, &Command::SetFormat(Format::Binary))?;
    for _ in 0..attempts.max(1) {
        send(t, &Command::QueryStations)?;
        let bytes = read_for(t, timeout, |b| binary_reply(b, STATION_ENABLE).is_some())?;
        match binary_reply(&bytes, STATION_ENABLE) {
            Some(Ok(payload)) => return Ok(StationMaps::from_payload(&payload)?),
            Some(Err((_, station, code))) => {
                return Err(DriverError::Rejected {
                    command: "^U0".to_owned(),
                    station,
                    code,
                });
            }
            None => t.clear_input()?,
        }
    }
    Err(DriverError::NoReply {
        what: "station map (^U0)",
        attempts,
    })
}

/// Identifies the unit and reads its station maps, leaving it quiet in binary mode.
pub fn probe(t: &mut dyn Transport, config: &DriverConfig) -> Result<UnitInfo, DriverError> {
    quiesce(t)?;
    let who_am_i = identify(t, config.identify_attempts, config.reply_timeout)?;
    let maps = station_maps(t, config.identify_attempts, config.reply_timeout)?;
    Ok(UnitInfo { who_am_i, maps })
}

fn printable(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|&b| {
            if b.is_ascii_graphic() {
                char::from(b).to_string()
            } else {
                format!("^{}", char::from(b | 0x40))
            }
        })
        .collect::<String>()
        .replace("^M", "")
}

impl Driver {
    /// Brings the unit up (LIBERTY.md bring-up: stop, flush, identify, binary,
    /// station map, bandwidth check, units cm, output list, hemisphere, rate,
    /// pause, continuous) and starts the reader thread `liberty-reader`.
    pub fn start(
        mut transport: Box<dyn Transport>,
        config: DriverConfig,
    ) -> Result<Self, DriverError> {
        let info = probe(transport.as_mut(), &config)?;
        let stations = info.stations();
        if stations.is_empty() {
            return Err(DriverError::NoStations {
                detected: info.maps.detected,
                active: info.maps.active,
            });
        }
        let list = OutputList::capture();
        check_bandwidth(config.link, stations.len(), config.rate, &list)?;
        let setup = [
            Command::SetUnits(Units::Centimetres),
            Command::SetOutputList(Target::All, list.clone()),
            Command::SetHemisphere(Target::All, config.hemisphere),
            Command::SetRate(config.rate),
        ];
        for c in &setup {
            send(transport.as_mut(), c)?;
        }
        // Setters are silent unless refused: collect refusals during the pause.
        let bytes = read_for(transport.as_mut(), config.settle, |_| false)?;
        let mut d = Decoder::new();
        d.push(&bytes);
        while let Some(e) = d.next_event().or_else(|| d.next_event_at_pause()) {
            if let Event::Error {
                command,
                station,
                code,
            } = e
            {
                let sent = setup
                    .iter()
                    .map(Command::to_bytes)
                    .find(|b| b.first() == Some(&command))
                    .unwrap_or_else(|| vec![command]);
                return Err(DriverError::Rejected {
                    command: printable(&sent),
                    station,
                    code,
                });
            }
        }
        send(transport.as_mut(), &Command::Continuous)?;

        let (tx, events) = mpsc::channel();
        let (commands, command_rx) = mpsc::channel();
        let stats = Arc::new(Mutex::new(Stats::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let mut reader = Reader::new(
            &config,
            &stations,
            &list,
            tx,
            command_rx,
            stats.clone(),
            stop.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("liberty-reader".to_owned())
            .spawn(move || {
                reader.run(transport.as_mut());
                transport
            })
            .map_err(DriverError::Spawn)?;
        Ok(Self {
            info,
            config,
            events,
            stats,
            stop,
            commands,
            thread: Some(thread),
        })
    }

    /// What the bring-up learned.
    pub fn info(&self) -> &UnitInfo {
        &self.info
    }

    /// The configuration in use.
    pub fn config(&self) -> &DriverConfig {
        &self.config
    }

    /// The events: samples, flips, errors, silence, the disconnect.
    pub fn events(&self) -> &Receiver<DriverEvent> {
        &self.events
    }

    /// The live figures.
    pub fn stats(&self) -> Stats {
        *self.stats.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Sends a command while streaming (its reply or error arrives as an event).
    pub fn send(&self, command: &Command) {
        let _ = self.commands.send(command.to_bytes());
    }

    /// Collects the next `n` frames of samples (other events are dropped), or fewer
    /// when the stream falls silent for `quiet`, disconnects, or `limit` passes.
    /// A convenience for scripts and tests; live consumers read [`Driver::events`].
    pub fn frames(&self, n: usize, quiet: Duration, limit: Duration) -> Vec<Frame> {
        let deadline = Instant::now() + limit;
        let mut frames: Vec<Frame> = Vec::new();
        let mut current: Option<Frame> = None;
        while frames.len() < n {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            match self.events.recv_timeout(quiet.min(deadline - now)) {
                Ok(DriverEvent::Sample(s)) => {
                    if current.as_ref().is_some_and(|f| f.frame != s.frame) {
                        frames.extend(current.take());
                    }
                    current
                        .get_or_insert_with(|| Frame::new(s.frame, s.t_s))
                        .insert(s.station, s.pose, s.flag);
                }
                Ok(DriverEvent::Disconnected { .. }) | Err(_) => break,
                Ok(_) => {}
            }
        }
        if frames.len() < n {
            frames.extend(current);
        }
        frames
    }

    /// Whether the reader thread has ended (stopped, or the link went away).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Stops continuous output (`P`), delivers what is still in flight, ends the
    /// reader thread and hands back the link. The events channel stays readable.
    pub fn stop(&mut self) -> Option<Box<dyn Transport>> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok())
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// The decoding half of the driver, without a thread or a link: bytes in,
/// [`DriverEvent`]s out (samples in mm, flips, device errors, replies). The
/// driver's reader thread runs one; tests and tools can run one on any bytes.
#[derive(Debug, Clone)]
pub struct SamplePipeline {
    units: Units,
    rate_hz: u32,
    decoder: Decoder,
    assembler: Assembler,
    motion: Option<MotionCheck>,
    first_frame: Option<u64>,
    counts: Stats,
    window: VecDeque<Instant>,
}

impl SamplePipeline {
    /// A pipeline for these stations, all with one output list (it must hold the
    /// frame count, position and Euler angles), in these units, at this rate.
    pub fn new(
        stations: &[Station],
        list: &OutputList,
        units: Units,
        rate: Rate,
        plausibility: Option<Plausibility>,
    ) -> Self {
        let mut decoder = Decoder::new();
        for &s in stations {
            decoder.set_output_list(s, Some(list.clone()));
        }
        Self {
            units,
            rate_hz: rate.hz(),
            decoder,
            assembler: Assembler::new(rate.hz()),
            motion: plausibility.map(|p| MotionCheck::new(p, rate.hz())),
            first_frame: None,
            counts: Stats::default(),
            window: VecDeque::new(),
        }
    }

    /// Decodes received bytes; events for every frame completed by them.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<DriverEvent>) {
        self.decoder.push(bytes);
        while let Some(e) = self.decoder.next_event() {
            self.handle(e, out);
        }
    }

    /// The link paused: accept a complete record at the end, pass on the last frame.
    pub fn pause(&mut self, out: &mut Vec<DriverEvent>) {
        while let Some(e) = self
            .decoder
            .next_event()
            .or_else(|| self.decoder.next_event_at_pause())
        {
            self.handle(e, out);
        }
        if let Some(f) = self.assembler.flush() {
            self.deliver(&f, out);
        }
    }

    /// The figures so far (`rate_hz` over the last second of wall time, `elapsed_s` 0).
    pub fn stats(&self) -> Stats {
        let d = self.decoder.stats();
        let a = self.assembler.stats();
        Stats {
            bytes: d.bytes,
            records: d.records,
            resyncs: d.resyncs,
            skipped_bytes: d.skipped_bytes,
            frames: a.frames,
            dropped_frames: a.dropped_frames,
            rejected_records: a.rejected_records,
            rate_hz: self.window.len() as f64,
            ..self.counts
        }
    }

    fn handle(&mut self, event: Event, out: &mut Vec<DriverEvent>) {
        match event {
            Event::Data(r) => {
                if let Some(frame) = self.assembler.push(r) {
                    self.deliver(&frame, out);
                }
            }
            Event::Error {
                command,
                station,
                code,
            } => {
                self.counts.device_errors += 1;
                out.push(DriverEvent::DeviceError {
                    command,
                    station,
                    code,
                });
            }
            Event::Reply {
                command, payload, ..
            } => out.push(DriverEvent::Reply { command, payload }),
        }
    }

    fn deliver(&mut self, frame: &crate::frames::CheckedFrame, out: &mut Vec<DriverEvent>) {
        let first = *self.first_frame.get_or_insert(frame.frame);
        let t_s = frame.frame.saturating_sub(first) as f64 / f64::from(self.rate_hz);
        let mm = self.units.mm_per_unit();
        let now = Instant::now();
        self.window.push_back(now);
        while self
            .window
            .front()
            .is_some_and(|t| now.duration_since(*t) > Duration::from_secs(1))
        {
            self.window.pop_front();
        }
        for r in &frame.records {
            let (Some(p), Some(e)) = (r.values.position, r.values.euler_deg) else {
                continue;
            };
            let pose = Pose::from_liberty(
                Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) * mm,
                Euler::from_deg(f64::from(e[0]), f64::from(e[1]), f64::from(e[2])),
            );
            if let Some(m) = &mut self.motion {
                match m.check(r.station, frame.frame, &pose) {
                    Verdict::Implausible => {
                        self.counts.implausible += 1;
                        continue;
                    }
                    Verdict::HemisphereFlip => {
                        self.counts.hemisphere_flips += 1;
                        out.push(DriverEvent::HemisphereFlip {
                            station: r.station,
                            frame: frame.frame,
                        });
                    }
                    Verdict::Plausible => {}
                }
            }
            self.counts.suspect += u64::from(r.flag.is_some());
            self.counts.samples += 1;
            out.push(DriverEvent::Sample(Sample {
                frame: frame.frame,
                t_s,
                station: r.station,
                pose,
                flag: r.flag,
            }));
        }
    }
}

struct Reader {
    pipeline: SamplePipeline,
    silence_limit: Duration,
    tx: Sender<DriverEvent>,
    commands: Receiver<Vec<u8>>,
    shared: Arc<Mutex<Stats>>,
    stop: Arc<AtomicBool>,
    started: Instant,
    out: Vec<DriverEvent>,
}

impl Reader {
    fn new(
        config: &DriverConfig,
        stations: &[Station],
        list: &OutputList,
        tx: Sender<DriverEvent>,
        commands: Receiver<Vec<u8>>,
        shared: Arc<Mutex<Stats>>,
        stop: Arc<AtomicBool>,
    ) -> Self {
        Self {
            pipeline: SamplePipeline::new(
                stations,
                list,
                Units::Centimetres,
                config.rate,
                config.plausibility,
            ),
            silence_limit: config.silence_limit,
            tx,
            commands,
            shared,
            stop,
            started: Instant::now(),
            out: Vec::new(),
        }
    }

    fn emit(&mut self, e: DriverEvent) {
        let _ = self.tx.send(e);
    }

    fn flush_out(&mut self) {
        for e in self.out.drain(..) {
            let _ = self.tx.send(e);
        }
    }

    fn decode(&mut self, bytes: &[u8]) {
        self.pipeline.push(bytes, &mut self.out);
        self.flush_out();
    }

    fn pause(&mut self) {
        self.pipeline.pause(&mut self.out);
        self.flush_out();
    }

    fn publish(&mut self) {
        let mut stats = self.pipeline.stats();
        stats.elapsed_s = self.started.elapsed().as_secs_f64();
        *self.shared.lock().unwrap_or_else(PoisonError::into_inner) = stats;
    }

    fn run(&mut self, t: &mut dyn Transport) {
        let mut buf = vec![0u8; 16 * 1024];
        let mut last_byte = Instant::now();
        let mut silent = false;
        let mut last_publish = Instant::now();
        loop {
            if self.stop.load(Ordering::Relaxed) {
                // Stop the stream; the unit answers P with one last frame: take it.
                if t.write_all(b"P").is_ok() {
                    let deadline = Instant::now() + Duration::from_millis(100);
                    while Instant::now() < deadline {
                        match t.read(&mut buf, Duration::from_millis(20)) {
                            Ok(0) | Err(_) => break,
                            Ok(n) => self.decode(&buf[..n]),
                        }
                    }
                }
                self.pause();
                self.publish();
                return;
            }
            while let Ok(c) = self.commands.try_recv() {
                if let Err(e) = t.write_all(&c) {
                    self.disconnected(&e, last_byte);
                    return;
                }
            }
            match t.read(&mut buf, Duration::from_millis(10)) {
                Ok(0) => {
                    self.pause();
                    let since = last_byte.elapsed();
                    if !silent && since >= self.silence_limit {
                        silent = true;
                        self.emit(DriverEvent::Silent {
                            since_last_byte: since,
                        });
                    }
                }
                Ok(n) => {
                    last_byte = Instant::now();
                    if silent {
                        silent = false;
                        self.emit(DriverEvent::Resumed);
                    }
                    self.decode(&buf[..n]);
                }
                Err(e) => {
                    self.disconnected(&e, last_byte);
                    return;
                }
            }
            if last_publish.elapsed() >= Duration::from_millis(50) {
                self.publish();
                last_publish = Instant::now();
            }
        }
    }

    fn disconnected(&mut self, e: &TransportError, last_byte: Instant) {
        self.pause();
        self.publish();
        self.emit(DriverEvent::Disconnected {
            reason: e.to_string(),
            since_last_byte: last_byte.elapsed(),
        });
    }
}
