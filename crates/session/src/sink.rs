//! Writing files so that a reader never sees half of one under its final name:
//! everything goes to `<name>.partial` in the same directory, is synced, then
//! renamed into place.

use crate::error::SessionError;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The suffix of an unfinished file.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// Where a writer of `path` keeps the file until it is finished: `<path>.partial`,
/// in the same directory so that the final rename stays on one file system.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(std::ffi::OsStr::to_os_string)
        .unwrap_or_default();
    name.push(PARTIAL_SUFFIX);
    path.with_file_name(name)
}

/// Syncs the directory holding `path` so that a rename survives a power cut.
/// Best effort: some platforms cannot open a directory for syncing.
fn sync_parent(path: &Path) {
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

/// A file being written row by row under its partial name.
pub(crate) struct Sink {
    path: PathBuf,
    partial: PathBuf,
    out: BufWriter<File>,
    /// The 1-based line the next row goes on.
    pub next_line: u64,
}

impl Sink {
    /// Creates `<path>.partial` (replacing a stale one) and writes `header` as line 1.
    pub fn create(path: &Path, header: &str) -> Result<Self, SessionError> {
        let partial = partial_path(path);
        let file =
            File::create(&partial).map_err(|e| SessionError::io(&partial, "cannot create", e))?;
        let mut sink = Self {
            path: path.to_owned(),
            partial,
            out: BufWriter::with_capacity(1 << 16, file),
            next_line: 1,
        };
        sink.write_line(header)?;
        sink.flush()?;
        Ok(sink)
    }

    /// The partial file's path (for errors about rows being written).
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Appends one line (without its newline), buffered.
    pub fn write_line(&mut self, line: &str) -> Result<(), SessionError> {
        self.out
            .write_all(line.as_bytes())
            .and_then(|()| self.out.write_all(b"\n"))
            .map_err(|e| SessionError::io(&self.partial, "cannot write", e))?;
        self.next_line += 1;
        Ok(())
    }

    /// Hands the buffered rows to the operating system, so that they outlive a
    /// crash of this process.
    pub fn flush(&mut self) -> Result<(), SessionError> {
        self.out
            .flush()
            .map_err(|e| SessionError::io(&self.partial, "cannot write", e))
    }

    /// Flushes, syncs to disk and renames the file into place.
    pub fn finish(mut self) -> Result<PathBuf, SessionError> {
        self.flush()?;
        self.out
            .get_ref()
            .sync_all()
            .map_err(|e| SessionError::io(&self.partial, "cannot sync", e))?;
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| SessionError::io(&self.path, "cannot rename into place", e))?;
        sync_parent(&self.path);
        Ok(self.path)
    }
}

/// Writes `contents` to `path` through its partial name and a rename.
pub(crate) fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), SessionError> {
    let partial = partial_path(path);
    let mut file =
        File::create(&partial).map_err(|e| SessionError::io(&partial, "cannot create", e))?;
    file.write_all(contents)
        .and_then(|()| file.sync_all())
        .map_err(|e| SessionError::io(&partial, "cannot write", e))?;
    drop(file);
    std::fs::rename(&partial, path)
        .map_err(|e| SessionError::io(path, "cannot rename into place", e))?;
    sync_parent(path);
    Ok(())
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
    std::fs::rename(partial, path)
        .map_err(|e| SessionError::io(path, "cannot rename into place", e))?;
    sync_parent(path);
    Ok(())
}
