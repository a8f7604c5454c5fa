//! `--format matrix-blocks` (FORMATS.md, "Matrix blocks"): one receiver's poses as
//! 4×4 homogeneous transforms `[R t; 0 0 0 1]`, one per frame, each written as four
//! lines of four numbers (blanks, tabs or commas between them), blocks one after the
//! other with or without blank lines between; `#` starts a comment. The frames were
//! taken at a stated rate. This is how scikit-surgery's and PLUS's pivot data are kept
//! and how a host program prints Polhemus FASTRAK/Patriot direction cosines (output
//! items 5-7 are the rows of the same `R`, FASTRAK manual Rev. G p. 59 note 3) with
//! the position beside them.
//!
//! The file is read whole (it is text of a few numbers a frame) into the records of a
//! wide layout, each keeping the line its block starts on; every error names the line
//! and the matrix entry.

use super::plus::{check_rotation, layout_for, transform_record};
use super::{ImportError, Made, Problem, SessionError, SkippedRows, Station};
use crate::table::read_bytes;
use std::collections::BTreeMap;
use std::path::Path;

/// Tolerance on the bottom row `0 0 0 1` of a homogeneous transform: printed values.
const BOTTOM_ROW_TOLERANCE: f64 = 1e-6;

/// Reads `path` as matrix blocks of one receiver at `rate_hz`, as `station`.
pub(super) fn read(
    path: &Path,
    rate_hz: f64,
    station: Station,
    skip_bad_rows: bool,
) -> Result<Made, ImportError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(SessionError::invalid(
            path,
            0,
            "rate",
            Problem::NotPositive { value: rate_hz },
        )
        .into());
    }
    let bytes = read_bytes(path)?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let line = 1 + memchr::memchr_iter(b'\n', &bytes[..e.valid_up_to()]).count() as u64;
        SessionError::invalid(path, line, "text", Problem::NotUtf8)
    })?;
    let name = "matrix";
    let mut layout = layout_for(&[(station, name.to_owned())], false);
    layout.time = None;
    layout.rate_hz = Some(rate_hz);
    layout.units = None;
    let mut records = vec![(1, header_record(name))];
    let mut skipped: BTreeMap<String, SkippedRows> = BTreeMap::new();
    // The rows of the block being read: (line, four numbers).
    let mut rows: Vec<(u64, [f64; 4])> = Vec::with_capacity(4);
    let mut frame: u64 = 0;
    let incomplete = |rows: &[(u64, [f64; 4])], frame: u64| {
        let (line, _) = rows[0];
        SessionError::invalid(
            path,
            line,
            format!("block {}", frame + 1),
            Problem::Layout {
                message: format!(
                    "a 4x4 matrix block starting here has only {} of its 4 rows",
                    rows.len()
                ),
            },
        )
    };
    let lines: Vec<&str> = text.split('\n').collect();
    for (k, raw) in lines.iter().enumerate() {
        let line = k as u64 + 1;
        let body = raw.split('#').next().unwrap_or_default();
        let body = body.trim_start_matches('\u{feff}');
        let tokens: Vec<&str> = body
            .split(|c: char| c.is_ascii_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
            .collect();
        if tokens.is_empty() {
            if !rows.is_empty() {
                let err = incomplete(&rows, frame);
                if !skip_bad_rows {
                    return Err(err.into());
                }
                note(&mut skipped, "an incomplete matrix block", &err);
                rows.clear();
            }
            continue;
        }
        let row_in_block = rows.len() + 1;
        let field = |c: usize| format!("block {} row {row_in_block} column {c}", frame + 1);
        if tokens.len() != 4 {
            let err = SessionError::invalid(
                path,
                line,
                field(if tokens.len() < 4 {
                    tokens.len() + 1
                } else {
                    5
                }),
                Problem::WrongLength {
                    expected: 4,
                    found: tokens.len(),
                },
            );
            // A last line cut short while the file was written.
            let cut = k + 1 == lines.len() && !raw.is_empty();
            if !skip_bad_rows {
                return Err(if cut {
                    ImportError::CutShort { source: err }
                } else {
                    err.into()
                });
            }
            note(
                &mut skipped,
                if cut {
                    "the last line, cut short"
                } else {
                    "a matrix row without four numbers"
                },
                &err,
            );
            rows.clear();
            continue;
        }
        let mut v = [0.0; 4];
        let mut bad = None;
        for (c, t) in tokens.iter().enumerate() {
            match crate::scan::parse_number(t) {
                Some(x) if x.is_finite() => v[c] = x,
                _ => {
                    bad = Some(SessionError::invalid(
                        path,
                        line,
                        field(c + 1),
                        Problem::NotANumber {
                            text: (*t).to_owned(),
                        },
                    ));
                    break;
                }
            }
        }
        if let Some(err) = bad {
            if !skip_bad_rows {
                return Err(err.into());
            }
            note(&mut skipped, "not a number", &err);
            rows.clear();
            continue;
        }
        rows.push((line, v));
        if rows.len() < 4 {
            continue;
        }
        let (first_line, _) = rows[0];
        let bottom = rows[3].1;
        let bad_bottom = bottom
            .iter()
            .zip([0.0, 0.0, 0.0, 1.0])
            .position(|(a, b)| !((a - b).abs() <= BOTTOM_ROW_TOLERANCE));
        let mut m = [0.0; 16];
        for (r, (_, row)) in rows.iter().enumerate() {
            m[4 * r..4 * r + 4].copy_from_slice(row);
        }
        let checked = match bad_bottom {
            Some(c) => Err(SessionError::invalid(
                path,
                rows[3].0,
                format!("block {} row 4 column {}", frame + 1, c + 1),
                Problem::Layout {
                    message: format!(
                        "the last row of a homogeneous transform is 0 0 0 1, not {} {} {} {}",
                        bottom[0], bottom[1], bottom[2], bottom[3]
                    ),
                },
            )),
            None => check_rotation(&m).map_err(|problem| {
                SessionError::invalid(path, first_line, format!("block {}", frame + 1), problem)
            }),
        };
        rows.clear();
        match checked {
            Ok(()) => {
                records.push((first_line, format!("{frame},{}", transform_record(&m))));
                frame += 1;
            }
            Err(err) if skip_bad_rows => note(&mut skipped, "not a rigid transform", &err),
            Err(err) => return Err(err.into()),
        }
    }
    if !rows.is_empty() {
        let err = incomplete(&rows, frame);
        if !skip_bad_rows {
            return Err(ImportError::CutShort { source: err });
        }
        note(&mut skipped, "the last block, cut short", &err);
    }
    Ok(Made {
        layout,
        records,
        skipped,
        tools: Vec::new(),
    })
}

/// The header of the records [`read`] makes.
fn header_record(name: &str) -> String {
    format!("frame,{}", super::plus::transform_columns(name).join(","))
}

/// Counts a skipped part of the file under `reason`, keeping the first error.
pub(super) fn note(skipped: &mut BTreeMap<String, SkippedRows>, reason: &str, err: &SessionError) {
    skipped
        .entry(reason.to_owned())
        .or_insert_with(|| SkippedRows {
            rows: 0,
            first: err.to_string(),
        })
        .rows += 1;
}
