//! The whole-hand guided session driven by the simulated hand, as a user
//! following its prompts would: the folder it writes is a hand folder that
//! `read_hand` accepts, and a roaming pair left on the digit before is caught
//! and named.

// Test code: frame counts of a few seconds at 240 Hz, and unwraps of what the
// test has just made.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::unwrap_used,
    clippy::expect_used
)]

use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_core::sample::{Hand, Station};
use phalanx_session::hand::read_hand;
use phalanx_session::protocol::Phase;
use phalanx_session::protocol::hand::{
    HandBlocked, HandFolderWriter, HandGates, HandPlan, HandProtocol, HandRecord, HandSetup,
    HandStep, PassStep,
};
use phalanx_synth::SimConfig;
use phalanx_synth::hand::{Carrier, HandActivity, HandLive, HandSubject};

struct Run {
    p: HandProtocol,
    live: HandLive,
    out: HandFolderWriter,
}

/// What the stations carry while `on` wear the roaming pairs.
fn carriers(plan: &HandPlan, on: &[Digit]) -> Vec<(Station, Carrier)> {
    phalanx_synth::hand::carriers(&plan.stations, &plan.pairs, on)
}

impl Run {
    fn new(digits: &[Digit], unit: usize, dir: &std::path::Path) -> Self {
        let config = SimConfig::default();
        let plan = HandPlan::new(digits, unit).expect("the unit carries the hand");
        let subject = HandSubject::random("G", 3);
        let all: Vec<Station> = (1..=16).collect();
        let mut live = HandLive::new(subject, &config, &all);
        live.set_map(carriers(&plan, &plan.passes[0]));
        let setup = HandSetup {
            subject: "G".into(),
            hand: Hand::Right,
            digits: digits.to_vec(),
            unit_stations: unit,
            rate_hz: config.rate_hz,
            created: "2026-12-20T10:00:00Z".into(),
            device: "simulated".into(),
        };
        Self {
            p: HandProtocol::new(setup, HandGates::default()),
            live,
            out: HandFolderWriter::new(dir),
        }
    }

    fn write(&mut self, records: Vec<HandRecord>) {
        for r in records {
            self.out.apply(&r).expect("the folder takes the record");
        }
    }

    fn run_s(&mut self, seconds: f64) {
        let n = (seconds * self.live.config().rate_hz) as usize;
        for _ in 0..n {
            let f = self.live.next_frame();
            let r = self.p.push(&f);
            self.write(r);
        }
    }

    /// Runs until the pass protocol stops recording by itself (bounded).
    fn run_until_idle(&mut self, most_s: f64) {
        let rate = self.live.config().rate_hz;
        for _ in 0..(most_s * rate) as usize {
            if self.p.phase() != Phase::Recording {
                return;
            }
            let f = self.live.next_frame();
            let r = self.p.push(&f);
            self.write(r);
        }
    }

    fn act(&mut self, a: HandActivity, settle_s: f64) {
        self.live.set_activity(a);
        self.run_s(settle_s);
    }

    fn accept(&mut self) -> Result<(), HandBlocked> {
        let r = self.p.accept()?;
        self.write(r);
        Ok(())
    }

    fn start(&mut self) {
        let r = self.p.start().expect("the step starts");
        self.write(r);
    }

    fn stop(&mut self) {
        let r = self.p.stop();
        self.write(r);
    }

    /// At the model step: the model built and accepted, then a free-motion
    /// trial of `seconds` with the roaming pairs off.
    fn model_and_trial(&mut self, plan: &HandPlan, seconds: f64) {
        let capture = self.p.hand_capture().unwrap();
        let model =
            HandModel::build(&capture, &HandBuildOptions::default()).expect("the hand builds");
        self.p.set_model(Ok(model)).unwrap();
        self.accept().unwrap();
        assert_eq!(self.p.current(), HandStep::Trials);
        self.live.set_map(carriers(plan, &[]));
        self.start();
        self.act(HandActivity::FreeMotion, seconds);
        self.stop();
    }

    /// Walks the current digit's pass from its reference to its last motion.
    fn pass(&mut self, d: Digit, fingers: &[Digit]) {
        self.act(HandActivity::Reference, 1.5);
        self.start();
        self.run_until_idle(5.0);
        self.accept().expect("the reference passes");
        for label in ["tip", "dip", "pip", "mp"] {
            // The digit's own label of the finger's slot (the thumb's `ip` for `dip`).
            let slot = Digit::Index.joint_slot(label).expect("a finger's label");
            let label = d.joint_name(slot);
            self.act(HandActivity::Landmark(d, label.to_owned()), 1.0);
            let r = self.p.capture_landmark(label).expect("captures");
            self.write(r);
            self.run_until_idle(2.0);
        }
        self.accept().expect("the landmarks pass");
        self.act(HandActivity::Reference, 1.0);
        self.start();
        self.live.set_activity(HandActivity::Grasp(d));
        self.run_until_idle(40.0);
        self.accept().expect("the grasp passes");
        if d.is_thumb() {
            self.start();
            self.act(HandActivity::Circumduction, 41.0);
            self.stop();
            self.accept().expect("the circumduction passes");
            self.start();
            self.act(
                HandActivity::Opposition(fingers.to_vec()),
                2.5 * fingers.len() as f64 + 0.5,
            );
            self.stop();
            self.accept().expect("the opposition passes");
        }
    }
}

/// Index and middle on a six-station unit: one roaming pair, two passes. The
/// pair left on the index when the middle's pass begins is refused, naming
/// the index; moved, the pass goes on; the folder reads as a hand and builds.
#[test]
fn a_pair_left_on_the_index_is_caught_and_the_folder_is_a_hand() {
    let dir = tempfile::tempdir().unwrap();
    let digits = [Digit::Index, Digit::Middle];
    let mut run = Run::new(&digits, 6, dir.path());
    let plan = run.p.plan().unwrap().clone();
    assert_eq!(plan.passes.len(), 2);
    run.act(HandActivity::Rest, 0.5);
    run.accept().expect("setup passes");
    assert_eq!(run.p.current(), HandStep::StylusPivot);
    run.act(HandActivity::StylusPivot, 1.0);
    run.start();
    run.run_s(4.0);
    run.accept().expect("the pivot passes");
    assert_eq!(
        run.p.current(),
        HandStep::Pass(Digit::Index, PassStep::Place)
    );
    run.act(HandActivity::Grasp(Digit::Index), 5.0);
    let placed = run.p.placement(Digit::Index).unwrap();
    run.accept().expect("the pair is on the index");
    run.pass(Digit::Index, &[]);
    assert_eq!(
        run.p.current(),
        HandStep::Pass(Digit::Middle, PassStep::Place)
    );

    // The pair still on the index: caught, and the index named. Without a bend
    // the check asks for one.
    run.act(HandActivity::Reference, 4.5);
    assert!(matches!(
        run.accept(),
        Err(HandBlocked::Bend {
            digit: Digit::Middle
        })
    ));
    run.act(HandActivity::Grasp(Digit::Middle), 5.0);
    let wrong = run.p.placement(Digit::Middle).unwrap();
    let err = run.accept().unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(
            err,
            HandBlocked::Misplaced {
                digit: Digit::Middle,
                ..
            }
        ),
        "{text}"
    );
    assert!(text.contains("still on the index"), "{text}");
    assert_eq!(wrong.nearest(), Some(Digit::Index));
    eprintln!("on the index: {placed:?}\nleft on the index in the middle's pass: {wrong:?}");

    run.live.set_map(carriers(&plan, &plan.passes[1]));
    run.act(HandActivity::Grasp(Digit::Middle), 5.0);
    let right = run.p.placement(Digit::Middle).unwrap();
    eprintln!("moved onto the middle: {right:?}");
    run.accept().expect("the pair now on the middle");
    run.pass(Digit::Middle, &[]);
    assert_eq!(run.p.current(), HandStep::Model);

    run.model_and_trial(&plan, 3.0);

    let (read, _) = read_hand(dir.path()).expect("read_hand accepts the folder");
    assert_eq!(read.meta.digits, digits);
    assert_eq!(read.passes.len(), 2);
    assert_eq!(read.trials[0].name, "six_receiver");
    assert!(
        read.passes[1].capture.stylus_pivot.len() >= 480,
        "the pivot written into the middle's pass"
    );
    model_of(&read);

    // Reopened: every pass done, at the model.
    let fresh = run.p.setup().clone();
    let resumed = reopen(dir.path(), &fresh);
    assert_eq!(
        resumed.protocol.current(),
        HandStep::Model,
        "{}",
        resumed.summary
    );
    assert_eq!(resumed.protocol.trials(), ["six_receiver"]);
    assert!(resumed.protocol.model().is_none());

    // With the model built from the folder beside it: the model is read, not
    // built again, and the session reopens at its trials.
    let model_json = dir.path().join("model.json");
    let built = model_of(&read);
    let text = built.to_json().unwrap();
    std::fs::write(&model_json, &text).unwrap();
    let reopened = |why: &str| {
        phalanx_session::protocol::hand::reopen_hand(dir.path(), &fresh, &HandGates::default())
            .unwrap()
            .unwrap_or_else(|| panic!("{why}: a hand folder"))
    };
    let resumed = reopened("with its model");
    assert_eq!(
        resumed.protocol.current(),
        HandStep::Trials,
        "{}",
        resumed.summary
    );
    let read_back = match resumed.protocol.model() {
        Some(Ok(m)) => m,
        other => panic!("the model read back: {other:?}"),
    };
    // As the file holds it (JSON's decimals, not the bits built).
    assert_eq!(*read_back, HandModel::from_json(&text).unwrap());
    assert!(
        resumed.summary.contains("model.json: read"),
        "{}",
        resumed.summary
    );

    // A pass recorded again after the model was built: the model is stale.
    let grasp = dir.path().join("middle").join("grasp.csv");
    let later = std::fs::metadata(&model_json).unwrap().modified().unwrap()
        + std::time::Duration::from_secs(2);
    std::fs::File::options()
        .append(true)
        .open(&grasp)
        .unwrap()
        .set_modified(later)
        .unwrap();
    let resumed = reopened("its model stale");
    assert_eq!(resumed.protocol.current(), HandStep::Model);
    assert!(resumed.protocol.model().is_none());
    assert!(
        resumed
            .summary
            .contains("model.json is older than middle/grasp.csv"),
        "{}",
        resumed.summary
    );

    // A model of other digits (the index alone) is not this session's.
    let mut other = built;
    other.digits.retain(|d, _| *d == Digit::Index);
    std::fs::write(&model_json, other.to_json().unwrap()).unwrap();
    std::fs::File::options()
        .append(true)
        .open(&model_json)
        .unwrap()
        .set_modified(later + std::time::Duration::from_secs(2))
        .unwrap();
    let resumed = reopened("a model of the index");
    assert_eq!(resumed.protocol.current(), HandStep::Model);
    assert!(
        resumed
            .summary
            .contains("is a model of the index, the session of the index, middle"),
        "{}",
        resumed.summary
    );
}

/// The hand folder `dir` reopened on `fresh`'s unit.
fn reopen(
    dir: &std::path::Path,
    fresh: &HandSetup,
) -> phalanx_session::protocol::hand::HandResumed {
    phalanx_session::protocol::hand::reopen_hand(dir, fresh, &HandGates::default())
        .unwrap()
        .expect("a hand folder")
}

/// The hand model of a folder read back, as `phalanx model build` makes it.
fn model_of(read: &phalanx_core::hand_capture::HandCapture) -> HandModel {
    HandModel::build(read, &HandBuildOptions::default()).unwrap()
}

/// A grasp whose outer roaming receiver does not move with the digit is refused
/// at the grasp: the pair on the index while the middle grasps.
#[test]
fn a_pair_that_does_not_move_with_the_digit_is_refused_at_the_grasp() {
    use phalanx_session::protocol::hand::co_motion;
    let config = SimConfig::default();
    let plan = HandPlan::new(&[Digit::Index, Digit::Middle], 6).unwrap();
    let all: Vec<Station> = (1..=16).collect();
    let mut live = HandLive::new(HandSubject::random("G", 3), &config, &all);
    let pair = plan.pairs[0];
    let nail = plan.stations.distal_of(Digit::Middle).unwrap();
    for (on, expect_ok) in [(Digit::Middle, true), (Digit::Index, false)] {
        live.set_map(carriers(&plan, &[on]));
        live.set_activity(HandActivity::Grasp(Digit::Middle));
        let frames: Vec<_> = (0..(6.0 * config.rate_hz) as usize)
            .map(|_| live.next_frame())
            .collect();
        let c = co_motion(&frames, plan.stations.dorsum, pair[1], nail).unwrap();
        eprintln!("pair on the {on}: {c:?}");
        assert_eq!(c.check(Digit::Middle, pair[1]).is_ok(), expect_ok, "{c:?}");
    }
}

/// A lab's own plugging: the index and middle on a 16-station unit (one pass,
/// two pairs) with the dorsum, the index's nail, the first pair and the stylus
/// moved. The hand's and each pass's `session.json`, the placement check and
/// the trial follow the plan as changed, and the folder reopens with it.
#[test]
fn a_remapped_plan_is_the_folder_s_stations() {
    use phalanx_core::sample::Segment;
    use phalanx_session::protocol::hand::StationRole;
    let dir = tempfile::tempdir().unwrap();
    let digits = [Digit::Index, Digit::Middle];
    let mut run = Run::new(&digits, 16, dir.path());
    for (role, s) in [
        (StationRole::Dorsum, 16),
        (StationRole::Distal(Digit::Index), 12),
        (
            StationRole::Roaming {
                pair: 0,
                receiver: 0,
            },
            10,
        ),
        (
            StationRole::Roaming {
                pair: 0,
                receiver: 1,
            },
            11,
        ),
        (StationRole::Stylus, 9),
    ] {
        run.p.set_station(role, s).expect("a free station");
    }
    // Onto a station another role has: refused, both named; the plan unchanged.
    let err = run
        .p
        .set_station(StationRole::Distal(Digit::Middle), 12)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "station 12 cannot carry the middle's distal receiver: it carries the index's distal \
         receiver; give the index's distal receiver another station first"
    );
    // The subject or the hand changed: the stations stay.
    let mut setup = run.p.setup().clone();
    setup.subject = "H".into();
    setup.hand = Hand::Left;
    run.p.set_setup(setup.clone()).unwrap();
    setup.hand = Hand::Right;
    run.p.set_setup(setup).unwrap();
    let plan = run.p.plan().unwrap().clone();
    assert_eq!(plan.stations.dorsum, 16);
    assert_eq!(
        plan.stations.distal,
        vec![(Digit::Index, 12), (Digit::Middle, 3)]
    );
    assert_eq!(plan.pairs, vec![[10, 11], [6, 7]]);
    assert_eq!(plan.stations.stylus, Some(9));
    assert_eq!(plan.passes.len(), 1);
    run.live.set_map(carriers(&plan, &plan.passes[0]));

    run.act(HandActivity::Rest, 0.5);
    run.accept().expect("setup passes");
    assert!(matches!(
        run.p.set_station(StationRole::Stylus, 13),
        Err(HandBlocked::SetupFixed)
    ));
    run.act(HandActivity::StylusPivot, 1.0);
    run.start();
    run.run_s(4.0);
    run.accept().expect("the pivot passes");
    run.act(HandActivity::Grasp(Digit::Index), 5.0);
    assert_eq!(run.p.placement(Digit::Index).unwrap().outer, 11);
    run.accept().expect("the pair is on the index");
    run.pass(Digit::Index, &[]);
    run.act(HandActivity::Grasp(Digit::Middle), 5.0);
    assert_eq!(run.p.placement(Digit::Middle).unwrap().outer, 7);
    run.accept().expect("the second pair is on the middle");
    run.pass(Digit::Middle, &[]);
    assert_eq!(run.p.current(), HandStep::Model);
    run.model_and_trial(&plan, 2.0);

    let (read, _) = read_hand(dir.path()).expect("read_hand accepts the folder");
    assert_eq!(read.meta.stations, plan.stations);
    let pass_stations = |d: Digit| {
        let p = read.passes.iter().find(|p| p.digit == d).unwrap();
        let st = &p.capture.meta.stations;
        [
            Segment::Dorsum,
            Segment::Proximal,
            Segment::Middle,
            Segment::Distal,
            Segment::Stylus,
        ]
        .map(|s| st.station(s))
    };
    assert_eq!(
        pass_stations(Digit::Index),
        [Some(16), Some(10), Some(11), Some(12), Some(9)]
    );
    assert_eq!(
        pass_stations(Digit::Middle),
        [Some(16), Some(6), Some(7), Some(3), Some(9)]
    );
    let mut trial: Vec<Station> = read.trials[0].frames[0]
        .samples
        .iter()
        .map(|s| s.station)
        .collect();
    trial.sort_unstable();
    assert_eq!(trial, [3, 12, 16]);
    model_of(&read);

    // Reopened on the same unit: the plan as changed, at the model.
    let resumed = reopen(dir.path(), run.p.setup());
    assert_eq!(resumed.protocol.plan().unwrap(), &plan);
    assert_eq!(
        resumed.protocol.current(),
        HandStep::Model,
        "{}",
        resumed.summary
    );
}

/// The digits changed: the default plan again.
#[test]
fn a_change_of_digits_makes_the_default_plan_again() {
    use phalanx_session::protocol::hand::StationRole;
    let dir = tempfile::tempdir().unwrap();
    let mut run = Run::new(&[Digit::Index, Digit::Middle], 16, dir.path());
    run.p.set_station(StationRole::Dorsum, 16).unwrap();
    let mut setup = run.p.setup().clone();
    setup.digits = vec![Digit::Thumb, Digit::Index, Digit::Middle];
    run.p.set_setup(setup.clone()).unwrap();
    assert_eq!(
        run.p.plan().unwrap(),
        &HandPlan::new(&setup.digits, 16).unwrap()
    );
    assert!(matches!(
        run.p.set_station(StationRole::Distal(Digit::Ring), 14),
        Err(HandBlocked::Plan(_))
    ));
}
