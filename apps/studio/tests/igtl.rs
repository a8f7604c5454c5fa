//! The studio's OpenIGTLink switch, used as a user would: a port typed in the setup
//! step, "Stream on", a client connecting; the stream goes on while the stylus pivot
//! records, and the recording loses nothing.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

use egui_kittest::kittest::Queryable;
use phalanx_session::protocol::{Phase, Step};
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

mod support;
use support::{SIZE, click, current, wait, wait_device};

#[test]
fn the_openigtlink_switch_streams_while_the_session_records() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness(dir.path(), "A", 3, 4.0, SIZE);
    wait_device(&mut h, 0.5);
    assert!(h.query_all_by_label_contains("OpenIGTLink").count() >= 1);
    support::any_free_port(&mut h);
    click(&mut h, "Stream on");
    wait(&mut h, "the server", |s| s.live().igtl.is_some());
    let port = h.state().live().igtl.unwrap().address.port();
    assert_ne!(port, 0);
    h.get_by_label_contains("streaming on 127.0.0.1:");

    let stop = Arc::new(AtomicBool::new(false));
    let seen = Arc::new(Mutex::new((BTreeSet::new(), 0u64)));
    let reader = support::igtl_client(port, stop.clone(), seen.clone());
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
