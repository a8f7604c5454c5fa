//! Shared helpers of the integration tests: hand-made receiver motion and a driver
//! run against a simulated Liberty over a pseudo-terminal (started with
//! `phalanx_testkit::sim_on_pty`).
#![allow(dead_code, clippy::unwrap_used, clippy::missing_panics_doc)]

use phalanx_core::pose::{Pose, angle_between};
use phalanx_core::sample::{Frame, Sample, Station};
use phalanx_liberty::driver::{Driver, DriverConfig, DriverEvent, Stats};
use phalanx_liberty::source::ReplaySource;
use phalanx_liberty::transport::SerialTransport;
use std::time::{Duration, Instant};

/// The true pose of a station at a frame index (the fuzzer's motion).
pub use phalanx_liberty::fuzz::pose;

/// `n` frames of `stations`, frame numbers 0.., with station `dropout` missing from every 50th.
pub fn frames(n: u64, stations: &[Station], dropout: Option<Station>) -> Vec<Frame> {
    (0..n)
        .map(|i| {
            let mut f = Frame::new(i, i as f64 / 240.0);
            for &s in stations {
                if dropout == Some(s) && i % 50 == 7 {
                    continue;
                }
                // Out of the compensation map now and then: suspect, not lost.
                let flag = (s == 4 && i % 100 == 11).then_some('u');
                f.insert(s, pose(i, s), flag);
            }
            f
        })
        .collect()
}

/// Whether a received pose equals a true one within f32 precision (the link
/// carries f32 centimetres and f32 degrees).
pub fn equal_within_f32(got: &Pose, want: &Pose) -> bool {
    let dp = (got.translation - want.translation).norm();
    let tol = want.translation.norm() * 4.0 * f64::from(f32::EPSILON);
    dp <= tol && angle_between(&got.rotation, &want.rotation) <= 1e-6
}

/// Runs a driver until `samples` arrived, the stream fell silent, or `limit` passed.
pub fn collect(
    driver: &Driver,
    samples: usize,
    limit: Duration,
) -> (Vec<Sample>, Vec<DriverEvent>) {
    let t0 = Instant::now();
    let mut got = Vec::new();
    let mut other = Vec::new();
    while got.len() < samples && t0.elapsed() < limit {
        match driver.events().recv_timeout(Duration::from_millis(200)) {
            Ok(DriverEvent::Sample(s)) => got.push(s),
            Ok(DriverEvent::Silent { .. }) if !got.is_empty() => {
                other.push(DriverEvent::Silent {
                    since_last_byte: Duration::ZERO,
                });
                break;
            }
            Ok(e) => other.push(e),
            Err(_) => {}
        }
    }
    (got, other)
}

/// Starts a driver on the device end with the default configuration.
pub fn start(device: SerialTransport) -> Driver {
    Driver::start(Box::new(device), DriverConfig::default()).unwrap()
}

/// Prints the figures of a run (visible with `--nocapture`).
pub fn report(name: &str, stats: &Stats, wall: Duration) {
    eprintln!(
        "{name}: {} frames, {} samples, {} dropped, {} resyncs, {} skipped bytes, {} rejected, {} implausible in {:.2} s",
        stats.frames,
        stats.samples,
        stats.dropped_frames,
        stats.resyncs,
        stats.skipped_bytes,
        stats.rejected_records,
        stats.implausible,
        wall.as_secs_f64()
    );
}

/// A replay of `frames`.
pub fn replay(frames: Vec<Frame>) -> ReplaySource {
    ReplaySource::new(frames)
}
