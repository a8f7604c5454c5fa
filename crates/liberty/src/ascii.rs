//! The Liberty's ASCII output (`F0`, the power-on format): the 5-character
//! response header (table 2-1, p. 19), P&O records laid out by the output list
//! (table 2-19, p. 39; appendix B-1) and the fixed-width numbers of the query
//! replies. A unit left in ASCII by another program speaks this until told `F1`.
//!
//! The manual gives widths but not every separator; what phalanx writes where it
//! is silent (and reads leniently) is listed in the crate README.

use crate::protocol::{Item, OutputList, is_runtime_letter};
use crate::record::{DataRecord, Values};
use phalanx_core::sample::Station;
use std::fmt::Write as _;

/// A number right-aligned in `width` with `decimals` (the manual's `Sxxx.xxx`:
/// the sign or a blank, then the digits).
pub fn fixed(out: &mut String, v: f32, width: usize, decimals: usize) {
    let _ = write!(out, "{v:width$.decimals$}");
}

/// A number in the extended format `Sx.xxxxxxESxxx` (table 2-19, items 3 and 5):
/// a blank or `-`, six decimals, an exponent of three digits with its sign.
pub fn extended(out: &mut String, v: f32) {
    let text = format!("{:.6e}", v.abs());
    let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let sign = if v.is_sign_negative() && v != 0.0 {
        '-'
    } else {
        ' '
    };
    let esign = if exponent < 0 { '-' } else { '+' };
    let _ = write!(out, "{sign}{mantissa}E{esign}{:03}", exponent.abs());
}

/// The 5-character ASCII header: two station digits (`00` when not applicable),
/// the command letter, the error indicator (a blank when none) and a blank.
pub fn header(station: Station, letter: u8, error: u8) -> String {
    format!(
        "{station:02}{}{} ",
        char::from(letter),
        char::from(if error == 0 { b' ' } else { error })
    )
}

/// An ASCII P&O record (appendix B-1): the header with the initiating command,
/// then each item of the list. Items 2 and 4 are `Sxxx.xxxB`, 3 and 5
/// `Sx.xxxxxxESxxxB`, 6 three lines of `3(Sx.xxxxxB)` CR LF, 7 `4(Sx.xxxxxB)`,
/// 10-12 one digit; the counters 8 and 9 (`A1 ~ A10`) are followed by a blank,
/// which the manual leaves open, so that two of them never run together.
pub fn encode_record(record: &DataRecord, list: &OutputList) -> String {
    let flag = record.flag.and_then(|c| u8::try_from(c).ok()).unwrap_or(0);
    let mut s = header(record.station, record.command, flag);
    let v = &record.values;
    let floats = |s: &mut String, values: &[f32], width: usize, decimals: usize| {
        for x in values {
            fixed(s, *x, width, decimals);
            s.push(' ');
        }
    };
    for item in list.items() {
        match item {
            Item::Space => s.push(' '),
            Item::CrLf => s.push_str("\r\n"),
            Item::Position => floats(&mut s, &v.position.unwrap_or_default(), 8, 3),
            Item::Euler => floats(&mut s, &v.euler_deg.unwrap_or_default(), 8, 3),
            Item::PositionExtended | Item::EulerExtended => {
                let values = if *item == Item::PositionExtended {
                    v.position
                } else {
                    v.euler_deg
                };
                for x in values.unwrap_or_default() {
                    extended(&mut s, x);
                    s.push(' ');
                }
            }
            Item::DirectionCosines => {
                let m = v.direction_cosines.unwrap_or_default();
                for row in m.chunks(3) {
                    floats(&mut s, row, 8, 5);
                    s.push_str("\r\n");
                }
            }
            Item::Quaternion => floats(&mut s, &v.quaternion.unwrap_or_default(), 8, 5),
            Item::Timestamp => {
                let _ = write!(s, "{} ", v.timestamp_ms.unwrap_or(0));
            }
            Item::FrameCount => {
                let _ = write!(s, "{} ", v.frame_count.unwrap_or(0));
            }
            Item::StylusFlag => {
                let _ = write!(s, "{}", v.stylus.unwrap_or(0));
            }
            Item::Distortion => {
                let _ = write!(s, "{}", v.distortion.unwrap_or(0));
            }
            Item::ExternalSync => {
                let _ = write!(s, "{}", v.external_sync.unwrap_or(0));
            }
        }
    }
    s
}

/// Where an ASCII P&O record's header puts its fields: appendix B-1 and table
/// 2-1 have the command letter at byte 2; table 2-46 (the `P` reply, p. 63)
/// leaves it out. Both are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordLayout {
    /// Station, command letter, error indicator, blank (appendix B-1).
    WithCommand,
    /// Station, error indicator, blank (table 2-46).
    WithoutCommand,
}

/// What [`parse_record`] made of the bytes from a record header on.
#[derive(Debug, Clone, PartialEq)]
pub enum Parsed {
    /// A record, and how many bytes it took.
    Record(DataRecord, usize),
    /// The bytes end inside the record.
    NeedMore,
    /// Not a record of this list.
    Invalid,
}

/// The layout of an ASCII P&O record header at the start of `bytes`, its
/// station, command letter and flag, or `None` when the bytes start no record.
pub fn record_header(bytes: &[u8]) -> Option<(RecordLayout, Station, u8, Option<char>)> {
    let [d0, d1, b2, b3, rest @ ..] = bytes else {
        return None;
    };
    if !(d0.is_ascii_digit() && d1.is_ascii_digit()) {
        return None;
    }
    let station = (d0 - b'0') * 10 + (d1 - b'0');
    if !(1..=16).contains(&station) {
        return None;
    }
    let flag = |b: u8| match b {
        b' ' => Some(None),
        b if is_runtime_letter(b) => Some(Some(char::from(b))),
        _ => None,
    };
    if matches!(b2, b'P' | b'C' | b'p' | b'c')
        && rest.first() == Some(&b' ')
        && let Some(f) = flag(*b3)
    {
        return Some((
            RecordLayout::WithCommand,
            station,
            b2.to_ascii_uppercase(),
            f,
        ));
    }
    // Table 2-46's layout, only where it cannot be a reply header: a blank or a
    // runtime letter that no query reply uses as its command letter.
    if *b3 == b' '
        && matches!(
            b2,
            b' ' | b'a' | b'b' | b'c' | b'f' | b'g' | b'C' | b'E' | b'I'
        )
    {
        return flag(*b2).map(|f| (RecordLayout::WithoutCommand, station, b'P', f));
    }
    None
}

/// Reads an ASCII P&O record laid out by `list` from the start of `bytes`.
/// `at_pause`: no more bytes are coming for now, so a number at the very end is
/// complete.
pub fn parse_record(bytes: &[u8], list: &OutputList, at_pause: bool) -> Parsed {
    let Some((layout, station, command, flag)) = record_header(bytes) else {
        return Parsed::Invalid;
    };
    let mut at = match layout {
        RecordLayout::WithCommand => 5,
        RecordLayout::WithoutCommand => 4,
    };
    let mut v = Values::default();
    for item in list.items() {
        let step = match item {
            Item::Space => {
                if bytes.get(at) == Some(&b' ') {
                    at += 1;
                }
                Ok(())
            }
            Item::CrLf => crlf(bytes, &mut at),
            Item::Position | Item::PositionExtended => {
                floats::<3>(bytes, &mut at, at_pause).map(|x| v.position = Some(x))
            }
            Item::Euler | Item::EulerExtended => {
                floats::<3>(bytes, &mut at, at_pause).map(|x| v.euler_deg = Some(x))
            }
            Item::DirectionCosines => (|| {
                let mut m = [0.0f32; 9];
                for row in 0..3 {
                    let r = floats::<3>(bytes, &mut at, at_pause)?;
                    m[row * 3..row * 3 + 3].copy_from_slice(&r);
                    crlf(bytes, &mut at)?;
                }
                v.direction_cosines = Some(m);
                Ok(())
            })(),
            Item::Quaternion => {
                floats::<4>(bytes, &mut at, at_pause).map(|x| v.quaternion = Some(x))
            }
            Item::Timestamp => counter(bytes, &mut at, at_pause).map(|n| v.timestamp_ms = Some(n)),
            Item::FrameCount => counter(bytes, &mut at, at_pause).map(|n| v.frame_count = Some(n)),
            Item::StylusFlag => digit(bytes, &mut at).map(|d| v.stylus = Some(d)),
            Item::Distortion => digit(bytes, &mut at).map(|d| v.distortion = Some(d)),
            Item::ExternalSync => digit(bytes, &mut at).map(|d| v.external_sync = Some(d)),
        };
        match step {
            Ok(()) => {}
            Err(Stop::NeedMore) => return Parsed::NeedMore,
            Err(Stop::Invalid) => return Parsed::Invalid,
        }
    }
    Parsed::Record(
        DataRecord {
            station,
            command,
            flag,
            values: v,
        },
        at,
    )
}

enum Stop {
    NeedMore,
    Invalid,
}

fn skip_blanks(bytes: &[u8], at: &mut usize) {
    while bytes.get(*at) == Some(&b' ') {
        *at += 1;
    }
}

fn crlf(bytes: &[u8], at: &mut usize) -> Result<(), Stop> {
    skip_blanks(bytes, at);
    match bytes.get(*at..) {
        Some([b'\r', b'\n', ..]) => *at += 2,
        Some([b'\n', ..]) => *at += 1,
        Some([] | [b'\r']) | None => return Err(Stop::NeedMore),
        Some(_) => return Err(Stop::Invalid),
    }
    Ok(())
}

/// The next blank-separated token; `NeedMore` when it may go on past the bytes.
fn token<'a>(bytes: &'a [u8], at: &mut usize, at_pause: bool) -> Result<&'a str, Stop> {
    skip_blanks(bytes, at);
    let start = *at;
    let len = bytes[start.min(bytes.len())..]
        .iter()
        .position(|b| matches!(b, b' ' | b'\r' | b'\n'));
    let end = match len {
        Some(n) => start + n,
        None if at_pause && start < bytes.len() => bytes.len(),
        None => return Err(Stop::NeedMore),
    };
    if end == start {
        return Err(Stop::Invalid);
    }
    *at = end;
    std::str::from_utf8(&bytes[start..end]).map_err(|_| Stop::Invalid)
}

fn floats<const N: usize>(bytes: &[u8], at: &mut usize, at_pause: bool) -> Result<[f32; N], Stop> {
    let mut out = [0.0f32; N];
    for o in &mut out {
        let t = token(bytes, at, at_pause)?;
        *o = t.parse::<f32>().map_err(|_| Stop::Invalid)?;
        if !o.is_finite() {
            return Err(Stop::Invalid);
        }
    }
    Ok(out)
}

fn counter(bytes: &[u8], at: &mut usize, at_pause: bool) -> Result<u32, Stop> {
    let t = token(bytes, at, at_pause)?;
    if !t.bytes().all(|b| b.is_ascii_digit()) {
        return Err(Stop::Invalid);
    }
    t.parse().map_err(|_| Stop::Invalid)
}

fn digit(bytes: &[u8], at: &mut usize) -> Result<i32, Stop> {
    skip_blanks(bytes, at);
    match bytes.get(*at) {
        Some(b) if b.is_ascii_digit() => {
            *at += 1;
            Ok(i32::from(b - b'0'))
        }
        Some(_) => Err(Stop::Invalid),
        None => Err(Stop::NeedMore),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(command: u8) -> DataRecord {
        DataRecord {
            station: 1,
            command,
            flag: None,
            values: Values {
                position: Some([16.082, -0.387, 0.713]),
                euler_deg: Some([3.051, 1.126, -0.674]),
                ..Values::default()
            },
        }
    }

    #[test]
    fn the_power_on_record_reads_as_on_page_6() {
        // p. 6: "01 16.082 -0.387 0.713 3.051 1.126 -0.674" (blanks collapsed).
        let line = encode_record(&record(b'P'), &OutputList::power_on());
        assert_eq!(
            line,
            "01P    16.082   -0.387    0.713    3.051    1.126   -0.674 \r\n"
        );
        let Parsed::Record(r, n) = parse_record(line.as_bytes(), &OutputList::power_on(), false)
        else {
            panic!()
        };
        assert_eq!(n, line.len());
        assert_eq!(r, record(b'P'));
        // Table 2-46's layout, without the command letter, reads the same.
        let short = "01    16.082   -0.387    0.713    3.051    1.126   -0.674\r\n";
        let Parsed::Record(r, _) = parse_record(short.as_bytes(), &OutputList::power_on(), false)
        else {
            panic!()
        };
        assert_eq!(r.values, record(b'P').values);
    }

    #[test]
    fn every_item_round_trips_and_a_cut_record_asks_for_more() {
        let list = OutputList::new(Item::ALL);
        let mut r = record(b'C');
        r.flag = Some('u');
        r.values.direction_cosines = Some([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        r.values.quaternion = Some([1.0, 0.0, 0.0, 0.0]);
        r.values.timestamp_ms = Some(4_000_000_000);
        r.values.frame_count = Some(12);
        r.values.stylus = Some(1);
        r.values.distortion = Some(2);
        r.values.external_sync = Some(0);
        let text = encode_record(&r, &list);
        let Parsed::Record(back, n) = parse_record(text.as_bytes(), &list, false) else {
            panic!("{text:?}")
        };
        assert_eq!(n, text.len());
        assert_eq!(back.values.position, r.values.position);
        assert_eq!(back.values.distortion, Some(2));
        assert_eq!(back.values.timestamp_ms, Some(4_000_000_000));
        assert_eq!(back.flag, Some('u'));
        for cut in 0..text.len() {
            let got = parse_record(&text.as_bytes()[..cut], &list, false);
            assert!(
                matches!(got, Parsed::NeedMore | Parsed::Invalid),
                "cut {cut}: {got:?}"
            );
        }
    }

    #[test]
    fn extended_numbers_have_three_exponent_digits() {
        let mut s = String::new();
        extended(&mut s, -12.5);
        s.push('|');
        extended(&mut s, 0.00125);
        s.push('|');
        extended(&mut s, 0.0);
        assert_eq!(s, "-1.250000E+001| 1.250000E-003| 0.000000E+000");
        assert_eq!("-1.250000E+001".parse::<f32>(), Ok(-12.5));
    }
}
