//! OpenIGTLink messages with the version 1 header (protocol versions 1 and 2), and
//! the `TRANSFORM` body.
//!
//! The header, 58 bytes, big-endian: `V` (u16, 1), `TYPE` (12 ASCII bytes, zero
//! padded), `DEVICE_NAME` (20), `TIME_STAMP` (u64: seconds since 1970 in the high 32
//! bits, the fraction of a second in the low 32), `BODY_SIZE` (u64), `CRC` (u64, of the
//! body, [`crate::crc64`]). `TRANSFORM`'s body is the upper 3 × 4 of a homogeneous
//! matrix as twelve big-endian `float32`, column by column: `R11 R21 R31 R12 R22 R32
//! R13 R23 R33 TX TY TZ`, translation in millimetres.
//!
//! ```
//! use phalanx_igtl::message::{decode, encode_transform, Timestamp};
//! use phalanx_core::math::{Rotation3, Vector3};
//! let mut bytes = Vec::new();
//! encode_transform(&mut bytes, "distal", Timestamp::from_secs(1.5), &Rotation3::identity(), &Vector3::new(1.0, 2.0, 3.0));
//! let (message, used) = decode(&bytes).unwrap().unwrap();
//! assert_eq!((used, message.type_name.as_str(), message.device_name.as_str()), (106, "TRANSFORM", "distal"));
//! assert_eq!(message.transform().unwrap()[9..], [1.0, 2.0, 3.0]);
//! ```

use crate::crc64::crc64;
use phalanx_core::math::{Rotation3, Vector3};

/// The header's size, bytes.
pub const HEADER_SIZE: usize = 58;
/// A `TRANSFORM` body's size, bytes.
pub const TRANSFORM_BODY_SIZE: usize = 48;
/// A whole `TRANSFORM` message, bytes.
pub const TRANSFORM_MESSAGE_SIZE: usize = HEADER_SIZE + TRANSFORM_BODY_SIZE;
/// The header version this crate writes.
pub const HEADER_VERSION: u16 = 1;
/// The longest type name.
pub const TYPE_SIZE: usize = 12;
/// The longest device name.
pub const DEVICE_NAME_SIZE: usize = 20;

/// The header's time stamp: 32.32 fixed-point seconds since 1970-01-01 UTC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp(pub u64);

impl Timestamp {
    /// From seconds since 1970 (negative or non-finite: 0, "unused").
    pub fn from_secs(secs: f64) -> Self {
        if !(secs.is_finite() && secs >= 0.0) {
            return Self(0);
        }
        let whole = secs.floor();
        // The fraction in units of 2⁻³² s, rounded to nearest; seconds fit 32 bits until 2106.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let (s, frac) = (
            whole as u64 & 0xFFFF_FFFF,
            (((secs - whole) * 4_294_967_296.0).round() as u64).min(0xFFFF_FFFF),
        );
        Self((s << 32) | frac)
    }

    /// Seconds since 1970.
    pub fn secs(self) -> f64 {
        (self.0 >> 32) as f64 + (self.0 & 0xFFFF_FFFF) as f64 / 4_294_967_296.0
    }
}

/// The twelve `float32` of a `TRANSFORM` body: a rotation's columns, then the
/// translation (mm).
pub fn transform_body(rotation: &Rotation3, translation_mm: &Vector3) -> [f32; 12] {
    let m = rotation.matrix();
    let mut out = [0f32; 12];
    for col in 0..3 {
        for row in 0..3 {
            #[allow(clippy::cast_possible_truncation)]
            let v = m[(row, col)] as f32;
            out[3 * col + row] = v;
        }
    }
    for row in 0..3 {
        #[allow(clippy::cast_possible_truncation)]
        let v = translation_mm[row] as f32;
        out[9 + row] = v;
    }
    out
}

fn name_field<const N: usize>(name: &str) -> [u8; N] {
    let mut field = [0u8; N];
    // ASCII only, cut to the field (the protocol's names are ASCII).
    for (f, b) in field.iter_mut().zip(name.bytes().filter(u8::is_ascii)) {
        *f = b;
    }
    field
}

/// Appends a whole message (header and body) to `out`.
pub fn encode(
    out: &mut Vec<u8>,
    type_name: &str,
    device_name: &str,
    timestamp: Timestamp,
    body: &[u8],
) {
    out.reserve(HEADER_SIZE + body.len());
    out.extend_from_slice(&HEADER_VERSION.to_be_bytes());
    out.extend_from_slice(&name_field::<TYPE_SIZE>(type_name));
    out.extend_from_slice(&name_field::<DEVICE_NAME_SIZE>(device_name));
    out.extend_from_slice(&timestamp.0.to_be_bytes());
    out.extend_from_slice(&(body.len() as u64).to_be_bytes());
    out.extend_from_slice(&crc64(body).to_be_bytes());
    out.extend_from_slice(body);
}

/// Appends a `TRANSFORM` message of a pose (rotation, translation in mm).
pub fn encode_transform(
    out: &mut Vec<u8>,
    device_name: &str,
    timestamp: Timestamp,
    rotation: &Rotation3,
    translation_mm: &Vector3,
) {
    let mut body = [0u8; TRANSFORM_BODY_SIZE];
    for (chunk, v) in body
        .chunks_exact_mut(4)
        .zip(transform_body(rotation, translation_mm))
    {
        chunk.copy_from_slice(&v.to_be_bytes());
    }
    encode(out, "TRANSFORM", device_name, timestamp, &body);
}

/// A message read back (for clients and tests).
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// Header version.
    pub version: u16,
    /// `TRANSFORM`, ….
    pub type_name: String,
    /// The device name.
    pub device_name: String,
    /// The time stamp.
    pub timestamp: Timestamp,
    /// The body.
    pub body: Vec<u8>,
}

impl Message {
    /// A `TRANSFORM` body's twelve values, if this is one.
    pub fn transform(&self) -> Option<[f32; 12]> {
        if self.type_name != "TRANSFORM" || self.body.len() != TRANSFORM_BODY_SIZE {
            return None;
        }
        let mut out = [0f32; 12];
        for (v, c) in out.iter_mut().zip(self.body.chunks_exact(4)) {
            *v = f32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        }
        Some(out)
    }
}

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The body's CRC is not the header's.
    #[error("{device_name}: body CRC {computed:#018x}, header says {stated:#018x}")]
    Crc {
        /// The message's device.
        device_name: String,
        /// Computed from the body.
        computed: u64,
        /// In the header.
        stated: u64,
    },
    /// A body size no message has.
    #[error("body size {0} is not plausible")]
    BodySize(u64),
}

fn text(field: &[u8]) -> String {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..end]).into_owned()
}

/// Decodes the first message of `bytes`: `Ok(None)` when more bytes are needed, else the
/// message and the bytes it took; the body's CRC is checked.
pub fn decode(bytes: &[u8]) -> Result<Option<(Message, usize)>, DecodeError> {
    if bytes.len() < HEADER_SIZE {
        return Ok(None);
    }
    let u64_at = |at: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[at..at + 8]);
        u64::from_be_bytes(b)
    };
    let body_size = u64_at(42);
    let size = usize::try_from(body_size)
        .ok()
        .filter(|&s| s <= 1 << 30)
        .ok_or(DecodeError::BodySize(body_size))?;
    if bytes.len() < HEADER_SIZE + size {
        return Ok(None);
    }
    let body = bytes[HEADER_SIZE..HEADER_SIZE + size].to_vec();
    let device_name = text(&bytes[14..34]);
    let stated = u64_at(50);
    let computed = crc64(&body);
    if computed != stated {
        return Err(DecodeError::Crc {
            device_name,
            computed,
            stated,
        });
    }
    Ok(Some((
        Message {
            version: u16::from_be_bytes([bytes[0], bytes[1]]),
            type_name: text(&bytes[2..14]),
            device_name,
            timestamp: Timestamp(u64_at(34)),
            body,
        },
        HEADER_SIZE + size,
    )))
}
