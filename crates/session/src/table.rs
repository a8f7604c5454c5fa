//! The CSV layer shared by every reader: columns found by header name, rows
//! checked field by field, with `file:line:field` errors.
//!
//! The whole file is read into memory first (sessions are megabytes): that lets
//! the reader tell a final row without a newline, which is fine when it is
//! complete, from a row cut short by an interrupted writer.

use crate::error::{Problem, SessionError};
use phalanx_core::sample::{MAX_STATION, Station};
use std::path::Path;

/// Positions and angles carry at least this many decimals (FORMATS.md); only
/// used to recognise a number cut short at the very end of a file.
pub(crate) const MIN_DECIMALS: usize = 4;

/// Angles may exceed (−180, 180] by this much, for rounding in other writers.
pub(crate) const ANGLE_TOLERANCE_DEG: f64 = 1e-3;

/// The columns a reader looks for.
pub(crate) struct Schema {
    /// Columns that must be present, in the order the reader asks for them.
    pub required: &'static [&'static str],
    /// Columns read when present.
    pub optional: &'static [&'static str],
    /// Columns whose values carry at least [`MIN_DECIMALS`] decimals.
    pub precise: &'static [&'static str],
}

/// What to do with a final line that lacks its newline.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum CutLine {
    /// A complete row is accepted; a cut one is an error.
    Check,
    /// Drop it whatever it holds (recovering a `.partial` file, whose writer
    /// ends every row with a newline, so an unterminated line is always cut).
    Drop,
}

/// One data row: its fields and where it came from.
pub(crate) struct Row<'a> {
    path: &'a Path,
    record: &'a csv::StringRecord,
    /// 1-based line the row starts on.
    pub line: u64,
    cols: &'a [usize],
    opt: &'a [Option<usize>],
    names: &'a [&'static str],
    opt_names: &'a [&'static str],
}

impl Row<'_> {
    fn err(&self, field: &str, problem: Problem) -> SessionError {
        SessionError::invalid(self.path, self.line, field, problem)
    }

    fn text_at(&self, index: usize) -> &str {
        // The header check guarantees every row has every header column; the
        // CSV reader has checked the row is UTF-8.
        self.record.get(index).unwrap_or_default().trim_ascii()
    }

    /// The text of required column `i` (index into `Schema::required`).
    pub fn text(&self, i: usize) -> &str {
        self.text_at(self.cols[i])
    }

    /// The text of optional column `i`, if the header has it.
    pub fn opt_text(&self, i: usize) -> Option<&str> {
        self.opt[i].map(|index| self.text_at(index))
    }

    /// A finite number.
    pub fn f64(&self, i: usize) -> Result<f64, SessionError> {
        let text = self.text(i);
        parse_f64(text).map_err(|p| self.err(self.names[i], p))
    }

    /// An angle in degrees, in (−180, 180] up to [`ANGLE_TOLERANCE_DEG`].
    pub fn angle_deg(&self, i: usize) -> Result<f64, SessionError> {
        let value = self.f64(i)?;
        if value <= -180.0 - ANGLE_TOLERANCE_DEG || value > 180.0 + ANGLE_TOLERANCE_DEG {
            return Err(self.err(self.names[i], Problem::AngleOutOfRange { value_deg: value }));
        }
        Ok(value)
    }

    /// A non-negative integer.
    pub fn u64(&self, i: usize) -> Result<u64, SessionError> {
        let text = self.text(i);
        text.parse::<u64>().map_err(|_| {
            self.err(
                self.names[i],
                Problem::NotAnInteger {
                    text: text.to_owned(),
                },
            )
        })
    }

    /// A station number, 1 to 16.
    pub fn station(&self, i: usize) -> Result<Station, SessionError> {
        let text = self.text(i);
        let number = text.parse::<u64>().map_err(|_| {
            self.err(
                self.names[i],
                Problem::NotAnInteger {
                    text: text.to_owned(),
                },
            )
        })?;
        u8::try_from(number)
            .ok()
            .filter(|s| (1..=MAX_STATION).contains(s))
            .ok_or_else(|| {
                self.err(
                    self.names[i],
                    Problem::StationOutOfRange {
                        text: text.to_owned(),
                    },
                )
            })
    }

    /// The optional `flags` letter at optional column `i`.
    pub fn flag(&self, i: usize) -> Result<Option<char>, SessionError> {
        let Some(text) = self.opt_text(i) else {
            return Ok(None);
        };
        let mut chars = text.chars();
        match (chars.next(), chars.next()) {
            (None, _) => Ok(None),
            (Some(c), None) => Ok(Some(c)),
            _ => Err(self.err(
                self.opt_names[i],
                Problem::BadFlag {
                    text: text.to_owned(),
                },
            )),
        }
    }

    /// An error about required column `i` of this row.
    pub fn error(&self, i: usize, problem: Problem) -> SessionError {
        self.err(self.names[i], problem)
    }
}

/// A finite `f64`, or why the text is not one.
pub(crate) fn parse_f64(text: &str) -> Result<f64, Problem> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(Problem::NotFinite {
            text: text.to_owned(),
        }),
        Err(_) => Err(Problem::NotANumber {
            text: text.to_owned(),
        }),
    }
}

/// Reads the file at `path`.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, SessionError> {
    std::fs::read(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            SessionError::MissingFile {
                path: path.to_owned(),
                partial: None,
            }
        } else {
            SessionError::io(path, "cannot read", e)
        }
    })
}

/// Reads every data row of `data` (the contents of `path`) through `on_row`,
/// after checking the header against `schema`. Returns the line and the byte
/// offset (in `data`) of a dropped cut last line, when `cut` is
/// [`CutLine::Drop`] and there was one.
pub(crate) fn for_each_row(
    path: &Path,
    data: &[u8],
    schema: &Schema,
    cut: CutLine,
    mut on_row: impl FnMut(&Row<'_>) -> Result<(), SessionError>,
) -> Result<Option<(u64, u64)>, SessionError> {
    let bom = if data.starts_with(b"\xEF\xBB\xBF") {
        3
    } else {
        0
    };
    let data = &data[bom..];
    // Where the final line starts, when the file does not end with a newline.
    let unterminated_from = match data.last() {
        Some(b'\n' | b'\r') | None => None,
        Some(_) => Some(
            data.iter()
                .rposition(|&b| b == b'\n' || b == b'\r')
                .map_or(0, |i| i + 1) as u64,
        ),
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(data);
    let mut record = csv::StringRecord::new();
    let read =
        |reader: &mut csv::Reader<&[u8]>, record: &mut csv::StringRecord, names: &[String]| {
            reader.read_record(record).map_err(|e| match e.kind() {
                csv::ErrorKind::Utf8 { pos, err } => {
                    // The header, once read, names the field.
                    let field = names
                        .get(err.field())
                        .cloned()
                        .unwrap_or_else(|| "header".to_owned());
                    let line = pos.as_ref().map_or(1, csv::Position::line);
                    SessionError::invalid(path, line, field, Problem::NotUtf8)
                }
                _ => SessionError::io(path, "cannot parse CSV", std::io::Error::other(e)),
            })
        };
    if !read(&mut reader, &mut record, &[])? {
        return Err(SessionError::invalid(path, 1, "header", Problem::Empty));
    }
    let header_line = record.position().map_or(1, csv::Position::line);
    let header: Vec<String> = record.iter().map(|f| f.trim().to_owned()).collect();
    for (i, name) in header.iter().enumerate() {
        if let Some(first) = header[..i].iter().position(|n| n == name) {
            return Err(SessionError::invalid(
                path,
                header_line,
                name.clone(),
                Problem::DuplicateColumn { first: first + 1 },
            ));
        }
    }
    let find = |name: &str| header.iter().position(|h| h == name);
    let mut cols = Vec::with_capacity(schema.required.len());
    for name in schema.required {
        let Some(index) = find(name) else {
            return Err(SessionError::invalid(
                path,
                header_line,
                *name,
                Problem::MissingColumn,
            ));
        };
        cols.push(index);
    }
    let opt: Vec<Option<usize>> = schema.optional.iter().map(|n| find(n)).collect();
    let expected = header.len();
    loop {
        if !read(&mut reader, &mut record, &header)? {
            return Ok(None);
        }
        let (line, byte) = record.position().map_or((0, 0), |p| (p.line(), p.byte()));
        let is_cut_candidate = unterminated_from.is_some_and(|from| byte >= from);
        if is_cut_candidate && cut == CutLine::Drop {
            return Ok(Some((line, byte + bom as u64)));
        }
        if record.len() < expected {
            let field = header[record.len()].clone();
            let problem = if is_cut_candidate {
                Problem::TruncatedRow {
                    fields: record.len(),
                    expected,
                }
            } else {
                Problem::MissingField {
                    fields: record.len(),
                    expected,
                }
            };
            return Err(SessionError::invalid(path, line, field, problem));
        }
        if is_cut_candidate {
            check_last_field(path, line, &record, &header, schema)?;
        }
        on_row(&Row {
            path,
            record: &record,
            line,
            cols: &cols,
            opt: &opt,
            names: schema.required,
            opt_names: schema.optional,
        })?;
    }
}

/// A final unterminated row is complete unless its last field is a position or
/// angle with fewer decimals than every writer gives: then the file was cut
/// inside that number.
fn check_last_field(
    path: &Path,
    line: u64,
    record: &csv::StringRecord,
    header: &[String],
    schema: &Schema,
) -> Result<(), SessionError> {
    let last = record.len() - 1;
    let Some(name) = header.get(last) else {
        return Ok(()); // An unnamed extra column: nothing to check against.
    };
    if !schema.precise.contains(&name.as_str()) {
        return Ok(());
    }
    let text = record.get(last).unwrap_or_default().trim().to_owned();
    let decimals = text.split_once('.').map_or(0, |(_, frac)| {
        frac.bytes().take_while(u8::is_ascii_digit).count()
    });
    let has_exponent = text.contains(['e', 'E']);
    if decimals < MIN_DECIMALS && !has_exponent {
        return Err(SessionError::invalid(
            path,
            line,
            name.clone(),
            Problem::TruncatedNumber {
                text,
                min_decimals: MIN_DECIMALS,
            },
        ));
    }
    Ok(())
}
