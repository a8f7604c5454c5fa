//! Query replies read into values, in either format: the binary bodies of the
//! command reference (every one 4-byte integers or floats, pp. 23-78) and the
//! fixed-width ASCII bodies (read by whitespace, since widths vary with sign and
//! magnitude).

use crate::protocol::{Format, printable};
use crate::record::{RecordError, Reply};
use phalanx_core::sample::{MAX_STATION, Station};

fn bad(reply: &Reply, reason: impl Into<String>) -> RecordError {
    RecordError::BadReply {
        command: printable(&[reply.command]),
        reason: reason.into(),
        got: match reply.format {
            Format::Binary => format!("{:02X?}", reply.body),
            Format::Ascii => String::from_utf8_lossy(&reply.body).into_owned(),
        },
    }
}

fn text(reply: &Reply) -> String {
    String::from_utf8_lossy(&reply.body).into_owned()
}

/// One integer (I): `F`, `U`, `R`, `D`, `L`, `Z`, `^E`, `@B` (tables 2-8 to 2-45).
pub fn int(reply: &Reply) -> Result<i32, RecordError> {
    match reply.format {
        // A shorter body (a unit of other firmware) is read as the integer's
        // low bytes, little-endian.
        Format::Binary => match reply.body.as_slice() {
            [] => Err(bad(reply, "expected a 4-byte integer")),
            b => {
                let mut word = [0u8; 4];
                for (w, x) in word.iter_mut().zip(b) {
                    *w = *x;
                }
                Ok(i32::from_le_bytes(word))
            }
        },
        Format::Ascii => text(reply)
            .split_whitespace()
            .next()
            .and_then(|t| t.parse().ok())
            .ok_or_else(|| bad(reply, "expected a number")),
    }
}

/// `n` floats (FL): `H` (3), `G` (3), `B` (3), `N` (3), `X`/`Y` (4), `A` (9).
pub fn floats(reply: &Reply, n: usize) -> Result<Vec<f32>, RecordError> {
    let out: Vec<f32> = match reply.format {
        Format::Binary => reply
            .body
            .chunks_exact(4)
            .take(n)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
        Format::Ascii => text(reply)
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .take(n)
            .collect(),
    };
    if out.len() < n || out.iter().any(|v| !v.is_finite()) {
        return Err(bad(reply, format!("expected {n} numbers")));
    }
    Ok(out)
}

/// The item codes of an `O` reply: binary integers ended by −1 (table 2-21,
/// p. 40; a body without the −1 ends at its end), ASCII numbers separated by blanks.
pub fn output_list(reply: &Reply) -> Result<Vec<i64>, RecordError> {
    let codes: Vec<i64> = match reply.format {
        Format::Binary => reply
            .body
            .chunks_exact(4)
            .map(|b| i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])))
            .take_while(|c| *c != -1)
            .collect(),
        Format::Ascii => {
            let mut codes = Vec::new();
            for t in text(reply).split_whitespace() {
                codes.push(
                    t.parse()
                        .map_err(|_| bad(reply, format!("{t:?} is no item code")))?,
                );
            }
            codes
        }
    };
    if codes.is_empty() {
        return Err(bad(reply, "no items"));
    }
    Ok(codes)
}

/// The detected and active stations of a `^U` reply (bit `n−1` for station `n`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StationMaps {
    /// Stations with a receiver plugged in.
    pub detected: u16,
    /// Stations enabled and detected: the ones that output records (p. 55).
    pub active: u16,
}

fn bits(map: u16) -> Vec<Station> {
    (1..=MAX_STATION)
        .filter(|s| map & (1 << (s - 1)) != 0)
        .collect()
}

impl StationMaps {
    /// Detected stations, ascending.
    pub fn detected_stations(&self) -> Vec<Station> {
        bits(self.detected)
    }

    /// Active stations, ascending: the ones that stream.
    pub fn active_stations(&self) -> Vec<Station> {
        bits(self.active)
    }

    /// Stations both detected and active, ascending.
    pub fn streaming_stations(&self) -> Vec<Station> {
        bits(self.detected & self.active)
    }

    /// The binary body: one I, detected stations in the upper 16 bits, active in
    /// the lower (table 2-41, p. 55).
    pub fn to_payload(&self) -> [u8; 4] {
        ((u32::from(self.detected) << 16) | u32::from(self.active)).to_le_bytes()
    }

    /// Reads a `^U` reply: binary (one I), ASCII `^U0` (4 hex digits detected,
    /// 4 active, table 2-40) or ASCII `^U{station}` (16 digits 0/1 of the active
    /// states, table 2-39, which says nothing of detection: detected is then
    /// taken as active).
    pub fn parse(reply: &Reply) -> Result<Self, RecordError> {
        match reply.format {
            Format::Binary => {
                let word = u32::from_le_bytes(
                    reply
                        .body
                        .get(..4)
                        .and_then(|b| b.try_into().ok())
                        .ok_or_else(|| bad(reply, "expected a 4-byte bitmap"))?,
                );
                #[allow(clippy::cast_possible_truncation)]
                Ok(Self {
                    detected: (word >> 16) as u16,
                    active: word as u16,
                })
            }
            Format::Ascii => {
                let digits: String = text(reply)
                    .chars()
                    .filter(char::is_ascii_hexdigit)
                    .collect();
                if digits.len() == 16 && digits.chars().all(|c| c == '0' || c == '1') {
                    let active = digits
                        .chars()
                        .enumerate()
                        .filter(|(_, c)| *c == '1')
                        .fold(0u16, |m, (i, _)| m | 1 << i);
                    return Ok(Self {
                        detected: active,
                        active,
                    });
                }
                if digits.len() != 8 {
                    return Err(bad(reply, "expected 4 + 4 hexadecimal digits"));
                }
                let hex =
                    |s: &str| u16::from_str_radix(s, 16).map_err(|_| bad(reply, "not hexadecimal"));
                Ok(Self {
                    detected: hex(&digits[..4])?,
                    active: hex(&digits[4..])?,
                })
            }
        }
    }
}

/// The unit's `^V` identification (table 2-52/2-53, p. 71).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct WhoAmI {
    /// The whole text, lines joined with `\n`.
    pub text: String,
    /// The first line (naming the unit).
    pub model: String,
    /// Stations the unit supports: the binary sensor count, else the `N Stations` line.
    pub stations: Option<u8>,
    /// The tracker type of a binary reply (0 = LIBERTY).
    pub tracker_type: Option<u8>,
    /// The firmware package (`Firmware Packet Load:`), else the system controller's version.
    pub firmware: Option<String>,
}

impl WhoAmI {
    /// Reads a `^V` reply: binary (UC sensor count, UC tracker type, UC reserved,
    /// then the ASCII text) or ASCII text.
    pub fn parse(reply: &Reply) -> Result<Self, RecordError> {
        let body = reply.body.as_slice();
        // Text from the first byte on: a unit that sends no count and type.
        let text_only = body.len() >= 2
            && body[..2]
                .iter()
                .all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace());
        let (count, kind, raw) = match reply.format {
            Format::Binary if !text_only => {
                let [count, kind, _reserved, rest @ ..] = body else {
                    return Err(RecordError::NotWhoAmI { len: body.len() });
                };
                (Some(*count), Some(*kind), rest)
            }
            _ => (None, None, body),
        };
        let mut w = Self::from_text(raw)?;
        w.tracker_type = kind;
        if count.is_some() {
            w.stations = count;
        }
        Ok(w)
    }

    /// Reads the text of a `^V` reply.
    pub fn from_text(raw: &[u8]) -> Result<Self, RecordError> {
        let raw = String::from_utf8_lossy(raw);
        let lines: Vec<&str> = raw
            .split(['\r', '\n'])
            .map(|l| l.trim_matches(|c: char| c.is_whitespace() || c == '\0'))
            .filter(|l| !l.is_empty())
            .collect();
        let text = lines.join("\n");
        if text.chars().filter(char::is_ascii_graphic).count() < 8 {
            return Err(RecordError::NotWhoAmI { len: raw.len() });
        }
        let value_of = |key: &str| {
            lines
                .iter()
                .find(|l| l.to_ascii_lowercase().contains(key))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_owned())
                .filter(|v| !v.is_empty())
        };
        let stations = lines.iter().find_map(|l| {
            let words: Vec<&str> = l.split_whitespace().collect();
            words
                .windows(2)
                .find(|w| w[1].eq_ignore_ascii_case("stations"))
                .and_then(|w| w[0].parse().ok())
        });
        Ok(Self {
            model: lines.first().map(|s| (*s).to_owned()).unwrap_or_default(),
            stations,
            tracker_type: None,
            firmware: value_of("packet load").or_else(|| value_of("system controller")),
            text,
        })
    }
}

/// A `^X` reply: the configuration IDs (binary table 2-43: current, default,
/// slots 1-3, start-up; ASCII table 2-42: current, slots 1-3), trimmed of NULs
/// and blanks.
pub fn config_ids(reply: &Reply) -> Vec<String> {
    match reply.format {
        Format::Binary => reply
            .body
            .chunks(16)
            .map(|c| {
                String::from_utf8_lossy(c)
                    .trim_matches(|ch: char| ch == '\0' || ch.is_whitespace())
                    .to_owned()
            })
            .collect(),
        Format::Ascii => {
            let t = text(reply);
            let chars: Vec<char> = t.chars().collect();
            chars
                .chunks(17)
                .map(|c| {
                    c.iter()
                        .collect::<String>()
                        .trim_matches(|ch: char| ch == '\0' || ch.is_whitespace())
                        .to_owned()
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(format: Format, body: &[u8]) -> Reply {
        Reply {
            command: b'H',
            station: 1,
            format,
            body: body.to_vec(),
        }
    }

    #[test]
    fn both_formats_read() {
        let mut b = Vec::new();
        for v in [1.0f32, 0.0, 0.0] {
            b.extend(v.to_le_bytes());
        }
        assert_eq!(
            floats(&reply(Format::Binary, &b), 3).unwrap(),
            vec![1.0, 0.0, 0.0]
        );
        assert_eq!(
            floats(&reply(Format::Ascii, b"  1.000  0.000 -1.000"), 3).unwrap(),
            vec![1.0, 0.0, -1.0]
        );
        assert!(floats(&reply(Format::Ascii, b"  1.000"), 3).is_err());
        let mut o = Vec::new();
        for c in [2i32, 4, 1, -1] {
            o.extend(c.to_le_bytes());
        }
        assert_eq!(
            output_list(&reply(Format::Binary, &o)).unwrap(),
            vec![2, 4, 1]
        );
        assert_eq!(
            output_list(&reply(Format::Ascii, b"2 4 1")).unwrap(),
            vec![2, 4, 1]
        );
        assert_eq!(int(&reply(Format::Ascii, b"1")).unwrap(), 1);
        assert_eq!(int(&reply(Format::Binary, &4i32.to_le_bytes())).unwrap(), 4);
    }

    #[test]
    fn station_maps_of_every_form() {
        let m = StationMaps::parse(&reply(Format::Binary, &0x001F_000Fu32.to_le_bytes())).unwrap();
        assert_eq!(m.detected_stations(), vec![1, 2, 3, 4, 5]);
        assert_eq!(m.active_stations(), vec![1, 2, 3, 4]);
        let m = StationMaps::parse(&reply(Format::Ascii, b"001F000F")).unwrap();
        assert_eq!((m.detected, m.active), (0x1F, 0x0F));
        let m = StationMaps::parse(&reply(Format::Ascii, b"1010100000000000")).unwrap();
        assert_eq!(m.active_stations(), vec![1, 3, 5]);
        assert!(StationMaps::parse(&reply(Format::Ascii, b"zz")).is_err());
    }

    #[test]
    fn who_am_i_reads_the_table_2_52_text() {
        let mut body = vec![16, 0, 0];
        body.extend_from_slice(
            b"Polhemus LIBERTY 16 Stations\r\n\r\nSystem Controller Version: 3.1\r\nFirmware Packet Load: L-123\r\n",
        );
        let w = WhoAmI::parse(&Reply {
            command: crate::protocol::WHO_AM_I,
            station: 0,
            format: Format::Binary,
            body,
        })
        .unwrap();
        assert_eq!(w.model, "Polhemus LIBERTY 16 Stations");
        assert_eq!(w.stations, Some(16));
        assert_eq!(w.tracker_type, Some(0));
        assert_eq!(w.firmware.as_deref(), Some("L-123"));
        assert!(WhoAmI::from_text(b"\r\n\0").is_err());
    }
}
