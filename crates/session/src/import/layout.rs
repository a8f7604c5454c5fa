//! `LAYOUT.json` (FORMATS.md, "Importing recordings made elsewhere"): where another
//! tool's CSV keeps each receiver's position and orientation, in which units, and what
//! its time and frame columns are.

use crate::error::{Problem, SessionError};
use crate::json::{self, Doc, Node, Value};
use crate::table::read_bytes;
use phalanx_core::sample::{MAX_STATION, Station};
use std::path::Path;

/// The `format` tag of a layout.
pub const LAYOUT_FORMAT: &str = "phalanx-layout/1";

/// The unit positions are in. Never guessed: a layout or `--units` states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Units {
    /// Inches (the Liberty's power-on default, `U0`).
    Inch,
    /// Centimetres (`U1`).
    Centimetre,
    /// Millimetres.
    Millimetre,
    /// Metres.
    Metre,
}

impl Units {
    /// Millimetres per unit.
    pub fn mm(self) -> f64 {
        match self {
            Units::Inch => 25.4,
            Units::Centimetre => 10.0,
            Units::Millimetre => 1.0,
            Units::Metre => 1000.0,
        }
    }

    /// `in`, `cm`, `mm` or `m`.
    pub fn name(self) -> &'static str {
        match self {
            Units::Inch => "in",
            Units::Centimetre => "cm",
            Units::Millimetre => "mm",
            Units::Metre => "m",
        }
    }
}

impl std::str::FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "in" | "inch" | "inches" => Ok(Units::Inch),
            "cm" => Ok(Units::Centimetre),
            "mm" => Ok(Units::Millimetre),
            "m" => Ok(Units::Metre),
            other => Err(format!("unknown unit {other:?} (expected in, cm, mm or m)")),
        }
    }
}

/// How a receiver's orientation is written, each giving `R_WS`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Orientation {
    /// Four columns `w, x, y, z`.
    QuaternionWxyz([String; 4]),
    /// Four columns `x, y, z, w`.
    QuaternionXyzw([String; 4]),
    /// Liberty Euler angles in degrees: azimuth, elevation, roll.
    EulerDeg([String; 3]),
    /// Nine columns, row major.
    Matrix(Box<[String; 9]>),
}

impl Orientation {
    /// The columns, in the order given.
    pub fn columns(&self) -> Vec<&str> {
        match self {
            Orientation::QuaternionWxyz(c) | Orientation::QuaternionXyzw(c) => {
                c.iter().map(String::as_str).collect()
            }
            Orientation::EulerDeg(c) => c.iter().map(String::as_str).collect(),
            Orientation::Matrix(c) => c.iter().map(String::as_str).collect(),
        }
    }

    /// The layout key: `quaternion_wxyz`, `quaternion_xyzw`, `euler_deg` or `matrix`.
    pub fn key(&self) -> &'static str {
        match self {
            Orientation::QuaternionWxyz(_) => "quaternion_wxyz",
            Orientation::QuaternionXyzw(_) => "quaternion_xyzw",
            Orientation::EulerDeg(_) => "euler_deg",
            Orientation::Matrix(_) => "matrix",
        }
    }
}

/// Where one receiver is in a row (its station, for a wide layout).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReceiverColumns {
    /// The station number it becomes (wide layouts); 0 in a long layout.
    pub station: Station,
    /// `x, y, z` columns.
    pub position: [String; 3],
    /// The orientation columns.
    pub orientation: Orientation,
    /// A column whose value says whether the receiver was seen in the row (NDI's
    /// port state, PLUS's `TransformStatus`): a value not in [`Missing::status_ok`]
    /// leaves the receiver out of that frame.
    pub status: Option<String>,
}

/// The shape of the file.
// Made once per import: boxing the long shape's receiver would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Shape {
    /// One row holds several receivers.
    Wide(Vec<ReceiverColumns>),
    /// One row per receiver, keyed by a station column.
    Long {
        /// The column holding the station number.
        station_column: String,
        /// The position and orientation columns.
        receiver: ReceiverColumns,
    },
}

/// Which clock a time column comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// The computer's clock (the default): kept as `host_t_s`, `t_s` taken from it.
    Host,
    /// The device's own timestamp: `t_s` taken from it.
    Device,
}

/// The unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    /// Seconds.
    Second,
    /// Milliseconds.
    Millisecond,
}

impl TimeUnit {
    /// Seconds per unit.
    pub fn s(self) -> f64 {
        match self {
            TimeUnit::Second => 1.0,
            TimeUnit::Millisecond => 1e-3,
        }
    }
}

/// The time column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimeColumn {
    /// Its name.
    pub column: String,
    /// `s` or `ms`.
    pub unit: TimeUnit,
    /// Host or device clock.
    pub clock: Clock,
}

/// Time split over several columns (a tracker's log writing the time of day as hour,
/// minute, second and millisecond columns): `t = 3600 h + 60 min + s + ms / 1000`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimeParts {
    /// The hours column.
    pub hour: Option<String>,
    /// The minutes column.
    pub minute: Option<String>,
    /// The seconds column.
    pub second: Option<String>,
    /// The milliseconds column.
    pub ms: Option<String>,
    /// Host or device clock.
    pub clock: Clock,
}

impl TimeParts {
    /// The columns given, each with its seconds per unit.
    pub fn columns(&self) -> Vec<(&str, f64)> {
        [
            (&self.hour, 3600.0),
            (&self.minute, 60.0),
            (&self.second, 1.0),
            (&self.ms, 1e-3),
        ]
        .into_iter()
        .filter_map(|(c, s)| c.as_deref().map(|c| (c, s)))
        .collect()
    }
}

/// When a receiver's record in a row is no sample (the tracker did not see it): it is
/// left out of that frame and counted as missing.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Missing {
    /// Position and orientation all exactly zero (NDI's logs write an unseen tool so;
    /// no rotation is all zeros).
    pub all_zeros: bool,
    /// Words written in place of a number (e.g. `MISSING`), compared ignoring case.
    pub words: Vec<String>,
    /// The values of a receiver's `status` column that mean it was seen (ignoring
    /// case); `["OK"]` unless stated.
    pub status_ok: Vec<String>,
}

/// A whole layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Wide or long, with the receivers' columns.
    pub shape: Shape,
    /// The field delimiter (`,` unless stated); `' '` splits at runs of blanks.
    pub delimiter: u8,
    /// The decimal mark (`.` unless stated; `,` for files written with a comma).
    pub decimal: u8,
    /// The unit of positions, if the layout states it (`--units` may state it instead).
    pub units: Option<Units>,
    /// The time column, if any.
    pub time: Option<TimeColumn>,
    /// The device rate, Hz, when there is no time column: `t_s` is then the frame
    /// number over the rate.
    pub rate_hz: Option<f64>,
    /// The frame-counter column; `None`: frames are numbered in row order.
    pub frame: Option<String>,
    /// A column of flag letters, if any.
    pub flags: Option<String>,
    /// The hemisphere zenith the device was set to, if known (for the report).
    pub hemisphere: Option<[f64; 3]>,
    /// The 1-based line the header is on: the lines above it (a preamble) are skipped.
    pub header_line: Option<u64>,
    /// Time split over hour/minute/second/millisecond columns, instead of `time`.
    pub time_parts: Option<TimeParts>,
    /// When a receiver's record is no sample.
    pub missing: Missing,
}

/// A whole number in 1..=16 as a station.
#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
fn station_number(v: f64) -> Station {
    v as Station
}

fn layout_error(
    doc: &Doc<'_>,
    line: u64,
    field: &[&str],
    message: impl Into<String>,
) -> SessionError {
    doc.err(
        line,
        field,
        Problem::Layout {
            message: message.into(),
        },
    )
}

fn optional<'n>(entries: &'n [(String, Node)], key: &str) -> Option<&'n Node> {
    entries
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, n)| n)
        .filter(|n| n.value != Value::Null)
}

fn columns<const N: usize>(
    doc: &Doc<'_>,
    node: &Node,
    field: &[&str],
) -> Result<[String; N], SessionError> {
    let Value::Array(items) = &node.value else {
        return Err(layout_error(
            doc,
            node.line,
            field,
            format!("expected an array of {N} column names"),
        ));
    };
    if items.len() != N {
        return Err(layout_error(
            doc,
            node.line,
            field,
            format!("expected {N} column names, found {}", items.len()),
        ));
    }
    let mut out: [String; N] = std::array::from_fn(|_| String::new());
    for (o, item) in out.iter_mut().zip(items) {
        doc.str(item, field)?.clone_into(o);
    }
    Ok(out)
}

/// The keys of a time split over columns.
const TIME_PARTS: [&str; 4] = ["hour", "minute", "second", "ms"];

const ORIENTATION_KEYS: [&str; 4] = ["quaternion_wxyz", "quaternion_xyzw", "euler_deg", "matrix"];

fn receiver(
    doc: &Doc<'_>,
    node: &Node,
    field: &[&str],
    with_station: bool,
) -> Result<ReceiverColumns, SessionError> {
    let entries = doc.object(node, field)?;
    let sub = |key: &'static str| {
        let mut f = field.to_vec();
        f.push(key);
        f
    };
    let station = if with_station {
        let f = sub("station");
        let n = doc.get(entries, node.line, &f)?;
        let v = doc.f64(n, &f)?;
        if v.fract() != 0.0 || !(1.0..=f64::from(MAX_STATION)).contains(&v) {
            return Err(doc.err(
                n.line,
                &f,
                Problem::StationOutOfRange {
                    text: format!("{v}"),
                },
            ));
        }
        station_number(v)
    } else {
        0
    };
    let f = sub("position");
    let position = columns::<3>(doc, doc.get(entries, node.line, &f)?, &f)?;
    let status = optional(entries, "status")
        .map(|n| doc.str(n, &sub("status")).map(str::to_owned))
        .transpose()?;
    let given: Vec<&str> = ORIENTATION_KEYS
        .into_iter()
        .filter(|k| optional(entries, k).is_some())
        .collect();
    let [key] = given.as_slice() else {
        return Err(layout_error(
            doc,
            node.line,
            field,
            format!(
                "give exactly one orientation: quaternion_wxyz, quaternion_xyzw, euler_deg (azimuth, elevation, roll) or matrix (nine, row major); found {}",
                if given.is_empty() {
                    "none".to_owned()
                } else {
                    given.join(" and ")
                }
            ),
        ));
    };
    let f = sub(key);
    let node = optional(entries, key).unwrap_or(node);
    let orientation = match *key {
        "quaternion_wxyz" => Orientation::QuaternionWxyz(columns::<4>(doc, node, &f)?),
        "quaternion_xyzw" => Orientation::QuaternionXyzw(columns::<4>(doc, node, &f)?),
        "euler_deg" => Orientation::EulerDeg(columns::<3>(doc, node, &f)?),
        _ => Orientation::Matrix(Box::new(columns::<9>(doc, node, &f)?)),
    };
    Ok(ReceiverColumns {
        station,
        position,
        orientation,
        status,
    })
}

fn single_byte(doc: &Doc<'_>, node: &Node, field: &[&str], what: &str) -> Result<u8, SessionError> {
    let text = doc.str(node, field)?;
    let byte = match text {
        "\\t" | "\t" | "tab" => b'\t',
        "whitespace" | " " => b' ',
        t if t.len() == 1 && t.is_ascii() => t.as_bytes()[0],
        t => {
            return Err(layout_error(
                doc,
                node.line,
                field,
                format!("{what} {t:?} is not one character"),
            ));
        }
    };
    if matches!(byte, b'"' | b'\n' | b'\r') {
        return Err(layout_error(
            doc,
            node.line,
            field,
            format!("{what} cannot be a quote or a line end"),
        ));
    }
    Ok(byte)
}

/// Parses a layout's text.
pub fn parse_layout(path: &Path, bytes: &[u8]) -> Result<Layout, SessionError> {
    let doc = Doc { path };
    let root = json::parse(path, bytes)?;
    let entries = doc.object(&root, &[])?;
    let format_node = doc.get(entries, root.line, &["format"])?;
    let format = doc.str(format_node, &["format"])?;
    if format != LAYOUT_FORMAT {
        return Err(doc.err(
            format_node.line,
            &["format"],
            Problem::UnknownFormat {
                found: format.to_owned(),
                expected: LAYOUT_FORMAT,
            },
        ));
    }
    let shape_node = doc.get(entries, root.line, &["shape"])?;
    let shape = match doc.str(shape_node, &["shape"])? {
        "wide" => {
            let node = doc.get(entries, root.line, &["receivers"])?;
            let Value::Array(items) = &node.value else {
                return Err(layout_error(
                    &doc,
                    node.line,
                    &["receivers"],
                    "expected an array of receivers",
                ));
            };
            if items.is_empty() {
                return Err(layout_error(
                    &doc,
                    node.line,
                    &["receivers"],
                    "a wide layout needs at least one receiver",
                ));
            }
            let mut receivers: Vec<ReceiverColumns> = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                let index = format!("receivers.{i}");
                let r = receiver(&doc, item, &[index.as_str()], true)?;
                if receivers.iter().any(|o| o.station == r.station) {
                    return Err(layout_error(
                        &doc,
                        item.line,
                        &[index.as_str(), "station"],
                        format!("station {} is given twice", r.station),
                    ));
                }
                receivers.push(r);
            }
            receivers.sort_by_key(|r| r.station);
            Shape::Wide(receivers)
        }
        "long" => {
            let node = doc.get(entries, root.line, &["station_column"])?;
            let station_column = doc.str(node, &["station_column"])?.to_owned();
            // The columns sit at the top level, or in a one-element `receivers`.
            let receiver = match optional(entries, "receivers") {
                Some(node) => match &node.value {
                    Value::Array(items) if items.len() == 1 => {
                        receiver(&doc, &items[0], &["receivers.0"], false)?
                    }
                    _ => {
                        return Err(layout_error(
                            &doc,
                            node.line,
                            &["receivers"],
                            "a long layout takes its columns once: at the top level, or one receiver without a station",
                        ));
                    }
                },
                None => receiver(&doc, &root, &[], false)?,
            };
            Shape::Long {
                station_column,
                receiver,
            }
        }
        other => {
            return Err(layout_error(
                &doc,
                shape_node.line,
                &["shape"],
                format!("unknown shape {other:?} (expected wide or long)"),
            ));
        }
    };
    let delimiter = optional(entries, "delimiter")
        .map(|n| single_byte(&doc, n, &["delimiter"], "delimiter"))
        .transpose()?
        .unwrap_or(b',');
    let decimal = optional(entries, "decimal")
        .map(|n| single_byte(&doc, n, &["decimal"], "decimal mark"))
        .transpose()?
        .unwrap_or(b'.');
    if decimal != b'.' && decimal != b',' {
        return Err(layout_error(
            &doc,
            root.line,
            &["decimal"],
            "the decimal mark is \".\" or \",\"",
        ));
    }
    if decimal == delimiter {
        return Err(layout_error(
            &doc,
            root.line,
            &["decimal"],
            "the decimal mark and the delimiter are the same character",
        ));
    }
    let units = optional(entries, "units")
        .map(|n| {
            let text = doc.str(n, &["units"])?;
            text.parse::<Units>()
                .map_err(|message| layout_error(&doc, n.line, &["units"], message))
        })
        .transpose()?;
    let clock_of = |e: &[(String, Node)]| -> Result<Clock, SessionError> {
        match optional(e, "clock") {
            None => Ok(Clock::Host),
            Some(c) => match doc.str(c, &["time", "clock"])? {
                "host" => Ok(Clock::Host),
                "device" => Ok(Clock::Device),
                other => Err(layout_error(
                    &doc,
                    c.line,
                    &["time", "clock"],
                    format!("unknown clock {other:?} (expected host or device)"),
                )),
            },
        }
    };
    let time_parts = optional(entries, "time")
        .map(|n| -> Result<Option<TimeParts>, SessionError> {
            let e = doc.object(n, &["time"])?;
            let given: Vec<&str> = TIME_PARTS
                .into_iter()
                .filter(|k| optional(e, k).is_some())
                .collect();
            if given.is_empty() {
                return Ok(None);
            }
            if optional(e, "column").is_some() {
                return Err(layout_error(
                    &doc,
                    n.line,
                    &["time"],
                    "give the time as one \"column\" or as \"hour\"/\"minute\"/\"second\"/\"ms\" columns, not both",
                ));
            }
            let part = |k: &str| -> Result<Option<String>, SessionError> {
                optional(e, k)
                    .map(|c| doc.str(c, &["time", k]).map(str::to_owned))
                    .transpose()
            };
            Ok(Some(TimeParts {
                hour: part("hour")?,
                minute: part("minute")?,
                second: part("second")?,
                ms: part("ms")?,
                clock: clock_of(e)?,
            }))
        })
        .transpose()?
        .flatten();
    let time = optional(entries, "time")
        .filter(|_| time_parts.is_none())
        .map(|n| -> Result<TimeColumn, SessionError> {
            let e = doc.object(n, &["time"])?;
            let c = doc.get(e, n.line, &["time", "column"])?;
            let column = doc.str(c, &["time", "column"])?.to_owned();
            let unit = match optional(e, "unit") {
                None => TimeUnit::Second,
                Some(u) => match doc.str(u, &["time", "unit"])? {
                    "s" => TimeUnit::Second,
                    "ms" => TimeUnit::Millisecond,
                    other => {
                        return Err(layout_error(
                            &doc,
                            u.line,
                            &["time", "unit"],
                            format!("unknown time unit {other:?} (expected s or ms)"),
                        ));
                    }
                },
            };
            let clock = match optional(e, "clock") {
                None => Clock::Host,
                Some(c) => match doc.str(c, &["time", "clock"])? {
                    "host" => Clock::Host,
                    "device" => Clock::Device,
                    other => {
                        return Err(layout_error(
                            &doc,
                            c.line,
                            &["time", "clock"],
                            format!("unknown clock {other:?} (expected host or device)"),
                        ));
                    }
                },
            };
            Ok(TimeColumn {
                column,
                unit,
                clock,
            })
        })
        .transpose()?;
    let rate_hz = optional(entries, "rate_hz")
        .map(|n| {
            let v = doc.f64(n, &["rate_hz"])?;
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(doc.err(n.line, &["rate_hz"], Problem::NotPositive { value: v }))
            }
        })
        .transpose()?;
    if time.is_none() && time_parts.is_none() && rate_hz.is_none() {
        return Err(layout_error(
            &doc,
            root.line,
            &["time"],
            "no time: give \"time\": {\"column\": ..., \"unit\": \"s\"|\"ms\"}, \"time\": {\"hour\": ..., \"minute\": ..., \"second\": ..., \"ms\": ...} or \"rate_hz\"",
        ));
    }
    let column = |key: &'static str| -> Result<Option<String>, SessionError> {
        optional(entries, key)
            .map(|n| doc.str(n, &[key]).map(str::to_owned))
            .transpose()
    };
    let frame = column("frame")?;
    let flags = column("flags")?;
    let hemisphere = optional(entries, "hemisphere")
        .map(|n| doc.vec3(n, &["hemisphere"]))
        .transpose()?;
    let header_line = optional(entries, "header_line")
        .map(|n| {
            let v = doc.f64(n, &["header_line"])?;
            if v.fract() == 0.0 && (1.0..=1e9).contains(&v) {
                // Whole and at most 1e9: exact.
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                Ok(v as u64)
            } else {
                Err(layout_error(
                    &doc,
                    n.line,
                    &["header_line"],
                    format!("{v} is not a line number (1, 2, ...)"),
                ))
            }
        })
        .transpose()?;
    let missing = match optional(entries, "missing") {
        None => Missing {
            status_ok: vec!["OK".to_owned()],
            ..Missing::default()
        },
        Some(n) => {
            let e = doc.object(n, &["missing"])?;
            let all_zeros = match optional(e, "all_zeros") {
                None => false,
                Some(b) => match b.value {
                    Value::Bool(v) => v,
                    _ => {
                        return Err(layout_error(
                            &doc,
                            b.line,
                            &["missing", "all_zeros"],
                            "expected true or false",
                        ));
                    }
                },
            };
            let words = |k: &'static str| -> Result<Vec<String>, SessionError> {
                let Some(w) = optional(e, k) else {
                    return Ok(Vec::new());
                };
                let Value::Array(items) = &w.value else {
                    return Err(layout_error(
                        &doc,
                        w.line,
                        &["missing", k],
                        "expected an array of words",
                    ));
                };
                items
                    .iter()
                    .map(|i| doc.str(i, &["missing", k]).map(str::to_owned))
                    .collect()
            };
            let mut status_ok = words("status_ok")?;
            if status_ok.is_empty() {
                status_ok.push("OK".to_owned());
            }
            Missing {
                all_zeros,
                words: words("words")?,
                status_ok,
            }
        }
    };
    Ok(Layout {
        shape,
        delimiter,
        decimal,
        units,
        time,
        rate_hz,
        frame,
        flags,
        hemisphere,
        header_line,
        time_parts,
        missing,
    })
}

/// Reads a layout file.
pub fn read_layout(path: &Path) -> Result<Layout, SessionError> {
    parse_layout(path, &read_bytes(path)?)
}

impl Layout {
    /// The layout of our own recording CSV (FORMATS.md): long, millimetres, device
    /// time, the `frame` counter and the `flags` column.
    pub fn phalanx() -> Self {
        let s = |t: &str| t.to_owned();
        Self {
            shape: Shape::Long {
                station_column: s("station"),
                receiver: ReceiverColumns {
                    station: 0,
                    position: [s("x_mm"), s("y_mm"), s("z_mm")],
                    orientation: Orientation::EulerDeg([
                        s("azimuth_deg"),
                        s("elevation_deg"),
                        s("roll_deg"),
                    ]),
                    status: None,
                },
            },
            delimiter: b',',
            decimal: b'.',
            units: Some(Units::Millimetre),
            time: Some(TimeColumn {
                column: s("t_s"),
                unit: TimeUnit::Second,
                clock: Clock::Device,
            }),
            rate_hz: None,
            frame: Some(s("frame")),
            flags: Some(s("flags")),
            hemisphere: None,
            header_line: None,
            time_parts: None,
            missing: Missing::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Layout, SessionError> {
        parse_layout(Path::new("layout.json"), text.as_bytes())
    }

    #[test]
    fn reads_the_formats_md_example() {
        let layout = parse(
            r#"{
  "format": "phalanx-layout/1",
  "shape": "wide",
  "delimiter": ",",
  "units": "in",
  "time": { "column": "Time", "unit": "s" },
  "frame": null,
  "receivers": [
    { "station": 1, "position": ["loc1_x", "loc1_y", "loc1_z"],
      "quaternion_wxyz": ["w1", "x1", "y1", "z1"] },
    { "station": 2, "position": ["loc2_x", "loc2_y", "loc2_z"],
      "quaternion_wxyz": ["w2", "x2", "y2", "z2"] }
  ]
}"#,
        )
        .unwrap();
        assert_eq!(layout.units, Some(Units::Inch));
        assert_eq!(layout.frame, None);
        assert_eq!(layout.time.as_ref().unwrap().clock, Clock::Host);
        let Shape::Wide(r) = &layout.shape else {
            panic!("wide")
        };
        assert_eq!(r.len(), 2);
        assert_eq!(r[1].orientation.key(), "quaternion_wxyz");
    }

    #[test]
    fn errors_name_the_line_and_key() {
        let err = parse(
            "{\"format\": \"phalanx-layout/1\", \"shape\": \"long\", \"station_column\": \"s\",\n\"time\": {\"column\": \"t\"},\n\"position\": [\"x\", \"y\"], \"euler_deg\": [\"a\",\"b\",\"c\"]}",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("layout.json:3: field position"), "{err}");
        let err = parse(
            "{\"format\": \"phalanx-layout/1\", \"shape\": \"long\", \"station_column\": \"s\",\n\"time\": {\"column\": \"t\"}, \"position\": [\"x\", \"y\", \"z\"]}",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("give exactly one orientation"), "{err}");
        let err = parse(
            "{\"format\": \"phalanx-layout/1\", \"shape\": \"long\", \"station_column\": \"s\", \"units\": \"furlong\",\n\"time\": {\"column\": \"t\"}, \"position\": [\"x\", \"y\", \"z\"], \"matrix\": [\"a\",\"b\",\"c\",\"d\",\"e\",\"f\",\"g\",\"h\",\"i\"]}",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("unknown unit"), "{err}");
    }
}
