//! Encoding what the unit sends back (pp. 20-22): a query reply as a binary
//! header and body or the ASCII header, body and CR LF; an error as a binary
//! header with the manual's text, or the text alone in ASCII; the `^Z`
//! configuration record (tables 2-57, 2-58) and `^T`'s body (table 2-50).

use super::SimulatedLiberty;
use super::state::Config;
use crate::ascii;
use crate::protocol::{ErrorCode, Format, MAX_ITEMS, READ_CONFIG, Units};
use crate::record::{self, ascii_letter};
use phalanx_core::sample::Station;
use std::fmt::Write as _;

#[allow(clippy::cast_possible_truncation)]
pub(super) fn f32s(values: &[f64]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| (*v as f32).to_le_bytes())
        .collect()
}

pub(super) fn i32s(values: &[i32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

#[allow(clippy::cast_possible_truncation)]
pub(super) fn fixed(out: &mut String, values: &[f64], width: usize, decimals: usize, blank: bool) {
    for v in values {
        ascii::fixed(out, *v as f32, width, decimals);
        if blank {
            out.push(' ');
        }
    }
}

/// `^T`'s ASCII body (table 2-50): word 0, then the channels four to a line.
pub(super) fn bit_text(words: &[u32; 18]) -> String {
    let w = |i: usize| format!("0x{:08X}", words[i]);
    let line = |from: usize| -> String { (from..from + 4).map(&w).collect::<Vec<_>>().join(" ") };
    format!(
        "{}\r\n{}\r\n{}\r\n{}\r\n{}\r\n{}",
        w(0),
        line(1),
        line(5),
        w(9),
        line(10),
        line(14)
    )
}

impl SimulatedLiberty {
    /// A query reply in the current format: binary header and body, or the ASCII
    /// header (station, letter, blank error indicator, blank), body and CR LF.
    pub(super) fn reply(
        &self,
        code: u8,
        station: Station,
        binary: &[u8],
        ascii_body: &str,
    ) -> Vec<u8> {
        match self.state.format {
            Format::Binary => record::encode_record(station, code, 0, binary),
            Format::Ascii => {
                let mut s = ascii::header(station, ascii_letter(code), 0);
                s.push_str(ascii_body);
                s.push_str("\r\n");
                s.into_bytes()
            }
        }
    }

    pub(super) fn error(&mut self, code: u8, station: Station, error: ErrorCode) -> Vec<u8> {
        self.report.errors += 1;
        match self.state.format {
            Format::Binary => record::encode_error(station, code, error),
            Format::Ascii => format!("{}\r\n", error.text()).into_bytes(),
        }
    }

    /// A configuration name as the 16 bytes of a binary reply (15 characters and NUL).
    pub(super) fn id16(id: &str) -> [u8; 16] {
        let mut out = [0u8; 16];
        for (o, b) in out.iter_mut().zip(id.bytes().take(15)) {
            *o = b;
        }
        out
    }

    /// `^Z`: table 2-58 (binary) or 2-57 (ASCII).
    pub(super) fn config_reply(&self, c: &Config) -> Vec<u8> {
        match self.state.format {
            Format::Binary => {
                let mut b = Vec::with_capacity(2376);
                b.extend_from_slice(&Self::id16(&c.id));
                let port = u32::from(c.baud_code) | u32::from(c.parity) << 3;
                b.extend_from_slice(&port.to_le_bytes());
                let mode = u32::from(self.continuous)
                    | u32::from(c.format == Format::Binary) << 1
                    | u32::from(c.units == Units::Centimetres) << 2
                    | u32::from(c.sync) << 3
                    | u32::from(c.compensation) << 8
                    | u32::from(c.enabled) << 10
                    | u32::from(c.echo) << 26
                    | u32::from(c.buffering) << 27;
                b.extend_from_slice(&mode.to_le_bytes());
                b.extend(f32s(&c.attitude_filter));
                b.extend(f32s(&c.position_filter));
                b.extend(f32s(&c.mounting));
                b.extend(i32s(&[i32::from(c.rate.code())]));
                for s in &c.stations {
                    b.extend(f32s(&s.alignment));
                    b.extend(f32s(&s.hemisphere));
                    b.extend(f32s(&s.boresight_ref));
                    b.extend(i32s(&[i32::from(s.stylus_mode)]));
                }
                for s in &c.stations {
                    let mut codes: Vec<i32> =
                        s.list.items().iter().map(|i| i32::from(i.code())).collect();
                    codes.resize(MAX_ITEMS, -1);
                    b.extend(i32s(&codes));
                }
                record::encode_record(0, READ_CONFIG, 0, &b)
            }
            Format::Ascii => {
                let yes = |v: bool| if v { "Yes" } else { "No" };
                let on = |v: bool| if v { "On" } else { "Off" };
                let baud = match c.baud_code {
                    5 => 384,
                    6 => 576,
                    _ => 1152,
                };
                let mut s = format!("00z {}\r\n\r\n", c.id);
                let _ = write!(
                    s,
                    "Binary: {}\r\nMetric: {}\r\nSync Mode: {}\r\nFrame Rate: {}\r\n\
                     Verbosity Level: 1\r\nEcho Mode: {}\r\n\r\n\
                     RS-232 Baud Rate: {baud}\r\nRS-232 Parity: {}\r\n\r\n",
                    yes(c.format == Format::Binary),
                    yes(c.units == Units::Centimetres),
                    u8::from(c.sync),
                    c.rate.code(),
                    on(c.echo),
                    c.parity
                );
                for (name, filt) in [
                    ("Position", c.position_filter),
                    ("Attitude", c.attitude_filter),
                ] {
                    for (label, v) in [
                        "Filter Sensitivity",
                        "Filter Low Value",
                        "Filter High Value",
                        "Transition Rate Maximum Value",
                    ]
                    .iter()
                    .zip(filt)
                    {
                        let mut n = String::new();
                        fixed(&mut n, &[v], 6, 3, false);
                        let _ = write!(s, "{name} {label}: {n}\r\n");
                    }
                    s.push_str("\r\n");
                }
                let mut g = String::new();
                fixed(&mut g, &c.mounting, 8, 3, true);
                let _ = write!(
                    s,
                    "Mounting Frame Angle: {g}\r\n\r\nCompensation: {}\r\n\r\nBuffering: {}\r\n",
                    c.compensation,
                    on(c.buffering)
                );
                for (i, st) in c.stations.iter().enumerate() {
                    let list: Vec<String> = st.list.codes().iter().map(u8::to_string).collect();
                    let mut h = String::new();
                    fixed(&mut h, &st.hemisphere, 6, 3, true);
                    let mut b = String::new();
                    fixed(&mut b, &st.boresight_ref, 6, 2, true);
                    let rows: Vec<String> = st
                        .alignment
                        .chunks(3)
                        .map(|r| {
                            let mut t = String::new();
                            fixed(&mut t, r, 7, 2, true);
                            t
                        })
                        .collect();
                    let _ = write!(
                        s,
                        "Station {}\r\nOutput List: {} \r\nHemisphere: {h}\r\n\
                         Boresight Reference Angles: {b}\r\nStylus Function: {}\r\n\
                         Alignment Coordinates:\r\nOrigin Coordinates: {}\r\n\
                         Pos X-Axis: {}\r\nPos Y-Axis: {}\r\n",
                        i + 1,
                        list.join(" "),
                        if st.stylus_mode == 0 {
                            "Marker"
                        } else {
                            "Point/Track Mode"
                        },
                        rows[0],
                        rows[1],
                        rows[2]
                    );
                }
                s.into_bytes()
            }
        }
    }
}
