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
//! Each step lives in its own module (setup, stylus pivot, reference,
//! landmarks, grasp, model, trials) with its figures and its gate; this module
//! holds the machine's state and dispatches to them. [`Blocked`] and the prompt
//! texts have modules of their own.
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

mod blocked;
pub mod figures;
mod folder;
mod gates;
mod grasp;
pub mod hand;
mod landmarks;
mod model;
mod prompts;
mod reference;
pub mod resume;
mod setup;
mod stylus_pivot;
mod trials;

pub use blocked::Blocked;
pub use folder::{Applied, FolderWriter, KEPT_SUFFIX, kept_path};
pub use gates::Gates;
pub use landmarks::{LANDMARK_JOINTS, LANDMARKS, LandmarkStatus};
pub use model::ModelFailure;
pub use prompts::{describe_digit_landmark, describe_landmark, landmark_description};

use figures::{CycleCounter, PivotAccumulator, PivotSolution, StillnessWindow};
use landmarks::Captured;
use phalanx_core::capture::SessionMeta;
use phalanx_core::model::FingerModel;
use phalanx_core::pivot::PivotFit;
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Joint, Segment, Station};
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
    /// `<name>.csv` beside the step files: a thumb pass's `circumduction.csv`
    /// and `opposition.csv` (FORMATS.md, "The session folder of a hand").
    Named(String),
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
            RecordingFile::Named(name) => format!("{name}.csv"),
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

#[derive(Debug, Clone)]
struct Active {
    file: RecordingFile,
    /// The landmark being captured (landmarks.csv only).
    label: Option<Joint>,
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
    landmarks: Vec<Captured>,
    grasp: CycleCounter,
    grasp_frames: Vec<Frame>,
    grasp_done_t_s: Option<f64>,
    model: Option<Result<FingerModel, ModelFailure>>,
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

    /// The current step's live quality figure, if it has one yet.
    pub fn quality(&self) -> Option<Quality> {
        self.step_quality(self.current)
    }

    /// A step's quality figure: live while it is current, the recorded one's
    /// once it is done (or recomputed from the files of a reopened session).
    pub fn step_quality(&self, step: Step) -> Option<Quality> {
        match step {
            Step::Setup => Some(self.setup_quality()),
            Step::StylusPivot => self.pivot_quality(),
            Step::Reference => self.reference_quality(),
            Step::Landmarks => self.landmarks_quality(),
            Step::Grasp => Some(self.grasp_quality()),
            Step::Model | Step::Trials => None,
        }
    }

    /// Frames recorded so far for a step (landmarks: every label's; trials: the
    /// one recording now), without copying them.
    pub fn frames(&self, step: Step) -> usize {
        match step {
            Step::StylusPivot => self.pivot_frames.len(),
            Step::Reference => self.reference_frames.len(),
            Step::Landmarks => self.landmarks.iter().map(|r| r.frames.len()).sum(),
            Step::Grasp => self.grasp_frames.len(),
            Step::Trials => self.trial_frames(),
            Step::Setup | Step::Model => 0,
        }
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
        let (record, stop) = match file {
            RecordingFile::StylusPivot => (self.record_pivot(frame, start), false),
            RecordingFile::Reference => self.record_reference(frame, positions, start, covered_s),
            RecordingFile::Landmarks => self.record_landmark(frame, covered_s),
            RecordingFile::Grasp => self.record_grasp(frame, start),
            file @ (RecordingFile::Trial(_) | RecordingFile::Named(_)) => {
                (rebased(file, None, frame, start), false)
            }
        };
        if stop {
            self.active = None;
        }
        vec![record]
    }

    /// Starts (or starts again) the current step's recording: the pivot, the
    /// reference posture, the grasp or a trial. Landmarks use
    /// [`Protocol::capture_landmark`]; the model is set with [`Protocol::set_model`].
    pub fn start(&mut self) -> Result<Vec<Record>, Blocked> {
        let file = match self.current {
            Step::StylusPivot => {
                self.clear_pivot();
                RecordingFile::StylusPivot
            }
            Step::Reference => {
                self.clear_reference();
                RecordingFile::Reference
            }
            Step::Grasp => {
                self.clear_grasp(self.reference_relative());
                RecordingFile::Grasp
            }
            Step::Trials => {
                if self.trial_recording() {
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

    /// Stops the current recording. A trial is complete when stopped and is
    /// finished into place; other steps wait for [`Protocol::accept`].
    pub fn stop(&mut self) -> Vec<Record> {
        match self.active.take() {
            Some(Active {
                file: RecordingFile::Trial(name),
                ..
            }) => {
                self.trials.push(name.clone());
                vec![Record::Finish(RecordingFile::Trial(name))]
            }
            Some(Active { label, .. }) => {
                if let Some(label) = label {
                    self.end_landmark(label);
                }
                Vec::new()
            }
            None => Vec::new(),
        }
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
            Step::StylusPivot => self.clear_pivot(),
            Step::Reference => self.clear_reference(),
            Step::Landmarks => self.landmarks.clear(),
            Step::Grasp => self.clear_grasp(None),
        }
        if step != Step::Trials {
            self.model = None;
            self.done[Step::Model.index()] = false;
        }
        self.done[step.index()] = false;
        self.current = step;
        Ok(out)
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
}

/// A frame as written to its file: `t_s` counted from `t0`.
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
