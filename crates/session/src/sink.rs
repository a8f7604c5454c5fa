//! The session folder's line writers on top of [`crate::atomic`]: a file written
//! row by row under its partial name, and the promotion of a recovered partial.

use crate::atomic::{AtomicFile, rename_into_place};
use crate::error::SessionError;
use std::io::Write;
use std::path::{Path, PathBuf};

// The writers of the session folder reach these through `crate::sink`.
pub(crate) use crate::atomic::{partial_path, write_atomic};

/// A file being written row by row under its partial name.
pub(crate) struct Sink {
    out: AtomicFile,
    /// The 1-based line the next row goes on.
    pub next_line: u64,
}

impl Sink {
    /// Creates `<path>.partial` (replacing a stale one) and writes `header` as line 1.
    pub fn create(path: &Path, header: &str) -> Result<Self, SessionError> {
        let mut sink = Self {
            out: AtomicFile::create(path)?,
            next_line: 1,
        };
        sink.write_line(header)?;
        sink.flush()?;
        Ok(sink)
    }

    /// The partial file's path (for errors about rows being written).
    pub fn partial(&self) -> &Path {
        self.out.partial()
    }

    /// Appends one line (without its newline), buffered.
    pub fn write_line(&mut self, line: &str) -> Result<(), SessionError> {
        self.out
            .write_all(line.as_bytes())
            .and_then(|()| self.out.write_all(b"\n"))
            .map_err(|e| SessionError::io(self.out.partial(), "cannot write", e))?;
        self.next_line += 1;
        Ok(())
    }

    /// Hands the buffered rows to the operating system, so that they outlive a
    /// crash of this process.
    pub fn flush(&mut self) -> Result<(), SessionError> {
        self.out.flush_partial()
    }

    /// Flushes, syncs to disk and renames the file into place.
    pub fn finish(self) -> Result<PathBuf, SessionError> {
        self.out.commit()
    }

    /// Abandons the file: the partial is removed.
    pub fn discard(self) {
        self.out.discard();
    }
}

/// Renames a validated partial file into place, first cutting it at byte
/// `cut_at` (the start of a line the interruption left unfinished), if any.
pub(crate) fn promote(
    partial: &Path,
    path: &Path,
    cut_at: Option<u64>,
) -> Result<(), SessionError> {
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(partial)
        .map_err(|e| SessionError::io(partial, "cannot open", e))?;
    if let Some(len) = cut_at {
        file.set_len(len)
            .map_err(|e| SessionError::io(partial, "cannot truncate", e))?;
    }
    file.sync_all()
        .map_err(|e| SessionError::io(partial, "cannot sync", e))?;
    drop(file);
    rename_into_place(partial, path)
}
