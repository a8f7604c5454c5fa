//! The studio under a full tracker: a simulated Liberty streaming 16 stations at
//! 240 Hz in real time over a pseudo-terminal, brought up by the real driver,
//! through the studio's device, session and recorder threads into a recording,
//! while the window is drawn at 60 frames per second.
//!
//! `cargo bench -p phalanx-studio --bench stream -- --seconds 600`
//! (default 60 s). It prints what every stage counted and the UI's frame
//! times, and exits with an error if a frame was lost between the driver and
//! the file on disk, or if the drawing fell below 60 frames per second.
//!
//! The studio's OpenIGTLink stream is on, with two clients on loopback reading
//! every message (`--no-igtl` runs without it, `--igtl-clients N` with N); it
//! prints what each client received and the device-frame-to-socket latency.
//!
//! The UI is stepped through `egui_kittest` (layout and tessellation, what the
//! UI thread does each frame; the GPU's rasterisation is not timed).

use egui_kittest::Harness;
use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::Station;
use phalanx_liberty::driver::Link;
use phalanx_liberty::sim;
use phalanx_liberty::source::{self, FnSource};
use phalanx_liberty::transport::Transport;
use phalanx_session::protocol::Step;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::session::{Command, IgtlRequest, lock};
use phalanx_studio::{Studio, StudioConfig};
use phalanx_synth::{self as synth, Activity, LiveSubject, Subject};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The UI's frame budget at 60 frames per second.
const FRAME: Duration = Duration::from_nanos(16_666_667);
/// Stations the unit streams: the subject's five and eleven more.
const STATIONS: Station = 16;

fn seconds() -> u64 {
    option("--seconds").unwrap_or(60)
}

fn option(name: &str) -> Option<u64> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
}

/// An OpenIGTLink client on loopback that reads and checks every message until
/// told to stop; returns the messages and bytes it received.
fn igtl_client(port: u16, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<(u64, u64)> {
    std::thread::spawn(move || {
        let Ok(mut s) = std::net::TcpStream::connect(("127.0.0.1", port)) else {
            return (0, 0);
        };
        let _ = s.set_read_timeout(Some(Duration::from_millis(100)));
        let (mut messages, mut bytes) = (0u64, 0u64);
        let mut buf = Vec::new();
        let mut chunk = vec![0u8; 1 << 16];
        while !stop.load(Ordering::Relaxed) {
            match std::io::Read::read(&mut s, &mut chunk) {
                Ok(0) => break,
                Ok(n) => {
                    bytes += n as u64;
                    buf.extend_from_slice(&chunk[..n]);
                }
                Err(_) => continue,
            }
            let mut at = 0;
            while let Ok(Some((_, used))) = phalanx_igtl::message::decode(&buf[at..]) {
                at += used;
                messages += 1;
            }
            buf.drain(..at);
        }
        (messages, bytes)
    })
}

/// The subject's frames with stations 6 to 16 added: receivers lying on the
/// table a little apart, with the device's noise.
fn source() -> source::SharedSource {
    let mut hand = LiveSubject::new(
        Subject::from_id("A", 5),
        synth::SimConfig {
            seed: 5,
            ..synth::SimConfig::default()
        },
    );
    hand.set_activity(Activity::StylusPivot);
    let mut k = 0u64;
    source::shared(FnSource::new(move |_| {
        let mut f = hand.next_frame();
        k += 1;
        for st in 6..=STATIONS {
            let wobble = f64::from(st) + (k as f64 * 0.01).sin() * 0.05;
            let pose = Pose::new(
                Rotation3::from_euler_angles(0.0, 0.0, f64::from(st) * 0.2),
                Vector3::new(350.0 + f64::from(st) * 20.0, -150.0, wobble),
            );
            f.insert(st, pose, None);
        }
        Some(f)
    }))
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss
    )]
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn main() -> anyhow::Result<()> {
    let run_s = seconds();
    let (unit, device_end) = sim::serve_on_pty(sim::SimConfig::new(1..=STATIONS), source())?;
    let dir = tempfile::tempdir()?;
    let config = StudioConfig {
        device: DeviceChoice::Port {
            path: device_end.name(),
            link: Link::Usb,
            baud: 115_200,
            settings: phalanx_liberty::settings::Settings::default(),
        },
        dir: dir.path().to_owned(),
        subject: "A".into(),
    };
    let studio = Studio::start(&config)?;
    let mut h: Harness<'static, Studio> = Harness::builder()
        .with_size(egui::Vec2::new(1400.0, 860.0))
        .build_eframe(|_cc| studio);

    // Setup → stylus pivot, then record it for the whole run.
    let ready = Instant::now();
    while lock(h.state().live()).frame.is_none() {
        h.step();
        anyhow::ensure!(ready.elapsed() < Duration::from_secs(20), "no frames");
        std::thread::sleep(Duration::from_millis(10));
    }
    let n_clients = if std::env::args().any(|a| a == "--no-igtl") {
        0
    } else {
        option("--igtl-clients").unwrap_or(2)
    };
    let stop_clients = Arc::new(AtomicBool::new(false));
    let mut clients = Vec::new();
    if n_clients > 0 {
        h.state().command(Command::Igtl(Some(IgtlRequest {
            port: 0,
            all_interfaces: false,
        })));
        let asked = Instant::now();
        let port = loop {
            h.step();
            if let Some(i) = lock(h.state().live()).igtl {
                break i.address.port();
            }
            anyhow::ensure!(
                asked.elapsed() < Duration::from_secs(10),
                "no OpenIGTLink server"
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        for _ in 0..n_clients {
            clients.push(igtl_client(port, stop_clients.clone()));
        }
        while lock(h.state().live())
            .igtl
            .is_none_or(|i| i.stats.clients < usize::try_from(n_clients).unwrap_or(0))
        {
            h.step();
            anyhow::ensure!(
                asked.elapsed() < Duration::from_secs(10),
                "the clients did not connect"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        println!("OpenIGTLink on 127.0.0.1:{port}, {n_clients} clients reading");
    }
    std::thread::sleep(Duration::from_millis(500));
    h.state().command(Command::Next);
    let asked = Instant::now();
    while lock(h.state().live()).protocol.current() != Step::StylusPivot {
        h.step();
        anyhow::ensure!(
            asked.elapsed() < Duration::from_secs(10),
            "setup was not accepted: {:?}",
            lock(h.state().live()).message
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    h.state().command(Command::Start);

    println!("streaming {STATIONS} stations at 240 Hz for {run_s} s, drawing at 60 fps");
    let mut frame_times = Vec::new();
    let ppp = 1.0;
    let start = Instant::now();
    let end = start + Duration::from_secs(run_s);
    let mut due = start;
    let mut next_report = start + Duration::from_secs(10);
    while Instant::now() < end {
        let t0 = Instant::now();
        h.step();
        let shapes = h.output().shapes.clone();
        let primitives = h.ctx.tessellate(shapes, ppp);
        std::hint::black_box(&primitives);
        frame_times.push(t0.elapsed());
        due += FRAME;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        if Instant::now() >= next_report {
            next_report += Duration::from_secs(10);
            let l = lock(h.state().live());
            println!(
                "  {:>4.0} s: {} frames from the driver, {} recorded, {} dropped",
                start.elapsed().as_secs_f64(),
                l.device.frames,
                l.frames_recorded,
                l.device.dropped
            );
        }
    }
    let wall = start.elapsed();
    h.state().command(Command::Stop);
    h.run_steps(3);
    // Accepting the pivot finishes its file into place (a refused gate leaves
    // it as `.partial`, which is read the same).
    h.state().command(Command::Next);
    let asked = Instant::now();
    while lock(h.state().live()).protocol.current() == Step::StylusPivot
        && asked.elapsed() < Duration::from_secs(10)
    {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let (device, received, recorded, igtl) = {
        let l = lock(h.state().live());
        (
            l.device.clone(),
            l.frames_received,
            l.frames_recorded,
            l.igtl,
        )
    };
    stop_clients.store(true, Ordering::Relaxed);
    let got: Vec<(u64, u64)> = clients
        .into_iter()
        .map(|c| c.join().unwrap_or((0, 0)))
        .collect();
    let mut studio = h.into_state();
    studio.shutdown();
    let written = lock(studio.live())
        .recorder
        .lock()
        .map_or(0, |r| r.frames_written);
    let report = unit.stop()?;
    drop(device_end);

    // What reached the disk: the rows of the recording, whole frames of 16.
    let mut path = dir.path().join("stylus_pivot.csv");
    if !path.exists() {
        path = phalanx_session::partial_path(&path);
    }
    println!("recording: {}", path.display());
    let text = std::fs::read_to_string(&path)?;
    let rows = text.lines().count().saturating_sub(1) as u64;
    let mut frames_on_disk = std::collections::BTreeSet::new();
    for line in text.lines().skip(1) {
        if let Some(f) = line.split(',').next().and_then(|f| f.parse::<u64>().ok()) {
            frames_on_disk.insert(f);
        }
    }
    let contiguous = frames_on_disk
        .iter()
        .zip(frames_on_disk.iter().skip(1))
        .all(|(a, b)| b - a == 1);

    frame_times.sort();
    #[allow(clippy::cast_precision_loss)]
    let fps = frame_times.len() as f64 / wall.as_secs_f64();
    let over = frame_times.iter().filter(|t| **t > FRAME).count();
    println!("unit: {report:?}");
    println!(
        "driver → device thread: {} frames, {} dropped (unit counter gaps + a full channel), {:.1} Hz",
        device.frames, device.dropped, device.rate_hz
    );
    // The device's figures are its last report (every 500 ms): the session may
    // have received a few frames more.
    println!("device thread → session: {received} frames received");
    println!("session → recorder: {recorded} frames recorded, {written} written");
    println!(
        "on disk: {} frames, {rows} rows ({} per frame), frame numbers contiguous: {contiguous}",
        frames_on_disk.len(),
        rows as f64 / frames_on_disk.len().max(1) as f64
    );
    println!(
        "UI: {} frames in {:.1} s = {fps:.1} fps; frame time p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; {over} over 16.7 ms",
        frame_times.len(),
        wall.as_secs_f64(),
        percentile(&frame_times, 0.5).as_secs_f64() * 1e3,
        percentile(&frame_times, 0.99).as_secs_f64() * 1e3,
        frame_times.last().map_or(0.0, |t| t.as_secs_f64() * 1e3),
    );
    if let Some(i) = igtl {
        let st = i.stats;
        let latency = st.latency.unwrap_or_default();
        for (k, (m, b)) in got.iter().enumerate() {
            println!(
                "igtl client {k}: {m} messages ({:.0}/s), {:.1} MB",
                *m as f64 / wall.as_secs_f64(),
                *b as f64 / 1e6
            );
        }
        println!(
            "igtl: {} frames published, {} messages sent, {} clients dropped as slow; device frame to socket p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs ({} writes)",
            st.frames,
            st.messages_sent,
            st.dropped_slow,
            latency.p50_us,
            latency.p99_us,
            latency.max_us,
            latency.samples
        );
        anyhow::ensure!(st.dropped_slow == 0, "an OpenIGTLink client was dropped");
    }
    anyhow::ensure!(device.dropped == 0, "{} frames dropped", device.dropped);

    anyhow::ensure!(
        recorded == written && written == frames_on_disk.len() as u64,
        "recorded {recorded}, written {written}, on disk {}",
        frames_on_disk.len()
    );
    anyhow::ensure!(
        rows == written * u64::from(STATIONS),
        "torn frames: {rows} rows"
    );
    anyhow::ensure!(contiguous, "a frame number is missing on disk");
    anyhow::ensure!(fps >= 59.0, "drew at {fps:.1} fps");
    Ok(())
}
