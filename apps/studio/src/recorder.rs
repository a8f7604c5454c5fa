//! The recorder thread: writes the protocol's [`Record`]s into the session
//! folder as they arrive (each row flushed, each file under its `.partial` name
//! until finished), so that a crash loses at most the last moments.

use anyhow::Context;
use phalanx_session::protocol::{Record, RecordingFile};
use phalanx_session::{LandmarksWriter, RecordingWriter, partial_path};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};

/// What the recorder is asked to do.
#[derive(Debug)]
pub enum RecorderMsg {
    /// A record of the protocol.
    Record(Record),
    /// Write `model.json` (its text).
    Model(String),
}

/// The recorder's figures, shared with the UI.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderStats {
    /// Frames written to any file.
    pub frames_written: u64,
    /// Files finished into place.
    pub files_finished: Vec<String>,
    /// The last write error, if any.
    pub error: Option<String>,
}

enum Writer {
    Recording(RecordingWriter),
    Landmarks(LandmarksWriter),
}

/// Starts the recorder thread (named `recorder`) on a session folder.
pub fn spawn(
    dir: PathBuf,
    messages: Receiver<RecorderMsg>,
    stats: Arc<Mutex<RecorderStats>>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || {
            let mut open: BTreeMap<RecordingFile, Writer> = BTreeMap::new();
            for msg in messages {
                let mut frames = 0;
                let mut finished = None;
                let result = handle(&dir, &mut open, msg, &mut frames, &mut finished);
                if let Ok(mut s) = stats.lock() {
                    s.frames_written += frames;
                    if let Some(f) = finished {
                        s.files_finished.push(f);
                    }
                    if let Err(e) = result {
                        s.error = Some(e.to_string());
                    }
                }
            }
        })
}

fn handle(
    dir: &Path,
    open: &mut BTreeMap<RecordingFile, Writer>,
    msg: RecorderMsg,
    frames: &mut u64,
    finished: &mut Option<String>,
) -> anyhow::Result<()> {
    let record = match msg {
        RecorderMsg::Model(text) => {
            let path = dir.join("model.json");
            write_atomic(&path, text.as_bytes())?;
            *finished = Some("model.json".into());
            return Ok(());
        }
        RecorderMsg::Record(r) => r,
    };
    match record {
        Record::Meta(meta) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create", dir.display()))?;
            phalanx_session::write_session_meta(&dir.join(phalanx_session::SESSION_JSON), &meta)?;
            *finished = Some(phalanx_session::SESSION_JSON.into());
        }
        Record::Begin(file) => {
            let path = dir.join(file.relative_path());
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("{}: cannot create", parent.display()))?;
            }
            // A writer already open is dropped: its partial file is replaced.
            open.remove(&file);
            let writer = if file == RecordingFile::Landmarks {
                Writer::Landmarks(LandmarksWriter::create(&path)?)
            } else {
                Writer::Recording(RecordingWriter::create(&path)?)
            };
            open.insert(file, writer);
        }
        Record::Frame { file, label, frame } => {
            if let Some(w) = open.get_mut(&file) {
                match w {
                    Writer::Recording(w) => w.write_frame(&frame)?,
                    Writer::Landmarks(w) => {
                        w.write_frame(label.as_deref().unwrap_or(""), &frame)?;
                    }
                }
                *frames += 1;
            }
        }
        Record::Finish(file) => {
            if let Some(w) = open.remove(&file) {
                match w {
                    Writer::Recording(w) => w.finish()?,
                    Writer::Landmarks(w) => w.finish()?,
                };
                *finished = Some(file.relative_path());
            }
        }
        Record::Discard(file) => {
            if open.remove(&file).is_some() {
                let partial = partial_path(&dir.join(file.relative_path()));
                let _ = std::fs::remove_file(partial);
            }
        }
    }
    Ok(())
}

fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let partial = partial_path(path);
    std::fs::write(&partial, bytes)
        .with_context(|| format!("{}: cannot write", partial.display()))?;
    std::fs::rename(&partial, path)
        .with_context(|| format!("{}: cannot rename into place", path.display()))
}
