//! A unit still busy with the last command (LIBERTY.md, crate README "Bring-up"):
//! the simulated Liberty ignores a command that arrives within a configurable
//! time after it executed the one before (`SimConfig::busy`; the manual gives
//! no time for a command to take effect). The driver must confirm every
//! command whose effect it can see — each setter by its read-back, `Q0` by the
//! frame count of the record after it, `C` by records arriving, `P` by the
//! stream falling quiet — and send it again, with more time before it, a
//! bounded number of times.
#![allow(clippy::unwrap_used)]

mod common;

use common::{collect, pose};
use phalanx_core::sample::Frame;
use phalanx_liberty::bringup::{BringUpError, Progress};
use phalanx_liberty::driver::{Driver, DriverConfig, DriverError};
use phalanx_liberty::sim::{Pacing, SimConfig};
use phalanx_liberty::source::FnSource;
use phalanx_liberty::transport::{Transport, TransportError};
use phalanx_testkit::sim_on_pty;
use std::time::{Duration, Instant};

fn moving(stations: [u8; 3]) -> impl phalanx_liberty::source::FrameSource + 'static {
    FnSource::new(move |i| {
        let mut f = Frame::new(i, 0.0);
        for s in stations {
            f.insert(s, pose(i, s), None);
        }
        Some(f)
    })
}

#[test]
fn a_unit_busy_300_ms_after_each_command_streams_and_stops() {
    let busy = Duration::from_millis(300);
    let config = SimConfig::new([1, 2, 3])
        .with_pacing(Pacing::AsFastAsLinkAllows)
        .with_busy(busy);
    let (sim, device) = sim_on_pty(config, moving([1, 2, 3]));
    let mut steps = Vec::new();
    let t0 = Instant::now();
    let mut driver = Driver::start_with_progress(
        Box::new(device),
        DriverConfig::default(),
        &mut |p: &Progress| steps.push(p.to_string()),
    )
    .unwrap_or_else(|e| panic!("{e}\n{}", steps.join("\n")));
    let took = t0.elapsed();
    let text = steps.join("\n");
    // It learnt to wait: the pause grew until it exceeded the unit's busy time.
    assert!(text.contains("ms between commands from now on"), "{text}");
    assert!(text.contains("clock reset: frame count"), "{text}");
    assert!(took < Duration::from_secs(20), "{took:?}\n{text}");
    let (samples, _) = collect(&driver, 600, Duration::from_secs(10));
    assert_eq!(samples.len(), 600);
    // The clock was reset: the stream counts from Q0 (fast pacing: one count a frame).
    assert!(samples[0].frame < 50, "first frame {}", samples[0].frame);
    // `P` is confirmed too: the stream stops, the link goes quiet.
    let mut link = driver.stop().unwrap();
    let mut buf = [0u8; 4096];
    let mut after = 0;
    let quiet_from = Instant::now();
    while quiet_from.elapsed() < Duration::from_millis(300) {
        after += link.read(&mut buf, Duration::from_millis(20)).unwrap();
    }
    assert_eq!(after, 0, "bytes after stop");
    let report = sim.stop().unwrap();
    drop(link);
    assert!(report.ignored_busy > 0, "{report:?}");
    eprintln!("busy 300 ms: up in {took:?}, {report:?}\n{text}");
}

/// The device end with every `C` lost on the way: a unit that answers questions
/// but never streams.
struct LosesC<T>(T);

impl<T: Transport> Transport for LosesC<T> {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.0.read(buf, timeout)
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        if bytes == b"C\r" {
            return Ok(());
        }
        self.0.write_all(bytes)
    }
    fn clear_input(&mut self) -> Result<(), TransportError> {
        self.0.clear_input()
    }
    fn name(&self) -> String {
        self.0.name()
    }
}

#[test]
fn a_unit_that_never_streams_ends_in_one_line_after_bounded_attempts() {
    let config = SimConfig::new([1, 2, 3]).with_pacing(Pacing::AsFastAsLinkAllows);
    let (_sim, device) = sim_on_pty(config, moving([1, 2, 3]));
    let mut not_started = 0;
    let t0 = Instant::now();
    let err = Driver::start_with_progress(
        Box::new(LosesC(device)),
        DriverConfig::default(),
        &mut |p: &Progress| {
            if matches!(p, Progress::StreamNotStarted { .. }) {
                not_started += 1;
            }
        },
    )
    .map(|_| ())
    .unwrap_err();
    let DriverError::BringUp(BringUpError::NoStream { attempts, .. }) = &err else {
        panic!("{err}");
    };
    assert_eq!(*attempts, 10);
    assert_eq!(not_started, 10);
    let line = err.to_string();
    assert!(!line.contains('\n'), "{line}");
    assert!(
        line.starts_with("streaming: the unit sent no record within 500 ms of C, sent 10 times"),
        "{line}"
    );
    // Ten waits of 500 ms and pauses growing from 20 ms to at most 1 s.
    assert!(t0.elapsed() < Duration::from_secs(15), "{:?}", t0.elapsed());
}
