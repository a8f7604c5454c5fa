//! The recorder thread: writes the protocol's [`Record`]s into the session
//! folder as they arrive (each frame handed to the operating system before the
//! next, each file under its `.partial` name until finished), so that a crash
//! loses at most the frames still in the channel.

use phalanx_session::atomic::write_atomic;
use phalanx_session::protocol::hand::{HandFolderWriter, HandRecord};
use phalanx_session::protocol::{FolderWriter, Record};
use std::path::PathBuf;
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};

/// What the recorder is asked to do.
#[derive(Debug)]
pub enum RecorderMsg {
    /// A record of the protocol.
    Record(Record),
    /// Write `model.json` (its text).
    Model(String),
    /// A record of the whole-hand session (its folder, a pass folder).
    Hand(HandRecord),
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

/// Starts the recorder thread (named `recorder`) on a session folder.
pub fn spawn(
    dir: PathBuf,
    messages: Receiver<RecorderMsg>,
    stats: Arc<Mutex<RecorderStats>>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || {
            let mut folder = FolderWriter::new(&dir);
            let mut hand = HandFolderWriter::new(&dir);
            for msg in messages {
                let result = match msg {
                    RecorderMsg::Hand(r) => hand
                        .apply(&r)
                        .map(|a| (a.frames, a.finished))
                        .map_err(anyhow::Error::from),
                    msg => handle(&mut folder, msg),
                };
                if let Ok(mut s) = stats.lock() {
                    match result {
                        Ok((frames, finished)) => {
                            s.frames_written += frames;
                            if let Some(f) = finished {
                                s.files_finished.push(f);
                            }
                        }
                        Err(e) => s.error = Some(format!("{e:#}")),
                    }
                }
            }
        })
}

fn handle(folder: &mut FolderWriter, msg: RecorderMsg) -> anyhow::Result<(u64, Option<String>)> {
    match msg {
        RecorderMsg::Model(text) => {
            let path = folder.dir().join("model.json");
            write_atomic(&path, text.as_bytes())?;
            Ok((0, Some("model.json".into())))
        }
        RecorderMsg::Record(r) => {
            let applied = folder.apply(&r)?;
            Ok((applied.frames, applied.finished))
        }
        RecorderMsg::Hand(_) => Ok((0, None)),
    }
}
