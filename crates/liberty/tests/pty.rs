//! The real serial driver against the simulated Liberty over a pseudo-terminal pair.
#![allow(clippy::unwrap_used)]

mod common;

use common::{collect, equal_within_f32, frames, pose, replay, report, start};
use phalanx_core::sample::{Frame, group_frames};
use phalanx_liberty::bringup::BringUpError;
use phalanx_liberty::driver::{
    BandwidthError, Driver, DriverConfig, DriverError, DriverEvent, Link,
};
use phalanx_liberty::protocol::{Command, ErrorCode};
use phalanx_liberty::sim::{Fault, Pacing, SimConfig};
use phalanx_liberty::source::{FnSource, FrameSource};
use phalanx_testkit::sim_on_pty;
use std::time::{Duration, Instant};

/// Every station moving along `common::pose`, frame after frame, without end.
fn moving<const N: usize>(stations: [u8; N]) -> impl FrameSource + 'static {
    FnSource::new(move |i| {
        let mut f = Frame::new(i, 0.0);
        for s in stations {
            f.insert(s, pose(i, s), None);
        }
        Some(f)
    })
}

fn fast(stations: &[u8]) -> SimConfig {
    SimConfig::new(stations.iter().copied()).with_pacing(Pacing::AsFastAsLinkAllows)
}

#[test]
fn a_minute_at_240_hz_from_5_stations_as_fast_as_the_link_allows() {
    let stations = [1, 2, 3, 4, 5];
    let n = 240 * 60;
    let (sim, device) = sim_on_pty(fast(&stations), replay(frames(n, &stations, None)));
    let t0 = Instant::now();
    let mut driver = start(device);
    assert!(driver.info().who_am_i().model.contains("LIBERTY"));
    assert_eq!(driver.info().stations(), stations.to_vec());
    let (samples, _) = collect(
        &driver,
        usize::try_from(n).unwrap() * 5,
        Duration::from_secs(40),
    );
    let wall = t0.elapsed();
    driver.stop();
    let stats = driver.stats();
    report("one minute at 240 Hz", &stats, wall);
    assert_eq!(samples.len(), 5 * 14_400);
    assert_eq!(stats.dropped_frames, 0);
    assert_eq!(stats.resyncs, 0);
    let got = group_frames(samples);
    assert_eq!(got.len(), 14_400);
    let first = got[0].frame;
    for (i, f) in got.iter().enumerate() {
        let i = i as u64;
        assert_eq!(f.frame, first + i, "frame counter runs without gaps");
        assert!((f.t_s - i as f64 / 240.0).abs() < 1e-9);
        for s in &f.samples {
            assert!(
                equal_within_f32(&s.pose, &pose(i, s.station)),
                "frame {i} station {}",
                s.station
            );
        }
    }
    drop(sim);
}

#[test]
fn real_time_pacing_delivers_240_hz() {
    let stations = [1, 2, 3, 4, 5];
    let src = moving(stations);
    let (sim, device) = sim_on_pty(SimConfig::new(stations), src);
    let mut driver = start(device);
    let t0 = Instant::now();
    let (samples, _) = collect(&driver, 5 * 240 * 2, Duration::from_secs(5));
    let wall = t0.elapsed().as_secs_f64();
    let stats = driver.stats();
    driver.stop();
    report("real time", &stats, t0.elapsed());
    let frames = group_frames(samples);
    assert_eq!(frames.len(), 480);
    let span = frames.last().unwrap().frame - frames[0].frame;
    assert_eq!(span, 479, "no frame lost at 240 Hz");
    // 480 frames at 240 Hz take 2 s of wall time (bring-up excluded, a little slack).
    // A loaded host may stall the simulator; it then catches up (no frame is lost).
    assert!((1.9..3.5).contains(&wall), "took {wall} s");
    assert!(
        stats.rate_hz > 180.0 && stats.rate_hz < 300.0,
        "rate {}",
        stats.rate_hz
    );
    drop(sim);
}

#[test]
fn a_replayed_session_is_recorded_back_equal_within_f32() {
    let stations = [1, 2, 4, 5];
    let original = frames(1200, &stations, Some(2));
    let (sim, device) = sim_on_pty(fast(&stations), replay(original.clone()));
    let mut driver = start(device);
    let got = driver.frames(
        usize::MAX,
        Duration::from_millis(300),
        Duration::from_secs(20),
    );
    driver.stop();
    assert_eq!(got.len(), original.len());
    for (g, o) in got.iter().zip(&original) {
        assert_eq!(g.frame - got[0].frame, o.frame);
        assert!((g.t_s - o.t_s).abs() < 1e-9);
        assert_eq!(
            g.stations().collect::<Vec<_>>(),
            o.stations().collect::<Vec<_>>()
        );
        for (a, b) in g.samples.iter().zip(&o.samples) {
            assert!(equal_within_f32(&a.pose, &b.pose));
            assert_eq!(a.flag, b.flag, "runtime letters arrive with their sample");
        }
    }
    drop(sim);
}

#[test]
fn cable_pull_is_reported_within_100_ms_with_everything_before_it_delivered() {
    let stations = [1, 2, 3, 4, 5];
    let src = moving(stations);
    let (mut sim, device) = sim_on_pty(SimConfig::new(stations), src);
    let mut driver = start(device);
    let (before, _) = collect(&driver, 5 * 100, Duration::from_secs(5));
    assert_eq!(before.len(), 500);
    sim.inject(Fault::Disconnect);
    let pulled = Instant::now();
    let report = sim.join().unwrap();
    let mut samples = before;

    let reported = loop {
        match driver
            .events()
            .recv_timeout(Duration::from_secs(1))
            .unwrap()
        {
            DriverEvent::Sample(s) => samples.push(s),
            DriverEvent::Disconnected { .. } => break pulled.elapsed(),
            _ => {}
        }
    };
    assert!(
        reported < Duration::from_millis(100),
        "reported after {reported:?}"
    );
    driver.stop();
    let stats = driver.stats();
    // Everything received was delivered: every byte became a record, every record a sample.
    let record_len = DriverConfig::default().settings.output_list().record_len() as u64;
    assert_eq!(stats.bytes, stats.records * record_len);
    assert_eq!(stats.samples, samples.len() as u64);
    let frames = group_frames(samples);
    assert!(frames.iter().all(|f| f.samples.len() == 5));
    // The driver's start-up `P`s (the self-test wait's, and the one that confirms
    // `Q0`) are two frames the simulator sent before streaming; the kernel discards
    // what is still in the pseudo-terminal when its controller closes (as a pulled
    // cable loses the bytes on the wire): at most one frame.
    let sent = report.frames - 2;
    let delivered = frames.len() as u64;
    eprintln!("cable pull: {sent} frames sent, {delivered} delivered, reported after {reported:?}");
    assert!(
        delivered <= sent && sent - delivered <= 1,
        "sent {sent}, delivered {delivered}"
    );
}

#[test]
fn sixteen_stations_at_240_hz_are_refused_over_rs232_and_accepted_over_usb() {
    let all: Vec<u8> = (1..=16).collect();
    let (sim, device) = sim_on_pty(fast(&all), replay(frames(240, &all, None)));
    let config = DriverConfig {
        link: Link::Rs232 { baud: 115_200 },
        ..DriverConfig::default()
    };
    let err = Driver::start(Box::new(device), config).unwrap_err();
    let DriverError::BringUp(BringUpError::Bandwidth(BandwidthError { stations: 16, .. })) = &err
    else {
        panic!("{err}")
    };
    let message = err.to_string();
    eprintln!("{message}");
    assert!(
        // 16 stations × 240 Hz × 44-byte records (items 9, 8, 2, 4, 11).
        message.contains("168960 B/s") && message.contains("11520 B/s"),
        "{message}"
    );
    assert!(
        message.contains("120 Hz") && message.contains("USB"),
        "{message}"
    );
    drop(sim);

    let (sim, device) = sim_on_pty(fast(&all), replay(frames(240, &all, None)));
    let mut driver = start(device);
    let (samples, _) = collect(&driver, 16 * 240, Duration::from_secs(10));
    driver.stop();
    assert_eq!(samples.len(), 16 * 240);
    drop(sim);
}

#[test]
fn faults_show_as_events_and_figures() {
    let stations = [1, 2, 3];
    let (sim, device) = sim_on_pty(fast(&stations), replay(frames(2400, &stations, None)));
    let mut driver = start(device);
    let (first, _) = collect(&driver, 30, Duration::from_secs(5));
    assert_eq!(first.len(), 30);
    // A command refused while streaming arrives as an event, between frames.
    driver.send(&Command::SetRateCode(7));
    let (mut rest, mut events) = collect(&driver, 3 * 200, Duration::from_secs(5));
    sim.inject(Fault::Garbage(100));
    sim.inject(Fault::DropStation {
        station: 2,
        frames: 10,
    });
    sim.inject(Fault::HemisphereFlip {
        station: 3,
        frames: 5,
    });
    let (more, more_events) = collect(&driver, usize::MAX, Duration::from_secs(20));
    rest.extend(more);
    events.extend(more_events);
    driver.stop();
    let stats = driver.stats();
    report("faults", &stats, Duration::ZERO);
    let flips: Vec<_> = events
        .iter()
        .filter(|e| matches!(e, DriverEvent::HemisphereFlip { station: 3, .. }))
        .collect();
    assert_eq!(flips.len(), 2, "into the mirror and back: {events:?}");
    assert!(
        events.iter().any(|e| matches!(
            e,
            DriverEvent::DeviceError {
                command: b'R',
                code: ErrorCode::InvalidParameter,
                ..
            }
        )),
        "{events:?}"
    );
    assert!(stats.skipped_bytes >= 90 && stats.resyncs >= 1);
    let frames = group_frames(first.into_iter().chain(rest));
    let without_2 = frames.iter().filter(|f| f.pose(2).is_none()).count();
    assert_eq!(without_2, 10);
    // Garbage between records costs at most the record before it.
    assert!(frames.len() >= 2399, "{} frames", frames.len());
    drop(sim);
}

#[test]
fn a_unit_left_streaming_binary_by_another_program_is_brought_up() {
    use phalanx_liberty::transport::Transport;
    let stations = [1, 2];
    let src = moving(stations);
    let (sim, mut device) = sim_on_pty(SimConfig::new(stations), src);
    // Another program left the unit streaming binary at 120 Hz in inches.
    device.write_all(b"F1\rR3\rO*,2,4\rC\r").unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let mut driver = start(device);
    let (samples, _) = collect(&driver, 2 * 240, Duration::from_secs(5));
    driver.stop();
    let frames = group_frames(samples);
    assert_eq!(frames.len(), 240);
    assert_eq!(
        frames.last().unwrap().frame - frames[0].frame,
        239,
        "240 Hz again"
    );
    assert!(frames.iter().all(|f| f.samples.len() == 2));
    let stats = driver.stats();
    assert_eq!(
        (stats.resyncs, stats.rejected_records, stats.implausible),
        (0, 0, 0)
    );
    drop(sim);
}

#[test]
fn a_unit_going_silent_is_reported_and_its_return_noticed() {
    let stations = [1, 2];
    let src = moving(stations);
    let (sim, device) = sim_on_pty(SimConfig::new(stations), src);
    let mut driver = start(device);
    let (first, _) = collect(&driver, 2 * 24, Duration::from_secs(5));
    assert_eq!(first.len(), 48);
    sim.inject(Fault::Silent(Duration::from_millis(400)));
    let t0 = Instant::now();
    let mut silent_after = None;
    let mut resumed_after = None;
    let mut after = 0;
    while t0.elapsed() < Duration::from_secs(3) && after < 2 * 24 {
        match driver.events().recv_timeout(Duration::from_millis(50)) {
            Ok(DriverEvent::Silent { since_last_byte }) => {
                assert!(since_last_byte >= Duration::from_millis(100));
                silent_after.get_or_insert(t0.elapsed());
            }
            Ok(DriverEvent::Resumed) => {
                resumed_after.get_or_insert(t0.elapsed());
            }
            Ok(DriverEvent::Sample(_)) if resumed_after.is_some() => after += 1,
            _ => {}
        }
    }
    driver.stop();
    let silent = silent_after.expect("silence reported");
    let resumed = resumed_after.expect("return noticed");
    // Silence shows 100 ms after the last byte; the unit is back after 400 ms.
    assert!(silent < Duration::from_millis(250), "{silent:?}");
    assert!(resumed > Duration::from_millis(350), "{resumed:?}");
    assert_eq!(after, 48);
    drop(sim);
}
