//! Bring-up on a real unit (LIBERTY.md, "Bring-up"): wait through the
//! self-test, stop a unit left streaming, switch to binary, identify, then set
//! each setting and read it back.
//!
//! Nothing here waits a fixed time for the unit to be ready: a setter is
//! confirmed by asking for its value (setters answer nothing, p. 23), the
//! question is asked again when no answer comes, and a value read back that
//! differs is asked for again (the unit may still be busy with the setter) and
//! the setter sent again before the difference is an error. Every step is
//! reported to a progress callback, so the command line and the studio show a
//! countdown through the self-test and each setting as it is confirmed.

use crate::driver::{BandwidthError, Link, check_bandwidth};
use crate::protocol::{
    ClockReset, Command, ErrorCode, Format, OutputList, RESET_ALIGNMENT, Rate, Target, UNBORESIGHT,
    Units, printable,
};
use crate::record::{DataRecord, Decoder, DeviceError, Event, RecordError, Reply};
use crate::reply::{self, StationMaps, WhoAmI};
use crate::settings::{Hemisphere, Settings, UnitSettings, filter_in_order};
use crate::transport::{Transport, TransportError};
use phalanx_core::sample::Station;
use std::collections::VecDeque;
use std::fmt;
use std::time::{Duration, Instant};

/// How patient the bring-up is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Patience {
    /// How long a unit may stay silent before it is given up on: its self-test
    /// takes 5-10 s, and one still blinking red after 20 s has failed (p. 79).
    pub self_test: Duration,
    /// How long to wait for one answer.
    pub reply: Duration,
    /// How often a question is asked again before the unit is said not to answer.
    pub attempts: u32,
}

impl Default for Patience {
    fn default() -> Self {
        Self {
            self_test: Duration::from_secs(20),
            reply: Duration::from_millis(500),
            attempts: 5,
        }
    }
}

/// A step of the bring-up, as it happens.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Progress {
    /// Waiting for the unit's first answer (its self-test, p. 86).
    SelfTest {
        /// Seconds left before the unit is given up on.
        left_s: f64,
    },
    /// The unit said `LIBERTY Ready!` (RS-232, p. 86).
    Ready,
    /// The unit answered, in this format, after this long.
    Answered {
        /// Binary or ASCII.
        format: Format,
        /// Seconds since the bring-up began.
        after_s: f64,
    },
    /// Output still arrived after `P`: a unit left streaming by another program.
    StoppedStream {
        /// Bytes drained.
        bytes: usize,
    },
    /// The unit's WhoAmI.
    Identified {
        /// Its first line.
        model: String,
    },
    /// A setting sent.
    Setting {
        /// The setting's name.
        name: &'static str,
        /// The command, as a person reads it.
        command: String,
    },
    /// A setting read back as wanted.
    Confirmed {
        /// The setting's name.
        name: &'static str,
        /// The value read back.
        value: String,
    },
    /// A read-back that will be tried again.
    Retry {
        /// The setting's name.
        name: &'static str,
        /// Why.
        why: String,
    },
    /// A setting the unit does not support, left as it is.
    Skipped {
        /// The setting's name.
        name: &'static str,
        /// Why.
        why: String,
    },
    /// Continuous output requested.
    Streaming,
    /// The unit missed a command sent soon after another (it was still busy with
    /// that one, a time the manual does not give): commands are spaced this far
    /// apart from now on.
    Slower {
        /// The time left between two commands.
        gap: Duration,
    },
    /// Continuous output was asked for, but no record came within the bound.
    StreamNotStarted {
        /// How long the driver waited.
        waited: Duration,
    },
}

impl fmt::Display for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Progress::SelfTest { left_s } => write!(
                f,
                "waiting for the unit (self-test after power-on): {left_s:.0} s left"
            ),
            Progress::Ready => f.write_str("the unit says LIBERTY Ready!"),
            Progress::Answered { format, after_s } => write!(
                f,
                "the unit answers ({} output) after {after_s:.1} s",
                match format {
                    Format::Ascii => "ASCII",
                    Format::Binary => "binary",
                }
            ),
            Progress::StoppedStream { bytes } => {
                write!(f, "stopped output left running ({bytes} bytes drained)")
            }
            Progress::Identified { model } => write!(f, "identified: {model}"),
            Progress::Setting { name, command } => write!(f, "{name}: sending {command}"),
            Progress::Confirmed { name, value } => write!(f, "{name}: {value} (read back)"),
            Progress::Retry { name, why } => write!(f, "{name}: {why}, sending it again"),
            Progress::Skipped { name, why } => write!(f, "{name}: {why}, left as it is"),
            Progress::Streaming => f.write_str("streaming"),
            Progress::Slower { gap } => write!(
                f,
                "the unit missed a command sent right after another: {} ms between commands from now on",
                gap.as_millis()
            ),
            Progress::StreamNotStarted { waited } => write!(
                f,
                "no record within {} ms of C, sending C again",
                waited.as_millis()
            ),
        }
    }
}

/// Why the unit could not be brought up.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BringUpError {
    /// The link failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Nothing answered.
    #[error(
        "no answer from the unit after {waited_s:.0} s: it is off, still self-testing (a red light \
         still blinking after 20 s means the self-test failed, p. 79), on another port, or at \
         another baud rate (--baud 38400, 57600 or 115200)"
    )]
    SelfTest {
        /// Seconds waited.
        waited_s: f64,
    },
    /// A question went unanswered.
    #[error("{setting}: no answer to {command} after {attempts} attempts; {fix}")]
    NoReply {
        /// What was asked.
        setting: &'static str,
        /// The question, as a person reads it.
        command: String,
        /// Attempts made.
        attempts: u32,
        /// What to do.
        fix: String,
    },
    /// The unit refused a command.
    #[error("{setting}: the unit refused {command} with {code} (\"{text}\"); {fix}")]
    Refused {
        /// The setting.
        setting: &'static str,
        /// The command, as a person reads it.
        command: String,
        /// The error code.
        code: ErrorCode,
        /// The unit's text.
        text: String,
        /// What to do.
        fix: String,
    },
    /// A setting read back differently from what was set.
    #[error("{setting}: sent {sent} but the unit reads back {read_back}; {fix}")]
    Mismatch {
        /// The setting.
        setting: &'static str,
        /// What was sent.
        sent: String,
        /// What the unit says.
        read_back: String,
        /// What to do.
        fix: String,
    },
    /// An answer that cannot be read.
    #[error("{setting}: {source}")]
    BadReply {
        /// The setting.
        setting: &'static str,
        /// Why.
        #[source]
        source: RecordError,
    },
    /// The link cannot carry the configuration.
    #[error(transparent)]
    Bandwidth(#[from] BandwidthError),
    /// Continuous output was asked for and never came.
    #[error(
        "streaming: the unit sent no record within {bound_ms} ms of C, sent {attempts} times          ({gap_ms} ms after the command before); it answers questions but does not stream:          power-cycle it and try again"
    )]
    NoStream {
        /// How often `C` was sent.
        attempts: u32,
        /// How long a record was waited for after each, ms.
        bound_ms: u128,
        /// The pause left before each `C`, ms.
        gap_ms: u128,
    },
    /// No station is both detected and active.
    #[error(
        "stations: no receiver is plugged in and enabled (detected {detected:#06x}, active \
         {active:#06x}); plug a receiver in, or enable its station (^U)"
    )]
    NoStations {
        /// Detected map.
        detected: u16,
        /// Active map.
        active: u16,
    },
}

enum Answer<T> {
    Value(T),
    Refused(DeviceError),
    Timeout(Option<RecordError>),
}

/// A conversation with a unit during bring-up.
pub(crate) struct Talk<'a> {
    t: &'a mut dyn Transport,
    decoder: Decoder,
    events: VecDeque<Event>,
    patience: Patience,
    progress: &'a mut dyn FnMut(&Progress),
    buf: Vec<u8>,
    /// Commands sent without an answer to confirm them (`^B`, `^R`): an error
    /// response for one of them is a refusal of it.
    unconfirmed: Vec<(u8, &'static str, String)>,
    /// `LIBERTY Ready!` was heard.
    ready: bool,
    /// The pause left between two commands: none until the unit is seen to miss
    /// one sent right after another ([`Talk::slower`]).
    pub(crate) gap: Duration,
    /// When the last command was sent.
    last_sent: Option<Instant>,
}

/// The longest pause left between two commands: a unit that misses commands a
/// second apart is not busy, it is not listening.
pub const MAX_GAP: Duration = Duration::from_secs(1);
/// The first pause left once a unit is seen to miss a command; it doubles each
/// time the unit misses one again.
pub const FIRST_GAP: Duration = Duration::from_millis(20);

impl<'a> Talk<'a> {
    pub(crate) fn new(
        t: &'a mut dyn Transport,
        patience: Patience,
        progress: &'a mut dyn FnMut(&Progress),
    ) -> Self {
        Self {
            t,
            decoder: Decoder::auto(),
            events: VecDeque::new(),
            patience,
            progress,
            buf: vec![0u8; 4096],
            unconfirmed: Vec::new(),
            ready: false,
            gap: Duration::ZERO,
            last_sent: None,
        }
    }

    /// The unit missed a command: leave twice the time between two commands
    /// (at least [`FIRST_GAP`], at most [`MAX_GAP`]).
    pub(crate) fn slower(&mut self) {
        let gap = (self.gap * 2).clamp(FIRST_GAP, MAX_GAP);
        if gap != self.gap {
            self.gap = gap;
            self.report(&Progress::Slower { gap });
        }
    }

    /// Whether the last command went out soon after the one before it (within a
    /// reply timeout): if it was missed, the unit may have been busy.
    fn sent_soon_after(&self, before: Option<Instant>) -> bool {
        match (before, self.last_sent) {
            (Some(a), Some(b)) => b.duration_since(a) < self.patience.reply,
            _ => false,
        }
    }

    /// Writes bytes to the unit once [`Talk::gap`] has passed since the last
    /// command, reading (and keeping) what arrives meanwhile.
    pub(crate) fn write_paced(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        if let Some(last) = self.last_sent {
            let due = last + self.gap;
            loop {
                let now = Instant::now();
                if now >= due {
                    break;
                }
                self.fill((due - now).min(Duration::from_millis(20)))?;
            }
        }
        self.t.write_all(bytes)?;
        self.last_sent = Some(Instant::now());
        Ok(())
    }

    fn report(&mut self, p: &Progress) {
        (self.progress)(p);
    }

    pub(crate) fn send(&mut self, c: &Command) -> Result<(), TransportError> {
        self.write_paced(&c.to_bytes())
    }

    /// Reads once, waiting at most `wait`; decodes what came. Returns the bytes read.
    fn fill(&mut self, wait: Duration) -> Result<usize, TransportError> {
        let n = self.t.read(&mut self.buf, wait)?;
        let before = self.events.len();
        if n > 0 {
            let (buf, decoder) = (&self.buf[..n], &mut self.decoder);
            decoder.push(buf);
            while let Some(e) = self.decoder.next_event() {
                self.events.push_back(e);
            }
        } else {
            while let Some(e) = self.decoder.next_event_at_pause() {
                self.events.push_back(e);
            }
        }
        let ready = self
            .events
            .range(before..)
            .any(|e| matches!(e, Event::Text(t) if t.contains("Ready")));
        if ready && !self.ready {
            self.ready = true;
            self.report(&Progress::Ready);
        }
        Ok(n)
    }

    /// Reads until the link has been quiet for `quiet` (at most `limit`); the bytes read.
    fn drain(&mut self, quiet: Duration, limit: Duration) -> Result<usize, TransportError> {
        let start = Instant::now();
        let mut last = Instant::now();
        let mut total = 0;
        while start.elapsed() < limit && last.elapsed() < quiet {
            let n = self.fill(Duration::from_millis(10))?;
            if n > 0 {
                last = Instant::now();
                total += n;
            }
        }
        Ok(total)
    }

    /// Waits up to one reply timeout for the reply of `code` (of `station`, when
    /// the unit names one) that `parse` reads.
    fn wait_for<T>(
        &mut self,
        code: u8,
        station: Option<Station>,
        parse: &dyn Fn(&Reply) -> Result<T, RecordError>,
    ) -> Result<Answer<T>, TransportError> {
        let deadline = Instant::now() + self.patience.reply;
        let mut bad = None;
        loop {
            while let Some(e) = self.events.pop_front() {
                match e {
                    Event::Reply(r) if r.command == code => {
                        if let Some(s) = station
                            && r.station != 0
                            && r.station != s
                        {
                            continue;
                        }
                        match parse(&r) {
                            Ok(v) => return Ok(Answer::Value(v)),
                            // An echo of a setter, or a damaged reply: keep waiting.
                            Err(e) => bad = Some(e),
                        }
                    }
                    Event::Error(e) if e.command.is_none_or(|c| c == code) => {
                        return Ok(Answer::Refused(e));
                    }
                    Event::Error(e) => {
                        // A command without a question to confirm it (`^R`, `^B`) that
                        // the unit does not take: it cannot hold what it does not take.
                        if let Some((_, name, command)) = self
                            .unconfirmed
                            .iter()
                            .find(|(c, ..)| Some(*c) == e.command)
                            .cloned()
                        {
                            self.report(&Progress::Skipped {
                                name,
                                why: format!(
                                    "the unit refused {command} with {} ({})",
                                    e.code, e.text
                                ),
                            });
                        }
                    }
                    _ => {}
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(Answer::Timeout(bad));
            }
            self.fill((deadline - now).min(Duration::from_millis(20)))?;
        }
    }

    /// Asks a question until it is answered.
    pub(crate) fn query<T>(
        &mut self,
        setting: &'static str,
        question: &Command,
        station: Option<Station>,
        parse: &dyn Fn(&Reply) -> Result<T, RecordError>,
        fix: &str,
    ) -> Result<T, BringUpError> {
        let code = question.reply_byte();
        let mut bad = None;
        for _ in 0..self.patience.attempts.max(1) {
            let before = self.last_sent;
            self.send(question)?;
            match self.wait_for(code, station, parse)? {
                Answer::Value(v) => return Ok(v),
                Answer::Refused(e) => {
                    return Err(BringUpError::Refused {
                        setting,
                        command: question.printable(),
                        code: e.code,
                        text: e.text,
                        fix: fix.to_owned(),
                    });
                }
                Answer::Timeout(b) => {
                    if self.sent_soon_after(before) {
                        self.slower();
                    }
                    bad = b.or(bad);
                }
            }
        }
        if let Some(source) = bad {
            return Err(BringUpError::BadReply { setting, source });
        }
        Err(BringUpError::NoReply {
            setting,
            command: question.printable(),
            attempts: self.patience.attempts.max(1),
            fix: fix.to_owned(),
        })
    }

    /// Sends a setter and reads it back until `accept` is satisfied; asks again,
    /// then sends the setter again, before a difference is an error.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn set<T>(
        &mut self,
        setting: &'static str,
        setter: &Command,
        question: &Command,
        station: Option<Station>,
        parse: &dyn Fn(&Reply) -> Result<T, RecordError>,
        accept: &dyn Fn(&T) -> bool,
        show: &dyn Fn(&T) -> String,
        fix: &str,
    ) -> Result<T, BringUpError> {
        let refused = |e: DeviceError| BringUpError::Refused {
            setting,
            command: setter.printable(),
            code: e.code,
            text: e.text,
            fix: fix.to_owned(),
        };
        let code = question.reply_byte();
        let mut last: Option<T> = None;
        let attempts = self.patience.attempts.max(1) * 2;
        // Every setter here is idempotent: each attempt sends it again, then asks.
        // A value read back unchanged, or no answer, means the unit missed the
        // setter or the question (it may have been busy with the command before):
        // the next attempt leaves more time between commands.
        for attempt in 0..attempts {
            if attempt == 0 {
                self.report(&Progress::Setting {
                    name: setting,
                    command: setter.printable(),
                });
            }
            self.send(setter)?;
            self.send(question)?;
            match self.wait_for(code, station, parse)? {
                Answer::Value(v) if accept(&v) => {
                    self.report(&Progress::Confirmed {
                        name: setting,
                        value: show(&v),
                    });
                    self.unconfirmed.clear();
                    return Ok(v);
                }
                Answer::Value(v) => {
                    self.report(&Progress::Retry {
                        name: setting,
                        why: format!("read back {}", show(&v)),
                    });
                    last = Some(v);
                    self.slower();
                }
                Answer::Refused(e) => return Err(refused(e)),
                Answer::Timeout(_) => self.slower(),
            }
        }
        Err(match last {
            Some(v) => BringUpError::Mismatch {
                setting,
                sent: setter.printable(),
                read_back: show(&v),
                fix: fix.to_owned(),
            },
            None => BringUpError::NoReply {
                setting,
                command: question.printable(),
                attempts,
                fix: fix.to_owned(),
            },
        })
    }

    /// Waits through the self-test and stops a unit left streaming; the format
    /// the unit answers in.
    pub(crate) fn wake(&mut self) -> Result<Format, BringUpError> {
        let start = Instant::now();
        let limit = self.patience.self_test;
        let mut attempt = 0u32;
        loop {
            let attempt_start = Instant::now();
            let elapsed = start.elapsed();
            if elapsed > limit {
                return Err(BringUpError::SelfTest {
                    waited_s: elapsed.as_secs_f64(),
                });
            }
            if attempt > 0 {
                self.report(&Progress::SelfTest {
                    left_s: limit.saturating_sub(elapsed).as_secs_f64(),
                });
            }
            attempt += 1;
            // A CR ends whatever half a line the unit holds; `P` stops continuous
            // output (p. 62) and answers one frame; what is in flight is drained.
            self.write_paced(b"\rP")?;
            let drained = self.drain(Duration::from_millis(100), Duration::from_secs(2))?;
            self.events.retain(|e| matches!(e, Event::Reply(_)));
            if drained > 600 {
                self.report(&Progress::StoppedStream { bytes: drained });
            }
            let before = self.last_sent;
            self.send(&Command::QueryFormat)?;
            match self.wait_for(b'F', None, &format_of)? {
                Answer::Value(format) => {
                    self.report(&Progress::Answered {
                        format,
                        after_s: start.elapsed().as_secs_f64(),
                    });
                    return Ok(format);
                }
                // The unit is up, but objects to something in flight: ask again.
                Answer::Refused(_) => {}
                // It answered `P` but not the question right behind it: still busy
                // with `P`. (A unit that answered nothing is self-testing.)
                Answer::Timeout(_) => {
                    if drained > 0 && self.sent_soon_after(before) {
                        self.slower();
                    }
                }
            }
            // Nothing heard: ask again a second after the last time, sooner when
            // the unit says it is ready.
            let was_ready = self.ready;
            while drained == 0
                && self.ready == was_ready
                && attempt_start.elapsed() < Duration::from_secs(1)
            {
                self.fill(Duration::from_millis(20))?;
            }
            self.events.clear();
        }
    }
}

fn format_of(r: &Reply) -> Result<Format, RecordError> {
    match reply::int(r)? {
        0 => Ok(Format::Ascii),
        1 => Ok(Format::Binary),
        other => Err(RecordError::BadReply {
            command: "F".into(),
            reason: format!("format {other} is neither 0 nor 1"),
            got: String::new(),
        }),
    }
}

fn is_one_of<T: PartialEq>(want: T) -> impl Fn(&T) -> bool {
    move |v| *v == want
}

fn close(a: &[f32], b: &[f64], tol: f64) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (f64::from(*x) - y).abs() <= tol)
}

fn join(v: &[f32]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn list_matches(got: &[i64], want: &[u8]) -> bool {
    got.len() >= want.len()
        && got.iter().zip(want).all(|(g, w)| *g == i64::from(*w))
        && got[want.len()..].iter().all(|g| *g == 0)
}

const FIX_FORMAT: &str = "another program may hold the port, or the unit is not a Liberty; \
                          power-cycle it and try again";
const FIX_FACTORY: &str = "restore its factory configuration (^W0 then ^Y, p. 73) and try again";

/// The first part of every bring-up: awake, binary, echo off, identified, its stations.
pub(crate) struct Found {
    pub format: Format,
    pub echo: Option<bool>,
    pub who_am_i: WhoAmI,
    pub maps: StationMaps,
}

pub(crate) fn contact(talk: &mut Talk<'_>) -> Result<Found, BringUpError> {
    let format = talk.wake()?;
    if format != Format::Binary {
        talk.set(
            "format",
            &Command::SetFormat(Format::Binary),
            &Command::QueryFormat,
            None,
            &format_of,
            &is_one_of(Format::Binary),
            &|f| format!("{f:?}").to_ascii_lowercase(),
            FIX_FORMAT,
        )?;
    }
    let echo_of = |r: &Reply| reply::int(r).map(|v| v != 0);
    // Echo mode (p. 50) would answer every setter: a unit left with it on is set off.
    let echo = match talk.query("echo", &Command::QueryEcho, None, &echo_of, FIX_FACTORY) {
        Ok(true) => {
            talk.set(
                "echo",
                &Command::SetEcho(false),
                &Command::QueryEcho,
                None,
                &echo_of,
                &is_one_of(false),
                &|e| if *e { "on" } else { "off" }.to_owned(),
                FIX_FACTORY,
            )?;
            Some(true)
        }
        Ok(false) => Some(false),
        Err(BringUpError::Refused { .. } | BringUpError::NoReply { .. }) => {
            talk.report(&Progress::Skipped {
                name: "echo",
                why: "no answer to ^E".to_owned(),
            });
            None
        }
        Err(e) => return Err(e),
    };
    let who_am_i = talk.query(
        "identification",
        &Command::WhoAmI,
        None,
        &WhoAmI::parse,
        FIX_FORMAT,
    )?;
    talk.report(&Progress::Identified {
        model: who_am_i.model.clone(),
    });
    let maps = talk.query(
        "stations",
        &Command::QueryStations,
        None,
        &StationMaps::parse,
        FIX_FACTORY,
    )?;
    Ok(Found {
        format,
        echo,
        who_am_i,
        maps,
    })
}

/// Reads what the unit is at now, changing nothing but the format and echo.
pub(crate) fn read_settings(
    talk: &mut Talk<'_>,
    found: Found,
) -> Result<UnitSettings, BringUpError> {
    let stations = found.maps.streaming_stations();
    let units = match talk.query(
        "units",
        &Command::QueryUnits,
        None,
        &reply::int,
        FIX_FACTORY,
    )? {
        1 => Units::Centimetres,
        _ => Units::Inches,
    };
    let rate = talk.query("rate", &Command::QueryRate, None, &reply::int, FIX_FACTORY)?;
    let rate = Rate::from_code(i64::from(rate)).unwrap_or_default();
    let mut output_lists = Vec::new();
    let mut hemispheres = Vec::new();
    for &s in &stations {
        let list = talk.query(
            "output list",
            &Command::QueryOutputList(s),
            Some(s),
            &reply::output_list,
            FIX_FACTORY,
        )?;
        output_lists.push((s, list));
        let h = talk.query(
            "hemisphere",
            &Command::QueryHemisphere(s),
            Some(s),
            &|r| reply::floats(r, 3),
            FIX_FACTORY,
        )?;
        hemispheres.push((s, [h[0], h[1], h[2]]));
    }
    let filter = |r: &Reply| reply::floats(r, 4).map(|v| filter_in_order([v[0], v[1], v[2], v[3]]));
    let position_filter = talk.query(
        "position filter",
        &Command::QueryPositionFilter,
        None,
        &filter,
        FIX_FACTORY,
    )?;
    let attitude_filter = talk.query(
        "attitude filter",
        &Command::QueryAttitudeFilter,
        None,
        &filter,
        FIX_FACTORY,
    )?;
    let usb_buffering = talk
        .query(
            "USB buffering",
            &Command::QueryUsbBuffering,
            None,
            &|r| reply::int(r).map(|v| v != 0),
            FIX_FACTORY,
        )
        .ok();
    Ok(UnitSettings {
        who_am_i: found.who_am_i,
        maps: found.maps,
        format: found.format,
        echo: found.echo,
        units,
        rate,
        output_lists,
        hemispheres,
        tracking: false,
        position_filter,
        attitude_filter,
        usb_buffering,
    })
}

/// Sets every setting the driver needs and reads each back.
#[allow(clippy::too_many_lines)]
pub(crate) fn configure(
    talk: &mut Talk<'_>,
    found: Found,
    settings: &Settings,
    link: Link,
) -> Result<UnitSettings, BringUpError> {
    let stations = found.maps.streaming_stations();
    if stations.is_empty() {
        return Err(BringUpError::NoStations {
            detected: found.maps.detected,
            active: found.maps.active,
        });
    }
    let list = settings.output_list();
    check_bandwidth(link, stations.len(), settings.rate, &list)?;

    talk.set(
        "units",
        &Command::SetUnits(Units::Centimetres),
        &Command::QueryUnits,
        None,
        &reply::int,
        &is_one_of(1),
        &|v| if *v == 1 { "cm" } else { "inches" }.to_owned(),
        FIX_FACTORY,
    )?;
    let rate_code = i32::from(settings.rate.code());
    talk.set(
        "rate",
        &Command::SetRate(settings.rate),
        &Command::QueryRate,
        None,
        &reply::int,
        &is_one_of(rate_code),
        &|v| match v {
            3 => "120 Hz".to_owned(),
            4 => "240 Hz".to_owned(),
            other => format!("code {other}"),
        },
        "choose --rate 120 or 240 (R3/R4, p. 41)",
    )?;
    let codes = list.codes();
    let fix_list = if settings.distortion {
        "the unit refuses the output list: try without the distortion item (--distortion off)"
    } else {
        FIX_FACTORY
    };
    let mut output_lists = Vec::new();
    for &s in &stations {
        let got = talk.set(
            "output list",
            &Command::SetOutputList(Target::All, list.clone()),
            &Command::QueryOutputList(s),
            Some(s),
            &reply::output_list,
            &|v: &Vec<i64>| list_matches(v, &codes),
            &|v: &Vec<i64>| format!("station {s}: {v:?}"),
            fix_list,
        )?;
        output_lists.push((s, got));
    }
    let zenith = settings.hemisphere.vector();
    let tracking = settings.hemisphere == Hemisphere::Tracking;
    let direction = |h: &Vec<f32>| -> bool {
        if tracking {
            // The unit reports the vector it tracks from, not the zero that asked for it.
            return h.iter().all(|x| x.is_finite());
        }
        let n = zenith.iter().map(|v| v * v).sum::<f64>().sqrt();
        let m = h.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>().sqrt();
        let dot: f64 = h.iter().zip(zenith).map(|(a, b)| f64::from(*a) * b).sum();
        n > 0.0 && m > 0.0 && dot / (n * m) > 0.9999
    };
    let mut hemispheres = Vec::new();
    for &s in &stations {
        let h = talk.set(
            "hemisphere",
            &Command::SetHemisphere(Target::All, zenith),
            &Command::QueryHemisphere(s),
            Some(s),
            &|r| reply::floats(r, 3),
            &direction,
            &|v| format!("station {s}: {}", join(v)),
            "give a zenith such as +x, -x, +z or tracking (--hemisphere, p. 33)",
        )?;
        hemispheres.push((s, [h[0], h[1], h[2]]));
    }
    let filter = settings.filter();
    let filter_of =
        |r: &Reply| reply::floats(r, 4).map(|v| filter_in_order([v[0], v[1], v[2], v[3]]));
    let filter_ok = |v: &[f32; 4]| close(v, &filter, 1e-3);
    let show_filter = |v: &[f32; 4]| join(v);
    let position_filter = talk.set(
        "position filter",
        &Command::PositionFilter(filter),
        &Command::QueryPositionFilter,
        None,
        &filter_of,
        &filter_ok,
        &show_filter,
        "choose --filters on or off (X, p. 44)",
    )?;
    let attitude_filter = talk.set(
        "attitude filter",
        &Command::AttitudeFilter(filter),
        &Command::QueryAttitudeFilter,
        None,
        &filter_of,
        &filter_ok,
        &show_filter,
        "choose --filters on or off (Y, p. 46)",
    )?;
    let on = settings.usb_buffering;
    let usb_buffering = match talk.set(
        "USB buffering",
        &Command::SetUsbBuffering(on),
        &Command::QueryUsbBuffering,
        None,
        &|r| reply::int(r).map(|v| v != 0),
        &is_one_of(on),
        &|v| if *v { "on" } else { "off" }.to_owned(),
        "choose --usb-buffering on or off (@B, p. 59)",
    ) {
        Ok(v) => Some(v),
        // The unit's default is on: a unit that does not take @B (RS-232 only
        // buffers on the host, p. 59) is fine as it is unless off was asked for.
        Err(BringUpError::Refused { text, .. }) if on || matches!(link, Link::Rs232 { .. }) => {
            talk.report(&Progress::Skipped {
                name: "USB buffering",
                why: format!("the unit refused @B ({text})"),
            });
            None
        }
        Err(e) => return Err(e),
    };
    // A saved configuration may hold an alignment, a boresight or a mounting
    // frame (pp. 24, 26, 31): the transmitter frame again, for every station.
    for &s in &stations {
        for (code, name, c) in [
            (
                RESET_ALIGNMENT,
                "alignment",
                Command::ResetAlignment(Target::One(s)),
            ),
            (
                UNBORESIGHT,
                "boresight",
                Command::Unboresight(Target::One(s)),
            ),
        ] {
            talk.send(&c)?;
            talk.unconfirmed.push((code, name, c.printable()));
        }
    }
    match talk.set(
        "mounting frame",
        &Command::SetMountingFrame([0.0; 3]),
        &Command::QueryMountingFrame,
        None,
        &|r| reply::floats(r, 3),
        &|v| close(v, &[0.0; 3], 1e-4),
        &|v| join(v),
        FIX_FACTORY,
    ) {
        Ok(_) => {}
        // A unit without a mounting frame command cannot hold a mounting frame.
        Err(BringUpError::Refused {
            command,
            code,
            text,
            ..
        }) => {
            talk.report(&Progress::Skipped {
                name: "mounting frame",
                why: format!("the unit refused {command} with {code} ({text})"),
            });
        }
        Err(e) => return Err(e),
    }
    talk.unconfirmed.clear();
    Ok(UnitSettings {
        who_am_i: found.who_am_i,
        maps: found.maps,
        format: Format::Binary,
        // Turned off if it was on.
        echo: found.echo.map(|_| false),
        units: Units::Centimetres,
        rate: settings.rate,
        output_lists,
        hemispheres,
        tracking,
        position_filter,
        attitude_filter,
        usb_buffering,
    })
}

/// When the last command went out and the pause the unit needs between two:
/// what the driver keeps to when it starts the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Pace {
    pub gap: Duration,
    pub last_sent: Option<Instant>,
}

impl Talk<'_> {
    /// Where the conversation left the pacing.
    pub(crate) fn pace(&self) -> Pace {
        Pace {
            gap: self.gap,
            last_sent: self.last_sent,
        }
    }

    /// Waits up to one reply timeout for a single record (`P`) of any station.
    fn wait_for_single(&mut self) -> Result<Option<DataRecord>, BringUpError> {
        let deadline = Instant::now() + self.patience.reply;
        loop {
            while let Some(e) = self.events.pop_front() {
                match e {
                    Event::Data(r) if r.command == b'P' => return Ok(Some(r)),
                    Event::Error(e) if e.command.is_none_or(|c| c == b'Q') => {
                        return Err(BringUpError::Refused {
                            setting: "clock reset",
                            command: Command::ResetClock(ClockReset::Both).printable(),
                            code: e.code,
                            text: e.text,
                            fix: FIX_FACTORY.to_owned(),
                        });
                    }
                    _ => {}
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            self.fill((deadline - now).min(Duration::from_millis(20)))?;
        }
    }
}

/// Slack on the frame count a clock reset is judged by: 100 ms of frames at the
/// fastest rate, beyond the time since `Q0` went out.
const CLOCK_RESET_SLACK_S: f64 = 0.1;

/// `Q0` (p. 64) confirmed: it zeroes the frame count, so a single record (`P`)
/// asked after it must count no more frames than have passed since `Q0` went
/// out. A unit that missed it (still busy with the command before) counts from
/// power-on: `Q0` is sent again, with more time before it, a bounded number of
/// times. The first records of the stream then count from the reset.
pub(crate) fn reset_clock(
    talk: &mut Talk<'_>,
    stations: &[Station],
    list: &OutputList,
    rate: Rate,
) -> Result<(), BringUpError> {
    for &s in stations {
        talk.decoder.set_output_list(s, Some(list.clone()));
    }
    let reset = Command::ResetClock(ClockReset::Both);
    let attempts = talk.patience.attempts.max(1) * 2;
    let mut last_count = None;
    for _ in 0..attempts {
        talk.send(&reset)?;
        let sent = Instant::now();
        talk.send(&Command::Single)?;
        if let Some(r) = talk.wait_for_single()? {
            let count = r.values.frame_count;
            let bound = (sent.elapsed().as_secs_f64() + CLOCK_RESET_SLACK_S)
                * f64::from(rate.hz().max(Rate::Hz240.hz()));
            // No frame count in the list: nothing to judge the reset by.
            if count.is_none_or(|c| f64::from(c) <= bound) {
                talk.report(&Progress::Confirmed {
                    name: "clock reset",
                    value: count.map_or_else(
                        || "no frame count in the output".to_owned(),
                        |c| format!("frame count {c} in the record after Q0"),
                    ),
                });
                talk.events.clear();
                return Ok(());
            }
            talk.report(&Progress::Retry {
                name: "clock reset",
                why: format!("the record after Q0 counts {} frames", count.unwrap_or(0)),
            });
            last_count = count;
        }
        talk.slower();
    }
    Err(match last_count {
        Some(c) => BringUpError::Mismatch {
            setting: "clock reset",
            sent: reset.printable(),
            read_back: format!("frame count {c} in the record after it"),
            fix: FIX_FACTORY.to_owned(),
        },
        None => BringUpError::NoReply {
            setting: "clock reset",
            command: Command::Single.printable(),
            attempts,
            fix: FIX_FACTORY.to_owned(),
        },
    })
}

/// Reads the unit's settings without changing them (beyond binary output and
/// echo off, needed to talk): what `device probe` reports.
pub fn probe(
    t: &mut dyn Transport,
    patience: Patience,
    progress: &mut dyn FnMut(&Progress),
) -> Result<UnitSettings, BringUpError> {
    let mut talk = Talk::new(t, patience, progress);
    let found = contact(&mut talk)?;
    read_settings(&mut talk, found)
}

/// The stations of a bring-up, for messages.
pub fn stations_text(stations: &[Station]) -> String {
    stations
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// Why a command was refused, for messages: the code and the text.
pub fn refusal_text(e: &DeviceError) -> String {
    format!(
        "{}{} ({})",
        e.command
            .map(|c| format!("{} refused: ", printable(&[c])))
            .unwrap_or_default(),
        e.code,
        e.text
    )
}
