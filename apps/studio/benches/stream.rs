//! The studio under a full tracker: a simulated Liberty streaming 16 stations at
//! 240 Hz in real time over a pseudo-terminal, brought up by the real driver,
//! through the studio's device, session and recorder threads into a trial's
//! recording with the live IK, while the window is drawn at 60 frames per
//! second with the shaded hand.
//!
//! By default (`--digits all`) the whole hand: the session folder is a
//! simulated hand's (`phalanx_synth::hand::simulate_hand`, all five digits,
//! written as `phalanx simulate --digits all` writes it) with its hand model
//! built from the folder read back (`HandModel::build`, as `phalanx model
//! build` on a hand folder), so that the studio reopens it at the hand's
//! trials; the unit streams that hand moving freely (`HandLive`, the dorsum and
//! the five nails, the stylus parked, the two roaming receivers and seven more
//! on the table), the six-receiver trial records with every digit placed live
//! by its IK, and the 3D view draws the five digits and the palm shaded.
//! `--finger` runs the single finger as before: subject A's session, its model
//! built, the two-receiver IK.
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
//! The UI is stepped through `egui_kittest` with eframe's wgpu renderer: each
//! frame's UI-thread work (layout, the hand's mesh, tessellation) is timed and
//! must keep 60 frames per second. Once a second a frame is also rendered as
//! the window renders it (the paint callback's mesh upload and 3D pass, egui's
//! pass, waited for; only the swap to the screen left out) and timed apart:
//! that is the GPU's time, which under Mesa's software renderer is the CPU's
//! (`GPU:` names the adapter), reported, not held to 60 fps.

use egui_kittest::Harness;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::model::{BuildOptions, build_model};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Station};
use phalanx_liberty::driver::Link;
use phalanx_liberty::sim;
use phalanx_liberty::source::{self, FnSource};
use phalanx_liberty::transport::Transport;
use phalanx_session::protocol::Step;
use phalanx_session::protocol::hand::HandStep;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::session::{Command, IgtlRequest, Live};
use phalanx_studio::{Studio, StudioConfig};
use phalanx_synth::hand::{Carrier, HandActivity, HandLayout, HandLive, HandSubject};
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

/// The simulated subject the unit streams, and whose session the studio reopens.
fn sim_config() -> synth::SimConfig {
    synth::SimConfig {
        seed: 5,
        ..synth::SimConfig::default()
    }
}

/// What the bench runs: the whole hand (the default, `--digits all`) or the
/// single finger (`--finger`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Finger,
    Hand,
}

fn mode() -> anyhow::Result<Mode> {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--finger") {
        return Ok(Mode::Finger);
    }
    match args
        .iter()
        .position(|a| a == "--digits")
        .and_then(|i| args.get(i + 1))
    {
        None => Ok(Mode::Hand),
        Some(d) if d == "all" => Ok(Mode::Hand),
        Some(d) if d == "index" => Ok(Mode::Finger),
        Some(d) => anyhow::bail!("--digits {d}: the bench runs `all` (the hand) or `index`"),
    }
}

/// The hand subject the unit streams, and whose hand session the studio reopens.
fn hand_subject() -> HandSubject {
    HandSubject::random("A", 5)
}

/// Adds stations `from` to 16 not carried by the subject: receivers lying on
/// the table a little apart, with a slow wobble.
fn table_receivers(f: &mut Frame, k: u64, stations: impl Iterator<Item = Station>) {
    for st in stations {
        let wobble = f64::from(st) + (k as f64 * 0.01).sin() * 0.05;
        let pose = Pose::new(
            Rotation3::from_euler_angles(0.0, 0.0, f64::from(st) * 0.2),
            Vector3::new(350.0 + f64::from(st) * 20.0, -150.0, wobble),
        );
        f.insert(st, pose, None);
    }
}

/// The single finger's frames (subject A, pivoting the stylus) with stations 6
/// to 16 on the table.
fn finger_source() -> source::SharedSource {
    let mut hand = LiveSubject::new(Subject::from_id("A", 5), sim_config());
    hand.set_activity(Activity::StylusPivot);
    let mut k = 0u64;
    source::shared(FnSource::new(move |_| {
        let mut f = hand.next_frame();
        k += 1;
        table_receivers(&mut f, k, 6..=STATIONS);
        Some(f)
    }))
}

/// The whole hand moving freely with the trials' receivers on (the dorsum and
/// the five nails, as the folder's layout numbers them), the stylus parked, and
/// every other station (the roaming pair among them) on the table.
fn hand_source(layout: &HandLayout) -> source::SharedSource {
    let all: Vec<Station> = (1..=STATIONS).collect();
    let mut hand = HandLive::new(hand_subject(), &sim_config(), &all);
    let mut map = layout.staying();
    map.extend(layout.stations.stylus.map(|s| (s, Carrier::Stylus)));
    let worn: Vec<Station> = map.iter().map(|&(s, _)| s).collect();
    hand.set_map(map);
    hand.set_activity(HandActivity::FreeMotion);
    let mut k = 0u64;
    source::shared(FnSource::new(move |_| {
        let mut f = hand.next_frame();
        k += 1;
        table_receivers(&mut f, k, all.iter().copied().filter(|s| !worn.contains(s)));
        Some(f)
    }))
}

/// The session folder the studio reopens and the unit's source: the finger's
/// session and model, or the hand's folder and hand model. Returns the
/// stations a trial records.
fn prepare(mode: Mode, dir: &std::path::Path) -> anyhow::Result<(source::SharedSource, usize)> {
    match mode {
        Mode::Finger => {
            let session = synth::simulate_session(&Subject::from_id("A", 5), &sim_config());
            phalanx_session::write_capture(dir, &session.capture)?;
            let model = build_model(&session.capture, &BuildOptions::default())?;
            phalanx_session::atomic::write_atomic(
                &dir.join("model.json"),
                model.to_json()?.as_bytes(),
            )?;
            Ok((finger_source(), usize::from(STATIONS)))
        }
        Mode::Hand => {
            let made = Instant::now();
            let sim = synth::hand::simulate_hand(&hand_subject(), &sim_config(), &Digit::ALL);
            phalanx_session::hand::write_hand(dir, &sim.capture)?;
            // The model of the folder read back, as `phalanx model build` makes it.
            let (read, _) = phalanx_session::hand::read_hand(dir)?;
            let model = HandModel::build(&read, &HandBuildOptions::default())?;
            phalanx_session::atomic::write_atomic(
                &dir.join("model.json"),
                model.to_json()?.as_bytes(),
            )?;
            println!(
                "hand folder of {} digits and its model in {:.1} s",
                model.digits.len(),
                made.elapsed().as_secs_f64()
            );
            let layout = HandLayout::for_digits(&Digit::ALL);
            let staying = layout.staying().len();
            Ok((hand_source(&layout), staying))
        }
    }
}

/// Whether the session stands at its trials.
fn at_trials(l: &Live) -> bool {
    l.hand.as_ref().map_or_else(
        || l.protocol.current() == Step::Trials,
        |h| h.current == HandStep::Trials,
    )
}

/// The trials recorded, and the next one's name.
fn trials(l: &Live) -> (usize, String) {
    l.hand.as_ref().map_or_else(
        || (l.protocol.trials().len(), l.protocol.next_trial_name()),
        |h| (h.trials.len(), h.next_trial.clone()),
    )
}

/// The command that moves a reopened session on towards its trials: Next on a
/// model (accepted), Build model on a hand model not read back.
fn towards_trials(l: &Live) -> Option<Command> {
    match &l.hand {
        Some(h) if h.current == HandStep::Model && h.model.is_none() => {
            (!l.building).then_some(Command::BuildModel)
        }
        _ => Some(Command::Next),
    }
}

/// Renders each UI frame as eframe's window does (the paint callbacks'
/// prepare, egui's pass into a target of the window's size, submitted and
/// waited for), leaving out only the swap to the screen.
struct WindowRender {
    state: eframe::egui_wgpu::RenderState,
    target: eframe::wgpu::TextureView,
    size: [u32; 2],
}

impl WindowRender {
    fn new(state: eframe::egui_wgpu::RenderState, size: [u32; 2]) -> Self {
        use eframe::wgpu;
        let target = state
            .device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("window"),
                size: wgpu::Extent3d {
                    width: size[0],
                    height: size[1],
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: state.target_format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&wgpu::TextureViewDescriptor::default());
        Self {
            state,
            target,
            size,
        }
    }

    fn render(&mut self, primitives: &[egui::ClippedPrimitive], ppp: f32) -> anyhow::Result<()> {
        use eframe::wgpu;
        let s = &self.state;
        let mut renderer = s.renderer.write();
        let mut encoder = s
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        let screen = eframe::egui_wgpu::ScreenDescriptor {
            size_in_pixels: self.size,
            pixels_per_point: ppp,
        };
        let user = renderer.update_buffers(&s.device, &s.queue, &mut encoder, primitives, &screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("egui"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &self.target,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                            store: wgpu::StoreOp::Store,
                        },
                        depth_slice: None,
                    })],
                    ..Default::default()
                })
                .forget_lifetime();
            renderer.render(&mut pass, primitives, &screen);
        }
        s.queue
            .submit(user.into_iter().chain(std::iter::once(encoder.finish())));
        s.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(Duration::from_secs(10)),
            })
            .map_err(|e| anyhow::anyhow!("the GPU did not finish: {e}"))?;
        Ok(())
    }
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
    let mode = mode()?;
    let dir = tempfile::tempdir()?;
    // The subject's session and its model: the studio reopens it at the trials step.
    let (source, recorded_stations) = prepare(mode, dir.path())?;
    let (unit, device_end) = sim::serve_on_pty(sim::SimConfig::new(1..=STATIONS), source)?;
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
    let render_state = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::default(),
    );
    println!("GPU: {:?}", render_state.adapter.get_info());
    let mut h: Harness<'static, Studio> = Harness::builder()
        .with_size(egui::Vec2::new(1400.0, 860.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
            render_state.clone(),
        ))
        .build_eframe(|_cc| studio);
    let mut gpu = WindowRender::new(render_state, [1400, 860]);

    // The reopened session at the trials step, then one trial for the whole run.
    let ready = Instant::now();
    while h.state().live().frame.is_none() {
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
            if let Some(i) = h.state().live().igtl {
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
        while h
            .state()
            .live()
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
    let asked = Instant::now();
    if let Some(r) = &h.state().live().resumed {
        println!("{r}");
    }
    while !at_trials(&h.state().live()) {
        // A reopened session stands at its model (accepted by Next) or already at the trials.
        if let Some(c) = towards_trials(&h.state().live()) {
            h.state().command(c);
        }
        h.run_steps(5);
        anyhow::ensure!(
            asked.elapsed() < Duration::from_mins(1),
            "the session did not reach the trials: {:?} at {:?}",
            h.state().live().message,
            h.state().live().hand.as_ref().map(|h| h.current)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The simulated session holds trials already: this run's is the next.
    let (trials_before, trial) = trials(&h.state().live());
    h.state().command(Command::Start);

    println!(
        "{}: streaming {STATIONS} stations at 240 Hz for {run_s} s into trials/{trial}.csv, drawing the shaded hand at 60 fps",
        match mode {
            Mode::Hand => "the whole hand (five digits, six receivers)",
            Mode::Finger => "the index (two receivers)",
        }
    );
    let mut frame_times = Vec::new();
    // Per frame: the UI's step (layout, the hand's mesh), tessellation.
    let mut stages: Vec<[Duration; 2]> = Vec::new();
    let mut gpu_times: Vec<Duration> = Vec::new();
    let mut gpu_total = Duration::ZERO;
    let ppp = 1.0;
    let start = Instant::now();
    let end = start + Duration::from_secs(run_s);
    let mut due = start;
    let mut next_report = start + Duration::from_secs(10);
    while Instant::now() < end {
        let t0 = Instant::now();
        h.step();
        let t1 = Instant::now();
        let shapes = h.output().shapes.clone();
        let primitives = h.ctx.tessellate(shapes, ppp);
        let t2 = Instant::now();
        frame_times.push(t2 - t0);
        stages.push([t1 - t0, t2 - t1]);
        due += FRAME;
        if frame_times.len() % 60 == 1 {
            // The GPU's share, timed apart and left out of the UI's schedule.
            gpu.render(&primitives, ppp)?;
            let took = t2.elapsed();
            gpu_times.push(took);
            gpu_total += took;
            due += took;
        }
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        if Instant::now() >= next_report {
            next_report += Duration::from_secs(10);
            let l = h.state().live();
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
    // Each digit's joints placed at the end (the shaded hand's), and how the
    // hand's IK did over the trial.
    let (shaded, hand_ik) = {
        let l = h.state().live();
        let shaded: Vec<(String, usize)> = l
            .digits
            .iter()
            .map(|d| (d.digit.clone(), d.joints.iter().flatten().count()))
            .collect();
        let residuals: Vec<String> = l
            .digits
            .iter()
            .map(|d| {
                d.ik_residual_mm.map_or_else(
                    || format!("{} -", d.digit),
                    |(r, b)| format!("{} {r:.2} mm (level {b:.2})", d.digit),
                )
            })
            .collect();
        (
            shaded,
            l.hand.as_ref().map(|hv| (hv.trial_placed, residuals)),
        )
    };
    h.state().command(Command::Stop);
    let asked = Instant::now();
    // Until a snapshot shows the Stop taken and this run's trial finished.
    let sent = h.state().commands_sent();
    while (h.state().live().commands_taken < sent || trials(&h.state().live()).0 == trials_before)
        && asked.elapsed() < Duration::from_secs(10)
    {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let (device, received, recorded, igtl) = {
        let l = h.state().live();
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
    let h_solid = h.state().view_solid();
    let mut studio = h.into_state();
    studio.shutdown();
    let written = studio.recorder_stats().frames_written;
    // The session thread's last snapshot, published as it ended: every frame it handed on.
    let stopped_at = recorded;
    let recorded = studio.live().frames_recorded;
    if recorded != stopped_at {
        println!("session: {stopped_at} frames recorded when the Stop showed, {recorded} in all");
    }
    let report = unit.stop()?;
    drop(device_end);

    // What reached the disk: the rows of the recording, whole frames of 16.
    let mut path = dir.path().join("trials").join(format!("{trial}.csv"));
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
    for (k, name) in ["UI step (layout, the hand's mesh)", "tessellation"]
        .iter()
        .enumerate()
    {
        let mut t: Vec<Duration> = stages.iter().map(|s| s[k]).collect();
        t.sort();
        println!(
            "  {name}: p50 {:.2} ms, p99 {:.2} ms",
            percentile(&t, 0.5).as_secs_f64() * 1e3,
            percentile(&t, 0.99).as_secs_f64() * 1e3
        );
    }
    gpu_times.sort();
    println!(
        "  GPU frame (mesh upload, 3D pass, egui pass, waited for; {} sampled): p50 {:.1} ms, p99 {:.1} ms",
        gpu_times.len(),
        percentile(&gpu_times, 0.5).as_secs_f64() * 1e3,
        percentile(&gpu_times, 0.99).as_secs_f64() * 1e3
    );
    // The UI thread's rate, the sampled GPU frames' time left out.
    #[allow(clippy::cast_precision_loss)]
    let fps = frame_times.len() as f64 / (wall.saturating_sub(gpu_total)).as_secs_f64();
    let over = frame_times.iter().filter(|t| **t > FRAME).count();
    println!("unit: {report:?}");
    println!(
        "3D view: {} (each digit's joints placed at the end: {shaded:?})",
        if h_solid {
            "shaded, wgpu"
        } else {
            "painter lines"
        }
    );
    if let Some(((frames, placements), residuals)) = &hand_ik {
        println!(
            "hand IK over the trial: {frames} frames, {placements} digit placements ({:.2} digits a frame); residual at the end: {}",
            *placements as f64 / (*frames).max(1) as f64,
            residuals.join(", ")
        );
    }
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
        "UI thread: {} frames in {:.1} s (GPU samples left out) = {fps:.1} fps; frame time p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; {over} over 16.7 ms",
        frame_times.len(),
        wall.saturating_sub(gpu_total).as_secs_f64(),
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
        rows == written * recorded_stations as u64,
        "torn frames: {rows} rows for {written} frames of {recorded_stations} stations"
    );
    anyhow::ensure!(contiguous, "a frame number is missing on disk");
    anyhow::ensure!(fps >= 59.0, "drew at {fps:.1} fps");
    anyhow::ensure!(h_solid, "the 3D view was not shaded");
    let digits = match mode {
        Mode::Hand => Digit::ALL.len(),
        Mode::Finger => 1,
    };
    anyhow::ensure!(
        shaded.len() == digits && shaded.iter().all(|(_, n)| *n == 4),
        "the hand was not tracked: {shaded:?}"
    );
    if let Some(((frames, placements), _)) = hand_ik {
        // The simulated unit drops no receiver: every frame holds the dorsum and
        // every nail, so the IK places every digit in every frame.
        anyhow::ensure!(
            placements == digits * frames,
            "the hand IK placed {placements} digits over {frames} frames"
        );
    }
    Ok(())
}
