//! The damage a session folder most likely meets, and exactly what reopening
//! it says: a recording cut mid-row by a kill, a partial killed before its
//! header, an empty session.json, a model.json that does not parse, a rewrite
//! of a recovered partial cut short by a second crash.

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_session::protocol::resume::{Source, reopen};
use phalanx_session::protocol::{FolderWriter, Step, kept_path};
use phalanx_session::{GRASP_CSV, partial_path};
use std::path::Path;

mod short_session;
use short_session::gates;

// Files of a few kilobytes: no crate for counting their lines.
#[allow(clippy::naive_bytecount)]
fn lines(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
}

fn shown(dir: &Path, name: &str) -> String {
    dir.join(name).display().to_string()
}

/// `grasp.csv` turned back into the partial a kill leaves: not accepted, its
/// last row cut `cut` bytes short of its newline.
fn kill_mid_row(dir: &Path, cut: usize) -> (usize, usize) {
    let path = dir.join(GRASP_CSV);
    let mut bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    bytes.truncate(bytes.len() - cut);
    let lines = lines(&bytes);
    std::fs::write(partial_path(&path), &bytes).unwrap();
    (lines, bytes.len())
}

#[test]
fn a_recording_cut_mid_row_by_a_kill_resumes_without_its_cut_line() {
    let dir = short_session::write();
    let (lines, _) = kill_mid_row(dir.path(), 10);
    let r = reopen(dir.path(), gates()).unwrap().unwrap();
    let warnings: Vec<String> = r.warnings.iter().map(ToString::to_string).collect();
    assert_eq!(
        warnings,
        [format!(
            "{}:{}: the last line was cut short by the interruption and is dropped",
            shown(dir.path(), "grasp.csv.partial"),
            lines + 1
        )]
    );
    let grasp = r.step(Step::Grasp).unwrap();
    assert!(matches!(grasp.source, Source::Partial { frames } if frames > 0));
    assert!(!grasp.done);
    assert_eq!(r.protocol.current(), Step::Grasp);
}

#[test]
fn an_accepted_recording_cut_mid_row_is_refused_naming_its_line() {
    let dir = short_session::write();
    let path = dir.path().join(GRASP_CSV);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() - 10);
    let lines = lines(&bytes);
    std::fs::write(&path, &bytes).unwrap();
    let err = reopen(dir.path(), gates()).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}:{}: field flags: the last line is cut short (no newline at the end of the file; 9 of 10 fields)",
            shown(dir.path(), "grasp.csv"),
            lines + 1
        )
    );
}

#[test]
fn a_partial_killed_before_its_header_is_no_recording() {
    for left in [&b""[..], b"frame,t_s,sta"] {
        killed_before_header(left);
    }
}

fn killed_before_header(left: &[u8]) {
    let dir = short_session::write();
    let path = dir.path().join(GRASP_CSV);
    std::fs::remove_file(&path).unwrap();
    std::fs::write(partial_path(&path), left).unwrap();
    let r = reopen(dir.path(), gates()).unwrap().unwrap();
    assert_eq!(r.step(Step::Grasp).unwrap().source, Source::Missing);
    assert_eq!(r.protocol.current(), Step::Grasp);
    assert_eq!(
        r.notes,
        [format!(
            "{} holds no complete line (stopped before its header was written): grasp.csv is recorded again",
            shown(dir.path(), "grasp.csv.partial")
        )]
    );
}

#[test]
fn a_model_json_of_another_shape_is_built_again() {
    let dir = short_session::write();
    std::fs::write(
        dir.path().join("model.json"),
        b"{\n  \"format\": \"phalanx-model/1\"\n}\n",
    )
    .unwrap();
    let r = reopen(dir.path(), gates()).unwrap().unwrap();
    assert_eq!(
        r.notes,
        [format!(
            "{}: missing field `subject`; build the model again",
            shown(dir.path(), "model.json")
        )]
    );
    assert_eq!(r.protocol.current(), Step::Model);
}

#[test]
fn an_empty_session_json_is_refused() {
    let dir = short_session::write();
    std::fs::write(dir.path().join("session.json"), b"").unwrap();
    let err = reopen(dir.path(), gates()).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}:1: field (top level): expected a value, found the end of the file",
            shown(dir.path(), "session.json")
        )
    );
}

#[test]
fn a_model_json_that_does_not_parse_is_built_again() {
    let dir = short_session::write();
    std::fs::write(dir.path().join("model.json"), b"{\"version\": 1,").unwrap();
    let r = reopen(dir.path(), gates()).unwrap().unwrap();
    assert_eq!(
        r.notes,
        [format!(
            "{}:1: field (top level): expected a key, found the end of the file; build the model again",
            shown(dir.path(), "model.json")
        )]
    );
    assert_eq!(r.protocol.current(), Step::Model);
}

/// A second crash while the recovered partial is being written again leaves
/// the earlier run's copy whole: the next reopening recovers every frame.
#[test]
fn a_crash_during_the_rewrite_keeps_every_row() {
    let dir = short_session::write();
    kill_mid_row(dir.path(), 10);
    let first = reopen(dir.path(), gates()).unwrap().unwrap();
    let frames = first.step(Step::Grasp).unwrap().source;
    let mut w = FolderWriter::new(dir.path());
    for r in &first.records[..first.records.len() / 2] {
        w.apply(r).unwrap();
    }
    drop(w);
    let kept = kept_path(&dir.path().join(GRASP_CSV));
    assert!(kept.is_file());
    let second = reopen(dir.path(), gates()).unwrap().unwrap();
    assert_eq!(second.step(Step::Grasp).unwrap().source, frames);

    // Rewritten in full, then accepted: the kept copy goes.
    let mut w = FolderWriter::new(dir.path());
    for r in &second.records {
        w.apply(r).unwrap();
    }
    w.apply(&phalanx_session::protocol::Record::Finish(
        phalanx_session::protocol::RecordingFile::Grasp,
    ))
    .unwrap();
    assert!(!kept.exists());
    let third = reopen(dir.path(), gates()).unwrap().unwrap();
    assert_eq!(third.step(Step::Grasp).unwrap().source, Source::Finished);
}

#[test]
fn recordings_without_their_session_json_are_refused_not_overwritten() {
    let dir = short_session::write();
    std::fs::remove_file(dir.path().join("session.json")).unwrap();
    let err = reopen(dir.path(), gates()).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}: required file is missing",
            shown(dir.path(), "session.json")
        )
    );
}

#[test]
fn a_session_json_that_is_a_directory_is_refused() {
    let dir = short_session::write();
    std::fs::remove_file(dir.path().join("session.json")).unwrap();
    std::fs::create_dir(dir.path().join("session.json")).unwrap();
    let err = reopen(dir.path(), gates()).unwrap_err().to_string();
    // The operating system's words follow.
    let expected = format!("{}: cannot read: ", shown(dir.path(), "session.json"));
    assert!(err.starts_with(&expected), "{err}");
}

/// A trial's partial whose name is not UTF-8 (a file system that allows
/// it) is left as it is, with a note, not recovered under another name.
#[cfg(unix)]
#[test]
fn an_unfinished_trial_named_in_other_bytes_is_left_alone() {
    use std::os::unix::ffi::OsStrExt;
    let dir = short_session::write();
    let trials = dir.path().join("trials");
    let name = std::ffi::OsStr::from_bytes(b"t\xff.csv.partial");
    std::fs::copy(trials.join("two_receiver.csv"), trials.join(name)).unwrap();
    let r = reopen(dir.path(), gates()).unwrap().unwrap();
    assert_eq!(
        r.notes,
        [format!(
            "{}: the name is not UTF-8, so it is not recovered",
            trials.join(name).display()
        )]
    );
    assert!(trials.join(name).is_file());
}

/// An unfinished landmarks.csv holding a label the protocol does not
/// capture (a target's notch): its rows are written again with the others.
#[test]
fn an_unfinished_landmarks_file_is_rewritten_with_every_label() {
    let dir = short_session::write();
    let path = dir.path().join("landmarks.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mp_rows = text.lines().filter(|l| l.starts_with("mp,")).count();
    assert!(mp_rows > 0);
    let text: String = text
        .lines()
        .map(|l| match l.strip_prefix("mp,") {
            Some(rest) => format!("target_20,{rest}\n"),
            None => format!("{l}\n"),
        })
        .collect();
    std::fs::remove_file(&path).unwrap();
    std::fs::write(partial_path(&path), text).unwrap();
    let r = reopen(dir.path(), gates()).unwrap().unwrap();
    let rows: usize = r
        .records
        .iter()
        .filter_map(|rec| match rec {
            phalanx_session::protocol::Record::Frame {
                label: Some(l),
                frame,
                ..
            } if l == "target_20" => Some(frame.samples.len()),
            _ => None,
        })
        .sum();
    assert_eq!(rows, mp_rows);
    assert!(!r.step(Step::Landmarks).unwrap().done);
}
