//! Live tracking of a whole hand from six receivers (HAND.md, METHODS §18): one
//! [`Tracker`] per digit, each on the dorsum and that digit's distal receiver, the
//! fingers by the user-axis chain, the thumb by [`ThumbChain`]. A digit whose
//! distal receiver is missing from a frame is left out of that frame; the others
//! are placed.

use super::{HandJointSample, HandModel, ThumbChain};
use crate::digit::Digit;
use crate::kinematics::ik::{ChainOptions, IkError, UserAxisChain};
use crate::kinematics::tracker::{FrameOutcome, QualityOptions, Tracker, TrackerError};
use crate::sample::{Frame, Segment};

/// Why a hand tracker could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HandTrackerError {
    /// One digit's IK could not be prepared.
    #[error("{digit}: {error}")]
    Digit {
        /// The digit.
        digit: Digit,
        /// Why.
        error: TrackerError,
    },
}

impl HandJointSample {
    /// A single digit's point as the `digit`'s in a hand file.
    pub fn of(digit: Digit, s: &crate::capture::JointSample) -> Self {
        Self {
            frame: s.frame,
            t_s: s.t_s,
            digit,
            joint: s.joint,
            position: s.position,
        }
    }

    /// The joint's `DIGIT.JOINT` name (`thumb.cmc`, `index.pip`).
    pub fn name(&self) -> String {
        self.digit.qualified_joint(self.joint)
    }
}

/// What became of one frame, digit by digit.
#[derive(Debug, Clone, PartialEq)]
pub struct HandFrame {
    /// The device frame counter.
    pub frame: u64,
    /// Device time, s.
    pub t_s: f64,
    /// Each digit's outcome, thumb first.
    pub digits: Vec<(Digit, FrameOutcome)>,
}

impl HandFrame {
    /// The rows of a hand's `joints.csv` for this frame: four per placed digit,
    /// thumb first, proximal to distal.
    pub fn joint_samples(&self) -> Vec<HandJointSample> {
        self.digits
            .iter()
            .filter_map(|(digit, outcome)| outcome.tracked().map(|t| (*digit, t)))
            .flat_map(|(digit, t)| {
                t.joint_samples()
                    .map(move |s| HandJointSample::of(digit, &s))
            })
            .collect()
    }

    /// A digit's outcome.
    pub fn digit(&self, digit: Digit) -> Option<&FrameOutcome> {
        self.digits
            .iter()
            .find(|(d, _)| *d == digit)
            .map(|(_, o)| o)
    }
}

/// The stateful whole-hand tracker: every digit from the dorsum and its distal
/// receiver.
///
/// ```no_run
/// # fn demo(model: &phalanx_core::hand::HandModel, frames: &[phalanx_core::sample::Frame]) {
/// use phalanx_core::hand::HandTracker;
/// let mut tracker = HandTracker::new(model).unwrap();
/// for frame in frames {
///     for row in tracker.feed(frame).joint_samples() {
///         println!("{} {} {:?}", row.frame, row.name(), row.position);
///     }
/// }
/// # }
/// ```
#[derive(Debug)]
pub struct HandTracker {
    digits: Vec<(Digit, Tracker)>,
}

impl HandTracker {
    /// A tracker for every digit of the model: the user-axis chain for each finger,
    /// [`ThumbChain`] for the thumb.
    pub fn new(model: &HandModel) -> Result<Self, HandTrackerError> {
        let mut digits = Vec::with_capacity(model.digits.len());
        for (&digit, m) in &model.digits {
            let err = |error: TrackerError| HandTrackerError::Digit { digit, error };
            let station = |segment| {
                m.chain
                    .stations
                    .station(segment)
                    .ok_or(err(TrackerError::MissingStation { segment }))
            };
            let ik: Box<dyn crate::kinematics::ik::InverseKinematics + Send + Sync> =
                if m.cmc.is_some() {
                    Box::new(ThumbChain::new(m).map_err(|e: IkError| err(e.into()))?)
                } else {
                    Box::new(
                        UserAxisChain::new(&m.chain, ChainOptions::default())
                            .map_err(|e| err(e.into()))?,
                    )
                };
            let tracker = Tracker::with_solver(
                ik,
                station(Segment::Dorsum)?,
                station(Segment::Distal)?,
                QualityOptions::default(),
            );
            digits.push((digit, tracker));
        }
        Ok(Self { digits })
    }

    /// The digits tracked, thumb first.
    pub fn digits(&self) -> Vec<Digit> {
        self.digits.iter().map(|(d, _)| *d).collect()
    }

    /// One digit's tracker (its counts, its method).
    pub fn digit(&self, digit: Digit) -> Option<&Tracker> {
        self.digits
            .iter()
            .find(|(d, _)| *d == digit)
            .map(|(_, t)| t)
    }

    /// Forgets every digit's previous frames (a new trial).
    pub fn reset(&mut self) {
        for (_, t) in &mut self.digits {
            t.reset();
        }
    }

    /// Places every digit whose receivers are in the frame.
    pub fn feed(&mut self, frame: &Frame) -> HandFrame {
        HandFrame {
            frame: frame.frame,
            t_s: frame.t_s,
            digits: self
                .digits
                .iter_mut()
                .map(|(d, t)| (*d, t.feed(frame)))
                .collect(),
        }
    }

    /// Feeds every frame.
    pub fn track(&mut self, frames: &[Frame]) -> Vec<HandFrame> {
        frames.iter().map(|f| self.feed(f)).collect()
    }
}
