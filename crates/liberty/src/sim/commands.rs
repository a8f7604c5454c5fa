//! What the host sends (pp. 17-23): bytes taken one at a time, whatever the
//! write they came in (`P` acts at once, p. 63; a line is complete at its CR),
//! parsed into a command and its fields (omitted parameters keep their values,
//! p. 18; `*` is every station) and executed: the system commands here, the
//! station parameters in `parameters`.

use super::replies::{bit_text, f32s, fixed, i32s};
use super::state::DEFAULT_ALIGNMENT;
use super::{MAX_COMMAND_LEN, Pacing, STATIONS, SimulatedLiberty};
use crate::protocol::{
    self, BIT_ERRORS, CONFIG_ID, ECHO, ErrorCode, Format, MAP_INFO, READ_CONFIG, REINITIALIZE,
    RESET_ALIGNMENT, RS232_CONFIG, Rate, SAVE_CONFIG, SET_STARTUP_CONFIG, STATION_ENABLE,
    UNBORESIGHT, USB_BUFFERING, Units, WHO_AM_I,
};
use crate::record::{self};
use crate::transport::{Transport, TransportError};
use phalanx_core::sample::Station;
use std::time::Instant;

/// A refusal: the code and the station to name in the error header (0: none).
pub(super) type Refusal = (ErrorCode, Station);

/// A parsed command line.
pub(super) struct Line {
    /// The reply byte: upper-case letter, control code or `'@'`.
    pub(super) code: u8,
    /// The parameters after the command letter(s), as text.
    pub(super) rest: String,
    /// The line as received (for the echo).
    pub(super) raw: Vec<u8>,
}

pub(super) fn parse_line(bytes: &[u8]) -> Result<Line, u8> {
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
pub(super) fn fields(rest: &str) -> Vec<&str> {
    if rest.trim().is_empty() {
        return Vec::new();
    }
    rest.split(',').map(str::trim).collect()
}

/// A number field (p. 18: `3`, `3.`, `3.0`, `3.0E+00`); `None` when omitted.
pub(super) fn number(field: &str) -> Result<Option<f64>, ErrorCode> {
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
pub(super) fn numbers<const N: usize>(
    fields: &[&str],
    current: [f64; N],
) -> Result<[f64; N], ErrorCode> {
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
pub(super) fn choice(
    fields: &[&str],
    allowed: std::ops::RangeInclusive<i64>,
) -> Result<i64, ErrorCode> {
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
pub(super) enum Stations {
    All,
    One(Station),
}

impl Stations {
    pub(super) fn indices(self) -> Vec<usize> {
        match self {
            Stations::All => (0..STATIONS).collect(),
            Stations::One(s) => vec![usize::from(s - 1)],
        }
    }

    pub(super) fn header(self) -> Station {
        match self {
            Stations::All => 0,
            Stations::One(s) => s,
        }
    }
}

pub(super) fn station_field(field: &str) -> Result<Stations, ErrorCode> {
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
pub(super) enum Outcome {
    Reply(Vec<u8>),
    Set,
    Quiet,
}

impl SimulatedLiberty {
    /// Takes one received byte: `P` at the start of a line acts at once (p. 63),
    /// CR completes a line, LF and a lone CR are ignored.
    pub fn feed(&mut self, byte: u8, transport: &mut dyn Transport) -> Result<(), TransportError> {
        if self.line.is_empty() && (byte == b'P' || byte == b'p') {
            if self.still_busy() {
                return Ok(());
            }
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
                    if self.still_busy() {
                        return Ok(());
                    }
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

    /// Whether a command arriving now is ignored ([`super::SimConfig::busy`]);
    /// if not, the unit is busy with it from now on. An ignored command does not
    /// lengthen the time the unit is busy.
    fn still_busy(&mut self) -> bool {
        let now = Instant::now();
        if self.busy_until.is_some_and(|until| now < until) {
            self.report.ignored_busy += 1;
            return true;
        }
        if !self.config.busy.is_zero() {
            self.busy_until = Some(now + self.config.busy);
        }
        false
    }

    pub(super) fn execute(&mut self, bytes: &[u8]) -> Vec<u8> {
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
    pub(super) fn execute_line(&mut self, line: &Line) -> Result<Outcome, Refusal> {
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

    /// The station field of a station command and the fields after it.
    pub(super) fn station_and_rest<'a, 'b>(
        f: &'a [&'b str],
    ) -> Result<(Stations, &'a [&'b str]), Refusal> {
        let Some((first, rest)) = f.split_first() else {
            return Err((ErrorCode::InvalidStation, 0));
        };
        let st = station_field(first).map_err(|e| (e, 0))?;
        Ok((st, rest))
    }
}
