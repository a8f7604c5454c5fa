//! The CSV layer shared by every reader: columns found by header name, rows
//! checked field by field, with `file:line:field` errors.
//!
//! The whole file is read into memory first (sessions are megabytes): that lets
//! the reader tell a final row without a newline, which is fine when it is
//! complete, from a row cut short by an interrupted writer. Records are split by
//! [`crate::scan`], which is what makes reading fast.

use crate::error::{Problem, SessionError};
use crate::scan::{self, Fields};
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
    record: &'a str,
    fields: &'a Fields,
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
        // whole file has been checked to be UTF-8.
        self.fields.text(self.record, index)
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
        parse_u64(text).ok_or_else(|| {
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
        let number = parse_u64(text).ok_or_else(|| {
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

    /// The optional `flags` field at optional column `i`: one letter per mark, in any
    /// order (FORMATS.md). A [`phalanx_core::sample::Sample`] holds one: the device's
    /// runtime letter when there is one, else phalanx's own `m` (restored from a
    /// hemisphere mirror), so that a device's warning is never hidden behind ours.
    pub fn flag(&self, i: usize) -> Result<Option<char>, SessionError> {
        let Some(text) = self.opt_text(i) else {
            return Ok(None);
        };
        if let Some(letter) = text.chars().find(|&c| !is_flag_letter(c)) {
            return Err(self.err(
                self.opt_names[i],
                Problem::BadFlag {
                    text: text.to_owned(),
                    letter,
                },
            ));
        }
        Ok(text.chars().find(|&c| c != 'm').or(text.chars().next()))
    }

    /// An error about required column `i` of this row.
    pub fn error(&self, i: usize, problem: Problem) -> SessionError {
        self.err(self.names[i], problem)
    }
}

/// A mark `flags` may hold: an ASCII letter (FORMATS.md names the device's runtime
/// letters `a`-`g`, `A`-`G`, `I`, `u` and phalanx's own `m`; a letter it does not name is
/// kept, not refused, since other firmware or tools may add their own).
pub(crate) fn is_flag_letter(c: char) -> bool {
    c.is_ascii_alphabetic()
}

/// A finite `f64`, or why the text is not one.
pub(crate) fn parse_f64(text: &str) -> Result<f64, Problem> {
    match scan::parse_number(text) {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(Problem::NotFinite {
            text: text.to_owned(),
        }),
        None => Err(Problem::NotANumber {
            text: text.to_owned(),
        }),
    }
}

std::thread_local! {
    /// The read buffer [`with_bytes`] reuses: a session's files are read one after the
    /// other, and reading each into fresh memory cost as much (page faults) as parsing it.
    static BUFFER: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A buffer larger than this is given back after use instead of kept for the next file.
const KEEP_BUFFER_BYTES: usize = 64 << 20;

/// Calls `f` with the contents of the file at `path`, read into a buffer this thread
/// reuses from file to file.
pub(crate) fn with_bytes<T>(
    path: &Path,
    f: impl FnOnce(&[u8]) -> Result<T, SessionError>,
) -> Result<T, SessionError> {
    let read = |buf: &mut Vec<u8>| -> Result<(), SessionError> {
        use std::io::Read as _;
        buf.clear();
        let mut file = std::fs::File::open(path).map_err(|e| open_error(path, e))?;
        file.read_to_end(buf)
            .map_err(|e| SessionError::io(path, "cannot read", e))?;
        Ok(())
    };
    BUFFER.with(|cell| {
        let Ok(mut buf) = cell.try_borrow_mut() else {
            // Called from inside another reader's `f`: a buffer of its own.
            let mut own = Vec::new();
            read(&mut own)?;
            return f(&own);
        };
        read(&mut buf)?;
        let result = f(&buf);
        if buf.capacity() > KEEP_BUFFER_BYTES {
            *buf = Vec::new();
        }
        result
    })
}

fn open_error(path: &Path, e: std::io::Error) -> SessionError {
    if e.kind() == std::io::ErrorKind::NotFound {
        SessionError::MissingFile {
            path: path.to_owned(),
            partial: None,
        }
    } else {
        SessionError::io(path, "cannot read", e)
    }
}

/// Reads the file at `path`.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, SessionError> {
    std::fs::read(path).map_err(|e| open_error(path, e))
}

/// A non-negative integer as `u64::from_str` reads it (an optional `+`, then digits).
fn parse_u64(text: &str) -> Option<u64> {
    let digits = text.strip_prefix('+').unwrap_or(text).as_bytes();
    if digits.is_empty() || digits.len() > 19 || !digits.iter().all(u8::is_ascii_digit) {
        return text.parse::<u64>().ok();
    }
    Some(
        digits
            .iter()
            .fold(0u64, |n, &d| n * 10 + u64::from(d - b'0')),
    )
}

/// The 1-based line and 0-based field of byte `at` of `data`, for a UTF-8 error.
fn locate(data: &[u8], at: usize) -> (u64, usize) {
    let line = 1 + scan::count_lines(&data[..at]);
    let line_start = data[..at]
        .iter()
        .rposition(|&b| b == b'\n' || b == b'\r')
        .map_or(0, |i| i + 1);
    let field = memchr::memchr_iter(b',', &data[line_start..at]).count();
    (line, field)
}

/// Reads every data row of `data` (the contents of `path`) through `on_row`,
/// after checking the header against `schema`. Returns the line and the byte
/// offset (in `data`) of a dropped cut last line, when `cut` is
/// [`CutLine::Drop`] and there was one.
///
/// Records end at `\n`, `\r\n` or a lone `\r` (outside quoted fields); empty lines
/// are skipped; a row may carry more fields than the header (ignored), never fewer.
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
    let text = match std::str::from_utf8(data) {
        Ok(text) => text,
        Err(e) => {
            // Checked once for the whole file: every field is text from here on.
            let (line, field) = locate(data, e.valid_up_to());
            let field = if line == 1 {
                "header".to_owned()
            } else {
                first_line_names(data)
                    .get(field)
                    .cloned()
                    .unwrap_or_else(|| "header".to_owned())
            };
            return Err(SessionError::invalid(path, line, field, Problem::NotUtf8));
        }
    };
    let mut fields = Fields::default();
    let mut pos = 0usize;
    let mut line = 1u64;
    // The next record: its line, its bytes, whether it ended without a line end.
    let next = |pos: &mut usize, line: &mut u64| -> Option<(u64, usize, usize, bool, bool)> {
        loop {
            if *pos >= data.len() {
                return None;
            }
            let start = *pos;
            let here = *line;
            let (end, after, cut, quoted) =
                if let Some((end, after, quoted)) = scan::record_end_quoted(data, start, b',') {
                    (end, after, false, quoted)
                } else {
                    let quoted = memchr::memchr(b'"', &data[start..]).is_some();
                    (data.len(), data.len(), true, quoted)
                };
            *pos = after;
            let inner = &data[start..end];
            *line += u64::from(!cut) + if quoted { scan::count_lines(inner) } else { 0 };
            if end > start {
                return Some((here, start, end, cut, quoted));
            }
        }
    };
    let Some((header_line, hs, he, _, _)) = next(&mut pos, &mut line) else {
        return Err(SessionError::invalid(path, 1, "header", Problem::Empty));
    };
    fields.split(&data[hs..he], b',');
    let mut header: Vec<String> = Vec::with_capacity(fields.len());
    for i in 0..fields.len() {
        header.push(fields.text(&text[hs..he], i).to_owned());
    }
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
    while let Some((row_line, start, end, unterminated, quoted)) = next(&mut pos, &mut line) {
        if unterminated && cut == CutLine::Drop {
            return Ok(Some((row_line, (start + bom) as u64)));
        }
        // Record ends are ASCII: character boundaries of the checked text.
        let record = text.get(start..end).unwrap_or_default();
        fields.split_known(record.as_bytes(), b',', quoted);
        if fields.len() < expected {
            let field = header[fields.len()].clone();
            let problem = if unterminated {
                Problem::TruncatedRow {
                    fields: fields.len(),
                    expected,
                }
            } else {
                Problem::MissingField {
                    fields: fields.len(),
                    expected,
                }
            };
            return Err(SessionError::invalid(path, row_line, field, problem));
        }
        if unterminated {
            check_last_field(path, row_line, record, &fields, &header, schema)?;
        }
        on_row(&Row {
            path,
            record,
            fields: &fields,
            line: row_line,
            cols: &cols,
            opt: &opt,
            names: schema.required,
            opt_names: schema.optional,
        })?;
    }
    Ok(None)
}

/// The names of the first line's fields, for a UTF-8 error further down.
fn first_line_names(data: &[u8]) -> Vec<String> {
    let end = scan::record_end(data, 0, b',').map_or(data.len(), |(e, _)| e);
    let head = &data[..end];
    let mut f = Fields::default();
    f.split(head, b',');
    (0..f.len())
        .map(|i| String::from_utf8_lossy(f.raw(head, i).trim_ascii()).into_owned())
        .collect()
}

/// A final unterminated row is complete unless its last field is a position or
/// angle with fewer decimals than every writer gives: then the file was cut
/// inside that number.
fn check_last_field(
    path: &Path,
    line: u64,
    record: &str,
    fields: &Fields,
    header: &[String],
    schema: &Schema,
) -> Result<(), SessionError> {
    let last = fields.len() - 1;
    let Some(name) = header.get(last) else {
        return Ok(()); // An unnamed extra column: nothing to check against.
    };
    if !schema.precise.contains(&name.as_str()) {
        return Ok(());
    }
    let text = fields.text(record, last).to_owned();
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
