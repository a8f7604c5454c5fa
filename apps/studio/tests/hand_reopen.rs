//! A whole-hand session folder reopened with its model beside it (as
//! `phalanx model build` leaves it): the studio reads the model back and
//! stands at the trials, tracking the digits from six receivers, without
//! building it again; the model is built again only when its step is redone.
//! Its OpenIGTLink switch streams every digit's segments while a trial records.

// Test code: unwraps of what the test has just made.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use egui_kittest::kittest::Queryable;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_session::protocol::hand::HandStep;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::session::{Command, Live};
use phalanx_studio::{Studio, StudioConfig};
use phalanx_synth::SimConfig;
use phalanx_synth::hand::{HandSubject, simulate_hand};
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

mod support;

const SUBJECT: &str = "H";
const SEED: u64 = 11;

/// A simulated hand folder (index and middle) and its model, written as
/// `phalanx simulate --digits` and `phalanx model build` write them.
fn hand_folder(dir: &Path) -> SystemTime {
    let config = SimConfig {
        seed: SEED,
        ..SimConfig::default()
    };
    let sim = simulate_hand(
        &HandSubject::random(SUBJECT, SEED),
        &config,
        &[Digit::Index, Digit::Middle],
    );
    phalanx_session::hand::write_hand(dir, &sim.capture).unwrap();
    let (read, _) = phalanx_session::hand::read_hand(dir).unwrap();
    let model = HandModel::build(&read, &HandBuildOptions::default()).unwrap();
    let path = dir.join("model.json");
    phalanx_session::atomic::write_atomic(&path, model.to_json().unwrap().as_bytes()).unwrap();
    std::fs::metadata(&path).unwrap().modified().unwrap()
}

/// Polls the studio's snapshots until `done` holds (a minute at most).
fn wait(studio: &Studio, what: &str, done: impl Fn(&Live) -> bool) -> Arc<Live> {
    let start = Instant::now();
    loop {
        let live = studio.live();
        if done(&live) {
            return live;
        }
        assert!(
            start.elapsed() < Duration::from_mins(1),
            "timed out waiting for {what} (last message: {:?})",
            live.message
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn current(live: &Live) -> Option<HandStep> {
    live.hand.as_ref().map(|h| h.current)
}

fn studio(dir: &Path) -> Studio {
    Studio::start(&StudioConfig {
        device: DeviceChoice::Simulated {
            subject: SUBJECT.into(),
            seed: SEED,
            speed: 4.0,
        },
        dir: dir.to_owned(),
        subject: SUBJECT.into(),
    })
    .unwrap()
}

#[test]
fn a_hand_folder_with_its_model_reopens_at_the_trials_without_a_build() {
    let dir = tempfile::tempdir().unwrap();
    let built_at = hand_folder(dir.path());
    let studio = studio(dir.path());
    let live = studio.live();
    let hand = live.hand.as_ref().expect("a hand session");
    assert_eq!(hand.current, HandStep::Trials, "{:?}", live.resumed);
    assert_eq!(hand.model, Some(Ok(())));
    assert!(!live.building);
    let reported: Vec<Digit> = hand.reports.iter().map(|(d, _)| *d).collect();
    assert_eq!(reported, [Digit::Index, Digit::Middle]);
    assert!(
        live.resumed
            .as_deref()
            .is_some_and(|r| r.contains("model.json: read")),
        "{:?}",
        live.resumed
    );

    // A trial: the read model's trackers place both digits from six receivers.
    studio.command(Command::Start);
    let live = wait(&studio, "both digits placed", |l| {
        l.hand.as_ref().is_some_and(|h| h.trial_placed.1 > 0)
            && l.digits.len() == 2
            && l.digits
                .iter()
                .all(|d| d.joints.iter().all(Option::is_some))
    });
    assert!(!live.building);
    studio.command(Command::Stop);
    wait(&studio, "the trial recorded", |l| {
        l.hand.as_ref().is_some_and(|h| !h.trials.is_empty())
    });
    let model_json = dir.path().join("model.json");
    assert_eq!(
        std::fs::metadata(&model_json).unwrap().modified().unwrap(),
        built_at,
        "model.json was not written again"
    );

    // Redone, the model step builds again and writes model.json anew.
    studio.command(Command::RedoHand(HandStep::Model));
    wait(&studio, "at the model, its model dropped", |l| {
        current(l) == Some(HandStep::Model) && l.hand.as_ref().is_some_and(|h| h.model.is_none())
    });
    studio.command(Command::BuildModel);
    wait(&studio, "the model built again", |l| {
        l.hand.as_ref().is_some_and(|h| h.model == Some(Ok(())))
    });
    wait(&studio, "model.json rewritten", |_| {
        std::fs::metadata(&model_json)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t > built_at)
    });
    let mut studio = studio;
    studio.shutdown();
}

/// The switch in a hand session's trials, as a user turns it on: every frame
/// of the trial streams the dorsum and each digit's three segments by its
/// `DIGIT.SEGMENT` name (as `phalanx stream` on a hand model), and the
/// receivers; the status line shows the client.
#[test]
fn the_openigtlink_switch_streams_every_digits_segments_in_a_hand_trial() {
    let dir = tempfile::tempdir().unwrap();
    hand_folder(dir.path());
    let mut h = egui_kittest::Harness::builder()
        .with_size(egui::Vec2::new(1400.0, 900.0))
        .build_eframe(|_cc| studio(dir.path()));
    let step_until = |h: &mut egui_kittest::Harness<'static, Studio>,
                      what: &str,
                      done: &dyn Fn(&Live) -> bool| {
        let start = Instant::now();
        while !done(&h.state().live()) {
            h.step();
            assert!(
                start.elapsed() < Duration::from_mins(1),
                "timed out: {what}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        h.run_steps(2);
    };
    step_until(&mut h, "the trials", &|l| {
        current(l) == Some(HandStep::Trials) && l.frame.is_some()
    });
    support::any_free_port(&mut h);
    h.get_by_label("Stream on").click();
    step_until(&mut h, "the server", &|l| l.igtl.is_some());
    let port = h.state().live().igtl.unwrap().address.port();
    let stop = Arc::new(AtomicBool::new(false));
    let seen = Arc::new(Mutex::new((BTreeSet::new(), 0u64)));
    let reader = support::igtl_client(port, stop.clone(), seen.clone());
    step_until(&mut h, "a client", &|l| {
        l.igtl.is_some_and(|i| i.stats.clients == 1)
    });
    h.get_by_label_contains("streaming on 127.0.0.1:");
    h.get_by_label_contains("1 client ·");

    h.state().command(Command::Start);
    step_until(&mut h, "a second of the trial streamed", &|l| {
        l.hand.as_ref().is_some_and(|h| h.trial_placed.0 >= 240)
    });
    h.state().command(Command::Stop);
    step_until(&mut h, "the trial recorded", &|l| {
        l.hand.as_ref().is_some_and(|h| !h.trials.is_empty())
    });
    stop.store(true, Ordering::Relaxed);
    reader.join().unwrap();

    let (names, messages) = seen.lock().unwrap().clone();
    let mut want: BTreeSet<String> = ["dorsum"].map(str::to_owned).into();
    for d in ["index", "middle"] {
        for s in ["proximal", "middle", "distal"] {
            want.insert(format!("{d}.{s}"));
        }
    }
    // The receivers: the dorsum's and the two nails, at least.
    let receivers: BTreeSet<String> = names
        .iter()
        .filter(|n| n.starts_with("station_"))
        .cloned()
        .collect();
    let segments: BTreeSet<String> = names.difference(&receivers).cloned().collect();
    assert_eq!(segments, want, "{names:?}");
    assert!(receivers.len() >= 3, "{receivers:?}");
    // A second of trial at 240 Hz: the dorsum and six segments in every frame the
    // IK placed both digits, the receivers in every frame.
    let placed = h.state().live().hand.as_ref().unwrap().trial_placed;
    assert!(
        messages >= 7 * (placed.1 / 2) as u64,
        "{messages} messages for {placed:?}"
    );
    let stats = h.state().live().igtl.unwrap().stats;
    assert_eq!(stats.dropped_slow, 0, "{stats:?}");
    let mut studio = h.into_state();
    studio.shutdown();
}
