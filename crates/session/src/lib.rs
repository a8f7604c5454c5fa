#![doc = include_str!("../README.md")]

pub mod atomic;
mod error;
pub mod hand;
pub mod import;
mod joints;
mod json;
mod landmarks;
mod meta;
pub mod protocol;
mod recording;
mod scan;
mod sink;
pub mod table;

pub use atomic::{PARTIAL_SUFFIX, partial_path};
pub use error::{Problem, SessionError, Warning};
pub use joints::{
    ANGLES_HEADER, AnglesFile, AnglesRowOf, HandAnglesRow, HandAnglesWriter, HandFileWriter,
    HandJoint, HandJointsWriter, JOINTS_HEADER, JointsFile, JointsWriter, read_joints,
    write_joints,
};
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

use phalanx_core::capture::{
    Capture, CaptureRequest, LandmarkRecording, Receivers, Trial, Truth, TruthRecording,
};
use phalanx_core::sample::{Frame, MAX_STATION, StationMap};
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
///
/// The files are read side by side on up to [`MAX_FILE_THREADS`] threads (fewer on a
/// machine with fewer cores); what is returned is what reading them one after the other
/// gives: the warnings in file order, and of several files that cannot be read, the
/// first in the order `stylus_pivot.csv`, `reference.csv`, `landmarks.csv`,
/// `grasp.csv`, then the trials by name.
pub fn read_capture(dir: &Path) -> Result<(Capture, Vec<Warning>), SessionError> {
    read_capture_for(dir, &CaptureRequest::ALL)
}

/// What a model build reads of a session folder ([`phalanx_core::model::BUILD_READS`],
/// read by [`read_capture_for`]): the stylus of `stylus_pivot.csv`, the four finger
/// receivers of `reference.csv` and `grasp.csv`, every receiver of `landmarks.csv`, and
/// no `trials/` (`capture.trials` is empty, and an unfinished `.partial` under
/// `trials/` is not reported).
pub fn read_capture_steps(dir: &Path) -> Result<(Capture, Vec<Warning>), SessionError> {
    read_capture_for(dir, &phalanx_core::model::BUILD_READS)
}

/// The mapped stations of `map` whose samples `asked` leaves out (bit `s`).
fn stations_outside(map: &StationMap, asked: Receivers) -> u32 {
    (1..=MAX_STATION)
        .filter(|&s| map.segment(s).is_some() && !asked.keeps(map.segment(s)))
        .fold(0, |bits, s| bits | 1u32 << s)
}

/// At most this many threads read one session's files.
pub const MAX_FILE_THREADS: usize = 4;

/// What one file of a session gave.
enum Part {
    Frames(Vec<Frame>),
    Landmarks(Vec<LandmarkRecording>),
}

/// [`read_capture`] of what `request` asks for: each recording it names is read from
/// its file (`stylus_pivot.csv`, `reference.csv`, `landmarks.csv`, `grasp.csv`,
/// `trials/*.csv` when it asks for the trials). Of a step recording's receivers that
/// are not asked for, the rows are read and checked as any other, and their errors
/// and warnings are the same; their samples are not kept. (Of `landmarks.csv` every
/// receiver is kept.)
pub fn read_capture_for(
    dir: &Path,
    request: &CaptureRequest,
) -> Result<(Capture, Vec<Warning>), SessionError> {
    let with_trials = request.trials;
    if hand::is_hand_folder(dir) {
        let meta = hand::read_hand_meta(&dir.join(SESSION_JSON))?;
        let digits: Vec<&str> = meta.digits.iter().map(|d| d.name()).collect();
        return Err(SessionError::HandSession {
            path: dir.join(SESSION_JSON),
            digits: digits.join(", "),
            example: dir.join(
                meta.digits
                    .iter()
                    .find(|d| !d.is_thumb())
                    .or(meta.digits.first())
                    .map_or("index", |d| d.name()),
            ),
        });
    }
    let meta = with_partial(read_session_meta(&dir.join(SESSION_JSON)))?;
    let stations = Some(&meta.stations);
    let (_, mut unfinished) = list_dir(dir, ".csv")?;
    let trials_dir = dir.join(TRIALS_DIR);
    let mut trial_files = Vec::new();
    if with_trials && trials_dir.is_dir() {
        let (files, partials) = list_dir(&trials_dir, ".csv")?;
        unfinished.extend(partials);
        trial_files = files;
    }
    // The files in the order their results are taken (and their errors reported).
    let mut files: Vec<PathBuf> = [STYLUS_PIVOT_CSV, REFERENCE_CSV, LANDMARKS_CSV, GRASP_CSV]
        .iter()
        .map(|name| dir.join(name))
        .collect();
    let steps = files.len();
    files.extend(trial_files.iter().cloned());
    // The receivers each step file's reader leaves out, in the order of `files`.
    let dropped: [u32; 4] = [
        request.stylus_pivot,
        request.reference,
        Receivers::All,
        request.grasp,
    ]
    .map(|asked| stations_outside(&meta.stations, asked));
    let read = |i: usize| -> Result<(Part, Vec<Warning>), SessionError> {
        let path = &files[i];
        if i == 2 {
            let (landmarks, w) = with_partial(read_landmarks(path, stations))?;
            return Ok((Part::Landmarks(landmarks), w));
        }
        let options = recording::ReadOptions {
            dropped: dropped.get(i).copied().unwrap_or(0),
            ..recording::ReadOptions::default()
        };
        let result = recording::read_recording_file(path, stations, table::CutLine::Check, options)
            .map(|(frames, warnings, _)| (frames, warnings));
        // A missing step names its `.partial`; a trial listed a moment ago is not one.
        let (frames, w) = if i < steps {
            with_partial(result)?
        } else {
            result?
        };
        Ok((Part::Frames(frames), w))
    };
    let sizes: Vec<u64> = files
        .iter()
        .map(|p| std::fs::metadata(p).map_or(0, |m| m.len()))
        .collect();
    let mut results = side_by_side(&sizes, &read).into_iter();
    let mut warnings = Vec::new();
    let mut next = || {
        let (part, w) = results.next().ok_or(SessionError::MissingFile {
            path: dir.to_owned(),
            partial: None,
        })??;
        warnings.extend(w);
        Ok::<_, SessionError>(part)
    };
    let frames = |part: Part| match part {
        Part::Frames(frames) => frames,
        Part::Landmarks(_) => Vec::new(),
    };
    let stylus_pivot = frames(next()?);
    let reference = frames(next()?);
    let landmarks = match next()? {
        Part::Landmarks(landmarks) => landmarks,
        Part::Frames(_) => Vec::new(),
    };
    let grasp = frames(next()?);
    let mut trials = Vec::with_capacity(trial_files.len());
    for path in &trial_files {
        trials.push(Trial {
            name: stem_before(path, ".csv"),
            frames: frames(next()?),
        });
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

/// The cores this process may use, asked once: the standard library reads the cgroup's
/// quota files on every call, which a reader of many small files would pay each time.
pub(crate) fn cores() -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get))
}

/// `job(i)` for every `i < sizes.len()`, on up to [`MAX_FILE_THREADS`] threads, the
/// largest first (so that the threads finish close together); the results in index
/// order.
fn side_by_side<T: Send>(sizes: &[u64], job: &(dyn Fn(usize) -> T + Sync)) -> Vec<T> {
    let n = sizes.len();
    let threads = cores().min(MAX_FILE_THREADS).min(n);
    if threads < 2 {
        return (0..n).map(job).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| sizes[b].cmp(&sizes[a]).then(a.cmp(&b)));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let Some(&i) = order.get(k) else {
                return done;
            };
            done.push((i, job(i)));
        }
    };
    let mut all: Vec<(usize, T)> = std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..threads).map(|_| scope.spawn(work)).collect();
        let mut all = work();
        for helper in helpers {
            // A reader that panicked is a bug; its panic goes on here.
            match helper.join() {
                Ok(done) => all.extend(done),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        all
    });
    all.sort_by_key(|&(i, _)| i);
    all.into_iter().map(|(_, r)| r).collect()
}

/// The bytes of the files directly inside `dir` (0 for what cannot be listed): how
/// [`side_by_side`] orders whole folders, largest first.
fn dir_size(dir: &Path) -> u64 {
    std::fs::read_dir(dir).map_or(0, |entries| {
        entries
            .filter_map(Result::ok)
            .filter_map(|e| e.metadata().ok())
            .filter(std::fs::Metadata::is_file)
            .map(|m| m.len())
            .sum()
    })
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
