//! Writing a file so that a reader never sees half of it under its final name
//! (FORMATS.md, the `.partial` rule): the bytes go to `NAME.partial` in the same
//! directory, are flushed and synced to disk, the partial is renamed to `NAME`,
//! and the directory is synced so that the rename survives a power cut.
//!
//! [`write_atomic`] writes bytes held in memory (`session.json`, `model.json`);
//! [`AtomicFile`] streams (the recordings, a PNG) and leaves its partial in place
//! if it is dropped unfinished, so that an interrupted recording can be
//! recovered from it.
//!
//! ```
//! use phalanx_session::atomic::{AtomicFile, write_atomic};
//! use std::io::Write as _;
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("model.json");
//! write_atomic(&path, b"{}\n").unwrap();
//! assert_eq!(std::fs::read(&path).unwrap(), b"{}\n");
//!
//! let mut file = AtomicFile::create(&dir.path().join("plot.png")).unwrap();
//! file.write_all(b"...").unwrap();
//! assert!(!dir.path().join("plot.png").exists(), "only the partial so far");
//! file.commit().unwrap();
//! assert!(dir.path().join("plot.png").exists());
//! assert!(!dir.path().join("plot.png.partial").exists());
//! ```

use crate::error::SessionError;
use std::fs::File;
use std::io::{self, BufWriter, Write};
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

/// Writes `bytes` to `path` whole or not at all: to `<path>.partial`, synced,
/// renamed into place, the directory synced. On failure the partial is removed
/// and the error names the file and what failed; a file already at `path`
/// stays as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SessionError> {
    let mut file = AtomicFile::create(path)?;
    if let Err(e) = file.write_all(bytes) {
        let partial = file.partial().to_owned();
        file.discard();
        return Err(SessionError::io(&partial, "cannot write", e));
    }
    let partial = file.partial().to_owned();
    file.commit().map(drop).inspect_err(|_| {
        let _ = std::fs::remove_file(&partial);
    })
}

/// A file being written under its partial name, renamed into place by
/// [`AtomicFile::commit`]. Writes are buffered; dropped without a commit, the
/// partial stays (what was flushed of it), for recovery.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    partial: PathBuf,
    out: BufWriter<File>,
}

impl AtomicFile {
    /// Creates `<path>.partial`, replacing a stale one. A path that names no
    /// file (`/`, `..`) is refused.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        if path.file_name().is_none() {
            let e = io::Error::new(io::ErrorKind::InvalidInput, "not a file name");
            return Err(SessionError::io(path, "cannot write", e));
        }
        let partial = partial_path(path);
        let file =
            File::create(&partial).map_err(|e| SessionError::io(&partial, "cannot create", e))?;
        Ok(Self {
            path: path.to_owned(),
            partial,
            out: BufWriter::with_capacity(1 << 16, file),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The partial file's path (for errors about what is being written).
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Hands the buffered bytes to the operating system, so that they outlive
    /// a crash of this process.
    pub fn flush_partial(&mut self) -> Result<(), SessionError> {
        self.out
            .flush()
            .map_err(|e| SessionError::io(&self.partial, "cannot write", e))
    }

    /// Flushes, syncs the file to disk, renames it into place and syncs the
    /// directory. Returns the final path.
    pub fn commit(mut self) -> Result<PathBuf, SessionError> {
        self.flush_partial()?;
        self.out
            .get_ref()
            .sync_all()
            .map_err(|e| SessionError::io(&self.partial, "cannot sync", e))?;
        rename_into_place(&self.partial, &self.path)?;
        Ok(self.path)
    }

    /// Abandons the file: the partial is removed (best effort); a file already
    /// at the final path stays.
    pub fn discard(self) {
        let Self { partial, out, .. } = self;
        // The buffer's bytes have nowhere to go: drop them with the handle.
        let (file, _) = out.into_parts();
        drop(file);
        let _ = std::fs::remove_file(partial);
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.out.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.out.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// Renames a complete, synced partial file into place and syncs the directory.
pub(crate) fn rename_into_place(partial: &Path, path: &Path) -> Result<(), SessionError> {
    std::fs::rename(partial, path)
        .map_err(|e| SessionError::io(path, "cannot rename into place", e))?;
    sync_parent(path);
    Ok(())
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.json");
        std::fs::write(&path, b"old").unwrap();
        write_atomic(&path, b"new\n").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new\n");
        assert!(!partial_path(&path).exists());
    }

    #[test]
    fn a_failed_write_names_the_file_and_keeps_the_old_one() {
        let dir = tempfile::tempdir().unwrap();
        // Nowhere to create the partial.
        let path = dir.path().join("no_such_dir").join("model.json");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert_eq!(err.path(), Some(partial_path(&path).as_path()));
        // A path that names no file.
        let err = write_atomic(&dir.path().join(".."), b"x").unwrap_err();
        assert!(err.to_string().contains("not a file name"), "{err}");
        // The rename fails: a non-empty directory is in the way.
        let path = dir.path().join("taken");
        std::fs::create_dir(&path).unwrap();
        std::fs::write(path.join("inside"), b"kept").unwrap();
        let err = write_atomic(&path, b"x").unwrap_err();
        assert_eq!(err.path(), Some(path.as_path()), "{err}");
        assert!(!partial_path(&path).exists(), "the partial is removed");
        assert_eq!(std::fs::read(path.join("inside")).unwrap(), b"kept");
    }

    #[test]
    fn an_unfinished_file_stays_partial_and_a_discarded_one_goes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("grasp.csv");
        std::fs::write(&path, b"finished before").unwrap();
        let mut file = AtomicFile::create(&path).unwrap();
        file.write_all(b"row 1\n").unwrap();
        file.flush_partial().unwrap();
        drop(file);
        assert_eq!(std::fs::read(partial_path(&path)).unwrap(), b"row 1\n");
        let mut file = AtomicFile::create(&path).unwrap();
        assert_eq!(file.path(), path);
        file.write_all(b"row 2\n").unwrap();
        file.discard();
        assert!(!partial_path(&path).exists());
        assert_eq!(std::fs::read(&path).unwrap(), b"finished before");
    }
}
