//! The guided capture protocol (thesis 3-2, ARCHITECTURE.md) as a state machine
//! that a GUI or a script drives, independent of any GUI.
//!
//! setup → stylus pivot → reference posture → landmarks (`tip`, `dip`, `pip`,
//! `mp`) → grasp (ten cycles at a two-second tempo) → model → trials.
//!
//! The machine consumes device [`Frame`]s ([`Protocol::push`]) and the user's
//! actions ([`Protocol::start`], [`Protocol::capture_landmark`], [`Protocol::stop`],
//! [`Protocol::accept`], [`Protocol::redo`]) and answers with [`Record`]s: the data
//! to write to the session folder, as it arrives, so that a recorder can stream it
//! to disk. Each step has its instructions, its live quality figure and its gate;
//! a gate that does not pass says why ([`Blocked`]) and leaves the step open to
//! be recorded again.
//!
//! ```
//! use phalanx_session::protocol::{Protocol, Step, Gates};
//! use phalanx_core::capture::SessionMeta;
//! use phalanx_core::sample::{Hand, StationMap};
//! let meta = SessionMeta {
//!     subject: "A".into(), hand: Hand::Right, finger: "index".into(), rate_hz: 240.0,
//!     stations: StationMap::standard(), created: "2026-12-13T10:00:00Z".into(),
//!     device: "simulated".into(),
//!     device_settings: None,
//! };
//! let mut protocol = Protocol::new(meta, Gates::default());
//! assert_eq!(protocol.current(), Step::Setup);
//! // No frame has arrived yet: the setup gate says so.
//! let blocked = protocol.accept().unwrap_err();
//! assert!(blocked.to_string().contains("no frame"));
//! ```

pub mod figures;
mod folder;
pub mod resume;

pub use folder::{Applied, FolderWriter, KEPT_SUFFIX, kept_path};

use figures::{CycleCounter, Metronome, PivotAccumulator, PivotSolution, StillnessWindow};
use phalanx_core::capture::{Capture, LandmarkRecording, SessionMeta};
use phalanx_core::math::{Point3, Rotation3};
use phalanx_core::model::FingerModel;
use phalanx_core::pivot::{PivotError, PivotFit, fit_pivot};
use phalanx_core::pose::{Pose, mean_rotation};
use phalanx_core::sample::{Frame, Segment, Station};
use std::collections::BTreeMap;
use std::fmt;

/// The steps of a session, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Step {
    /// Subject, hand, finger, station roles, device; every receiver seen.
    Setup,
    /// Stylus pivot calibration (thesis 3-1-1).
    StylusPivot,
    /// The static reference posture: hand flat, finger stretched (thesis 2-2-3).
    Reference,
    /// The stylus on the dorsal landmarks `tip`, `dip`, `pip`, `mp` (thesis 3-2-1).
    Landmarks,
    /// Ten flexion-extension cycles at a two-second tempo (thesis 3-2-2).
    Grasp,
    /// The skeletal model, built from the recordings (thesis 4-1).
    Model,
    /// Two-receiver trials (thesis chapter 5).
    Trials,
}

impl Step {
    /// Every step, in protocol order.
    pub const ALL: [Step; 7] = [
        Step::Setup,
        Step::StylusPivot,
        Step::Reference,
        Step::Landmarks,
        Step::Grasp,
        Step::Model,
        Step::Trials,
    ];

    /// The step's title as the user reads it.
    pub fn title(self) -> &'static str {
        match self {
            Step::Setup => "Setup",
            Step::StylusPivot => "Stylus pivot",
            Step::Reference => "Reference posture",
            Step::Landmarks => "Landmarks",
            Step::Grasp => "Grasp",
            Step::Model => "Model",
            Step::Trials => "Trials",
        }
    }

    fn index(self) -> usize {
        Step::ALL.iter().position(|&s| s == self).unwrap_or(0)
    }

    /// The step before this one, if any.
    pub fn previous(self) -> Option<Step> {
        self.index().checked_sub(1).map(|i| Step::ALL[i])
    }
}

impl fmt::Display for Step {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.title())
    }
}

/// The landmark labels of the protocol, distal to proximal as they are digitised.
pub const LANDMARKS: [&str; 4] = ["tip", "dip", "pip", "mp"];

/// Where a landmark is on the finger, in words a subject can follow.
pub fn landmark_description(label: &str) -> &'static str {
    match label {
        "tip" => "the middle of the distal edge of the nail",
        "dip" => "the middle of the skin crease over the last finger joint (DIP)",
        "pip" => "the middle of the skin crease over the middle finger joint (PIP)",
        "mp" => "the middle of the crease over the knuckle (MP)",
        _ => "the landmark",
    }
}

/// The receiver whose frame a landmark is expressed in for its repeatability:
/// a receiver on the segment under the landmark (FORMATS.md, landmarks.csv).
fn landmark_segment(label: &str) -> Segment {
    match label {
        "tip" => Segment::Distal,
        "dip" => Segment::Middle,
        "pip" => Segment::Proximal,
        _ => Segment::Dorsum,
    }
}

/// How a step stands, as the side panel shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StepStatus {
    /// Accepted.
    Done,
    /// The step the user is on.
    Current,
    /// Not yet reachable, with the reason.
    Waiting(String),
}

/// The thresholds and durations of the gates. The defaults follow the thesis
/// (pivot 1 mm, ten cycles at 2 s) and the simulated device's noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Gates {
    /// Largest accepted pivot RMS, mm (thesis: 0.5 mm mean).
    pub pivot_rms_mm: f64,
    /// Fewest frames for a pivot.
    pub pivot_min_frames: usize,
    /// Least swing of the stylus, degrees: below it the tip is ill-determined.
    pub pivot_min_swing_deg: f64,
    /// Largest accepted stillness (worst receiver's RMS deviation), mm.
    pub still_rms_mm: f64,
    /// The stillness figure's sliding window, seconds.
    pub stillness_window_s: f64,
    /// How long the reference posture is recorded, seconds.
    pub reference_duration_s: f64,
    /// How long each landmark is recorded, seconds.
    pub landmark_duration_s: f64,
    /// Largest accepted landmark repeatability (RMS spread of the tip points), mm.
    pub landmark_repeatability_mm: f64,
    /// Cycles the grasp asks for.
    pub grasp_cycles: usize,
    /// The metronome's period, seconds.
    pub grasp_period_s: f64,
    /// The least flexion for a cycle to count, degrees.
    pub min_cycle_range_deg: f64,
    /// How long the grasp keeps recording after the last cycle, seconds: the
    /// live counter completes a cycle before the finger is fully open, and the
    /// model's cycle extraction needs the whole extension.
    pub grasp_tail_s: f64,
    /// How recently every mapped station must have been seen for setup, seconds.
    pub station_seen_within_s: f64,
}

impl Default for Gates {
    fn default() -> Self {
        Self {
            pivot_rms_mm: 1.0,
            pivot_min_frames: 480,
            pivot_min_swing_deg: 15.0,
            still_rms_mm: 1.0,
            stillness_window_s: 1.0,
            reference_duration_s: 2.0,
            landmark_duration_s: 0.5,
            landmark_repeatability_mm: 1.0,
            grasp_cycles: 10,
            grasp_period_s: 2.0,
            min_cycle_range_deg: 20.0,
            grasp_tail_s: 1.0,
            station_seen_within_s: 1.0,
        }
    }
}

/// A file of the session folder that the protocol records into (FORMATS.md).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RecordingFile {
    /// `stylus_pivot.csv`.
    StylusPivot,
    /// `reference.csv`.
    Reference,
    /// `landmarks.csv`.
    Landmarks,
    /// `grasp.csv`.
    Grasp,
    /// `trials/<name>.csv`.
    Trial(String),
}

impl RecordingFile {
    /// The path inside the session folder.
    pub fn relative_path(&self) -> String {
        match self {
            RecordingFile::StylusPivot => "stylus_pivot.csv".into(),
            RecordingFile::Reference => "reference.csv".into(),
            RecordingFile::Landmarks => "landmarks.csv".into(),
            RecordingFile::Grasp => "grasp.csv".into(),
            RecordingFile::Trial(name) => format!("trials/{name}.csv"),
        }
    }
}

/// What to write to the session folder, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// `session.json`, written when setup is accepted.
    Meta(SessionMeta),
    /// Start the file afresh under its temporary name; a file already being
    /// written is truncated (the step is recorded again).
    Begin(RecordingFile),
    /// One frame of the file, its `t_s` already from the file's first frame;
    /// `label` for `landmarks.csv`.
    Frame {
        /// The file.
        file: RecordingFile,
        /// The landmark label (landmarks.csv only).
        label: Option<String>,
        /// The frame.
        frame: Frame,
    },
    /// The recording is complete and accepted: flush it and rename it into place.
    Finish(RecordingFile),
    /// Abandon the file being written (its temporary name); a file already in
    /// place stays until a new recording is finished.
    Discard(RecordingFile),
}

/// Why a gate or an action does not pass. Every message says what to do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Blocked {
    /// The station map lacks a role the protocol needs.
    #[error("no station is assigned to the {segment} receiver: assign one in the setup")]
    RoleUnmapped {
        /// The role.
        segment: Segment,
    },
    /// No frame has come from the device.
    #[error("no frame from the device yet: check that it is connected and streaming")]
    NoFrames,
    /// Mapped stations that have not been seen recently.
    #[error("receivers not seen in the last {within_s} s: {}; check their cables", list_stations(.missing))]
    StationsNotSeen {
        /// `(role, station)` of each receiver missing.
        missing: Vec<(Segment, Station)>,
        /// The window, seconds.
        within_s: f64,
    },
    /// The action belongs to another step.
    #[error("{action} belongs to {step}, but the current step is {current}")]
    NotCurrent {
        /// What was asked.
        action: &'static str,
        /// The step it belongs to.
        step: Step,
        /// The current step.
        current: Step,
    },
    /// A step cannot be entered before the one it follows is done.
    #[error("{step} waits for {waits_for}")]
    Waiting {
        /// The step asked for.
        step: Step,
        /// The step it waits for.
        waits_for: Step,
    },
    /// Nothing recorded yet.
    #[error("nothing recorded yet for {step}: press Start")]
    NothingRecorded {
        /// The step.
        step: Step,
    },
    /// Too few frames.
    #[error("only {got} frames recorded, {needed} needed: keep going")]
    TooFewFrames {
        /// Frames recorded.
        got: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The stylus was not swung enough.
    #[error(
        "the stylus swung only {swing_deg:.1}°, {needed_deg:.0}° needed: swing it wider, tip still in the dimple"
    )]
    TooLittleSwing {
        /// Largest swing seen, degrees.
        swing_deg: f64,
        /// Swing needed, degrees.
        needed_deg: f64,
    },
    /// The pivot system is singular.
    #[error("the pivot is not determined yet: swing the stylus in a cone, tip still in the dimple")]
    PivotUndetermined,
    /// The pivot residual is too high.
    #[error(
        "pivot RMS {rms_mm:.2} mm is above {limit_mm:.2} mm: keep the tip fixed in the dimple and redo"
    )]
    PivotRms {
        /// The RMS, mm.
        rms_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// The hand moved during the reference posture.
    #[error(
        "the hand moved: stillness {stillness_mm:.2} mm is above {limit_mm:.2} mm; rest the hand flat, keep still and redo"
    )]
    HandMoving {
        /// Worst receiver's RMS deviation, mm.
        stillness_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// A recording is still running.
    #[error("{step} is still recording: wait for it to finish or press Stop")]
    StillRecording {
        /// The step.
        step: Step,
    },
    /// Landmarks not captured.
    #[error("landmarks not captured yet: {}", .labels.join(", "))]
    LandmarkMissing {
        /// The labels still missing.
        labels: Vec<String>,
    },
    /// A landmark that is not one of the protocol's.
    #[error("unknown landmark {label:?} (expected tip, dip, pip or mp)")]
    UnknownLandmark {
        /// The label asked for.
        label: String,
    },
    /// A landmark captured with too much spread.
    #[error(
        "landmark {label} spread {repeatability_mm:.2} mm, above {limit_mm:.2} mm: hold the stylus still on it and capture it again"
    )]
    LandmarkRepeatability {
        /// The label.
        label: String,
        /// Its RMS spread, mm.
        repeatability_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// A landmark whose frames lacked the stylus or its receiver.
    #[error(
        "landmark {label}: the stylus or the {segment} receiver was missing from every frame; capture it again"
    )]
    LandmarkUnseen {
        /// The label.
        label: String,
        /// The receiver the landmark is expressed in.
        segment: Segment,
    },
    /// Too few grasp cycles.
    #[error("only {cycles} of {needed} grasp cycles: redo the grasp and follow the metronome")]
    TooFewCycles {
        /// Cycles counted.
        cycles: usize,
        /// Cycles needed.
        needed: usize,
    },
    /// The model has not been built.
    #[error("the model has not been built yet: press Build model")]
    NoModel,
    /// The model failed to build.
    #[error("the model could not be built: {reason}")]
    ModelFailed {
        /// The builder's message.
        reason: String,
    },
}

fn list_stations(missing: &[(Segment, Station)]) -> String {
    missing
        .iter()
        .map(|(seg, st)| format!("{seg} (station {st})"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A step's live quality figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quality {
    /// What it measures, as the user reads it.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// Its unit (`mm`, `cycles`, `receivers`).
    pub unit: &'static str,
    /// The gate's limit.
    pub limit: f64,
    /// Whether lower values are better (RMS) or higher (cycles).
    pub lower_is_better: bool,
}

impl Quality {
    /// Whether the figure passes its limit.
    pub fn passes(&self) -> bool {
        if self.lower_is_better {
            self.value <= self.limit
        } else {
            self.value >= self.limit
        }
    }
}

/// Where a recording step is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Not recording, nothing recorded.
    Idle,
    /// Recording.
    Recording,
    /// A recording waits to be accepted.
    Recorded,
}

/// One landmark's capture, as the landmarks table shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkStatus {
    /// `tip`, `dip`, `pip` or `mp`.
    pub label: &'static str,
    /// Frames captured (0: not captured).
    pub frames: usize,
    /// RMS spread of the tip points in the landmark's receiver frame, mm.
    pub repeatability_mm: Option<f64>,
    /// The averaged landmark in the world frame, mm.
    pub world_mm: Option<Point3>,
}

#[derive(Debug, Clone)]
struct Active {
    file: RecordingFile,
    label: Option<String>,
    start_t_s: Option<f64>,
    frames: usize,
    /// What is added to a landmark's frame numbers and times so that the file
    /// runs on from the labels before it when the device's counter restarted
    /// (a reopened session, a reconnected tracker).
    shift: Option<(u64, f64)>,
}

/// The guided session: see the module documentation.
#[derive(Debug, Clone)]
pub struct Protocol {
    meta: SessionMeta,
    gates: Gates,
    current: Step,
    done: [bool; 7],
    last_seen: BTreeMap<Station, f64>,
    last_t_s: Option<f64>,
    active: Option<Active>,
    pivot: PivotAccumulator,
    pivot_frames: Vec<Frame>,
    pivot_tip: Option<PivotSolution>,
    pivot_fit: Option<PivotFit>,
    stillness: StillnessWindow,
    reference_frames: Vec<Frame>,
    reference_still: StillnessWindow,
    landmarks: Vec<LandmarkRecording>,
    grasp: CycleCounter,
    grasp_frames: Vec<Frame>,
    grasp_done_t_s: Option<f64>,
    model: Option<Result<FingerModel, String>>,
    trials: Vec<String>,
}

impl Protocol {
    /// A session at its setup step.
    pub fn new(meta: SessionMeta, gates: Gates) -> Self {
        let stillness = StillnessWindow::new(gates.stillness_window_s);
        let reference_still = StillnessWindow::new(f64::INFINITY);
        let grasp = CycleCounter::new(None, gates.min_cycle_range_deg);
        Self {
            meta,
            gates,
            current: Step::Setup,
            done: [false; 7],
            last_seen: BTreeMap::new(),
            last_t_s: None,
            active: None,
            pivot: PivotAccumulator::new(),
            pivot_frames: Vec::new(),
            pivot_tip: None,
            pivot_fit: None,
            stillness,
            reference_frames: Vec::new(),
            reference_still,
            landmarks: Vec::new(),
            grasp,
            grasp_frames: Vec::new(),
            grasp_done_t_s: None,
            model: None,
            trials: Vec::new(),
        }
    }

    /// The session's description.
    pub fn meta(&self) -> &SessionMeta {
        &self.meta
    }

    /// The gates in force.
    pub fn gates(&self) -> &Gates {
        &self.gates
    }

    /// Changes the session's description; only during setup, since every
    /// recording depends on the station roles.
    pub fn set_meta(&mut self, meta: SessionMeta) -> Result<(), Blocked> {
        self.require_current("changing the setup", Step::Setup)?;
        self.meta = meta;
        Ok(())
    }

    /// The step the user is on.
    pub fn current(&self) -> Step {
        self.current
    }

    /// Whether a step has been accepted.
    pub fn is_done(&self, step: Step) -> bool {
        self.done[step.index()]
    }

    /// How a step stands.
    pub fn status(&self, step: Step) -> StepStatus {
        if step == self.current {
            StepStatus::Current
        } else if self.is_done(step) {
            StepStatus::Done
        } else {
            let waits_for = Step::ALL
                .iter()
                .copied()
                .take_while(|&s| s != step)
                .find(|&s| !self.is_done(s))
                .unwrap_or(self.current);
            StepStatus::Waiting(format!("waits for {waits_for}"))
        }
    }

    /// Where the current step's recording is.
    pub fn phase(&self) -> Phase {
        if self.active.is_some() {
            return Phase::Recording;
        }
        let recorded = match self.current {
            Step::StylusPivot => !self.pivot_frames.is_empty(),
            Step::Reference => !self.reference_frames.is_empty(),
            Step::Landmarks => !self.landmarks.is_empty(),
            Step::Grasp => !self.grasp_frames.is_empty(),
            Step::Model => self.model.is_some(),
            Step::Setup | Step::Trials => false,
        };
        if recorded {
            Phase::Recorded
        } else {
            Phase::Idle
        }
    }

    /// The current step's instructions, in words a subject can follow.
    pub fn instructions(&self) -> String {
        let st = |seg: Segment| {
            self.meta
                .stations
                .station(seg)
                .map_or_else(|| "(unassigned)".to_owned(), |s| s.to_string())
        };
        match self.current {
            Step::Setup => format!(
                "Tape receiver {} on the back of the hand, receiver {} on the first finger bone, \
                 receiver {} on the middle bone and receiver {} on the fingernail; the stylus is \
                 receiver {}. Rest the hand on the table. When every receiver shows as seen, press Next.",
                st(Segment::Dorsum),
                st(Segment::Proximal),
                st(Segment::Middle),
                st(Segment::Distal),
                st(Segment::Stylus),
            ),
            Step::StylusPivot => format!(
                "Put the stylus tip in the pivot dimple and press Start. Keep the tip in the dimple \
                 and swing the stylus slowly in a wide cone. When the pivot RMS is below {:.1} mm, press Next.",
                self.gates.pivot_rms_mm
            ),
            Step::Reference => format!(
                "Lay the hand flat on the table with the finger stretched, and keep completely still. \
                 When the stillness figure is green, press Start and hold still for {:.0} seconds.",
                self.gates.reference_duration_s
            ),
            Step::Landmarks => match self.next_landmark() {
                Some(label) => format!(
                    "Keep the hand in the reference posture. Rest the stylus tip on {} and press \
                     Capture {label}; keep the stylus still until it is captured.",
                    landmark_description(label)
                ),
                None => "All landmarks are captured. Capture any again if its spread is high, \
                         otherwise press Next."
                    .to_owned(),
            },
            Step::Grasp => format!(
                "Press Start, then close and open the finger with the metronome: close while the bar \
                 says Flex, open while it says Extend, one full grasp every {:.0} seconds. \
                 Recording stops by itself after {} grasps.",
                self.gates.grasp_period_s, self.gates.grasp_cycles
            ),
            Step::Model => "Press Build model. Check the quality table; redo any step whose \
                            figure is poor, then press Next."
                .to_owned(),
            Step::Trials => {
                "The proximal and middle receivers may be removed now. Press Start trial, \
                             move the finger freely, and press Stop trial when done."
                    .to_owned()
            }
        }
    }

    /// The current step's live quality figure, if it has one yet.
    pub fn quality(&self) -> Option<Quality> {
        self.step_quality(self.current)
    }

    /// A step's quality figure: live while it is current, the recorded one's
    /// once it is done (or recomputed from the files of a reopened session).
    pub fn step_quality(&self, step: Step) -> Option<Quality> {
        match step {
            Step::Setup => {
                let mapped = self.meta.stations.iter().count();
                let seen = mapped - self.unseen_stations().len();
                Some(Quality {
                    name: "receivers seen",
                    value: seen as f64,
                    unit: "receivers",
                    limit: mapped as f64,
                    lower_is_better: false,
                })
            }
            Step::StylusPivot => self.pivot().map(|s| Quality {
                name: "pivot RMS",
                value: s.rms_mm,
                unit: "mm",
                limit: self.gates.pivot_rms_mm,
                lower_is_better: true,
            }),
            Step::Reference => {
                let live = step == self.current
                    && (self.reference_frames.is_empty() || self.active.is_some());
                let still = if live {
                    self.stillness.stillness_mm()
                } else {
                    self.reference_still.stillness_mm()
                };
                still.map(|value| Quality {
                    name: "stillness",
                    value,
                    unit: "mm",
                    limit: self.gates.still_rms_mm,
                    lower_is_better: true,
                })
            }
            Step::Landmarks => {
                let worst = self
                    .landmark_statuses()
                    .iter()
                    .filter_map(|l| l.repeatability_mm)
                    .reduce(f64::max)?;
                Some(Quality {
                    name: "worst landmark spread",
                    value: worst,
                    unit: "mm",
                    limit: self.gates.landmark_repeatability_mm,
                    lower_is_better: true,
                })
            }
            Step::Grasp => Some(Quality {
                name: "grasp cycles",
                value: self.grasp.cycles() as f64,
                unit: "cycles",
                limit: self.gates.grasp_cycles as f64,
                lower_is_better: false,
            }),
            Step::Model | Step::Trials => None,
        }
    }

    /// The stylus pivot so far (or accepted).
    pub fn pivot(&self) -> Option<PivotSolution> {
        self.pivot_tip.or_else(|| self.pivot.solve())
    }

    /// The accepted pivot calibration, with the method's quality figures.
    pub fn pivot_fit(&self) -> Option<&PivotFit> {
        self.pivot_fit.as_ref()
    }

    /// How far the stylus has swung in the pivot recording, degrees.
    pub fn pivot_swing_deg(&self) -> f64 {
        self.pivot.swing_deg()
    }

    /// Frames recorded so far for a step (landmarks: every label's; trials: the
    /// one recording now), without copying them.
    pub fn frames(&self, step: Step) -> usize {
        match step {
            Step::StylusPivot => self.pivot_frames.len(),
            Step::Reference => self.reference_frames.len(),
            Step::Landmarks => self.landmarks.iter().map(|r| r.frames.len()).sum(),
            Step::Grasp => self.grasp_frames.len(),
            Step::Trials => match &self.active {
                Some(Active {
                    file: RecordingFile::Trial(_),
                    frames,
                    ..
                }) => *frames,
                _ => 0,
            },
            Step::Setup | Step::Model => 0,
        }
    }

    /// The grasp cycles counted so far.
    pub fn cycles(&self) -> usize {
        self.grasp.cycles()
    }

    /// The latest distal-to-dorsum angle of the grasp, degrees.
    pub fn grasp_angle_deg(&self) -> Option<f64> {
        self.grasp.angle_deg()
    }

    /// The metronome, while the grasp records.
    pub fn metronome(&self) -> Option<Metronome> {
        let active = self.active.as_ref()?;
        if active.file != RecordingFile::Grasp {
            return None;
        }
        let elapsed_s = match (active.start_t_s, self.last_t_s) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        Some(Metronome {
            period_s: self.gates.grasp_period_s,
            elapsed_s,
        })
    }

    /// The label being captured, while a landmark records.
    pub fn capturing_landmark(&self) -> Option<&str> {
        self.active.as_ref()?.label.as_deref()
    }

    /// The first landmark not yet captured, in protocol order.
    pub fn next_landmark(&self) -> Option<&'static str> {
        LANDMARKS
            .into_iter()
            .find(|l| !self.landmarks.iter().any(|r| r.label == *l))
    }

    /// The trials recorded so far (file stems).
    pub fn trials(&self) -> &[String] {
        &self.trials
    }

    /// The name the next trial will take.
    pub fn next_trial_name(&self) -> String {
        // The first name not taken: a reopened session may hold any trials.
        // n names, n + 1 candidates: one is free.
        (0..=self.trials.len())
            .map(|n| match n {
                0 => "two_receiver".to_owned(),
                n => format!("two_receiver_{}", n + 1),
            })
            .find(|name| !self.trials.contains(name))
            .unwrap_or_default()
    }

    /// The model, once built (or its failure).
    pub fn model(&self) -> Option<&Result<FingerModel, String>> {
        self.model.as_ref()
    }

    /// Every landmark's capture, in protocol order.
    pub fn landmark_statuses(&self) -> Vec<LandmarkStatus> {
        LANDMARKS
            .into_iter()
            .map(|label| {
                let rec = self.landmarks.iter().find(|r| r.label == label);
                let (repeatability_mm, world_mm) = rec
                    .and_then(|r| self.landmark_figures(r))
                    .map_or((None, None), |(s, w)| (Some(s), Some(w)));
                LandmarkStatus {
                    label,
                    frames: rec.map_or(0, |r| r.frames.len()),
                    repeatability_mm,
                    world_mm,
                }
            })
            .collect()
    }

    /// The stylus tip in the world at a frame, once the pivot is known.
    pub fn stylus_tip(&self, frame: &Frame) -> Option<Point3> {
        let q = self.pivot()?.tip_in_sensor_mm;
        let stylus = frame.pose(self.meta.stations.station(Segment::Stylus)?)?;
        Some(stylus.transform_point(&Point3::from(q)))
    }

    /// Repeatability (spread in the landmark's receiver frame) and world mean.
    fn landmark_figures(&self, rec: &LandmarkRecording) -> Option<(f64, Point3)> {
        let q = Point3::from(self.pivot()?.tip_in_sensor_mm);
        let stylus = self.meta.stations.station(Segment::Stylus)?;
        let carrier = self
            .meta
            .stations
            .station(landmark_segment(&rec.label))
            .or_else(|| self.meta.stations.station(Segment::Dorsum))?;
        let mut local = Vec::new();
        let mut world = Vec::new();
        for f in &rec.frames {
            let (Some(s), Some(c)) = (f.pose(stylus), f.pose(carrier)) else {
                continue;
            };
            let p = s.transform_point(&q);
            world.push(p);
            local.push(c.inverse_transform_point(&p));
        }
        Some((
            figures::rms_spread_mm(&local)?,
            figures::mean_point(&world)?,
        ))
    }

    fn require_current(&self, action: &'static str, step: Step) -> Result<(), Blocked> {
        if self.current == step {
            Ok(())
        } else {
            Err(Blocked::NotCurrent {
                action,
                step,
                current: self.current,
            })
        }
    }

    fn unseen_stations(&self) -> Vec<(Segment, Station)> {
        let now = self.last_t_s.unwrap_or(f64::NEG_INFINITY);
        self.meta
            .stations
            .iter()
            .filter(|(_, st)| {
                self.last_seen
                    .get(st)
                    .is_none_or(|t| now - t > self.gates.station_seen_within_s)
            })
            .collect()
    }

    fn hand_positions(&self, frame: &Frame) -> Vec<Option<phalanx_core::math::Vector3>> {
        [
            Segment::Dorsum,
            Segment::Proximal,
            Segment::Middle,
            Segment::Distal,
        ]
        .into_iter()
        .filter_map(|seg| self.meta.stations.station(seg))
        .map(|st| frame.pose(st).map(|p| p.translation))
        .collect()
    }

    /// The distal-in-dorsum rotation at the reference posture, once captured.
    fn reference_relative(&self) -> Option<Rotation3> {
        let d = self.meta.stations.station(Segment::Dorsum)?;
        let t = self.meta.stations.station(Segment::Distal)?;
        let rel: Vec<Rotation3> = self
            .reference_frames
            .iter()
            .filter_map(|f| Some(f.pose(d)?.rotation.inverse() * f.pose(t)?.rotation))
            .collect();
        mean_rotation(&rel)
    }

    /// Takes one device frame: updates the live figures and, while a step
    /// records, answers with the frame to write. Recordings with a set length
    /// (reference, landmarks) and the grasp (at its tenth cycle) stop themselves.
    pub fn push(&mut self, frame: &Frame) -> Vec<Record> {
        // A device clock that restarts (a reconnect) must not make stations look stale.
        if self.last_t_s.is_some_and(|t| frame.t_s < t) {
            self.last_seen.clear();
        }
        self.last_t_s = Some(frame.t_s);
        for st in frame.stations() {
            self.last_seen.insert(st, frame.t_s);
        }
        let positions = self.hand_positions(frame);
        self.stillness.push(frame.t_s, positions.clone());

        let Some(active) = self.active.as_mut() else {
            return Vec::new();
        };
        let start = *active.start_t_s.get_or_insert(frame.t_s);
        active.frames += 1;
        // The time the recording covers: each frame stands for one sampling
        // period, so that 2 s at 240 Hz is 480 frames. Half a period of slack
        // absorbs a device clock that rounds its timestamps.
        let covered_s = frame.t_s - start + 1.5 / self.meta.rate_hz.max(1.0);
        let file = active.file.clone();
        let label = active.label.clone();
        let mut out = Vec::new();
        let mut stop = false;
        match &file {
            RecordingFile::StylusPivot => {
                if let Some(p) = self
                    .meta
                    .stations
                    .station(Segment::Stylus)
                    .and_then(|st| frame.pose(st))
                {
                    self.pivot.push(p);
                }
                self.pivot_frames.push(frame.clone());
                out.push(rebased(file, None, frame, start));
            }
            RecordingFile::Reference => {
                self.reference_still.push(frame.t_s, positions);
                self.reference_frames.push(frame.clone());
                out.push(rebased(file, None, frame, start));
                stop = covered_s >= self.gates.reference_duration_s;
            }
            RecordingFile::Landmarks => {
                let label_s = label.clone().unwrap_or_default();
                let shift = if let Some(shift) = active.shift {
                    shift
                } else {
                    let shift = landmark_shift(&self.landmarks, &label_s, frame, self.meta.rate_hz);
                    active.shift = Some(shift);
                    shift
                };
                let frame = &shifted(frame, shift);
                let t0 = self.landmarks_t0().unwrap_or(frame.t_s);
                if let Some(rec) = self.landmarks.iter_mut().find(|r| r.label == label_s) {
                    rec.frames.push(frame.clone());
                }
                out.push(rebased(file, label, frame, t0));
                stop = covered_s >= self.gates.landmark_duration_s;
            }
            RecordingFile::Grasp => {
                let st = &self.meta.stations;
                if let (Some(d), Some(t)) = (
                    st.station(Segment::Dorsum).and_then(|s| frame.pose(s)),
                    st.station(Segment::Distal).and_then(|s| frame.pose(s)),
                ) {
                    self.grasp.push(d, t);
                }
                self.grasp_frames.push(frame.clone());
                out.push(rebased(file, None, frame, start));
                if self.grasp.cycles() >= self.gates.grasp_cycles {
                    let done_at = *self.grasp_done_t_s.get_or_insert(frame.t_s);
                    stop = frame.t_s - done_at >= self.gates.grasp_tail_s;
                }
            }
            RecordingFile::Trial(_) => out.push(rebased(file, None, frame, start)),
        }
        if stop {
            self.active = None;
        }
        out
    }

    fn landmarks_t0(&self) -> Option<f64> {
        self.landmarks
            .iter()
            .filter_map(|r| r.frames.first())
            .map(|f| f.t_s)
            .reduce(f64::min)
    }

    /// Starts (or starts again) the current step's recording: the pivot, the
    /// reference posture, the grasp or a trial. Landmarks use
    /// [`Protocol::capture_landmark`]; the model is set with [`Protocol::set_model`].
    pub fn start(&mut self) -> Result<Vec<Record>, Blocked> {
        let file = match self.current {
            Step::StylusPivot => {
                self.pivot = PivotAccumulator::new();
                self.pivot_frames.clear();
                self.pivot_tip = None;
                self.pivot_fit = None;
                RecordingFile::StylusPivot
            }
            Step::Reference => {
                self.reference_frames.clear();
                self.reference_still.clear();
                RecordingFile::Reference
            }
            Step::Grasp => {
                self.grasp_frames.clear();
                self.grasp_done_t_s = None;
                self.grasp =
                    CycleCounter::new(self.reference_relative(), self.gates.min_cycle_range_deg);
                RecordingFile::Grasp
            }
            Step::Trials => {
                if let Some(Active {
                    file: RecordingFile::Trial(_),
                    ..
                }) = &self.active
                {
                    return Err(Blocked::StillRecording { step: Step::Trials });
                }
                RecordingFile::Trial(self.next_trial_name())
            }
            step @ (Step::Setup | Step::Landmarks | Step::Model) => {
                return Err(Blocked::NotCurrent {
                    action: "Start",
                    step: if step == Step::Landmarks {
                        Step::Landmarks
                    } else {
                        Step::StylusPivot
                    },
                    current: step,
                });
            }
        };
        self.active = Some(Active {
            file: file.clone(),
            label: None,
            start_t_s: None,
            frames: 0,
            shift: None,
        });
        Ok(vec![Record::Begin(file)])
    }

    /// Captures one landmark (again, if it was captured before): the next
    /// `landmark_duration_s` of frames are its rows in `landmarks.csv`.
    pub fn capture_landmark(&mut self, label: &str) -> Result<Vec<Record>, Blocked> {
        self.require_current("Capture", Step::Landmarks)?;
        let Some(label) = LANDMARKS.into_iter().find(|l| *l == label) else {
            return Err(Blocked::UnknownLandmark {
                label: label.to_owned(),
            });
        };
        if self.active.is_some() {
            return Err(Blocked::StillRecording {
                step: Step::Landmarks,
            });
        }
        let mut out = Vec::new();
        let recapture = self.landmarks.iter().any(|r| r.label == label);
        if recapture || self.landmarks.is_empty() {
            // The file is long format grouped by label: a recaptured label
            // restarts it with the other labels' rows replayed, in capture order.
            self.landmarks.retain(|r| r.label != label);
            out.push(Record::Begin(RecordingFile::Landmarks));
            let t0 = self.landmarks_t0();
            for rec in &self.landmarks {
                for f in &rec.frames {
                    out.push(rebased(
                        RecordingFile::Landmarks,
                        Some(rec.label.clone()),
                        f,
                        t0.unwrap_or(f.t_s),
                    ));
                }
            }
        }
        self.landmarks.push(LandmarkRecording {
            label: label.to_owned(),
            frames: Vec::new(),
        });
        self.active = Some(Active {
            file: RecordingFile::Landmarks,
            label: Some(label.to_owned()),
            start_t_s: None,
            frames: 0,
            shift: None,
        });
        Ok(out)
    }

    /// Stops the current recording. A trial is complete when stopped and is
    /// finished into place; other steps wait for [`Protocol::accept`].
    pub fn stop(&mut self) -> Vec<Record> {
        match self.active.take() {
            Some(Active {
                file: file @ RecordingFile::Trial(_),
                ..
            }) => {
                if let RecordingFile::Trial(name) = &file {
                    self.trials.push(name.clone());
                }
                vec![Record::Finish(file)]
            }
            Some(Active { file, label, .. }) => {
                // A landmark stopped before its time is still a capture: its
                // spread decides. One stopped before any frame is no capture.
                if let Some(label) = label {
                    self.landmarks
                        .retain(|r| r.label != label || !r.frames.is_empty());
                }
                let _ = file;
                Vec::new()
            }
            None => Vec::new(),
        }
    }

    /// The model step's input: every recording so far, as a [`Capture`].
    pub fn capture(&self) -> Capture {
        Capture {
            meta: self.meta.clone(),
            stylus_pivot: self.pivot_frames.clone(),
            reference: self.reference_frames.clone(),
            landmarks: self.landmarks.clone(),
            grasp: self.grasp_frames.clone(),
            trials: Vec::new(),
        }
    }

    /// The outcome of building the model (built elsewhere, e.g. on a worker thread).
    pub fn set_model(&mut self, model: Result<FingerModel, String>) -> Result<(), Blocked> {
        self.require_current("Build model", Step::Model)?;
        self.model = Some(model);
        Ok(())
    }

    /// Checks the current step's gate; when it passes, the step is done, its
    /// file is finished into place and the next step not done becomes current.
    pub fn accept(&mut self) -> Result<Vec<Record>, Blocked> {
        if let Some(active) = &self.active {
            // The pivot and a trial have no set length: Next ends them.
            if matches!(active.file, RecordingFile::StylusPivot) {
                self.active = None;
            } else {
                return Err(Blocked::StillRecording { step: self.current });
            }
        }
        let mut out = Vec::new();
        match self.current {
            Step::Setup => {
                self.check_setup()?;
                out.push(Record::Meta(self.meta.clone()));
            }
            Step::StylusPivot => {
                let fit = self.check_pivot()?;
                self.set_pivot_fit(fit);
                out.push(Record::Finish(RecordingFile::StylusPivot));
            }
            Step::Reference => {
                self.check_reference()?;
                out.push(Record::Finish(RecordingFile::Reference));
            }
            Step::Landmarks => {
                self.check_landmarks()?;
                out.push(Record::Finish(RecordingFile::Landmarks));
            }
            Step::Grasp => {
                self.check_grasp()?;
                out.push(Record::Finish(RecordingFile::Grasp));
            }
            Step::Model => self.check_model()?,
            // Trials are open-ended: there is nothing after them.
            Step::Trials => return Ok(out),
        }
        self.done[self.current.index()] = true;
        self.current = Step::ALL
            .into_iter()
            .find(|&s| !self.is_done(s))
            .unwrap_or(Step::Trials);
        Ok(out)
    }

    /// The setup gate: every role mapped, frames arriving, every receiver seen.
    fn check_setup(&self) -> Result<(), Blocked> {
        self.check_roles()?;
        if self.last_t_s.is_none() {
            return Err(Blocked::NoFrames);
        }
        let missing = self.unseen_stations();
        if !missing.is_empty() {
            return Err(Blocked::StationsNotSeen {
                missing,
                within_s: self.gates.station_seen_within_s,
            });
        }
        Ok(())
    }

    fn check_roles(&self) -> Result<(), Blocked> {
        for seg in Segment::ALL {
            if self.meta.stations.station(seg).is_none() {
                return Err(Blocked::RoleUnmapped { segment: seg });
            }
        }
        Ok(())
    }

    fn set_pivot_fit(&mut self, fit: PivotFit) {
        self.pivot_tip = Some(PivotSolution {
            tip_in_sensor_mm: fit.tip_in_sensor_mm,
            pivot_mm: fit.pivot_world,
            rms_mm: fit.rms_mm,
            frames: fit.frames_used,
        });
        self.pivot_fit = Some(fit);
    }

    /// The reference gate: recorded, and the hand still over the whole recording.
    fn check_reference(&self) -> Result<(), Blocked> {
        if self.reference_frames.is_empty() {
            return Err(Blocked::NothingRecorded {
                step: Step::Reference,
            });
        }
        let stillness_mm = self.reference_still.stillness_mm().unwrap_or(f64::INFINITY);
        if stillness_mm > self.gates.still_rms_mm {
            return Err(Blocked::HandMoving {
                stillness_mm,
                limit_mm: self.gates.still_rms_mm,
            });
        }
        Ok(())
    }

    /// The landmarks gate: all four captured, each seen and repeatable.
    fn check_landmarks(&self) -> Result<(), Blocked> {
        let missing: Vec<String> = LANDMARKS
            .into_iter()
            .filter(|l| !self.landmarks.iter().any(|r| r.label == *l))
            .map(str::to_owned)
            .collect();
        if !missing.is_empty() {
            return Err(Blocked::LandmarkMissing { labels: missing });
        }
        for status in self.landmark_statuses() {
            let Some(spread) = status.repeatability_mm else {
                return Err(Blocked::LandmarkUnseen {
                    label: status.label.to_owned(),
                    segment: landmark_segment(status.label),
                });
            };
            if spread > self.gates.landmark_repeatability_mm {
                return Err(Blocked::LandmarkRepeatability {
                    label: status.label.to_owned(),
                    repeatability_mm: spread,
                    limit_mm: self.gates.landmark_repeatability_mm,
                });
            }
        }
        Ok(())
    }

    /// The grasp gate: recorded, with the cycles asked for.
    fn check_grasp(&self) -> Result<(), Blocked> {
        if self.grasp_frames.is_empty() {
            return Err(Blocked::NothingRecorded { step: Step::Grasp });
        }
        if self.grasp.cycles() < self.gates.grasp_cycles {
            return Err(Blocked::TooFewCycles {
                cycles: self.grasp.cycles(),
                needed: self.gates.grasp_cycles,
            });
        }
        Ok(())
    }

    /// The model gate: built, without failure.
    fn check_model(&self) -> Result<(), Blocked> {
        match &self.model {
            None => Err(Blocked::NoModel),
            Some(Err(reason)) => Err(Blocked::ModelFailed {
                reason: reason.clone(),
            }),
            Some(Ok(_)) => Ok(()),
        }
    }

    fn check_pivot(&self) -> Result<PivotFit, Blocked> {
        if self.pivot_frames.is_empty() {
            return Err(Blocked::NothingRecorded {
                step: Step::StylusPivot,
            });
        }
        if self.pivot.frames() < self.gates.pivot_min_frames {
            return Err(Blocked::TooFewFrames {
                got: self.pivot.frames(),
                needed: self.gates.pivot_min_frames,
            });
        }
        if self.pivot.swing_deg() < self.gates.pivot_min_swing_deg {
            return Err(Blocked::TooLittleSwing {
                swing_deg: self.pivot.swing_deg(),
                needed_deg: self.gates.pivot_min_swing_deg,
            });
        }
        // The gate uses the method's own fit (METHODS §3: least squares, frames
        // beyond 3 RMS rejected, solved again), the one the model will use.
        let poses = self.stylus_poses();
        let fit = match fit_pivot(&poses) {
            Ok(fit) => fit,
            Err(PivotError::TooFewFrames { frames, needed }) => {
                return Err(Blocked::TooFewFrames {
                    got: frames,
                    needed,
                });
            }
            Err(PivotError::DidNotSwing {
                swing_deg,
                needed_deg,
            }) => {
                return Err(Blocked::TooLittleSwing {
                    swing_deg,
                    needed_deg,
                });
            }
            Err(_) => return Err(Blocked::PivotUndetermined),
        };
        if fit.rms_mm > self.gates.pivot_rms_mm {
            return Err(Blocked::PivotRms {
                rms_mm: fit.rms_mm,
                limit_mm: self.gates.pivot_rms_mm,
            });
        }
        Ok(fit)
    }

    fn stylus_poses(&self) -> Vec<Pose> {
        let Some(st) = self.meta.stations.station(Segment::Stylus) else {
            return Vec::new();
        };
        self.pivot_frames
            .iter()
            .filter_map(|f| f.pose(st).copied())
            .collect()
    }

    /// Goes back to a step to record it again: the step must be done or be
    /// reachable (every step before it done). Its data is cleared and a file
    /// being written is discarded; a model already built is dropped, since its
    /// inputs change. Later steps keep their recordings.
    pub fn redo(&mut self, step: Step) -> Result<Vec<Record>, Blocked> {
        if let Some(waits_for) = Step::ALL
            .into_iter()
            .take_while(|&s| s != step)
            .find(|&s| !self.is_done(s))
        {
            return Err(Blocked::Waiting { step, waits_for });
        }
        let mut out = Vec::new();
        if let Some(active) = self.active.take() {
            out.push(Record::Discard(active.file));
        }
        match step {
            Step::Setup | Step::Trials | Step::Model => {}
            Step::StylusPivot => {
                self.pivot = PivotAccumulator::new();
                self.pivot_frames.clear();
                self.pivot_tip = None;
                self.pivot_fit = None;
            }
            Step::Reference => {
                self.reference_frames.clear();
                self.reference_still.clear();
            }
            Step::Landmarks => self.landmarks.clear(),
            Step::Grasp => {
                self.grasp_frames.clear();
                self.grasp_done_t_s = None;
                self.grasp = CycleCounter::new(None, self.gates.min_cycle_range_deg);
            }
        }
        if step != Step::Trials {
            self.model = None;
            self.done[Step::Model.index()] = false;
        }
        self.done[step.index()] = false;
        self.current = step;
        Ok(out)
    }
}

/// The shift that puts a landmark capture starting at `first` after every
/// other label's frames (frame numbers and device time never go back within
/// `landmarks.csv`); none when the device's clock already runs on.
fn landmark_shift(
    landmarks: &[LandmarkRecording],
    label: &str,
    first: &Frame,
    rate_hz: f64,
) -> (u64, f64) {
    let last = landmarks
        .iter()
        .filter(|r| r.label != label)
        .filter_map(|r| r.frames.last())
        .max_by_key(|f| f.frame);
    let Some(last) = last else {
        return (0, 0.0);
    };
    if first.frame > last.frame && first.t_s > last.t_s {
        return (0, 0.0);
    }
    // Saturating: a landmarks.csv reopened from disk may end at any counter.
    let frames = last.frame.saturating_add(1).saturating_sub(first.frame);
    let t_s = (last.t_s + 1.0 / rate_hz.max(1.0) - first.t_s).max(0.0);
    (frames, t_s)
}

fn shifted(frame: &Frame, (frames, t_s): (u64, f64)) -> Frame {
    let mut frame = frame.clone();
    if frames == 0 && t_s == 0.0 {
        return frame;
    }
    // At the counter's end the frame repeats the last one's number, which the
    // writer refuses with the file and line rather than wrapping around.
    frame.frame = frame.frame.saturating_add(frames);
    frame.t_s += t_s;
    for s in &mut frame.samples {
        s.frame = frame.frame;
        s.t_s = frame.t_s;
    }
    frame
}

fn rebased(file: RecordingFile, label: Option<String>, frame: &Frame, t0: f64) -> Record {
    let t_s = frame.t_s - t0;
    let mut frame = frame.clone();
    frame.t_s = t_s;
    for s in &mut frame.samples {
        s.t_s = t_s;
    }
    Record::Frame { file, label, frame }
}

/// The receiver pose of a role in a frame, if mapped and present.
pub fn role_pose<'a>(meta: &SessionMeta, frame: &'a Frame, segment: Segment) -> Option<&'a Pose> {
    frame.pose(meta.stations.station(segment)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(frame: u64, t_s: f64) -> Frame {
        Frame {
            frame,
            t_s,
            samples: Vec::new(),
        }
    }

    /// A landmarks.csv reopened from disk whose counter is at its end: the
    /// next capture is shifted as far as the counter goes, without overflow.
    #[test]
    fn a_landmark_after_the_counters_end_saturates() {
        let landmarks = [LandmarkRecording {
            label: "tip".into(),
            frames: vec![frame(u64::MAX, 10.0)],
        }];
        let shift = landmark_shift(&landmarks, "dip", &frame(5, 0.5), 240.0);
        assert_eq!(shift.0, u64::MAX - 5);
        let shifted = shifted(&frame(5, 0.5), shift);
        assert_eq!(shifted.frame, u64::MAX);
        assert!(shifted.t_s > 10.0);
    }
}
