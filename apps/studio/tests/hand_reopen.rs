//! A whole-hand session folder reopened with its model beside it (as
//! `phalanx model build` leaves it): the studio reads the model back and
//! stands at the trials, tracking the digits from six receivers, without
//! building it again; the model is built again only when its step is redone.

// Test code: unwraps of what the test has just made.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_session::protocol::hand::HandStep;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::session::{Command, Live};
use phalanx_studio::{Studio, StudioConfig};
use phalanx_synth::SimConfig;
use phalanx_synth::hand::{HandSubject, simulate_hand};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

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

#[test]
fn a_hand_folder_with_its_model_reopens_at_the_trials_without_a_build() {
    let dir = tempfile::tempdir().unwrap();
    let built_at = hand_folder(dir.path());
    let studio = Studio::start(&StudioConfig {
        device: DeviceChoice::Simulated {
            subject: SUBJECT.into(),
            seed: SEED,
            speed: 4.0,
        },
        dir: dir.path().to_owned(),
        subject: SUBJECT.into(),
    })
    .unwrap();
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
