//! [`Driver`]: brings a Liberty from any state to continuous binary output
//! ([`crate::bringup`]: self-test, stop, binary, identify, every setting read
//! back), then decodes its records on a named background thread and sends
//! [`Sample`]s in millimetres over a channel, with live figures.

use crate::bringup::{self, BringUpError, Patience, Progress, Talk};
use crate::frames::{Assembler, CheckedFrame, MotionCheck, Plausibility, Verdict};
use crate::protocol::{Command, ErrorCode, OutputList, Rate, Units};
use crate::record::{Decoder, Event};
use crate::reply::{StationMaps, WhoAmI};
use crate::settings::{Settings, UnitSettings};
use crate::transport::{Transport, TransportError};
use phalanx_core::capture::DeviceSettings;
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, MAX_STATION, Sample, Station};
use std::collections::VecDeque;
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The share of a serial link's capacity a configuration may use.
pub const USABLE_SHARE: f64 = 0.9;

/// The kind of link to a Liberty, as a command line names it (`--link usb|rs232`):
/// with the baud rate of an RS-232 line it makes the [`Link`]. A `clap` value (feature
/// `clap`) for the CLI and the studio alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LinkKind {
    /// A unit on USB, a tty made for one, or a pseudo-terminal: no baud rate.
    #[default]
    Usb,
    /// An RS-232 serial line at `--baud`.
    Rs232,
}

impl LinkKind {
    /// The link of this kind; `baud` is used by an RS-232 line only.
    pub fn link(self, baud: u32) -> Link {
        match self {
            LinkKind::Usb => Link::Usb,
            LinkKind::Rs232 => Link::Rs232 { baud },
        }
    }
}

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
        advice.push(if list.contains(crate::protocol::Item::Distortion) {
            "or fewer output items (--distortion off drops 4 bytes a record)".to_owned()
        } else {
            "or fewer output items".to_owned()
        });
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
    /// The bring-up failed: the message names the setting and the fix.
    #[error(transparent)]
    BringUp(#[from] BringUpError),
    /// The reader thread could not be started.
    #[error("cannot start the reader thread: {0}")]
    Spawn(std::io::Error),
}

impl From<crate::driver::BandwidthError> for DriverError {
    fn from(e: crate::driver::BandwidthError) -> Self {
        DriverError::BringUp(BringUpError::Bandwidth(e))
    }
}

/// How to bring the unit up.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// The link, for the bandwidth check.
    pub link: Link,
    /// What the lab chose of the unit.
    pub settings: Settings,
    /// How patient the bring-up is.
    pub patience: Patience,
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
            settings: Settings::default(),
            patience: Patience::default(),
            silence_limit: Duration::from_millis(100),
            plausibility: Some(Plausibility::default()),
        }
    }
}

/// What the bring-up learned of the unit and left it at.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitInfo {
    /// The settings read back.
    pub settings: UnitSettings,
    /// The link as `session.json` names it: `usb`, `rs232` or `pty`.
    pub link: String,
}

impl UnitInfo {
    /// Stations detected and active: the ones that stream.
    pub fn stations(&self) -> Vec<Station> {
        self.settings.stations()
    }

    /// The unit's identification.
    pub fn who_am_i(&self) -> &WhoAmI {
        &self.settings.who_am_i
    }

    /// The station maps.
    pub fn maps(&self) -> StationMaps {
        self.settings.maps
    }

    /// `session.json`'s `device_settings`.
    pub fn device_settings(&self) -> DeviceSettings {
        self.settings.to_record(&self.link)
    }
}

/// The link's name in `session.json`: `rs232`, `pty` for a pseudo-terminal, else `usb`.
pub fn link_name(link: Link, transport: &str) -> &'static str {
    match link {
        Link::Rs232 { .. } => "rs232",
        Link::Usb if transport.starts_with("/dev/pts/") || transport.contains("pty") => "pty",
        Link::Usb => "usb",
    }
}

/// What the reader thread reports.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum DriverEvent {
    /// A receiver's pose, millimetres, transmitter frame.
    Sample(Sample),
    /// A station's distortion level (output item 11, 0 none, 1 minor, 2
    /// significant): sent before the first sample and whenever it changes; it
    /// holds for the station's samples until the next.
    Distortion {
        /// The station.
        station: Station,
        /// The frame from which it holds.
        frame: u64,
        /// 0, 1 or 2.
        level: u8,
    },
    /// A station's position jumped to its mirror image: a hemisphere flip.
    HemisphereFlip {
        /// The station.
        station: Station,
        /// The frame of the jump.
        frame: u64,
    },
    /// The unit sent an error response (a command refused while streaming).
    DeviceError {
        /// The initiating command byte.
        command: u8,
        /// The station (0: not applicable).
        station: Station,
        /// The error.
        code: ErrorCode,
        /// The unit's text.
        text: String,
    },
    /// A reply to a command sent while streaming.
    Reply {
        /// The initiating command byte.
        command: u8,
        /// The body.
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
    /// The highest distortion level of the last frame (output item 11), if reported.
    pub distortion: Option<u8>,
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
    commands: Sender<Command>,
    thread: Option<JoinHandle<Box<dyn Transport>>>,
}

impl fmt::Debug for Driver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Driver")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

/// Reads what the unit is at without changing it (beyond binary output and echo
/// off, which the driver needs to talk): what `device probe` shows.
pub fn probe(
    t: &mut dyn Transport,
    config: &DriverConfig,
    progress: &mut dyn FnMut(&Progress),
) -> Result<UnitInfo, DriverError> {
    let link = link_name(config.link, &t.name());
    let settings = bringup::probe(t, config.patience, progress)?;
    Ok(UnitInfo {
        settings,
        link: link.to_owned(),
    })
}

impl Driver {
    /// Brings the unit up ([`crate::bringup`]) and starts the reader thread
    /// `liberty-reader`.
    pub fn start(transport: Box<dyn Transport>, config: DriverConfig) -> Result<Self, DriverError> {
        Self::start_with_progress(transport, config, &mut |_| {})
    }

    /// [`Driver::start`], reporting each step of the bring-up as it happens.
    pub fn start_with_progress(
        mut transport: Box<dyn Transport>,
        config: DriverConfig,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Self, DriverError> {
        let link = link_name(config.link, &transport.name());
        let list = config.settings.output_list();
        let (settings, pace) = {
            let mut talk = Talk::new(transport.as_mut(), config.patience, progress);
            let found = bringup::contact(&mut talk)?;
            let settings = bringup::configure(&mut talk, found, &config.settings, config.link)?;
            bringup::reset_clock(&mut talk, &settings.stations(), &list, config.settings.rate)?;
            (settings, talk.pace())
        };
        let info = UnitInfo {
            settings,
            link: link.to_owned(),
        };

        let (tx, events) = mpsc::channel();
        let (commands, command_rx) = mpsc::channel();
        let stats = Arc::new(Mutex::new(Stats::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let mut reader = Reader::new(
            &config,
            &info.stations(),
            &list,
            tx,
            command_rx,
            stats.clone(),
            stop.clone(),
        );
        start_stream(
            transport.as_mut(),
            &mut reader,
            pace,
            &config,
            info.stations().len(),
            progress,
        )?;
        progress(&Progress::Streaming);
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

    /// What the bring-up learned and left the unit at.
    pub fn info(&self) -> &UnitInfo {
        &self.info
    }

    /// The configuration in use.
    pub fn config(&self) -> &DriverConfig {
        &self.config
    }

    /// The events: samples, distortion levels, flips, errors, silence, the disconnect.
    pub fn events(&self) -> &Receiver<DriverEvent> {
        &self.events
    }

    /// The live figures.
    pub fn stats(&self) -> Stats {
        *self.stats.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Sends a command while streaming (its reply or error arrives as an event).
    pub fn send(&self, command: &Command) {
        let _ = self.commands.send(command.clone());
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

/// How long continuous output may take to show: a reply timeout, and at least
/// ten sampling periods (a record of every station is then well on its way).
fn stream_bound(config: &DriverConfig) -> Duration {
    config.patience.reply.max(Duration::from_secs_f64(
        10.0 / f64::from(config.settings.rate.hz()),
    ))
}

/// `C` confirmed (p. 62): records must arrive within [`stream_bound`] of it;
/// otherwise the unit missed it (it may still have been busy with the command
/// before, a time the manual does not give) and `C` is sent again, with twice
/// the pause before it, up to twice the patience's attempts; then one line says
/// so. The records that came are the stream's first: they go to the reader.
fn start_stream(
    t: &mut dyn Transport,
    reader: &mut Reader,
    pace: bringup::Pace,
    config: &DriverConfig,
    stations: usize,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(), DriverError> {
    let bound = stream_bound(config);
    let attempts = config.patience.attempts.max(1) * 2;
    let mut gap = pace.gap;
    let mut last_sent = pace.last_sent;
    let mut buf = vec![0u8; 16 * 1024];
    for _ in 0..attempts {
        let due = last_sent.map_or_else(Instant::now, |l| l + gap);
        while Instant::now() < due {
            let wait = due
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(10));
            let n = t.read(&mut buf, wait)?;
            reader.decode(&buf[..n]);
        }
        t.write_all(&Command::Continuous.to_bytes())?;
        let sent = Instant::now();
        last_sent = Some(sent);
        while sent.elapsed() < bound {
            let n = t.read(&mut buf, Duration::from_millis(10))?;
            if n > 0
                && let Some((code, text)) = reader.decode_watching(&buf[..n], b'C')
            {
                return Err(DriverError::BringUp(BringUpError::Refused {
                    setting: "streaming",
                    command: Command::Continuous.printable(),
                    code,
                    text,
                    fix: "the unit does not stream continuously: power-cycle it and try again"
                        .to_owned(),
                }));
            }
            // A record of every station, or as many records: the stream runs.
            if reader.pipeline.stats().records >= stations.max(1) as u64 {
                return Ok(());
            }
        }
        progress(&Progress::StreamNotStarted {
            waited: sent.elapsed(),
        });
        gap = (gap * 2).clamp(bringup::FIRST_GAP, bringup::MAX_GAP);
        progress(&Progress::Slower { gap });
    }
    Err(DriverError::BringUp(BringUpError::NoStream {
        attempts,
        bound_ms: bound.as_millis(),
        gap_ms: gap.as_millis(),
    }))
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// The decoding half of the driver, without a thread or a link: bytes in,
/// [`DriverEvent`]s out (samples in mm, distortion levels, flips, device errors,
/// replies). The driver's reader thread runs one; tests and tools can run one on
/// any bytes.
#[derive(Debug, Clone)]
pub struct SamplePipeline {
    units: Units,
    rate_hz: u32,
    decoder: Decoder,
    assembler: Assembler,
    motion: Option<MotionCheck>,
    first_frame: Option<u64>,
    distortion: [Option<u8>; MAX_STATION as usize],
    held: VecDeque<Vec<Delivery>>,
    counts: Stats,
    window: VecDeque<Instant>,
}

impl SamplePipeline {
    /// A pipeline for these stations, all with one output list (it must hold the
    /// frame count, timestamp, position and Euler angles), in these units, at this
    /// rate. No reply is expected until [`SamplePipeline::expect_reply`].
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
        decoder.expect_replies(&[]);
        Self {
            units,
            rate_hz: rate.hz(),
            decoder,
            assembler: Assembler::new(rate.hz()),
            motion: plausibility.map(|p| MotionCheck::new(p, rate.hz())),
            first_frame: None,
            distortion: [None; MAX_STATION as usize],
            held: VecDeque::new(),
            counts: Stats::default(),
            window: VecDeque::new(),
        }
    }

    /// Accepts replies to this command from now on (a query sent while streaming).
    pub fn expect_reply(&mut self, command: &Command) {
        self.decoder.expect_reply(command.reply_byte());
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
                for frame in self.assembler.push(r) {
                    self.deliver(&frame, out);
                }
            }
            Event::Error(e) => {
                self.counts.device_errors += 1;
                out.push(DriverEvent::DeviceError {
                    command: e.command.unwrap_or(0),
                    station: e.station,
                    code: e.code,
                    text: e.text,
                });
            }
            Event::Reply(r) => out.push(DriverEvent::Reply {
                command: r.command,
                payload: r.body,
            }),
            Event::Text(_) => {}
        }
    }

    fn deliver(&mut self, frame: &CheckedFrame, out: &mut Vec<DriverEvent>) {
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
        let mut current = Vec::with_capacity(frame.records.len());
        for r in &frame.records {
            let (Some(p), Some(e)) = (r.values.position, r.values.euler_deg) else {
                continue;
            };
            let pose = Pose::from_liberty(
                Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) * mm,
                Euler::from_deg(f64::from(e[0]), f64::from(e[1]), f64::from(e[2])),
            );
            let verdict = self.motion.as_mut().map_or(Verdict::Plausible, |m| {
                m.check(r.station, frame.frame, &pose)
            });
            // The station's tentative poses held back: believed now, or refuted.
            let resolve = match verdict {
                Verdict::Plausible | Verdict::HemisphereFlip => Some(Belief::Believed),
                Verdict::Refutes => Some(Belief::Refuted),
                Verdict::Tentative | Verdict::Implausible => None,
            };
            if let Some(to) = resolve {
                for d in self.held.iter_mut().flatten() {
                    if d.sample.station == r.station && d.belief == Belief::Pending {
                        d.belief = to;
                    }
                }
            }
            if verdict == Verdict::Implausible {
                self.counts.implausible += 1;
                continue;
            }
            current.push(Delivery {
                sample: Sample {
                    frame: frame.frame,
                    t_s,
                    station: r.station,
                    pose,
                    flag: r.flag,
                },
                distortion: r.values.distortion.and_then(|d| u8::try_from(d).ok()),
                flip: verdict == Verdict::HemisphereFlip,
                belief: if matches!(verdict, Verdict::Tentative | Verdict::Refutes) {
                    Belief::Pending
                } else {
                    Belief::Believed
                },
            });
        }
        self.held.push_back(current);
        // A tentative pose left unresolved for long (its station stopped
        // reporting) is dropped, so that the frames after it are not held up.
        while self.held.len() > MAX_HELD_FRAMES {
            if let Some(front) = self.held.front_mut() {
                for d in front.iter_mut().filter(|d| d.belief == Belief::Pending) {
                    d.belief = Belief::Refuted;
                    if let Some(m) = &mut self.motion
                        && !m.confirmed(d.sample.station)
                    {
                        m.forget(d.sample.station);
                    }
                }
            }
            self.emit_front(out);
        }
        while self
            .held
            .front()
            .is_some_and(|f| f.iter().all(|d| d.belief != Belief::Pending))
        {
            self.emit_front(out);
        }
    }

    /// Emits the oldest frame held: its believed poses, without the refuted or
    /// the still tentative ones.
    fn emit_front(&mut self, out: &mut Vec<DriverEvent>) {
        let Some(frame) = self.held.pop_front() else {
            return;
        };
        let mut kept = Vec::with_capacity(frame.len());
        for d in frame {
            if d.belief == Belief::Believed {
                kept.push(d);
            } else {
                self.counts.implausible += 1;
            }
        }
        self.emit(kept, out);
    }

    fn emit(&mut self, frame: Vec<Delivery>, out: &mut Vec<DriverEvent>) {
        let mut worst: Option<u8> = None;
        for d in frame {
            let station = d.sample.station;
            if d.flip {
                self.counts.hemisphere_flips += 1;
                out.push(DriverEvent::HemisphereFlip {
                    station,
                    frame: d.sample.frame,
                });
            }
            if let Some(level) = d.distortion {
                worst = worst.max(Some(level));
                let slot = &mut self.distortion[usize::from(station - 1)];
                if *slot != Some(level) {
                    *slot = Some(level);
                    out.push(DriverEvent::Distortion {
                        station,
                        frame: d.sample.frame,
                        level,
                    });
                }
            }
            self.counts.suspect += u64::from(d.sample.flag.is_some());
            self.counts.samples += 1;
            out.push(DriverEvent::Sample(d.sample));
        }
        if worst.is_some() {
            self.counts.distortion = worst;
        }
    }

    /// The stream has ended: passes on the frames held back, without their
    /// poses still tentative.
    pub fn finish(&mut self, out: &mut Vec<DriverEvent>) {
        self.pause(out);
        while !self.held.is_empty() {
            self.emit_front(out);
        }
    }
}

/// How long output may go on after `P` before the unit is taken to have missed it.
const STOP_BOUND: Duration = Duration::from_millis(300);
/// Quiet on the link that shows a stream has stopped: many sampling periods
/// (4.2 ms at 240 Hz, 8.3 ms at 120 Hz).
const STOP_QUIET: Duration = Duration::from_millis(50);
/// How often `P` is sent before the driver hands the link back regardless.
const STOP_ATTEMPTS: u32 = 3;

/// Frames held back at most while a station's tentative poses wait.
const MAX_HELD_FRAMES: usize = 4;

/// Whether a pose is believed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Belief {
    Believed,
    /// Waiting for the poses after it.
    Pending,
    /// Contradicted by the poses after it.
    Refuted,
}

/// A sample on its way out, with what it carries.
#[derive(Debug, Clone)]
struct Delivery {
    sample: Sample,
    distortion: Option<u8>,
    flip: bool,
    belief: Belief,
}

struct Reader {
    pipeline: SamplePipeline,
    silence_limit: Duration,
    tx: Sender<DriverEvent>,
    commands: Receiver<Command>,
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
        commands: Receiver<Command>,
        shared: Arc<Mutex<Stats>>,
        stop: Arc<AtomicBool>,
    ) -> Self {
        Self {
            pipeline: SamplePipeline::new(
                stations,
                list,
                Units::Centimetres,
                config.settings.rate,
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

    /// [`Reader::decode`], returning the first error response to `command` (or
    /// to a command it does not name) among what the bytes held.
    fn decode_watching(&mut self, bytes: &[u8], command: u8) -> Option<(ErrorCode, String)> {
        self.pipeline.push(bytes, &mut self.out);
        let refused = self.out.iter().find_map(|e| match e {
            DriverEvent::DeviceError {
                command: c,
                code,
                text,
                ..
            } if *c == command || *c == 0 => Some((*code, text.clone())),
            _ => None,
        });
        self.flush_out();
        refused
    }

    fn pause(&mut self) {
        self.pipeline.pause(&mut self.out);
        self.flush_out();
    }

    fn finish(&mut self) {
        self.pipeline.finish(&mut self.out);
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
                self.stop_stream(t, &mut buf);
                self.finish();
                self.publish();
                return;
            }
            while let Ok(c) = self.commands.try_recv() {
                self.pipeline.expect_reply(&c);
                if let Err(e) = t.write_all(&c.to_bytes()) {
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

    /// Stops the stream (`P`, p. 62), confirmed: the unit answers `P` with one
    /// last frame, then falls quiet. Output still arriving [`STOP_BOUND`] after
    /// `P` means the unit missed it (busy with a command before): `P` again, up
    /// to [`STOP_ATTEMPTS`] times. What arrives is decoded and delivered.
    fn stop_stream(&mut self, t: &mut dyn Transport, buf: &mut [u8]) {
        for _ in 0..STOP_ATTEMPTS {
            if t.write_all(b"P").is_err() {
                return;
            }
            let sent = Instant::now();
            let mut last = sent;
            while sent.elapsed() < STOP_BOUND {
                match t.read(buf, Duration::from_millis(10)) {
                    Ok(0) => {
                        if last.elapsed() >= STOP_QUIET {
                            return;
                        }
                    }
                    Ok(n) => {
                        last = Instant::now();
                        self.decode(&buf[..n]);
                    }
                    Err(_) => return,
                }
            }
        }
    }

    fn disconnected(&mut self, e: &TransportError, last_byte: Instant) {
        self.finish();
        self.publish();
        self.emit(DriverEvent::Disconnected {
            reason: e.to_string(),
            since_last_byte: last_byte.elapsed(),
        });
    }
}
