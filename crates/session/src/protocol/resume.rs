//! Reopening a session folder where it stopped (FORMATS.md, "Writing files: the
//! `.partial` rule": a reopened folder resumes where it stopped).
//!
//! A file under its final name is an accepted step (the protocol finishes a
//! recording into place only when its gate passes); a `.partial` file is a step
//! that was recording, or recorded but not yet accepted, when the session
//! stopped. Reopening reads both with the session readers ([`read_saved`]),
//! then [`Protocol::resume`] replays each recording through the step's own
//! figures and gate, so that every quality figure is recomputed from the data:
//!
//! - a step whose finished file passes its gate is done;
//! - a step whose finished file no longer passes (gates changed) is not done:
//!   its data is loaded as recorded, and the gate's reason is kept;
//! - a step with only a `.partial` file gets its recovered frames back as a
//!   recording waiting to be accepted (its gate decides on Next, Start redoes
//!   it); the protocol answers with the [`Record`]s that rewrite the partial file
//!   cleanly (a line cut by the interruption dropped), so that Next finishes it
//!   into place like any recording (the [`super::FolderWriter`] keeps the
//!   earlier partial as `<name>.partial.kept` until then, and reopening reads a
//!   kept copy first, so a crash during the rewrite loses no row);
//! - a partial without one complete line (killed before its header) is no
//!   recording;
//! - `model.json` counts only when it is no older than every input file;
//! - an unfinished trial (`trials/*.csv.partial`) is complete up to where it
//!   stopped (trials have no gate): it is recovered into place.
//!
//! The first step not done becomes current; any done step can still be redone.

use super::{
    Blocked, Captured, Gates, Protocol, Quality, Record, RecordingFile, Step,
    figures::CycleCounter, rebased,
};
use crate::error::{SessionError, Warning};
use crate::{
    GRASP_CSV, LANDMARKS_CSV, REFERENCE_CSV, SESSION_JSON, STYLUS_PIVOT_CSV, TRIALS_DIR,
    partial_path, read_landmarks, read_partial_landmarks, read_partial_recording, read_recording,
    read_session_meta, recover_recording,
};
use phalanx_core::capture::{LandmarkRecording, SessionMeta};
use phalanx_core::model::{FingerModel, ModelFileError};
use phalanx_core::sample::{Frame, Segment};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// A recording found in a session folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Saved<T> {
    /// What it holds.
    pub data: T,
    /// Read from the `.partial` file (unfinished: not accepted), not the final one.
    pub partial: bool,
}

/// Everything a session folder holds, as the session readers read it.
#[derive(Debug, Clone)]
pub struct SavedSession {
    /// The folder.
    pub dir: PathBuf,
    /// `session.json`.
    pub meta: SessionMeta,
    /// `stylus_pivot.csv` (or its partial).
    pub stylus_pivot: Option<Saved<Vec<Frame>>>,
    /// `reference.csv` (or its partial).
    pub reference: Option<Saved<Vec<Frame>>>,
    /// `landmarks.csv` (or its partial).
    pub landmarks: Option<Saved<Vec<LandmarkRecording>>>,
    /// `grasp.csv` (or its partial).
    pub grasp: Option<Saved<Vec<Frame>>>,
    /// `model.json`, when it is no older than every recording it is built from.
    pub model: Option<FingerModel>,
    /// The trials under `trials/` (file stems, sorted), unfinished ones recovered.
    pub trials: Vec<String>,
    /// What reading decided, in words (a stale model, a recovered trial, ...).
    pub notes: Vec<String>,
    /// The readers' warnings (a cut line dropped, ...).
    pub warnings: Vec<Warning>,
}

/// Where a step's data came from on reopening.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Nothing on disk.
    Missing,
    /// The finished file (or `session.json`, `model.json`).
    Finished,
    /// The `.partial` file, with this many frames recovered.
    Partial {
        /// Frames recovered.
        frames: usize,
    },
}

/// How one step stands after reopening.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResume {
    /// The step.
    pub step: Step,
    /// Where its data came from.
    pub source: Source,
    /// Whether it is done.
    pub done: bool,
    /// Its quality figure, recomputed from the data.
    pub quality: Option<Quality>,
    /// Why its gate does not pass on the data, if it has data and does not.
    pub blocked: Option<Blocked>,
}

/// A reopened session.
#[derive(Debug, Clone)]
pub struct Resumed {
    /// The protocol, at the first step not done.
    pub protocol: Protocol,
    /// What to write before anything else: each recovered partial recording
    /// begun again with its frames, so that its writer is open to finish it.
    pub records: Vec<Record>,
    /// Every step, in order.
    pub steps: Vec<StepResume>,
    /// What reading decided, in words.
    pub notes: Vec<String>,
    /// The readers' warnings.
    pub warnings: Vec<Warning>,
}

impl Resumed {
    /// One paragraph saying what was found and where the session resumes.
    pub fn summary(&self) -> String {
        let mut out = String::new();
        for s in &self.steps {
            let figure = s.quality.map(|q| {
                if q.unit == "mm" {
                    format!(", {} {:.2} mm", q.name, q.value)
                } else {
                    format!(", {} {:.0}", q.name, q.value)
                }
            });
            let figure = figure.unwrap_or_default();
            let line = match (s.source, s.done) {
                (Source::Missing, _) => continue,
                (Source::Finished, true) => format!("{}: done{figure}", s.step),
                (Source::Finished, false) => format!("{}: recorded, not accepted{figure}", s.step),
                (Source::Partial { frames }, _) => {
                    format!("{}: {frames} frames recovered{figure}", s.step)
                }
            };
            let _ = write!(out, "{line}; ");
        }
        let _ = write!(out, "resumes at {}.", self.protocol.current());
        for note in &self.notes {
            let _ = write!(out, " {note}.");
        }
        out
    }

    /// How a step stands after reopening.
    pub fn step(&self, step: Step) -> Option<&StepResume> {
        self.steps.iter().find(|s| s.step == step)
    }
}

/// Reads a session folder and resumes it: `None` when the folder holds no
/// `session.json` (a new session), an error naming it when recordings are
/// there without it.
pub fn reopen(dir: &Path, gates: Gates) -> Result<Option<Resumed>, SessionError> {
    Ok(read_saved(dir)?.map(|saved| Protocol::resume(saved, gates)))
}

pub(crate) fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// Reads what a session folder holds: each recording from its final file, or
/// else from its `.partial` (every complete row; a line the interruption cut is
/// dropped). A `.partial` beside a final file is an abandoned redo and is left
/// alone. Unfinished trials are recovered into place. `None` without
/// `session.json` (a new session), an error when recordings are there without
/// it. Errors name the file, line and field, as the readers do.
pub fn read_saved(dir: &Path) -> Result<Option<SavedSession>, SessionError> {
    let meta_path = dir.join(SESSION_JSON);
    if !meta_path.exists() {
        // Recordings without their session.json are not a new session: one
        // started there would overwrite them step by step.
        let recorded = [STYLUS_PIVOT_CSV, REFERENCE_CSV, LANDMARKS_CSV, GRASP_CSV]
            .into_iter()
            .any(|name| {
                let path = dir.join(name);
                path.exists() || partial_path(&path).exists()
            });
        if recorded {
            return Err(SessionError::MissingFile {
                path: meta_path,
                partial: None,
            });
        }
        return Ok(None);
    }
    let meta = read_session_meta(&meta_path)?;
    let mut notes = Vec::new();
    let mut warnings = Vec::new();
    let stylus_pivot = saved_file(dir, STYLUS_PIVOT_CSV, &mut notes, &mut warnings, |p, w| {
        let (frames, ws) = if w {
            read_partial_recording(p, None)?
        } else {
            read_recording(p, None)?
        };
        Ok((frames, ws))
    })?;
    let reference = saved_file(dir, REFERENCE_CSV, &mut notes, &mut warnings, |p, w| {
        if w {
            read_partial_recording(p, None)
        } else {
            read_recording(p, None)
        }
    })?;
    let landmarks = saved_file(dir, LANDMARKS_CSV, &mut notes, &mut warnings, |p, w| {
        if w {
            read_partial_landmarks(p, None)
        } else {
            read_landmarks(p, None)
        }
    })?;
    let grasp = saved_file(dir, GRASP_CSV, &mut notes, &mut warnings, |p, w| {
        if w {
            read_partial_recording(p, None)
        } else {
            read_recording(p, None)
        }
    })?;
    let model = read_model(dir, &mut notes);
    let trials = read_trials(dir, &mut notes, &mut warnings)?;
    Ok(Some(SavedSession {
        dir: dir.to_owned(),
        meta,
        stylus_pivot,
        reference,
        landmarks,
        grasp,
        model,
        trials,
        notes,
        warnings,
    }))
}

/// Something with frames: an empty recording is no recording.
trait Frames {
    fn is_empty(&self) -> bool;
}

impl Frames for Vec<Frame> {
    fn is_empty(&self) -> bool {
        <[Frame]>::is_empty(self)
    }
}

impl Frames for Vec<LandmarkRecording> {
    fn is_empty(&self) -> bool {
        self.iter().all(|r| r.frames.is_empty())
    }
}

type ReadFile<T> = Result<(T, Vec<Warning>), SessionError>;

fn saved_file<T: Frames>(
    dir: &Path,
    name: &str,
    notes: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
    read: impl Fn(&Path, bool) -> ReadFile<T>,
) -> Result<Option<Saved<T>>, SessionError> {
    let path = dir.join(name);
    let partial = partial_path(&path);
    if path.is_file() {
        if partial.is_file() {
            notes.push(format!(
                "{} is an unfinished redo beside the accepted {name}; the accepted one is kept",
                partial.display()
            ));
        }
        let (data, w) = read(&path, false)?;
        warnings.extend(w);
        return Ok(Some(Saved {
            data,
            partial: false,
        }));
    }
    // A kept copy is the whole of a partial whose rewrite a crash cut short.
    let partial = super::folder::unfinished_copy(&path);
    if holds_no_line(&partial) {
        notes.push(format!(
            "{} holds no complete line (stopped before its header was written): {name} is recorded again",
            partial.display()
        ));
        return Ok(None);
    }
    if partial.is_file() {
        let (data, w) = read(&partial, true)?;
        warnings.extend(w);
        if !Frames::is_empty(&data) {
            return Ok(Some(Saved {
                data,
                partial: true,
            }));
        }
    }
    Ok(None)
}

/// A short file without one complete line: a writer killed between creating
/// it and writing its header leaves one (empty, or the header cut), and it
/// holds no row to recover.
fn holds_no_line(path: &Path) -> bool {
    // Longer than any header: a reader's error says what is wrong with it.
    const SHORT: u64 = 1024;
    let head = std::fs::metadata(path)
        .ok()
        .filter(|m| m.is_file() && m.len() < SHORT)
        .and_then(|_| std::fs::read(path).ok());
    head.is_some_and(|bytes| !bytes.contains(&b'\n'))
}

/// `model.json`, if it reads and is no older than the four recordings it is
/// built from (all finished): a model built before a step was redone is stale.
fn read_model(dir: &Path, notes: &mut Vec<String>) -> Option<FingerModel> {
    let path = dir.join("model.json");
    let built = modified(&path)?;
    for input in [STYLUS_PIVOT_CSV, REFERENCE_CSV, LANDMARKS_CSV, GRASP_CSV] {
        match modified(&dir.join(input)) {
            Some(t) if t <= built => {}
            Some(_) => {
                notes.push(format!(
                    "model.json is older than {input}: build the model again"
                ));
                return None;
            }
            None => {
                notes.push(format!(
                    "model.json is there but {input} is not finished: build the model again"
                ));
                return None;
            }
        }
    }
    let bytes = match std::fs::read(&path) {
        Ok(bytes) => bytes,
        Err(e) => {
            notes.push(format!("{}: cannot read ({e})", path.display()));
            return None;
        }
    };
    // The session's own JSON reader first, so that broken JSON is reported
    // as every session file is: file, line and field.
    if let Err(e) = crate::json::parse(&path, &bytes) {
        notes.push(format!("{e}; build the model again"));
        return None;
    }
    let text = String::from_utf8_lossy(&bytes);
    match FingerModel::from_json(&text) {
        Ok(model) => Some(model),
        // A field missing or mistyped is found on the parsed value: serde_json
        // then knows no line (0), and its message names the field.
        Err(ModelFileError::Json(e)) if e.line() > 0 => {
            notes.push(format!(
                "{}:{}: {e}; build the model again",
                path.display(),
                e.line()
            ));
            None
        }
        Err(e) => {
            let e = e.to_string();
            let e = e.strip_prefix("model.json: ").unwrap_or(&e);
            notes.push(format!("{}: {e}; build the model again", path.display()));
            None
        }
    }
}

/// The trials' stems, sorted; an unfinished trial is complete up to where it
/// stopped (a trial has no gate) and is recovered into place, an empty one removed.
fn read_trials(
    dir: &Path,
    notes: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
) -> Result<Vec<String>, SessionError> {
    let trials_dir = dir.join(TRIALS_DIR);
    if !trials_dir.is_dir() {
        return Ok(Vec::new());
    }
    let (_, partials) = crate::list_dir(&trials_dir, ".csv")?;
    for partial in partials {
        if partial
            .file_name()
            .and_then(std::ffi::OsStr::to_str)
            .is_none()
        {
            // Its name read lossily would be another file's: left as it is.
            notes.push(format!(
                "{}: the name is not UTF-8, so it is not recovered",
                partial.display()
            ));
            continue;
        }
        let name = crate::stem_before(&partial, crate::PARTIAL_SUFFIX);
        let Some(stem) = name.strip_suffix(".csv") else {
            continue;
        };
        let path = trials_dir.join(&name);
        if path.exists() || !partial.is_file() {
            continue;
        }
        let (frames, w) = if holds_no_line(&partial) {
            (Vec::new(), Vec::new())
        } else {
            read_partial_recording(&partial, None)?
        };
        if frames.is_empty() {
            // Best effort: a header alone is no trial.
            let _ = std::fs::remove_file(&partial);
            continue;
        }
        let (frames, w2) = recover_recording(&path)?;
        warnings.extend(w);
        warnings.extend(w2);
        notes.push(format!(
            "trial {stem} recovered: {} frames up to where it stopped",
            frames.len()
        ));
    }
    let (files, _) = crate::list_dir(&trials_dir, ".csv")?;
    Ok(files
        .iter()
        .map(|p| crate::stem_before(p, ".csv"))
        .collect())
}

impl Protocol {
    /// Resumes a session from what its folder holds (see the module
    /// documentation): every recording replayed through its step's figures and
    /// gate, the first step not done current.
    pub fn resume(saved: SavedSession, gates: Gates) -> Resumed {
        let mut p = Protocol::new(saved.meta, gates);
        let mut records = Vec::new();
        let mut sources = [Source::Missing; 7];
        let mut blocked: [Option<Blocked>; 7] = Default::default();
        sources[Step::Setup.index()] = Source::Finished;
        match p.check_roles() {
            Ok(()) => p.done[Step::Setup.index()] = true,
            Err(e) => blocked[Step::Setup.index()] = Some(e),
        }

        let source = |partial: bool, frames: usize| {
            if partial {
                Source::Partial { frames }
            } else {
                Source::Finished
            }
        };
        if let Some(saved) = saved.stylus_pivot {
            let i = Step::StylusPivot.index();
            sources[i] = source(saved.partial, saved.data.len());
            let stylus = p.meta.stations.station(Segment::Stylus);
            for f in &saved.data {
                if let Some(pose) = stylus.and_then(|st| f.pose(st)) {
                    p.pivot.push(pose);
                }
            }
            p.pivot_frames = saved.data;
            match p.check_pivot() {
                Ok(fit) if !saved.partial => {
                    p.set_pivot_fit(fit);
                    p.done[i] = true;
                }
                Ok(_) => {}
                Err(e) => blocked[i] = Some(e),
            }
            if saved.partial {
                replay(&mut records, &RecordingFile::StylusPivot, &p.pivot_frames);
            }
        }
        if let Some(saved) = saved.reference {
            let i = Step::Reference.index();
            sources[i] = source(saved.partial, saved.data.len());
            for f in &saved.data {
                let positions = p.hand_positions(f);
                p.reference_still.push(f.t_s, positions);
            }
            p.reference_frames = saved.data;
            match p.check_reference() {
                Ok(()) => p.done[i] = !saved.partial,
                Err(e) => blocked[i] = Some(e),
            }
            if saved.partial {
                replay(&mut records, &RecordingFile::Reference, &p.reference_frames);
            }
        }
        if let Some(saved) = saved.landmarks {
            let i = Step::Landmarks.index();
            let frames = saved.data.iter().map(|r| r.frames.len()).sum();
            sources[i] = source(saved.partial, frames);
            // Only the protocol's labels: a file may carry others (targets).
            p.landmarks = saved
                .data
                .iter()
                .filter(|r| !r.frames.is_empty())
                .filter_map(|r| Captured::from_recording(r, p.digit()))
                .collect();
            match p.check_landmarks() {
                Ok(()) => p.done[i] = !saved.partial,
                Err(e) => blocked[i] = Some(e),
            }
            if saved.partial {
                // Every row the partial holds is written again, the other
                // labels' too, in file order and rebased from its first frame.
                records.push(Record::Begin(RecordingFile::Landmarks));
                let t0 = saved
                    .data
                    .iter()
                    .filter_map(|r| r.frames.first())
                    .map(|f| f.t_s)
                    .reduce(f64::min);
                for rec in &saved.data {
                    for f in &rec.frames {
                        records.push(rebased(
                            RecordingFile::Landmarks,
                            Some(rec.label.clone()),
                            f,
                            t0.unwrap_or(f.t_s),
                        ));
                    }
                }
            }
        }
        if let Some(saved) = saved.grasp {
            let i = Step::Grasp.index();
            sources[i] = source(saved.partial, saved.data.len());
            p.grasp = CycleCounter::new(p.reference_relative(), p.gates.min_cycle_range_deg);
            let st = &p.meta.stations;
            let (d, t) = (st.station(Segment::Dorsum), st.station(Segment::Distal));
            for f in &saved.data {
                if let (Some(d), Some(t)) = (d.and_then(|s| f.pose(s)), t.and_then(|s| f.pose(s))) {
                    p.grasp.push(d, t);
                }
            }
            p.grasp_frames = saved.data;
            match p.check_grasp() {
                Ok(()) => p.done[i] = !saved.partial,
                Err(e) => blocked[i] = Some(e),
            }
            if saved.partial {
                replay(&mut records, &RecordingFile::Grasp, &p.grasp_frames);
            }
        }
        let inputs_done = [
            Step::Setup,
            Step::StylusPivot,
            Step::Reference,
            Step::Landmarks,
            Step::Grasp,
        ]
        .into_iter()
        .all(|s| p.is_done(s));
        let mut notes = saved.notes;
        if let Some(model) = saved.model {
            if inputs_done {
                sources[Step::Model.index()] = Source::Finished;
                p.model = Some(Ok(model));
                p.done[Step::Model.index()] = true;
            } else {
                notes
                    .push("model.json is not used: a step it is built from is not done".to_owned());
            }
        }
        if !saved.trials.is_empty() {
            sources[Step::Trials.index()] = Source::Finished;
        }
        p.trials = saved.trials;
        p.current = Step::ALL
            .into_iter()
            .find(|&s| !p.is_done(s))
            .unwrap_or(Step::Trials);

        let steps = Step::ALL
            .into_iter()
            .map(|step| {
                let i = step.index();
                let source = sources[i];
                StepResume {
                    step,
                    source,
                    done: p.is_done(step),
                    quality: match (step, source) {
                        (Step::Setup | Step::Model | Step::Trials, _) | (_, Source::Missing) => {
                            None
                        }
                        _ => p.step_quality(step),
                    },
                    blocked: blocked[i].take(),
                }
            })
            .collect();
        Resumed {
            protocol: p,
            records,
            steps,
            notes,
            warnings: saved.warnings,
        }
    }
}

/// The records that write `frames` again as a fresh recording of `file`.
fn replay(records: &mut Vec<Record>, file: &RecordingFile, frames: &[Frame]) {
    records.push(Record::Begin(file.clone()));
    let t0 = frames.first().map_or(0.0, |f| f.t_s);
    records.extend(frames.iter().map(|f| rebased(file.clone(), None, f, t0)));
}
