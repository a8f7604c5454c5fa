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

/// The whole hand's station plan edited in its setup through the command the
/// plan's editors send: the dorsum onto a free station, the simulated hand
/// streams it there and the grid shows it; the stylus onto the dorsum's is
/// refused with both named; the plan as changed is the hand's `session.json`
/// and the first pass's.
#[test]
fn the_hand_plan_takes_a_station_and_refuses_a_taken_one() {
    use phalanx_core::digit::Digit;
    use phalanx_session::protocol::hand::{HandStep, StationRole};
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness(dir.path(), "H", 5, 10.0, SIZE);
    let digits = vec![Digit::Thumb, Digit::Index, Digit::Middle];
    h.state().command(Command::SetDigits(digits.clone()));
    wait(&mut h, "the hand's plan", |s| {
        s.live().hand.as_ref().is_some_and(|v| v.plan.is_ok())
    });
    let dorsum = |s: &Studio| {
        s.live()
            .hand
            .as_ref()
            .and_then(|v| v.plan.as_ref().ok().map(|p| p.stations.dorsum))
    };
    assert_eq!(dorsum(h.state()), Some(1));
    h.state()
        .command(Command::SetHandStation(StationRole::Dorsum, 16));
    wait(&mut h, "the dorsum on 16, streamed", |s| {
        dorsum(s) == Some(16)
            && s.live()
                .frame
                .as_ref()
                .is_some_and(|f| f.pose(16).is_some() && f.pose(1).is_none())
    });
    h.run_steps(2);
    // The row keeps its place (the dorsum's, first), its station now 16.
    h.get_by_label("dorsum: the back of the hand, all session");
    h.state()
        .command(Command::SetHandStation(StationRole::Stylus, 16));
    let refusal = "station 16 cannot carry the stylus: it carries the dorsum; give the dorsum \
                   another station first";
    wait(&mut h, "the refusal", |s| {
        s.live().message.as_deref() == Some(refusal)
    });
    h.run_steps(2);
    h.get_by_label_contains(refusal);
    assert_eq!(dorsum(h.state()), Some(16));

    // Every receiver of the plan seen: Next writes it.
    std::thread::sleep(Duration::from_millis(300));
    h.state().command(Command::Next);
    wait(&mut h, "the pivot step", |s| {
        s.live()
            .hand
            .as_ref()
            .is_some_and(|v| v.current == HandStep::StylusPivot)
    });
    h.state()
        .command(Command::SetHandStation(StationRole::Dorsum, 15));
    wait(&mut h, "the plan fixed", |s| {
        s.live()
            .message
            .as_deref()
            .is_some_and(|m| m.contains("fixed once the session has begun"))
    });
    let mut studio = h.into_state();
    studio.shutdown();
    let meta = phalanx_session::hand::read_hand_meta(&dir.path().join("session.json"))
        .expect("the hand's session.json reads");
    assert_eq!(meta.digits, digits);
    assert_eq!(meta.stations.dorsum, 16);
    let thumb = phalanx_session::read_session_meta(&dir.path().join("thumb").join("session.json"))
        .expect("the thumb's session.json reads");
    assert_eq!(thumb.stations.station(Segment::Dorsum), Some(16));
}
