//! The studio's OpenIGTLink switch, used as a user would: a port typed in the setup
//! step, "Stream on", a client connecting; the stream goes on while the stylus pivot
//! records, and the recording loses nothing.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

use egui_kittest::kittest::Queryable;
use phalanx_igtl::message::decode;
use phalanx_session::protocol::{Phase, Step};
use std::collections::BTreeSet;
use std::io::Read;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

mod support;
use support::{SIZE, click, current, wait, wait_device};

/// Reads messages until told to stop: the device names seen and the message count.
fn client(
    port: u16,
    stop: Arc<AtomicBool>,
    seen: Arc<Mutex<(BTreeSet<String>, u64)>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
        let mut buf = Vec::new();
        let mut chunk = vec![0u8; 65536];
        while !stop.load(Ordering::Relaxed) {
            match s.read(&mut chunk) {
                Ok(0) => break,
                Ok(n) => buf.extend_from_slice(&chunk[..n]),
                Err(_) => continue,
            }
            let mut at = 0;
            while let Some((m, used)) = decode(&buf[at..]).unwrap() {
                at += used;
                let mut g = seen.lock().unwrap();
                g.0.insert(m.device_name);
                g.1 += 1;
            }
            buf.drain(..at);
        }
    })
}

#[test]
fn the_openigtlink_switch_streams_while_the_session_records() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness(dir.path(), "A", 3, 4.0, SIZE);
    wait_device(&mut h, 0.5);
    assert!(h.query_all_by_label_contains("OpenIGTLink").count() >= 1);
    // Any free port: clear the field (18944) and type 0.
    h.get_by_label("Port").focus();
    h.run_steps(2);
    for _ in 0..8 {
        h.key_press(egui::Key::Backspace);
    }
    h.get_by_label("Port").type_text("0");
    h.run_steps(2);
    click(&mut h, "Stream on");
    wait(&mut h, "the server", |s| s.live().igtl.is_some());
    let port = h.state().live().igtl.unwrap().address.port();
    assert_ne!(port, 0);
    h.get_by_label_contains("streaming on 127.0.0.1:");

    let stop = Arc::new(AtomicBool::new(false));
    let seen = Arc::new(Mutex::new((BTreeSet::new(), 0u64)));
    let reader = client(port, stop.clone(), seen.clone());
    wait(&mut h, "a client", |s| {
        s.live().igtl.is_some_and(|i| i.stats.clients == 1)
    });

    // On to the pivot and record it while streaming.
    click(&mut h, "Next");
    wait(&mut h, "pivot step", |s| current(s) == Step::StylusPivot);
    wait_device(&mut h, 0.5);
    let before = seen.lock().unwrap().1;
    click(&mut h, "Start");
    wait(&mut h, "recording", |s| {
        s.live().protocol.phase() == Phase::Recording
    });
    wait_device(&mut h, 2.0);
    click(&mut h, "Next");
    wait(&mut h, "reference step", |s| current(s) == Step::Reference);
    let during = seen.lock().unwrap().1 - before;
    stop.store(true, Ordering::Relaxed);
    reader.join().unwrap();

    let l = h.state().live();
    // Before a model: the raw receivers, every frame.
    let names = seen.lock().unwrap().0.clone();
    let want: BTreeSet<String> = (1..=5).map(|s| format!("station_{s}")).collect();
    assert_eq!(names, want);
    assert!(during > 5 * 240, "{during} messages during the pivot");
    assert_eq!(l.device.dropped, 0);
    let stats = l.igtl.unwrap().stats;
    assert_eq!(stats.dropped_slow, 0, "{stats:?}");
    drop(l);
    let mut studio = h.into_state();
    studio.shutdown();
    let l = studio.live();
    let written = studio.recorder_stats().frames_written;
    assert_eq!(
        written, l.frames_recorded,
        "the recorder wrote every frame handed to it"
    );
}
