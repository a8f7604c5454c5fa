//! Live two-receiver tracking (thesis chapter 5): frames in, joints and a quality figure out.
//!
//! The [`Tracker`] holds what one frame hands to the next: the previous solution
//! (continuity of the IK), the running level of the residual (so a jump shows), and
//! the counts of frames solved, skipped and suspect. A frame without the dorsum or
//! the distal receiver is skipped and counted, never guessed.

// `!(x <= limit)` on purpose: a NaN residual must count as beyond the limit.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::ik::{ChainAngles, IkError, IkMethod, IkSolution, InverseKinematics, solver};
use crate::capture::{JointPositions, JointSample};
use crate::model::FingerModel;
use crate::sample::{Frame, Joint, Segment, Station};

/// Why a tracker could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrackerError {
    /// The model maps no station to a receiver the tracker needs.
    #[error("the model has no {segment} station: two-receiver tracking needs dorsum and distal")]
    MissingStation {
        /// `dorsum` or `distal`.
        segment: Segment,
    },
    /// The IK could not be prepared from the model.
    #[error(transparent)]
    Ik(#[from] IkError),
}

/// How the quality figure flags a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityOptions {
    /// Frames whose residual sets the first baseline; none of them is flagged.
    pub warmup_frames: usize,
    /// A frame is suspect when its residual exceeds `jump_factor × baseline + floor_mm`.
    pub jump_factor: f64,
    /// The least jump (mm) that is flagged, so that a near-zero baseline does not
    /// flag noise.
    pub floor_mm: f64,
    /// Weight of each unflagged frame in the running baseline (exponential smoothing).
    pub smoothing: f64,
    /// A gap of more frames than this drops the previous solution (no continuity
    /// across a long dropout).
    pub max_gap_frames: u64,
    /// This many suspect frames in a row raise the alarm, which stays raised until
    /// [`Tracker::reset`]: a slipped receiver stays slipped, even in the postures
    /// where the chain can absorb the misfit.
    pub alarm_frames: usize,
    /// A residual beyond this (mm) is suspect from the first frame, whatever the
    /// running level: no right model misses by that much
    /// ([`crate::plausibility`]'s error budget), so a model that does not belong to the
    /// recording is flagged at once instead of teaching the baseline its error.
    pub absolute_limit_mm: f64,
}

impl Default for QualityOptions {
    fn default() -> Self {
        Self {
            // A tenth of a second at 240 Hz.
            warmup_frames: 24,
            jump_factor: 3.0,
            floor_mm: 0.5,
            smoothing: 0.01,
            max_gap_frames: 24,
            // 25 ms at 240 Hz: longer than a noise spike, shorter than any slip.
            alarm_frames: 6,
            absolute_limit_mm: crate::plausibility::IK_LIMIT_MM,
        }
    }
}

/// The quality of one tracked frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quality {
    /// The IK's residual for this frame, mm ([`IkSolution::residual_mm`]).
    pub residual_mm: f64,
    /// How far the geometry missed closing, mm ([`IkSolution::miss_mm`]).
    pub miss_mm: f64,
    /// The running level of the residual before this frame, mm.
    pub baseline_mm: f64,
    /// The residual jumped above its running level (a receiver may have slipped or the
    /// field is distorted), or is beyond what any right model gives
    /// ([`Quality::implausible`]). The joints are reported, but should not be trusted.
    pub suspect: bool,
    /// The residual is beyond [`QualityOptions::absolute_limit_mm`]: the absolute part
    /// of `suspect`, set from the first frame. A model of another subject, another
    /// station map or other units.
    pub implausible: bool,
    /// The device marked the dorsum or distal record as suspect (a runtime error letter).
    pub device_flagged: bool,
    /// The frame from which the residual stayed above its level long enough to
    /// raise the alarm (a receiver slipped, or the field is distorted); latched
    /// until [`Tracker::reset`].
    pub alarm_since_frame: Option<u64>,
}

/// One frame's joints and quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedFrame {
    /// The device frame counter.
    pub frame: u64,
    /// Device time, seconds.
    pub t_s: f64,
    /// The IK's full answer (joints, angles, posture, residual).
    pub solution: IkSolution,
    /// The quality figure.
    pub quality: Quality,
}

impl TrackedFrame {
    /// MP, PIP, DIP and tip, world frame, mm.
    pub fn joints(&self) -> &JointPositions {
        &self.solution.joints
    }

    /// The four rows of `joints.csv` for this frame.
    pub fn joint_samples(&self) -> [JointSample; 4] {
        Joint::ALL.map(|joint| JointSample {
            frame: self.frame,
            t_s: self.t_s,
            joint,
            position: self.solution.joints.get(joint),
        })
    }
}

/// What became of one fed frame.
// Handed back by value once per frame and matched at once: boxing the solved frame
// would cost an allocation per frame for the rarer variants' sake.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum FrameOutcome {
    /// Solved.
    Tracked(TrackedFrame),
    /// A receiver the IK needs is missing from the frame: nothing is filled in.
    Skipped {
        /// The frame counter.
        frame: u64,
        /// The receiver that is missing (the dorsum when both are).
        missing: Segment,
    },
    /// Both receivers are there, but the frame could not be solved.
    Failed {
        /// The frame counter.
        frame: u64,
        /// Why.
        error: IkError,
    },
}

impl FrameOutcome {
    /// The tracked frame, if there is one.
    pub fn tracked(&self) -> Option<&TrackedFrame> {
        match self {
            FrameOutcome::Tracked(t) => Some(t),
            _ => None,
        }
    }
}

/// Counts over everything fed so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TrackerStats {
    /// Frames fed.
    pub frames: usize,
    /// Frames solved.
    pub tracked: usize,
    /// Frames skipped because the dorsum receiver was missing.
    pub missing_dorsum: usize,
    /// Frames skipped because the distal receiver was missing (dorsum present).
    pub missing_distal: usize,
    /// Frames with both receivers that could not be solved.
    pub failed: usize,
    /// Tracked frames flagged suspect.
    pub suspect: usize,
    /// Tracked frames reported while the alarm was raised.
    pub under_alarm: usize,
    /// Tracked frames whose residual is beyond the absolute limit (counted in `suspect`).
    pub implausible: usize,
}

/// The stateful two-receiver tracker for live use.
///
/// ```no_run
/// # fn demo(model: &phalanx_core::model::FingerModel, frames: &[phalanx_core::sample::Frame]) {
/// use phalanx_core::kinematics::{ik::IkMethod, tracker::Tracker};
/// let mut tracker = Tracker::new(model, IkMethod::UserAxis).unwrap();
/// for frame in frames {
///     if let Some(t) = tracker.feed(frame).tracked() {
///         println!("PIP {:?}, residual {:.2} mm", t.joints().pip, t.quality.residual_mm);
///     }
/// }
/// println!("{:?}", tracker.stats());
/// # }
/// ```
pub struct Tracker {
    ik: Box<dyn InverseKinematics + Send + Sync>,
    dorsum: Station,
    distal: Station,
    options: QualityOptions,
    previous: Option<(u64, IkSolution)>,
    before_previous: Option<(u64, IkSolution)>,
    baseline_mm: Option<f64>,
    warmup: Vec<f64>,
    suspect_run: Option<(u64, usize)>,
    alarm_since_frame: Option<u64>,
    stats: TrackerStats,
}

impl std::fmt::Debug for Tracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tracker")
            .field("method", &self.ik.method())
            .field("dorsum", &self.dorsum)
            .field("distal", &self.distal)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Tracker {
    /// A tracker running `method` on `model`, with the model's dorsum and distal stations.
    pub fn new(model: &FingerModel, method: IkMethod) -> Result<Self, TrackerError> {
        let station = |segment| {
            model
                .stations
                .station(segment)
                .ok_or(TrackerError::MissingStation { segment })
        };
        Ok(Self::with_solver(
            solver(method, model)?,
            station(Segment::Dorsum)?,
            station(Segment::Distal)?,
            QualityOptions::default(),
        ))
    }

    /// A tracker around any IK, reading the given stations.
    pub fn with_solver(
        ik: Box<dyn InverseKinematics + Send + Sync>,
        dorsum: Station,
        distal: Station,
        options: QualityOptions,
    ) -> Self {
        Self {
            ik,
            dorsum,
            distal,
            options,
            previous: None,
            before_previous: None,
            baseline_mm: None,
            warmup: Vec::new(),
            suspect_run: None,
            alarm_since_frame: None,
            stats: TrackerStats::default(),
        }
    }

    /// The same tracker with other quality settings.
    #[must_use]
    pub fn with_quality_options(mut self, options: QualityOptions) -> Self {
        self.options = options;
        self
    }

    /// The method it runs.
    pub fn method(&self) -> IkMethod {
        self.ik.method()
    }

    /// Counts so far.
    pub fn stats(&self) -> TrackerStats {
        self.stats
    }

    /// Forgets the previous frame and the residual's level (a new trial).
    pub fn reset(&mut self) {
        self.previous = None;
        self.before_previous = None;
        self.baseline_mm = None;
        self.warmup.clear();
        self.suspect_run = None;
        self.alarm_since_frame = None;
    }

    /// Solves one frame.
    pub fn feed(&mut self, frame: &Frame) -> FrameOutcome {
        self.stats.frames += 1;
        let (Some(dorsum), Some(distal)) = (frame.sample(self.dorsum), frame.sample(self.distal))
        else {
            let missing = if frame.sample(self.dorsum).is_none() {
                self.stats.missing_dorsum += 1;
                Segment::Dorsum
            } else {
                self.stats.missing_distal += 1;
                Segment::Distal
            };
            return FrameOutcome::Skipped {
                frame: frame.frame,
                missing,
            };
        };
        let expected = self.expected(frame.frame);
        let solution = match self.ik.solve(&dorsum.pose, &distal.pose, expected.as_ref()) {
            Ok(s) => s,
            Err(error) => {
                self.stats.failed += 1;
                return FrameOutcome::Failed {
                    frame: frame.frame,
                    error,
                };
            }
        };
        self.stats.tracked += 1;
        let residual = solution.residual_mm;
        // The absolute part: a NaN residual is beyond the limit too.
        let implausible = !(residual <= self.options.absolute_limit_mm);
        let (baseline_mm, relative) = match self.baseline_mm {
            // Such a frame teaches the running level nothing.
            None if implausible => (
                self.warmup.iter().sum::<f64>() / self.warmup.len().max(1) as f64,
                false,
            ),
            None => {
                self.warmup.push(residual);
                let mean = self.warmup.iter().sum::<f64>() / self.warmup.len() as f64;
                if self.warmup.len() >= self.options.warmup_frames {
                    self.baseline_mm = Some(mean);
                }
                (mean, false)
            }
            Some(level) => {
                let suspect = residual > self.options.jump_factor * level + self.options.floor_mm;
                if !suspect && !implausible {
                    let k = self.options.smoothing;
                    self.baseline_mm = Some((1.0 - k) * level + k * residual);
                }
                (level, suspect)
            }
        };
        let suspect = relative || implausible;
        self.stats.implausible += usize::from(implausible);
        if suspect {
            self.stats.suspect += 1;
            let (first, len) = self.suspect_run.map_or((frame.frame, 0), |(f, l)| (f, l));
            self.suspect_run = Some((first, len + 1));
            if len + 1 >= self.options.alarm_frames && self.alarm_since_frame.is_none() {
                self.alarm_since_frame = Some(first);
            }
        } else {
            self.suspect_run = None;
        }
        if self.alarm_since_frame.is_some() {
            self.stats.under_alarm += 1;
        }
        self.before_previous = self.previous.replace((frame.frame, solution));
        FrameOutcome::Tracked(TrackedFrame {
            frame: frame.frame,
            t_s: frame.t_s,
            solution,
            quality: Quality {
                residual_mm: residual,
                miss_mm: solution.miss_mm,
                baseline_mm,
                suspect,
                implausible,
                // `m` is ours (a position restored from a hemisphere mirror), not the device's.
                device_flagged: [dorsum.flag, distal.flag]
                    .iter()
                    .any(|f| f.is_some_and(|c| c != 'm')),
                alarm_since_frame: self.alarm_since_frame,
            },
        })
    }

    /// The solution expected at `frame`: the last one, its angles extrapolated
    /// linearly from the one before (a joint passing through straight keeps its
    /// direction), none after a long gap.
    fn expected(&self, frame: u64) -> Option<IkSolution> {
        let gap = self.options.max_gap_frames;
        let (f1, s1) = self
            .previous
            .filter(|(f, _)| frame.saturating_sub(*f) <= gap)?;
        let Some((f0, s0)) = self
            .before_previous
            .filter(|(f0, _)| f1 > *f0 && f1 - f0 <= gap)
        else {
            return Some(s1);
        };
        let k = frame.saturating_sub(f1) as f64 / (f1 - f0) as f64;
        let (a1, a0) = (s1.angles.to_array(), s0.angles.to_array());
        let mut predicted = s1;
        predicted.angles =
            ChainAngles::from_array([0, 1, 2, 3, 4].map(|i| a1[i] + k * (a1[i] - a0[i])));
        Some(predicted)
    }

    /// Feeds every frame and keeps the tracked ones.
    pub fn track(&mut self, frames: &[Frame]) -> Vec<TrackedFrame> {
        frames
            .iter()
            .filter_map(|f| self.feed(f).tracked().copied())
            .collect()
    }
}
