//! Reading a 16-receiver, 10-minute recording at 240 Hz (2 304 000 rows, ~200 MB):
//! the issue's target is under a second. Reports the median wall time and the mean
//! CPU time (this process's user + system, `/proc/self/stat`) of `RUNS` reads, and the
//! load average around them: on a shared machine the wall time also counts the time
//! the reader waits for a core. The peak resident memory is printed beside what the
//! frames read hold: the reader streams, so the difference is a few pieces, not the file.
//!
//! ```sh
//! cargo bench -p phalanx-session --bench read_long
//! PHALANX_BENCH_FILE=long.csv cargo bench -p phalanx-session --bench read_long
//! ```

#![allow(missing_docs, clippy::unwrap_used)]

use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::Frame;
use phalanx_session::{RecordingWriter, read_recording};
use std::path::PathBuf;
use std::time::Instant;

const RUNS: usize = 7;

/// The recording, written frame by frame (it is never all in memory).
fn write_long(path: &std::path::Path, seconds: u64, stations: u8) {
    let mut writer = RecordingWriter::create(path).unwrap();
    for i in 0..seconds * 240 {
        let t_s = i as f64 / 240.0;
        let mut frame = Frame::new(i, t_s);
        for station in 1..=stations {
            let a = t_s * 3.0 + f64::from(station);
            let pose = Pose::from_liberty(
                Vector3::new(250.0 + 30.0 * a.sin(), -12.0 + a.cos(), 40.0 + 0.5 * a),
                Euler::from_deg(170.0 * a.sin(), 60.0 * a.cos(), -120.0 + 10.0 * a),
            );
            frame.insert(station, pose, None);
        }
        writer.write_frame(&frame).unwrap();
    }
    writer.finish().unwrap();
}

/// CPU seconds (user + system) this process has used, all threads (Linux).
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    let Some((_, after)) = stat.rsplit_once(')') else {
        return f64::NAN;
    };
    let fields: Vec<&str> = after.split_whitespace().collect();
    // utime and stime, fields 14 and 15 of proc(5): index n - 3 after the name. USER_HZ 100.
    [11, 12]
        .iter()
        .filter_map(|&i| fields.get(i)?.parse::<f64>().ok())
        .sum::<f64>()
        / 100.0
}

/// This process's peak resident memory, MB (`VmHWM`, Linux).
fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?.to_owned();
            line.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map_or(f64::NAN, |kb| kb / 1e3)
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    // A file named by PHALANX_BENCH_FILE is read, and written first if it is not there.
    let path = std::env::var_os("PHALANX_BENCH_FILE")
        .map_or_else(|| dir.path().join("long.csv"), PathBuf::from);
    if !path.exists() {
        write_long(&path, 600, 16);
    }
    let bytes = std::fs::metadata(&path).unwrap().len();
    // Once to warm the page cache.
    let (frames, _) = read_recording(&path, None).unwrap();
    let rows: usize = frames.iter().map(|f| f.samples.len()).sum();
    // What the result itself holds: the rest of the peak is the reader's.
    let result_mb = (rows * std::mem::size_of::<phalanx_core::sample::Sample>()
        + frames.capacity() * std::mem::size_of::<Frame>()) as f64
        / 1e6;
    drop(frames);
    let load_before = load();
    let mut wall = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..RUNS {
        let c0 = cpu_s();
        let t0 = Instant::now();
        let read = read_recording(std::hint::black_box(&path), None).unwrap();
        wall.push(t0.elapsed().as_secs_f64());
        cpu.push(cpu_s() - c0);
        drop(read);
    }
    wall.sort_by(f64::total_cmp);
    println!(
        "read_recording {} ({rows} rows, {:.0} MB), {RUNS} runs on {} cores:",
        path.display(),
        bytes as f64 / 1e6,
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    );
    println!(
        "  wall median {:.0} ms (min {:.0}, max {:.0}); CPU mean {:.0} ms",
        wall[RUNS / 2] * 1e3,
        wall[0] * 1e3,
        wall[RUNS - 1] * 1e3,
        cpu.iter().sum::<f64>() / RUNS as f64 * 1e3
    );
    println!(
        "  peak resident memory {:.0} MB, of which the frames read {result_mb:.0} MB (the file is {:.0} MB)",
        peak_rss_mb(),
        bytes as f64 / 1e6
    );
    println!("  load average before {load_before}, after {}", load());
}
