//! The studio's device thread on a Liberty: the simulated unit served on a
//! pseudo-terminal, opened by its path as `--port` would, brought up by the real
//! driver. Every frame must arrive whole (all five stations) and equal to a pose
//! the simulated subject produced, with no frame dropped; a pulled cable must show.

use phalanx_core::sample::{Frame, StationMap};
use phalanx_liberty::driver::Link;
use phalanx_liberty::sim::{self, Fault};
use phalanx_liberty::source::{self, FnSource};
use phalanx_liberty::transport::Transport;
use phalanx_studio::device::{self, DeviceChoice, DeviceCommand, DeviceEvent, DeviceStats};
use phalanx_synth::{self as synth, LiveSubject, Subject};
use phalanx_testkit::{Tolerance, frame_difference};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Wall time of streaming the test collects (240 Hz, real time).
const STREAM: Duration = Duration::from_millis(1500);

/// Position tolerance, mm, per coordinate: the unit sends centimetres as `f32` (about 4e-6 cm at
/// half a metre), far below this.
const POS_TOL_MM: f64 = 1e-3;

/// Orientation tolerance, degrees: Euler angles as `f32`.
const ROT_TOL_DEG: f64 = 1e-3;

/// The same stations with the same poses: the device numbers and times frames by
/// its own clock and carries no flags here, so only the poses are compared.
fn same(a: &Frame, b: &Frame) -> bool {
    let tol = Tolerance::new(f64::INFINITY, POS_TOL_MM, ROT_TOL_DEG.to_radians())
        .ignoring_frame_numbers()
        .ignoring_flags();
    frame_difference(a, b, &tol).is_none()
}

#[test]
fn a_liberty_on_a_pty_streams_whole_frames_with_nothing_dropped_and_a_pulled_cable_shows() {
    // The subject's frames, kept as the simulator pulls them: the truth to compare with.
    let produced: Arc<Mutex<Vec<Frame>>> = Arc::default();
    let mut hand = LiveSubject::new(
        Subject::from_id("A", 3),
        synth::SimConfig {
            seed: 3,
            ..synth::SimConfig::default()
        },
    );
    let log = produced.clone();
    let src = source::shared(FnSource::new(move |_| {
        let f = hand.next_frame();
        log.lock().unwrap().push(f.clone());
        Some(f)
    }));
    let (unit, device_end) = sim::serve_on_pty(sim::SimConfig::new(1..=5), src).unwrap();
    let path = device_end.name();

    let (tx, rx) = mpsc::sync_channel(256);
    let (cmd_tx, cmd_rx) = mpsc::channel();
    let choice = DeviceChoice::Port {
        path: path.clone(),
        link: Link::Usb,
        baud: 115_200,
        settings: phalanx_liberty::settings::Settings::default(),
    };
    let (info, thread) = device::spawn(&choice, tx, cmd_rx).unwrap();
    assert_eq!(thread.thread().name(), Some("device"));
    assert!((info.rate_hz - 240.0).abs() < 1e-9, "{} Hz", info.rate_hz);
    assert_eq!(info.stations, StationMap::standard());
    assert!(info.name.contains(&path), "{}", info.name);
    assert!(info.truth.is_none());

    let mut frames: Vec<Frame> = Vec::new();
    let mut stats: Option<DeviceStats> = None;
    let start = Instant::now();
    while start.elapsed() < STREAM {
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(DeviceEvent::Frame(f, truth)) => {
                assert!(truth.is_none(), "a real tracker has no truth");
                frames.push(f);
            }
            Ok(DeviceEvent::Stats(s)) => stats = Some(s),
            Ok(DeviceEvent::Failed(e)) => panic!("device failed while streaming: {e}"),
            Ok(DeviceEvent::Opened(i)) => panic!("no other device was asked for: {i:?}"),
            Ok(DeviceEvent::Progress(_)) => {}
            Err(e) => panic!("no event for 200 ms: {e}"),
        }
    }
    let stats = stats.expect("statistics arrived");

    // About 240 frames a second after bring-up (the first hundreds of ms).
    assert!(frames.len() > 200, "only {} frames", frames.len());
    for f in &frames {
        let st: Vec<u8> = f.samples.iter().map(|s| s.station).collect();
        assert_eq!(st, vec![1, 2, 3, 4, 5], "frame {}", f.frame);
    }
    for w in frames.windows(2) {
        assert_eq!(w[1].frame, w[0].frame + 1, "frame counter jumped");
        assert!(w[1].t_s > w[0].t_s);
    }
    // Each frame is one the subject produced, in order.
    let produced = produced.lock().unwrap().clone();
    let mut from = 0;
    for f in &frames {
        let at = produced[from..]
            .iter()
            .position(|p| same(p, f))
            .unwrap_or_else(|| panic!("frame {} is not a pose the subject produced", f.frame));
        from += at + 1;
    }

    assert_eq!(stats.dropped, 0);
    assert_eq!(stats.resyncs, 0);
    assert!(stats.frames > 0 && stats.frames <= frames.len() as u64);
    assert!(
        (stats.rate_hz - 240.0).abs() < 24.0,
        "rate {} Hz",
        stats.rate_hz
    );
    assert_eq!(stats.link, "USB, streaming");
    assert_eq!(stats.name, path);

    // The cable is pulled: the status bar says so, and the thread waits for
    // another device.
    unit.inject(Fault::Disconnect);
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut last_stats = None;
    let failure = loop {
        assert!(Instant::now() < deadline, "the disconnect was not reported");
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(DeviceEvent::Failed(e)) => break e,
            Ok(DeviceEvent::Stats(s)) => last_stats = Some(s),
            Ok(DeviceEvent::Frame(..) | DeviceEvent::Progress(_))
            | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Ok(DeviceEvent::Opened(i)) => panic!("no other device was asked for: {i:?}"),
            Err(mpsc::RecvTimeoutError::Disconnected) => panic!("ended without a word"),
        }
    };
    assert!(failure.contains("disconnected"), "{failure}");
    assert!(failure.contains(&path), "{failure}");
    let last = last_stats.expect("final statistics");
    assert_eq!(last.link, "USB, disconnected");
    assert_eq!(last.dropped, 0);

    // The user switches to the simulated Liberty: it comes up, and its frames
    // carry on the session's frame counter and clock instead of restarting.
    let last_frame = frames.last().expect("frames").clone();
    cmd_tx
        .send(DeviceCommand::Switch(DeviceChoice::Simulated {
            subject: "A".into(),
            seed: 1,
            speed: 1.0,
        }))
        .unwrap();
    let opened = loop {
        assert!(
            Instant::now() < deadline + Duration::from_secs(3),
            "no switch"
        );
        if let Ok(DeviceEvent::Opened(i)) = rx.recv_timeout(Duration::from_millis(100)) {
            break i;
        }
    };
    assert_eq!(opened.name, "simulated");
    assert!(opened.truth.is_some());
    let first = loop {
        if let Ok(DeviceEvent::Frame(f, truth)) = rx.recv_timeout(Duration::from_secs(1)) {
            assert!(truth.is_some());
            break f;
        }
    };
    assert!(
        first.frame > last_frame.frame,
        "{} after {}",
        first.frame,
        last_frame.frame
    );
    assert!(
        first.t_s > last_frame.t_s,
        "{} after {}",
        first.t_s,
        last_frame.t_s
    );
    assert!(
        first
            .samples
            .iter()
            .all(|s| s.frame == first.frame && (s.t_s - first.t_s).abs() < 1e-12)
    );
    drop(cmd_tx);
    thread.join().unwrap();
    drop(device_end);
}

#[test]
fn stop_ends_the_device_thread() {
    let mut hand = LiveSubject::new(Subject::from_id("B", 1), synth::SimConfig::default());
    let live = source::shared(FnSource::new(move |_| Some(hand.next_frame())));
    let (_unit, device_end) = sim::serve_on_pty(sim::SimConfig::new(1..=5), live).unwrap();
    let (tx, rx) = mpsc::sync_channel(256);
    let (cmd_tx, cmd_rx) = mpsc::channel();
    let choice = DeviceChoice::Port {
        path: device_end.name(),
        link: Link::Usb,
        baud: 115_200,
        settings: phalanx_liberty::settings::Settings::default(),
    };
    let (_info, thread) = device::spawn(&choice, tx, cmd_rx).unwrap();
    let first = rx.recv_timeout(Duration::from_secs(2)).unwrap();
    assert!(matches!(first, DeviceEvent::Frame(..)));
    device::send(&cmd_tx, DeviceCommand::Stop);
    let start = Instant::now();
    thread.join().unwrap();
    assert!(start.elapsed() < Duration::from_secs(2));
}

#[test]
fn an_rs232_link_too_slow_for_five_stations_is_refused_with_advice() {
    let mut hand = LiveSubject::new(Subject::from_id("C", 1), synth::SimConfig::default());
    let live = source::shared(FnSource::new(move |_| Some(hand.next_frame())));
    let (_unit, device_end) = sim::serve_on_pty(sim::SimConfig::new(1..=5), live).unwrap();
    let (tx, _rx) = mpsc::sync_channel(4);
    let (_cmd_tx, cmd_rx) = mpsc::channel();
    // 38,400 baud, the slowest a Liberty runs at, carries about one station at 240 Hz.
    let choice = DeviceChoice::Port {
        path: device_end.name(),
        link: Link::Rs232 { baud: 38_400 },
        baud: 38_400,
        settings: phalanx_liberty::settings::Settings::default(),
    };
    let err = device::spawn(&choice, tx, cmd_rx).expect_err("an error");
    let text = format!("{err:#}");
    assert!(text.contains("RS-232 at 38400 baud"), "{text}");
    assert!(text.contains("5 stations"), "{text}");
}

#[test]
fn an_rs232_baud_a_liberty_does_not_run_at_is_refused_with_the_three_it_does() {
    let (tx, _rx) = mpsc::sync_channel(4);
    let (_cmd_tx, cmd_rx) = mpsc::channel();
    let choice = DeviceChoice::Port {
        path: "/dev/ttyS0".into(),
        link: Link::Rs232 { baud: 9600 },
        baud: 9600,
        settings: phalanx_liberty::settings::Settings::default(),
    };
    let err = device::spawn(&choice, tx, cmd_rx).expect_err("an error");
    let text = format!("{err:#}");
    assert!(
        text.contains("9600 baud") && text.contains("38400, 57600 or 115200"),
        "{text}"
    );
}

#[test]
fn a_missing_port_is_an_error_naming_it() {
    let (tx, _rx) = mpsc::sync_channel(4);
    let (_cmd_tx, cmd_rx) = mpsc::channel();
    let choice = DeviceChoice::Port {
        path: "/nonexistent/ttyLIB0".into(),
        link: Link::Usb,
        baud: 115_200,
        settings: phalanx_liberty::settings::Settings::default(),
    };
    let err = device::spawn(&choice, tx, cmd_rx).expect_err("an error");
    assert!(
        format!("{err:#}").contains("/nonexistent/ttyLIB0"),
        "{err:#}"
    );
}
