//! Records of a CSV file read one at a time from disk: memory holds the record being
//! read and one read buffer, whatever the size of the file. A format that is not a
//! CSV (matrix blocks, a PLUS sequence header) is read by its own reader into records
//! that keep the lines they came from ([`RecordSource::from_records`]), so that every
//! error still names the line of the file.

use crate::error::{Problem, SessionError};
use crate::scan;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

const CHUNK: usize = 1 << 20;

/// A file's records, one at a time.
pub(crate) struct RecordSource {
    path: PathBuf,
    file: File,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
    /// The 1-based line the next record starts on.
    line: u64,
    /// Bytes read so far (for the report).
    pub bytes: u64,
    delimiter: u8,
    first: bool,
    /// The last record ended at the end of the file without a line end.
    cut: bool,
    /// Records made by another format's reader: (line, text), in order.
    made: Option<std::vec::IntoIter<(u64, String)>>,
    current: String,
}

impl RecordSource {
    /// Opens `path`.
    pub fn open(path: &Path, delimiter: u8) -> Result<Self, SessionError> {
        let file = File::open(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                SessionError::MissingFile {
                    path: path.to_owned(),
                    partial: None,
                }
            } else {
                SessionError::io(path, "cannot read", e)
            }
        })?;
        Ok(Self {
            path: path.to_owned(),
            file,
            buf: Vec::with_capacity(CHUNK),
            start: 0,
            eof: false,
            line: 1,
            bytes: 0,
            delimiter,
            first: true,
            cut: false,
            made: None,
            current: String::new(),
        })
    }

    /// Records another format's reader made of `path`, each with the line of `path` it
    /// came from.
    pub fn from_records(
        path: &Path,
        delimiter: u8,
        records: Vec<(u64, String)>,
    ) -> Result<Self, SessionError> {
        let mut source = Self::open(path, delimiter)?;
        source.made = Some(records.into_iter());
        Ok(source)
    }

    /// Whether the last record read ended at the end of the file without a line
    /// end: a file cut short while it was written.
    pub fn last_was_cut(&self) -> bool {
        self.cut
    }

    fn fill(&mut self) -> Result<(), SessionError> {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        let old = self.buf.len();
        self.buf.resize(old + CHUNK, 0);
        let n = loop {
            match self.file.read(&mut self.buf[old..]) {
                Ok(n) => break n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(SessionError::io(&self.path, "cannot read", e)),
            }
        };
        self.buf.truncate(old + n);
        self.bytes += n as u64;
        if n == 0 {
            self.eof = true;
        }
        Ok(())
    }

    /// The next non-empty record: its line and its bytes (without the line end), checked
    /// to be UTF-8. `None` at the end of the file.
    pub fn next_record(&mut self) -> Result<Option<(u64, &str)>, SessionError> {
        if let Some(made) = self.made.as_mut() {
            return Ok(made.next().map(|(line, text)| {
                self.current = text;
                (line, self.current.as_str())
            }));
        }
        loop {
            if self.first && (self.buf.len() >= 3 || self.eof) {
                self.first = false;
                if self.buf.starts_with(b"\xEF\xBB\xBF") {
                    self.start = 3;
                }
            }
            let found = if self.first {
                None
            } else {
                scan::record_end(&self.buf, self.start, self.delimiter)
            };
            let (end, after) = match found {
                // A `\r` at the end of the buffer may be half of a `\r\n`.
                Some((end, _))
                    if !self.eof && end + 1 == self.buf.len() && self.buf[end] == b'\r' =>
                {
                    self.fill()?;
                    continue;
                }
                Some(span) => span,
                None if self.eof => {
                    if self.start >= self.buf.len() {
                        return Ok(None);
                    }
                    self.cut = true;
                    (self.buf.len(), self.buf.len())
                }
                None => {
                    self.fill()?;
                    continue;
                }
            };
            let begin = self.start;
            let here = self.line;
            let record = &self.buf[begin..end];
            let inner_lines = if memchr::memchr(b'"', record).is_some() {
                scan::count_lines(record)
            } else {
                0
            };
            self.line += inner_lines + u64::from(after > end);
            self.start = after;
            if end == begin {
                continue;
            }
            let record = &self.buf[begin..end];
            return match std::str::from_utf8(record) {
                Ok(text) => Ok(Some((here, text))),
                Err(e) => {
                    let field =
                        1 + memchr::memchr_iter(self.delimiter, &record[..e.valid_up_to()]).count();
                    Err(SessionError::invalid(
                        &self.path,
                        here,
                        format!("column {field}"),
                        Problem::NotUtf8,
                    ))
                }
            };
        }
    }
}
