//! The incremental, resynchronising decoder of what a Liberty sends (see the
//! parent module for what it accepts), and the reading of a binary payload
//! laid out by an output list (table 2-2, p. 20).

use super::{
    DataRecord, DecoderStats, DeviceError, Event, HEADER_LEN, HST_MAGICS, Header, LIBERTY_MAGIC,
    MAX_ASCII_REPLY, MAX_ERROR_TEXT, MAX_LINE, MAX_REPLY_PAYLOAD, Mode, Reply, Values,
    normalise_command,
};
use crate::ascii;
use crate::protocol::{
    self, ErrorCode, Format, Item, OutputList, READ_CONFIG, WHO_AM_I, is_runtime_letter,
};
use phalanx_core::sample::{MAX_STATION, Station};

enum Step {
    Event(Event, usize),
    NeedMore,
    Skip,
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
