//! What the command-line tests share: the binary, the repository's data, and the
//! Python readers' virtual environment.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `phalanx` binary under test.
pub fn phalanx() -> Command {
    Command::new(env!("CARGO_BIN_EXE_phalanx"))
}

/// Runs `phalanx ARGS`, asserting success; returns its output.
pub fn run_ok(args: &[&str]) -> Output {
    let out = phalanx().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "phalanx {}: {}\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

pub use phalanx_testkit::data;

/// A path as the string a command line takes.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

pub use phalanx_testkit::python;

/// A script of `tests/python/`.
pub fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(name)
}

/// Every file under `dir` with its bytes, by path relative to `dir`, sorted: two
/// folders compared byte for byte.
pub fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}
