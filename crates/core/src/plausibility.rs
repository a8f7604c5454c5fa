//! Results that cannot be right (FORMATS.md): `fk` and `ik` judge their own output
//! against what any right model gives, from the first frame, without learning a
//! baseline from the data (a model that is wrong from the first frame would teach the
//! baseline its own error).
//!
//! # The error budget, and the limit
//!
//! What separates a joint placed from its two receivers (`fk`), or the two-receiver
//! chain from the fingertip receiver (`ik`), in a right model of the right subject:
//!
//! | source | size |
//! | --- | --- |
//! | the Liberty's static accuracy (manual, appendix E): 0.03 in RMS per axis, 0.15° | 1.3 mm per receiver, 1.9 mm between two; 0.15° at a 40 mm lever is 0.1 mm |
//! | skin under the receivers sliding over the bone (soft-tissue artefact) | up to a few mm at full flexion (the simulated subjects: up to 1 mm and 1°) |
//! | the model's own error: centres and axes from SCoRE / SARA | 1-2 mm at the centres; the thesis's worst fingertip error 5.4 mm (orthogonal axes at maximal flexion, thesis 4-2-3; METHODS §10) |
//! | magnetic distortion near metal | a few mm, in some frames (the relative suspect flag's job) |
//!
//! The figure judged is the median over the recording's frames: a few distorted frames
//! do not make a model wrong, and a wrong model is wrong in every frame. The typical
//! sizes above add up to about 7 mm for a joint placed from two receivers (1.9 + 3 + 2),
//! which bounds a right model's median; [`FK_LIMIT_MM`] is 10 mm. The IK's residual
//! (the user-axis chain's misfit to the fingertip receiver, position at the DIP plus
//! 160 mm/rad times the orientation misfit) adds a few degrees of axis error at 2.8 mm
//! per degree to the same 7 mm: [`IK_LIMIT_MM`] is 20 mm. On the simulated subjects a
//! right model's medians are 0.4-0.6 mm (fk) and 0.1 mm (ik).
//!
//! What does reach the limits is a model that does not belong to the recording:
//! another subject's (its receivers were taped elsewhere: on the five simulated subjects
//! the fk medians are 15-58 mm and the IK's 40-260 mm), another station map (receivers
//! swapped: 40-140 mm), or positions in another unit (a recording in inches or
//! centimetres read as millimetres shrinks every distance 25.4 or 10 times: 55-71 mm
//! and 80-250 mm).

// `!(x <= limit)` on purpose: a NaN figure must count as beyond the limit.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::kinematics::fk::FkFrame;
use std::fmt;

/// The median over frames of the worst adjacent-receiver disagreement of `fk` beyond
/// which a model cannot be right, mm (see the module's error budget).
pub const FK_LIMIT_MM: f64 = 10.0;

/// The median IK residual beyond which a model cannot be right, mm (the module's error
/// budget). It judges the user-axis chain's residual: the thesis method's own figure
/// (the MP's distance from the plane it assumes, plus the miss) stays at a few
/// millimetres with a wrong unit, since a shrunken finger still folds into its plane.
pub const IK_LIMIT_MM: f64 = 20.0;

/// What was judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// `fk`: the joints placed from their two receivers disagree.
    FkDisagreement,
    /// `ik`: the chain misses the fingertip receiver.
    IkResidual,
}

/// The judgement of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// What was judged.
    pub figure: Figure,
    /// The median over frames, mm.
    pub median_mm: f64,
    /// The largest, mm.
    pub max_mm: f64,
    /// Frames judged.
    pub frames: usize,
    /// Frames above the limit.
    pub frames_over: usize,
    /// The limit, mm.
    pub limit_mm: f64,
}

impl Plausibility {
    /// Whether the result cannot be right: the median is beyond the limit (a NaN
    /// median, from a model full of NaNs, is beyond it too).
    pub fn implausible(&self) -> bool {
        !(self.median_mm <= self.limit_mm)
    }

    /// The causes worth checking, in words.
    pub fn likely_causes(&self) -> &'static str {
        "a model of another subject or session, another station map (receivers swapped), \
         or positions in another unit (inches or centimetres read as millimetres)"
    }
}

impl fmt::Display for Plausibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.figure {
            Figure::FkDisagreement => "the joints placed from their two receivers disagree by",
            Figure::IkResidual => "the two-receiver chain misses the fingertip receiver by",
        };
        write!(
            f,
            "{what} a median of {:.1} mm over {} frames (worst {:.1} mm); a right model stays under {:.0} mm: \
             this model cannot belong to this recording; likely {}",
            self.median_mm,
            self.frames,
            self.max_mm,
            self.limit_mm,
            self.likely_causes()
        )
    }
}

/// The median and maximum of `values` (NaN counts as beyond everything).
fn median_max(values: &mut [f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    values.sort_by(f64::total_cmp);
    let max = values[values.len() - 1];
    let n = values.len();
    let median = if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    };
    (median, max)
}

/// Judges `fk`'s output: per frame the worst disagreement between a joint placed from
/// its parent and from its child receiver, then the median over the frames that have
/// one.
///
/// ```
/// use phalanx_core::plausibility::{judge_fk_disagreements, FK_LIMIT_MM};
/// let right = judge_fk_disagreements(vec![0.8, 1.1, 0.9, 14.0], FK_LIMIT_MM);
/// assert!(!right.implausible());
/// let wrong = judge_fk_disagreements(vec![160.0, 170.0, 168.0], FK_LIMIT_MM);
/// assert!(wrong.implausible());
/// assert!(wrong.to_string().contains("168.0 mm"));
/// ```
pub fn judge_fk_disagreements(mut per_frame_mm: Vec<f64>, limit_mm: f64) -> Plausibility {
    let frames_over = per_frame_mm.iter().filter(|v| !(**v <= limit_mm)).count();
    let (median_mm, max_mm) = median_max(&mut per_frame_mm);
    Plausibility {
        figure: Figure::FkDisagreement,
        median_mm,
        max_mm,
        frames: per_frame_mm.len(),
        frames_over,
        limit_mm,
    }
}

/// [`judge_fk_disagreements`] of forward-kinematics frames.
pub fn judge_fk(frames: &[FkFrame], limit_mm: f64) -> Plausibility {
    let per_frame: Vec<f64> = frames
        .iter()
        .filter_map(|f| {
            [f.mp, f.pip, f.dip]
                .iter()
                .filter_map(crate::kinematics::fk::PlacedJoint::disagreement_mm)
                .reduce(|a, b| {
                    if a.is_nan() || b.is_nan() {
                        f64::NAN
                    } else {
                        a.max(b)
                    }
                })
        })
        .collect();
    judge_fk_disagreements(per_frame, limit_mm)
}

/// Judges `ik`'s residuals (one per tracked frame), by their median.
pub fn judge_ik(residuals_mm: &[f64], limit_mm: f64) -> Plausibility {
    let mut values = residuals_mm.to_vec();
    let frames_over = values.iter().filter(|v| !(**v <= limit_mm)).count();
    let (median_mm, max_mm) = median_max(&mut values);
    Plausibility {
        figure: Figure::IkResidual,
        median_mm,
        max_mm,
        frames: values.len(),
        frames_over,
        limit_mm,
    }
}
