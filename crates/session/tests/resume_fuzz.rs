//! No damage to a session folder makes reopening it panic or lose rows: a
//! valid simulated session is damaged at random (cut, flipped and duplicated
//! bytes and rows, files deleted, emptied, turned into directories, renamed to
//! and from `.partial`, a session.json whose stations disagree with the
//! recordings), then reopened. Reopening either resumes or refuses with a
//! message naming the file; the records it answers with, applied to the
//! folder and cut off at any point like a crash, never leave fewer complete
//! rows than there were, a second reopening recovers every frame the first
//! did, and accepting the recovered recordings keeps every row.

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_core::sample::{Segment, StationMap};
use phalanx_session::protocol::resume::{Resumed, Source, reopen};
use phalanx_session::protocol::{FolderWriter, Record, kept_path};
use phalanx_session::{read_session_meta, write_session_meta};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod short_session;
use short_session::gates;

/// The files of a short valid session, relative to its folder.
fn valid_folder() -> &'static [(PathBuf, Vec<u8>)] {
    static FILES: OnceLock<Vec<(PathBuf, Vec<u8>)>> = OnceLock::new();
    FILES.get_or_init(|| {
        let dir = short_session::write();
        let mut files = Vec::new();
        collect(dir.path(), dir.path(), &mut files);
        files.sort();
        files
    })
}

fn collect(root: &Path, dir: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            collect(root, &path, out);
        } else {
            let rel = path.strip_prefix(root).unwrap().to_owned();
            out.push((rel, std::fs::read(&path).unwrap()));
        }
    }
}

/// Newline-terminated lines after the header, per recording the most that
/// one of its copies holds (final, `.partial`, `.partial.kept`): a copy of
/// the same rows is no more rows.
fn complete_rows(dir: &Path) -> usize {
    let mut files = Vec::new();
    collect(dir, dir, &mut files);
    let mut most = std::collections::BTreeMap::<String, usize>::new();
    for (p, bytes) in &files {
        let name = p.to_string_lossy();
        if name.contains(".json") {
            continue;
        }
        let base = name.trim_end_matches(".kept").trim_end_matches(".partial");
        let rows = bytecount(bytes).saturating_sub(1);
        let m = most.entry(base.to_owned()).or_default();
        *m = (*m).max(rows);
    }
    most.values().sum()
}

// Files of a few kilobytes: no crate for counting their lines.
#[allow(clippy::naive_bytecount)]
fn bytecount(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
}

#[derive(Debug, Clone)]
enum Damage {
    /// Cut the file at this fraction of its length.
    Cut(usize, f64),
    /// Xor one byte.
    Flip(usize, f64, u8),
    /// Write this line's bytes again after it.
    DuplicateLine(usize, f64),
    /// Insert bytes that are not UTF-8.
    NotUtf8(usize, f64),
    Delete(usize),
    Empty(usize),
    /// The file becomes a directory of the same name.
    Directory(usize),
    /// `x` becomes `x.partial`, `x.partial` becomes `x`.
    TogglePartial(usize),
    /// A copy beside it as `x.partial`.
    CopyToPartial(usize),
    /// A copy as the kept copy of its partial (`x.partial.kept`).
    CopyToKept(usize),
    /// session.json maps the roles to other stations than the recordings carry.
    OtherStations,
    /// A model.json that is not one.
    BadModel,
}

fn damage() -> impl Strategy<Value = Damage> {
    let at = 0.0..1.0f64;
    prop_oneof![
        (any::<usize>(), at.clone()).prop_map(|(f, x)| Damage::Cut(f, x)),
        (any::<usize>(), at.clone(), 1u8..=255).prop_map(|(f, x, b)| Damage::Flip(f, x, b)),
        (any::<usize>(), at.clone()).prop_map(|(f, x)| Damage::DuplicateLine(f, x)),
        (any::<usize>(), at).prop_map(|(f, x)| Damage::NotUtf8(f, x)),
        any::<usize>().prop_map(Damage::Delete),
        any::<usize>().prop_map(Damage::Empty),
        any::<usize>().prop_map(Damage::Directory),
        any::<usize>().prop_map(Damage::TogglePartial),
        any::<usize>().prop_map(Damage::TogglePartial),
        any::<usize>().prop_map(Damage::CopyToPartial),
        any::<usize>().prop_map(Damage::CopyToKept),
        Just(Damage::OtherStations),
        Just(Damage::BadModel),
    ]
}

/// The files now in the folder (regular files only), sorted.
fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    collect(dir, dir, &mut files);
    let mut paths: Vec<PathBuf> = files.into_iter().map(|(p, _)| dir.join(p)).collect();
    paths.sort();
    paths
}

#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_precision_loss
)]
fn byte_at(len: usize, x: f64) -> usize {
    ((len as f64 * x) as usize).min(len.saturating_sub(1))
}

fn apply(dir: &Path, d: &Damage) {
    let files = files_in(dir);
    let pick = |i: usize| files.get(i % files.len().max(1)).cloned();
    match *d {
        Damage::Cut(f, x) => {
            if let Some(p) = pick(f) {
                let mut b = std::fs::read(&p).unwrap();
                b.truncate(byte_at(b.len(), x));
                std::fs::write(&p, b).unwrap();
            }
        }
        Damage::Flip(f, x, v) => {
            if let Some(p) = pick(f) {
                let mut b = std::fs::read(&p).unwrap();
                if !b.is_empty() {
                    let i = byte_at(b.len(), x);
                    b[i] ^= v;
                }
                std::fs::write(&p, b).unwrap();
            }
        }
        Damage::DuplicateLine(f, x) => {
            if let Some(p) = pick(f) {
                let mut b = std::fs::read(&p).unwrap();
                if !b.is_empty() {
                    let at = byte_at(b.len(), x);
                    let start = b[..at]
                        .iter()
                        .rposition(|&c| c == b'\n')
                        .map_or(0, |i| i + 1);
                    let end = b[at..]
                        .iter()
                        .position(|&c| c == b'\n')
                        .map_or(b.len(), |i| at + i + 1);
                    let line = b[start..end].to_vec();
                    b.splice(end..end, line);
                }
                std::fs::write(&p, b).unwrap();
            }
        }
        Damage::NotUtf8(f, x) => {
            if let Some(p) = pick(f) {
                let mut b = std::fs::read(&p).unwrap();
                let i = byte_at(b.len() + 1, x);
                b.splice(i..i, [0xff, 0xc3, 0x28]);
                std::fs::write(&p, b).unwrap();
            }
        }
        Damage::Delete(f) => {
            if let Some(p) = pick(f) {
                std::fs::remove_file(p).unwrap();
            }
        }
        Damage::Empty(f) => {
            if let Some(p) = pick(f) {
                std::fs::write(p, b"").unwrap();
            }
        }
        Damage::Directory(f) => {
            if let Some(p) = pick(f) {
                std::fs::remove_file(&p).unwrap();
                std::fs::create_dir(&p).unwrap();
            }
        }
        Damage::TogglePartial(f) => {
            if let Some(p) = pick(f) {
                let name = p.to_string_lossy().into_owned();
                let to = name
                    .strip_suffix(".partial")
                    .map_or_else(|| format!("{name}.partial"), str::to_owned);
                // A directory of that name may be in the way: the damage is then none.
                let _ = std::fs::rename(&p, to);
            }
        }
        Damage::CopyToPartial(f) => {
            if let Some(p) = pick(f) {
                let name = format!("{}.partial", p.display());
                let _ = std::fs::copy(&p, name);
            }
        }
        Damage::CopyToKept(f) => {
            if let Some(p) = pick(f) {
                let name = p.to_string_lossy().into_owned();
                let name = name.strip_suffix(".partial").unwrap_or(&name);
                let _ = std::fs::copy(&p, kept_path(Path::new(name)));
            }
        }
        Damage::OtherStations => {
            let path = dir.join("session.json");
            if let Ok(mut meta) = read_session_meta(&path) {
                meta.stations = StationMap::new([
                    (Segment::Dorsum, 2),
                    (Segment::Proximal, 1),
                    (Segment::Middle, 14),
                    (Segment::Distal, 15),
                    (Segment::Stylus, 16),
                ])
                .unwrap();
                let _ = write_session_meta(&path, &meta);
            }
        }
        Damage::BadModel => {
            let _ = std::fs::write(dir.join("model.json"), b"{\"version\": 1,");
        }
    }
}

/// Frames recovered per step from `.partial` files.
fn recovered(r: &Resumed) -> Vec<usize> {
    r.steps
        .iter()
        .map(|s| match s.source {
            Source::Partial { frames } => frames,
            _ => 0,
        })
        .collect()
}

fn check_error(dir: &Path, e: &phalanx_session::SessionError) {
    let msg = e.to_string();
    assert!(
        msg.starts_with(&dir.display().to_string()),
        "the message names no file of the folder: {msg}"
    );
    assert!(!msg.contains('\n'), "one line: {msg}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn damaged_folders_resume_or_say_which_file(
        damages in proptest::collection::vec(damage(), 1..5),
        crash_at in any::<usize>(),
    ) {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        for (rel, bytes) in valid_folder() {
            let path = dir.join(rel);
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(path, bytes).unwrap();
        }
        for d in &damages {
            apply(dir, d);
        }
        let rows = complete_rows(dir);
        let first = match reopen(dir, gates()) {
            Ok(Some(r)) => r,
            Ok(None) => return Ok(()),
            Err(e) => {
                check_error(dir, &e);
                prop_assert!(complete_rows(dir) >= rows, "refusing lost rows");
                return Ok(());
            }
        };
        let _ = first.summary();
        prop_assert!(complete_rows(dir) >= rows, "reading lost rows");
        // The records rewriting the recovered partials, cut off like a crash.
        let cut = crash_at % (first.records.len() + 1);
        let mut w = FolderWriter::new(dir);
        for r in &first.records[..cut] {
            if let Err(e) = w.apply(r) {
                check_error(dir, &e);
                break;
            }
        }
        drop(w);
        prop_assert!(complete_rows(dir) >= rows, "rewriting lost rows");
        let second = reopen(dir, gates()).unwrap().unwrap();
        prop_assert_eq!(recovered(&second), recovered(&first));
        // Rewritten in full and every recovered recording accepted as it is.
        let mut w = FolderWriter::new(dir);
        let finish = second.records.iter().filter_map(|r| match r {
            Record::Begin(file) => Some(Record::Finish(file.clone())),
            _ => None,
        });
        let all: Vec<Record> = second.records.iter().cloned().chain(finish).collect();
        for r in &all {
            // A directory where the file goes, say: refused, naming it.
            if let Err(e) = w.apply(r) {
                check_error(dir, &e);
                break;
            }
        }
        prop_assert!(complete_rows(dir) >= rows, "accepting lost rows");
    }
}

#[test]
fn the_undamaged_folder_resumes_done_through_the_grasp() {
    let tmp = tempfile::tempdir().unwrap();
    for (rel, bytes) in valid_folder() {
        let path = tmp.path().join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }
    let r = reopen(tmp.path(), gates()).unwrap().unwrap();
    assert!(r.records.is_empty());
    assert_eq!(
        r.protocol.current(),
        phalanx_session::protocol::Step::Model,
        "{}",
        r.summary()
    );
}
