//! Folder fixtures: the repository's `data/` sessions, copies of them to damage,
//! and simulated session folders written with the session writers.

use phalanx_session::write_capture;
use phalanx_synth::{SimConfig, SimulatedSession, Subject, simulate_session};
use std::path::{Path, PathBuf};
use tempfile::TempDir;

/// The repository's `data/` folder.
pub fn data_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

/// A folder of the repository's `data/` (`"A"`-`"E"`, `"real"`).
pub fn data(name: &str) -> PathBuf {
    data_root().join(name)
}

/// Copies the folder `from` into `to` (created), with every file and subfolder.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("the copy's folder");
    for e in std::fs::read_dir(from).expect("the folder to copy") {
        let e = e.expect("a folder entry");
        let target = to.join(e.file_name());
        if e.file_type().expect("an entry's type").is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).expect("a copied file");
        }
    }
}

/// The session of `subject` under `config`, written by the session writers into
/// a new temporary folder (removed when the returned folder is dropped), with
/// the simulated session itself (its capture and truth) to compare with.
pub fn simulated_folder(subject: &Subject, config: &SimConfig) -> (TempDir, SimulatedSession) {
    simulated_folder_edited(subject, config, |_| {})
}

/// [`simulated_folder`] with the session changed by `edit` before it is written
/// (trials cleared, a recording cut).
pub fn simulated_folder_edited(
    subject: &Subject,
    config: &SimConfig,
    edit: impl FnOnce(&mut SimulatedSession),
) -> (TempDir, SimulatedSession) {
    let mut sim = simulate_session(subject, config);
    edit(&mut sim);
    let dir = tempfile::tempdir().expect("a temporary folder");
    write_capture(dir.path(), &sim.capture).expect("the session writes");
    (dir, sim)
}
