//! The binary encoder the simulated Liberty writes with: frames with the header
//! of table 2-2 (p. 20), error responses with the manual's text, and P&O
//! payloads laid out by an output list.

use super::{DataRecord, HEADER_LEN, LIBERTY_MAGIC, Values};
use crate::protocol::{ErrorCode, Item, OutputList};
use phalanx_core::sample::Station;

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
