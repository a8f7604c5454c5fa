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
//!
//! `decode` holds the decoder, `encode` the encoder; both are re-exported here.

mod decode;
mod encode;
#[cfg(test)]
mod tests;

pub use decode::{Decoder, read_values};
pub use encode::{encode_data, encode_error, encode_record, write_values};

use crate::protocol::{self, CONFIG_ID, ErrorCode, Format, USB_BUFFERING};
use phalanx_core::sample::Station;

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
