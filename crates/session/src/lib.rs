#![doc = include_str!("../README.md")]

pub mod atomic;
mod error;
pub mod import;
mod joints;
mod json;
mod landmarks;
mod meta;
pub mod protocol;
mod recording;
mod scan;
mod sink;
mod table;

pub use atomic::{PARTIAL_SUFFIX, partial_path};
pub use error::{Problem, SessionError, Warning};
pub use joints::{JOINTS_HEADER, JointsWriter, read_joints, write_joints};
pub use landmarks::{
    LANDMARKS_HEADER, LandmarksWriter, read_landmarks, read_partial_landmarks, recover_landmarks,
    write_landmarks,
};
pub use meta::{
    SESSION_FORMAT, TRUTH_FORMAT, now_rfc3339, read_session_meta, read_truth_json,
    write_session_meta, write_truth_json,
};
pub use recording::{
    RECORDING_HEADER, RECORDING_HEADER_WITH_DISTORTION, RecordingWriter, read_partial_recording,
    read_recording, recover_recording, write_recording,
};

use phalanx_core::capture::{Capture, Trial, Truth, TruthRecording};
use std::path::{Path, PathBuf};

/// `session.json`.
pub const SESSION_JSON: &str = "session.json";
/// `stylus_pivot.csv`.
pub const STYLUS_PIVOT_CSV: &str = "stylus_pivot.csv";
/// `reference.csv`.
pub const REFERENCE_CSV: &str = "reference.csv";
/// `landmarks.csv`.
pub const LANDMARKS_CSV: &str = "landmarks.csv";
/// `grasp.csv`.
pub const GRASP_CSV: &str = "grasp.csv";
/// The folder of further recordings.
pub const TRIALS_DIR: &str = "trials";
/// `truth.json` (simulated sessions only).
pub const TRUTH_JSON: &str = "truth.json";
/// The folder of true joint positions (simulated sessions only).
pub const TRUTH_DIR: &str = "truth";
/// The suffix of a file under `truth/`.
pub const JOINTS_SUFFIX: &str = ".joints.csv";

/// A missing required file is reported with the unfinished `.partial` of it, if any.
fn with_partial<T>(result: Result<T, SessionError>) -> Result<T, SessionError> {
    match result {
        Err(SessionError::MissingFile {
            path,
            partial: None,
        }) => {
            let partial = partial_path(&path);
            let partial = partial.is_file().then_some(partial);
            Err(SessionError::MissingFile { path, partial })
        }
        other => other,
    }
}

/// The entries of a directory ending in `suffix`, sorted by name, and the
/// `.partial` files it holds.
fn list_dir(dir: &Path, suffix: &str) -> Result<(Vec<PathBuf>, Vec<PathBuf>), SessionError> {
    let entries = std::fs::read_dir(dir).map_err(|e| SessionError::io(dir, "cannot list", e))?;
    let mut found = Vec::new();
    let mut partials = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| SessionError::io(dir, "cannot list", e))?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(PARTIAL_SUFFIX) {
            partials.push(path);
        } else if name.ends_with(suffix) && !name.starts_with('.') && path.is_file() {
            found.push(path);
        }
    }
    found.sort();
    partials.sort();
    Ok((found, partials))
}

fn stem_before(path: &Path, suffix: &str) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    name.strip_suffix(suffix).unwrap_or(&name).to_owned()
}

/// Reads a session folder: `session.json` and every recording, filtered by its
/// station map (see [`read_recording`]). `trials/` is optional; its `*.csv`
/// files come sorted by name. A missing required file is an error naming it
/// (and its unfinished `.partial`, if one lies there); `.partial` files are
/// reported as [`Warning::UnfinishedRecording`] and not read.
pub fn read_capture(dir: &Path) -> Result<(Capture, Vec<Warning>), SessionError> {
    let meta = with_partial(read_session_meta(&dir.join(SESSION_JSON)))?;
    let stations = Some(&meta.stations);
    let mut warnings = Vec::new();
    let recording = |name: &str, warnings: &mut Vec<Warning>| {
        let (frames, w) = with_partial(read_recording(&dir.join(name), stations))?;
        warnings.extend(w);
        Ok::<_, SessionError>(frames)
    };
    let stylus_pivot = recording(STYLUS_PIVOT_CSV, &mut warnings)?;
    let reference = recording(REFERENCE_CSV, &mut warnings)?;
    let (landmarks, w) = with_partial(read_landmarks(&dir.join(LANDMARKS_CSV), stations))?;
    warnings.extend(w);
    let grasp = recording(GRASP_CSV, &mut warnings)?;
    let (_, partials) = list_dir(dir, ".csv")?;
    let mut unfinished = partials;
    let mut trials = Vec::new();
    let trials_dir = dir.join(TRIALS_DIR);
    if trials_dir.is_dir() {
        let (files, partials) = list_dir(&trials_dir, ".csv")?;
        unfinished.extend(partials);
        for path in files {
            let (frames, w) = read_recording(&path, stations)?;
            warnings.extend(w);
            trials.push(Trial {
                name: stem_before(&path, ".csv"),
                frames,
            });
        }
    }
    warnings.extend(
        unfinished
            .into_iter()
            .map(|path| Warning::UnfinishedRecording { path }),
    );
    let capture = Capture {
        meta,
        stylus_pivot,
        reference,
        landmarks,
        grasp,
        trials,
    };
    Ok((capture, warnings))
}

/// A name usable as a file stem inside the session folder.
fn check_name(name: &str) -> Result<(), SessionError> {
    let bad = name.is_empty()
        || name.starts_with('.')
        || name.contains(['/', '\\', '\0'])
        || name.ends_with(PARTIAL_SUFFIX);
    if bad {
        return Err(SessionError::BadTrialName {
            name: name.to_owned(),
        });
    }
    Ok(())
}

fn create_dir(dir: &Path) -> Result<(), SessionError> {
    std::fs::create_dir_all(dir).map_err(|e| SessionError::io(dir, "cannot create directory", e))
}

/// Writes a session folder (creating it): `session.json`, every recording, and
/// `trials/` when there are trials. Each file appears under its name only once complete.
pub fn write_capture(dir: &Path, capture: &Capture) -> Result<(), SessionError> {
    for trial in &capture.trials {
        check_name(&trial.name)?;
    }
    create_dir(dir)?;
    write_session_meta(&dir.join(SESSION_JSON), &capture.meta)?;
    write_recording(&dir.join(STYLUS_PIVOT_CSV), &capture.stylus_pivot)?;
    write_recording(&dir.join(REFERENCE_CSV), &capture.reference)?;
    write_landmarks(&dir.join(LANDMARKS_CSV), &capture.landmarks)?;
    write_recording(&dir.join(GRASP_CSV), &capture.grasp)?;
    if !capture.trials.is_empty() {
        let trials_dir = dir.join(TRIALS_DIR);
        create_dir(&trials_dir)?;
        for trial in &capture.trials {
            write_recording(
                &trials_dir.join(format!("{}.csv", trial.name)),
                &trial.frames,
            )?;
        }
    }
    Ok(())
}

/// Writes the ground truth of a simulated session: `truth.json` and one
/// `truth/<name>.joints.csv` per recording.
pub fn write_truth(
    dir: &Path,
    truth: &Truth,
    joints: &[TruthRecording],
) -> Result<(), SessionError> {
    for recording in joints {
        check_name(&recording.name)?;
    }
    create_dir(dir)?;
    write_truth_json(&dir.join(TRUTH_JSON), truth)?;
    let truth_dir = dir.join(TRUTH_DIR);
    create_dir(&truth_dir)?;
    for recording in joints {
        let path = truth_dir.join(format!("{}{JOINTS_SUFFIX}", recording.name));
        write_joints(&path, &recording.joints)?;
    }
    Ok(())
}

/// Reads the ground truth of a simulated session: `None` when `truth.json` is
/// absent; otherwise it and every `truth/*.joints.csv`, sorted by name.
pub fn read_truth(dir: &Path) -> Result<Option<(Truth, Vec<TruthRecording>)>, SessionError> {
    let json = dir.join(TRUTH_JSON);
    if !json.exists() {
        return Ok(None);
    }
    let truth = read_truth_json(&json)?;
    let mut recordings = Vec::new();
    let truth_dir = dir.join(TRUTH_DIR);
    if truth_dir.is_dir() {
        let (files, _) = list_dir(&truth_dir, JOINTS_SUFFIX)?;
        for path in files {
            recordings.push(TruthRecording {
                name: stem_before(&path, JOINTS_SUFFIX),
                joints: read_joints(&path)?,
            });
        }
    }
    Ok(Some((truth, recordings)))
}
