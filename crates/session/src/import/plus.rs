//! `--format plus` (FORMATS.md, "PLUS sequence files"): the tracked frames of a PLUS
//! toolkit sequence file, `.mha` (MetaIO) or `.seq.nrrd` (NRRD), as PLUS itself reads
//! them (PlusLib `vtkPlusMetaImageSequenceIO::ReadImageHeader`,
//! `vtkPlusNrrdSequenceIO::ReadImageHeader`, `PlusTrackedFrame`):
//!
//! - The header is text, one field a line. MetaIO: `name = value`, split at the first
//!   `=`; the header ends at `ElementDataFile` (`LOCAL`: the image data follow it).
//!   NRRD: a line holding `#` or starting with `NRRD` is skipped, `name: value` or
//!   `key:=value` split at the first `:`; the header ends at the first empty line.
//!   Names and values are trimmed of blanks.
//! - A field whose name holds `Seq_Frame` belongs to a frame:
//!   `Seq_Frame0012_StylusToTrackerTransform` is frame 12's `StylusToTrackerTransform`
//!   (the number runs to the first `_`).
//! - `<Name>Transform` is a 4×4 matrix, 16 numbers row major, millimetres;
//!   `<Name>TransformStatus` is `OK` (ignoring case) or anything else (`INVALID`): the
//!   transform was not tracked. PLUS takes a transform without its status as invalid;
//!   so does this reader. `Timestamp` is the frame's time, seconds, from the host.
//! - Image data (`DimSize`/`sizes` other than 0, `ElementDataFile`, the pixels) are not
//!   read: a tracker-only sequence and a tracked ultrasound one give the same poses.
//!
//! Each `…Transform` becomes a station, in the order the header first names them
//! (the report lists which), its frames the rows of a wide layout: a frame whose
//! status is not OK leaves that receiver out of the frame (counted as not seen).

use super::blocks::note;
use super::{
    Clock, ImportError, Layout, Made, Missing, Orientation, Problem, ReceiverColumns, SessionError,
    Shape, SkippedRows, Station, TimeColumn, TimeUnit, Units,
};
use crate::table::read_bytes;
use phalanx_core::math::Matrix3;
use phalanx_core::sample::MAX_STATION;
use std::collections::BTreeMap;
use std::path::Path;

/// Tolerance on the bottom row `0 0 0 1` of a homogeneous transform: printed values.
const BOTTOM_ROW_TOLERANCE: f64 = 1e-6;

/// The twelve columns a receiver's transform becomes: position, then `R` row major.
pub(super) fn transform_columns(name: &str) -> Vec<String> {
    let mut v: Vec<String> = ["x", "y", "z"]
        .iter()
        .map(|a| format!("{name}.t{a}"))
        .collect();
    for r in 1..=3 {
        for c in 1..=3 {
            v.push(format!("{name}.r{r}{c}"));
        }
    }
    v
}

/// A row-major 4×4 transform as the twelve numbers of [`transform_columns`] (shortest
/// text that reads back to the same `f64`).
pub(super) fn transform_record(m: &[f64; 16]) -> String {
    let mut out = format!("{},{},{}", m[3], m[7], m[11]);
    for r in 0..3 {
        for c in 0..3 {
            out.push(',');
            out.push_str(&m[4 * r + c].to_string());
        }
    }
    out
}

/// The rotation part of a row-major 4×4 transform, checked as the import checks a
/// matrix column (`row.rs`): orthonormal to 1e-2 (float32 and 4-decimal output, not
/// another matrix) with a positive determinant.
pub(super) fn check_rotation(m: &[f64; 16]) -> Result<(), Problem> {
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let orthogonality = (r.transpose() * r - Matrix3::identity()).norm();
    let determinant = r.determinant();
    if orthogonality <= 1e-2 && determinant > 0.0 {
        Ok(())
    } else {
        Err(Problem::NotARotation {
            orthogonality,
            determinant,
        })
    }
}

/// A wide layout over receivers named `tools` (their [`transform_columns`]), a `frame`
/// column and a `time_s` column (host clock, s), millimetres; with `status`, each
/// receiver's `NAME.status` column, `OK` meaning seen.
pub(super) fn layout_for(tools: &[(Station, String)], status: bool) -> Layout {
    let receivers = tools
        .iter()
        .map(|(station, name)| {
            let c = transform_columns(name);
            ReceiverColumns {
                station: *station,
                position: [c[0].clone(), c[1].clone(), c[2].clone()],
                orientation: Orientation::Matrix(Box::new(std::array::from_fn(|k| {
                    c[3 + k].clone()
                }))),
                status: status.then(|| format!("{name}.status")),
            }
        })
        .collect();
    Layout {
        shape: Shape::Wide(receivers),
        delimiter: b',',
        decimal: b'.',
        units: Some(Units::Millimetre),
        time: Some(TimeColumn {
            column: "time_s".to_owned(),
            unit: TimeUnit::Second,
            clock: Clock::Host,
        }),
        rate_hz: None,
        frame: Some("frame".to_owned()),
        flags: None,
        hemisphere: None,
        header_line: None,
        time_parts: None,
        missing: Missing {
            all_zeros: false,
            words: Vec::new(),
            status_ok: vec!["OK".to_owned()],
        },
    }
}

/// One frame's fields: (line, value) each.
#[derive(Default)]
struct FrameFields {
    first_line: u64,
    timestamp: Option<(u64, String)>,
    transforms: BTreeMap<String, (u64, String)>,
    statuses: BTreeMap<String, (u64, String)>,
}

/// Reads a PLUS sequence file's tracked frames.
#[allow(clippy::too_many_lines)]
pub(super) fn read(path: &Path, skip_bad_rows: bool) -> Result<Made, ImportError> {
    let bytes = read_bytes(path)?;
    let nrrd = bytes.starts_with(b"NRRD");
    let mut frames: BTreeMap<u64, FrameFields> = BTreeMap::new();
    let mut tools: Vec<String> = Vec::new();
    let mut ended = false;
    let mut at = 0usize;
    let mut line: u64 = 0;
    while at < bytes.len() {
        line += 1;
        let end = memchr::memchr(b'\n', &bytes[at..]).map_or(bytes.len(), |i| at + i);
        let raw = &bytes[at..end];
        at = end + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        if nrrd && raw.is_empty() {
            ended = true;
            break;
        }
        let Ok(text) = std::str::from_utf8(raw) else {
            return Err(SessionError::invalid(path, line, "header", Problem::NotUtf8).into());
        };
        let (name, value) = if nrrd {
            if text.contains('#') || text.starts_with("NRRD") {
                continue;
            }
            let Some(colon) = text.find(':') else {
                continue;
            };
            let value = &text[colon + 1..];
            (&text[..colon], value.strip_prefix('=').unwrap_or(value))
        } else {
            // PLUS warns about a line without `=` and goes on.
            let Some(eq) = text.find('=') else {
                continue;
            };
            (&text[..eq], &text[eq + 1..])
        };
        let (name, value) = (name.trim(), value.trim());
        let lower = name.to_ascii_lowercase();
        let Some(prefix) = lower.find("seq_frame") else {
            if !nrrd && name.eq_ignore_ascii_case("ElementDataFile") {
                ended = true;
                break;
            }
            continue;
        };
        let rest = &name[prefix + "seq_frame".len()..];
        let Some(underscore) = rest.find('_') else {
            continue;
        };
        let Ok(frame) = rest[..underscore].parse::<u64>() else {
            continue;
        };
        let field = &rest[underscore + 1..];
        let f = frames.entry(frame).or_insert_with(|| FrameFields {
            first_line: line,
            ..FrameFields::default()
        });
        let fl = field.to_ascii_lowercase();
        if fl == "timestamp" {
            f.timestamp = Some((line, value.to_owned()));
        } else if fl.len() > "transformstatus".len() && fl.ends_with("transformstatus") {
            let tool = &field[..field.len() - "TransformStatus".len()];
            f.statuses.insert(tool.to_owned(), (line, value.to_owned()));
        } else if fl.len() > "transform".len() && fl.ends_with("transform") {
            let tool = &field[..field.len() - "Transform".len()];
            if !tools.iter().any(|t| t == tool) {
                tools.push(tool.to_owned());
            }
            f.transforms
                .insert(tool.to_owned(), (line, value.to_owned()));
        }
    }
    if !ended {
        let what = if nrrd {
            "the empty line that ends a NRRD header"
        } else {
            "ElementDataFile, the last field of a MetaIO header"
        };
        return Err(SessionError::invalid(
            path,
            line.max(1),
            "header",
            Problem::Layout {
                message: format!(
                    "the file ends before {what}: not a PLUS sequence file, or cut short"
                ),
            },
        )
        .into());
    }
    if tools.is_empty() {
        return Err(SessionError::invalid(
            path,
            1,
            "Seq_Frame0000_…Transform",
            Problem::Layout {
                message: "no frame holds a transform (Seq_FrameNNNN_<Name>Transform): nothing tracked to import".to_owned(),
            },
        )
        .into());
    }
    if tools.len() > usize::from(MAX_STATION) {
        return Err(SessionError::invalid(
            path,
            1,
            "Seq_Frame0000_…Transform",
            Problem::Layout {
                message: format!(
                    "{} transforms, more than the {MAX_STATION} stations a recording holds",
                    tools.len()
                ),
            },
        )
        .into());
    }
    let named: Vec<(Station, String)> = tools
        .iter()
        .enumerate()
        // At most 16 (checked above).
        .map(|(k, t)| {
            (
                u8::try_from(k + 1).unwrap_or(MAX_STATION),
                format!("{t}Transform"),
            )
        })
        .collect();
    let layout = layout_for(&named, true);
    let mut header = "frame,time_s".to_owned();
    for (_, name) in &named {
        for c in transform_columns(name) {
            header.push(',');
            header.push_str(&c);
        }
        header.push(',');
        header.push_str(name);
        header.push_str(".status");
    }
    let mut records = vec![(1, header)];
    let mut skipped: BTreeMap<String, SkippedRows> = BTreeMap::new();
    'frames: for (frame, f) in &frames {
        let field_name = |what: &str| format!("Seq_Frame{frame:04}_{what}");
        let Some((_, ts)) = &f.timestamp else {
            let err = SessionError::invalid(
                path,
                f.first_line,
                field_name("Timestamp"),
                Problem::MissingKey,
            );
            if !skip_bad_rows {
                return Err(err.into());
            }
            note(&mut skipped, "a frame without its Timestamp", &err);
            continue;
        };
        let mut row = format!("{frame},{ts}");
        for (tool, (_, name)) in tools.iter().zip(&named) {
            let status = f.statuses.get(tool).map(|(_, s)| s.as_str());
            let ok = status.is_some_and(|s| s.eq_ignore_ascii_case("OK"));
            let transform = f.transforms.get(tool);
            let m = match (ok, transform) {
                (true, Some((tline, value))) => {
                    let field = field_name(name);
                    match parse_transform(value) {
                        Ok(m) => {
                            let bottom = [m[12], m[13], m[14], m[15]];
                            let problem = if bottom
                                .iter()
                                .zip([0.0, 0.0, 0.0, 1.0])
                                .any(|(a, b)| !((a - b).abs() <= BOTTOM_ROW_TOLERANCE))
                            {
                                Some(Problem::Layout {
                                    message: format!(
                                        "the last row of a homogeneous transform is 0 0 0 1, not {} {} {} {}",
                                        bottom[0], bottom[1], bottom[2], bottom[3]
                                    ),
                                })
                            } else {
                                check_rotation(&m).err()
                            };
                            if let Some(problem) = problem {
                                let err = SessionError::invalid(path, *tline, field, problem);
                                if !skip_bad_rows {
                                    return Err(err.into());
                                }
                                note(&mut skipped, "not a rigid transform", &err);
                                continue 'frames;
                            }
                            Some(m)
                        }
                        Err(problem) => {
                            let err = SessionError::invalid(path, *tline, field, problem);
                            if !skip_bad_rows {
                                return Err(err.into());
                            }
                            note(&mut skipped, "not 16 numbers", &err);
                            continue 'frames;
                        }
                    }
                }
                _ => None,
            };
            row.push(',');
            match m {
                Some(m) => row.push_str(&transform_record(&m)),
                None => row.push_str("0,0,0,0,0,0,0,0,0,0,0,0"),
            }
            // A status the record can carry (statuses are words; anything else is
            // simply not OK).
            let shown = match status {
                Some(s) if ok => s,
                Some(s)
                    if !s.is_empty()
                        && s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') =>
                {
                    s
                }
                Some(_) => "INVALID",
                None => "NO_STATUS",
            };
            row.push(',');
            row.push_str(shown);
        }
        records.push((f.first_line, row));
    }
    Ok(Made {
        layout,
        records,
        skipped,
        tools: named,
    })
}

/// A transform field's 16 numbers, row major.
fn parse_transform(value: &str) -> Result<[f64; 16], Problem> {
    let tokens: Vec<&str> = value.split_ascii_whitespace().collect();
    if tokens.len() != 16 {
        return Err(Problem::WrongLength {
            expected: 16,
            found: tokens.len(),
        });
    }
    let mut m = [0.0; 16];
    for (o, t) in m.iter_mut().zip(&tokens) {
        match crate::scan::parse_number(t) {
            Some(v) if v.is_finite() => *o = v,
            _ => {
                return Err(Problem::NotANumber {
                    text: (*t).to_owned(),
                });
            }
        }
    }
    Ok(m)
}
