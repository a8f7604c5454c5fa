//! How long reading and writing a full grasp recording takes: 20 s at 240 Hz
//! with 5 stations, 24 000 rows (the size the studio reads after every grasp); and
//! reading a 16-receiver, 10-minute recording at 240 Hz, 2 304 000 rows (the
//! target: under a second).
//!
//! ```sh
//! cargo bench -p phalanx-session --bench read
//! ```

#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::Frame;
use phalanx_session::{read_recording, write_recording};
use std::hint::black_box;

fn recording(seconds: u64, stations: u8) -> Vec<Frame> {
    (0..seconds * 240)
        .map(|i| {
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
            frame
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grasp.csv");
    let frames = recording(20, 5);
    write_recording(&path, &frames).unwrap();
    c.bench_function("read_recording grasp.csv 24k rows", |b| {
        b.iter(|| read_recording(black_box(&path), None).unwrap());
    });
    let out = dir.path().join("out.csv");
    c.bench_function("write_recording grasp.csv 24k rows", |b| {
        b.iter(|| write_recording(black_box(&out), &frames).unwrap());
    });
}

fn bench_long(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.csv");
    write_recording(&path, &recording(600, 16)).unwrap();
    let mut group = c.benchmark_group("long recording");
    group.sample_size(10);
    group.bench_function("read_recording 16 receivers 10 min 2.3M rows", |b| {
        b.iter(|| read_recording(black_box(&path), None).unwrap());
    });
    group.finish();
}

criterion_group!(benches, bench, bench_long);
criterion_main!(benches);
