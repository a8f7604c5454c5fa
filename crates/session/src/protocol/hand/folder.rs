//! The hand's [`HandRecord`]s applied to a hand session folder: the hand's
//! `session.json`, each pass folder by its own [`FolderWriter`] (streamed,
//! `.partial` until accepted), the hand's `trials/` by another.

use super::HandRecord;
use crate::SESSION_JSON;
use crate::error::SessionError;
use crate::hand::write_hand_meta;
use crate::protocol::{Applied, FolderWriter};
use phalanx_core::digit::Digit;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Writes a hand session folder from the hand protocol's records, in order.
pub struct HandFolderWriter {
    dir: PathBuf,
    hand: FolderWriter,
    passes: BTreeMap<Digit, FolderWriter>,
}

impl HandFolderWriter {
    /// A writer of the hand folder `dir`.
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_owned(),
            hand: FolderWriter::new(dir),
            passes: BTreeMap::new(),
        }
    }

    /// The hand folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Applies one record; `finished` names the file relative to the hand folder.
    pub fn apply(&mut self, record: &HandRecord) -> Result<Applied, SessionError> {
        match record {
            HandRecord::Meta(meta) => {
                std::fs::create_dir_all(&self.dir)
                    .map_err(|e| SessionError::io(&self.dir, "cannot create directory", e))?;
                write_hand_meta(&self.dir.join(SESSION_JSON), meta)?;
                Ok(Applied {
                    frames: 0,
                    finished: Some(SESSION_JSON.to_owned()),
                })
            }
            HandRecord::Hand(r) => self.hand.apply(r),
            HandRecord::Pass(d, r) => {
                let dir = self.dir.join(d.name());
                let mut applied = self
                    .passes
                    .entry(*d)
                    .or_insert_with(|| FolderWriter::new(&dir))
                    .apply(r)?;
                applied.finished = applied.finished.map(|f| format!("{d}/{f}"));
                Ok(applied)
            }
        }
    }
}
