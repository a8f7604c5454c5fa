//! Whole-process `phalanx model build` against a plain numpy implementation of the same
//! build (`python/numpy_model_build.py`), side by side in one run, on a full-rate
//! simulated session with twelve grasp cycles: about 50,600 rows in the four recordings
//! a model build reads (`stylus_pivot.csv`, `reference.csv`, `landmarks.csv`,
//! `grasp.csv`), 60,000 with the `trials/` that neither side reads.
//!
//! ```sh
//! python/setup-bench-venv.sh            # numpy and pandas into target/bench-venv
//! cargo bench -p phalanx --bench model_build_vs_numpy
//! ```
//!
//! Each side runs as a fresh process (the interpreter's start and imports are part of
//! what a user waits for, as the binary's start is), `RUNS` rounds of the three runs
//! (ours, numpy's, the bare import) in each of their six orders in turn, so that each
//! follows each other equally often: a process that starts right after a Python one
//! finds the caches and free memory that it left, and pays for it (phalanx's runs right
//! after one are reported apart). The medians of the wall time are compared, and so are the CPU times the children used
//! (from `/proc/self/stat`, in clock ticks): on a machine shared with other work the
//! wall time also counts the time a process waits for a core, the CPU time does not.
//! The interpreter's start with its imports alone is timed too, to show its share.
//! `PHALANX_BENCH_PYTHON` overrides the interpreter; `PHALANX_BENCH_SESSION=DIR` only
//! writes the session to `DIR` (to profile the build on it) and runs nothing.
//! `PHALANX_BENCH_HAND=1` runs both on a whole hand instead (HAND.md: five passes of
//! a simulated right hand, the thumb's with its circumduction and opposition): ours
//! builds the hand model (the thumb's two-axis CMC included), numpy's script every
//! pass the same plain way (the thumb's CMC as a finger's MP, which only favours it).

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use phalanx_core::digit::Digit;
use phalanx_synth::hand::{HandSubject, simulate_hand};
use phalanx_synth::{SimConfig, Subject, simulate_session};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const RUNS: usize = 18;

/// The orders of (ours, numpy's, the bare import) the rounds take in turn.
const ORDERS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [0, 2, 1],
    [1, 0, 2],
    [1, 2, 0],
    [2, 0, 1],
    [2, 1, 0],
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU seconds used by this process's waited-for children so far (Linux).
fn children_cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    let Some(after) = stat.rsplit_once(')').map(|(_, a)| a) else {
        return f64::NAN;
    };
    let fields: Vec<&str> = after.split_whitespace().collect();
    // Fields 16 and 17 of proc(5), cutime and cstime: index n - 3 after the name.
    let ticks: f64 = [13, 14]
        .iter()
        .filter_map(|&i| fields.get(i)?.parse::<f64>().ok())
        .sum();
    // USER_HZ is 100 on Linux.
    ticks / 100.0
}

/// Wall and CPU seconds of one run.
fn time(cmd: &mut Command) -> (f64, f64) {
    let cpu0 = children_cpu_s();
    let t0 = Instant::now();
    let out = cmd.output().expect("cannot start the process");
    let dt = t0.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (dt, children_cpu_s() - cpu0)
}

/// Data rows of a CSV file.
fn rows_of(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

/// Data rows of every CSV under `dir`.
fn rows(dir: &Path) -> usize {
    walk(dir)
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .map(|p| rows_of(p))
        .sum()
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn main() {
    // `cargo bench` passes --bench; a test run passes nothing useful: do the same work.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = std::env::var_os("PHALANX_BENCH_PYTHON")
        .map_or_else(|| root.join("target/bench-venv/bin/python"), PathBuf::from);
    if !python.exists() {
        eprintln!(
            "{} not found: run python/setup-bench-venv.sh first (or set PHALANX_BENCH_PYTHON)",
            python.display()
        );
        std::process::exit(1);
    }
    let script = root.join("python/numpy_model_build.py");
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    let config = SimConfig {
        seed: 1,
        grasp_cycles: 12,
        ..SimConfig::default()
    };
    let hand = std::env::var_os("PHALANX_BENCH_HAND").is_some();
    let write = |to: &Path| {
        if hand {
            let sim = simulate_hand(&HandSubject::random("A", 1), &config, &Digit::ALL);
            phalanx_session::hand::write_hand(to, &sim.capture).unwrap();
        } else {
            let sim = simulate_session(&Subject::from_id("A", 1), &config);
            phalanx_session::write_capture(to, &sim.capture).unwrap();
        }
    };
    write(&session);
    // To profile the build outside the bench: the session is copied there, and that is all.
    if let Some(keep) = std::env::var_os("PHALANX_BENCH_SESSION") {
        write(Path::new(&keep));
        println!("session written to {}", Path::new(&keep).display());
        return;
    }
    let n = rows(&session);
    // The rows of the recordings a build reads: every pass's but its trials.
    let read: usize = walk(&session)
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .filter(|p| !p.components().any(|c| c.as_os_str() == "trials"))
        .map(|p| rows_of(p))
        .sum();
    let phalanx = env!("CARGO_BIN_EXE_phalanx");
    let ours_out = dir.path().join("model.json");
    let numpy_out = dir.path().join("numpy.json");
    let (mut ours, mut theirs, mut imports) = (Vec::new(), Vec::new(), Vec::new());
    // Our runs that started right after a Python process.
    let mut ours_after_python = Vec::new();
    let mut last = None;
    for round in 0..RUNS {
        for &k in &ORDERS[round % ORDERS.len()] {
            match k {
                0 => {
                    let run = time(
                        Command::new(phalanx)
                            .args(["model", "build"])
                            .arg(&session)
                            .arg("-o")
                            .arg(&ours_out),
                    );
                    if last.is_some_and(|l| l != 0) {
                        ours_after_python.push(run);
                    }
                    ours.push(run);
                }
                1 => theirs.push(time(
                    Command::new(&python)
                        .arg(&script)
                        .arg(&session)
                        .arg(&numpy_out),
                )),
                _ => imports.push(time(
                    Command::new(&python).args(["-c", "import numpy, pandas"]),
                )),
            }
            last = Some(k);
        }
    }
    // The same build: the bone lengths agree (numpy's has no soft-tissue drift model),
    // digit by digit for a hand.
    let lengths = |p: &Path| -> String {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        match v["digits"].as_object() {
            Some(digits) => digits
                .iter()
                .map(|(d, m)| format!("{d} {}", m["lengths_mm"]))
                .collect::<Vec<_>>()
                .join("; "),
            None => v["lengths_mm"].to_string(),
        }
    };
    let (a, b) = (lengths(&ours_out), lengths(&numpy_out));
    let wall = |v: &[(f64, f64)]| median(v.iter().map(|r| r.0).collect());
    let cpu = |v: &[(f64, f64)]| v.iter().map(|r| r.1).sum::<f64>() / v.len() as f64;
    let (ours_s, numpy_s, import_s) = (wall(&ours), wall(&theirs), wall(&imports));
    let (ours_c, numpy_c, import_c) = (cpu(&ours), cpu(&theirs), cpu(&imports));
    println!(
        "model build on a {n}-row {}, {read} rows in the files it reads ({RUNS} runs each, in rotating order):",
        if hand {
            "hand session (five passes)"
        } else {
            "session"
        }
    );
    println!("                                        wall (median)   CPU (mean)");
    println!(
        "  phalanx model build (whole process)  {:9.1} ms  {:9.1} ms",
        ours_s * 1e3,
        ours_c * 1e3
    );
    println!(
        "  numpy + pandas (whole process)       {:9.1} ms  {:9.1} ms   ({})",
        numpy_s * 1e3,
        numpy_c * 1e3,
        python.display()
    );
    println!(
        "    of which starting python and importing numpy, pandas: {:.1} ms wall, {:.1} ms CPU",
        import_s * 1e3,
        import_c * 1e3
    );
    let (after_s, after_c) = (wall(&ours_after_python), cpu(&ours_after_python));
    println!(
        "  phalanx, its {} runs right after a Python process {:9.1} ms  {:9.1} ms",
        ours_after_python.len(),
        after_s * 1e3,
        after_c * 1e3
    );
    println!(
        "  ratio: phalanx is {:.1}x faster (wall), {:.1}x (CPU); right after Python, {:.1}x (wall), {:.1}x (CPU)",
        numpy_s / ours_s,
        numpy_c / ours_c,
        numpy_s / after_s,
        numpy_c / after_c
    );
    println!("  bone lengths, ours {a}\n             numpy's {b}");
}
