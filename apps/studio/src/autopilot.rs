//! The autopilot: presses the buttons as a user following the instructions
//! would, while the simulated subject does what each step asks (`--headless`,
//! `--autopilot`, the filmed screenshots).

use crate::hand::HandView;
use crate::session::{Command, Live};
use phalanx_session::protocol::hand::{HandStep, PassStep};
use phalanx_session::protocol::{Phase, Step};

/// Seconds of device time the autopilot lets the simulated subject take to
/// move into place after each change (the subject's transitions last less).
const SETTLE_S: f64 = 1.0;
/// Seconds of stylus swing the autopilot records for the pivot.
const PIVOT_S: f64 = 4.0;
/// Seconds of a trial the autopilot records.
const TRIAL_S: f64 = 3.0;
/// Seconds of the thumb's circumduction: five circles each way at 4 s
/// (HAND.md), and the half second the simulated hand takes to start.
const CIRCUMDUCTION_S: f64 = 41.0;
/// Seconds of the opposition per fingertip (the simulated reach, 2.5 s).
const REACH_S: f64 = 2.5;

/// Presses the buttons as a user following the instructions would, for
/// running the session without a window (`phalanx-studio --headless`): the
/// simulated subject does what each step asks, the autopilot advances the
/// protocol when the step is ready, and tries again when a gate refuses.
#[derive(Debug, Clone, Default)]
pub struct Autopilot {
    /// The state the last decision was in: step, phase, next landmark, trials.
    key: Option<(Step, Phase, Option<&'static str>, usize)>,
    /// The same for a whole-hand session, its step first.
    hand_key: Option<(HandStep, Phase, Option<&'static str>, usize)>,
    /// Device time the state was entered.
    since_t_s: f64,
    /// The command sent in this state, if any.
    sent: Option<Command>,
    /// No decision before a snapshot shows this many commands taken: the one
    /// the autopilot sent last has then acted (or been refused).
    hold_until: u64,
}

impl Autopilot {
    /// The next command, if one is due now, judged on the snapshot `l`;
    /// `sent` is how many commands have been sent to the session thread before
    /// this one would be.
    pub fn next(&mut self, l: &Live, sent: u64) -> Option<Command> {
        let t = l.frame.as_ref()?.t_s;
        if l.commands_taken < self.hold_until || l.building {
            return None;
        }
        if let Some(h) = &l.hand {
            return self.next_hand(l, h, t, sent);
        }
        let p = &l.protocol;
        let key = (p.current(), p.phase(), p.next_landmark(), p.trials().len());
        if self.key != Some(key) {
            self.key = Some(key);
            self.since_t_s = t;
            self.sent = None;
        }
        let elapsed = t - self.since_t_s;
        let settled = elapsed >= SETTLE_S;
        // A command sent in this state that left it unchanged was refused by a
        // gate (the message says why): record the step again.
        let refused = self.sent.is_some();
        let command = match (key.0, key.1) {
            (Step::Setup, _) => settled.then_some(Command::Next),
            (Step::StylusPivot | Step::Grasp, Phase::Idle)
            | (Step::Trials, Phase::Idle | Phase::Recorded) => settled.then_some(Command::Start),
            (Step::StylusPivot, Phase::Recording) => (elapsed >= PIVOT_S).then_some(Command::Next),
            (Step::Reference, Phase::Idle) => {
                let still = p.quality().is_some_and(|q| q.passes());
                (settled && still).then_some(Command::Start)
            }
            (Step::StylusPivot | Step::Reference | Step::Grasp, Phase::Recorded) => {
                Some(if refused {
                    Command::Start
                } else {
                    Command::Next
                })
            }
            (Step::Reference | Step::Grasp | Step::Landmarks, Phase::Recording) => None,
            (Step::Landmarks, _) => match p.next_landmark() {
                Some(label) => settled.then_some(Command::Capture(label)),
                None if refused => Some(Command::Redo(Step::Landmarks)),
                None => Some(Command::Next),
            },
            (Step::Model, _) => match p.model() {
                None => Some(Command::BuildModel),
                Some(Ok(_)) => Some(Command::Next),
                Some(Err(_)) => None,
            },
            (Step::Trials, Phase::Recording) => (elapsed >= TRIAL_S).then_some(Command::Stop),
        };
        if let Some(c) = &command {
            self.sent = Some(c.clone());
            self.hold_until = sent + 1;
        }
        command
    }

    /// The next command of a whole-hand session: the pass steps as the single
    /// finger's; the placement, the thumb's motions, the hand model and the
    /// hand's trials as their prompts say.
    fn next_hand(&mut self, l: &Live, h: &HandView, t: f64, sent: u64) -> Option<Command> {
        let p = &l.protocol;
        let landmark = match h.current {
            HandStep::Pass(_, PassStep::Landmarks) => p.next_landmark(),
            _ => None,
        };
        let key = (h.current, h.phase, landmark, h.trials.len());
        if self.hand_key != Some(key) {
            self.hand_key = Some(key);
            self.since_t_s = t;
            self.sent = None;
        }
        let elapsed = t - self.since_t_s;
        let settled = elapsed >= SETTLE_S;
        let refused = self.sent.is_some();
        let fingers = h
            .plan
            .as_ref()
            .map_or(0, |p| p.digits.iter().filter(|d| !d.is_thumb()).count());
        let command = match (h.current, h.phase) {
            (HandStep::Setup, _) => settled.then_some(Command::Next),
            // A refused placement is tried again once the hand has settled anew.
            (HandStep::Pass(_, PassStep::Place), _) => {
                if refused && settled {
                    self.since_t_s = t;
                }
                settled.then_some(Command::Next)
            }
            (
                HandStep::StylusPivot
                | HandStep::Pass(_, PassStep::Grasp | PassStep::Circumduction | PassStep::Opposition),
                Phase::Idle,
            )
            | (HandStep::Trials, Phase::Idle | Phase::Recorded) => {
                settled.then_some(Command::Start)
            }
            (HandStep::StylusPivot, Phase::Recording) => {
                (elapsed >= PIVOT_S).then_some(Command::Next)
            }
            (HandStep::Pass(_, PassStep::Circumduction), Phase::Recording) => {
                (elapsed >= CIRCUMDUCTION_S).then_some(Command::Stop)
            }
            (HandStep::Pass(_, PassStep::Opposition), Phase::Recording) => {
                (elapsed >= REACH_S * fingers as f64 + 1.0).then_some(Command::Stop)
            }
            (HandStep::Pass(_, PassStep::Reference), Phase::Idle) => {
                let still = p.quality().is_some_and(|q| q.passes());
                (settled && still).then_some(Command::Start)
            }
            (
                HandStep::StylusPivot
                | HandStep::Pass(
                    _,
                    PassStep::Reference
                    | PassStep::Grasp
                    | PassStep::Circumduction
                    | PassStep::Opposition,
                ),
                Phase::Recorded,
            ) => Some(if refused {
                Command::Start
            } else {
                Command::Next
            }),
            (
                HandStep::Pass(_, PassStep::Reference | PassStep::Grasp | PassStep::Landmarks),
                Phase::Recording,
            ) => None,
            (HandStep::Pass(d, PassStep::Landmarks), _) => match landmark {
                Some(label) => settled.then_some(Command::Capture(label)),
                None if refused => Some(Command::RedoHand(HandStep::Pass(d, PassStep::Landmarks))),
                None => Some(Command::Next),
            },
            (HandStep::Model, _) => match &h.model {
                None => Some(Command::BuildModel),
                Some(Ok(())) => Some(Command::Next),
                Some(Err(_)) => None,
            },
            (HandStep::Trials, Phase::Recording) => (elapsed >= TRIAL_S).then_some(Command::Stop),
        };
        if let Some(c) = &command {
            self.sent = Some(c.clone());
            self.hold_until = sent + 1;
        }
        command
    }
}
