//! `session.json` and `truth.json` (FORMATS.md).

use crate::error::{Problem, SessionError};
use crate::json::{self, Doc, Node, Value};
use crate::sink::write_atomic;
use crate::table::read_bytes;
use phalanx_core::capture::{
    DeviceSettings, FilterSetting, HemisphereSetting, JointAxes, JointPositions, SegmentLengths,
    SessionMeta, Truth,
};
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::{segment_of, station_name};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::sample::{Hand, MAX_STATION, Segment, StationMap};
use serde::Serialize;
use std::path::Path;

/// The `format` tag of `session.json`.
pub const SESSION_FORMAT: &str = "phalanx-session/1";
/// The `format` tag of `truth.json`.
pub const TRUTH_FORMAT: &str = "phalanx-truth/1";

/// An axis whose length differs from 1 by more than this is refused.
const UNIT_TOLERANCE: f64 = 1e-6;

/// `format` of the document `root`, checked to be `expected` (its line on error).
pub(crate) fn check_format(
    doc: &Doc<'_>,
    root: &Node,
    entries: &[(String, Node)],
    expected: &'static str,
) -> Result<(), SessionError> {
    let node = doc.get(entries, root.line, &["format"])?;
    let found = doc.str(node, &["format"])?;
    if found != expected {
        return Err(doc.err(
            node.line,
            &["format"],
            Problem::UnknownFormat {
                found: found.to_owned(),
                expected,
            },
        ));
    }
    Ok(())
}

/// The `hand` of the document `root`: `left` or `right` (its line on error).
pub(crate) fn hand_of(
    doc: &Doc<'_>,
    root: &Node,
    entries: &[(String, Node)],
) -> Result<Hand, SessionError> {
    let node = doc.get(entries, root.line, &["hand"])?;
    let text = doc.str(node, &["hand"])?;
    text.parse().map_err(|_| {
        doc.err(
            node.line,
            &["hand"],
            Problem::UnknownHand {
                text: text.to_owned(),
            },
        )
    })
}

/// Reads the station map of `session.json`: every key a segment role, every
/// value a station 1-16, no role twice (caught by the JSON reader as a duplicate
/// key) and no station shared.
/// A thumb pass (`finger` = `thumb`) names its chain's segments for the thumb's
/// bones (`phalanx_core::hand_capture::station_name`).
fn station_map(doc: &Doc<'_>, node: &Node, finger: &str) -> Result<StationMap, SessionError> {
    let entries = doc.object(node, &["stations"])?;
    let digit = finger.parse::<Digit>().ok();
    let mut pairs: Vec<(Segment, u32)> = Vec::with_capacity(entries.len());
    for (key, value) in entries {
        let field = ["stations", key.as_str()];
        let parsed = match digit {
            Some(d) => segment_of(d, key).ok_or(()),
            None => key.parse::<Segment>().map_err(|_| ()),
        };
        let segment: Segment = parsed.map_err(|()| {
            doc.err(
                value.line,
                &field,
                Problem::UnknownSegment { text: key.clone() },
            )
        })?;
        let number = doc.f64(value, &field)?;
        let text = format!("{number}");
        if number.fract() != 0.0 || number < 0.0 {
            return Err(doc.err(value.line, &field, Problem::NotAnInteger { text }));
        }
        if !(1.0..=f64::from(MAX_STATION)).contains(&number) {
            return Err(doc.err(value.line, &field, Problem::StationOutOfRange { text }));
        }
        // In 1..=16 and whole: exact.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let station = number as u32;
        if let Some(&(other, _)) = pairs.iter().find(|&&(_, s)| s == station) {
            return Err(doc.err(
                value.line,
                &field,
                Problem::SharedStation {
                    #[allow(clippy::cast_possible_truncation)]
                    station: station as u8,
                    other,
                },
            ));
        }
        pairs.push((segment, station));
    }
    // Every rule StationMap::new checks was checked above with a line to report;
    // a failure here would be a new rule, reported on the map's line.
    StationMap::new(pairs).map_err(|e| {
        doc.err(
            node.line,
            &["stations"],
            Problem::Syntax {
                message: e.to_string(),
            },
        )
    })
}

fn parse_session_meta(path: &Path, bytes: &[u8]) -> Result<SessionMeta, SessionError> {
    let doc = Doc { path };
    let root = json::parse(path, bytes)?;
    let entries = doc.object(&root, &[])?;
    check_format(&doc, &root, entries, SESSION_FORMAT)?;
    let string = |key: &str| -> Result<String, SessionError> {
        let node = doc.get(entries, root.line, &[key])?;
        doc.str(node, &[key]).map(str::to_owned)
    };
    let hand = hand_of(&doc, &root, entries)?;
    let rate_node = doc.get(entries, root.line, &["rate_hz"])?;
    let rate_hz = doc.f64(rate_node, &["rate_hz"])?;
    if rate_hz <= 0.0 {
        return Err(doc.err(
            rate_node.line,
            &["rate_hz"],
            Problem::NotPositive { value: rate_hz },
        ));
    }
    let finger = string("finger")?;
    let stations = station_map(&doc, doc.get(entries, root.line, &["stations"])?, &finger)?;
    let device_settings = match entries.iter().find(|(k, _)| k == "device_settings") {
        Some((_, node)) if node.value != Value::Null => {
            Some(Box::new(device_settings(&doc, node)?))
        }
        _ => None,
    };
    Ok(SessionMeta {
        subject: string("subject")?,
        hand,
        finger,
        rate_hz,
        stations,
        created: doc.optional_str(entries, &["created"])?,
        device: doc.optional_str(entries, &["device"])?,
        device_settings,
    })
}

/// The links FORMATS.md names for `device_settings.link`.
const LINKS: [&str; 5] = ["usb", "rs232", "pty", "simulated", "import"];
/// The units `device_settings.units` may name.
const UNITS: [&str; 4] = ["in", "cm", "mm", "m"];

/// Reads the optional `device_settings` object (FORMATS.md): `link` is
/// required, every other key optional; keys it does not know are ignored.
fn device_settings(doc: &Doc<'_>, node: &Node) -> Result<DeviceSettings, SessionError> {
    const TOP: &str = "device_settings";
    let entries = doc.object(node, &[TOP])?;
    let find = |key: &str| entries.iter().find(|(k, _)| k == key).map(|(_, n)| n);
    let word = |key: &'static str, allowed: &[&str]| -> Result<Option<String>, SessionError> {
        let Some(n) = find(key) else { return Ok(None) };
        let text = doc.str(n, &[TOP, key])?;
        if !allowed.is_empty() && !allowed.contains(&text) {
            return Err(doc.err(
                n.line,
                &[TOP, key],
                Problem::Syntax {
                    message: format!("{text:?}: expected one of {}", allowed.join(", ")),
                },
            ));
        }
        Ok(Some(text.to_owned()))
    };
    let numbers = |n: &Node, key: &str, len: usize| -> Result<Vec<f64>, SessionError> {
        let field = [TOP, key];
        let Value::Array(items) = &n.value else {
            return Err(doc.err(
                n.line,
                &field,
                Problem::WrongType {
                    expected: "an array of numbers",
                    found: n.value.kind(),
                },
            ));
        };
        if len > 0 && items.len() != len {
            return Err(doc.err(
                n.line,
                &field,
                Problem::WrongLength {
                    expected: len,
                    found: items.len(),
                },
            ));
        }
        items.iter().map(|i| doc.f64(i, &field)).collect()
    };
    doc.get(entries, node.line, &[TOP, "link"])?;
    let link = word("link", &LINKS)?.unwrap_or_default();
    let rate_hz = match find("rate_hz") {
        Some(n) => {
            let v = doc.f64(n, &[TOP, "rate_hz"])?;
            if v <= 0.0 {
                return Err(doc.err(n.line, &[TOP, "rate_hz"], Problem::NotPositive { value: v }));
            }
            Some(v)
        }
        None => None,
    };
    let output_list = match find("output_list") {
        Some(n) => {
            let codes = numbers(n, "output_list", 0)?;
            let mut out = Vec::with_capacity(codes.len());
            for c in codes {
                if c.fract() != 0.0 || !(0.0..=1000.0).contains(&c) {
                    return Err(doc.err(
                        n.line,
                        &[TOP, "output_list"],
                        Problem::NotAnInteger {
                            text: c.to_string(),
                        },
                    ));
                }
                #[allow(clippy::cast_possible_truncation)]
                out.push(c as i64);
            }
            Some(out)
        }
        None => None,
    };
    let vector_or = |key: &'static str,
                     len: usize,
                     word_ok: &'static str|
     -> Result<Option<Result<Vec<f64>, ()>>, SessionError> {
        let Some(n) = find(key) else { return Ok(None) };
        if let Value::String(w) = &n.value {
            if w == word_ok {
                return Ok(Some(Err(())));
            }
            return Err(doc.err(
                n.line,
                &[TOP, key],
                Problem::Syntax {
                    message: format!("{w:?}: expected an array of {len} numbers or {word_ok:?}"),
                },
            ));
        }
        numbers(n, key, len).map(|v| Some(Ok(v)))
    };
    let hemisphere = vector_or("hemisphere", 3, "tracking")?.map(|v| match v {
        Ok(v) => HemisphereSetting::Zenith([v[0], v[1], v[2]]),
        Err(()) => HemisphereSetting::Tracking,
    });
    let filter = |key: &'static str| -> Result<Option<FilterSetting>, SessionError> {
        Ok(vector_or(key, 4, "off")?.map(|v| match v {
            Ok(v) => FilterSetting::On([v[0], v[1], v[2], v[3]]),
            Err(()) => FilterSetting::Off,
        }))
    };
    let usb_buffering = match find("usb_buffering") {
        Some(n) => match n.value {
            Value::Bool(b) => Some(b),
            ref other => {
                return Err(doc.err(
                    n.line,
                    &[TOP, "usb_buffering"],
                    Problem::WrongType {
                        expected: "a boolean",
                        found: other.kind(),
                    },
                ));
            }
        },
        None => None,
    };
    Ok(DeviceSettings {
        link,
        whoami: word("whoami", &[])?,
        units: word("units", &UNITS)?,
        rate_hz,
        output_list,
        hemisphere,
        position_filter: filter("position_filter")?,
        attitude_filter: filter("attitude_filter")?,
        usb_buffering,
        source: word("source", &[])?,
    })
}

/// Reads `session.json`. Keys it does not know are ignored; a key given twice,
/// an unknown `format` tag, an unknown segment role or a station outside 1-16
/// or shared by two roles is an error naming its line.
pub fn read_session_meta(path: &Path) -> Result<SessionMeta, SessionError> {
    parse_session_meta(path, &read_bytes(path)?)
}

#[derive(Serialize)]
struct SessionFile<'a> {
    format: &'static str,
    subject: &'a str,
    hand: Hand,
    finger: &'a str,
    rate_hz: f64,
    stations: NamedStations,
    #[serde(skip_serializing_if = "str::is_empty")]
    created: &'a str,
    #[serde(skip_serializing_if = "str::is_empty")]
    device: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    device_settings: Option<&'a DeviceSettings>,
}

/// The station map as `session.json` names it: in role order, a thumb pass's roles
/// named for the thumb's bones (`metacarpal`, `proximal`), every other's as today.
struct NamedStations(Vec<(&'static str, u32)>);

impl NamedStations {
    fn of(map: &StationMap, finger: &str) -> Self {
        let digit = finger.parse::<Digit>().ok();
        Self(
            map.iter()
                .map(|(seg, st)| {
                    let name = digit.map_or(seg.name(), |d| station_name(d, seg));
                    (name, u32::from(st))
                })
                .collect(),
        )
    }
}

impl Serialize for NamedStations {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, station) in &self.0 {
            map.serialize_entry(name, station)?;
        }
        map.end()
    }
}

fn to_json(path: &Path, value: &impl Serialize) -> Result<Vec<u8>, SessionError> {
    let mut bytes = serde_json::to_vec_pretty(value)
        .map_err(|e| SessionError::io(path, "cannot serialise", std::io::Error::other(e)))?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// Writes `session.json` with its `format` tag (to a temporary name, then renamed).
pub fn write_session_meta(path: &Path, meta: &SessionMeta) -> Result<(), SessionError> {
    if !meta.rate_hz.is_finite() || meta.rate_hz <= 0.0 {
        return Err(SessionError::invalid(
            path,
            1,
            "rate_hz",
            Problem::NotPositive {
                value: meta.rate_hz,
            },
        ));
    }
    let file = SessionFile {
        format: SESSION_FORMAT,
        subject: &meta.subject,
        hand: meta.hand,
        finger: &meta.finger,
        rate_hz: meta.rate_hz,
        stations: NamedStations::of(&meta.stations, &meta.finger),
        created: &meta.created,
        device: &meta.device,
        device_settings: meta.device_settings.as_deref(),
    };
    write_atomic(path, &to_json(path, &file)?)
}

/// An object node and its entries.
type Section<'n> = (&'n Node, &'n [(String, Node)]);

fn parse_truth(path: &Path, bytes: &[u8]) -> Result<Truth, SessionError> {
    let doc = Doc { path };
    let root = json::parse(path, bytes)?;
    let entries = doc.object(&root, &[])?;
    check_format(&doc, &root, entries, TRUTH_FORMAT)?;
    let section = |key: &'static str| -> Result<Section<'_>, SessionError> {
        let node = doc.get(entries, root.line, &[key])?;
        Ok((node, doc.object(node, &[key])?))
    };
    let (ref_node, reference) = section("reference")?;
    let point = |key: &str| -> Result<Point3, SessionError> {
        let field = ["reference", key];
        let v = doc.vec3(doc.get(reference, ref_node.line, &field)?, &field)?;
        Ok(Point3::from(v))
    };
    let reference = JointPositions {
        mp: point("mp")?,
        pip: point("pip")?,
        dip: point("dip")?,
        tip: point("tip")?,
    };
    let (axes_node, axes) = section("axes")?;
    let axis = |key: &str| -> Result<Vector3, SessionError> {
        let field = ["axes", key];
        let node = doc.get(axes, axes_node.line, &field)?;
        let v = Vector3::from(doc.vec3(node, &field)?);
        let norm = v.norm();
        if (norm - 1.0).abs() > UNIT_TOLERANCE {
            return Err(doc.err(node.line, &field, Problem::NotUnit { norm }));
        }
        Ok(v)
    };
    let axes = JointAxes {
        mp: axis("mp")?,
        pip: axis("pip")?,
        dip: axis("dip")?,
    };
    let (len_node, lengths) = section("lengths_mm")?;
    let length = |key: &str| -> Result<f64, SessionError> {
        let field = ["lengths_mm", key];
        let node = doc.get(lengths, len_node.line, &field)?;
        let v = doc.f64(node, &field)?;
        if v <= 0.0 {
            return Err(doc.err(node.line, &field, Problem::NotPositive { value: v }));
        }
        Ok(v)
    };
    let lengths_mm = SegmentLengths {
        proximal: length("proximal")?,
        middle: length("middle")?,
        distal: length("distal")?,
    };
    let tip_field = ["stylus_tip_in_sensor_mm"];
    let stylus = doc.vec3(doc.get(entries, root.line, &tip_field)?, &tip_field)?;
    Ok(Truth {
        reference,
        axes,
        lengths_mm,
        stylus_tip_in_sensor_mm: Vector3::from(stylus),
    })
}

/// Reads `truth.json`.
pub fn read_truth_json(path: &Path) -> Result<Truth, SessionError> {
    parse_truth(path, &read_bytes(path)?)
}

#[derive(Serialize)]
struct Joints4 {
    mp: [f64; 3],
    pip: [f64; 3],
    dip: [f64; 3],
    tip: [f64; 3],
}

#[derive(Serialize)]
struct Axes3 {
    mp: [f64; 3],
    pip: [f64; 3],
    dip: [f64; 3],
}

#[derive(Serialize)]
struct Lengths {
    proximal: f64,
    middle: f64,
    distal: f64,
}

#[derive(Serialize)]
struct TruthFile {
    format: &'static str,
    reference: Joints4,
    axes: Axes3,
    lengths_mm: Lengths,
    stylus_tip_in_sensor_mm: [f64; 3],
}

fn arr(v: &Vector3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Writes `truth.json` with its `format` tag (to a temporary name, then renamed).
/// Numbers are written in full precision (`serde_json`'s shortest round-trip form).
pub fn write_truth_json(path: &Path, truth: &Truth) -> Result<(), SessionError> {
    let r = &truth.reference;
    let file = TruthFile {
        format: TRUTH_FORMAT,
        reference: Joints4 {
            mp: arr(&r.mp.coords),
            pip: arr(&r.pip.coords),
            dip: arr(&r.dip.coords),
            tip: arr(&r.tip.coords),
        },
        axes: Axes3 {
            mp: arr(&truth.axes.mp),
            pip: arr(&truth.axes.pip),
            dip: arr(&truth.axes.dip),
        },
        lengths_mm: Lengths {
            proximal: truth.lengths_mm.proximal,
            middle: truth.lengths_mm.middle,
            distal: truth.lengths_mm.distal,
        },
        stylus_tip_in_sensor_mm: arr(&truth.stylus_tip_in_sensor_mm),
    };
    // serde_json writes NaN and infinities as null, which would not read back.
    let all = [
        file.reference.mp,
        file.reference.pip,
        file.reference.dip,
        file.reference.tip,
        file.axes.mp,
        file.axes.pip,
        file.axes.dip,
        [
            truth.lengths_mm.proximal,
            truth.lengths_mm.middle,
            truth.lengths_mm.distal,
        ],
        file.stylus_tip_in_sensor_mm,
    ];
    if let Some(v) = all.iter().flatten().find(|v| !v.is_finite()) {
        return Err(SessionError::invalid(
            path,
            1,
            "(top level)",
            Problem::NotFinite {
                text: v.to_string(),
            },
        ));
    }
    write_atomic(path, &to_json(path, &file)?)
}

/// The current UTC time in RFC 3339 to the second (`2026-12-13T10:00:00Z`), for
/// `session.json`'s `created`.
pub fn now_rfc3339() -> String {
    jiff::Timestamp::now()
        .strftime("%Y-%m-%dT%H:%M:%SZ")
        .to_string()
}

#[cfg(test)]
mod now_tests {
    #[test]
    fn now_is_rfc3339_utc() {
        let now = super::now_rfc3339();
        let b = now.as_bytes();
        assert_eq!(now.len(), 20, "{now}");
        assert_eq!(
            (b[4], b[7], b[10], b[13], b[16], b[19]),
            (b'-', b'-', b'T', b':', b':', b'Z')
        );
        let year: u32 = now[..4].parse().unwrap();
        assert!(year >= 2024, "{now}");
    }
}

#[cfg(test)]
mod device_settings_tests {
    use super::*;

    const BASE: &str = r#"{
  "format": "phalanx-session/1",
  "subject": "A", "hand": "right", "finger": "index", "rate_hz": 240.0,
  "stations": { "dorsum": 1, "distal": 4 },
  "created": "2026-12-13T10:00:00Z", "device": "liberty""#;

    fn parse(extra: &str) -> Result<SessionMeta, SessionError> {
        let text = format!("{BASE}{extra}\n}}\n");
        parse_session_meta(Path::new("session.json"), text.as_bytes())
    }

    #[test]
    fn every_form_of_formats_md_reads_and_writes_back() {
        let meta = parse(
            r#",
  "device_settings": {"link": "usb", "whoami": "Polhemus LIBERTY", "units": "cm",
    "rate_hz": 240, "output_list": [9, 8, 2, 4], "hemisphere": "tracking",
    "position_filter": [0.2, 0.2, 0.8, 0.95], "attitude_filter": "off",
    "usb_buffering": false, "a key we do not know": 1}"#,
        )
        .unwrap();
        let s = meta.device_settings.as_deref().unwrap();
        assert_eq!(s.link, "usb");
        assert_eq!(s.output_list, Some(vec![9, 8, 2, 4]));
        assert_eq!(s.hemisphere, Some(HemisphereSetting::Tracking));
        assert_eq!(
            s.position_filter,
            Some(FilterSetting::On([0.2, 0.2, 0.8, 0.95]))
        );
        assert_eq!(s.attitude_filter, Some(FilterSetting::Off));
        assert_eq!(s.usb_buffering, Some(false));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("session.json");
        write_session_meta(&path, &meta).unwrap();
        assert_eq!(read_session_meta(&path).unwrap(), meta);
        // An import knows only its link and source; a file without the field reads too.
        let import =
            parse(r#", "device_settings": {"link": "import", "source": "x.csv"}"#).unwrap();
        assert_eq!(
            import.device_settings.unwrap().source.as_deref(),
            Some("x.csv")
        );
        assert!(parse("").unwrap().device_settings.is_none());
        assert!(
            parse(r#", "device_settings": null"#)
                .unwrap()
                .device_settings
                .is_none()
        );
    }

    #[test]
    fn a_bad_value_names_its_line_and_field() {
        for (extra, field) in [
            (
                r#", "device_settings": {"units": "cm"}"#,
                "device_settings.link",
            ),
            (
                r#", "device_settings": {"link": "bluetooth"}"#,
                "device_settings.link",
            ),
            (
                r#", "device_settings": {"link": "usb", "units": "furlong"}"#,
                "device_settings.units",
            ),
            (
                r#", "device_settings": {"link": "usb", "rate_hz": -1}"#,
                "device_settings.rate_hz",
            ),
            (
                r#", "device_settings": {"link": "usb", "hemisphere": [1, 0]}"#,
                "device_settings.hemisphere",
            ),
            (
                r#", "device_settings": {"link": "usb", "hemisphere": "up"}"#,
                "device_settings.hemisphere",
            ),
            (
                r#", "device_settings": {"link": "usb", "position_filter": [0.2]}"#,
                "device_settings.position_filter",
            ),
            (
                r#", "device_settings": {"link": "usb", "output_list": [2.5]}"#,
                "device_settings.output_list",
            ),
            (
                r#", "device_settings": {"link": "usb", "usb_buffering": "yes"}"#,
                "device_settings.usb_buffering",
            ),
            (r#", "device_settings": []"#, "device_settings"),
        ] {
            let e = parse(extra).unwrap_err();
            assert_eq!(e.field(), Some(field), "{extra}: {e}");
            assert!(e.line().is_some_and(|l| l >= 5), "{extra}: {e}");
        }
    }
}
