//! The Python readers' virtual environment (`.ci/python-env`: ezc3d, OpenSim, pyigtl)
//! that tests check our files and the live stream with.

use std::path::{Path, PathBuf};

/// The venv's Python (`PHALANX_PYTHON`, or `target/python-venv/bin/python` of the
/// workspace), or `None` with a loud message when it is absent outside CI; in CI
/// (`CI=true`) its absence fails the test, so a skipped check never passes as green.
pub fn python() -> Option<PathBuf> {
    let path = std::env::var_os("PHALANX_PYTHON").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/python-venv/bin/python"),
        PathBuf::from,
    );
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "CI: {} is missing: .ci/run must run .ci/python-env before the tests",
        path.display()
    );
    eprintln!(
        "\n\n!!!!!!!! SKIPPED: no Python readers at {} — run .ci/python-env to check with ezc3d, OpenSim and pyigtl !!!!!!!!\n",
        path.display()
    );
    None
}
