//! The whole-chain fit (METHODS §6b): every joint of a digit at once, each centre at the
//! reference posture from everything the session knows of it, each source weighted by
//! the noise measured in the same session, each centre with its uncertainty.
//!
//! A digit is a chain of three joints (a finger's MP, PIP, DIP; the thumb's CMC, MP,
//! IP), each between two receivers, and a tip. Per joint, in the sagittal plane (the
//! centre's third coordinate is the plane's, METHODS §7):
//!
//! - **SCoRE, textbook** ([`crate::joint::score`]): every grasp frame holding both
//!   receivers, the centre where the SARA axis crosses the plane. Its uncertainty is
//!   measured: the grasps' spread (the non-repeatable part) and how far the centre moves
//!   between the less and the more flexed half of the frames (the repeatable part: a
//!   receiver sliding on the skin or the tracker's smooth error moves the centre the
//!   receivers see as the joint flexes, and the reference posture is at one end).
//! - **both receivers** (a phalanx is one rigid bone shared by two joints: the joint is
//!   one point seen from either receiver): the SCoRE solve's centre in the child
//!   receiver, carried to the reference posture by the child's pose, averaged with the
//!   parent's.
//! - **grasp weights** (the grasps are repetitions of one skeleton under an artefact
//!   that varies): one SCoRE solve per grasp, combined weighted by each grasp's own
//!   residual.
//! - **landmarks**: the skin point digitised over the joint lies a few millimetres
//!   dorsal of the centre, square to the bones at the joint ([`landmark_priors`]): a
//!   prior on the centre, tight along the bone, looser dorsally, with the stylus's
//!   measured error (the pivot's residual) added.
//!
//! The sources are fused by their information (inverse covariances), the three joints
//! at once: the landmark depths of a digit are correlated (a finger whose joints sit
//! deeper under their creases than the priors say has them all deeper), so SCoRE's
//! disagreement with the priors at one joint moves the others' priors too. The bone
//! directions that orient the landmark priors come from the fused centres, iterated to a
//! fixed point. Each joint then moves towards its prior only by the part of the
//! disagreement its prior's own error cannot explain ([`SHRINK_THRESHOLD`] of the
//! prior's SDs): where SCoRE happens to be right, a prior a little off (a hand unlike the
//! population the priors describe) does not pull it away. The fit reports, per joint,
//! the centre, its SD along the bone and dorsally (of the estimator as made, the move
//! kept), and the χ² of the SCoRE centres against the landmark priors: the build uses
//! the chain fit only where the two agree within their measured uncertainties
//! ([`ChainFit::consistent`]).

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{ModelError, SagittalPlane, SelectionReason};
use crate::cycles::{CycleOptions, extract_cycles};
use crate::digit::Digit;
use crate::joint::{
    JointError, Picked, motion_in_parent, relative_rotation, sara_axis, score_pairs,
};
use crate::math::{Point3, Vector3};
type Vector2 = nalgebra::Vector2<f64>;
type Matrix6 = nalgebra::Matrix6<f64>;
type Vector6 = nalgebra::Vector6<f64>;
use crate::pose::{Pose, rotation_angle};
use serde::{Deserialize, Serialize};

/// Which ingredients of the chain fit are used (METHODS §6b measures each alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
// Each switch is one ingredient, measured on its own.
#[allow(clippy::struct_excessive_bools)]
pub struct ChainOptions {
    /// The landmark priors ([`landmark_priors`]).
    pub landmarks: bool,
    /// Each joint seen from both its receivers.
    pub both_receivers: bool,
    /// One SCoRE solve per grasp, weighted by its residual.
    pub grasp_weights: bool,
    /// The landmark depths of a digit correlated ([`COMMON_DEPTH_CORRELATION`]): a hand
    /// whose joints sit deeper or shallower under their landmarks than the priors moves
    /// them all.
    pub common_depth: bool,
    /// Each joint moves towards its prior only by the disagreement beyond
    /// [`SHRINK_THRESHOLD`] of the prior's own SDs.
    pub shrink: bool,
}

/// The correlation of a digit's three landmark depths ([`ChainOptions::common_depth`]).
/// The depth is the dorsal soft tissue plus the bone head's radius ([`landmark_priors`]),
/// both of which scale with the hand, and the priors' SDs are a near-constant fraction
/// of their depths (27-32 %): mostly one factor per hand. METHODS §6b measures 0, 0.5,
/// 0.8 and 0.95; the mean error falls by 0.05-0.1 mm from 0 to 0.8, no joint is worse.
pub const COMMON_DEPTH_CORRELATION: f64 = 0.8;

/// The disagreement between SCoRE's centre and a joint's prior, in the prior's own SDs
/// (the Mahalanobis distance under the prior's covariance), forgiven the prior
/// ([`ChainOptions::shrink`]): the move towards it is the fused move times
/// `max(0, 1 − τ / |d|)`. Where SCoRE is right the disagreement is the prior's error, so
/// a prior off by up to τ of its SDs moves no centre; beyond, the centre moves by the
/// excess. METHODS §6b measures τ = 1 to 2 against landmark depths shifted by up to
/// 3 / 2 / 1.5 mm: 1.75 is the smallest with no joint worse than textbook SCoRE by
/// more than 0.3 mm at any shift.
pub const SHRINK_THRESHOLD: f64 = 1.75;

impl Default for ChainOptions {
    /// What the default build uses (METHODS §6b: the ingredients that earn their place).
    fn default() -> Self {
        Self {
            landmarks: true,
            common_depth: true,
            shrink: true,
            ..Self::none()
        }
    }
}

impl ChainOptions {
    /// Every ingredient.
    pub fn all() -> Self {
        Self {
            landmarks: true,
            both_receivers: true,
            grasp_weights: true,
            common_depth: true,
            shrink: true,
        }
    }

    /// None: textbook SCoRE + SARA at every joint.
    pub fn none() -> Self {
        Self {
            landmarks: false,
            both_receivers: false,
            grasp_weights: false,
            common_depth: false,
            shrink: false,
        }
    }
}

/// Where a joint's centre lies under its skin landmark (the crease digitised over it):
/// `depth_mm` dorsal of the centre, square to the bones at the joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkPrior {
    /// The dorsal depth of the centre under the landmark, mm.
    pub depth_mm: f64,
    /// Its SD over adults, mm.
    pub depth_sd_mm: f64,
    /// The SD of the landmark's place along the bone (how well a crease marks the joint
    /// line when it is digitised), mm.
    pub along_sd_mm: f64,
}

/// The landmark priors of a digit's three joints, proximal to distal.
///
/// The depth is the dorsal soft tissue (skin and extensor hood, 2-3 mm over the finger
/// joints) plus the radius of the bone's head, whose centre of curvature the joint
/// turns about: 4-6 mm for a metacarpal head, 2-3 mm for a proximal phalanx's, 1.5-2 mm
/// for a middle phalanx's (adult index finger; the thumb's CMC sits under the thenar
/// muscles, its MP and IP like a finger's MP and PIP). The SDs span those ranges. The
/// crease of the dorsal skin over an interphalangeal joint lies over its joint line to
/// a millimetre or so; the MP's knuckle is digitised at its top, 1.5 mm either way.
pub fn landmark_priors(digit: Digit) -> [LandmarkPrior; 3] {
    let p = |depth_mm, depth_sd_mm, along_sd_mm| LandmarkPrior {
        depth_mm,
        depth_sd_mm,
        along_sd_mm,
    };
    if digit.is_thumb() {
        [p(10.0, 3.0, 3.0), p(7.5, 2.0, 1.5), p(5.0, 1.5, 1.0)]
    } else {
        [p(7.5, 2.0, 1.5), p(5.0, 1.5, 1.0), p(3.75, 1.2, 1.0)]
    }
}

/// One joint of the chain as the session holds it.
#[derive(Debug, Clone)]
pub struct ChainJointInput<'a> {
    /// The joint's name in files (`mp`, `pip`, `dip`; the thumb's `cmc`, `mp`, `ip`).
    pub name: &'static str,
    /// The (parent, child) receiver poses of every grasp frame holding both, with the
    /// frame's time, s.
    pub grasp: Vec<(f64, &'a Pose, &'a Pose)>,
    /// The parent and child receivers' mean poses at the reference posture.
    pub reference: (Pose, Pose),
    /// The joint's skin landmark in the world at the reference posture, mm.
    pub landmark: Point3,
}

/// A digit as the chain fit reads it.
#[derive(Debug, Clone)]
pub struct ChainInput<'a> {
    /// Which digit.
    pub digit: Digit,
    /// Its three joints, proximal to distal.
    pub joints: [ChainJointInput<'a>; 3],
    /// The tip (the tip landmark) at the reference posture, world, mm.
    pub tip: Point3,
    /// The sagittal plane.
    pub plane: SagittalPlane,
    /// The tracker's error as the stylus pivot measured it, mm (3-D RMS): the whole
    /// residual ([`crate::pivot::PivotFit::rms_mm`]) for the landmarks the stylus
    /// digitises, and its systematic part ([`crate::pivot::PivotFit::systematic_mm`]),
    /// which every receiver carries as a smooth function of its pose and SCoRE's centre
    /// with it.
    pub stylus_mm: f64,
    /// The systematic part, mm (3-D RMS).
    pub tracker_mm: f64,
    /// How the grasp's cycles are found (for the grasp weights and the spread).
    pub cycles: CycleOptions,
}

/// One joint of the chain fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChainJoint {
    /// The fused centre at the reference posture, world, mm.
    pub centre: Point3,
    /// Its SD along the bone and dorsally, mm.
    pub sd_mm: [f64; 2],
    /// The SCoRE centre (with the ingredients asked for) on the plane, world, mm.
    pub score_centre: Point3,
    /// Its measured SD in the plane (each direction), mm.
    pub score_sd_mm: f64,
    /// Of which the grasps' spread (the non-repeatable part), mm.
    pub score_random_mm: f64,
    /// The landmark prior's centre, world, mm (when the landmarks are used).
    pub landmark_centre: Option<Point3>,
    /// χ² (2 degrees of freedom) of the SCoRE centre against the landmark prior.
    pub chi2: Option<f64>,
    /// The fraction of the fused move towards the prior kept (with
    /// [`ChainOptions::shrink`]; 1 without).
    pub shrink: Option<f64>,
}

/// The chain fit of one digit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainFit {
    /// Which digit.
    #[serde(skip)]
    pub digit: Option<Digit>,
    /// The options it was made with.
    pub options: ChainOptions,
    /// The three joints, proximal to distal.
    pub joints: [ChainJoint; 3],
    /// The bone lengths between the fused centres and to the tip, mm.
    pub lengths_mm: [f64; 3],
    /// χ² (6 degrees of freedom; 4 with a prior left out) of the SCoRE centres against
    /// the landmark priors, their correlation included (when the landmarks are used).
    pub chi2: Option<f64>,
    /// The joint (0 MP, 1 PIP, 2 DIP) whose landmark prior was left out
    /// ([`fit_chain_without`]): it keeps its SCoRE centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_out: Option<usize>,
}

/// χ² of 6 degrees of freedom (three joints, two coordinates each) exceeded with
/// probability 0.01: beyond it the SCoRE centres and the landmark priors disagree by
/// more than their measured uncertainties allow, and one of them is wrong.
pub const CHI2_6DOF_99: f64 = 16.81;

/// χ² of 4 degrees of freedom (two joints) exceeded with probability 0.01: the gate of
/// a fit with one prior left out.
pub const CHI2_4DOF_99: f64 = 13.28;

/// χ² of 2 degrees of freedom (one joint) exceeded with probability 0.01 / 3
/// (`−2 ln(0.01 / 3)`): the gate of each joint alone, 1 % over a digit's three. A
/// landmark 20 mm off where SCoRE's own SD is 5 mm raises the total only to about 14
/// (below [`CHI2_6DOF_99`]), its own joint's to the same: one joint's gross error
/// hides among six degrees of freedom but not among two.
pub const CHI2_2DOF_99_OF_3: f64 = 11.41;

impl ChainFit {
    /// The fused centres, proximal to distal.
    pub fn centres(&self) -> [Point3; 3] {
        self.joints.map(|j| j.centre)
    }

    /// The SCoRE centres and the landmark priors agree within their uncertainties: the
    /// total χ² below [`CHI2_6DOF_99`] ([`CHI2_4DOF_99`] with a prior left out) and each
    /// joint's below [`CHI2_2DOF_99_OF_3`]; `true` without landmarks.
    pub fn consistent(&self) -> bool {
        let bound = if self.left_out.is_some() {
            CHI2_4DOF_99
        } else {
            CHI2_6DOF_99
        };
        self.chi2().is_none_or(|c| c <= bound)
            && self
                .joints
                .iter()
                .all(|j| j.chi2.is_none_or(|c| c <= CHI2_2DOF_99_OF_3))
    }

    /// The total χ² of the SCoRE centres against the landmark priors.
    pub fn chi2(&self) -> Option<f64> {
        self.chi2
    }
}

/// The plane's in-plane basis: the landmark line and the perpendicular in the plane.
fn basis(plane: &SagittalPlane) -> (Vector3, Vector3) {
    let u = plane.line_direction;
    let v = plane.normal.cross(&u).normalize();
    (u, v)
}

fn to_plane(plane: &SagittalPlane, p: &Point3) -> Vector2 {
    let (u, v) = basis(plane);
    let d = p - plane.point;
    Vector2::new(d.dot(&u), d.dot(&v))
}

fn from_plane(plane: &SagittalPlane, x: &Vector2) -> Point3 {
    let (u, v) = basis(plane);
    plane.point + u * x.x + v * x.y
}

/// Where the line through `p` along `a` crosses the plane, in plane coordinates.
fn crossing(plane: &SagittalPlane, p: &Point3, a: &Vector3) -> Option<Vector2> {
    let cos = a.dot(&plane.normal);
    if !(cos.abs() >= 0.5) {
        return None;
    }
    let x = p + a * ((plane.point - p).dot(&plane.normal) / cos);
    Some(to_plane(plane, &x))
}

/// A SCoRE solve's centre on the plane, from the parent receiver (and, with
/// `both`, the mean with the child's).
fn score_on_plane(
    name: &str,
    pairs: &Picked<'_>,
    reference: &(Pose, Pose),
    plane: &SagittalPlane,
    both: bool,
) -> Result<(Vector2, f64), ModelError> {
    let fit = score_pairs(name, pairs, true)?;
    let axis = sara_axis(&fit);
    let in_plane = |pose: &Pose, c: &Point3, a: &Vector3| {
        crossing(plane, &pose.transform_point(c), &(pose.rotation * a))
    };
    let undefined = || {
        ModelError::Joint(JointError::NoRelativeMotion {
            joint: name.to_owned(),
            singular_values: fit.singular_values,
        })
    };
    let parent =
        in_plane(&reference.0, &fit.centre_in_parent, &axis.dir_in_parent).ok_or_else(undefined)?;
    let x = if both {
        let child = in_plane(&reference.1, &fit.centre_in_child, &axis.dir_in_child)
            .ok_or_else(undefined)?;
        (parent + child) / 2.0
    } else {
        parent
    };
    Ok((x, fit.residual_rms_mm))
}

/// The SCoRE part of one joint: its centre on the plane and its measured SD, and the
/// grasps' spread.
fn score_term(
    joint: &ChainJointInput<'_>,
    plane: &SagittalPlane,
    cycles: &CycleOptions,
    tracker_mm: f64,
    options: ChainOptions,
) -> Result<(Vector2, f64, f64), ModelError> {
    let name = joint.name;
    let series: Vec<(&Pose, &Pose)> = joint.grasp.iter().map(|&(_, p, c)| (p, c)).collect();
    let t: Vec<f64> = joint.grasp.iter().map(|&(t, _, _)| t).collect();
    let rel_ref = relative_rotation(&joint.reference.0, &joint.reference.1);
    let angle: Vec<f64> = series
        .iter()
        .map(|&(p, c)| rotation_angle(&motion_in_parent(&relative_rotation(p, c), &rel_ref)))
        .collect();
    let all: Vec<usize> = (0..series.len()).collect();
    let solve = |index: &[usize]| {
        score_on_plane(
            name,
            &Picked {
                series: &series,
                index,
            },
            &joint.reference,
            plane,
            options.both_receivers,
        )
    };
    let (whole, _) = solve(&all)?;
    // The grasps: one solve each, over the whole cycle (trough to trough).
    let found = extract_cycles(name, &t, &angle, cycles)?;
    let mut per_grasp: Vec<(Vector2, f64)> = Vec::new();
    for c in &found.cycles {
        let index: Vec<usize> = (c.start..=c.end).collect();
        if let Ok(x) = solve(&index) {
            per_grasp.push(x);
        }
    }
    let (centre, random) = if per_grasp.len() >= 2 {
        let weight = |r: f64| 1.0 / r.max(1e-6).powi(2);
        let total: f64 = per_grasp.iter().map(|&(_, r)| weight(r)).sum();
        let mean = per_grasp
            .iter()
            .map(|&(x, r)| x * weight(r))
            .sum::<Vector2>()
            / total;
        let n = per_grasp.len() as f64;
        // Per coordinate: the weighted variance of one grasp's centre over n − 1, over n
        // for the mean's.
        let var = per_grasp
            .iter()
            .map(|&(x, r)| weight(r) * (x - mean).norm_squared() / 2.0)
            .sum::<f64>()
            / total
            * n
            / (n - 1.0);
        let centre = if options.grasp_weights { mean } else { whole };
        (centre, (var / n).sqrt())
    } else {
        (whole, 0.0)
    };
    // The repeatable part: the less and the more flexed half of the frames.
    let mut sorted = angle.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let low: Vec<usize> = all
        .iter()
        .copied()
        .filter(|&i| angle[i] <= median)
        .collect();
    let high: Vec<usize> = all.iter().copied().filter(|&i| angle[i] > median).collect();
    // To first order the centre the receivers see moves linearly with the angle, so the
    // two halves' centres, at their effective angles, extrapolate to the whole grasp's
    // against the reference posture's (where the angle is 0): that distance is the bias
    // of the whole-grasp centre, its RMS per coordinate that over √2. A frame tells the
    // centre by how far it has turned, `|I − R(θ)|² ≈ θ²`: a solve's effective angle is
    // the θ²-weighted mean, `Σθ³ / Σθ²`.
    let mean_of = |index: &[usize]| {
        let (num, den) = index.iter().fold((0.0, 0.0), |(n, d), &i| {
            let a2 = angle[i] * angle[i];
            (n + a2 * angle[i], d + a2)
        });
        if den > 0.0 { num / den } else { 0.0 }
    };
    let (mean_low, mean_high, mean_all) = (mean_of(&low), mean_of(&high), mean_of(&all));
    let systematic = match (solve(&low), solve(&high)) {
        (Ok((a, _)), Ok((b, _))) if mean_high - mean_low > 1e-3 => {
            (a - b).norm() * mean_all / (mean_high - mean_low) / std::f64::consts::SQRT_2
        }
        _ => 0.0,
    };
    // Two receivers' smooth errors, each `tracker_mm` in 3-D (per coordinate over √3),
    // move the centre they see by as much as their difference: √(2/3) per coordinate.
    let tracker = tracker_mm * (2.0f64 / 3.0).sqrt();
    let sd = (random * random + systematic * systematic + tracker * tracker).sqrt();
    Ok((centre, sd, random))
}

/// The whole-chain fit of one digit (module docs).
pub fn fit_chain(input: &ChainInput<'_>, options: &ChainOptions) -> Result<ChainFit, ModelError> {
    fit_chain_without(input, options, None)
}

/// The SD a left-out prior is given: uninformative against millimetres, the others'
/// marginal covariance unchanged (a scaled coordinate of a Gaussian leaves the rest's).
const LEFT_OUT_SD_MM: f64 = 1e4;

/// [`fit_chain`] with the landmark prior of joint `left_out` (0 MP, 1 PIP, 2 DIP) not
/// used: that joint keeps its SCoRE centre, the χ² counts the other two joints (4
/// degrees of freedom), and the depths' correlation still ties the two priors used.
pub fn fit_chain_without(
    input: &ChainInput<'_>,
    options: &ChainOptions,
    left_out: Option<usize>,
) -> Result<ChainFit, ModelError> {
    let plane = &input.plane;
    let mut priors = landmark_priors(input.digit);
    if let Some(k) = left_out.filter(|&k| k < 3) {
        priors[k].depth_sd_mm = LEFT_OUT_SD_MM;
        priors[k].along_sd_mm = LEFT_OUT_SD_MM;
    }
    let mut scores = Vec::with_capacity(3);
    for j in &input.joints {
        scores.push(score_term(
            j,
            plane,
            &input.cycles,
            input.tracker_mm,
            *options,
        )?);
    }
    let landmarks: Vec<Vector2> = input
        .joints
        .iter()
        .map(|j| to_plane(plane, &j.landmark))
        .collect();
    let tip = to_plane(plane, &input.tip);
    // Dorsal: the side of the landmarks and of the child receivers (taped on the dorsal
    // skin, 5-20 mm above the bone) from the SCoRE centres, over the three joints. The
    // landmarks alone are a few millimetres up, within SCoRE's error of a shallow joint.
    let side: f64 = (0..3)
        .map(|k| {
            let receiver = to_plane(
                plane,
                &Point3::from(input.joints[k].reference.1.translation),
            );
            (landmarks[k] - scores[k].0).y + (receiver - scores[k].0).y
        })
        .sum();
    let xs = Vector6::from_iterator(scores.iter().flat_map(|s| [s.0.x, s.0.y]));
    let mut cov_s = Matrix6::zeros();
    for (k, s) in scores.iter().enumerate() {
        let v = s.1.max(1e-3).powi(2);
        cov_s[(2 * k, 2 * k)] = v;
        cov_s[(2 * k + 1, 2 * k + 1)] = v;
    }
    let mut joints = [0, 1, 2].map(|k| {
        let (xs, sd, random) = scores[k];
        ChainJoint {
            centre: from_plane(plane, &xs),
            sd_mm: [sd, sd],
            score_centre: from_plane(plane, &xs),
            score_sd_mm: sd,
            score_random_mm: random,
            landmark_centre: None,
            chi2: None,
            shrink: None,
        }
    });
    let mut total_chi2 = None;
    if options.landmarks {
        let rho = if options.common_depth {
            COMMON_DEPTH_CORRELATION
        } else {
            0.0
        };
        let tau = if options.shrink {
            SHRINK_THRESHOLD
        } else {
            0.0
        };
        let mut x: Vec<Vector2> = scores.iter().map(|s| s.0).collect();
        // Fixed-point iterations on the bone directions (three are ample: a degree of bone
        // direction moves a prior by depth × 0.017 ≈ 0.1 mm).
        for _ in 0..4 {
            let previous = x.clone();
            // Each joint's bone (along) and dorsal directions, from the current centres
            // (the MP's crease is square to the proximal bone alone).
            let frames: [(Vector2, Vector2); 3] = std::array::from_fn(|k| {
                let next = if k < 2 { previous[k + 1] } else { tip };
                let distal = (next - previous[k]).try_normalize(1e-9);
                let proximal = (k > 0)
                    .then(|| (previous[k] - previous[k - 1]).try_normalize(1e-9))
                    .flatten();
                let bone = match (proximal, distal) {
                    (Some(a), Some(b)) => (a + b).try_normalize(1e-9).unwrap_or(b),
                    (None, Some(b)) => b,
                    (Some(a), None) => a,
                    (None, None) => Vector2::x(),
                };
                let mut dorsal = Vector2::new(-bone.y, bone.x);
                if dorsal.y * side < 0.0 {
                    dorsal = -dorsal;
                }
                (bone, dorsal)
            });
            // The priors' centres and their covariance: along the bone and dorsally per
            // joint, the depths correlated across the joints by `rho` (a common depth), the
            // stylus and its carrier receiver per coordinate √(2/3) of the 3-D RMS.
            let s2 = input.stylus_mm.powi(2) * 2.0 / 3.0;
            let xl = Vector6::from_iterator((0..3).flat_map(|k| {
                let c = landmarks[k] - frames[k].1 * priors[k].depth_mm;
                [c.x, c.y]
            }));
            let mut cov_l = Matrix6::zeros();
            for j in 0..3 {
                for k in 0..3 {
                    let (bj, dj) = frames[j];
                    let (bk, dk) = frames[k];
                    let (along, depth, stylus) = if j == k {
                        (
                            priors[j].along_sd_mm.powi(2),
                            priors[j].depth_sd_mm.powi(2),
                            s2,
                        )
                    } else {
                        (
                            0.0,
                            rho * priors[j].depth_sd_mm * priors[k].depth_sd_mm,
                            0.0,
                        )
                    };
                    let block = bj * bk.transpose() * (along + stylus)
                        + dj * dk.transpose() * (depth + if j == k { stylus } else { 0.0 });
                    cov_l.fixed_view_mut::<2, 2>(2 * j, 2 * k).copy_from(&block);
                }
            }
            let (Some(ws), Some(wl), Some(total_inv)) = (
                cov_s.try_inverse(),
                cov_l.try_inverse(),
                (cov_s + cov_l).try_inverse(),
            ) else {
                break;
            };
            let Some(cov) = (ws + wl).try_inverse() else {
                break;
            };
            // The gain towards the priors, `x = x_S + K (x_L − x_S)`.
            let gain = cov * wl;
            let d = xl - xs;
            total_chi2 = Some((d.transpose() * total_inv * d)[(0, 0)]);
            // Each joint moves towards its prior only by the part of the disagreement its
            // prior's own error cannot explain: the positive part of 1 − τ / |d|, |d| the
            // disagreement in the prior's SDs.
            let f: [f64; 3] = std::array::from_fn(|k| {
                let dk = d.fixed_rows::<2>(2 * k).into_owned();
                let lk = cov_l.fixed_view::<2, 2>(2 * k, 2 * k).into_owned();
                let m = lk
                    .try_inverse()
                    .map_or(0.0, |w| (dk.transpose() * w * dk)[(0, 0)].max(0.0).sqrt());
                match tau {
                    t if !(t > 0.0) => 1.0,
                    t if m > t => 1.0 - t / m,
                    _ => 0.0,
                }
            });
            let mut shrunk = gain;
            for (k, fk) in f.iter().enumerate() {
                for c in 0..2 {
                    shrunk.row_mut(2 * k + c).scale_mut(*fk);
                }
            }
            let fused = xs + shrunk * d;
            // Its covariance, the gain taken as fixed: (I − K) Σ_S (I − K)ᵀ + K Σ_L Kᵀ.
            let i_k = Matrix6::identity() - shrunk;
            let cov_f = i_k * cov_s * i_k.transpose() + shrunk * cov_l * shrunk.transpose();
            for k in 0..3 {
                let dk = d.fixed_rows::<2>(2 * k).into_owned();
                let tk = (cov_s + cov_l)
                    .fixed_view::<2, 2>(2 * k, 2 * k)
                    .into_owned();
                let ck = cov_f.fixed_view::<2, 2>(2 * k, 2 * k).into_owned();
                let (bone, dorsal) = frames[k];
                let xk = Vector2::new(fused[2 * k], fused[2 * k + 1]);
                let joint = &mut joints[k];
                joint.chi2 = tk.try_inverse().map(|w| (dk.transpose() * w * dk)[(0, 0)]);
                joint.landmark_centre =
                    Some(from_plane(plane, &Vector2::new(xl[2 * k], xl[2 * k + 1])));
                joint.centre = from_plane(plane, &xk);
                joint.shrink = Some(f[k]);
                joint.sd_mm = [
                    (bone.transpose() * ck * bone)[(0, 0)].max(0.0).sqrt(),
                    (dorsal.transpose() * ck * dorsal)[(0, 0)].max(0.0).sqrt(),
                ];
                x[k] = xk;
            }
            if (0..3).all(|k| (x[k] - previous[k]).norm() < 1e-6) {
                break;
            }
        }
    }
    let c = joints.map(|j| j.centre);
    Ok(ChainFit {
        digit: Some(input.digit),
        options: *options,
        lengths_mm: [
            (c[0] - c[1]).norm(),
            (c[1] - c[2]).norm(),
            (c[2] - input.tip).norm(),
        ],
        joints,
        chi2: total_chi2,
        left_out: left_out.filter(|&k| k < 3 && options.landmarks),
    })
}

/// [`fit_chain`] of a single-finger session, from its plain build (the reference
/// receivers, landmarks, sagittal plane and pivot of `model` and `quality`).
pub fn chain_fit(
    capture: &crate::capture::Capture,
    model: &super::FingerModel,
    quality: &super::ModelQuality,
    options: &ChainOptions,
) -> Result<ChainFit, ModelError> {
    chain_fit_input(capture, model, quality, |input| fit_chain(input, options))
}

/// [`chain_fit`] with the default options and the landmark prior of joint `left_out`
/// not used ([`fit_chain_without`]).
pub fn chain_fit_without(
    capture: &crate::capture::Capture,
    model: &super::FingerModel,
    quality: &super::ModelQuality,
    left_out: Option<usize>,
) -> Result<ChainFit, ModelError> {
    chain_fit_input(capture, model, quality, |input| {
        fit_chain_without(input, &ChainOptions::default(), left_out)
    })
}

fn chain_fit_input(
    capture: &crate::capture::Capture,
    model: &super::FingerModel,
    quality: &super::ModelQuality,
    fit: impl FnOnce(&ChainInput<'_>) -> Result<ChainFit, ModelError>,
) -> Result<ChainFit, ModelError> {
    use crate::sample::Segment;
    let map = &capture.meta.stations;
    let station = |segment| {
        map.station(segment)
            .ok_or(ModelError::MissingStation { segment })
    };
    let r = &model.reference_receivers;
    let l = &quality.landmarks;
    let joint = |name: &'static str,
                 (parent, child): (Segment, Segment),
                 reference: (Pose, Pose),
                 landmark: Point3|
     -> Result<ChainJointInput<'_>, ModelError> {
        let (sp, sc) = (station(parent)?, station(child)?);
        Ok(ChainJointInput {
            name,
            grasp: capture
                .grasp
                .iter()
                .filter_map(|f| Some((f.t_s, f.pose(sp)?, f.pose(sc)?)))
                .collect(),
            reference,
            landmark,
        })
    };
    let digit = capture.meta.finger.parse().unwrap_or(Digit::Index);
    let input = ChainInput {
        digit,
        joints: [
            joint(
                "mp",
                (Segment::Dorsum, Segment::Proximal),
                (r.dorsum, r.proximal),
                l.mp.world,
            )?,
            joint(
                "pip",
                (Segment::Proximal, Segment::Middle),
                (r.proximal, r.middle),
                l.pip.world,
            )?,
            joint(
                "dip",
                (Segment::Middle, Segment::Distal),
                (r.middle, r.distal),
                l.dip.world,
            )?,
        ],
        tip: l.tip.world,
        plane: quality.sagittal_plane,
        stylus_mm: quality.pivot.rms_mm,
        tracker_mm: quality.pivot.systematic_mm(),
        cycles: CycleOptions::default(),
    };
    fit(&input)
}

/// Where the priors and the SCoRE centres disagree as a whole: the fit with one prior
/// left out that agrees ([`CHI2_4DOF_99`]), the most consistent of the three; `None` when
/// none does. A landmark digitised at the wrong crease is one landmark: the other two
/// joints keep their priors, that one its SCoRE centre.
fn leave_one_out(
    capture: &crate::capture::Capture,
    model: &super::FingerModel,
    quality: &super::ModelQuality,
) -> Option<ChainFit> {
    (0..3)
        .filter_map(|k| chain_fit_without(capture, model, quality, Some(k)).ok())
        .filter(ChainFit::consistent)
        .min_by(|a, b| a.chi2.unwrap_or(0.0).total_cmp(&b.chi2.unwrap_or(0.0)))
}

/// The model with the given joints' centres (proximal to distal; `None` keeps a
/// joint's) at the reference posture: its centres in the receivers, bone lengths,
/// segment frames and length warnings follow; its axes do not change.
pub(super) fn with_centres(
    mut model: super::FingerModel,
    centres: [Option<Point3>; 3],
) -> super::FingerModel {
    let r = &mut model.reference;
    for (slot, c) in [&mut r.mp, &mut r.pip, &mut r.dip].into_iter().zip(centres) {
        if let Some(c) = c {
            *slot = c;
        }
    }
    let reference = model.reference;
    model.lengths_mm = crate::capture::SegmentLengths {
        proximal: (reference.mp - reference.pip).norm(),
        middle: (reference.pip - reference.dip).norm(),
        distal: (reference.dip - reference.tip).norm(),
    };
    let refs = model.reference_receivers;
    let plane = model.quality.sagittal_plane;
    model.segment_in_receiver = super::segment_frames::segment_in_receiver(
        &plane.line_direction,
        &plane.normal,
        &reference,
        &refs,
    );
    let place = |j: &mut super::JointInReceivers, c: &Point3, parent: &Pose, child: &Pose| {
        j.centre_in_parent_mm = parent.inverse_transform_point(c);
        j.centre_in_child_mm = child.inverse_transform_point(c);
    };
    let joints = &mut model.joints;
    place(&mut joints.mp, &reference.mp, &refs.dorsum, &refs.proximal);
    place(
        &mut joints.pip,
        &reference.pip,
        &refs.proximal,
        &refs.middle,
    );
    place(&mut joints.dip, &reference.dip, &refs.middle, &refs.distal);
    model.quality.length_warnings = crate::anthropometry::check_digit_lengths(
        super::build::digit_of(&model.finger),
        &model.lengths_mm,
    )
    .into_iter()
    .map(super::Finding::Made)
    .collect();
    model
}

/// What the chain fit changed in a build ([`apply_chain`]).
pub(super) struct ChainChoice {
    /// The model, its plain-SCoRE joints' centres from the chain fit.
    pub(super) model: super::FingerModel,
    /// Per joint (proximal to distal), whether its centre is the chain fit's.
    pub(super) used: [bool; 3],
    /// Why.
    pub(super) reason: SelectionReason,
}

/// The chain fit's centres in place of plain SCoRE's at the joints in `plain` (the
/// joints whose centre the build chose to be plain SCoRE), the landmark priors included
/// only where they agree with SCoRE within their measured uncertainties
/// ([`ChainFit::consistent`]); otherwise the textbook SCoRE centres (every grasp frame).
pub(super) fn apply_chain(
    capture: &crate::capture::Capture,
    model: super::FingerModel,
    quality: &super::ModelQuality,
    plain: [bool; 3],
) -> ChainChoice {
    let unchanged = |model, reason| ChainChoice {
        model,
        used: [false; 3],
        reason,
    };
    if !plain.iter().any(|&p| p) {
        return unchanged(model, SelectionReason::ChainNotNeeded);
    }
    let Ok(fit) = chain_fit(capture, &model, quality, &ChainOptions::default()) else {
        return unchanged(model, SelectionReason::ChainNotMade);
    };
    let chi2 = fit.chi2().unwrap_or(0.0);
    let (fit, reason) = if fit.consistent() {
        let sd_mm = fit.joints.map(|j| j.sd_mm);
        (fit, SelectionReason::ChainFused { chi2, sd_mm })
    } else if let Some(f) = leave_one_out(capture, &model, quality) {
        let reason = SelectionReason::ChainFusedLeftOut {
            chi2,
            joint: crate::sample::Joint::ALL[f.left_out.unwrap_or(0)],
            chi2_left: f.chi2().unwrap_or(0.0),
            sd_mm: f.joints.map(|j| j.sd_mm),
        };
        (f, reason)
    } else {
        let Ok(f) = chain_fit(capture, &model, quality, &ChainOptions::none()) else {
            return unchanged(model, SelectionReason::ChainNotMade);
        };
        (f, SelectionReason::ChainTextbook { chi2 })
    };
    let c = fit.centres();
    let centres = std::array::from_fn(|k| plain[k].then_some(c[k]));
    ChainChoice {
        model: with_centres(model, centres),
        used: plain,
        reason,
    }
}
