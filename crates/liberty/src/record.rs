//! Liberty output records: the binary decoder that resynchronises after garbage,
//! the matching encoder, ASCII records, and the `WhoAmI` and `^U0` replies
//! (LIBERTY.md, "Replies", "Binary records", "ASCII records").
//!
//! The decoder is incremental: bytes are pushed as they arrive (a pseudo-terminal
//! or a USB link fragments them anywhere) and events are pulled out. A record is
//! accepted only when its header is valid for its kind (station 1-16, a known
//! command byte, a valid error byte, and for data records a length equal to the
//! payload of that station's configured output list) *and* the byte after it
//! starts the next header, or the stream has paused there. The second condition
//! is what catches a byte inserted into or dropped from a record: its declared
//! end no longer meets a header.

use crate::protocol::{
    self, BIT_ERRORS, ErrorCode, Item, OutputList, STATION_ENABLE, WHO_AM_I, is_runtime_letter,
};
use phalanx_core::sample::{MAX_STATION, Station};
use std::fmt::Write as _;

/// Bytes of a binary record's header.
pub const HEADER_LEN: usize = 8;
/// The header magic of a Liberty (`"LY"`; a Patriot says `"PA"`, a Latus `"LU"`).
pub const LIBERTY_MAGIC: [u8; 2] = *b"LY";
/// The longest reply payload the decoder accepts (a `WhoAmI` is about 250 bytes).
pub const MAX_REPLY_PAYLOAD: usize = 1024;

/// Why a reply could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// A `WhoAmI` reply without readable text.
    #[error("WhoAmI reply holds no text ({len} bytes)")]
    NotWhoAmI {
        /// Bytes received.
        len: usize,
    },
    /// A `^U0` reply of the wrong shape.
    #[error("station map reply: {reason} (got {got:?})")]
    BadStationMap {
        /// What is wrong.
        reason: &'static str,
        /// The reply, as text.
        got: String,
    },
    /// An ASCII record that does not match the output list.
    #[error("ASCII record {line:?}: {reason}")]
    BadAscii {
        /// The record.
        line: String,
        /// What is wrong.
        reason: String,
    },
}

/// The values of one data record, by output item (items absent from the list are `None`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Values {
    /// Position in the unit's current units (items 2 and 3).
    pub position: Option<[f32; 3]>,
    /// Euler angles az, el, roll in degrees (items 4 and 5).
    pub euler_deg: Option<[f32; 3]>,
    /// Direction cosines (item 6), the rows of `R`.
    pub direction_cosines: Option<[f32; 9]>,
    /// Quaternion w, x, y, z (item 7).
    pub quaternion: Option<[f32; 4]>,
    /// Timestamp in milliseconds (item 8).
    pub timestamp_ms: Option<u32>,
    /// Frame count (item 9).
    pub frame_count: Option<u32>,
    /// Stylus switch flag (item 10).
    pub stylus: Option<u32>,
    /// Distortion level (item 11).
    pub distortion: Option<u32>,
    /// External sync (item 12).
    pub external_sync: Option<u32>,
    /// Digital I/O (item 14).
    pub digital_io: Option<u32>,
}

/// One station's data record (command `C` or `P`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DataRecord {
    /// The station, 1 to 16.
    pub station: Station,
    /// `b'C'` or `b'P'`.
    pub command: u8,
    /// A runtime error letter: the record is suspect, not lost.
    pub flag: Option<char>,
    /// The values.
    pub values: Values,
}

/// What the decoder yields.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// A data record.
    Data(DataRecord),
    /// A reply to a command (`^V`, `^U0`, `^T`, `F`): its command byte and payload.
    Reply {
        /// The initiating command byte.
        command: u8,
        /// The station asked (1 when none).
        station: Station,
        /// The payload.
        payload: Vec<u8>,
    },
    /// An error record: the unit refused a command.
    Error {
        /// The initiating command byte.
        command: u8,
        /// The station asked (1 when none).
        station: Station,
        /// The error.
        code: ErrorCode,
    },
}

/// Counters of a decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Records accepted (data, replies and errors).
    pub records: u64,
    /// Bytes pushed.
    pub bytes: u64,
    /// Times the decoder lost the record boundary and found it again.
    pub resyncs: u64,
    /// Bytes skipped while resynchronising.
    pub skipped_bytes: u64,
}

/// A binary record header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Station, 1-based.
    pub station: u8,
    /// Initiating command byte.
    pub command: u8,
    /// Error byte.
    pub error: u8,
    /// Reserved byte.
    pub reserved: u8,
    /// Payload length.
    pub len: u16,
}

enum Kind {
    Data,
    Reply,
    Error(ErrorCode),
}

/// The incremental binary record decoder.
#[derive(Debug, Clone)]
pub struct Decoder {
    magic: [u8; 2],
    lists: Vec<Option<OutputList>>,
    buf: Vec<u8>,
    start: usize,
    in_sync: bool,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

fn valid_error_command(command: u8) -> bool {
    command.is_ascii_alphabetic() || (0x01..=0x1A).contains(&command)
}

impl Decoder {
    /// A Liberty decoder with no output list configured (only replies and errors pass).
    pub fn new() -> Self {
        Self::with_magic(LIBERTY_MAGIC)
    }

    /// A decoder for another header magic (`*b"PA"` for a Patriot).
    pub fn with_magic(magic: [u8; 2]) -> Self {
        Self {
            magic,
            lists: vec![None; usize::from(MAX_STATION)],
            buf: Vec::new(),
            start: 0,
            in_sync: true,
            stats: DecoderStats::default(),
        }
    }

    /// Sets the output list of a station (`None`: data records of it are rejected).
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
    }

    fn classify(&self, h: Header) -> Option<(Kind, usize)> {
        if !protocol::station_in_range(u32::from(h.station)) {
            return None;
        }
        let len = usize::from(h.len);
        let error_code = match h.error {
            0x00 | 0x20 => None,
            e if is_runtime_letter(e) => None,
            e @ 0x01..=0x1F => Some(ErrorCode::from_byte(e)),
            _ => return None,
        };
        let runtime_letter = is_runtime_letter(h.error);
        if let Some(code) = error_code {
            return (len == 0 && valid_error_command(h.command)).then_some((Kind::Error(code), 0));
        }
        match h.command {
            b'C' | b'P' => {
                let list = self.lists[usize::from(h.station - 1)].as_ref()?;
                (list.payload_len() == len).then_some((Kind::Data, len))
            }
            _ if runtime_letter => None,
            WHO_AM_I | BIT_ERRORS => (1..=MAX_REPLY_PAYLOAD)
                .contains(&len)
                .then_some((Kind::Reply, len)),
            STATION_ENABLE => (len == 8).then_some((Kind::Reply, len)),
            b'F' => (len == 1).then_some((Kind::Reply, len)),
            _ => None,
        }
    }

    fn skip(&mut self, n: usize) {
        if self.in_sync {
            self.in_sync = false;
        }
        self.start += n;
        self.stats.skipped_bytes += n as u64;
    }

    /// The next event, waiting for the first bytes of the following record before
    /// accepting one (see the module documentation). `None`: more bytes are needed.
    pub fn next_event(&mut self) -> Option<Event> {
        self.decode(false)
    }

    /// The next event, accepting a complete record at the end of the received bytes
    /// without looking ahead: call when the link has been quiet for a while.
    pub fn next_event_at_pause(&mut self) -> Option<Event> {
        self.decode(true)
    }

    fn decode(&mut self, at_pause: bool) -> Option<Event> {
        loop {
            let avail = &self.buf[self.start..];
            if avail.is_empty() {
                return None;
            }
            if avail[0] != self.magic[0] {
                // Skip to the next candidate first byte in one step.
                let n = avail
                    .iter()
                    .position(|&b| b == self.magic[0])
                    .unwrap_or(avail.len());
                self.skip(n);
                continue;
            }
            if avail.len() < 2 {
                return None;
            }
            if avail[1] != self.magic[1] {
                self.skip(1);
                continue;
            }
            if avail.len() < HEADER_LEN {
                return None;
            }
            let header = Header {
                station: avail[2],
                command: avail[3],
                error: avail[4],
                reserved: avail[5],
                len: u16::from_le_bytes([avail[6], avail[7]]),
            };
            let Some((kind, payload_len)) = self.classify(header) else {
                self.skip(1);
                continue;
            };
            let total = HEADER_LEN + payload_len;
            if avail.len() < total {
                return None;
            }
            let after = &avail[total..];
            let meets_header = match after.len() {
                0 => {
                    if !at_pause {
                        return None;
                    }
                    true
                }
                1 => {
                    if after[0] != self.magic[0] {
                        false
                    } else if at_pause {
                        true
                    } else {
                        return None;
                    }
                }
                _ => after[..2] == self.magic,
            };
            if !meets_header {
                self.skip(1);
                continue;
            }
            let payload = &avail[HEADER_LEN..total];
            let event = match kind {
                Kind::Data => {
                    let Some(list) = self.lists[usize::from(header.station - 1)].as_ref() else {
                        // Unreachable (classify checked the list), but never stall on it.
                        self.skip(1);
                        continue;
                    };
                    Event::Data(DataRecord {
                        station: header.station,
                        command: header.command,
                        flag: is_runtime_letter(header.error).then(|| char::from(header.error)),
                        values: read_values(list, payload),
                    })
                }
                Kind::Reply => Event::Reply {
                    command: header.command,
                    station: header.station,
                    payload: payload.to_vec(),
                },
                Kind::Error(code) => Event::Error {
                    command: header.command,
                    station: header.station,
                    code,
                },
            };
            self.start += total;
            self.stats.records += 1;
            if !self.in_sync {
                self.in_sync = true;
                self.stats.resyncs += 1;
            }
            return Some(event);
        }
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
    fn floats<const N: usize>(&mut self) -> [f32; N] {
        std::array::from_fn(|_| self.f32())
    }
}

/// The values of a payload laid out by an output list (short payloads read as zeros).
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
            Item::StylusFlag => v.stylus = Some(r.u32()),
            Item::Distortion => v.distortion = Some(r.u32()),
            Item::ExternalSync => v.external_sync = Some(r.u32()),
            Item::DigitalIo => v.digital_io = Some(r.u32()),
        }
    }
    v
}

/// A whole binary record: header and payload.
///
/// # Panics
/// Never for payloads up to 65535 bytes; longer payloads are truncated to that.
pub fn encode_record(station: Station, command: u8, error: u8, payload: &[u8]) -> Vec<u8> {
    let payload = &payload[..payload.len().min(usize::from(u16::MAX))];
    let len = u16::try_from(payload.len()).unwrap_or(u16::MAX);
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&LIBERTY_MAGIC);
    out.extend_from_slice(&[station, command, error, 0]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(payload);
    out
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
            Item::DigitalIo => out.extend_from_slice(&values.digital_io.unwrap_or(0).to_le_bytes()),
        }
    }
}

/// A binary data record: the inverse of what the decoder reads.
pub fn encode_data(record: &DataRecord, list: &OutputList) -> Vec<u8> {
    let mut payload = Vec::with_capacity(list.payload_len());
    write_values(list, &record.values, &mut payload);
    let error = record.flag.and_then(|c| u8::try_from(c).ok()).unwrap_or(0);
    encode_record(record.station, record.command, error, &payload)
}

/// An ASCII data record (inferred layout, see LIBERTY.md): station in 2 columns,
/// the command character, the error character (space when none), then each item
/// as fixed-width fields; the list's CR LF item ends the line.
pub fn encode_ascii(record: &DataRecord, list: &OutputList) -> String {
    let mut s = format!(
        "{:2}{}{}",
        record.station,
        char::from(record.command),
        record.flag.unwrap_or(' ')
    );
    let floats = |s: &mut String, v: &[f32]| {
        for x in v {
            let _ = write!(s, " {x:10.4}");
        }
    };
    let v = &record.values;
    for item in list.items() {
        match item {
            Item::Space => s.push(' '),
            Item::CrLf => s.push_str("\r\n"),
            Item::Position | Item::PositionExtended => {
                floats(&mut s, &v.position.unwrap_or_default());
            }
            Item::Euler | Item::EulerExtended => floats(&mut s, &v.euler_deg.unwrap_or_default()),
            Item::DirectionCosines => floats(&mut s, &v.direction_cosines.unwrap_or_default()),
            Item::Quaternion => floats(&mut s, &v.quaternion.unwrap_or_default()),
            Item::Timestamp => {
                let _ = write!(s, " {:10}", v.timestamp_ms.unwrap_or(0));
            }
            Item::FrameCount => {
                let _ = write!(s, " {:10}", v.frame_count.unwrap_or(0));
            }
            Item::StylusFlag | Item::Distortion | Item::ExternalSync | Item::DigitalIo => {
                let _ = write!(s, " {:10}", 0);
            }
        }
    }
    s
}

/// Reads an ASCII data record written as [`encode_ascii`] describes.
pub fn parse_ascii(line: &str, list: &OutputList) -> Result<DataRecord, RecordError> {
    let bad = |reason: String| RecordError::BadAscii {
        line: line.to_owned(),
        reason,
    };
    let head: Vec<char> = line.chars().take(4).collect();
    if head.len() < 4 {
        return Err(bad("shorter than the 4-character prefix".into()));
    }
    let station: Station = head[..2]
        .iter()
        .collect::<String>()
        .trim()
        .parse()
        .map_err(|_| bad("station is not a number".into()))?;
    if !protocol::station_in_range(u32::from(station)) {
        return Err(bad(format!("station {station} outside 1-16")));
    }
    let command = u8::try_from(head[2]).map_err(|_| bad("command is not ASCII".into()))?;
    let flag = match head[3] {
        ' ' => None,
        c if u8::try_from(c).is_ok_and(is_runtime_letter) => Some(c),
        c => return Err(bad(format!("error character {c:?}"))),
    };
    let rest: String = line.chars().skip(4).collect();
    let mut tokens = rest.split_whitespace();
    let mut floats = |n: usize| -> Result<Vec<f32>, RecordError> {
        (0..n)
            .map(|_| {
                tokens
                    .next()
                    .ok_or_else(|| bad("too few fields".into()))?
                    .parse::<f32>()
                    .map_err(|e| bad(format!("field: {e}")))
            })
            .collect()
    };
    let mut v = Values::default();
    let arr3 = |x: Vec<f32>| [x[0], x[1], x[2]];
    for item in list.items() {
        match item {
            Item::Space | Item::CrLf => {}
            Item::Position | Item::PositionExtended => v.position = Some(arr3(floats(3)?)),
            Item::Euler | Item::EulerExtended => v.euler_deg = Some(arr3(floats(3)?)),
            Item::DirectionCosines => {
                let x = floats(9)?;
                v.direction_cosines = Some(std::array::from_fn(|i| x[i]));
            }
            Item::Quaternion => {
                let x = floats(4)?;
                v.quaternion = Some([x[0], x[1], x[2], x[3]]);
            }
            Item::Timestamp
            | Item::FrameCount
            | Item::StylusFlag
            | Item::Distortion
            | Item::ExternalSync
            | Item::DigitalIo => {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let n = floats(1)?[0] as u32;
                match item {
                    Item::Timestamp => v.timestamp_ms = Some(n),
                    Item::FrameCount => v.frame_count = Some(n),
                    Item::StylusFlag => v.stylus = Some(n),
                    Item::Distortion => v.distortion = Some(n),
                    Item::ExternalSync => v.external_sync = Some(n),
                    _ => v.digital_io = Some(n),
                }
            }
        }
    }
    Ok(DataRecord {
        station,
        command,
        flag,
        values: v,
    })
}

/// The unit's `WhoAmI` text, and what could be read out of it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WhoAmI {
    /// The whole text, lines joined with `\n`.
    pub text: String,
    /// The first line (naming the unit).
    pub model: String,
    /// The firmware or version line's value, if present.
    pub firmware: Option<String>,
    /// The serial number line's value, if present.
    pub serial: Option<String>,
}

/// Parses a `WhoAmI` reply (a binary payload, or ASCII text).
pub fn parse_who_am_i(bytes: &[u8]) -> Result<WhoAmI, RecordError> {
    let raw = String::from_utf8_lossy(bytes);
    let lines: Vec<&str> = raw
        .split(['\r', '\n'])
        .map(|l| l.trim_matches(|c: char| c.is_whitespace() || c == '\0'))
        .filter(|l| !l.is_empty())
        .collect();
    let text = lines.join("\n");
    let printable = text.chars().filter(char::is_ascii_graphic).count();
    if printable < 8 {
        return Err(RecordError::NotWhoAmI { len: bytes.len() });
    }
    let value_of = |key: &str| {
        lines
            .iter()
            .find(|l| l.to_ascii_lowercase().contains(key))
            .map(|l| l.split_once(':').map_or(*l, |(_, v)| v).trim().to_owned())
    };
    Ok(WhoAmI {
        model: lines.first().map(|s| (*s).to_owned()).unwrap_or_default(),
        firmware: value_of("firmware").or_else(|| value_of("version")),
        serial: value_of("serial"),
        text,
    })
}

/// The detected and active station maps of a `^U0` reply (bit `n−1` for station `n`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StationMaps {
    /// Stations with a receiver plugged in.
    pub detected: u32,
    /// Stations that output records.
    pub active: u32,
}

fn bits(map: u32) -> Vec<Station> {
    (1..=MAX_STATION)
        .filter(|s| map & (1 << (s - 1)) != 0)
        .collect()
}

impl StationMaps {
    /// Detected stations, ascending.
    pub fn detected_stations(&self) -> Vec<Station> {
        bits(self.detected)
    }

    /// Active stations, ascending.
    pub fn active_stations(&self) -> Vec<Station> {
        bits(self.active)
    }

    /// Stations both detected and active, ascending: the ones that will stream.
    pub fn streaming_stations(&self) -> Vec<Station> {
        bits(self.detected & self.active)
    }

    /// The binary payload: two u32 little-endian, detected then active.
    pub fn to_payload(&self) -> [u8; 8] {
        let mut out = [0u8; 8];
        out[..4].copy_from_slice(&self.detected.to_le_bytes());
        out[4..].copy_from_slice(&self.active.to_le_bytes());
        out
    }

    /// The ASCII reply (inferred layout): both maps as 8 hex digits, comma-separated.
    pub fn to_ascii(&self) -> String {
        format!("{:08X},{:08X}\r\n", self.detected, self.active)
    }

    /// Reads a binary `^U0` payload.
    pub fn from_payload(payload: &[u8]) -> Result<Self, RecordError> {
        let bad = |reason| RecordError::BadStationMap {
            reason,
            got: format!("{payload:02X?}"),
        };
        let (Some(d), Some(a)) = (payload.get(..4), payload.get(4..8)) else {
            return Err(bad("shorter than 8 bytes"));
        };
        let word = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        Ok(Self {
            detected: word(d),
            active: word(a),
        })
    }

    /// Reads an ASCII `^U0` reply: its last two hexadecimal words.
    pub fn from_ascii(text: &str) -> Result<Self, RecordError> {
        let words: Vec<&str> = text
            .split(|c: char| !c.is_ascii_hexdigit())
            .filter(|w| !w.is_empty())
            .collect();
        let bad = |reason| RecordError::BadStationMap {
            reason,
            got: text.to_owned(),
        };
        let [.., d, a] = words.as_slice() else {
            return Err(bad("fewer than two hexadecimal maps"));
        };
        let parse = |w: &str| {
            u32::from_str_radix(w, 16).map_err(|_| bad("map is not a 32-bit hexadecimal number"))
        };
        Ok(Self {
            detected: parse(d)?,
            active: parse(a)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
    fn replies_and_errors_are_typed_events() {
        let mut bytes = encode_record(1, WHO_AM_I, 0, b"Polhemus Liberty\r\n");
        let maps = StationMaps {
            detected: 0b1111,
            active: 0b0111,
        };
        bytes.extend(encode_record(1, STATION_ENABLE, 0, &maps.to_payload()));
        bytes.extend(encode_record(1, b'Z', 1, &[]));
        let mut d = Decoder::new();
        d.push(&bytes);
        let events = drain(&mut d);
        assert_eq!(events.len(), 3);
        let Event::Reply { payload, .. } = &events[1] else {
            panic!("{events:?}")
        };
        let got = StationMaps::from_payload(payload).unwrap();
        assert_eq!(got.streaming_stations(), vec![1, 2, 3]);
        assert_eq!(
            events[2],
            Event::Error {
                command: b'Z',
                station: 1,
                code: ErrorCode::InvalidCommand
            }
        );
    }

    #[test]
    fn runtime_letters_flag_records() {
        let list = OutputList::capture();
        let mut r = record(2, 9);
        r.flag = Some('u');
        let mut d = decoder();
        d.push(&encode_data(&r, &list));
        assert_eq!(d.next_event_at_pause(), Some(Event::Data(r)));
    }

    #[test]
    fn ascii_records_round_trip() {
        let list = OutputList::new([Item::FrameCount, Item::Position, Item::Euler, Item::CrLf]);
        let r = record(12, 77);
        let line = encode_ascii(&r, &list);
        assert!(line.starts_with("12C "));
        assert!(line.ends_with("\r\n"));
        let back = parse_ascii(&line, &list).unwrap();
        assert_eq!(back.station, 12);
        assert_eq!(back.values.frame_count, Some(77));
        assert_eq!(back.values.position, r.values.position);
    }

    #[test]
    fn who_am_i_and_ascii_station_maps_parse() {
        let w = parse_who_am_i(
            b"\r\nPolhemus LIBERTY 16\r\nFirmware version: 3.1.0\r\nSerial number: L16-123\r\n\0",
        )
        .unwrap();
        assert_eq!(w.model, "Polhemus LIBERTY 16");
        assert_eq!(w.firmware.as_deref(), Some("3.1.0"));
        assert_eq!(w.serial.as_deref(), Some("L16-123"));
        assert!(parse_who_am_i(b"\r\n\0").is_err());
        let m = StationMaps::from_ascii("0000001F,0000000F\r\n").unwrap();
        assert_eq!(m.active_stations(), vec![1, 2, 3, 4]);
        assert!(StationMaps::from_ascii("zz").is_err());
    }

    proptest! {
        // PROPTEST_CASES=200000 for a long run.
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000)
        ))]
        #[test]
        fn random_input_never_panics(
            bytes in proptest::collection::vec(any::<u8>(), 0..600),
            chunk in 1usize..64,
            magic_at in proptest::collection::vec(0usize..600, 0..8),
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
            let mut d = decoder();
            let mut n = 0u64;
            for c in bytes.chunks(chunk) {
                d.push(c);
                while d.next_event().is_some() { n += 1; }
            }
            while d.next_event_at_pause().is_some() { n += 1; }
            prop_assert_eq!(d.stats().records, n);
            prop_assert_eq!(d.stats().bytes, bytes.len() as u64);
            prop_assert!(d.pending() <= HEADER_LEN + MAX_REPLY_PAYLOAD);
            let _ = parse_who_am_i(&bytes);
            let _ = StationMaps::from_payload(&bytes);
            let _ = StationMaps::from_ascii(&String::from_utf8_lossy(&bytes));
            let _ = parse_ascii(&String::from_utf8_lossy(&bytes), &OutputList::capture());
        }
    }
}
