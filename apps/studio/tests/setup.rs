//! The setup step edits the session before anything is recorded: the hand (the
//! simulated subject becomes that hand), the station of each receiver (a taken
//! station swaps), and the device; `session.json` then says what was chosen.

use egui_kittest::kittest::Queryable;
use phalanx_core::sample::{Hand, Segment};
use phalanx_session::protocol::Step;
use phalanx_studio::Studio;
use phalanx_studio::session::Command;
use std::time::Duration;

mod support;
use support::{SIZE, wait};

/// The stations of the latest frame.
fn streaming(s: &Studio) -> Vec<u8> {
    s.live()
        .frame
        .as_ref()
        .map(|f| f.stations().collect())
        .unwrap_or_default()
}

fn frame_number(s: &Studio) -> u64 {
    s.live().frame.as_ref().map_or(0, |f| f.frame)
}

#[test]
fn setup_edits_hand_and_stations_and_the_simulated_subject_follows() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness(dir.path(), "C", 4, 10.0, SIZE);
    wait(&mut h, "five receivers", |s| {
        streaming(s) == vec![1, 2, 3, 4, 5]
    });
    let right_truth = h.state().live().truth.clone().expect("simulated truth");

    // The hand, by the label the user clicks.
    h.run_steps(2);
    h.get_by_label("left").click();
    let before = frame_number(h.state());
    wait(&mut h, "a left hand", |s| {
        let l = s.live();
        l.protocol.meta().hand == Hand::Left
            && l.truth.as_ref().is_some_and(|t| t.axes != right_truth.axes)
    });
    // The subject is remade as a left hand: a mirror image, its axes still
    // positive in flexion, so the true MP axis changes; the frame counter runs on.
    wait(&mut h, "frames after the switch", |s| {
        frame_number(s) > before + 10
    });

    // Proximal onto a free station: the simulated receiver moves there.
    h.state().command(Command::SetStation(Segment::Proximal, 9));
    wait(&mut h, "proximal on 9", |s| {
        streaming(s) == vec![1, 3, 4, 5, 9]
    });
    // Middle onto the dorsum's station: the two swap.
    h.state().command(Command::SetStation(Segment::Middle, 1));
    wait(&mut h, "middle and dorsum swapped", |s| {
        let l = s.live();
        let st = &l.protocol.meta().stations;
        st.station(Segment::Middle) == Some(1) && st.station(Segment::Dorsum) == Some(3)
    });
    h.run_steps(2);
    h.get_by_label_contains("Stations streaming: 1, 3, 4, 5, 9");

    // Next is accepted once every role is seen, and session.json says so.
    std::thread::sleep(Duration::from_millis(300));
    h.run_steps(2);
    h.get_by_label("Next").click();
    wait(&mut h, "the pivot step", |s| {
        s.live().protocol.current() == Step::StylusPivot
    });
    // Setup is over: the hand can no longer change, and says why.
    h.state().command(Command::SetHand(Hand::Right));
    wait(&mut h, "a refusal", |s| s.live().message.is_some());
    assert_eq!(h.state().live().protocol.meta().hand, Hand::Left);

    let mut studio = h.into_state();
    studio.shutdown();
    let meta = phalanx_session::read_session_meta(&dir.path().join("session.json"))
        .expect("session.json reads");
    assert_eq!(meta.hand, Hand::Left);
    let roles: Vec<(Segment, u8)> = meta.stations.iter().collect();
    assert_eq!(
        roles,
        vec![
            (Segment::Dorsum, 3),
            (Segment::Proximal, 9),
            (Segment::Middle, 1),
            (Segment::Distal, 4),
            (Segment::Stylus, 5),
        ]
    );
}
