//! The figures of the thesis's chapter 5 (5-2): two- against four-receiver joints
//! (Tables 5.1 and 5.2), and, for simulated sessions, each method's error against
//! the truth.
//!
//! The four-receiver ("4R") joints are placed from the receivers on the phalanges
//! themselves: the MP from the proximal receiver, the PIP as the mean of its
//! placements from the proximal and middle receivers. The two-receiver ("2R")
//! joints come from a [`Tracker`] that reads the dorsum and distal receivers only.

use super::ik::IkMethod;
use super::tracker::{TrackedFrame, Tracker, TrackerError, TrackerStats};
use crate::capture::JointSample;
use crate::math::Point3;
use crate::model::FingerModel;
use crate::sample::{Frame, Joint, Segment};
use std::collections::HashMap;

/// Why an evaluation could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EvaluationError {
    /// The tracker could not be set up.
    #[error(transparent)]
    Tracker(#[from] TrackerError),
    /// The model maps no station to a receiver the four-receiver joints need.
    #[error("the model has no {segment} station: the four-receiver joints need it")]
    MissingStation {
        /// The receiver.
        segment: Segment,
    },
    /// Not one frame could be compared.
    #[error("no frame to compare: {what}")]
    NothingToCompare {
        /// What was missing.
        what: &'static str,
    },
}

pub use crate::stats::DistanceStats;

/// Pearson's correlation coefficient of paired values; `None` for fewer than two
/// pairs or a constant series.
///
/// ```
/// use phalanx_core::kinematics::evaluation::pearson;
/// let r = pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.5]).unwrap();
/// assert!(r > 0.99);
/// assert!(pearson(&[1.0, 1.0], &[1.0, 2.0]).is_none());
/// ```
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x[..n].iter().zip(&y[..n]) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    let d = (sxx * syy).sqrt();
    (d > 0.0).then(|| sxy / d)
}

/// The joints of one frame from the receivers on the phalanges (the "4R method").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourReceiverJoints {
    /// The MP from the proximal receiver, if present.
    pub mp: Option<Point3>,
    /// The PIP: the mean of its placements from the proximal and middle receivers
    /// that are present.
    pub pip: Option<Point3>,
}

/// Places the MP and PIP from the phalanx receivers of one frame (thesis 4-2-2).
pub(crate) fn four_receiver_joints(model: &FingerModel, frame: &Frame) -> FourReceiverJoints {
    let pose = |segment| model.stations.station(segment).and_then(|s| frame.pose(s));
    let proximal = pose(Segment::Proximal);
    let middle = pose(Segment::Middle);
    let mp = proximal.map(|p| p.transform_point(&model.joints.mp.centre_in_child_mm));
    let from_proximal = proximal.map(|p| p.transform_point(&model.joints.pip.centre_in_parent_mm));
    let from_middle = middle.map(|p| p.transform_point(&model.joints.pip.centre_in_child_mm));
    let pip = match (from_proximal, from_middle) {
        (Some(a), Some(b)) => Some(nalgebra::center(&a, &b)),
        (a, b) => a.or(b),
    };
    FourReceiverJoints { mp, pip }
}

/// Tables 5.1 and 5.2 for one method: two- against four-receiver PIP and MP.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoVsFour {
    /// The IK method of the two-receiver joints.
    pub method: IkMethod,
    /// Table 5.2: the PIP distance, 2R to 4R.
    pub pip: DistanceStats,
    /// Table 5.2: the MP distance, 2R to 4R.
    pub mp: DistanceStats,
    /// Table 5.1: Pearson's r of the PIP's X, Y and Z, 2R against 4R, in the dorsum
    /// receiver's frame (the thesis's figure 5.4 frame); `None` where a component
    /// does not vary.
    pub pip_pearson: [Option<f64>; 3],
    /// The same for the MP.
    pub mp_pearson: [Option<f64>; 3],
    /// Table 5.1 in the calibrated dorsum frame (thesis 2-2-3: after the advanced
    /// calibration a receiver's axes are its segment's, x along the hand, y the abduction
    /// direction, z palmar): the components are anatomical whatever way the receiver was
    /// taped on, as the thesis's Figure 5.4 shows them.
    pub pip_pearson_calibrated: [Option<f64>; 3],
    /// The tracker's counts.
    pub tracker: TrackerStats,
}

/// Runs `method` on `frames` from their dorsum and distal receivers and compares
/// with the four-receiver joints (thesis 5-2, Tables 5.1 and 5.2).
pub fn two_vs_four(
    model: &FingerModel,
    method: IkMethod,
    frames: &[Frame],
) -> Result<TwoVsFour, EvaluationError> {
    for segment in [Segment::Proximal, Segment::Middle] {
        if model.stations.station(segment).is_none() {
            return Err(EvaluationError::MissingStation { segment });
        }
    }
    let dorsum_station =
        model
            .stations
            .station(Segment::Dorsum)
            .ok_or(EvaluationError::MissingStation {
                segment: Segment::Dorsum,
            })?;
    let mut tracker = Tracker::new(model, method)?;
    let mut pip_d = Vec::new();
    let mut mp_d = Vec::new();
    let mut pip_xyz: [[Vec<f64>; 2]; 3] = Default::default();
    let mut pip_calibrated: [[Vec<f64>; 2]; 3] = Default::default();
    let to_segment = model.segment_in_receiver.dorsum;
    let mut mp_xyz: [[Vec<f64>; 2]; 3] = Default::default();
    for frame in frames {
        let Some(two) = tracker.feed(frame).tracked().copied() else {
            continue;
        };
        let Some(dorsum) = frame.pose(dorsum_station) else {
            continue;
        };
        let four = four_receiver_joints(model, frame);
        let add =
            |est: Point3, reference: Point3, d: &mut Vec<f64>, xyz: &mut [[Vec<f64>; 2]; 3]| {
                d.push((est - reference).norm());
                let (a, b) = (
                    dorsum.inverse_transform_point(&est),
                    dorsum.inverse_transform_point(&reference),
                );
                for k in 0..3 {
                    xyz[k][0].push(a[k]);
                    xyz[k][1].push(b[k]);
                }
            };
        if let Some(pip) = four.pip {
            add(two.solution.joints.pip, pip, &mut pip_d, &mut pip_xyz);
            let calibrated =
                crate::pose::Pose::new(dorsum.rotation * to_segment, dorsum.translation);
            let (a, b) = (
                calibrated.inverse_transform_point(&two.solution.joints.pip),
                calibrated.inverse_transform_point(&pip),
            );
            for k in 0..3 {
                pip_calibrated[k][0].push(a[k]);
                pip_calibrated[k][1].push(b[k]);
            }
        }
        if let Some(mp) = four.mp {
            add(two.solution.joints.mp, mp, &mut mp_d, &mut mp_xyz);
        }
    }
    if pip_d.is_empty() {
        return Err(EvaluationError::NothingToCompare {
            what: "no frame has the dorsum, distal and a phalanx receiver",
        });
    }
    let r = |xyz: &[[Vec<f64>; 2]; 3]| [0, 1, 2].map(|k| pearson(&xyz[k][0], &xyz[k][1]));
    Ok(TwoVsFour {
        method,
        pip: DistanceStats::of(&pip_d),
        mp: DistanceStats::of(&mp_d),
        pip_pearson: r(&pip_xyz),
        mp_pearson: r(&mp_xyz),
        pip_pearson_calibrated: r(&pip_calibrated),
        tracker: tracker.stats(),
    })
}

/// One IK method's per-frame error against the true joints, per joint ([`DistanceStats`]).
/// (A model's centre, axis and length errors are [`crate::metrics::ModelTruthErrors`].)
#[derive(Debug, Clone, PartialEq)]
pub struct IkTruthErrors {
    /// The IK method.
    pub method: IkMethod,
    /// MP error.
    pub mp: DistanceStats,
    /// PIP error.
    pub pip: DistanceStats,
    /// DIP error.
    pub dip: DistanceStats,
    /// Fingertip error.
    pub tip: DistanceStats,
    /// The tracker's counts.
    pub tracker: TrackerStats,
}

impl IkTruthErrors {
    /// The error statistics of one joint.
    pub fn get(&self, joint: Joint) -> &DistanceStats {
        match joint {
            Joint::Mp => &self.mp,
            Joint::Pip => &self.pip,
            Joint::Dip => &self.dip,
            Joint::Tip => &self.tip,
        }
    }
}

/// Errors of already tracked frames against the true joints, matched by frame counter.
pub fn errors_of(
    method: IkMethod,
    tracked: &[TrackedFrame],
    truth: &[JointSample],
    tracker: TrackerStats,
) -> Result<IkTruthErrors, EvaluationError> {
    let truth_at: HashMap<(u64, Joint), Point3> = truth
        .iter()
        .map(|s| ((s.frame, s.joint), s.position))
        .collect();
    let mut errs: [Vec<f64>; 4] = Default::default();
    for t in tracked {
        for (k, joint) in Joint::ALL.into_iter().enumerate() {
            if let Some(p) = truth_at.get(&(t.frame, joint)) {
                errs[k].push((t.solution.joints.get(joint) - p).norm());
            }
        }
    }
    if errs[1].is_empty() {
        return Err(EvaluationError::NothingToCompare {
            what: "no tracked frame has a true PIP",
        });
    }
    let [mp, pip, dip, tip] = errs.map(|e| DistanceStats::of(&e));
    Ok(IkTruthErrors {
        method,
        mp,
        pip,
        dip,
        tip,
        tracker,
    })
}

/// Runs `method` on `frames` (dorsum and distal receivers only) and scores every
/// joint against the truth of the same recording.
pub fn error_against_truth(
    model: &FingerModel,
    method: IkMethod,
    frames: &[Frame],
    truth: &[JointSample],
) -> Result<IkTruthErrors, EvaluationError> {
    let mut tracker = Tracker::new(model, method)?;
    let tracked = tracker.track(frames);
    errors_of(method, &tracked, truth, tracker.stats())
}
