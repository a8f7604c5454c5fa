//! The whole hand: five digits on one dorsum, captured in passes (HAND.md,
//! `docs/FORMATS.md` "The session folder of a hand").
//!
//! [`HandSubject`] holds every true parameter of one hand: bone lengths after
//! Buryanov & Kotiuk 2010 ([`bone_length_table`]) under one hand-size factor and
//! 5-8 % per bone, the metacarpal bases across the carpus and the MP joints across
//! the knuckles, each finger a single-finger [`crate::Subject`] (tilted axes,
//! receivers, landmarks, grasp with DIP ≈ 0.7 × PIP), the thumb a chain on a
//! two-axis CMC saddle ([`Thumb`]). [`simulate_hand`] walks it through the capture:
//! one pass per digit (stylus pivot, reference, the digit's landmarks, ten grasps;
//! the thumb also circumduction and opposition), then the hand's trials
//! `six_receiver` (free motion, the dorsum and the five distal receivers) and
//! `pinch` (the thumb tip on each fingertip in turn). Every error source of the
//! configuration (the `thesis` preset's systematic tracker error, the varying
//! artefact, the tilted axes of [`HandSubject::realistic`]) acts on every digit.
//!
//! ```
//! use phalanx_core::digit::Digit;
//! use phalanx_synth::SimConfig;
//! use phalanx_synth::hand::{HandSubject, simulate_hand};
//! let hand = HandSubject::random("G", 1);
//! let config = SimConfig { rate_hz: 30.0, grasp_cycles: 2, two_receiver_s: 2.0, ..SimConfig::default() };
//! let s = simulate_hand(&hand, &config, &[Digit::Thumb, Digit::Index]);
//! assert_eq!(s.capture.passes.len(), 2);
//! assert_eq!(s.capture.pass(Digit::Thumb).unwrap().extra.len(), 2);
//! assert!(s.capture.trial("pinch").is_some());
//! ```

mod anatomy;
mod live;

pub use anatomy::{
    BONE_SD, Circumduction, Finger, HAND_SIZE_SD, HandSubject, Thumb, ThumbAngles, ThumbGrasp,
    bone_length_table,
};
pub use live::{CIRCLE_S, CIRCLES, Carrier, DigitAngles, HandActivity, HandLive, carriers};

use crate::SimConfig;
use crate::live::{REACH_S, TRANSITION_S};
use phalanx_core::capture::{Capture, JointPositions, LandmarkRecording, SessionMeta, Trial};
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::{
    CmcTruth, DigitPass, DigitTruth, HandCapture, HandJointSample, HandMeta, HandStations,
    HandTruth, HandTruthRecording,
};
use phalanx_core::sample::{Frame, Joint, Segment, Station, StationMap};

/// The name of the hand's free-motion trial with the six staying receivers.
pub const SIX_RECEIVER_TRIAL: &str = "six_receiver";
/// The name of the hand's pinch trial.
pub const PINCH_TRIAL: &str = "pinch";
/// The thumb pass's circumduction recording.
pub const CIRCUMDUCTION: &str = "circumduction";
/// The thumb pass's opposition recording.
pub const OPPOSITION: &str = "opposition";

/// The stations of a hand session with these digits (HAND.md): dorsum 1, each
/// digit's distal receiver 2, 3, … in the order given, the two roaming receivers
/// next, the stylus last (9 for the whole hand).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HandLayout {
    /// The stations that stay.
    pub stations: HandStations,
    /// The two roaming receivers (a finger's proximal and middle, the thumb's
    /// metacarpal and proximal).
    pub roaming: [Station; 2],
}

impl HandLayout {
    /// The layout for `digits`.
    pub fn for_digits(digits: &[Digit]) -> Self {
        let n = u8::try_from(digits.len()).unwrap_or(5).min(5);
        let distal = digits.iter().copied().zip(2..).collect();
        Self {
            stations: HandStations {
                dorsum: 1,
                distal,
                stylus: Some(n + 4),
            },
            roaming: [n + 2, n + 3],
        }
    }

    /// Every station in use.
    pub fn all(&self) -> Vec<Station> {
        let mut s: Vec<Station> = self.stations.named().into_iter().map(|(_, s)| s).collect();
        s.extend(self.roaming);
        s.sort_unstable();
        s
    }

    /// The pass of `digit`: its station map (roles as [`phalanx_core::hand_capture`]
    /// defines them) and what each station carries.
    pub fn pass(&self, digit: Digit) -> (StationMap, Vec<(Station, Carrier)>) {
        let distal = self.stations.distal_of(digit).unwrap_or(2);
        let mut carried = vec![
            (self.stations.dorsum, Carrier::Dorsum),
            (self.roaming[0], Carrier::Digit(digit, 0)),
            (self.roaming[1], Carrier::Digit(digit, 1)),
            (distal, Carrier::Digit(digit, 2)),
        ];
        let mut pairs = vec![
            (Segment::Dorsum, u32::from(self.stations.dorsum)),
            (Segment::Proximal, u32::from(self.roaming[0])),
            (Segment::Middle, u32::from(self.roaming[1])),
            (Segment::Distal, u32::from(distal)),
        ];
        if let Some(s) = self.stations.stylus {
            carried.push((s, Carrier::Stylus));
            pairs.push((Segment::Stylus, u32::from(s)));
        }
        // Distinct numbers in 1-16 by construction.
        let map = StationMap::new(pairs).unwrap_or_default();
        (map, carried)
    }

    /// The hand's trials: the dorsum and every digit's distal receiver.
    pub fn staying(&self) -> Vec<(Station, Carrier)> {
        let mut m = vec![(self.stations.dorsum, Carrier::Dorsum)];
        m.extend(
            self.stations
                .distal
                .iter()
                .map(|&(d, s)| (s, Carrier::Digit(d, 2))),
        );
        m
    }
}

/// A simulated hand session: what was captured and what was true.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedHand {
    /// The recordings, as a hand folder holds them.
    pub capture: HandCapture,
    /// `truth.json`.
    pub truth: HandTruth,
    /// `truth/`: each pass's recordings (its digit's points), then the hand's trials
    /// (every digit's).
    pub truth_joints: Vec<HandTruthRecording>,
}

/// Frames of one recording with their truth.
struct Take {
    frames: Vec<Frame>,
    joints: Vec<HandJointSample>,
}

impl Take {
    fn new() -> Self {
        Self {
            frames: Vec::new(),
            joints: Vec::new(),
        }
    }

    fn record(
        &mut self,
        live: &mut HandLive,
        seconds: f64,
        digits: &[Digit],
        t0: &mut Option<f64>,
    ) {
        let rate = live.config().rate_hz;
        let keep = live.config().keep_every;
        for _ in 0..frames_in(TRANSITION_S, rate) {
            live.next_frame();
        }
        for i in 0..frames_in(seconds, rate) {
            let mut frame = live.next_frame();
            if i % keep != 0 {
                continue;
            }
            let start = *t0.get_or_insert(frame.t_s);
            frame.t_s -= start;
            for s in &mut frame.samples {
                s.t_s = frame.t_s;
            }
            for &d in digits {
                let p = live.true_points(d);
                for (k, joint) in Joint::ALL.into_iter().enumerate() {
                    self.joints.push(HandJointSample {
                        frame: frame.frame,
                        t_s: frame.t_s,
                        digit: d,
                        joint,
                        position: p[k],
                    });
                }
            }
            self.frames.push(frame);
        }
    }

    fn truth(&self, name: &str, digit: Option<Digit>) -> HandTruthRecording {
        HandTruthRecording {
            name: name.to_owned(),
            digit,
            joints: self.joints.clone(),
        }
    }
}

fn frames_in(seconds: f64, rate_hz: f64) -> usize {
    let n = (seconds * rate_hz).round();
    // Sanitised lengths and rates: finite, non-negative, far below 2^52 frames.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let frames = n.max(0.0) as usize;
    frames
}

/// The digits in hand order (thumb first), each once.
pub fn hand_order(digits: &[Digit]) -> Vec<Digit> {
    Digit::ALL
        .into_iter()
        .filter(|d| digits.contains(d))
        .collect()
}

/// Walks a hand through the capture of HAND.md: for each digit (thumb first) a pass
/// with the two roaming receivers on it — stylus pivot, reference, its landmarks
/// (a finger's `tip`, `dip`, `pip`, `mp`; the thumb's `tip`, `ip`, `mp`, `cmc`), ten
/// grasps at the two-second tempo ([`SimConfig::grasp_cycles`]); the thumb's also
/// `circumduction` (five circles each way, [`CIRCLE_S`] a circle) and `opposition`
/// (its tip on each captured fingertip in turn, [`REACH_S`] each) — then the hand's
/// trials with the dorsum and the distal receivers: `six_receiver`
/// ([`SimConfig::two_receiver_s`] of free motion) and, with the thumb and a finger,
/// `pinch` (the thumb tip on each fingertip in turn, twice through). The device's
/// frame counter runs on across the whole session; each recording's `t_s` starts
/// at 0. The configuration's `stations` is not used ([`HandLayout::for_digits`]).
pub fn simulate_hand(subject: &HandSubject, config: &SimConfig, digits: &[Digit]) -> SimulatedHand {
    let digits = hand_order(digits);
    let layout = HandLayout::for_digits(&digits);
    let mut live = HandLive::new(subject.clone(), config, &layout.all());
    let config = live.config().clone();
    let name = config
        .subject_name
        .clone()
        .unwrap_or_else(|| subject.id.clone());
    let fingers: Vec<Digit> = digits.iter().copied().filter(|d| !d.is_thumb()).collect();
    let mut passes = Vec::new();
    let mut truth_joints = Vec::new();
    for &digit in &digits {
        let (stations, carried) = layout.pass(digit);
        live.set_map(carried);
        let only = [digit];
        live.set_activity(HandActivity::Rest);
        let mut pivot = Take::new();
        live.set_activity(HandActivity::StylusPivot);
        pivot.record(&mut live, config.pivot_s, &only, &mut None);
        let mut reference = Take::new();
        live.set_activity(HandActivity::Reference);
        reference.record(&mut live, config.reference_s, &only, &mut None);
        let mut landmarks_truth = Take::new();
        let mut landmarks = Vec::new();
        let mut t0 = None;
        let mut labels = digit.joint_names();
        labels.reverse();
        for label in labels {
            live.set_activity(HandActivity::Landmark(digit, label.to_owned()));
            let mut take = Take::new();
            take.record(&mut live, config.landmark_s, &only, &mut t0);
            landmarks_truth.joints.extend(take.joints);
            landmarks.push(LandmarkRecording {
                label: label.to_owned(),
                frames: take.frames,
            });
        }
        let mut grasp = Take::new();
        live.set_activity(HandActivity::Grasp(digit));
        let grasp_s = live.grasp_end_s() + 0.5 - TRANSITION_S;
        grasp.record(&mut live, grasp_s, &only, &mut None);
        let mut extra = Vec::new();
        truth_joints.extend([
            pivot.truth("stylus_pivot", Some(digit)),
            reference.truth("reference", Some(digit)),
            landmarks_truth.truth("landmarks", Some(digit)),
            grasp.truth("grasp", Some(digit)),
        ]);
        if digit.is_thumb() {
            let mut circles = Take::new();
            live.set_activity(HandActivity::Circumduction);
            let seconds = 2.0 * CIRCLES as f64 * CIRCLE_S - TRANSITION_S;
            circles.record(&mut live, seconds, &only, &mut None);
            truth_joints.push(circles.truth(CIRCUMDUCTION, Some(digit)));
            extra.push(Trial {
                name: CIRCUMDUCTION.to_owned(),
                frames: circles.frames,
            });
            if !fingers.is_empty() {
                let mut reach = Take::new();
                live.set_activity(HandActivity::Opposition(fingers.clone()));
                let seconds = fingers.len() as f64 * REACH_S - TRANSITION_S;
                reach.record(&mut live, seconds, &only, &mut None);
                truth_joints.push(reach.truth(OPPOSITION, Some(digit)));
                extra.push(Trial {
                    name: OPPOSITION.to_owned(),
                    frames: reach.frames,
                });
            }
        }
        passes.push(DigitPass {
            digit,
            capture: Capture {
                meta: SessionMeta {
                    subject: name.clone(),
                    hand: config.hand,
                    finger: digit.name().to_owned(),
                    rate_hz: config.rate_hz,
                    stations,
                    created: config.created.clone(),
                    device: "simulated".to_owned(),
                    device_settings: None,
                },
                stylus_pivot: pivot.frames,
                reference: reference.frames,
                landmarks,
                grasp: grasp.frames,
                trials: Vec::new(),
            },
            extra,
        });
    }
    live.set_map(layout.staying());
    let mut trials = Vec::new();
    let mut free = Take::new();
    live.set_activity(HandActivity::FreeMotion);
    free.record(&mut live, config.two_receiver_s, &digits, &mut None);
    truth_joints.push(free.truth(SIX_RECEIVER_TRIAL, None));
    trials.push(Trial {
        name: SIX_RECEIVER_TRIAL.to_owned(),
        frames: free.frames,
    });
    if digits.contains(&Digit::Thumb) && !fingers.is_empty() {
        let twice: Vec<Digit> = fingers.iter().chain(&fingers).copied().collect();
        let mut pinch = Take::new();
        live.set_activity(HandActivity::Opposition(twice.clone()));
        let seconds = twice.len() as f64 * REACH_S - TRANSITION_S;
        pinch.record(&mut live, seconds, &digits, &mut None);
        truth_joints.push(pinch.truth(PINCH_TRIAL, None));
        trials.push(Trial {
            name: PINCH_TRIAL.to_owned(),
            frames: pinch.frames,
        });
    }
    live.set_activity(HandActivity::Rest);
    SimulatedHand {
        capture: HandCapture {
            meta: HandMeta {
                subject: name,
                hand: config.hand,
                digits: digits.clone(),
                stations: layout.stations.clone(),
                created: config.created.clone(),
                device: "simulated".to_owned(),
            },
            passes,
            trials,
        },
        truth: hand_truth(&live, &digits),
        truth_joints,
    }
}

/// `truth.json` of a hand: each digit's reference points, axes and lengths in the
/// world (mirrored for a left hand), the thumb's CMC axes.
fn hand_truth(live: &HandLive, digits: &[Digit]) -> HandTruth {
    let s = live.subject();
    let rest = [0.0; 4];
    let digits = digits
        .iter()
        .map(|&d| {
            let p = live
                .points_in_hand(d, &rest)
                .map(|p| live.point_in_world(&p));
            let reference = JointPositions {
                mp: p[0],
                pip: p[1],
                dip: p[2],
                tip: p[3],
            };
            if d.is_thumb() {
                let t = &s.thumb;
                DigitTruth {
                    digit: d,
                    reference,
                    axes: [t.fe_axis, t.hinge_axes[0], t.hinge_axes[1]]
                        .map(|a| live.axis_in_world(&a)),
                    lengths_mm: t.lengths_mm,
                    metacarpal_mm: None,
                    cmc: Some(CmcTruth {
                        flexion_axis: live.axis_in_world(&t.fe_axis),
                        flexion_point: live.point_in_world(&t.fe_point),
                        abduction_axis: live.axis_in_world(&t.aa_axis),
                        abduction_point: live.point_in_world(&t.aa_point),
                    }),
                }
            } else {
                let f = s.finger(d).unwrap_or(&s.fingers[0]);
                let g = f.subject.geometry();
                DigitTruth {
                    digit: d,
                    reference,
                    axes: [g.axes.mp, g.axes.pip, g.axes.dip]
                        .map(|a| live.axis_in_world(&f.frame.transform_vector(&a))),
                    lengths_mm: f.subject.lengths_mm,
                    metacarpal_mm: Some(f.metacarpal_mm),
                    cmc: None,
                }
            }
        })
        .collect();
    HandTruth {
        digits,
        stylus_tip_in_sensor_mm: live.mirror_matrix() * s.stylus_tip_in_sensor_mm,
        hand_size: s.hand_size,
    }
}

#[cfg(test)]
mod tests;
