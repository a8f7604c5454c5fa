//! What a Liberty sends: binary frames (an 8-byte header and a body, table 2-2,
//! p. 20) and ASCII responses (table 2-1, p. 19), read by one resynchronising
//! decoder; and the binary encoder the simulated Liberty writes with.
//!
//! The decoder is incremental: bytes are pushed as they arrive (a pseudo-terminal
//! or a USB link fragments them anywhere, a host may get several records in one
//! read) and events are pulled out. A binary frame is accepted only when its
//! header is valid for its kind and the byte after it starts the next header, or
//! the stream has paused there:
//!
//! - a P&O record (`C`, `P`): station 1-16, an error byte of 0 or a runtime
//!   letter, a size equal to the payload of that station's output list, and
//!   values a unit can send (finite floats, a distortion level 0-2, flags 0/1);
//! - a reply: a known initiating command (whose replies the decoder is told to
//!   expect), station 0-16 (0 where the manual says "not applicable"), a size
//!   within what that command answers;
//! - an error response: an error code 1-31 in byte 4, station 0-16, and the
//!   ASCII error text as its body (p. 20).
//!
//! The second condition is what catches a byte inserted into or dropped from a
//! record: its declared end no longer meets a header. In [`Mode::Auto`] the
//! decoder also reads ASCII output at line starts: P&O records laid out by the
//! station's output list, query replies (with the multi-line ones gathered), an
//! error response (ASCII errors carry no header, only the text: matched against
//! the manual's texts), and any other line as [`Event::Text`] (`LIBERTY Ready!`).

use crate::ascii;
use crate::protocol::{
    self, CONFIG_ID, ErrorCode, Format, Item, OutputList, READ_CONFIG, USB_BUFFERING, WHO_AM_I,
    is_runtime_letter,
};
use phalanx_core::sample::{MAX_STATION, Station};

/// Bytes of a binary frame's header.
pub const HEADER_LEN: usize = 8;
/// The frame tag of a Liberty (`"LY"`, table 2-2).
pub const LIBERTY_MAGIC: [u8; 2] = *b"LY";
/// The frame tag of a LIBERTY HST, 0x5041 (table 2-2): read as the US it is,
/// little-endian like every field (`"AP"` on the wire), and as written (`"PA"`),
/// since the manual does not say which.
pub const HST_MAGICS: [[u8; 2]; 2] = [*b"AP", *b"PA"];
/// The longest reply body the decoder accepts: `^Z` is the longest the manual
/// defines (2376 bytes, table 2-58).
pub const MAX_REPLY_PAYLOAD: usize = 4096;
/// The longest error text the decoder accepts.
pub const MAX_ERROR_TEXT: usize = 256;
/// The longest ASCII line; a longer run without a line end is not ASCII output.
pub const MAX_LINE: usize = 4096;
/// The most bytes a multi-line ASCII reply (`^Z`, `^V`, `^T`) may take.
pub const MAX_ASCII_REPLY: usize = 16 * 1024;

/// Why a reply could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// A reply body of the wrong shape for its command.
    #[error("reply to {command}: {reason} (got {got:?})")]
    BadReply {
        /// The command, as a person reads it.
        command: String,
        /// What is wrong.
        reason: String,
        /// The body, as text.
        got: String,
    },
    /// A `WhoAmI` reply without readable text.
    #[error("WhoAmI reply holds no text ({len} bytes)")]
    NotWhoAmI {
        /// Bytes received.
        len: usize,
    },
}

/// The largest position coordinate a record may hold, in the unit's units.
pub const MAX_POSITION: f32 = 1000.0;
/// Rounding allowed beyond an angle's range, degrees.
const ANGLE_SLACK: f32 = 0.01;
/// Rounding allowed beyond ±1 of a unit quantity's component.
const UNIT_SLACK: f32 = 0.001;

/// The values of one P&O record, by output item (items absent from the list are `None`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Values {
    /// Position in the unit's current units (items 2 and 3).
    pub position: Option<[f32; 3]>,
    /// Euler angles az, el, roll in degrees (items 4 and 5).
    pub euler_deg: Option<[f32; 3]>,
    /// Direction cosines (item 6): the sensor's x, y and z axes in turn.
    pub direction_cosines: Option<[f32; 9]>,
    /// Quaternion q0 (scalar), q1, q2, q3 (item 7).
    pub quaternion: Option<[f32; 4]>,
    /// Timestamp in milliseconds (item 8).
    pub timestamp_ms: Option<u32>,
    /// Frame count (item 9).
    pub frame_count: Option<u32>,
    /// Stylus switch flag 0/1 (item 10).
    pub stylus: Option<i32>,
    /// The unit's distortion level 0, 1 or 2 (item 11).
    pub distortion: Option<i32>,
    /// External sync detected 0/1 (item 12).
    pub external_sync: Option<i32>,
}

impl Values {
    /// Whether a unit can have sent these values: finite floats, a distortion
    /// level of 0-2 and flags of 0 or 1. Anything else is a damaged record.
    pub fn plausible(&self) -> bool {
        let within = |v: &[f32], limit: f32| v.iter().all(|x| x.is_finite() && x.abs() <= limit);
        // Angles within their ranges (elevation ±90°), unit-length entries within
        // ±1, positions within 1000 units (25 m in inches): no source reaches that.
        self.position.is_none_or(|v| within(&v, MAX_POSITION))
            && self.euler_deg.is_none_or(|[az, el, roll]| {
                within(&[az, roll], 180.0 + ANGLE_SLACK) && within(&[el], 90.0 + ANGLE_SLACK)
            })
            && self
                .direction_cosines
                .is_none_or(|v| within(&v, 1.0 + UNIT_SLACK))
            && self.quaternion.is_none_or(|v| within(&v, 1.0 + UNIT_SLACK))
            && self.stylus.is_none_or(|v| (0..=1).contains(&v))
            && self.distortion.is_none_or(|v| (0..=2).contains(&v))
            && self.external_sync.is_none_or(|v| (0..=1).contains(&v))
    }
}

/// One station's P&O record (command `C` or `P`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DataRecord {
    /// The station, 1 to 16.
    pub station: Station,
    /// `b'C'` or `b'P'`.
    pub command: u8,
    /// A runtime letter (table p. 22): the record is suspect, not lost.
    pub flag: Option<char>,
    /// The values.
    pub values: Values,
}

/// A reply to a query (or an echo of a setter, `^E1`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// The initiating command: an upper-case letter, a control code, or `'@'`.
    pub command: u8,
    /// The station, 0 where not applicable.
    pub station: Station,
    /// Binary or ASCII.
    pub format: Format,
    /// The body: binary after the header, or ASCII after the 5-character header
    /// (lines after the first kept with their CR LF).
    pub body: Vec<u8>,
}

/// A refused command: the code, the unit's text, and the command when the
/// response names it (a binary one does; an ASCII one is only its text).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceError {
    /// The initiating command byte, when known.
    pub command: Option<u8>,
    /// The station, 0 where not applicable or not said.
    pub station: Station,
    /// The code.
    pub code: ErrorCode,
    /// The unit's text (the manual's text when the unit sent none).
    pub text: String,
}

/// What the decoder yields.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// A P&O record.
    Data(DataRecord),
    /// A reply to a query.
    Reply(Reply),
    /// An error response.
    Error(DeviceError),
    /// A line of ASCII text that is no response (`LIBERTY Ready!`, an echo).
    Text(String),
}

/// Counters of a decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Events yielded (records, replies, errors, text lines).
    pub records: u64,
    /// Bytes pushed.
    pub bytes: u64,
    /// Times the decoder lost the record boundary and found it again.
    pub resyncs: u64,
    /// Bytes skipped while resynchronising.
    pub skipped_bytes: u64,
}

/// A binary frame header (table 2-2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Station.
    pub station: u8,
    /// Initiating command byte.
    pub command: u8,
    /// Error byte.
    pub error: u8,
    /// Reserved byte.
    pub reserved: u8,
    /// Response size (SH, little-endian).
    pub len: i16,
}

/// What the decoder reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Binary frames only (a streaming unit).
    #[default]
    Binary,
    /// Binary frames and ASCII output (bring-up, when the format is not known).
    Auto,
}

enum Step {
    Event(Event, usize),
    NeedMore,
    Skip,
}

/// The initiating command of a reply header, normalised: upper-case letters,
/// control codes, `'@'`; a lower-case letter is read as its control command
/// (the ASCII replies of control commands carry the letter in lower case).
pub fn normalise_command(byte: u8) -> Option<u8> {
    match byte {
        b'A'..=b'Z' | USB_BUFFERING | 0x01..=0x1A => Some(byte),
        b'a'..=b'z' => Some(protocol::control(byte)),
        _ => None,
    }
}

/// The longest reply body a command's reply may have.
fn reply_cap(command: u8) -> usize {
    match command {
        READ_CONFIG => MAX_REPLY_PAYLOAD,
        WHO_AM_I => 1024,
        _ => 512,
    }
}

/// The incremental decoder.
#[derive(Debug, Clone)]
pub struct Decoder {
    mode: Mode,
    lists: Vec<Option<OutputList>>,
    replies: [u64; 4],
    buf: Vec<u8>,
    start: usize,
    in_sync: bool,
    line_start: bool,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

fn is_magic(pair: [u8; 2]) -> bool {
    pair == LIBERTY_MAGIC || HST_MAGICS.contains(&pair)
}

fn is_magic_start(byte: u8) -> bool {
    byte == LIBERTY_MAGIC[0] || HST_MAGICS.iter().any(|m| m[0] == byte)
}

impl Decoder {
    /// A binary decoder with no output list configured and every reply expected.
    pub fn new() -> Self {
        Self {
            mode: Mode::Binary,
            lists: vec![None; usize::from(MAX_STATION)],
            replies: [u64::MAX; 4],
            buf: Vec::new(),
            start: 0,
            in_sync: true,
            line_start: true,
            stats: DecoderStats::default(),
        }
    }

    /// A decoder of binary frames and ASCII output.
    pub fn auto() -> Self {
        Self {
            mode: Mode::Auto,
            ..Self::new()
        }
    }

    /// What the decoder reads.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Changes what the decoder reads.
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
    }

    /// Sets the output list of a station (`None`: P&O records of it are refused).
    pub fn set_output_list(&mut self, station: Station, list: Option<OutputList>) {
        if let Some(slot) = station
            .checked_sub(1)
            .and_then(|i| self.lists.get_mut(usize::from(i)))
        {
            *slot = list;
        }
    }

    /// Sets one output list for every station.
    pub fn set_all_output_lists(&mut self, list: &OutputList) {
        for slot in &mut self.lists {
            *slot = Some(list.clone());
        }
    }

    /// Replies are accepted only for these initiating commands (a streaming
    /// driver expects none but those of the queries it sent; any other "reply"
    /// is a damaged record).
    pub fn expect_replies(&mut self, commands: &[u8]) {
        self.replies = [0; 4];
        for &c in commands {
            self.expect_reply(c);
        }
    }

    /// Adds a command whose reply is accepted.
    pub fn expect_reply(&mut self, command: u8) {
        if let Some(c) = normalise_command(command) {
            self.replies[usize::from(c / 64)] |= 1 << (c % 64);
        }
    }

    /// Every reply is accepted again.
    pub fn expect_all_replies(&mut self) {
        self.replies = [u64::MAX; 4];
    }

    fn reply_expected(&self, command: u8) -> bool {
        self.replies[usize::from(command / 64)] & (1 << (command % 64)) != 0
    }

    /// The counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes waiting for the rest of a record.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start * 2 >= self.buf.len() {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
        self.stats.bytes += bytes.len() as u64;
    }

    /// Drops every byte pushed and not yet decoded (after a flush of the link).
    pub fn clear(&mut self) {
        self.buf.clear();
        self.start = 0;
        self.line_start = true;
    }

    /// The next event, waiting for the first bytes of the following record before
    /// accepting one (see the module documentation). `None`: more bytes are needed.
    pub fn next_event(&mut self) -> Option<Event> {
        self.decode(false)
    }

    /// The next event, accepting a complete record at the end of the received
    /// bytes without looking ahead: call when the link has been quiet for a while.
    pub fn next_event_at_pause(&mut self) -> Option<Event> {
        self.decode(true)
    }

    fn skip(&mut self, n: usize) {
        self.in_sync = false;
        let skipped = &self.buf[self.start..self.start + n];
        self.line_start = skipped.last().is_some_and(|b| *b == b'\n');
        self.start += n;
        self.stats.skipped_bytes += n as u64;
    }

    fn accept(&mut self, event: Event, n: usize) -> Event {
        self.start += n;
        self.stats.records += 1;
        self.line_start = true;
        if !self.in_sync {
            self.in_sync = true;
            self.stats.resyncs += 1;
        }
        event
    }

    fn decode(&mut self, at_pause: bool) -> Option<Event> {
        loop {
            let avail = &self.buf[self.start..];
            let first = *avail.first()?;
            let mut tried = false;
            if is_magic_start(first) {
                tried = true;
                match self.binary(avail, at_pause) {
                    Step::Event(e, n) => return Some(self.accept(e, n)),
                    Step::NeedMore => return None,
                    Step::Skip => {}
                }
            }
            if self.mode == Mode::Auto && self.line_start {
                match self.ascii(avail, at_pause) {
                    Step::Event(e, n) => return Some(self.accept(e, n)),
                    Step::NeedMore => return None,
                    Step::Skip => {}
                }
            }
            // Skip to the next byte that may start a frame (or a line) in one step.
            let n = if tried {
                1
            } else {
                avail
                    .iter()
                    .position(|&b| is_magic_start(b) || (self.mode == Mode::Auto && b == b'\n'))
                    .map_or(avail.len(), |i| {
                        if avail[i] == b'\n' { i + 1 } else { i.max(1) }
                    })
            };
            self.skip(n);
        }
    }

    fn classify(&self, h: Header) -> Option<(Kind, usize)> {
        let len = usize::try_from(h.len).ok()?;
        let station_or_none = u32::from(h.station) <= u32::from(MAX_STATION);
        match h.error {
            0x00 | 0x20 => {}
            e if is_runtime_letter(e) => {
                return self.data_len(h, len).map(|n| (Kind::Data, n));
            }
            e @ 0x01..=0x1F => {
                let command_ok = (0x01..=0x7E).contains(&h.command);
                return (station_or_none && command_ok && len <= MAX_ERROR_TEXT)
                    .then_some((Kind::Error(ErrorCode::from_byte(e)), len));
            }
            _ => return None,
        }
        if matches!(h.command, b'C' | b'P') {
            return self.data_len(h, len).map(|n| (Kind::Data, n));
        }
        let command = normalise_command(h.command)?;
        (station_or_none && self.reply_expected(command) && len <= reply_cap(command))
            .then_some((Kind::Reply(command), len))
    }

    fn data_len(&self, h: Header, len: usize) -> Option<usize> {
        if !matches!(h.command, b'C' | b'P') || !protocol::station_in_range(u32::from(h.station)) {
            return None;
        }
        let list = self.lists[usize::from(h.station - 1)].as_ref()?;
        (list.payload_len() == len).then_some(len)
    }

    fn binary(&self, avail: &[u8], at_pause: bool) -> Step {
        let incomplete = if at_pause { Step::Skip } else { Step::NeedMore };
        if avail.len() < 2 {
            return incomplete;
        }
        if !is_magic([avail[0], avail[1]]) {
            return Step::Skip;
        }
        if avail.len() < HEADER_LEN {
            return incomplete;
        }
        let header = Header {
            station: avail[2],
            command: avail[3],
            error: avail[4],
            reserved: avail[5],
            len: i16::from_le_bytes([avail[6], avail[7]]),
        };
        let Some((kind, payload_len)) = self.classify(header) else {
            return Step::Skip;
        };
        let total = HEADER_LEN + payload_len;
        if avail.len() < total {
            return incomplete;
        }
        let after = &avail[total..];
        // In auto mode ASCII output may follow a frame (a reply after `F0`,
        // `LIBERTY Ready!`): the start of a text line meets it too.
        let meets_text = self.mode == Mode::Auto && after.first().is_some_and(|b| is_text(*b));
        let meets_header = meets_text
            || match after.len() {
                0 => at_pause,
                1 => {
                    if !is_magic_start(after[0]) {
                        false
                    } else if at_pause {
                        true
                    } else {
                        return Step::NeedMore;
                    }
                }
                _ => is_magic([after[0], after[1]]),
            };
        if !meets_header {
            return if after.is_empty() {
                Step::NeedMore
            } else {
                Step::Skip
            };
        }
        let payload = &avail[HEADER_LEN..total];
        let event = match kind {
            Kind::Data => {
                let Some(list) = self.lists[usize::from(header.station - 1)].as_ref() else {
                    return Step::Skip;
                };
                let values = read_values(list, payload);
                if !values.plausible() {
                    return Step::Skip;
                }
                Event::Data(DataRecord {
                    station: header.station,
                    command: header.command,
                    flag: is_runtime_letter(header.error).then(|| char::from(header.error)),
                    values,
                })
            }
            Kind::Reply(command) => Event::Reply(Reply {
                command,
                station: header.station,
                format: Format::Binary,
                body: payload.to_vec(),
            }),
            Kind::Error(code) => {
                if !payload
                    .iter()
                    .all(|b| matches!(b, 0x20..=0x7E | b'\r' | b'\n' | b'\t' | 0))
                {
                    return Step::Skip;
                }
                Event::Error(DeviceError {
                    command: normalise_command(header.command).or(Some(header.command)),
                    station: header.station,
                    code,
                    text: error_text(payload, code),
                })
            }
        };
        Step::Event(event, total)
    }

    fn ascii(&self, avail: &[u8], at_pause: bool) -> Step {
        let Some((line, next)) = line_at(avail, 0, at_pause) else {
            return if avail.len() >= MAX_LINE || avail.iter().any(|b| !is_text(*b)) {
                Step::Skip
            } else {
                Step::NeedMore
            };
        };
        if !line.iter().all(|b| is_text(*b)) {
            return Step::Skip;
        }
        if let Some((_, station, ..)) = ascii::record_header(line)
            && let Some(list) = self.lists[usize::from(station - 1)].as_ref()
        {
            match ascii::parse_record(avail, list, at_pause) {
                ascii::Parsed::Record(r, n) if r.values.plausible() => {
                    return Step::Event(Event::Data(r), n);
                }
                ascii::Parsed::NeedMore if !at_pause && avail.len() < MAX_ASCII_REPLY => {
                    return Step::NeedMore;
                }
                _ => {}
            }
        }
        if let Some((station, command, body_at)) = reply_header(line) {
            if !self.reply_expected(command) {
                return Step::Event(Event::Text(text_of(line)), next);
            }
            return match gather(avail, command, body_at, line, next, at_pause) {
                Some(end) => {
                    let mut body = avail[body_at.min(end)..end].to_vec();
                    while body.last().is_some_and(|b| matches!(b, b'\r' | b'\n')) {
                        body.pop();
                    }
                    Step::Event(
                        Event::Reply(Reply {
                            command,
                            station,
                            format: Format::Ascii,
                            body,
                        }),
                        end,
                    )
                }
                None => Step::NeedMore,
            };
        }
        let text = text_of(line);
        if let Some(code) = ErrorCode::from_text(&text) {
            return Step::Event(
                Event::Error(DeviceError {
                    command: None,
                    station: 0,
                    code,
                    text,
                }),
                next,
            );
        }
        Step::Event(Event::Text(text), next)
    }
}

enum Kind {
    Data,
    Reply(u8),
    Error(ErrorCode),
}

fn is_text(b: u8) -> bool {
    matches!(b, 0x20..=0x7E | b'\r' | b'\n' | b'\t')
}

fn text_of(line: &[u8]) -> String {
    String::from_utf8_lossy(line)
        .trim_matches(|c: char| c.is_whitespace() || c == '\0')
        .to_owned()
}

fn error_text(payload: &[u8], code: ErrorCode) -> String {
    let text = text_of(payload);
    if text.is_empty() {
        code.text().to_owned()
    } else {
        text
    }
}

/// The line starting at `from` (without its CR LF) and where the next begins;
/// at a pause the unterminated rest is a line.
fn line_at(avail: &[u8], from: usize, at_pause: bool) -> Option<(&[u8], usize)> {
    let rest = avail.get(from..)?;
    match rest.iter().take(MAX_LINE).position(|b| *b == b'\n') {
        Some(lf) => {
            let mut line = &rest[..lf];
            if line.last() == Some(&b'\r') {
                line = &line[..line.len() - 1];
            }
            Some((line, from + lf + 1))
        }
        None if at_pause && !rest.is_empty() && rest.len() < MAX_LINE => Some((rest, avail.len())),
        None => None,
    }
}

/// The station, normalised command and body offset of an ASCII reply header
/// (`00F  0`, `01H  1.000  0.000  0.000`, `00u 001F001F`, `00vAB` and so on).
fn reply_header(line: &[u8]) -> Option<(Station, u8, usize)> {
    let [d0, d1, letter, rest @ ..] = line else {
        return None;
    };
    if !(d0.is_ascii_digit() && d1.is_ascii_digit()) {
        return None;
    }
    let station = (d0 - b'0') * 10 + (d1 - b'0');
    if station > MAX_STATION {
        return None;
    }
    let replies: &[u8] = b"ABDFGHLNORUXYZ@deotuvxz";
    if !replies.contains(letter) {
        return None;
    }
    let command = normalise_command(*letter)?;
    // `^Z` has a 3-character header (table 2-56); the others 5 (the letter, the
    // error indicator, a blank). A unit that leaves out the blank is read too.
    let body_at = if command == READ_CONFIG {
        3
    } else if rest.len() >= 2 && rest[1] == b' ' {
        5
    } else {
        4.min(line.len())
    };
    Some((station, command, body_at))
}

/// Where a reply whose first line ends at `first_end` ends: the multi-line
/// replies run on until their last line (or a pause); `None`: more bytes needed.
fn gather(
    avail: &[u8],
    command: u8,
    body_at: usize,
    first: &[u8],
    first_end: usize,
    at_pause: bool,
) -> Option<usize> {
    let first_body = String::from_utf8_lossy(first.get(body_at..).unwrap_or_default()).into_owned();
    let multi = match command {
        b'A' | WHO_AM_I | protocol::BIT_ERRORS | READ_CONFIG => true,
        protocol::MAP_INFO => first_body.trim().is_empty(),
        _ => false,
    };
    if !multi {
        return Some(first_end);
    }
    let mut lines = vec![first_body];
    let mut end = first_end;
    loop {
        if complete(command, &lines) {
            return Some(end);
        }
        if end - body_at > MAX_ASCII_REPLY {
            return Some(end);
        }
        match line_at(avail, end, at_pause) {
            Some((line, next)) => {
                if !line.iter().all(|b| is_text(*b)) || reply_header(line).is_some() {
                    return Some(end);
                }
                if ascii::record_header(line).is_some() {
                    return Some(end);
                }
                lines.push(String::from_utf8_lossy(line).into_owned());
                end = next;
            }
            None => return at_pause.then_some(end),
        }
    }
}

/// Whether the lines gathered make a whole multi-line reply.
fn complete(command: u8, lines: &[String]) -> bool {
    let has = |key: &str| {
        lines
            .iter()
            .any(|l| l.to_ascii_lowercase().contains(&key.to_ascii_lowercase()))
    };
    match command {
        b'A' => {
            lines
                .iter()
                .flat_map(|l| l.split_whitespace())
                .filter(|t| t.parse::<f32>().is_ok())
                .count()
                >= 9
        }
        WHO_AM_I => {
            if lines.first().is_some_and(|l| l.contains("ID:")) {
                has("serial number")
            } else {
                has("packet load")
            }
        }
        protocol::BIT_ERRORS => {
            lines
                .iter()
                .flat_map(|l| l.split_whitespace())
                .filter(|t| t.starts_with("0x"))
                .count()
                >= 18
        }
        READ_CONFIG => {
            lines
                .iter()
                .filter(|l| l.trim_start().starts_with("Pos Y-Axis"))
                .count()
                >= 16
        }
        protocol::MAP_INFO => lines.iter().any(|l| l.trim_start().starts_with("3.")),
        _ => true,
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(src) = self.bytes.get(self.at..self.at + N) {
            out.copy_from_slice(src);
        }
        self.at += N;
        out
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
    fn floats<const N: usize>(&mut self) -> [f32; N] {
        std::array::from_fn(|_| self.f32())
    }
}

/// The values of a binary payload laid out by an output list (short payloads read as zeros).
pub fn read_values(list: &OutputList, payload: &[u8]) -> Values {
    let mut r = Reader {
        bytes: payload,
        at: 0,
    };
    let mut v = Values::default();
    for item in list.items() {
        match item {
            Item::Space => r.at += 1,
            Item::CrLf => r.at += 2,
            Item::Position | Item::PositionExtended => v.position = Some(r.floats()),
            Item::Euler | Item::EulerExtended => v.euler_deg = Some(r.floats()),
            Item::DirectionCosines => v.direction_cosines = Some(r.floats()),
            Item::Quaternion => v.quaternion = Some(r.floats()),
            Item::Timestamp => v.timestamp_ms = Some(r.u32()),
            Item::FrameCount => v.frame_count = Some(r.u32()),
            Item::StylusFlag => v.stylus = Some(r.i32()),
            Item::Distortion => v.distortion = Some(r.i32()),
            Item::ExternalSync => v.external_sync = Some(r.i32()),
        }
    }
    v
}

/// A whole binary frame: the header (table 2-2) and the body.
pub fn encode_record(station: Station, command: u8, error: u8, payload: &[u8]) -> Vec<u8> {
    let payload = &payload[..payload.len().min(i16::MAX as usize)];
    let len = i16::try_from(payload.len()).unwrap_or(i16::MAX);
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&LIBERTY_MAGIC);
    out.extend_from_slice(&[station, command, error, 0]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// A binary error response: the header with the code, then the manual's text (p. 20).
pub fn encode_error(station: Station, command: u8, code: ErrorCode) -> Vec<u8> {
    encode_record(station, command, code.byte(), code.text().as_bytes())
}

/// The payload of values laid out by an output list (missing values as zeros).
pub fn write_values(list: &OutputList, values: &Values, out: &mut Vec<u8>) {
    fn floats(out: &mut Vec<u8>, v: &[f32]) {
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for item in list.items() {
        match item {
            Item::Space => out.push(b' '),
            Item::CrLf => out.extend_from_slice(b"\r\n"),
            Item::Position | Item::PositionExtended => {
                floats(out, &values.position.unwrap_or_default());
            }
            Item::Euler | Item::EulerExtended => floats(out, &values.euler_deg.unwrap_or_default()),
            Item::DirectionCosines => floats(out, &values.direction_cosines.unwrap_or_default()),
            Item::Quaternion => floats(out, &values.quaternion.unwrap_or_default()),
            Item::Timestamp => {
                out.extend_from_slice(&values.timestamp_ms.unwrap_or(0).to_le_bytes());
            }
            Item::FrameCount => {
                out.extend_from_slice(&values.frame_count.unwrap_or(0).to_le_bytes());
            }
            Item::StylusFlag => out.extend_from_slice(&values.stylus.unwrap_or(0).to_le_bytes()),
            Item::Distortion => {
                out.extend_from_slice(&values.distortion.unwrap_or(0).to_le_bytes());
            }
            Item::ExternalSync => {
                out.extend_from_slice(&values.external_sync.unwrap_or(0).to_le_bytes());
            }
        }
    }
}

/// A binary P&O record: the inverse of what the decoder reads.
pub fn encode_data(record: &DataRecord, list: &OutputList) -> Vec<u8> {
    let mut payload = Vec::with_capacity(list.payload_len());
    write_values(list, &record.values, &mut payload);
    let error = record.flag.and_then(|c| u8::try_from(c).ok()).unwrap_or(0);
    encode_record(record.station, record.command, error, &payload)
}

/// The byte a reply's initiating command is shown as in ASCII: the letter, in
/// lower case for a control command (`^U` → `u`), `@` for `@B`.
pub fn ascii_letter(command: u8) -> u8 {
    match command {
        0x01..=0x1A => command | 0x60,
        other => other,
    }
}

/// Whether a command byte names `^X` (its replies are plain text in both formats).
pub fn is_config_id(command: u8) -> bool {
    command == CONFIG_ID
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{STATION_ENABLE, WHO_AM_I};
    use proptest::prelude::*;

    fn record(station: Station, frame: u32) -> DataRecord {
        DataRecord {
            station,
            command: b'C',
            flag: None,
            values: Values {
                position: Some([1.5, -2.25, f32::from(station)]),
                euler_deg: Some([10.0, -20.0, 30.0]),
                frame_count: Some(frame),
                timestamp_ms: Some(frame * 4),
                ..Values::default()
            },
        }
    }

    fn stream(frames: u32, stations: Station) -> Vec<u8> {
        let list = OutputList::capture();
        let mut out = Vec::new();
        for f in 0..frames {
            for s in 1..=stations {
                out.extend(encode_data(&record(s, f), &list));
            }
        }
        out
    }

    fn decoder() -> Decoder {
        let mut d = Decoder::new();
        d.set_all_output_lists(&OutputList::capture());
        d
    }

    fn drain(d: &mut Decoder) -> Vec<Event> {
        let mut out = Vec::new();
        while let Some(e) = d.next_event() {
            out.push(e);
        }
        while let Some(e) = d.next_event_at_pause() {
            out.push(e);
        }
        out
    }

    #[test]
    fn decodes_a_fragmented_stream_exactly() {
        let bytes = stream(50, 5);
        let mut d = decoder();
        let mut events = Vec::new();
        for chunk in bytes.chunks(7) {
            d.push(chunk);
            while let Some(e) = d.next_event() {
                events.push(e);
            }
        }
        events.extend(drain(&mut d));
        assert_eq!(events.len(), 250);
        for (i, e) in events.iter().enumerate() {
            let want = record(
                u8::try_from(i % 5).unwrap() + 1,
                u32::try_from(i / 5).unwrap(),
            );
            assert_eq!(e, &Event::Data(want));
        }
        assert_eq!(d.stats().resyncs, 0);
        assert_eq!(d.stats().skipped_bytes, 0);
        assert_eq!(d.stats().records, 250);
    }

    #[test]
    fn resyncs_after_garbage_and_counts_it() {
        let mut bytes = b"LYxx\x01garbageLY".to_vec();
        bytes.extend(stream(3, 2));
        let mut d = decoder();
        d.push(&bytes);
        let events = drain(&mut d);
        assert_eq!(events.len(), 6);
        assert_eq!(d.stats().resyncs, 1);
        assert_eq!(d.stats().skipped_bytes, 14);
    }

    #[test]
    fn a_record_with_an_inserted_byte_is_rejected_and_the_next_recovered() {
        let mut bytes = stream(3, 1);
        bytes.insert(40 + 20, 0xAB);
        let mut d = decoder();
        d.push(&bytes);
        let frames: Vec<u32> = drain(&mut d)
            .into_iter()
            .filter_map(|e| match e {
                Event::Data(r) => r.values.frame_count,
                _ => None,
            })
            .collect();
        assert_eq!(frames, vec![0, 2]);
    }

    #[test]
    fn replies_and_errors_with_their_text_are_typed_events() {
        let mut bytes = encode_record(0, WHO_AM_I, 0, b"\x10\x00\x00Polhemus LIBERTY\r\n");
        bytes.extend(encode_record(
            0,
            STATION_ENABLE,
            0,
            &0x001F_000Fu32.to_le_bytes(),
        ));
        bytes.extend(encode_error(0, b'Z', ErrorCode::InvalidCommand));
        bytes.extend(encode_record(2, b'O', 3, b""));
        let mut d = Decoder::new();
        d.push(&bytes);
        let events = drain(&mut d);
        assert_eq!(events.len(), 4, "{events:?}");
        assert!(
            matches!(&events[1], Event::Reply(r) if r.command == STATION_ENABLE && r.station == 0)
        );
        assert_eq!(
            events[2],
            Event::Error(DeviceError {
                command: Some(b'Z'),
                station: 0,
                code: ErrorCode::InvalidCommand,
                text: "Invalid Command".into(),
            })
        );
        assert!(matches!(&events[3], Event::Error(e) if e.text == "Invalid Parameter"));
    }

    #[test]
    fn unexpected_replies_are_refused() {
        let mut d = decoder();
        d.expect_replies(b"U");
        let mut bytes = encode_record(0, b'R', 0, &4i32.to_le_bytes());
        bytes.extend(encode_record(0, b'U', 0, &1i32.to_le_bytes()));
        d.push(&bytes);
        let events = drain(&mut d);
        assert_eq!(events.len(), 1);
        assert!(matches!(&events[0], Event::Reply(r) if r.command == b'U'));
    }

    #[test]
    fn runtime_letters_flag_records_and_impossible_values_are_refused() {
        let list = OutputList::capture_with_distortion();
        let mut r = record(2, 9);
        r.flag = Some('u');
        r.values.distortion = Some(1);
        let mut d = Decoder::new();
        d.set_all_output_lists(&list);
        d.push(&encode_data(&r, &list));
        assert_eq!(d.next_event_at_pause(), Some(Event::Data(r)));
        r.values.distortion = Some(3);
        d.push(&encode_data(&r, &list));
        assert_eq!(d.next_event_at_pause(), None);
    }

    #[test]
    fn auto_mode_reads_ascii_replies_errors_text_and_records_between_binary_frames() {
        let mut d = Decoder::auto();
        d.set_all_output_lists(&OutputList::power_on());
        let mut bytes = b"LIBERTY Ready!\r\n00F  0\r\nInvalid Parameter\r\n".to_vec();
        bytes.extend(b"01P    16.082   -0.387    0.713    3.051    1.126   -0.674 \r\n");
        bytes.extend(encode_record(0, b'F', 0, &1i32.to_le_bytes()));
        bytes.extend(b"00v  \r\nPolhemus LIBERTY 16 Stations\r\n\r\nFirmware Packet Load: X1\r\n");
        bytes.extend(b"00u 001F000F\r\n");
        d.push(&bytes);
        let events = drain(&mut d);
        assert_eq!(events.len(), 7, "{events:#?}");
        assert_eq!(events[0], Event::Text("LIBERTY Ready!".into()));
        assert!(
            matches!(&events[1], Event::Reply(r) if r.command == b'F' && r.body == b"0" && r.format == Format::Ascii)
        );
        assert!(
            matches!(&events[2], Event::Error(e) if e.code == ErrorCode::InvalidParameter && e.command.is_none())
        );
        assert!(matches!(&events[3], Event::Data(r) if r.station == 1 && r.command == b'P'));
        assert!(
            matches!(&events[4], Event::Reply(r) if r.command == b'F' && r.format == Format::Binary)
        );
        let Event::Reply(who) = &events[5] else {
            panic!()
        };
        assert_eq!(who.command, WHO_AM_I);
        assert!(String::from_utf8_lossy(&who.body).contains("Packet Load: X1"));
        assert!(
            matches!(&events[6], Event::Reply(r) if r.command == STATION_ENABLE && r.body == b"001F000F")
        );
        assert_eq!(d.stats().skipped_bytes, 0);
    }

    proptest! {
        // PROPTEST_CASES=200000 for a long run; the structure-aware fuzzing is
        // `cargo run --release -p phalanx-liberty --example fuzz`.
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000)
        ))]
        #[test]
        fn random_input_never_panics(
            bytes in proptest::collection::vec(any::<u8>(), 0..600),
            chunk in 1usize..64,
            magic_at in proptest::collection::vec(0usize..600, 0..8),
            auto in any::<bool>(),
        ) {
            let mut bytes = bytes;
            // Seed headers into the noise so the deeper checks are exercised too.
            for at in magic_at {
                if at + 8 < bytes.len() {
                    bytes[at] = b'L';
                    bytes[at + 1] = b'Y';
                    bytes[at + 2] %= 18;
                    bytes[at + 7] = 0;
                }
            }
            let mut d = if auto { Decoder::auto() } else { decoder() };
            d.set_all_output_lists(&OutputList::capture());
            let mut n = 0u64;
            for c in bytes.chunks(chunk) {
                d.push(c);
                while d.next_event().is_some() { n += 1; }
            }
            while d.next_event_at_pause().is_some() { n += 1; }
            prop_assert_eq!(d.stats().records, n);
            prop_assert_eq!(d.stats().bytes, bytes.len() as u64);
            prop_assert_eq!(d.pending(), 0);
        }
    }
}
