//! What the studio's window tests share: a studio on the simulated Liberty in an
//! egui_kittest harness, and the waits and clicks a user's session is made of.

// Each test binary uses its own subset of these helpers.
#![allow(dead_code)]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use phalanx_session::protocol::Step;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::{Studio, StudioConfig};
use std::path::Path;
use std::time::{Duration, Instant};

/// The window size of the tests (the README's screenshots are 1400 × 860).
pub const SIZE: [f32; 2] = [1400.0, 900.0];

/// A studio writing to `dir`, on a simulated Liberty whose subject (`A`-`E` a
/// preset, any other name a random subject from `seed`) moves `speed` times
/// faster than real time.
pub fn harness(
    dir: &Path,
    subject: &str,
    seed: u64,
    speed: f64,
    size: [f32; 2],
) -> Harness<'static, Studio> {
    let config = StudioConfig {
        device: DeviceChoice::Simulated {
            subject: subject.into(),
            seed,
            speed,
        },
        dir: dir.to_owned(),
        subject: subject.into(),
    };
    let studio = Studio::start(&config).expect("studio starts");
    Harness::builder()
        .with_size(egui::Vec2::from(size))
        .build_eframe(|_cc| studio)
}

/// [`harness`] drawn through eframe's wgpu renderer from the first frame, as the
/// window is: the 3D view shaded on the GPU (Mesa's software renderer here).
pub fn harness_gpu(
    dir: &Path,
    subject: &str,
    seed: u64,
    speed: f64,
    size: [f32; 2],
) -> Harness<'static, Studio> {
    let config = StudioConfig {
        device: DeviceChoice::Simulated {
            subject: subject.into(),
            seed,
            speed,
        },
        dir: dir.to_owned(),
        subject: subject.into(),
    };
    let studio = Studio::start(&config).expect("studio starts");
    Harness::builder()
        .with_size(egui::Vec2::from(size))
        .wgpu()
        .build_eframe(|_cc| studio)
}

/// Steps the UI until `done` holds, then once more so that the window shows
/// what `done` saw; fails after `timeout` of wall time, with the studio's last
/// message.
pub fn wait_until(
    h: &mut Harness<'static, Studio>,
    what: &str,
    timeout: Duration,
    mut done: impl FnMut(&Studio) -> bool,
) {
    let start = Instant::now();
    loop {
        h.step();
        if done(h.state()) {
            h.step();
            return;
        }
        let message = h.state().live().message.clone();
        assert!(
            start.elapsed() < timeout,
            "timed out waiting for {what} (last message: {message:?})"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// [`wait_until`] with a minute's timeout: ample for any step at the tests'
/// speeds, so that only a studio that never gets there fails.
pub fn wait(h: &mut Harness<'static, Studio>, what: &str, done: impl FnMut(&Studio) -> bool) {
    wait_until(h, what, Duration::from_mins(1), done);
}

/// The device time of the latest frame, seconds.
pub fn device_time(s: &Studio) -> f64 {
    s.live().frame.as_ref().map_or(0.0, |f| f.t_s)
}

/// Lets `seconds` of device time pass (the simulated subject moves into place).
pub fn wait_device(h: &mut Harness<'static, Studio>, seconds: f64) {
    let t0 = device_time(h.state());
    wait(h, "device time", |s| device_time(s) >= t0 + seconds);
}

/// The protocol's current step.
pub fn current(s: &Studio) -> Step {
    s.live().protocol.current()
}

/// Clicks the widget a user reads as `label`.
pub fn click(h: &mut Harness<'static, Studio>, label: &str) {
    // Let the layout settle first: a live panel can move a button between the
    // frame it is found in and the frame the click lands in.
    h.run_steps(2);
    h.get_by_label(label).click();
    h.step();
}

/// An OpenIGTLink client on loopback: the device names it reads and how many
/// messages, until told to stop (or two minutes, whichever first).
pub fn igtl_client(
    port: u16,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    seen: std::sync::Arc<std::sync::Mutex<(std::collections::BTreeSet<String>, u64)>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut s =
            std::net::TcpStream::connect(("127.0.0.1", port)).expect("connects on loopback");
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .expect("a read timeout");
        let (mut buf, mut chunk) = (Vec::new(), vec![0u8; 1 << 16]);
        let start = Instant::now();
        while !stop.load(std::sync::atomic::Ordering::Relaxed)
            && start.elapsed() < Duration::from_mins(2)
        {
            match std::io::Read::read(&mut s, &mut chunk) {
                Ok(0) => break,
                Ok(n) => buf.extend_from_slice(&chunk[..n]),
                Err(_) => continue,
            }
            let mut at = 0;
            while let Some((m, used)) =
                phalanx_igtl::message::decode(&buf[at..]).expect("a valid message")
            {
                at += used;
                let mut g = seen.lock().expect("the counts' lock");
                g.0.insert(m.device_name);
                g.1 += 1;
            }
            buf.drain(..at);
        }
    })
}

/// Types port 0 (any free port) into the OpenIGTLink switch's field, cleared
/// of its 18944 first, as a user would.
pub fn any_free_port(h: &mut Harness<'static, Studio>) {
    h.get_by_label("Port").focus();
    h.run_steps(2);
    for _ in 0..8 {
        h.key_press(egui::Key::Backspace);
    }
    h.get_by_label("Port").type_text("0");
    h.run_steps(2);
}
