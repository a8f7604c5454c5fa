//! The session thread's handling of a whole-hand session: the user's commands
//! applied to the [`HandProtocol`] (the single-finger buttons mean the same
//! on the current pass), the hand model built on a worker thread, and the
//! setup's digit choice, which starts or ends the hand session.

use crate::device::DeviceKind;
use crate::hand::HandSession;
use crate::live::SessionState;
use crate::session::{Command, Input};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_session::protocol::Step;
use phalanx_session::protocol::hand::{
    HandGates, HandProtocol, HandRecord, HandSetup, HandStep, PassStep,
};
use std::sync::mpsc::Sender;

/// The stations of the unit: the simulated Liberty's 16; a real unit's, the
/// receivers it streams now (those plugged in, the stylus among them).
pub fn unit_stations(l: &SessionState) -> usize {
    match l.device_kind {
        Some(DeviceKind::Liberty) => l.frame.as_ref().map_or(0, |f| f.samples.len()),
        _ => usize::from(crate::device::SIMULATED_HAND_STATIONS),
    }
}

/// The hand's setup from the single-finger session's description and `digits`.
fn setup_of(l: &SessionState, digits: Vec<Digit>) -> HandSetup {
    let meta = l.protocol.meta();
    HandSetup {
        subject: meta.subject.clone(),
        hand: meta.hand,
        digits,
        unit_stations: unit_stations(l),
        rate_hz: meta.rate_hz,
        created: meta.created.clone(),
        device: meta.device.clone(),
    }
}

/// The setup's digit choice: several digits start (or change) the hand
/// session; one is the single-finger session as it has always been.
pub fn set_digits(l: &mut SessionState, digits: Vec<Digit>) -> Result<(), String> {
    if l.protocol.current() != Step::Setup
        || l.hand
            .as_ref()
            .is_some_and(|h| h.protocol.is_done(HandStep::Setup))
    {
        return Err("the digits are chosen in the setup, before it is accepted".into());
    }
    if digits.len() <= 1 {
        l.hand = None;
        return Ok(());
    }
    let setup = setup_of(l, digits);
    if let Some(h) = l.hand.as_mut() {
        h.protocol.set_setup(setup).map_err(|e| e.to_string())
    } else {
        l.hand = Some(HandSession::new(HandProtocol::new(
            setup,
            HandGates::default(),
        )));
        Ok(())
    }
}

/// Applies a command to the hand session.
pub fn apply_hand(
    l: &mut SessionState,
    cmd: &Command,
    inputs_tx: &Sender<Input>,
) -> Result<Vec<HandRecord>, String> {
    let unit = unit_stations(l);
    let Some(h) = l.hand.as_mut() else {
        return Ok(Vec::new());
    };
    let p = &mut h.protocol;
    if *cmd == Command::Start && p.current() == HandStep::Trials {
        h.new_trial();
    }
    let p = &mut h.protocol;
    let out = match cmd {
        Command::Start => p.start(),
        Command::Stop => Ok(p.stop()),
        Command::Capture(label) => p.capture_landmark(label),
        Command::RedoHand(step) => p.redo(*step),
        Command::Next => p.accept(),
        Command::Redo(step) => {
            // A single-finger step of the current pass.
            let pass_step = match step {
                Step::Reference => Some(PassStep::Reference),
                Step::Landmarks => Some(PassStep::Landmarks),
                Step::Grasp => Some(PassStep::Grasp),
                _ => None,
            };
            match (p.current_digit(), pass_step, *step) {
                (_, _, Step::StylusPivot) => p.redo(HandStep::StylusPivot),
                (Some(d), Some(s), _) => p.redo(HandStep::Pass(d, s)),
                _ => return Err(format!("{step} is not a step of this pass")),
            }
        }
        Command::SetSubject(_) | Command::SetHand(_) => {
            let mut setup = p.setup().clone();
            match cmd {
                Command::SetSubject(subject) => setup.subject.clone_from(subject),
                Command::SetHand(hand) => setup.hand = *hand,
                _ => {}
            }
            setup.unit_stations = unit;
            p.set_setup(setup).map(|()| Vec::new())
        }
        Command::BuildModel => {
            if p.current() != HandStep::Model {
                return Err("Build model belongs to the Model step".into());
            }
            if l.building {
                return Ok(Vec::new());
            }
            let Some(capture) = h.protocol.hand_capture() else {
                return Err("no pass recorded".into());
            };
            l.building = true;
            let tx = inputs_tx.clone();
            std::thread::Builder::new()
                .name("model".into())
                .spawn(move || {
                    let result = std::panic::catch_unwind(|| {
                        HandModel::build(&capture, &HandBuildOptions::default())
                    })
                    .map_err(|_| "the model thread stopped".to_owned())
                    .and_then(|built| built.map_err(|e| e.to_string()));
                    let _ = tx.send(Input::HandModel(Box::new(result)));
                })
                .map_err(|e| format!("cannot start the model thread: {e}"))?;
            return Ok(Vec::new());
        }
        Command::SetHandStation(role, station) => p
            .set_station(*role, usize::try_from(*station).unwrap_or(usize::MAX))
            .map(|()| Vec::new()),
        Command::SetStation(..) => {
            return Err(
                "a hand session's stations follow its plan: set them in its station plan".into(),
            );
        }
        // Taken by the session loop whichever session runs (the stream sends
        // every digit's segments: `session::run`).
        Command::SetDigits(_) | Command::Igtl(_) => return Ok(Vec::new()),
    };
    let dropped = matches!(l.hand.as_ref().map(|h| h.protocol.model()), Some(None));
    if dropped && let Some(h) = l.hand.as_mut() {
        h.drop_model();
    }
    out.map_err(|e| e.to_string())
}

/// The hand model built: its report and trackers, its `model.json` text.
pub fn hand_model_built(l: &mut SessionState, result: Result<HandModel, String>) -> Option<String> {
    l.building = false;
    let h = l.hand.as_mut()?;
    let text = if let Ok(model) = &result {
        if let Err(e) = h.take_model(model) {
            l.message = Some(e);
        }
        match model.to_json() {
            Ok(t) => Some(t),
            Err(e) => {
                l.message = Some(format!("model.json: {e}"));
                None
            }
        }
    } else {
        h.drop_model();
        None
    };
    if let Err(e) = h.protocol.set_model(result) {
        l.message = Some(e.to_string());
    }
    text
}
