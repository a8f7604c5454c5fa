//! The session folder of a hand (FORMATS.md, "The session folder of a hand"): the
//! hand's `session.json` with `digits` and the stations that stay, one pass folder
//! per digit (each a single-digit session folder, read by [`crate::read_capture`]),
//! the hand's `trials/`, and for simulated hands `truth.json` and `truth/`.
//!
//! A bad hand folder is one error line naming the pass, the file and what is wrong
//! ([`HandError`]).

use crate::atomic::write_atomic;
use crate::error::{Problem, SessionError, Warning};
use crate::json::{self, Doc, Node, Value};
use crate::recording::Order;
use crate::table::{self, CutLine, Schema};
use crate::{
    JOINTS_SUFFIX, SESSION_FORMAT, SESSION_JSON, TRIALS_DIR, TRUTH_DIR, TRUTH_JSON, list_dir,
    read_capture_for, read_recording, stem_before, write_capture, write_recording,
};
use phalanx_core::capture::{JointPositions, SegmentLengths, Trial};
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::{
    CmcTruth, DigitPass, DigitTruth, HandCapture, HandJointSample, HandMeta, HandRequest,
    HandStations, HandTruth, HandTruthRecording, parse_joint_name, segment_of,
};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::sample::{Joint, MAX_STATION, Segment, Station};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The `format` tag of a hand's `truth.json`.
pub const HAND_TRUTH_FORMAT: &str = "phalanx-hand-truth/1";
/// The thumb pass's circumduction recording, beside its single-digit files.
pub const CIRCUMDUCTION_CSV: &str = "circumduction.csv";
/// The thumb pass's opposition recording.
pub const OPPOSITION_CSV: &str = "opposition.csv";

/// What is wrong with a hand folder: one line naming the pass, the file and what.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HandError {
    /// One of the hand's own files (its `session.json`, `trials/`, `truth/`).
    #[error(transparent)]
    Hand(#[from] SessionError),
    /// A pass's file cannot be read; the reader's error names file, line and field.
    /// The message holds the reader's whole (not also as a `source()`: a chain printed
    /// in full, as `anyhow`'s `{:#}` does, would say it twice).
    #[error("pass {pass}: {error}")]
    Read {
        /// The pass.
        pass: Digit,
        /// What the single-digit reader found.
        error: SessionError,
    },
    /// A pass that does not belong to this hand, or is missing.
    #[error("pass {pass}: {}: {what}", path.display())]
    Pass {
        /// The pass.
        pass: Digit,
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// Whether `dir` holds a hand session: its `session.json` has `digits`.
pub fn is_hand_folder(dir: &Path) -> bool {
    let path = dir.join(SESSION_JSON);
    let Ok(bytes) = std::fs::read(&path) else {
        return false;
    };
    match json::parse(&path, &bytes) {
        Ok(Node {
            value: Value::Object(entries),
            ..
        }) => entries.iter().any(|(k, _)| k == "digits"),
        _ => false,
    }
}

fn station_number(doc: &Doc<'_>, node: &Node, field: &[&str]) -> Result<Station, SessionError> {
    let number = doc.f64(node, field)?;
    let text = format!("{number}");
    if number.fract() != 0.0 || number < 0.0 {
        return Err(doc.err(node.line, field, Problem::NotAnInteger { text }));
    }
    if !(1.0..=f64::from(MAX_STATION)).contains(&number) {
        return Err(doc.err(node.line, field, Problem::StationOutOfRange { text }));
    }
    // Whole and in 1..=16.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    Ok(number as Station)
}

fn syntax(doc: &Doc<'_>, line: u64, field: &[&str], message: String) -> SessionError {
    doc.err(line, field, Problem::Syntax { message })
}

/// Reads a hand's `session.json`: `digits` (each a digit name, once), `stations`
/// (`dorsum`, `DIGIT.distal` for every listed digit, optionally `stylus`; no station
/// shared), `subject`, `hand`, `created`, `device`. Unknown keys are ignored.
pub fn read_hand_meta(path: &Path) -> Result<HandMeta, SessionError> {
    let bytes = table::read_bytes(path)?;
    let doc = Doc { path };
    let root = json::parse(path, &bytes)?;
    let entries = doc.object(&root, &[])?;
    crate::meta::check_format(&doc, &root, entries, SESSION_FORMAT)?;
    let string = |key: &str| -> Result<String, SessionError> {
        let node = doc.get(entries, root.line, &[key])?;
        doc.str(node, &[key]).map(str::to_owned)
    };
    let hand = crate::meta::hand_of(&doc, &root, entries)?;
    let digits_node = doc.get(entries, root.line, &["digits"])?;
    let Value::Array(items) = &digits_node.value else {
        return Err(syntax(
            &doc,
            digits_node.line,
            &["digits"],
            "expected an array of digit names".to_owned(),
        ));
    };
    let mut digits: Vec<Digit> = Vec::new();
    for item in items {
        let name = doc.str(item, &["digits"])?;
        let digit: Digit = name
            .parse()
            .map_err(|e: phalanx_core::digit::UnknownDigit| {
                syntax(&doc, item.line, &["digits"], e.to_string())
            })?;
        if digits.contains(&digit) {
            return Err(syntax(
                &doc,
                item.line,
                &["digits"],
                format!("{name} is listed twice"),
            ));
        }
        digits.push(digit);
    }
    if digits.is_empty() {
        return Err(syntax(
            &doc,
            digits_node.line,
            &["digits"],
            "a hand lists at least one digit".to_owned(),
        ));
    }
    let stations_node = doc.get(entries, root.line, &["stations"])?;
    let map = doc.object(stations_node, &["stations"])?;
    let mut seen: Vec<(String, Station)> = Vec::new();
    for (key, value) in map {
        let field = ["stations", key.as_str()];
        let known = key == "dorsum"
            || key == "stylus"
            || key
                .strip_suffix(".distal")
                .and_then(|d| d.parse::<Digit>().ok())
                .is_some_and(|d| digits.contains(&d));
        if !known {
            return Err(syntax(
                &doc,
                value.line,
                &field,
                "a hand's stations are dorsum, DIGIT.distal for each of its digits, and stylus"
                    .to_owned(),
            ));
        }
        let station = station_number(&doc, value, &field)?;
        if let Some((other, _)) = seen.iter().find(|(_, s)| *s == station) {
            return Err(syntax(
                &doc,
                value.line,
                &field,
                format!("station {station} is already {other}'s"),
            ));
        }
        seen.push((key.clone(), station));
    }
    let find = |name: &str| seen.iter().find(|(k, _)| k == name).map(|&(_, s)| s);
    let dorsum = find("dorsum").ok_or_else(|| {
        doc.err(
            stations_node.line,
            &["stations", "dorsum"],
            Problem::MissingKey,
        )
    })?;
    let mut distal = Vec::new();
    for &d in &digits {
        let key = format!("{}.distal", d.name());
        let s = find(&key)
            .ok_or_else(|| doc.err(stations_node.line, &["stations", &key], Problem::MissingKey))?;
        distal.push((d, s));
    }
    Ok(HandMeta {
        subject: string("subject")?,
        hand,
        digits,
        stations: HandStations {
            dorsum,
            distal,
            stylus: find("stylus"),
        },
        created: doc.optional_str(entries, &["created"])?,
        device: doc.optional_str(entries, &["device"])?,
    })
}

/// A JSON value whose objects keep their keys in the order given (`serde_json`'s
/// own map sorts them).
enum J {
    Leaf(serde_json::Value),
    Object(Vec<(String, J)>),
}

impl Serialize for J {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        match self {
            J::Leaf(v) => v.serialize(serializer),
            J::Object(pairs) => {
                let mut map = serializer.serialize_map(Some(pairs.len()))?;
                for (k, v) in pairs {
                    map.serialize_entry(k, v)?;
                }
                map.end()
            }
        }
    }
}

fn ordered_value(pairs: Vec<(&str, J)>) -> J {
    J::Object(pairs.into_iter().map(|(k, v)| (k.to_owned(), v)).collect())
}

fn leaf(v: impl Into<serde_json::Value>) -> J {
    J::Leaf(v.into())
}

fn to_pretty(path: &Path, value: &impl Serialize) -> Result<Vec<u8>, SessionError> {
    let mut bytes = serde_json::to_vec_pretty(value)
        .map_err(|e| SessionError::io(path, "cannot serialise", std::io::Error::other(e)))?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// Writes a hand's `session.json` (to a temporary name, then renamed).
pub fn write_hand_meta(path: &Path, meta: &HandMeta) -> Result<(), SessionError> {
    let stations = J::Object(
        meta.stations
            .named()
            .into_iter()
            .map(|(k, s)| (k, leaf(s)))
            .collect(),
    );
    let digits: Vec<&str> = meta.digits.iter().map(|d| d.name()).collect();
    let mut keys = vec![
        ("format", leaf(SESSION_FORMAT)),
        ("subject", leaf(meta.subject.clone())),
        ("hand", leaf(meta.hand.to_string())),
        ("digits", leaf(digits)),
        ("stations", stations),
    ];
    // Optional metadata: a folder read without them is written without them.
    for (key, value) in [("created", &meta.created), ("device", &meta.device)] {
        if !value.is_empty() {
            keys.push((key, leaf(value.clone())));
        }
    }
    let file = ordered_value(keys);
    write_atomic(path, &to_pretty(path, &file)?)
}

/// A pass's own `session.json` checked against the hand before it is read: its
/// `finger` is the folder's digit, its station names are the digit's (a thumb pass
/// names `metacarpal` and `proximal`, never `middle`; a finger pass never
/// `metacarpal`).
fn check_pass_names(digit: Digit, path: &Path) -> Result<(), HandError> {
    let pass_err = |what: String| HandError::Pass {
        pass: digit,
        path: path.to_owned(),
        what,
    };
    let bytes = table::read_bytes(path).map_err(|source| match source {
        SessionError::MissingFile { .. } => pass_err(format!(
            "missing: the hand lists {digit}, so its pass folder {digit}/ must hold session.json"
        )),
        error => HandError::Read { pass: digit, error },
    })?;
    let root = json::parse(path, &bytes).map_err(|error| HandError::Read { pass: digit, error })?;
    let Value::Object(entries) = &root.value else {
        return Ok(());
    };
    let get = |key: &str| entries.iter().find(|(k, _)| k == key).map(|(_, n)| n);
    let finger = match get("finger") {
        Some(Node {
            value: Value::String(finger),
            ..
        }) => Some(finger),
        _ => None,
    };
    if let Some(finger) = finger.filter(|f| *f != digit.name()) {
        return Err(pass_err(format!(
            "its finger is {finger:?}, but it lies in the hand's {digit}/ pass folder"
        )));
    }
    if get("digits").is_some() {
        return Err(pass_err(
            "it is a hand's session.json (it lists digits), not a pass's".to_owned(),
        ));
    }
    if let Some(Node {
        value: Value::Object(stations),
        ..
    }) = get("stations")
    {
        for (key, _) in stations {
            if segment_of(digit, key).is_none() && key.parse::<Segment>().is_ok() {
                return Err(pass_err(format!(
                    "a thumb pass with a finger's station name {key:?} (a thumb pass's stations \
                     are dorsum, metacarpal, proximal, distal, stylus)"
                )));
            }
            if segment_of(digit, key).is_none() && key == "metacarpal" {
                return Err(pass_err(format!(
                    "a {digit} pass with the thumb's station name \"metacarpal\" (a finger \
                     pass's stations are dorsum, proximal, middle, distal, stylus)"
                )));
            }
        }
    }
    Ok(())
}

/// Reads a hand folder: the hand's `session.json`, each pass named in `digits` by
/// the single-digit reader ([`read_capture`](crate::read_capture)) after checking it belongs to the hand
/// (the same subject and hand, its `dorsum` and `distal` stations the hand's), the
/// thumb pass's `circumduction.csv` (required) and `opposition.csv` (when present),
/// and the hand's `trials/*.csv` (rows of stations the hand does not map are
/// ignored with one warning per station). Any problem is one [`HandError`].
pub fn read_hand(dir: &Path) -> Result<(HandCapture, Vec<Warning>), HandError> {
    read_hand_for(dir, &HandRequest::ALL)
}

/// [`read_hand`] of what `request` asks ([`phalanx_core::hand::HAND_BUILD_READS`] is
/// a hand model build's): each pass by [`read_capture_for`] with `request.pass`, its
/// other recordings with the receivers of `request.motions`, the hand's trials only
/// when `request.trials`. Every row is still read and checked, so the errors and
/// warnings are those of [`read_hand`] (of what is read). The passes are read side by
/// side on the machine's cores; a problem is the first pass's in `digits` order, as
/// reading them one after the other gives.
pub fn read_hand_for(
    dir: &Path,
    request: &HandRequest,
) -> Result<(HandCapture, Vec<Warning>), HandError> {
    let meta = read_hand_meta(&dir.join(SESSION_JSON))?;
    let read_pass = |digit: Digit| -> Result<(DigitPass, Vec<Warning>), HandError> {
        let mut warnings = Vec::new();
        let pass_dir = dir.join(digit.name());
        let json_path = pass_dir.join(SESSION_JSON);
        check_pass_names(digit, &json_path)?;
        let read_err = |error| HandError::Read { pass: digit, error };
        let pass_meta = crate::read_session_meta(&json_path).map_err(read_err)?;
        let differ = |what: String| HandError::Pass {
            pass: digit,
            path: json_path.clone(),
            what,
        };
        if pass_meta.subject != meta.subject {
            return Err(differ(format!(
                "a pass from another subject: subject {:?}, the hand's is {:?}",
                pass_meta.subject, meta.subject
            )));
        }
        if pass_meta.hand != meta.hand {
            return Err(differ(format!(
                "a pass from another hand: hand {}, the hand's is {}",
                pass_meta.hand, meta.hand
            )));
        }
        for (segment, hand_name, hand_station) in [
            (Segment::Dorsum, "dorsum".to_owned(), meta.stations.dorsum),
            (
                Segment::Distal,
                format!("{digit}.distal"),
                meta.stations.distal_of(digit).unwrap_or(0),
            ),
        ] {
            match pass_meta.stations.station(segment) {
                Some(s) if s == hand_station => {}
                Some(s) => {
                    return Err(differ(format!(
                        "station {segment} is {s}, the hand's {hand_name} is {hand_station}"
                    )));
                }
                None => {
                    return Err(differ(format!(
                        "maps no {segment} station; the hand's {hand_name} is {hand_station}"
                    )));
                }
            }
        }
        let (capture, w) = read_capture_for(&pass_dir, &request.pass).map_err(read_err)?;
        warnings.extend(w);
        let mut extra = Vec::new();
        if digit.is_thumb() {
            for (file, required) in [(CIRCUMDUCTION_CSV, true), (OPPOSITION_CSV, false)] {
                let path = pass_dir.join(file);
                if !path.is_file() {
                    if required {
                        return Err(HandError::Pass {
                            pass: digit,
                            path,
                            what: "missing: the thumb's pass holds its circumduction (the motion \
                                   that fixes the CMC's two axes)"
                                .to_owned(),
                        });
                    }
                    continue;
                }
                let options = crate::recording::ReadOptions {
                    dropped: crate::stations_outside(&capture.meta.stations, request.motions),
                    ..crate::recording::ReadOptions::default()
                };
                let stations = Some(&capture.meta.stations);
                let (frames, w, _) =
                    crate::recording::read_recording_file(&path, stations, CutLine::Check, options)
                        .map_err(read_err)?;
                warnings.extend(w);
                extra.push(Trial {
                    name: file.trim_end_matches(".csv").to_owned(),
                    frames,
                });
            }
        }
        Ok((
            DigitPass {
                digit,
                capture,
                extra,
            },
            warnings,
        ))
    };
    let sizes: Vec<u64> = meta
        .digits
        .iter()
        .map(|d| crate::dir_size(&dir.join(d.name())))
        .collect();
    let read = |k: usize| read_pass(meta.digits[k]);
    let mut warnings = Vec::new();
    let mut passes = Vec::with_capacity(meta.digits.len());
    for result in crate::side_by_side(&sizes, &read) {
        let (pass, w) = result?;
        warnings.extend(w);
        passes.push(pass);
    }
    let mut trials = Vec::new();
    let trials_dir = dir.join(TRIALS_DIR);
    if request.trials && trials_dir.is_dir() {
        let (files, partials) = list_dir(&trials_dir, ".csv")?;
        warnings.extend(
            partials
                .into_iter()
                .map(|path| Warning::UnfinishedRecording { path }),
        );
        let mapped: Vec<Station> = meta.stations.named().into_iter().map(|(_, s)| s).collect();
        for path in files {
            let (frames, w) = read_recording(&path, None)?;
            warnings.extend(w);
            let (frames, unmapped) = keep_stations(frames, &mapped);
            warnings.extend(unmapped.into_iter().map(|(station, first_line, rows)| {
                Warning::UnmappedStation {
                    path: path.clone(),
                    station,
                    first_line,
                    rows,
                }
            }));
            trials.push(Trial {
                name: stem_before(&path, ".csv"),
                frames,
            });
        }
    }
    Ok((
        HandCapture {
            meta,
            passes,
            trials,
        },
        warnings,
    ))
}

/// The frames with only the `mapped` stations, and per other station its first line
/// (rows are one per sample after the header) and its row count.
fn keep_stations(
    mut frames: Vec<phalanx_core::sample::Frame>,
    mapped: &[Station],
) -> (Vec<phalanx_core::sample::Frame>, Vec<(Station, u64, u64)>) {
    let mut unmapped: Vec<(Station, u64, u64)> = Vec::new();
    let mut line = 1u64;
    for frame in &mut frames {
        for s in &frame.samples {
            line += 1;
            if !mapped.contains(&s.station) {
                match unmapped.iter_mut().find(|u| u.0 == s.station) {
                    Some(u) => u.2 += 1,
                    None => unmapped.push((s.station, line, 1)),
                }
            }
        }
        frame.samples.retain(|s| mapped.contains(&s.station));
    }
    (frames, unmapped)
}

/// Writes a hand folder (creating it): the hand's `session.json`, each pass as a
/// single-digit session folder under its digit's name (the thumb's extra
/// recordings beside its files), and the hand's `trials/`.
pub fn write_hand(dir: &Path, capture: &HandCapture) -> Result<(), SessionError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| SessionError::io(dir, "cannot create directory", e))?;
    write_hand_meta(&dir.join(SESSION_JSON), &capture.meta)?;
    for pass in &capture.passes {
        let pass_dir = dir.join(pass.digit.name());
        write_capture(&pass_dir, &pass.capture)?;
        for extra in &pass.extra {
            crate::check_name(&extra.name)?;
            write_recording(&pass_dir.join(format!("{}.csv", extra.name)), &extra.frames)?;
        }
    }
    if !capture.trials.is_empty() {
        let trials_dir = dir.join(TRIALS_DIR);
        std::fs::create_dir_all(&trials_dir)
            .map_err(|e| SessionError::io(&trials_dir, "cannot create directory", e))?;
        for trial in &capture.trials {
            crate::check_name(&trial.name)?;
            write_recording(
                &trials_dir.join(format!("{}.csv", trial.name)),
                &trial.frames,
            )?;
        }
    }
    Ok(())
}

/// The header of a hand's `joints.csv` (the single digit's, joints named `DIGIT.JOINT`).
pub const HAND_JOINTS_HEADER: &str = "frame,t_s,joint,x_mm,y_mm,z_mm";

const HAND_JOINTS_SCHEMA: Schema = Schema {
    required: &["frame", "t_s", "joint", "x_mm", "y_mm", "z_mm"],
    optional: &[],
    precise: &["x_mm", "y_mm", "z_mm"],
};

/// Writes a hand's `joints.csv`: one row per point per digit per frame, joints named
/// `DIGIT.JOINT` (`thumb.cmc`, `index.pip`, …), 6 decimals, through a
/// [`crate::HandJointsWriter`] (frames increasing, each name once a frame, every value
/// finite; anything else is an error naming the row, and nothing is written).
pub fn write_hand_joints(path: &Path, joints: &[HandJointSample]) -> Result<(), SessionError> {
    let mut writer = crate::HandJointsWriter::create(path)?;
    for chunk in joints.chunk_by(|a, b| a.frame == b.frame) {
        if let Err(e) = writer.write_frame(chunk) {
            writer.discard();
            return Err(e);
        }
    }
    writer.finish().map(|_| ())
}

/// Reads a hand's `joints.csv`: frames increase, the rows of one frame share its
/// `t_s`, each `DIGIT.JOINT` at most once a frame; a bare or unknown name is an
/// error naming its line.
pub fn read_hand_joints(path: &Path) -> Result<Vec<HandJointSample>, SessionError> {
    let data = table::read_bytes(path)?;
    let mut out = Vec::with_capacity(data.len() / 50);
    let mut order = Order::default();
    let mut seen = 0u32;
    table::for_each_row(path, &data, &HAND_JOINTS_SCHEMA, CutLine::Check, |row| {
        let frame = row.u64(0)?;
        let t_s = row.f64(1)?;
        let name = row.text(2);
        let (digit, joint) = parse_joint_name(name).ok_or_else(|| {
            row.error(
                2,
                Problem::UnknownJoint {
                    text: name.to_owned(),
                },
            )
        })?;
        let position = Point3::new(row.f64(3)?, row.f64(4)?, row.f64(5)?);
        if order.check(path, row.line, frame, t_s)? {
            seen = 0;
        }
        let d = Digit::ALL.iter().position(|&x| x == digit).unwrap_or(0);
        let j = Joint::ALL.iter().position(|&x| x == joint).unwrap_or(0);
        let bit = 1u32 << (4 * d + j);
        if seen & bit != 0 {
            return Err(row.error(
                2,
                Problem::DuplicateJoint {
                    joint: name.to_owned(),
                    frame,
                },
            ));
        }
        seen |= bit;
        out.push(HandJointSample {
            frame,
            t_s,
            digit,
            joint,
            position,
        });
        Ok(())
    })?;
    Ok(out)
}

fn arr(v: &Vector3) -> J {
    leaf(serde_json::json!([v.x, v.y, v.z]))
}

fn digit_truth_value(d: &DigitTruth) -> J {
    let names = d.digit.joint_names();
    let r = &d.reference;
    let reference = ordered_value(
        [r.mp, r.pip, r.dip, r.tip]
            .iter()
            .zip(names)
            .map(|(p, n)| (n, arr(&p.coords)))
            .collect(),
    );
    let axes = ordered_value(
        d.axes
            .iter()
            .zip(&names[..3])
            .map(|(a, n)| (*n, arr(a)))
            .collect(),
    );
    let l = &d.lengths_mm;
    let bones = if d.digit.is_thumb() {
        ["metacarpal", "proximal", "distal"]
    } else {
        ["proximal", "middle", "distal"]
    };
    let lengths = ordered_value(
        bones
            .into_iter()
            .zip([l.proximal, l.middle, l.distal])
            .map(|(n, v)| (n, leaf(v)))
            .collect(),
    );
    let mut pairs = vec![
        ("reference", reference),
        ("axes", axes),
        ("lengths_mm", lengths),
    ];
    if let Some(m) = d.metacarpal_mm {
        pairs.push(("metacarpal_mm", leaf(m)));
    }
    if let Some(c) = &d.cmc {
        let axis = |a: &Vector3, p: &Point3| {
            ordered_value(vec![("axis", arr(a)), ("point", arr(&p.coords))])
        };
        pairs.push((
            "cmc",
            ordered_value(vec![
                ("flexion", axis(&c.flexion_axis, &c.flexion_point)),
                ("abduction", axis(&c.abduction_axis, &c.abduction_point)),
                ("centre", arr(&c.centre().coords)),
                ("separation_mm", leaf(c.separation_mm())),
                ("angle_deg", leaf(c.angle_deg())),
            ]),
        ));
    }
    ordered_value(pairs)
}

/// Writes a simulated hand's ground truth: `truth.json` (`phalanx-hand-truth/1`),
/// `truth/<trial>.joints.csv` for the hand's trials and
/// `truth/<digit>/<recording>.joints.csv` for each pass's recordings.
pub fn write_hand_truth(
    dir: &Path,
    truth: &HandTruth,
    recordings: &[HandTruthRecording],
) -> Result<(), SessionError> {
    let all = truth
        .digits
        .iter()
        .flat_map(|d| {
            let r = &d.reference;
            let mut v: Vec<f64> = [r.mp, r.pip, r.dip, r.tip]
                .iter()
                .flat_map(|p| [p.x, p.y, p.z])
                .collect();
            v.extend(d.axes.iter().flat_map(|a| [a.x, a.y, a.z]));
            v
        })
        .chain([truth.hand_size]);
    let json_path = dir.join(TRUTH_JSON);
    if let Some(v) = all.into_iter().find(|v| !v.is_finite()) {
        return Err(SessionError::invalid(
            &json_path,
            1,
            "(top level)",
            Problem::NotFinite {
                text: v.to_string(),
            },
        ));
    }
    let digits = ordered_value(
        truth
            .digits
            .iter()
            .map(|d| (d.digit.name(), digit_truth_value(d)))
            .collect(),
    );
    let file = ordered_value(vec![
        ("format", leaf(HAND_TRUTH_FORMAT)),
        ("hand_size", leaf(truth.hand_size)),
        (
            "stylus_tip_in_sensor_mm",
            arr(&truth.stylus_tip_in_sensor_mm),
        ),
        ("digits", digits),
    ]);
    std::fs::create_dir_all(dir)
        .map_err(|e| SessionError::io(dir, "cannot create directory", e))?;
    write_atomic(&json_path, &to_pretty(&json_path, &file)?)?;
    for r in recordings {
        crate::check_name(&r.name)?;
        let folder = match r.digit {
            Some(d) => dir.join(TRUTH_DIR).join(d.name()),
            None => dir.join(TRUTH_DIR),
        };
        std::fs::create_dir_all(&folder)
            .map_err(|e| SessionError::io(&folder, "cannot create directory", e))?;
        write_hand_joints(
            &folder.join(format!("{}{JOINTS_SUFFIX}", r.name)),
            &r.joints,
        )?;
    }
    Ok(())
}

fn parse_digit_truth(doc: &Doc<'_>, digit: Digit, node: &Node) -> Result<DigitTruth, SessionError> {
    let name = digit.name();
    let entries = doc.object(node, &["digits", name])?;
    let section = |key: &'static str| -> Result<&[(String, Node)], SessionError> {
        let n = doc.get(entries, node.line, &["digits", name, key])?;
        doc.object(n, &["digits", name, key])
    };
    let vec_in = |e: &[(String, Node)], key: &str, within: &str| -> Result<Vector3, SessionError> {
        let field = ["digits", name, within, key];
        let n = doc.get(e, node.line, &field)?;
        Ok(Vector3::from(doc.vec3(n, &field)?))
    };
    let names = digit.joint_names();
    let reference = section("reference")?;
    let p: Vec<Point3> = names
        .iter()
        .map(|n| vec_in(reference, n, "reference").map(Point3::from))
        .collect::<Result<_, _>>()?;
    let axes_e = section("axes")?;
    let mut axes = [Vector3::zeros(); 3];
    for (a, n) in axes.iter_mut().zip(&names[..3]) {
        *a = vec_in(axes_e, n, "axes")?;
    }
    let lengths = section("lengths_mm")?;
    let bones = if digit.is_thumb() {
        ["metacarpal", "proximal", "distal"]
    } else {
        ["proximal", "middle", "distal"]
    };
    let mut l = [0.0; 3];
    for (v, b) in l.iter_mut().zip(bones) {
        let field = ["digits", name, "lengths_mm", b];
        *v = doc.f64(doc.get(lengths, node.line, &field)?, &field)?;
    }
    let metacarpal_mm = match entries.iter().find(|(k, _)| k == "metacarpal_mm") {
        Some((_, n)) => Some(doc.f64(n, &["digits", name, "metacarpal_mm"])?),
        None => None,
    };
    let cmc = match entries.iter().find(|(k, _)| k == "cmc") {
        Some((_, n)) => {
            let e = doc.object(n, &["digits", name, "cmc"])?;
            let part = |key: &'static str| -> Result<(Vector3, Point3), SessionError> {
                let field = ["digits", name, "cmc", key];
                let pn = doc.get(e, n.line, &field)?;
                let pe = doc.object(pn, &field)?;
                let (fa, fp) = (
                    ["digits", name, "cmc", key, "axis"],
                    ["digits", name, "cmc", key, "point"],
                );
                let a = doc.vec3(doc.get(pe, pn.line, &fa)?, &fa)?;
                let p = doc.vec3(doc.get(pe, pn.line, &fp)?, &fp)?;
                Ok((Vector3::from(a), Point3::from(p)))
            };
            let (fa, fp) = part("flexion")?;
            let (aa, ap) = part("abduction")?;
            Some(CmcTruth {
                flexion_axis: fa,
                flexion_point: fp,
                abduction_axis: aa,
                abduction_point: ap,
            })
        }
        None => None,
    };
    Ok(DigitTruth {
        digit,
        reference: JointPositions {
            mp: p[0],
            pip: p[1],
            dip: p[2],
            tip: p[3],
        },
        axes,
        lengths_mm: SegmentLengths {
            proximal: l[0],
            middle: l[1],
            distal: l[2],
        },
        metacarpal_mm,
        cmc,
    })
}

/// Reads a simulated hand's ground truth: `None` when `truth.json` is absent;
/// otherwise it, every `truth/*.joints.csv` (the hand's trials) and every
/// `truth/<digit>/*.joints.csv` (the passes'), sorted by name.
pub fn read_hand_truth(
    dir: &Path,
) -> Result<Option<(HandTruth, Vec<HandTruthRecording>)>, SessionError> {
    let path = dir.join(TRUTH_JSON);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = table::read_bytes(&path)?;
    let doc = Doc { path: &path };
    let root = json::parse(&path, &bytes)?;
    let entries = doc.object(&root, &[])?;
    let fmt = doc.get(entries, root.line, &["format"])?;
    let found = doc.str(fmt, &["format"])?;
    if found != HAND_TRUTH_FORMAT {
        return Err(doc.err(
            fmt.line,
            &["format"],
            Problem::UnknownFormat {
                found: found.to_owned(),
                expected: HAND_TRUTH_FORMAT,
            },
        ));
    }
    let hand_size = doc.f64(doc.get(entries, root.line, &["hand_size"])?, &["hand_size"])?;
    let tip_field = ["stylus_tip_in_sensor_mm"];
    let tip = doc.vec3(doc.get(entries, root.line, &tip_field)?, &tip_field)?;
    let digits_node = doc.get(entries, root.line, &["digits"])?;
    let mut digits = Vec::new();
    for (key, node) in doc.object(digits_node, &["digits"])? {
        let digit: Digit = key
            .parse()
            .map_err(|e: phalanx_core::digit::UnknownDigit| {
                syntax(&doc, node.line, &["digits", key.as_str()], e.to_string())
            })?;
        digits.push(parse_digit_truth(&doc, digit, node)?);
    }
    let mut recordings = Vec::new();
    let truth_dir = dir.join(TRUTH_DIR);
    if truth_dir.is_dir() {
        let (files, _) = list_dir(&truth_dir, JOINTS_SUFFIX)?;
        for p in files {
            recordings.push(HandTruthRecording {
                name: stem_before(&p, JOINTS_SUFFIX),
                digit: None,
                joints: read_hand_joints(&p)?,
            });
        }
        for digit in Digit::ALL {
            let sub = truth_dir.join(digit.name());
            if sub.is_dir() {
                let (files, _) = list_dir(&sub, JOINTS_SUFFIX)?;
                for p in files {
                    recordings.push(HandTruthRecording {
                        name: stem_before(&p, JOINTS_SUFFIX),
                        digit: Some(digit),
                        joints: read_hand_joints(&p)?,
                    });
                }
            }
        }
    }
    Ok(Some((
        HandTruth {
            digits,
            stylus_tip_in_sensor_mm: Vector3::from(tip),
            hand_size,
        },
        recordings,
    )))
}
