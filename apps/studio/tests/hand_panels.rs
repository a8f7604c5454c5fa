//! The whole-hand session's panels drawn from hand-built states, with no
//! device, session or recorder thread: the digit choice and station plan of
//! the setup, a pass's prompt with the roaming pair left on the digit before,
//! and the hand model's report per digit. The states are made by walking the
//! hand protocol on the simulated hand's frames in this thread.

// Test code: frame counts of a few seconds at 240 Hz, and unwraps of what the
// test has just made.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::unwrap_used,
    clippy::expect_used
)]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use phalanx_core::capture::SessionMeta;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_core::sample::{Hand, Joint, Station, StationMap};
use phalanx_session::protocol::hand::{
    HandGates, HandPlan, HandProtocol, HandSetup, HandStep, PassStep,
};
use phalanx_session::protocol::{Gates, Phase, Protocol};
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::hand::{HandSession, carriers};
use phalanx_studio::panels::{StudioView, ViewOutput};
use phalanx_studio::session::{Command, Live, SessionState};
use phalanx_synth::SimConfig;
use phalanx_synth::hand::{HandActivity, HandLive, HandSubject};

fn setup(digits: &[Digit], unit: usize) -> HandSetup {
    HandSetup {
        subject: "G".into(),
        hand: Hand::Right,
        digits: digits.to_vec(),
        unit_stations: unit,
        rate_hz: 240.0,
        created: "2026-12-20T10:00:00Z".into(),
        device: "simulated".into(),
    }
}

/// The simulated hand and the protocol fed from it in this thread.
struct Walk {
    p: HandProtocol,
    live: HandLive,
    last: Option<phalanx_core::sample::Frame>,
}

impl Walk {
    fn new(digits: &[Digit], unit: usize) -> Self {
        let plan = HandPlan::new(digits, unit).expect("the unit carries the hand");
        let all: Vec<Station> = (1..=16).collect();
        let mut live = HandLive::new(HandSubject::random("G", 3), &SimConfig::default(), &all);
        live.set_map(carriers(&plan, &plan.passes[0]));
        Self {
            p: HandProtocol::new(setup(digits, unit), HandGates::default()),
            live,
            last: None,
        }
    }

    fn run(&mut self, a: HandActivity, seconds: f64) {
        self.live.set_activity(a);
        for _ in 0..(seconds * 240.0) as usize {
            let f = self.live.next_frame();
            let _ = self.p.push(&f);
            self.last = Some(f);
        }
    }

    fn until_idle(&mut self) {
        for _ in 0..(40.0 * 240.0) as usize {
            if self.p.phase() != Phase::Recording {
                return;
            }
            let f = self.live.next_frame();
            let _ = self.p.push(&f);
            self.last = Some(f);
        }
    }

    /// Setup, pivot and the first digit's whole pass.
    fn first_pass(&mut self, d: Digit) {
        self.run(HandActivity::Rest, 0.5);
        let r = self.p.accept();
        ok(r, "setup");
        self.run(HandActivity::StylusPivot, 1.0);
        let r = self.p.start();
        ok(r, "pivot starts");
        self.run(HandActivity::StylusPivot, 4.0);
        let r = self.p.accept();
        ok(r, "pivot");
        self.run(HandActivity::Grasp(d), 5.0);
        let r = self.p.accept();
        ok(r, "placement");
        self.run(HandActivity::Reference, 1.5);
        let r = self.p.start();
        ok(r, "reference starts");
        self.until_idle();
        let r = self.p.accept();
        ok(r, "reference");
        for slot in [Joint::Tip, Joint::Dip, Joint::Pip, Joint::Mp] {
            let label = d.joint_name(slot);
            self.run(HandActivity::Landmark(d, label.to_owned()), 1.0);
            let r = self.p.capture_landmark(label);
            ok(r, "capture");
            self.until_idle();
        }
        let r = self.p.accept();
        ok(r, "landmarks");
        self.run(HandActivity::Reference, 1.0);
        let r = self.p.start();
        ok(r, "grasp starts");
        self.live.set_activity(HandActivity::Grasp(d));
        self.until_idle();
        let r = self.p.accept();
        ok(r, "grasp");
    }

    /// The drawing's state: the session thread's, with this protocol.
    fn state(self) -> SessionState {
        let meta = SessionMeta {
            subject: "G".into(),
            hand: Hand::Right,
            finger: "index".into(),
            rate_hz: 240.0,
            stations: StationMap::standard(),
            created: "2026-12-20T10:00:00Z".into(),
            device: "simulated".into(),
            device_settings: None,
        };
        let mut s = SessionState::new(
            Protocol::new(meta, Gates::default()),
            "session".into(),
            None,
        );
        s.frame = self.last;
        s.hand = Some(HandSession::new(self.p));
        s
    }
}

/// A step that must pass, or the test stops with why it did not.
fn ok<T>(r: Result<T, phalanx_session::protocol::hand::HandBlocked>, what: &str) {
    if let Err(e) = r {
        panic!("{what}: {e}");
    }
}

fn harness(live: Live) -> Harness<'static, (StudioView, Live, ViewOutput)> {
    let device = DeviceChoice::Simulated {
        subject: "G".into(),
        seed: 3,
        speed: 1.0,
    };
    let view = StudioView::with_ports(&device, "G", Vec::new());
    Harness::builder()
        .with_size(egui::vec2(1400.0, 860.0))
        .build_ui_state(
            |ui, (view, live, out): &mut (StudioView, Live, ViewOutput)| {
                let this = view.window_ui(ui, live);
                if this != ViewOutput::default() {
                    *out = this;
                }
            },
            (view, live, ViewOutput::default()),
        )
}

/// The setup of the whole hand on a 16-station unit: the digit choice with
/// "all five" chosen, the plan's stations row by row, its passes; another
/// choice is a command; on an 8-station unit the whole hand is refused with
/// the reason and the way out.
#[test]
fn the_hand_setup_draws_the_digit_choice_and_the_station_plan() {
    let mut w = Walk::new(&Digit::ALL, 16);
    w.run(HandActivity::Rest, 0.2);
    let mut h = harness(Live::of(&w.state()));
    h.run();
    h.get_by_label("Station plan: 15 of 16 stations, 4 roaming pairs, 2 passes");
    h.get_by_label("dorsum: the back of the hand, all session");
    h.get_by_label("thumb.distal: the thumb's thumbnail, all session");
    h.get_by_label("pass 1: thumb + index + middle + ring · pass 2: little");
    h.get_by_label("roaming: thumb.metacarpal, little.proximal (passes: thumb, then little)");
    h.snapshot("hand_setup");
    h.get_by_label("thumb, index, middle").click();
    h.run();
    assert_eq!(
        h.state().2.commands,
        vec![Command::SetDigits(vec![
            Digit::Thumb,
            Digit::Index,
            Digit::Middle
        ])]
    );

    let w = Walk::new(&Digit::ALL[1..], 8);
    let mut s = w.state();
    if let Some(hs) = s.hand.as_mut() {
        hs.protocol
            .set_setup(setup(&Digit::ALL, 8))
            .expect("the setup is open");
    }
    let mut h = harness(Live::of(&s));
    h.run();
    // As the step's prompt and as the plan's refusal.
    let refusal = "The thumb, index, middle, ring, little need 9 stations (the dorsum, 5 distal \
                   receivers, the roaming pair, the stylus), but this unit has 8: choose fewer \
                   digits (this unit carries at most 4 in one session) or a unit with more stations.";
    assert_eq!(h.query_all_by_label(refusal).count(), 2);
    assert!(h.query_by_label("Station plan").is_none());
}

/// The middle's pass on a 6-station unit (one roaming pair) with the pair
/// left on the index: the prompt says where the receivers go, the placement
/// table names the index, and the refusal is the message.
#[test]
fn a_pass_prompt_shows_the_roaming_pair_left_on_the_digit_before() {
    let mut w = Walk::new(&[Digit::Index, Digit::Middle], 6);
    w.first_pass(Digit::Index);
    assert_eq!(
        w.p.current(),
        HandStep::Pass(Digit::Middle, PassStep::Place)
    );
    w.run(HandActivity::Grasp(Digit::Middle), 5.0);
    let refused = w.p.accept().expect_err("the pair is on the index");
    let mut s = w.state();
    s.message = Some(refused.to_string());
    let mut h = harness(Live::of(&s));
    h.run();
    h.get_by_label("middle: Place the roaming pair");
    h.get_by_label(
        "Move the roaming receivers onto the middle: receiver 4 on the middle's proximal phalanx \
         and receiver 5 on its middle phalanx. Leave the dorsum and the nails where they are. \
         Then bend and straighten the finger twice and press Next: the receivers are checked to \
         sit on the middle and move with it.",
    );
    h.get_by_label("the roaming pair looks to be on the index, not the middle");
    assert!(
        refused
            .to_string()
            .contains("the pair is still on the index"),
        "{refused}"
    );
    h.get_by_label(&refused.to_string());
    h.snapshot("hand_place");
    h.get_by_label("Next").click();
    h.run();
    assert_eq!(h.state().2.commands, vec![Command::Next]);
}

/// The hand model built on the index and middle passes: one report row per
/// digit with its bones and joints by name.
#[test]
fn the_hand_report_draws_a_row_per_digit() {
    let mut w = Walk::new(&[Digit::Index, Digit::Middle], 16);
    w.first_pass(Digit::Index);
    w.run(HandActivity::Grasp(Digit::Middle), 5.0);
    let r = w.p.accept();
    ok(r, "the middle's pair is on it");
    // The middle's pass as the first's, from its reference on.
    w.run(HandActivity::Reference, 1.5);
    let r = w.p.start();
    ok(r, "reference starts");
    w.until_idle();
    let r = w.p.accept();
    ok(r, "reference");
    for label in ["tip", "dip", "pip", "mp"] {
        w.run(HandActivity::Landmark(Digit::Middle, label.to_owned()), 1.0);
        let r = w.p.capture_landmark(label);
        ok(r, "capture");
        w.until_idle();
    }
    let r = w.p.accept();
    ok(r, "landmarks");
    w.run(HandActivity::Reference, 1.0);
    let r = w.p.start();
    ok(r, "grasp starts");
    w.live.set_activity(HandActivity::Grasp(Digit::Middle));
    w.until_idle();
    let r = w.p.accept();
    ok(r, "grasp");
    assert_eq!(w.p.current(), HandStep::Model);
    let model = HandModel::build(
        &w.p.hand_capture().expect("a capture"),
        &HandBuildOptions::default(),
    )
    .expect("index and middle build");
    w.p.set_model(Ok(model.clone())).expect("the model step");
    let mut s = w.state();
    if let Some(hs) = s.hand.as_mut() {
        hs.take_model(&model).expect("the model tracks");
    }
    let mut h = harness(Live::of(&s));
    h.run();
    h.get_by_label("Hand model, per digit");
    for d in ["index", "middle"] {
        assert!(h.query_all_by_label(d).next().is_some(), "a row for {d}");
    }
    let l = &model
        .digit(Digit::Middle)
        .expect("the middle")
        .chain
        .lengths_mm;
    h.get_by_label(&format!(
        "{:.1} / {:.1} / {:.1}",
        l.proximal, l.middle, l.distal
    ));
    h.snapshot("hand_report");
    h.get_by_label("Next").click();
    h.run();
    assert_eq!(h.state().2.commands, vec![Command::Next]);
}
