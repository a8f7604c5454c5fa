//! The whole-hand session on the session thread (HAND.md): the
//! [`HandProtocol`], what the simulated hand is told (where its roaming pairs
//! are, what it does), the hand model's per-digit report, live tracking of
//! every digit from the six staying receivers, and each digit's angles; and
//! [`HandView`], the snapshot of it the UI draws.

use crate::digits::{DigitLive, witness_floors};
use crate::live::{HISTORY_S, reference_relatives};
use crate::report::ModelReport;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandModel, HandTracker};
use phalanx_core::kinematics::angles::{JointCoordinateSystems, ik_angles};
use phalanx_core::kinematics::segments::{SegmentFrames, segments_ik};
use phalanx_core::math::Rotation3;
use phalanx_core::pose::angle_between;
use phalanx_core::sample::{Frame, Joint, Segment, Station};
use phalanx_session::protocol::hand::{
    HandPlan, HandProtocol, HandStep, PassStep, Placement, PlanError, SIX_RECEIVER,
};
use phalanx_session::protocol::{Phase, Quality};
use phalanx_synth::hand::{Carrier, HandActivity};
use std::collections::{BTreeMap, VecDeque};

/// The digit choices the setup offers (HAND.md: the whole hand, the thesis's
/// minimum for scissors, or one finger as the single-finger session).
pub const DIGIT_CHOICES: [(&str, &[Digit]); 3] = [
    ("all five", &Digit::ALL),
    (
        "thumb, index, middle",
        &[Digit::Thumb, Digit::Index, Digit::Middle],
    ),
    ("index only (the single-finger session)", &[Digit::Index]),
];

/// Plot samples per device second, as the single finger's (every fourth frame).
const HISTORY_EVERY: u64 = 4;

/// One digit's angle history: `(t_s, [mp, pip, dip])` (the thumb's cmc, mp, ip), °.
pub type AngleHistory = VecDeque<(f64, [Option<f64>; 3])>;

/// The hand session's state on the session thread.
#[derive(Debug)]
pub struct HandSession {
    /// The protocol.
    pub protocol: HandProtocol,
    /// The hand model, once built and set.
    pub model: Option<HandModel>,
    /// Every digit's tracker from the six staying receivers (trials).
    pub tracker: Option<HandTracker>,
    /// Each digit's joint coordinate systems (the angles).
    pub jcs: BTreeMap<Digit, JointCoordinateSystems>,
    /// Each digit's model report.
    pub reports: Vec<(Digit, ModelReport)>,
    /// Each digit's live figures.
    pub digits: Vec<DigitLive>,
    /// Each digit's angles over the last seconds.
    pub angles: BTreeMap<Digit, AngleHistory>,
    /// The current pass's reference rotations (angles before the model).
    reference_rel: Option<(Digit, [Rotation3; 3])>,
    /// The six-receiver IK over the trial being recorded: frames, digits placed.
    pub trial_placed: (usize, usize),
}

impl HandSession {
    /// A session at its setup (or reopened).
    pub fn new(protocol: HandProtocol) -> Self {
        Self {
            protocol,
            model: None,
            tracker: None,
            jcs: BTreeMap::new(),
            reports: Vec::new(),
            digits: Vec::new(),
            angles: BTreeMap::new(),
            reference_rel: None,
            trial_placed: (0, 0),
        }
    }

    /// Takes a hand model: its reports, trackers, digits' figures.
    pub fn take_model(&mut self, model: &HandModel) -> Result<(), String> {
        let capture = self.protocol.hand_capture();
        self.reports = model
            .digits
            .iter()
            .filter_map(|(&d, m)| Some((d, ModelReport::new(&m.chain, None)?)))
            .collect();
        self.digits = model
            .digits
            .iter()
            .map(|(&d, m)| {
                let floors = capture
                    .as_ref()
                    .and_then(|c| c.passes.iter().find(|p| p.digit == d))
                    .map(|p| witness_floors(&m.chain, &p.capture))
                    .unwrap_or_default();
                let mut live = DigitLive::of_finger(&m.chain, floors, false);
                live.joint_names = d.joint_names().to_vec();
                live
            })
            .collect();
        self.jcs = model
            .digits
            .iter()
            .filter_map(|(&d, m)| Some((d, JointCoordinateSystems::new(&m.chain).ok()?)))
            .collect();
        self.model = Some(model.clone());
        self.tracker = Some(
            HandTracker::new(model)
                .map_err(|e| format!("six-receiver tracking unavailable: {e}"))?,
        );
        Ok(())
    }

    /// One frame's live figures: the digits placed from six receivers in the
    /// trials, each digit's angles (before the model: the current pass's
    /// rotations since its reference posture, METHODS §6; in the trials: the
    /// ISB JCS flexion of the IK, as `phalanx angles --method ik`).
    ///
    /// Returns, when `streaming`, the segment frames of every digit placed (the
    /// six-receiver IK's, [`segments_ik`] on its chain, in the trials; none
    /// before), which the OpenIGTLink stream sends as `DIGIT.SEGMENT`.
    pub fn update_live(&mut self, frame: &Frame, streaming: bool) -> Vec<(Digit, SegmentFrames)> {
        let history = frame.frame.is_multiple_of(HISTORY_EVERY);
        let t = frame.t_s;
        let mut segments = Vec::new();
        if self.protocol.current() == HandStep::Trials
            && let (Some(tracker), Some(model)) = (self.tracker.as_mut(), self.model.as_ref())
        {
            let placed = tracker.feed(frame);
            let recording = self.protocol.phase() == Phase::Recording;
            if recording {
                self.trial_placed.0 += 1;
            }
            for (d, outcome) in &placed.digits {
                let tracked = outcome.tracked();
                if recording && tracked.is_some() {
                    self.trial_placed.1 += 1;
                }
                if let Some(live) = self.digits.iter_mut().find(|l| l.digit == d.name()) {
                    live.joints = tracked.map_or_else(
                        || vec![None; 4],
                        |t| Joint::ALL.map(|j| Some(t.joints().get(j))).to_vec(),
                    );
                    live.ik_residual_mm =
                        tracked.map(|t| (t.quality.residual_mm, t.quality.baseline_mm));
                    live.ik_alarm = tracked.is_some_and(|t| t.quality.alarm_since_frame.is_some());
                    live.distal_dir = model.digit(*d).and_then(|m| {
                        let dorsum = frame.pose(m.chain.stations.station(Segment::Dorsum)?)?;
                        live.distal_in_dorsum.map(|v| dorsum.rotation * v)
                    });
                }
                if history
                    && let (Some(t), Some(m), Some(jcs)) =
                        (tracked, model.digit(*d), self.jcs.get(d))
                    && let Some(a) = ik_angles(jcs, &m.chain, frame, t)
                {
                    push_angles(
                        self.angles.entry(*d).or_default(),
                        t_of(frame),
                        a.flexion_deg(),
                    );
                }
                if streaming && let (Some(t), Some(m)) = (tracked, model.digit(*d)) {
                    let pose = |s| frame.pose(m.chain.stations.station(s)?);
                    if let (Some(dorsum), Some(distal)) =
                        (pose(Segment::Dorsum), pose(Segment::Distal))
                    {
                        segments.push((*d, segments_ik(&m.chain, dorsum, distal, &t.solution)));
                    }
                }
            }
            return segments;
        }
        let Some(d) = self.protocol.current_digit() else {
            return segments;
        };
        let Some(pass) = self.protocol.pass(d) else {
            return segments;
        };
        if !history {
            return segments;
        }
        if self.reference_rel.as_ref().is_none_or(|(rd, _)| *rd != d) {
            self.reference_rel = reference_relatives(pass).map(|r| (d, r));
        }
        let st = |s| pass.meta().stations.station(s);
        let pose = |s| frame.pose(st(s)?);
        let pairs = [
            (Segment::Dorsum, Segment::Proximal),
            (Segment::Proximal, Segment::Middle),
            (Segment::Middle, Segment::Distal),
        ];
        let mut angles = [None; 3];
        if let Some((_, rel)) = &self.reference_rel {
            for (k, (a, b)) in pairs.into_iter().enumerate() {
                if let (Some(pa), Some(pb)) = (pose(a), pose(b)) {
                    angles[k] = Some(
                        angle_between(&rel[k], &(pa.rotation.inverse() * pb.rotation)).to_degrees(),
                    );
                }
            }
        }
        push_angles(self.angles.entry(d).or_default(), t, angles);
        segments
    }

    /// A fresh trial: its counts and every digit's alarms start again.
    pub fn new_trial(&mut self) {
        self.trial_placed = (0, 0);
        for d in &mut self.digits {
            d.reset();
        }
        if let Some(t) = self.tracker.as_mut() {
            t.reset();
        }
    }

    /// The model dropped (a pass redone).
    pub fn drop_model(&mut self) {
        self.model = None;
        self.tracker = None;
        self.reports.clear();
        self.digits.clear();
        self.jcs.clear();
    }

    /// What the simulated hand does at this point of the session.
    pub fn activity(&self) -> HandActivity {
        let p = &self.protocol;
        let recording = p.phase() == Phase::Recording;
        let fingers: Vec<Digit> = p.digits().into_iter().filter(|d| !d.is_thumb()).collect();
        match p.current() {
            // Nothing recorded at the model, nor between trials.
            HandStep::Setup | HandStep::Model => HandActivity::Rest,
            HandStep::Trials if !recording => HandActivity::Rest,
            HandStep::StylusPivot => HandActivity::StylusPivot,
            HandStep::Pass(d, PassStep::Landmarks) => {
                let pass = p.pass(d);
                match pass.and_then(|q| q.capturing_landmark().or(q.next_landmark())) {
                    Some(label) => HandActivity::Landmark(d, label.to_owned()),
                    None => HandActivity::Reference,
                }
            }
            HandStep::Pass(d, PassStep::Grasp) if recording => HandActivity::Grasp(d),
            // The placement prompt's two bends (the grasp program's first cycles).
            HandStep::Pass(d, PassStep::Place) => HandActivity::Grasp(d),
            HandStep::Pass(_, PassStep::Circumduction) if recording => HandActivity::Circumduction,
            HandStep::Pass(_, PassStep::Opposition) if recording => {
                HandActivity::Opposition(fingers)
            }
            HandStep::Pass(..) => HandActivity::Reference,
            HandStep::Trials => {
                if p.trials().len() % 2 == 1
                    && !fingers.is_empty()
                    && p.digits().contains(&Digit::Thumb)
                {
                    // The pinch: the thumb tip on each fingertip, twice through.
                    HandActivity::Opposition(fingers.iter().chain(&fingers).copied().collect())
                } else {
                    HandActivity::FreeMotion
                }
            }
        }
    }

    /// Where the simulated hand's receivers are: the dorsum, the nails and the
    /// stylus always; the roaming pairs on the digits of the current pass (the
    /// first pass's before it, none in the trials: the user was told to remove them).
    pub fn carriers(&self) -> Vec<(Station, Carrier)> {
        let Ok(plan) = self.protocol.plan() else {
            return Vec::new();
        };
        let on: Vec<Digit> = match self.protocol.current() {
            HandStep::Trials => Vec::new(),
            HandStep::Pass(d, _) => plan
                .pass_of(d)
                .map(|(i, _)| plan.passes[i].clone())
                .unwrap_or_default(),
            HandStep::Model => plan.passes.last().cloned().unwrap_or_default(),
            HandStep::Setup | HandStep::StylusPivot => plan.passes[0].clone(),
        };
        carriers(plan, &on)
    }
}

fn t_of(frame: &Frame) -> f64 {
    frame.t_s
}

fn push_angles(h: &mut AngleHistory, t: f64, a: [Option<f64>; 3]) {
    h.push_back((t, a));
    while h.front().is_some_and(|(t0, _)| t - t0 > HISTORY_S) {
        h.pop_front();
    }
}

/// What the stations carry while `on` wear the roaming pairs (one pair each, in order).
pub fn carriers(plan: &HandPlan, on: &[Digit]) -> Vec<(Station, Carrier)> {
    phalanx_synth::hand::carriers(&plan.stations, &plan.pairs, on)
}

/// The hand session as the UI draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct HandView {
    /// Every step with whether it is done, in order.
    pub steps: Vec<(HandStep, bool)>,
    /// The current step.
    pub current: HandStep,
    /// Where its recording is.
    pub phase: Phase,
    /// What to do now.
    pub instructions: String,
    /// Its live figure.
    pub quality: Option<Quality>,
    /// The plan, or why the unit cannot carry it.
    pub plan: Result<HandPlan, PlanError>,
    /// The digits asked for.
    pub asked: Vec<Digit>,
    /// Which hand.
    pub hand: phalanx_core::sample::Hand,
    /// The unit's stations.
    pub unit_stations: usize,
    /// Where the current pass's roaming pair is found.
    pub placement: Option<Placement>,
    /// Frames of the hand-level recording under way.
    pub recording_frames: usize,
    /// The model, once built or failed.
    pub model: Option<Result<(), String>>,
    /// Each digit's report.
    pub reports: Vec<(Digit, ModelReport)>,
    /// The thumb's CMC: the axes' separation (mm) and angle (°).
    pub cmc: Option<(f64, f64)>,
    /// The trials recorded.
    pub trials: Vec<String>,
    /// The next trial's name.
    pub next_trial: String,
    /// The six-receiver IK over the trial: frames, digit placements.
    pub trial_placed: (usize, usize),
    /// Each digit's angles.
    pub angles: Vec<(Digit, AngleHistory)>,
    /// What each station of the plan carries now, by its file name (`dorsum`,
    /// `thumb.distal`, `index.proximal` while the index wears the pair, `stylus`).
    pub station_names: Vec<(Station, String)>,
}

impl HandView {
    /// The view of a hand session now.
    pub fn of(h: &HandSession) -> Self {
        let p = &h.protocol;
        let current = p.current();
        Self {
            steps: p.steps().into_iter().map(|s| (s, p.is_done(s))).collect(),
            current,
            phase: p.phase(),
            instructions: p.instructions(),
            quality: p.quality(),
            plan: p.plan().cloned().map_err(Clone::clone),
            asked: p.setup().digits.clone(),
            hand: p.setup().hand,
            unit_stations: p.setup().unit_stations,
            placement: match current {
                HandStep::Pass(d, PassStep::Place) => p.placement(d),
                _ => None,
            },
            recording_frames: p.recording_frames(),
            model: p
                .model()
                .map(|m| m.as_ref().map(|_| ()).map_err(Clone::clone)),
            reports: h.reports.clone(),
            cmc: h.model.as_ref().and_then(|m| {
                m.digit(Digit::Thumb)?
                    .cmc
                    .as_ref()
                    .map(|c| (c.separation_mm, c.angle_between_deg))
            }),
            trials: p.trials().to_vec(),
            next_trial: p.next_trial_name(),
            trial_placed: h.trial_placed,
            angles: h.angles.iter().map(|(d, a)| (*d, a.clone())).collect(),
            station_names: h
                .carriers()
                .into_iter()
                .map(|(s, c)| {
                    let name = match c {
                        Carrier::Dorsum => "dorsum".to_owned(),
                        Carrier::Stylus => "stylus".to_owned(),
                        Carrier::Digit(d, 2) => format!("{d}.distal"),
                        Carrier::Digit(d, k) => format!("{d}.{}", d.roaming_stations()[k.min(1)]),
                    };
                    (s, name)
                })
                .collect(),
        }
    }

    /// Whether the hand's six-receiver trial has been recorded.
    pub fn has_six_receiver_trial(&self) -> bool {
        self.trials.iter().any(|t| t == SIX_RECEIVER)
    }
}
