//! Simulated subjects with ground truth: the source of every simulated stream.
//!
//! A [`Subject`] holds every true parameter of one index finger (bone lengths after the
//! thesis's Table 4.1, tilted PIP and DIP hinge axes, an MP joint that abducts a little as it
//! flexes, dorsal skin landmarks, receivers taped on at arbitrary angles, the stylus). A
//! [`LiveSubject`] moves it frame by frame as instructed ([`Activity`]) and reports what a
//! Liberty would see: receiver poses with soft-tissue artefact, noise, drift and dropouts,
//! and, at [`Realism::Thesis`], the Liberty's systematic error. [`study`] runs the thesis's
//! evaluation over many simulated subjects.
//! [`simulate_session`] walks it through the capture protocol and returns the recordings
//! with their ground truth.
//!
//! ```
//! use phalanx_synth::{simulate_session, SimConfig, Subject};
//! let subject = Subject::preset("A").unwrap();
//! let session = simulate_session(&subject, &SimConfig { rate_hz: 120.0, ..SimConfig::default() });
//! assert_eq!(session.capture.meta.subject, "A");
//! assert_eq!(session.truth.lengths_mm.middle, 24.1);
//! assert!(session.capture.trial("two_receiver").is_some());
//! ```
//!
//! # What is modelled, with its ranges
//!
//! - **Chain**: dorsum → MP → PIP → DIP → fingertip, each joint turning about its centre.
//!   MP: flexion about its pure flexion axis, then an abduction about the proximal bone's
//!   dorsal direction of ±1.5-3.5° at 70° flexion, growing with flexion² (so MP is not a hinge).
//!   PIP, DIP: hinges. Every axis is tilted from the sagittal normal by 2-15° (presets: A and
//!   C 2-3°, B 6-12°, D 5-7°, E 6-9°) about a per-joint direction in the plane normal to it.
//! - **Bones**: proximal 38-44 mm, middle 24-27 mm (presets: Table 4.1), distal 18-22 mm
//!   (DIP centre to the nail's distal edge); inclined 1-9° below horizontal at the reference.
//! - **Placement**: the hand flat, the finger horizontal pointing at the transmitter within
//!   ±15°, MP centre 230-300 mm from it (world +Z, the transmitter's, points down, so the
//!   dorsum faces −Z). Joint centres lie in the vertical plane through the finger (METHODS §7);
//!   the `mp`, `pip`, `dip` landmarks 6-9, 4-6, 3-4.5 mm dorsal of their centres in it.
//! - **Receivers**: dorsum 35-55 mm proximal of MP, 12-18 mm dorsal; the others mid-bone,
//!   5-10 mm dorsal (skin and housing), ±3 mm to the side; each turned 10-45° about a random
//!   axis. Soft-tissue artefact on the proximal and middle receivers: a slide of 0.3-1 mm
//!   and a turn of 0.3-1° (random directions, drawn per subject) at full flexion, linear in
//!   the summed flexion of the two joints that bend the skin under them, scaled by
//!   [`SimConfig::soft_tissue`] (the artefact, not the noise, dominates the model's errors
//!   against the truth).
//! - **Device**: Gaussian noise per axis on position (default 0.05 mm) and on orientation
//!   (a small rotation in the receiver frame, default 0.05°); any rate (the Liberty's 240 or
//!   120 Hz); any station numbering; a station row lost with [`SimConfig::dropout_prob`],
//!   never a whole frame; right or left hand (the mirror image through the sagittal plane).
//! - **Protocol**: stylus pivot (tip 100-140 mm from its receiver, within 20° of its −x;
//!   circles at a tilt breathing between 12° and 40°, ±25° twist); reference posture (held
//!   still, exactly the truth's posture); landmarks with the stylus tilted 28-42° and the
//!   hand swaying ±0.4 mm, ±0.25° and the finger wobbling ±0.2°; ten grasps on a 2-s beat
//!   (0.25 s holds at both ends, MP to 58-72°, PIP to 84-98°, DIP 0.58-0.74 of PIP, each cycle
//!   varying by a few percent, DIP lagging and MP leading slightly; optional hyperextension:
//!   MP −10…−20°, PIP −3…−8°, DIP −5…−12° at the open end); the two-receiver trial (only
//!   `dorsum` and `distal`; MP about 30 ± 27°, PIP 32 ± 40°, DIP following PIP ± 12°, dipping
//!   into hyperextension; the hand turning ±16° about the wrist and moving ±26 mm); optional
//!   target notches and the trial that touches them.
//! - **Drift**: the whole hand wanders by up to about 1.1 mm and 0.45° per axis over tens
//!   of seconds (periods 7-50 s), except in the reference posture and the target task.
//!
//! - **Device errors beyond white noise** (all off by default, so `data/A-E` are what
//!   they were; [`Realism::Thesis`] turns on the first three):
//!   - [`SimConfig::tracker_error`]: the Liberty's static accuracy as a systematic error,
//!     a smooth repeatable function of each receiver's orientation and position relative
//!     to the transmitter (the nine entries of `R`, the source direction in the sensor
//!     frame and its squares, the receiver's direction and range), half of its variance
//!     shared by every receiver (the source's field model), half each sensor's own (its
//!     coil calibration), scaled to the published RMS per axis over all attitudes and the
//!     working volume. It acts on the stylus too, so the pivot and every digitised point
//!     carry it;
//!   - [`SimConfig::artefact_variation`]: the non-repeatable part of the soft-tissue
//!     artefact, each sliding receiver's slide and turn varying by this fraction (RMS)
//!     over seconds, so no two grasps carry the same artefact;
//!   - [`Subject::realistic`]: axes tilted 10-25° and an artefact of 1.5-3 mm and 1.5-3°
//!     per 90° of the flexion that drives it;
//!   - [`SimConfig::distortion`]: metal nearby, a smooth position-dependent bend of the
//!     field shared by every receiver (off in the `thesis` preset: a few millimetres of it
//!     push 4-2-4 to about 8 mm, so the thesis's set-up had none);
//!   - [`SimConfig::distal_mount`]: the fingertip receiver on the skin instead of the
//!     nail, sliding with the DIP like the others.
//!
//! # The `thesis` realism preset, number by number
//!
//! `phalanx simulate --realism thesis` ([`Realism::Thesis`], `Realism::config` and
//! `Realism::subject`). What each number is and where it comes from:
//!
//! | quantity | value | source |
//! | --- | --- | --- |
//! | tracker position error | 0.762 mm RMS per axis, systematic | Liberty manual rev. H, appendix E: "0.03 in. RMS for X, Y or Z position" |
//! | tracker orientation error | 0.15° RMS per axis, systematic | the same: "0.15° RMS for sensor orientation" |
//! | its form | smooth in the receiver's pose, repeatable; near 0 at the pivot's start, growing through the circles, 0 again upright | thesis 3-1-1, Fig. 3.2; white noise at that level would put the pivot at ≈ 1.3 mm and average out over a hold |
//! | shared by all receivers | half of the variance | not published: "both matter" (the source's field model is common, each sensor's calibration its own) |
//! | white noise | 0.05 mm, 0.05° per axis (as `basic`) | an upper bound: the Liberty's resolution is 0.0012 mm and 0.0004° (manual, appendix E); the real recording in `data/real/` jitters by ≤ 0.005 mm and ≈ 0.01° frame to frame |
//! | axis tilts | 10-25° from orthogonal to the bone, every joint | thesis 4-2-3: the orthogonal model's 5.4 mm fingertip error at maximal flexion is what a DIP axis off by about 15° gives a 20 mm distal phalanx flexed 60° (`l sin τ` ≈ 5.2 mm); the user model reduces it by 49-79 % on three subjects, so their axes are tilted by that much |
//! | soft-tissue slide | 1.5-3 mm per 90° of the driving flexion (MP + PIP under the proximal receiver, PIP + DIP under the middle one) | flexing a joint 90° lengthens the dorsal skin by its depth × π/2 ≈ 9-14 mm; a receiver taped mid-phalanx follows 10-30 % of it |
//! | soft-tissue turn | 1.5-3° per 90° | skin-marker joint angles against CT, full extension to full flexion: RMSE 3.8° (PIP), 3.3° (DIP), slopes 0.98 and 0.89 (Metcalf et al. 2020, Ann Biomed Eng 48:1551, Table 2) |
//! | grasp-to-grasp variation | 5 % of the artefact (RMS) | thesis 4-2-1 (centre-to-axis DIP 0.2 (0.1), PIP 0.3 (0.1) mm) and Table 4.1 (length SD < 0.2 mm): 5 % is the largest that keeps the DIP's inside (10 % gives 0.46 mm) |
//! | metal distortion | none | the thesis's 4-2-4 (2.6 mm user axes): a few millimetres of distortion make it about 8 mm |
//! | fingertip receiver | on the nail | thesis 3-1-2: receivers taped "onto the finger segments and nails" |
//! | bone lengths, grasp, placement, receivers | as `basic` | thesis Table 4.1 (lengths); 3-2-2 (ten grasps at a two-second tempo) |
//!
//! With it, the thesis's own figures come out inside the spread of its reported means
//! and SDs (`tests/thesis_tables.rs`, and `phalanx evaluate --subjects 20 --realism
//! thesis` for the full table).
//!
//! # What is left out
//!
//! The Liberty's compensation map (no `flags`), latency and timestamp jitter, lost whole
//! frames, sensor slip beyond the soft-tissue model, skin deformation under the stylus,
//! an artefact that is not linear in the flexion, the instantaneous centre of rotation
//! moving with flexion (the joints have fixed centres), joint limits and muscle dynamics
//! beyond the programmed motions, the other fingers and the thumb, and the metacarpal's
//! own motion within the hand.

pub mod hand;
mod live;
mod motion;
mod realism;
mod rng;
pub mod study;
mod subject;

pub use live::{Activity, LiveSubject, Mirror, REACH_S, TRANSITION_S, TrueState};
pub use realism::{FieldDistortion, Mount, Realism, THESIS_ARTEFACT_VARIATION, TrackerError};
pub use subject::{
    AxisTilt, ChainGeometry, GraspRange, JointAngles, MP_ABDUCTION_REFERENCE_DEG, PRESET_IDS,
    SegmentMotions, SoftTissue, Subject, rotation_about,
};

use phalanx_core::capture::{
    Capture, JointPositions, JointSample, LandmarkRecording, SessionMeta, Trial, Truth,
    TruthRecording,
};
use phalanx_core::sample::{Frame, Hand, Joint, StationMap};
use serde::{Deserialize, Serialize};

/// How a simulated session is recorded: the device, the artefacts, the protocol's lengths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Which hand (a left hand is the mirror image of the right through the sagittal plane).
    pub hand: Hand,
    /// Segment roles to station numbers; unmapped roles are not reported.
    pub stations: StationMap,
    /// Device rate, Hz (the Liberty runs at 240 or 120).
    pub rate_hz: f64,
    /// Standard deviation of position noise per axis, mm.
    pub noise_pos_mm: f64,
    /// Standard deviation of orientation noise per axis (a small rotation in the receiver's
    /// frame), degrees.
    pub noise_rot_deg: f64,
    /// Scale of the soft-tissue artefact: 1 is the subject's own (0.3-1 mm and 0.3-1° at
    /// full flexion), 0 off.
    pub soft_tissue: f64,
    /// Slow whole-hand drift, the hand's sway during landmarks and a slight finger wobble.
    pub drift: bool,
    /// Probability that a station row is lost from a frame (never a whole frame).
    pub dropout_prob: f64,
    /// Over-extend the finger at the open end of each grasp.
    pub hyperextension: bool,
    /// Seed of the noise, dropouts and motions (the anatomy comes from the [`Subject`]).
    pub seed: u64,
    /// Name written into `session.json`; `None` uses the subject's id.
    pub subject_name: Option<String>,
    /// `created` of `session.json` (RFC 3339); fixed by default so output is reproducible.
    pub created: String,
    /// Grasp cycles to record (a [`LiveSubject`] grasps this many times, then holds open;
    /// `usize::MAX` grasps on for ever, for a live demonstration).
    pub grasp_cycles: usize,
    /// Length of the stylus pivot recording, s.
    pub pivot_s: f64,
    /// Length of the reference posture recording, s.
    pub reference_s: f64,
    /// Length of each landmark's recording, s.
    pub landmark_s: f64,
    /// Length of the two-receiver trial, s.
    pub two_receiver_s: f64,
    /// Also digitise the evaluation target's notches (`target_20` … `target_120` in
    /// `landmarks.csv`) and record the trial `targets`, the fingertip touching each in turn.
    pub targets: bool,
    /// Keep every n-th device frame in the stored recordings (1 keeps all): smaller files,
    /// the frame counter then jumps as if frames were lost.
    pub keep_every: usize,
    /// The Liberty's systematic error (its static accuracy as a smooth, repeatable
    /// function of each receiver's pose); `None`, the default, leaves only white noise.
    #[serde(default)]
    pub tracker_error: Option<TrackerError>,
    /// Field distortion by metal nearby; `None`, the default, is a clean set-up.
    #[serde(default)]
    pub distortion: Option<FieldDistortion>,
    /// The part of the soft-tissue artefact that is not repeatable: each sliding
    /// receiver's slide and turn vary by this fraction (RMS) over seconds, so no two
    /// grasps carry quite the same artefact. 0, the default, repeats it exactly.
    #[serde(default)]
    pub artefact_variation: f64,
    /// How the fingertip receiver is attached: on the nail (the default, rigid) or on
    /// the skin (it slides with the DIP like the others).
    #[serde(default)]
    pub distal_mount: Mount,
}

impl Default for SimConfig {
    /// Five receivers numbered 1-5, 240 Hz, 0.05 mm and 0.05° noise, the subject's
    /// soft-tissue artefact, drift on, no dropouts, no hyperextension, seed 0.
    fn default() -> Self {
        Self {
            hand: Hand::Right,
            stations: StationMap::standard(),
            rate_hz: 240.0,
            noise_pos_mm: 0.05,
            noise_rot_deg: 0.05,
            soft_tissue: 1.0,
            drift: true,
            dropout_prob: 0.0,
            hyperextension: false,
            seed: 0,
            subject_name: None,
            created: "2026-12-13T10:00:00Z".to_owned(),
            grasp_cycles: 10,
            pivot_s: 10.0,
            reference_s: 3.0,
            landmark_s: 1.0,
            two_receiver_s: 20.0,
            targets: false,
            keep_every: 1,
            tracker_error: None,
            distortion: None,
            artefact_variation: 0.0,
            distal_mount: Mount::Nail,
        }
    }
}

/// A setting the simulator cannot honour.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A rate that is not a positive finite number.
    #[error("rate {rate_hz} Hz is not a positive number")]
    BadRate {
        /// The rate given.
        rate_hz: f64,
    },
    /// A negative or non-finite noise level or artefact scale.
    #[error("{name} = {value} must be a finite number ≥ 0")]
    BadLevel {
        /// Which setting.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A dropout probability outside [0, 1].
    #[error("dropout probability {prob} is outside 0-1")]
    BadDropout {
        /// The probability given.
        prob: f64,
    },
    /// A recording length that is not a finite number ≥ 0, or `keep_every` of 0.
    #[error("{name} = {value} is not a usable length")]
    BadLength {
        /// Which setting.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

impl SimConfig {
    /// Noise, soft-tissue artefact, drift and dropouts all off: the truth holds exactly.
    pub fn noiseless() -> Self {
        Self {
            noise_pos_mm: 0.0,
            noise_rot_deg: 0.0,
            soft_tissue: 0.0,
            drift: false,
            dropout_prob: 0.0,
            ..Self::default()
        }
    }

    /// Checks every setting, naming the first one that is out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(SimError::BadRate {
                rate_hz: self.rate_hz,
            });
        }
        let tracker = self.tracker_error.unwrap_or(TrackerError {
            position_rms_mm: 0.0,
            orientation_rms_deg: 0.0,
            shared_fraction: 0.0,
        });
        let distortion = self.distortion.unwrap_or(FieldDistortion {
            position_rms_mm: 0.0,
            orientation_rms_deg: 0.0,
        });
        for (name, value) in [
            ("noise_pos_mm", self.noise_pos_mm),
            ("noise_rot_deg", self.noise_rot_deg),
            ("soft_tissue", self.soft_tissue),
            ("artefact_variation", self.artefact_variation),
            ("tracker_error.position_rms_mm", tracker.position_rms_mm),
            (
                "tracker_error.orientation_rms_deg",
                tracker.orientation_rms_deg,
            ),
            ("distortion.position_rms_mm", distortion.position_rms_mm),
            (
                "distortion.orientation_rms_deg",
                distortion.orientation_rms_deg,
            ),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::BadLevel { name, value });
            }
        }
        if !(0.0..=1.0).contains(&self.dropout_prob) {
            return Err(SimError::BadDropout {
                prob: self.dropout_prob,
            });
        }
        if !(0.0..=1.0).contains(&tracker.shared_fraction) {
            return Err(SimError::BadLevel {
                name: "tracker_error.shared_fraction",
                value: tracker.shared_fraction,
            });
        }
        for (name, value) in [
            ("pivot_s", self.pivot_s),
            ("reference_s", self.reference_s),
            ("landmark_s", self.landmark_s),
            ("two_receiver_s", self.two_receiver_s),
            ("keep_every", self.keep_every as f64),
        ] {
            if !(value.is_finite() && value >= 0.0) || (name == "keep_every" && value < 1.0) {
                return Err(SimError::BadLength { name, value });
            }
        }
        Ok(())
    }

    /// This configuration with every out-of-range setting replaced by something safe: a bad
    /// rate by 240 Hz, bad levels and lengths by 0, the dropout probability clamped to 0-1,
    /// `keep_every` at least 1.
    #[must_use]
    pub fn sanitized(self) -> Self {
        let level = |v: f64| if v.is_finite() && v >= 0.0 { v } else { 0.0 };
        Self {
            rate_hz: if self.rate_hz.is_finite() && self.rate_hz > 0.0 {
                self.rate_hz
            } else {
                240.0
            },
            noise_pos_mm: level(self.noise_pos_mm),
            noise_rot_deg: level(self.noise_rot_deg),
            soft_tissue: level(self.soft_tissue),
            artefact_variation: level(self.artefact_variation),
            tracker_error: self.tracker_error.map(|t| TrackerError {
                position_rms_mm: level(t.position_rms_mm),
                orientation_rms_deg: level(t.orientation_rms_deg),
                shared_fraction: if t.shared_fraction.is_nan() {
                    0.0
                } else {
                    t.shared_fraction.clamp(0.0, 1.0)
                },
            }),
            distortion: self.distortion.map(|d| FieldDistortion {
                position_rms_mm: level(d.position_rms_mm),
                orientation_rms_deg: level(d.orientation_rms_deg),
            }),
            dropout_prob: if self.dropout_prob.is_nan() {
                0.0
            } else {
                self.dropout_prob.clamp(0.0, 1.0)
            },
            pivot_s: level(self.pivot_s),
            reference_s: level(self.reference_s),
            landmark_s: level(self.landmark_s),
            two_receiver_s: level(self.two_receiver_s),
            keep_every: self.keep_every.max(1),
            ..self
        }
    }
}

/// A simulated session: what was captured and what was true.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedSession {
    /// The recordings, as a session folder holds them.
    pub capture: Capture,
    /// `truth.json`.
    pub truth: Truth,
    /// `truth/<recording>.joints.csv`: `stylus_pivot`, `reference`, `landmarks`, `grasp`,
    /// then each trial by name.
    pub truth_joints: Vec<TruthRecording>,
}

/// The labels recorded by [`simulate_session`], in order.
pub const LANDMARK_LABELS: [&str; 4] = ["tip", "dip", "pip", "mp"];

/// The notches of the evaluation target (thesis 4-2-3: 20 mm to 120 mm).
pub const TARGET_NOTCHES: [u32; 6] = [20, 40, 60, 80, 100, 120];

/// The name of the target trial.
pub const TARGETS_TRIAL: &str = "targets";

/// The name of the two-receiver trial.
pub const TWO_RECEIVER_TRIAL: &str = "two_receiver";

/// Frames taken from the generator for one recording, with their truth, `t_s` from 0.
struct Take {
    frames: Vec<Frame>,
    joints: Vec<JointSample>,
}

impl Take {
    fn new() -> Self {
        Self {
            frames: Vec::new(),
            joints: Vec::new(),
        }
    }

    /// Lets the subject settle into what it was told, then records `seconds`, keeping every
    /// `keep_every`-th frame; `t0` is the recording's first instant (set on first use).
    fn record(&mut self, live: &mut LiveSubject, seconds: f64, t0: &mut Option<f64>) {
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
            push_joints(&mut self.joints, &frame, &live.true_joints());
            self.frames.push(frame);
        }
    }

    fn truth(&self, name: &str) -> TruthRecording {
        TruthRecording {
            name: name.to_owned(),
            joints: self.joints.clone(),
        }
    }
}

/// The number of whole frames in `seconds` at `rate_hz`.
fn frames_in(seconds: f64, rate_hz: f64) -> usize {
    let n = (seconds * rate_hz).round();
    // Lengths and rates are sanitised finite and non-negative; a session is far below 2^52 frames.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let frames = n.max(0.0) as usize;
    frames
}

fn push_joints(out: &mut Vec<JointSample>, frame: &Frame, joints: &JointPositions) {
    out.extend(Joint::ALL.map(|joint| JointSample {
        frame: frame.frame,
        t_s: frame.t_s,
        joint,
        position: joints.get(joint),
    }));
}

/// Walks a subject through the whole capture protocol (thesis 3-2-2, FORMATS.md): stylus
/// pivot, reference posture, the landmarks `tip`, `dip`, `pip`, `mp`, ten grasps at the
/// two-second beat, and the two-receiver trial `two_receiver`; with
/// [`SimConfig::targets`] also the notches `target_20` … `target_120` as landmarks and the
/// trial `targets` (the fingertip on each notch in turn, [`REACH_S`] each, the first
/// half second of the first move not recorded). Every recording starts once
/// the subject has settled into the step; the device's frame counter runs on between them.
///
/// Built on [`LiveSubject`], so a session and a live stream of the same seed agree.
pub fn simulate_session(subject: &Subject, config: &SimConfig) -> SimulatedSession {
    let mut live = LiveSubject::new(subject.clone(), config.clone());
    let config = live.config().clone();

    live.set_activity(Activity::Rest);
    let mut pivot = Take::new();
    live.set_activity(Activity::StylusPivot);
    pivot.record(&mut live, config.pivot_s, &mut None);

    let mut reference = Take::new();
    live.set_activity(Activity::Reference);
    reference.record(&mut live, config.reference_s, &mut None);

    let mut landmarks_truth = Take::new();
    let mut landmarks = Vec::new();
    let mut t0 = None;
    let notches = if config.targets {
        TARGET_NOTCHES.to_vec()
    } else {
        Vec::new()
    };
    let labels = LANDMARK_LABELS
        .iter()
        .map(|&l| l.to_owned())
        .chain(notches.iter().map(|n| format!("target_{n}")));
    for label in labels {
        live.set_activity(Activity::Landmark(label.clone()));
        let mut take = Take::new();
        take.record(&mut live, config.landmark_s, &mut t0);
        landmarks_truth.joints.extend(take.joints);
        landmarks.push(LandmarkRecording {
            label,
            frames: take.frames,
        });
    }

    let mut grasp = Take::new();
    live.set_activity(Activity::Grasp);
    // The settling half second is the start of the grasp's lead-in hold; stop half a
    // second into the hold after the last cycle.
    let grasp_s = live.grasp_end_s() + 0.5 - TRANSITION_S;
    grasp.record(&mut live, grasp_s, &mut None);

    let mut trial = Take::new();
    live.set_activity(Activity::TwoReceiverTrial);
    trial.record(&mut live, config.two_receiver_s, &mut None);

    let mut trials = vec![Trial {
        name: TWO_RECEIVER_TRIAL.to_owned(),
        frames: trial.frames.clone(),
    }];
    let mut truth_joints = vec![
        pivot.truth("stylus_pivot"),
        reference.truth("reference"),
        landmarks_truth.truth("landmarks"),
        grasp.truth("grasp"),
        trial.truth(TWO_RECEIVER_TRIAL),
    ];
    if !notches.is_empty() {
        let mut reach = Take::new();
        let seconds = notches.len() as f64 * REACH_S - TRANSITION_S;
        live.reach_targets(notches);
        reach.record(&mut live, seconds, &mut None);
        truth_joints.push(reach.truth(TARGETS_TRIAL));
        trials.push(Trial {
            name: TARGETS_TRIAL.to_owned(),
            frames: reach.frames,
        });
    }

    live.set_activity(Activity::Rest);
    let meta = SessionMeta {
        subject: config
            .subject_name
            .clone()
            .unwrap_or_else(|| subject.id.clone()),
        hand: config.hand,
        finger: "index".to_owned(),
        rate_hz: config.rate_hz,
        stations: config.stations.clone(),
        created: config.created.clone(),
        device: "simulated".to_owned(),
        device_settings: None,
    };
    SimulatedSession {
        capture: Capture {
            meta,
            stylus_pivot: pivot.frames,
            reference: reference.frames,
            landmarks,
            grasp: grasp.frames,
            trials,
        },
        truth: live.truth(),
        truth_joints,
    }
}
