//! The CSV layer shared by every reader: columns found by header name, rows
//! checked field by field, with `file:line:field` errors.
//!
//! A reader tells a final row without a newline, which is fine when it is complete,
//! from a row cut short by an interrupted writer. Records are split by `scan.rs`.
//! Small files are read whole (`with_bytes`, `for_each_row`); recordings are read in
//! pieces of whole records (`ChunkReader`), which `recording.rs` parses in parallel.
//!
//! Other crates read their own CSV files through [`read_rows`] (`angles.csv` in
//! `phalanx-export`): the same rules, the same errors.

use crate::error::{Problem, SessionError};
use crate::scan::{self, Fields};
use phalanx_core::sample::{MAX_STATION, Station};
use std::path::{Path, PathBuf};

/// Positions and angles carry at least this many decimals (FORMATS.md); only
/// used to recognise a number cut short at the very end of a file.
pub const MIN_DECIMALS: usize = 4;

/// Angles may exceed (−180, 180] by this much, for rounding in other writers.
pub const ANGLE_TOLERANCE_DEG: f64 = 1e-3;

/// The columns a reader looks for.
#[derive(Debug, Clone, Copy)]
pub struct Schema {
    /// Columns that must be present, in the order the reader asks for them.
    pub required: &'static [&'static str],
    /// Columns read when present.
    pub optional: &'static [&'static str],
    /// Columns whose values carry at least [`MIN_DECIMALS`] decimals.
    pub precise: &'static [&'static str],
}

/// What to do with a final line that lacks its newline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CutLine {
    /// A complete row is accepted; a cut one is an error.
    Check,
    /// Drop it whatever it holds (recovering a `.partial` file, whose writer
    /// ends every row with a newline, so an unterminated line is always cut).
    Drop,
}

/// One data row: its fields and where it came from. Columns are asked for by their
/// index in the [`Schema`]'s `required` (or `optional`) list, whatever their place in
/// the file; each value's error names the file, line and column.
pub struct Row<'a> {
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

/// Where the first byte that is not UTF-8 lies: its 1-based line (counting from `line`,
/// the line `data` starts on) and the 0-based field on that line (commas before it).
fn locate(data: &[u8], at: usize, line: u64) -> (u64, usize) {
    let line = line + scan::count_lines(&data[..at]);
    let line_start = data[..at]
        .iter()
        .rposition(|&b| b == b'\n' || b == b'\r')
        .map_or(0, |i| i + 1);
    let field = memchr::memchr_iter(b',', &data[line_start..at]).count();
    (line, field)
}

/// The text of `data`, or where it stops being UTF-8 (see [`locate`]; `data` starts on
/// line `line`).
pub(crate) fn check_utf8(data: &[u8], line: u64) -> Result<&str, (u64, usize)> {
    std::str::from_utf8(data).map_err(|e| locate(data, e.valid_up_to(), line))
}

/// The error for a byte that is not UTF-8 at `(line, field)`; `first_names` are the
/// fields of the file's first line (the header's names).
pub(crate) fn utf8_error(
    path: &Path,
    (line, field): (u64, usize),
    first_names: &[String],
) -> SessionError {
    let field = if line == 1 {
        "header".to_owned()
    } else {
        first_names
            .get(field)
            .cloned()
            .unwrap_or_else(|| "header".to_owned())
    };
    SessionError::invalid(path, line, field, Problem::NotUtf8)
}

/// One record of a file: where its bytes lie and the line it starts on.
#[derive(Clone, Copy)]
pub(crate) struct Record {
    /// The line it starts on (counted from the line its data started on).
    pub line: u64,
    /// Where its bytes start.
    pub start: usize,
    /// Where its bytes end, before the line end.
    pub end: usize,
    /// It ended with the data, without a line end.
    pub unterminated: bool,
    /// It holds a `"`.
    pub quoted: bool,
    /// It ended with the data because a `"` it opened is never closed, across line
    /// ends: not a line a crash cut (a writer's last line has no line end inside it)
    /// but damage, refused as [`Problem::UnclosedQuote`].
    pub unclosed: bool,
}

impl Record {
    /// The last line of an unfinished file, cut where a writer was stopped: its
    /// readers for `.partial` files drop it ([`CutLine::Drop`]).
    pub fn is_cut(&self) -> bool {
        self.unterminated && !self.unclosed
    }
}

/// The non-empty records of `data` in order (empty lines are skipped but counted).
pub(crate) struct Records<'a> {
    data: &'a [u8],
    pos: usize,
    /// The line the next record starts on.
    pub line: u64,
}

impl<'a> Records<'a> {
    /// The records of `data`, whose first byte is on line `line`.
    pub fn new(data: &'a [u8], line: u64) -> Self {
        Self { data, pos: 0, line }
    }

    /// The byte the next record starts at.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Moves past a record read in place that starts at [`Self::position`], a line of
    /// its own, whose line end ends before `after`.
    pub fn skip_line(&mut self, after: usize) {
        self.pos = after;
        self.line += 1;
    }
}

impl Iterator for Records<'_> {
    type Item = Record;

    fn next(&mut self) -> Option<Record> {
        let data = self.data;
        loop {
            if self.pos >= data.len() {
                return None;
            }
            let start = self.pos;
            let here = self.line;
            let (end, after, unterminated, quoted) =
                if let Some((end, after, quoted)) = scan::record_end_quoted(data, start, b',') {
                    (end, after, false, quoted)
                } else {
                    let quoted = memchr::memchr(b'"', &data[start..]).is_some();
                    (data.len(), data.len(), true, quoted)
                };
            self.pos = after;
            self.line += u64::from(!unterminated)
                + if quoted {
                    scan::count_lines(&data[start..end])
                } else {
                    0
                };
            if end > start {
                let unclosed = unterminated
                    && quoted
                    && memchr::memchr2(b'\n', b'\r', &data[start..end]).is_some();
                return Some(Record {
                    line: here,
                    start,
                    end,
                    unterminated,
                    quoted,
                    unclosed,
                });
            }
        }
    }
}

/// A file's header: its column names and where the schema's columns are.
pub(crate) struct Header {
    /// The names, in file order.
    pub names: Vec<String>,
    /// The column of each required name.
    pub cols: Vec<usize>,
    /// The column of each optional name, if present.
    pub opt: Vec<Option<usize>>,
}

impl Header {
    /// Reads the header `record` (its text), found on `line`.
    pub fn parse(
        path: &Path,
        line: u64,
        record: &str,
        schema: &Schema,
    ) -> Result<Self, SessionError> {
        let mut fields = Fields::default();
        fields.split(record.as_bytes(), b',');
        let names: Vec<String> = (0..fields.len())
            .map(|i| fields.text(record, i).to_owned())
            .collect();
        for (i, name) in names.iter().enumerate() {
            if let Some(first) = names[..i].iter().position(|n| n == name) {
                return Err(SessionError::invalid(
                    path,
                    line,
                    name.clone(),
                    Problem::DuplicateColumn { first: first + 1 },
                ));
            }
        }
        let find = |name: &str| names.iter().position(|h| h == name);
        let mut cols = Vec::with_capacity(schema.required.len());
        for name in schema.required {
            let Some(index) = find(name) else {
                return Err(SessionError::invalid(
                    path,
                    line,
                    *name,
                    Problem::MissingColumn,
                ));
            };
            cols.push(index);
        }
        let opt = schema.optional.iter().map(|n| find(n)).collect();
        Ok(Self { names, cols, opt })
    }
}

/// Splits data records against a header and checks their field count: the rows a
/// reader's `on_row` sees.
pub(crate) struct RowSplitter<'a> {
    path: &'a Path,
    schema: &'a Schema,
    header: &'a Header,
    fields: Fields,
}

impl<'a> RowSplitter<'a> {
    pub fn new(path: &'a Path, schema: &'a Schema, header: &'a Header) -> Self {
        Self {
            path,
            schema,
            header,
            fields: Fields::default(),
        }
    }

    /// Calls `on_row` with the row of `record` (a record of `text`, its line given as
    /// `line`), after checking that it holds every header column and, when it is a final
    /// line without a line end, that it was not cut inside a number.
    pub fn with_row<T>(
        &mut self,
        text: &str,
        record: &Record,
        line: u64,
        on_row: impl FnOnce(&Row<'_>) -> Result<T, SessionError>,
    ) -> Result<T, SessionError> {
        // Record ends are ASCII: character boundaries of the checked text.
        let record_text = text.get(record.start..record.end).unwrap_or_default();
        self.fields
            .split_known(record_text.as_bytes(), b',', record.quoted);
        let expected = self.header.names.len();
        let fields = &self.fields;
        if record.unclosed {
            // The open quote is in the last field the row reached.
            let at = fields.len().saturating_sub(1);
            let field = self
                .header
                .names
                .get(at)
                .cloned()
                .unwrap_or_else(|| format!("column {}", at + 1));
            return Err(SessionError::invalid(
                self.path,
                line,
                field,
                Problem::UnclosedQuote,
            ));
        }
        if fields.len() < expected {
            let field = self.header.names[fields.len()].clone();
            let problem = if record.unterminated {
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
            return Err(SessionError::invalid(self.path, line, field, problem));
        }
        if record.unterminated {
            check_last_field(
                self.path,
                line,
                record_text,
                fields,
                &self.header.names,
                self.schema,
            )?;
        }
        on_row(&Row {
            path: self.path,
            record: record_text,
            fields,
            line,
            cols: &self.header.cols,
            opt: &self.header.opt,
            names: self.schema.required,
            opt_names: self.schema.optional,
        })
    }
}

/// A file read in pieces of whole records, for readers that parse the pieces in
/// parallel: memory holds the pieces being parsed, whatever the size of the file.
pub(crate) struct ChunkReader {
    path: PathBuf,
    file: std::fs::File,
    carry: Vec<u8>,
    eof: bool,
    first: bool,
    /// The file offset of the next piece's first byte.
    offset: u64,
    size: usize,
}

/// A piece of a file: whole records, or at the end of the file whatever is left.
pub(crate) struct Chunk {
    /// The bytes.
    pub data: Vec<u8>,
    /// The file offset of `data[0]`.
    pub offset: u64,
}

impl ChunkReader {
    /// Opens `path`, to be read in pieces of about `size` bytes.
    pub fn open(path: &Path, size: usize) -> Result<Self, SessionError> {
        Ok(Self {
            path: path.to_owned(),
            file: std::fs::File::open(path).map_err(|e| open_error(path, e))?,
            carry: Vec::new(),
            eof: false,
            first: true,
            offset: 0,
            size: size.max(1),
        })
    }

    /// The size of the file, as its metadata says.
    pub fn file_len(&self) -> u64 {
        self.file.metadata().map_or(0, |m| m.len())
    }

    /// Sets the size of the pieces still to read.
    pub fn set_size(&mut self, size: usize) {
        self.size = size.max(1);
    }

    /// The buffer the last [`Self::next_chunk`] was given, once the file is read.
    pub fn into_buffer(self) -> Vec<u8> {
        self.carry
    }

    /// The next piece, read into `buf` (whose allocation it reuses); `None` once the
    /// file is read. A UTF-8 byte-order mark at the start of the file is skipped.
    pub fn next_chunk(&mut self, mut buf: Vec<u8>) -> Result<Option<Chunk>, SessionError> {
        use std::io::Read as _;
        buf.clear();
        buf.append(&mut self.carry);
        let mut want = self.size;
        loop {
            while !self.eof && buf.len() < want {
                let asked = want - buf.len();
                // Read in place: growing the buffer as it fills copies it.
                buf.reserve(asked);
                let got = (&mut self.file)
                    .take(asked as u64)
                    .read_to_end(&mut buf)
                    .map_err(|e| SessionError::io(&self.path, "cannot read", e))?;
                if got < asked {
                    self.eof = true;
                }
            }
            if self.first && (buf.len() >= 3 || self.eof) {
                self.first = false;
                if buf.starts_with(b"\xEF\xBB\xBF") {
                    buf.drain(..3);
                    self.offset = 3;
                }
            }
            let cut = if self.eof {
                Some(buf.len())
            } else {
                record_cut(&buf)
            };
            if let Some(cut) = cut {
                if cut == 0 {
                    // Kept for `into_buffer`.
                    self.carry = buf;
                    return Ok(None);
                }
                self.carry.extend_from_slice(&buf[cut..]);
                buf.truncate(cut);
                let offset = self.offset;
                self.offset += cut as u64;
                return Ok(Some(Chunk { data: buf, offset }));
            }
            // Not one whole record yet: read on.
            want = buf.len().max(self.size) * 2;
        }
    }
}

/// Where the whole records at the start of `buf` end, when more of the file follows
/// it: after the last line end outside quotes, and never between the `\r` and `\n` of
/// a CRLF. `None` when `buf` holds no whole record.
fn record_cut(buf: &[u8]) -> Option<usize> {
    // A `\r` as the last byte may be the first half of a CRLF.
    let usable = |after: usize| after < buf.len() || buf[after - 1] == b'\n';
    if memchr::memchr(b'"', buf).is_none() {
        // No quotes: every line end ends a record.
        let mut end = buf.len();
        while let Some(at) = memchr::memrchr2(b'\n', b'\r', &buf[..end]) {
            if usable(at + 1) {
                return Some(at + 1);
            }
            end = at;
        }
        return None;
    }
    let mut cut = None;
    let mut pos = 0;
    while pos < buf.len() {
        let Some((_, after)) = scan::record_end(buf, pos, b',') else {
            break;
        };
        if !usable(after) {
            break;
        }
        cut = Some(after);
        pos = after;
    }
    cut
}

/// Reads every data row of the CSV file at `path` through `on_row`, after checking its
/// header against `schema`: columns found by name (others ignored), records ending at
/// `\n`, `\r\n` or a lone `\r`, RFC 4180 quotes, empty lines skipped, a UTF-8
/// byte-order mark accepted, a row with fewer fields than the header refused, and a
/// final line without its line end accepted unless it was cut inside a number of a
/// `precise` column. Every error names the file, line and field.
pub fn read_rows(
    path: &Path,
    schema: &Schema,
    on_row: impl FnMut(&Row<'_>) -> Result<(), SessionError>,
) -> Result<(), SessionError> {
    let data = read_bytes(path)?;
    for_each_row(path, &data, schema, CutLine::Check, on_row).map(|_| ())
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
    // Checked once for the whole file: every field is text from here on.
    let text = check_utf8(data, 1).map_err(|at| utf8_error(path, at, &first_line_names(data)))?;
    let mut records = Records::new(data, 1);
    let Some(head) = records.next() else {
        return Err(SessionError::invalid(path, 1, "header", Problem::Empty));
    };
    let header = Header::parse(path, head.line, &text[head.start..head.end], schema)?;
    let mut rows = RowSplitter::new(path, schema, &header);
    for record in records {
        if record.is_cut() && cut == CutLine::Drop {
            return Ok(Some((record.line, (record.start + bom) as u64)));
        }
        rows.with_row(text, &record, record.line, &mut on_row)?;
    }
    Ok(None)
}

/// The names of the first line's fields, for a UTF-8 error further down.
pub(crate) fn first_line_names(data: &[u8]) -> Vec<String> {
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
