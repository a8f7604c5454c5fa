//! The guided session of a whole hand (HAND.md; FORMATS.md, "The session folder
//! of a hand") as a state machine over the single-digit [`Protocol`]:
//!
//! setup (the digits, the station plan, the unit's budget) → stylus pivot →
//! for each digit: place the roaming pair (checked: it must sit on that digit)
//! → reference posture → landmarks (a finger's `tip`, `dip`, `pip`, `mp`; the
//! thumb's `tip`, `ip`, `mp`, `cmc`) → grasp (ten cycles; the pair checked to
//! move with the digit) → the thumb's circumduction and opposition → the hand
//! model → trials from the six staying receivers (`six_receiver`, `pinch`).
//!
//! Each digit's pass is a [`Protocol`] of its own whose records go to the
//! digit's pass folder ([`HandRecord::Pass`]), so that every pass folder is a
//! single-digit session folder written as the single-finger session writes
//! one: streamed, kept under `.partial` until accepted, reopened where it
//! stopped ([`reopen_hand`]). The stylus pivot is recorded once, in the first
//! pass, and written again into every later pass folder when its pass begins.

mod folder;
mod placement;
mod plan;
mod resume;

pub use folder::HandFolderWriter;
pub use placement::{
    CO_MOTION_MIN_TRAVEL_MM, CO_MOTION_MM, CoMotion, Placement, co_motion, outer_reach_mm,
    pair_reach_mm, placement,
};
pub use plan::{HandPlan, PlanError, StationRole, stations_needed};
pub use resume::{HandResumed, reopen_hand};

use super::{Blocked, Gates, Phase, Protocol, Quality, Record, RecordingFile, Step};
use phalanx_core::capture::{SessionMeta, Trial};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{DigitPass, HandCapture, HandMeta, HandModel};
use phalanx_core::pose::angle_between;
use phalanx_core::sample::{Frame, Hand, Segment, Station};
use std::collections::{BTreeMap, VecDeque};
use std::fmt;

/// The thumb pass's circumduction recording (`circumduction.csv`).
pub const CIRCUMDUCTION: &str = "circumduction";
/// The thumb pass's opposition recording (`opposition.csv`).
pub const OPPOSITION: &str = "opposition";
/// The hand's free-motion trial from the six staying receivers.
pub const SIX_RECEIVER: &str = "six_receiver";
/// The hand's pinch trial (the thumb tip on each fingertip in turn).
pub const PINCH: &str = "pinch";

/// A step of one digit's pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PassStep {
    /// The roaming pair moved onto the digit, and checked there.
    Place,
    /// The reference posture.
    Reference,
    /// The digit's four landmarks.
    Landmarks,
    /// Ten grasps.
    Grasp,
    /// The thumb circling, five circles each way.
    Circumduction,
    /// The thumb tip on each fingertip in turn.
    Opposition,
}

impl PassStep {
    /// The single-digit step it is, for the steps a pass's [`Protocol`] runs.
    pub fn step(self) -> Option<Step> {
        match self {
            PassStep::Reference => Some(Step::Reference),
            PassStep::Landmarks => Some(Step::Landmarks),
            PassStep::Grasp => Some(Step::Grasp),
            PassStep::Place | PassStep::Circumduction | PassStep::Opposition => None,
        }
    }

    /// The title as the user reads it.
    pub fn title(self) -> &'static str {
        match self {
            PassStep::Place => "Place the roaming pair",
            PassStep::Reference => "Reference posture",
            PassStep::Landmarks => "Landmarks",
            PassStep::Grasp => "Grasp",
            PassStep::Circumduction => "Circumduction",
            PassStep::Opposition => "Opposition",
        }
    }
}

/// A step of the hand's session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum HandStep {
    /// The digits, the station plan, every receiver seen.
    Setup,
    /// The stylus pivot, once for the session.
    StylusPivot,
    /// One step of a digit's pass.
    Pass(Digit, PassStep),
    /// The hand model (every digit).
    Model,
    /// The hand's trials.
    Trials,
}

impl fmt::Display for HandStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HandStep::Setup => f.write_str("Setup"),
            HandStep::StylusPivot => f.write_str("Stylus pivot"),
            HandStep::Pass(d, s) => write!(f, "{d}: {}", s.title()),
            HandStep::Model => f.write_str("Hand model"),
            HandStep::Trials => f.write_str("Trials"),
        }
    }
}

/// Why a hand step does not pass; every message says what to do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HandBlocked {
    /// A gate of the single-digit protocol, in a pass (or the pivot).
    #[error("{0}")]
    Step(#[from] Blocked),
    /// The plan cannot be made (no digit, too few stations).
    #[error("{0}")]
    Plan(#[from] PlanError),
    /// The roaming pair is not on the digit named.
    #[error(
        "the roaming receivers are not on the {digit}: {why}; move them onto the {digit}'s {} and {}",
        .digit.roaming_stations()[0], .digit.roaming_stations()[1]
    )]
    Misplaced {
        /// The digit of the pass.
        digit: Digit,
        /// What was measured.
        why: String,
    },
    /// The digit has not bent while its pair was checked.
    #[error(
        "bend and straighten the {digit} twice, so that its roaming receivers can be seen to move \
         with it, then press Next"
    )]
    Bend {
        /// The digit of the pass.
        digit: Digit,
    },
    /// A thumb motion that is too short or too small.
    #[error("{what}: press Start and do it again")]
    Motion {
        /// What is wrong.
        what: String,
    },
    /// The action belongs to another step.
    #[error("{action} belongs to another step; the current step is {current}")]
    NotCurrent {
        /// What was asked.
        action: &'static str,
        /// The current step.
        current: HandStep,
    },
    /// A step asked for before the ones it follows are done.
    #[error("{step} waits for {waits_for}")]
    Waiting {
        /// The step asked for.
        step: HandStep,
        /// The first step before it not done.
        waits_for: HandStep,
    },
    /// Nothing recorded yet.
    #[error("nothing recorded yet for {step}: press Start")]
    NothingRecorded {
        /// The step.
        step: HandStep,
    },
    /// A recording is under way.
    #[error("{step} is still recording: press Stop first")]
    StillRecording {
        /// The step.
        step: HandStep,
    },
    /// Receivers of the plan not in the latest frame.
    #[error("receivers not seen: {}; check their cables and that the unit streams them", list(.stations))]
    NotSeen {
        /// The stations.
        stations: Vec<Station>,
    },
    /// The setup is fixed once the session has begun.
    #[error(
        "the digits and stations are fixed once the session has begun (its session.json is written)"
    )]
    SetupFixed,
    /// The hand model is not built, or failed.
    #[error("the hand model {0}")]
    Model(String),
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or_else(String::new, |f| f.to_uppercase().chain(c).collect())
}

fn list(stations: &[Station]) -> String {
    stations
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// What to write, and where: the hand's own `session.json`, a record of a pass
/// folder, or a record of the hand folder itself (its `trials/`).
#[derive(Debug, Clone, PartialEq)]
pub enum HandRecord {
    /// The hand's `session.json`, written when the setup is accepted.
    Meta(HandMeta),
    /// A record of the digit's pass folder (`<digit>/`).
    Pass(Digit, Record),
    /// A record of the hand folder (`trials/`).
    Hand(Record),
}

/// The least a thumb motion asks for; see [`HandGates::default`].
#[derive(Debug, Clone, PartialEq)]
pub struct HandGates {
    /// The single-digit gates of every pass.
    pub pass: Gates,
    /// The least circumduction, seconds.
    pub circumduction_min_s: f64,
    /// The least swing of the metacarpal relative to the dorsum over the
    /// circumduction, degrees.
    pub circumduction_min_swing_deg: f64,
    /// The least opposition per fingertip, seconds.
    pub opposition_per_finger_s: f64,
    /// How near the thumb's nail receiver must come to each fingertip's, mm.
    pub opposition_reach_mm: f64,
    /// The window of frames the placement check looks at, seconds: two bends
    /// of the digit at the grasp's two-second tempo.
    pub placement_window_s: f64,
}

impl Default for HandGates {
    /// Circumduction: five circles each way at 4 s a circle (HAND.md) is 40 s;
    /// 90 % of it, 36 s, lets a subject end a little early. The CMC's ranges
    /// (Chang & Pollard 2008: 76° flexion-extension, 43° abduction-adduction)
    /// circled even at a third of their extent swing the metacarpal more than
    /// 20°. Opposition: 2.5 s a fingertip (the simulator's reach), 2 s of it at
    /// the least. The thumbnail and a fingernail at a pad-to-pad pinch are two
    /// distal phalanges' thickness apart (about 12-15 mm each with the pads)
    /// plus the receivers' half-heights: under 40 mm; 45 mm leaves room for a
    /// larger hand. Placement: the last 4 s, two bends at the grasp's tempo.
    fn default() -> Self {
        Self {
            pass: Gates::default(),
            circumduction_min_s: 36.0,
            circumduction_min_swing_deg: 20.0,
            opposition_per_finger_s: 2.0,
            opposition_reach_mm: 45.0,
            placement_window_s: 4.0,
        }
    }
}

/// The description the setup edits: who, which hand, which digits, the unit's
/// stations.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSetup {
    /// Subject identifier.
    pub subject: String,
    /// Which hand.
    pub hand: Hand,
    /// The digits asked for.
    pub digits: Vec<Digit>,
    /// The unit's stations (a Liberty: 4, 8 or 16).
    pub unit_stations: usize,
    /// The device's rate, Hz.
    pub rate_hz: f64,
    /// When the session was created (RFC 3339).
    pub created: String,
    /// `simulated`, or the device's name.
    pub device: String,
}

/// A hand-level recording under way (a thumb motion or a trial).
#[derive(Debug, Clone)]
struct HandActive {
    /// Whose folder: the thumb's pass, or the hand's (trials).
    folder: Option<Digit>,
    file: RecordingFile,
    start_t_s: Option<f64>,
    /// A thumb motion's frames, for its gate (a trial, which has none, keeps
    /// only its count: an hour's trial is not held in memory).
    frames: Vec<Frame>,
    /// Frames recorded.
    count: usize,
    /// The stations written.
    keep: Vec<Station>,
}

/// The guided session of a hand: see the module documentation.
#[derive(Debug, Clone)]
pub struct HandProtocol {
    setup: HandSetup,
    plan: Result<HandPlan, PlanError>,
    gates: HandGates,
    setup_done: bool,
    current: HandStep,
    passes: BTreeMap<Digit, Protocol>,
    placed: BTreeMap<Digit, bool>,
    /// The thumb's motions accepted, with their frames (full frames: the
    /// opposition gate needs every nail).
    extras: BTreeMap<PassStep, Vec<Frame>>,
    extras_done: BTreeMap<PassStep, bool>,
    active: Option<HandActive>,
    recent: VecDeque<Frame>,
    last_t_s: Option<f64>,
    model: Option<Result<HandModel, String>>,
    model_accepted: bool,
    trials: Vec<String>,
}

/// `frame` with only the `keep` stations.
fn only(frame: &Frame, keep: &[Station]) -> Frame {
    let mut f = frame.clone();
    f.samples.retain(|s| keep.contains(&s.station));
    f
}

impl HandProtocol {
    /// A hand session at its setup.
    pub fn new(setup: HandSetup, gates: HandGates) -> Self {
        let plan = HandPlan::new(&setup.digits, setup.unit_stations);
        Self {
            setup,
            plan,
            gates,
            setup_done: false,
            current: HandStep::Setup,
            passes: BTreeMap::new(),
            placed: BTreeMap::new(),
            extras: BTreeMap::new(),
            extras_done: BTreeMap::new(),
            active: None,
            recent: VecDeque::new(),
            last_t_s: None,
            model: None,
            model_accepted: false,
            trials: Vec::new(),
        }
    }

    /// What the setup says.
    pub fn setup(&self) -> &HandSetup {
        &self.setup
    }

    /// The station plan, or why there is none.
    pub fn plan(&self) -> Result<&HandPlan, &PlanError> {
        self.plan.as_ref()
    }

    /// The gates in force.
    pub fn gates(&self) -> &HandGates {
        &self.gates
    }

    /// The hand's description for its `session.json` (once a plan exists).
    pub fn hand_meta(&self) -> Option<HandMeta> {
        let plan = self.plan.as_ref().ok()?;
        Some(HandMeta {
            subject: self.setup.subject.clone(),
            hand: self.setup.hand,
            digits: plan.digits.clone(),
            stations: plan.stations.clone(),
            created: self.setup.created.clone(),
            device: self.setup.device.clone(),
        })
    }

    /// Changes the setup (digits, subject, hand, unit): only before it is
    /// accepted. The plan's stations (as [`Self::set_station`] left them) are
    /// kept while the digits and the unit's stations stay; a change of either
    /// makes the default plan again.
    pub fn set_setup(&mut self, setup: HandSetup) -> Result<(), HandBlocked> {
        if self.setup_done {
            return Err(HandBlocked::SetupFixed);
        }
        let plan = HandPlan::new(&setup.digits, setup.unit_stations);
        let same = match (&plan, &self.plan) {
            (Ok(new), Ok(old)) => {
                new.digits == old.digits && new.unit_stations == old.unit_stations
            }
            _ => false,
        };
        if !same {
            self.plan = plan;
        }
        self.setup = setup;
        Ok(())
    }

    /// Puts a role of the plan on another station (a lab plugs its receivers
    /// where it likes): only in the setup, on one of the unit's stations, and
    /// not on one another role has. Every use of the plan follows: the hand's
    /// and each pass's `session.json`, the placement check, the recordings.
    pub fn set_station(&mut self, role: StationRole, station: usize) -> Result<(), HandBlocked> {
        if self.setup_done {
            return Err(HandBlocked::SetupFixed);
        }
        match self.plan.as_mut() {
            Ok(plan) => Ok(plan.set_station(role, station)?),
            Err(e) => Err(HandBlocked::Plan(e.clone())),
        }
    }

    /// The digits of the plan (none while it cannot be made).
    pub fn digits(&self) -> Vec<Digit> {
        self.plan
            .as_ref()
            .map(|p| p.digits.clone())
            .unwrap_or_default()
    }

    /// Every step, in order.
    pub fn steps(&self) -> Vec<HandStep> {
        let digits = self.digits();
        let fingers = digits.iter().any(|d| !d.is_thumb());
        let mut steps = vec![HandStep::Setup, HandStep::StylusPivot];
        for &d in &digits {
            for s in [
                PassStep::Place,
                PassStep::Reference,
                PassStep::Landmarks,
                PassStep::Grasp,
            ] {
                steps.push(HandStep::Pass(d, s));
            }
            if d.is_thumb() {
                steps.push(HandStep::Pass(d, PassStep::Circumduction));
                if fingers {
                    steps.push(HandStep::Pass(d, PassStep::Opposition));
                }
            }
        }
        steps.extend([HandStep::Model, HandStep::Trials]);
        steps
    }

    /// The step the user is on.
    pub fn current(&self) -> HandStep {
        self.current
    }

    /// The digit whose pass is under way (the first pass's during the pivot).
    pub fn current_digit(&self) -> Option<Digit> {
        match self.current {
            HandStep::Pass(d, _) => Some(d),
            HandStep::StylusPivot => self.digits().first().copied(),
            _ => None,
        }
    }

    /// A digit's pass protocol, once its pass has begun.
    pub fn pass(&self, digit: Digit) -> Option<&Protocol> {
        self.passes.get(&digit)
    }

    /// The single-digit protocol of the current step (the pivot's is the first
    /// pass's): what the single-finger panels draw.
    pub fn current_pass(&self) -> Option<&Protocol> {
        self.passes.get(&self.current_digit()?)
    }

    /// Whether a step is done.
    pub fn is_done(&self, step: HandStep) -> bool {
        match step {
            HandStep::Setup => self.setup_done,
            HandStep::StylusPivot => self
                .digits()
                .first()
                .and_then(|d| self.passes.get(d))
                .is_some_and(|p| p.is_done(Step::StylusPivot)),
            HandStep::Pass(d, PassStep::Place) => self.placed.get(&d).copied().unwrap_or(false),
            HandStep::Pass(d, s @ (PassStep::Circumduction | PassStep::Opposition)) => {
                d.is_thumb() && self.extras_done.get(&s).copied().unwrap_or(false)
            }
            HandStep::Pass(d, s) => match (self.passes.get(&d), s.step()) {
                (Some(p), Some(step)) => p.is_done(step),
                _ => false,
            },
            HandStep::Model => self.model_accepted,
            HandStep::Trials => false,
        }
    }

    /// The first step before `step` not done, if any.
    fn waits_for(&self, step: HandStep) -> Option<HandStep> {
        self.steps()
            .into_iter()
            .take_while(|&s| s != step)
            .find(|&s| !self.is_done(s))
    }

    /// The current step becomes the first not done; a pass is begun when one
    /// of its steps becomes current.
    fn advance(&mut self) -> Vec<HandRecord> {
        self.current = self
            .steps()
            .into_iter()
            .find(|&s| !self.is_done(s))
            .unwrap_or(HandStep::Trials);
        let mut out = Vec::new();
        if let HandStep::Pass(d, _) = self.current {
            out.extend(self.begin_pass(d));
        }
        out
    }

    /// The protocol of `digit`'s pass made (if not yet), with the hand's stations.
    fn begin_pass(&mut self, digit: Digit) -> Vec<HandRecord> {
        if self.passes.contains_key(&digit) {
            return Vec::new();
        }
        let Some(stations) = self.plan.as_ref().ok().and_then(|p| p.pass_map(digit)) else {
            return Vec::new();
        };
        let meta = SessionMeta {
            subject: self.setup.subject.clone(),
            hand: self.setup.hand,
            finger: digit.name().to_owned(),
            rate_hz: self.setup.rate_hz,
            stations,
            created: self.setup.created.clone(),
            device: self.setup.device.clone(),
            device_settings: None,
        };
        self.passes
            .insert(digit, Protocol::new(meta, self.gates.pass.clone()));
        Vec::new()
    }

    /// The stations a pass folder records.
    fn pass_stations(&self, digit: Digit) -> Vec<Station> {
        self.passes
            .get(&digit)
            .map(|p| p.meta().stations.stations().collect())
            .unwrap_or_default()
    }

    /// Where the current step's recording is.
    pub fn phase(&self) -> Phase {
        if self.active.is_some() {
            return Phase::Recording;
        }
        match self.current {
            HandStep::StylusPivot
            | HandStep::Pass(_, PassStep::Reference | PassStep::Landmarks | PassStep::Grasp) => {
                self.current_pass().map_or(Phase::Idle, Protocol::phase)
            }
            HandStep::Pass(_, s @ (PassStep::Circumduction | PassStep::Opposition)) => {
                if self.extras.contains_key(&s) {
                    Phase::Recorded
                } else {
                    Phase::Idle
                }
            }
            HandStep::Model if self.model.is_some() => Phase::Recorded,
            _ => Phase::Idle,
        }
    }

    /// Frames of the hand-level recording under way.
    pub fn recording_frames(&self) -> usize {
        self.active.as_ref().map_or(0, |a| a.count)
    }

    /// Where the roaming pair of `digit` is, from the placement window's frames.
    pub fn placement(&self, digit: Digit) -> Option<Placement> {
        let plan = self.plan.as_ref().ok()?;
        let pair = plan.pair_of(digit)?;
        let window: Vec<&Frame> = self.window().collect();
        placement(&window, digit, pair, &plan.stations)
    }

    fn window(&self) -> impl Iterator<Item = &Frame> {
        let now = self.last_t_s.unwrap_or(0.0);
        let w = self.gates.placement_window_s;
        self.recent.iter().filter(move |f| now - f.t_s <= w)
    }

    /// The current step's live figure.
    pub fn quality(&self) -> Option<Quality> {
        match self.current {
            HandStep::Pass(d, PassStep::Place) => {
                let mm = self.placement(d)?.to_own_nail_mm()?;
                Some(Quality {
                    name: "outer roaming receiver to the nail",
                    value: mm,
                    unit: "mm",
                    limit: outer_reach_mm(d),
                    lower_is_better: true,
                })
            }
            HandStep::Pass(_, PassStep::Circumduction) => Some(Quality {
                name: "circumduction",
                value: self.active_or_kept_s(PassStep::Circumduction),
                unit: "s",
                limit: self.gates.circumduction_min_s,
                lower_is_better: false,
            }),
            HandStep::Pass(_, PassStep::Opposition) => {
                let frames = self.active_or_kept(PassStep::Opposition);
                let worst = self
                    .opposition_gaps(frames)
                    .into_iter()
                    .map(|(_, g)| g)
                    .reduce(f64::max)?;
                Some(Quality {
                    name: "farthest fingertip from the thumb's",
                    value: worst,
                    unit: "mm",
                    limit: self.gates.opposition_reach_mm,
                    lower_is_better: true,
                })
            }
            HandStep::Setup => {
                let plan = self.plan.as_ref().ok()?;
                let seen = plan
                    .staying()
                    .into_iter()
                    .chain(plan.stations.stylus)
                    .chain(plan.pairs.iter().flatten().copied())
                    .filter(|s| self.recent.back().is_some_and(|f| f.pose(*s).is_some()))
                    .count();
                Some(Quality {
                    name: "receivers seen",
                    value: seen as f64,
                    unit: "receivers",
                    limit: plan.stations_used() as f64,
                    lower_is_better: false,
                })
            }
            _ => self.current_pass().and_then(Protocol::quality),
        }
    }

    fn active_or_kept(&self, step: PassStep) -> &[Frame] {
        match &self.active {
            Some(a) if a.folder.is_some() => &a.frames,
            _ => self.extras.get(&step).map_or(&[], Vec::as_slice),
        }
    }

    fn active_or_kept_s(&self, step: PassStep) -> f64 {
        let f = self.active_or_kept(step);
        match (f.first(), f.last()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        }
    }

    /// Takes one device frame: the live figures, and while a step records, the
    /// frame to write (each pass folder gets only its own stations).
    pub fn push(&mut self, frame: &Frame) -> Vec<HandRecord> {
        if self.last_t_s.is_some_and(|t| frame.t_s < t) {
            self.recent.clear();
        }
        self.last_t_s = Some(frame.t_s);
        self.recent.push_back(frame.clone());
        let keep_s = self.gates.placement_window_s.max(0.1);
        while self
            .recent
            .front()
            .is_some_and(|f| frame.t_s - f.t_s > keep_s)
        {
            self.recent.pop_front();
        }
        let mut out = Vec::new();
        if let Some(a) = self.active.as_mut() {
            let start = *a.start_t_s.get_or_insert(frame.t_s);
            a.count += 1;
            if a.folder.is_some() {
                a.frames.push(frame.clone());
            }
            let mut f = only(frame, &a.keep);
            f.t_s -= start;
            for s in &mut f.samples {
                s.t_s = f.t_s;
            }
            let record = Record::Frame {
                file: a.file.clone(),
                label: None,
                frame: f,
            };
            out.push(match a.folder {
                Some(d) => HandRecord::Pass(d, record),
                None => HandRecord::Hand(record),
            });
            return out;
        }
        if let Some(d) = self.current_digit() {
            let keep = self.pass_stations(d);
            if let Some(p) = self.passes.get_mut(&d) {
                out.extend(
                    p.push(&only(frame, &keep))
                        .into_iter()
                        .map(|r| HandRecord::Pass(d, r)),
                );
            }
        }
        out
    }

    fn pass_mut(&mut self, digit: Digit) -> Result<&mut Protocol, HandBlocked> {
        let current = self.current;
        self.passes.get_mut(&digit).ok_or(HandBlocked::NotCurrent {
            action: "this",
            current,
        })
    }

    /// Starts the current step's recording (the pivot, the reference, the
    /// grasp, a thumb motion, a trial).
    pub fn start(&mut self) -> Result<Vec<HandRecord>, HandBlocked> {
        let current = self.current;
        match current {
            HandStep::StylusPivot | HandStep::Pass(_, PassStep::Reference | PassStep::Grasp) => {
                let d = self.current_digit().ok_or(HandBlocked::NotCurrent {
                    action: "Start",
                    current,
                })?;
                let r = self.pass_mut(d)?.start()?;
                Ok(r.into_iter().map(|r| HandRecord::Pass(d, r)).collect())
            }
            HandStep::Pass(d, s @ (PassStep::Circumduction | PassStep::Opposition)) => {
                let name = if s == PassStep::Circumduction {
                    CIRCUMDUCTION
                } else {
                    OPPOSITION
                };
                self.extras.remove(&s);
                let file = RecordingFile::Named(name.to_owned());
                self.active = Some(HandActive {
                    folder: Some(d),
                    file: file.clone(),
                    start_t_s: None,
                    frames: Vec::new(),
                    count: 0,
                    keep: self.pass_stations(d),
                });
                Ok(vec![HandRecord::Pass(d, Record::Begin(file))])
            }
            HandStep::Trials => {
                if self.active.is_some() {
                    return Err(HandBlocked::StillRecording { step: current });
                }
                let file = RecordingFile::Trial(self.next_trial_name());
                let keep = self
                    .plan
                    .as_ref()
                    .map(HandPlan::staying)
                    .unwrap_or_default();
                self.active = Some(HandActive {
                    folder: None,
                    file: file.clone(),
                    start_t_s: None,
                    frames: Vec::new(),
                    count: 0,
                    keep,
                });
                Ok(vec![HandRecord::Hand(Record::Begin(file))])
            }
            _ => Err(HandBlocked::NotCurrent {
                action: "Start",
                current,
            }),
        }
    }

    /// Stops the current recording; a trial is finished into place.
    pub fn stop(&mut self) -> Vec<HandRecord> {
        if let Some(a) = self.active.take() {
            return match (a.folder, a.file) {
                (None, RecordingFile::Trial(name)) => {
                    self.trials.push(name.clone());
                    vec![HandRecord::Hand(Record::Finish(RecordingFile::Trial(name)))]
                }
                (Some(_), RecordingFile::Named(name)) => {
                    let step = if name == CIRCUMDUCTION {
                        PassStep::Circumduction
                    } else {
                        PassStep::Opposition
                    };
                    self.extras.insert(step, a.frames);
                    Vec::new()
                }
                _ => Vec::new(),
            };
        }
        match self.current_digit() {
            Some(d) => self
                .passes
                .get_mut(&d)
                .map(|p| {
                    p.stop()
                        .into_iter()
                        .map(|r| HandRecord::Pass(d, r))
                        .collect()
                })
                .unwrap_or_default(),
            None => Vec::new(),
        }
    }

    /// Captures a landmark of the current pass (the digit's own label).
    pub fn capture_landmark(&mut self, label: &str) -> Result<Vec<HandRecord>, HandBlocked> {
        let current = self.current;
        let HandStep::Pass(d, PassStep::Landmarks) = current else {
            return Err(HandBlocked::NotCurrent {
                action: "Capture",
                current,
            });
        };
        let r = self.pass_mut(d)?.capture_landmark(label)?;
        Ok(r.into_iter().map(|r| HandRecord::Pass(d, r)).collect())
    }

    /// Checks the current step's gate; when it passes, the step is done, its
    /// file finished into place and the next step not done becomes current.
    pub fn accept(&mut self) -> Result<Vec<HandRecord>, HandBlocked> {
        let current = self.current;
        if self.active.is_some() {
            return Err(HandBlocked::StillRecording { step: current });
        }
        let mut out = Vec::new();
        match current {
            HandStep::Setup => {
                let plan = self.plan.clone()?;
                let meta = self
                    .hand_meta()
                    .ok_or(HandBlocked::Plan(PlanError::NoDigits))?;
                let last = self.recent.back().cloned();
                let unseen: Vec<Station> = plan
                    .staying()
                    .into_iter()
                    .chain(plan.stations.stylus)
                    .chain(plan.pairs.iter().flatten().copied())
                    .filter(|s| last.as_ref().is_none_or(|f| f.pose(*s).is_none()))
                    .collect();
                if last.is_none() {
                    return Err(HandBlocked::Step(Blocked::NoFrames));
                }
                if !unseen.is_empty() {
                    return Err(HandBlocked::NotSeen { stations: unseen });
                }
                let first = plan.digits[0];
                self.begin_pass(first);
                let keep = self.pass_stations(first);
                let p = self.pass_mut(first)?;
                if let Some(f) = last {
                    let _ = p.push(&only(&f, &keep));
                }
                let r = p.accept()?;
                out.push(HandRecord::Meta(meta));
                out.extend(r.into_iter().map(|r| HandRecord::Pass(first, r)));
                self.setup_done = true;
            }
            HandStep::StylusPivot => {
                let d = self.digits()[0];
                let r = self.pass_mut(d)?.accept()?;
                out.extend(r.into_iter().map(|r| HandRecord::Pass(d, r)));
            }
            HandStep::Pass(d, PassStep::Place) => {
                let placement = self.placement(d).ok_or(HandBlocked::Misplaced {
                    digit: d,
                    why: "its roaming receivers are not seen".to_owned(),
                })?;
                placement.check()?;
                out.extend(self.set_up_pass(d)?);
                self.placed.insert(d, true);
            }
            HandStep::Pass(d, PassStep::Grasp) => {
                self.check_co_motion(d)?;
                let r = self.pass_mut(d)?.accept()?;
                out.extend(r.into_iter().map(|r| HandRecord::Pass(d, r)));
            }
            HandStep::Pass(d, s @ (PassStep::Circumduction | PassStep::Opposition)) => {
                let frames = self
                    .extras
                    .get(&s)
                    .ok_or(HandBlocked::NothingRecorded { step: current })?;
                let name = if s == PassStep::Circumduction {
                    self.check_circumduction(d, frames)?;
                    CIRCUMDUCTION
                } else {
                    self.check_opposition(frames)?;
                    OPPOSITION
                };
                out.push(HandRecord::Pass(
                    d,
                    Record::Finish(RecordingFile::Named(name.to_owned())),
                ));
                self.extras_done.insert(s, true);
            }
            HandStep::Pass(d, s) => {
                let _ = s;
                let r = self.pass_mut(d)?.accept()?;
                out.extend(r.into_iter().map(|r| HandRecord::Pass(d, r)));
            }
            HandStep::Model => match &self.model {
                Some(Ok(_)) => self.model_accepted = true,
                Some(Err(e)) => return Err(HandBlocked::Model(format!("could not be built: {e}"))),
                None => {
                    return Err(HandBlocked::Model(
                        "is not built yet: press Build model".to_owned(),
                    ));
                }
            },
            HandStep::Trials => return Ok(out),
        }
        out.extend(self.advance());
        Ok(out)
    }

    /// The pass's own setup accepted (its `session.json`) and, for every pass
    /// but the first, the session's stylus pivot written into its folder.
    fn set_up_pass(&mut self, d: Digit) -> Result<Vec<HandRecord>, HandBlocked> {
        let mut out = Vec::new();
        let first = self.digits()[0];
        let pivot: Vec<Frame> = if d == first {
            Vec::new()
        } else {
            self.passes
                .get(&first)
                .map(|p| p.capture().stylus_pivot)
                .unwrap_or_default()
        };
        let keep = self.pass_stations(d);
        let p = self.pass_mut(d)?;
        if !p.is_done(Step::Setup) {
            out.extend(p.accept()?);
        }
        if !p.is_done(Step::StylusPivot) && !pivot.is_empty() {
            // The pivot frames as recorded (t_s from 0): the pass's clock runs
            // back for them and on again with the next live frame.
            out.extend(p.start()?);
            for f in &pivot {
                out.extend(p.push(&only(f, &keep)));
            }
            out.extend(p.accept()?);
        }
        Ok(out.into_iter().map(|r| HandRecord::Pass(d, r)).collect())
    }

    fn check_co_motion(&self, d: Digit) -> Result<(), HandBlocked> {
        let Some(p) = self.passes.get(&d) else {
            return Ok(());
        };
        let st = &p.meta().stations;
        let (Some(dorsum), Some(outer), Some(nail)) = (
            st.station(Segment::Dorsum),
            st.station(Segment::Middle),
            st.station(Segment::Distal),
        ) else {
            return Ok(());
        };
        let grasp = p.capture().grasp;
        match co_motion(&grasp, dorsum, outer, nail) {
            Some(c) => c.check(d, outer),
            None => Ok(()),
        }
    }

    fn check_circumduction(&self, d: Digit, frames: &[Frame]) -> Result<(), HandBlocked> {
        let s = match (frames.first(), frames.last()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        };
        if s < self.gates.circumduction_min_s {
            return Err(HandBlocked::Motion {
                what: format!(
                    "the circumduction lasted {s:.0} s; five circles each way at 4 s a circle take 40 s (at least {:.0} s)",
                    self.gates.circumduction_min_s
                ),
            });
        }
        let st = self
            .passes
            .get(&d)
            .map(|p| p.meta().stations.clone())
            .unwrap_or_default();
        let (Some(dorsum), Some(meta)) =
            (st.station(Segment::Dorsum), st.station(Segment::Proximal))
        else {
            return Ok(());
        };
        let rel: Vec<_> = frames
            .iter()
            .filter_map(|f| Some(f.pose(dorsum)?.rotation.inverse() * f.pose(meta)?.rotation))
            .collect();
        let swing = rel.first().map_or(0.0, |r0| {
            rel.iter()
                .map(|r| angle_between(r0, r).to_degrees())
                .fold(0.0, f64::max)
        });
        if swing < self.gates.circumduction_min_swing_deg {
            return Err(HandBlocked::Motion {
                what: format!(
                    "the thumb's metacarpal swung only {swing:.0}° relative to the back of the hand (at least {:.0}°): circle wider",
                    self.gates.circumduction_min_swing_deg
                ),
            });
        }
        Ok(())
    }

    /// The least distance between the thumb's nail receiver and each finger's
    /// over `frames`, mm.
    pub fn opposition_gaps(&self, frames: &[Frame]) -> Vec<(Digit, f64)> {
        let Ok(plan) = self.plan.as_ref() else {
            return Vec::new();
        };
        let Some(thumb) = plan.stations.distal_of(Digit::Thumb) else {
            return Vec::new();
        };
        plan.stations
            .distal
            .iter()
            .filter(|(d, _)| !d.is_thumb())
            .filter_map(|&(d, s)| {
                frames
                    .iter()
                    .filter_map(|f| {
                        Some((f.pose(thumb)?.translation - f.pose(s)?.translation).norm())
                    })
                    .reduce(f64::min)
                    .map(|g| (d, g))
            })
            .collect()
    }

    fn check_opposition(&self, frames: &[Frame]) -> Result<(), HandBlocked> {
        let fingers = self.digits().iter().filter(|d| !d.is_thumb()).count();
        let s = match (frames.first(), frames.last()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        };
        let need = fingers as f64 * self.gates.opposition_per_finger_s;
        if s < need {
            return Err(HandBlocked::Motion {
                what: format!(
                    "the opposition lasted {s:.0} s; touch each fingertip in turn ({need:.0} s at least)"
                ),
            });
        }
        if let Some((d, g)) = self
            .opposition_gaps(frames)
            .into_iter()
            .find(|&(_, g)| g > self.gates.opposition_reach_mm)
        {
            return Err(HandBlocked::Motion {
                what: format!(
                    "the thumb's nail came no nearer than {g:.0} mm to the {d}'s (a touch brings them within {:.0} mm): touch the {d}'s fingertip",
                    self.gates.opposition_reach_mm
                ),
            });
        }
        Ok(())
    }

    /// Goes back to a step to record it again: every step before it must be
    /// done. A redone pass step drops the hand model (its inputs change);
    /// later steps keep their recordings.
    pub fn redo(&mut self, step: HandStep) -> Result<Vec<HandRecord>, HandBlocked> {
        if let Some(waits_for) = self.waits_for(step) {
            return Err(HandBlocked::Waiting { step, waits_for });
        }
        let mut out = Vec::new();
        if let Some(a) = self.active.take() {
            let r = Record::Discard(a.file);
            out.push(match a.folder {
                Some(d) => HandRecord::Pass(d, r),
                None => HandRecord::Hand(r),
            });
        }
        match step {
            HandStep::Setup => return Err(HandBlocked::SetupFixed),
            HandStep::StylusPivot => {
                let d = self.digits()[0];
                out.extend(
                    self.pass_mut(d)?
                        .redo(Step::StylusPivot)?
                        .into_iter()
                        .map(|r| HandRecord::Pass(d, r)),
                );
            }
            HandStep::Pass(d, PassStep::Place) => {
                self.placed.insert(d, false);
            }
            HandStep::Pass(_, s @ (PassStep::Circumduction | PassStep::Opposition)) => {
                self.extras.remove(&s);
                self.extras_done.insert(s, false);
            }
            HandStep::Pass(d, s) => {
                if let Some(inner) = s.step() {
                    out.extend(
                        self.pass_mut(d)?
                            .redo(inner)?
                            .into_iter()
                            .map(|r| HandRecord::Pass(d, r)),
                    );
                }
            }
            HandStep::Model | HandStep::Trials => {}
        }
        if step != HandStep::Trials {
            self.model = None;
            self.model_accepted = false;
        }
        self.current = step;
        if let HandStep::Pass(d, _) = step {
            out.extend(self.begin_pass(d));
        }
        Ok(out)
    }

    /// Every pass's recordings as a hand capture: the model step's input.
    pub fn hand_capture(&self) -> Option<HandCapture> {
        let meta = self.hand_meta()?;
        let passes = meta
            .digits
            .iter()
            .filter_map(|d| {
                let p = self.passes.get(d)?;
                let keep: Vec<Station> = p.meta().stations.stations().collect();
                let extra = [
                    (PassStep::Circumduction, CIRCUMDUCTION),
                    (PassStep::Opposition, OPPOSITION),
                ]
                .into_iter()
                .filter(|_| d.is_thumb())
                .filter_map(|(s, name)| {
                    Some(Trial {
                        name: name.to_owned(),
                        frames: self
                            .extras
                            .get(&s)?
                            .iter()
                            .map(|f| only(f, &keep))
                            .collect(),
                    })
                })
                .collect();
                Some(DigitPass {
                    digit: *d,
                    capture: p.capture(),
                    extra,
                })
            })
            .collect();
        Some(HandCapture {
            meta,
            passes,
            trials: Vec::new(),
        })
    }

    /// The outcome of building the hand model (built elsewhere, on a worker thread).
    pub fn set_model(&mut self, model: Result<HandModel, String>) -> Result<(), HandBlocked> {
        if self.current != HandStep::Model {
            return Err(HandBlocked::NotCurrent {
                action: "the hand model",
                current: self.current,
            });
        }
        self.model = Some(model);
        Ok(())
    }

    /// The hand model, once built or failed.
    pub fn model(&self) -> Option<&Result<HandModel, String>> {
        self.model.as_ref()
    }

    /// The hand's trials recorded so far.
    pub fn trials(&self) -> &[String] {
        &self.trials
    }

    /// The next trial's name: `six_receiver`, then (with the thumb and a
    /// finger) `pinch`, then `six_receiver_2`, `pinch_2`, … by the first free.
    pub fn next_trial_name(&self) -> String {
        let digits = self.digits();
        let pinch = digits.contains(&Digit::Thumb) && digits.iter().any(|d| !d.is_thumb());
        let kinds: &[&str] = if pinch {
            &[SIX_RECEIVER, PINCH]
        } else {
            &[SIX_RECEIVER]
        };
        (0..=self.trials.len())
            .flat_map(|n| {
                kinds.iter().map(move |k| match n {
                    0 => (*k).to_owned(),
                    n => format!("{k}_{}", n + 1),
                })
            })
            .find(|name| !self.trials.contains(name))
            .unwrap_or_default()
    }

    /// What the user should do now.
    pub fn instructions(&self) -> String {
        match self.current {
            HandStep::Setup => match &self.plan {
                Ok(plan) => format!(
                    "Choose the digits. Tape the receivers as the plan says: the dorsum and every \
                     nail stay all session; the roaming pair{} go{} onto {} first. This unit has \
                     {} stations; the plan uses {}. When every receiver shows as seen, press Next.",
                    if plan.pairs.len() == 1 { "" } else { "s" },
                    if plan.pairs.len() == 1 { "es" } else { "" },
                    plan.passes[0]
                        .iter()
                        .map(|d| d.name())
                        .collect::<Vec<_>>()
                        .join(", "),
                    plan.unit_stations,
                    plan.stations_used()
                ),
                Err(e) => format!("{e}."),
            },
            HandStep::StylusPivot => self
                .current_pass()
                .map(Protocol::instructions)
                .unwrap_or_default(),
            HandStep::Pass(d, PassStep::Place) => {
                let Ok(plan) = self.plan.as_ref() else {
                    return String::new();
                };
                let [a, b] = plan.pair_of(d).unwrap_or([0, 0]);
                let [na, nb] = d.roaming_stations();
                let bones = if d.is_thumb() {
                    format!(
                        "receiver {a} on the thumb's {na} (the first metacarpal) and receiver {b} on its {nb} phalanx"
                    )
                } else {
                    format!(
                        "receiver {a} on the {d}'s {na} phalanx and receiver {b} on its {nb} phalanx"
                    )
                };
                let bend = if d.is_thumb() {
                    "bend and straighten the thumb"
                } else {
                    "bend and straighten the finger"
                };
                if plan.moves_onto(d) && !plan.digits_before(d).is_empty() {
                    format!(
                        "Move the roaming receivers onto the {d}: {bones}. Leave the dorsum and the \
                         nails where they are. Then {bend} twice and press Next: the receivers are \
                         checked to sit on the {d} and move with it."
                    )
                } else {
                    format!(
                        "The {d}'s pass: {bones}. {} twice and press Next: the receivers are \
                         checked to sit on the {d} and move with it.",
                        capitalised(bend)
                    )
                }
            }
            HandStep::Pass(_, PassStep::Circumduction) => format!(
                "Press Start, then circle the thumb slowly, as wide as it goes: five circles one \
                 way, five the other, about 4 seconds a circle. Press Stop after the tenth, then Next \
                 (at least {:.0} s).",
                self.gates.circumduction_min_s
            ),
            HandStep::Pass(_, PassStep::Opposition) => "Press Start, then touch the tip of the \
                 thumb to each fingertip in turn, index first, pad to pad. Press Stop, then Next."
                .to_owned(),
            HandStep::Pass(d, s) => {
                let text = self.pass(d).map(Protocol::instructions).unwrap_or_default();
                if s == PassStep::Grasp && d.is_thumb() {
                    text.replace("close and open the finger", "bend and straighten the thumb")
                } else {
                    text.replace("the finger", &format!("the {d}"))
                }
            }
            HandStep::Model => "Press Build model: every digit's model, in the dorsum \
                                receiver's frame. Check each digit's report; redo any pass step \
                                whose figure is poor, then press Next."
                .to_owned(),
            HandStep::Trials => "The roaming receivers may be removed now: the dorsum and the \
                                 nails place every digit. Press Start trial and move the hand \
                                 freely (six_receiver), or touch the thumb to each fingertip \
                                 (pinch); press Stop trial when done."
                .to_owned(),
        }
    }
}
