//! The protocol's [`Record`]s applied to a session folder: each recording
//! streamed to its `.partial` name as its frames arrive (flushed frame by
//! frame), renamed into place when the step is accepted.

use super::{Record, RecordingFile};
use crate::error::SessionError;
use crate::{LandmarksWriter, RecordingWriter, SESSION_JSON, partial_path, write_session_meta};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

enum Writer {
    Recording(RecordingWriter),
    Landmarks(LandmarksWriter),
}

/// What applying one record did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Applied {
    /// Frames written (0 or 1).
    pub frames: u64,
    /// The file finished into place, relative to the folder.
    pub finished: Option<String>,
}

/// Writes a session folder from the protocol's records, in the order given.
///
/// Every frame is handed to the operating system before [`FolderWriter::apply`]
/// returns, so a process killed at any moment leaves every frame applied so far
/// in its `.partial` file; [`super::resume::read_saved`] reads it back.
pub struct FolderWriter {
    dir: PathBuf,
    open: BTreeMap<RecordingFile, Writer>,
}

impl FolderWriter {
    /// A writer of the session folder `dir` (created when the first file is).
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_owned(),
            open: BTreeMap::new(),
        }
    }

    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Applies one record. A frame for a file that is not open (its step was
    /// never begun in this folder) is not written.
    pub fn apply(&mut self, record: &Record) -> Result<Applied, SessionError> {
        let mut applied = Applied::default();
        match record {
            Record::Meta(meta) => {
                create_dir(&self.dir)?;
                write_session_meta(&self.dir.join(SESSION_JSON), meta)?;
                applied.finished = Some(SESSION_JSON.into());
            }
            Record::Begin(file) => {
                let path = self.dir.join(file.relative_path());
                if let Some(parent) = path.parent() {
                    create_dir(parent)?;
                }
                if self.open.remove(file).is_some() {
                    // A redo: the recording it replaces is abandoned, and with it
                    // the copy kept of an earlier run's partial.
                    remove_kept(&path);
                } else {
                    keep_partial(&path)?;
                }
                let writer = if *file == RecordingFile::Landmarks {
                    Writer::Landmarks(LandmarksWriter::create(&path)?)
                } else {
                    Writer::Recording(RecordingWriter::create(&path)?)
                };
                self.open.insert(file.clone(), writer);
            }
            Record::Frame { file, label, frame } => {
                if let Some(w) = self.open.get_mut(file) {
                    match w {
                        Writer::Recording(w) => w.write_frame(frame)?,
                        Writer::Landmarks(w) => {
                            w.write_frame(label.as_deref().unwrap_or(""), frame)?;
                        }
                    }
                    applied.frames = 1;
                }
            }
            Record::Finish(file) => {
                if let Some(w) = self.open.remove(file) {
                    match w {
                        Writer::Recording(w) => w.finish()?,
                        Writer::Landmarks(w) => w.finish()?,
                    };
                    remove_kept(&self.dir.join(file.relative_path()));
                    applied.finished = Some(file.relative_path());
                }
            }
            Record::Discard(file) => {
                if self.open.remove(file).is_some() {
                    let path = self.dir.join(file.relative_path());
                    // Gone already is as good as removed.
                    let _ = std::fs::remove_file(partial_path(&path));
                    remove_kept(&path);
                }
            }
        }
        Ok(applied)
    }
}

/// Where the `.partial` an earlier run left of `path` is kept while it is
/// written again (`<name>.partial.kept`): reopening a folder rewrites each
/// recovered partial through a fresh writer, and a crash during that rewrite
/// must not leave a shorter copy as the only one. Reopening reads the kept copy
/// in preference to the partial; it goes when the recording is finished,
/// discarded or recorded again.
pub fn kept_path(path: &Path) -> PathBuf {
    let mut kept = partial_path(path).into_os_string();
    kept.push(KEPT_SUFFIX);
    PathBuf::from(kept)
}

/// The suffix [`kept_path`] adds to a partial file's name.
pub const KEPT_SUFFIX: &str = ".kept";

/// Which of `<name>.partial.kept` and `<name>.partial` holds the unfinished
/// recording of `path`: the partial is a rewrite of the kept copy, as long as
/// it or cut short by a crash, so the kept copy unless the partial is longer.
pub(crate) fn unfinished_copy(path: &Path) -> PathBuf {
    let partial = partial_path(path);
    let kept = kept_path(path);
    let len = |p: &Path| {
        std::fs::metadata(p)
            .ok()
            .filter(std::fs::Metadata::is_file)
            .map(|m| m.len())
    };
    match (len(&kept), len(&partial)) {
        (Some(k), Some(p)) if p > k => partial,
        (Some(_), _) => kept,
        _ => partial,
    }
}

/// Moves an earlier run's `.partial` of `path` aside before a writer replaces
/// it, unless the kept copy already holds the recording (the partial is then
/// a rewrite of it, cut short by a crash).
fn keep_partial(path: &Path) -> Result<(), SessionError> {
    let partial = partial_path(path);
    if partial.is_file() && unfinished_copy(path) == partial {
        let kept = kept_path(path);
        std::fs::rename(&partial, &kept)
            .map_err(|e| SessionError::io(&partial, "cannot keep a copy", e))?;
    }
    Ok(())
}

fn remove_kept(path: &Path) {
    // Best effort: a kept copy left over is ignored once the file is finished.
    let _ = std::fs::remove_file(kept_path(path));
}

fn create_dir(dir: &Path) -> Result<(), SessionError> {
    std::fs::create_dir_all(dir).map_err(|e| SessionError::io(dir, "cannot create directory", e))
}
