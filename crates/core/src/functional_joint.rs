//! One functional joint between any two receivers, from their relative motion alone
//! (FORMATS.md, joint.json): a finger joint, a wrist, an elbow, a hinged test rig.
//!
//! The same estimators as the finger model (thesis 2-2-3 and 4-1-2, METHODS §4-5):
//! the centre is the point fixed in both receivers (SCoRE, Ehrig et al. 2006,
//! [`crate::joint::score`]) and the axis is the direction fixed in both (SARA, Ehrig
//! et al. 2007, [`crate::joint::sara_axis`]). What this module adds is the judgement
//! a lab needs before it trusts either: how far the joint turned about the axis, how
//! much it turned about anything else, whether it is a hinge or a ball, and whether
//! the motion fixes a centre at all. A receiver turned by hand, or a joint whose
//! centre wanders, has no point fixed in both: the least-squares "centre" of such a
//! motion is a compromise, not a joint, and is reported as `None` with the reason.

// `!(x >= limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::joint::{
    JointError, MIN_JOINT_FRAMES, flexion_sign, motion_in_parent, relative_rotation, sara_axis,
    score, twist_angle,
};
use crate::math::{Point3, Rotation3, Vector3};
use crate::pose::{Pose, rotation_angle};
use nalgebra::Unit;
use serde::{Deserialize, Serialize};

/// The thresholds of the judgement, with their reasons.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FunctionalJointOptions {
    /// Least rotation, degrees, about an axis for that axis (and a centre off it) to be
    /// determined: the finger model's own gate (`CycleOptions::min_range_deg`). Over
    /// 15° a Liberty's 0.15° orientation error (manual, static accuracy) tilts the
    /// axis by well under a degree and its 0.8 mm position error moves a centre by a
    /// few millimetres at most.
    pub min_range_deg: f64,
    /// A motion whose rotation about any axis other than the main one reaches this many
    /// degrees (its 95th percentile) is a ball joint (two or three degrees of freedom),
    /// below it a hinge: the same 15°, since below it the second axis is not determined.
    pub ball_off_axis_deg: f64,
    /// Largest disagreement, mm, between the centres fitted to the first and to the second
    /// half of the motion for the centre to be given. A centre is a point fixed in both
    /// receivers; one that moves by more than this between two halves of the same motion
    /// is not fixed. 5 mm is several times what noise and skin motion shift a real
    /// joint's fitted centre by (the simulated finger's halves agree to well under a
    /// millimetre), and a third of a finger joint's width: a centre less reproducible
    /// than that locates nothing.
    pub centre_tolerance_mm: f64,
}

impl Default for FunctionalJointOptions {
    fn default() -> Self {
        Self {
            min_range_deg: 15.0,
            ball_off_axis_deg: 15.0,
            centre_tolerance_mm: 5.0,
        }
    }
}

/// What kind of joint the motion shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// One dominant axis.
    Hinge,
    /// Rotation about more than one axis.
    Ball,
    /// Too little motion to say.
    None,
}

impl JointKind {
    /// `hinge`, `ball` or `none`.
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Hinge => "hinge",
            JointKind::Ball => "ball",
            JointKind::None => "none",
        }
    }
}

/// The range of the angle about the axis, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AngleRangeDeg {
    /// Smallest angle, degrees.
    pub min: f64,
    /// Largest angle, degrees.
    pub max: f64,
    /// `max − min`, degrees.
    pub range: f64,
}

/// The centre, where the motion fixes one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FunctionalCentre {
    /// In the parent receiver's frame, mm (for a hinge: the point of the axis nearest
    /// both receivers' origins, the minimum-norm SCoRE solution).
    pub in_parent_mm: Point3,
    /// In the child receiver's frame, mm.
    pub in_child_mm: Point3,
}

/// One frame of the motion, for plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointTrace {
    /// Time, s.
    pub t_s: f64,
    /// The rotation about the axis since the first frame used, degrees.
    pub angle_deg: f64,
    /// The rest of the rotation since the first frame (about axes across the main one),
    /// degrees.
    pub off_axis_deg: f64,
}

/// The analysis of one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FunctionalJoint {
    /// Frames holding both receivers.
    pub frames_used: usize,
    /// The axis in the parent receiver's frame, unit, oriented so that the motion's
    /// largest excursion from the first frame is positive (flexion, for a joint that
    /// starts stretched).
    pub axis_in_parent: Vector3,
    /// The same axis in the child receiver's frame.
    pub axis_in_child: Vector3,
    /// The angle about the axis from the first frame used.
    pub angle_deg: AngleRangeDeg,
    /// RMS over frames of the rotation about other axes, degrees.
    pub off_axis_rms_deg: f64,
    /// Its 95th percentile, degrees.
    pub off_axis_p95_deg: f64,
    /// The centre, `None` when the motion does not fix one (see `warnings`).
    pub centre: Option<FunctionalCentre>,
    /// RMS of `|t_P + R_P c_P − t_C − R_C c_C|` of the SCoRE fit (given with or without
    /// a centre: it says how far the motion is from turning about a fixed point), mm.
    pub centre_rms_mm: f64,
    /// How far apart the centres fitted to each half of the motion are (across the axis,
    /// for a hinge), mm; `None` when a half moved too little to be fitted.
    pub centre_halves_mm: Option<f64>,
    /// Singular values of the SCoRE system over `√N`, largest first (a hinge has one
    /// near zero, a rigid pair three).
    pub singular_values: [f64; 6],
    /// `hinge`, `ball` or `none`.
    pub kind: JointKind,
    /// What a reader should know: why a centre is missing, what a hinge's centre means.
    pub warnings: Vec<String>,
    /// The angle and the off-axis rotation frame by frame.
    pub trace: Vec<JointTrace>,
}

/// Why a joint could not be analysed at all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FunctionalJointError {
    /// Too few frames hold both receivers.
    #[error("only {frames} frames hold both receivers (need {needed})")]
    TooFewFrames {
        /// Frames found.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// A pose is not finite.
    #[error("the pose of frame {index} (0-based, among the frames used) is not finite")]
    NonFinite {
        /// Which frame.
        index: usize,
    },
}

/// The rotation about `axis` (radians) and the remaining "swing" (radians) of a rotation.
fn twist_and_swing(motion: &Rotation3, axis: &Vector3) -> (f64, f64) {
    let theta = twist_angle(motion, axis);
    let Some(unit) = Unit::try_new(*axis, 1e-12) else {
        return (theta, rotation_angle(motion));
    };
    let swing = motion * Rotation3::from_axis_angle(&unit, -theta);
    (theta, rotation_angle(&swing))
}

fn percentile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return 0.0;
    }
    // Index in range by construction.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i.min(v.len() - 1)]
}

/// Analyses the joint between a parent and a child receiver from the frames that hold
/// both: `(t_s, parent pose, child pose)` in time order.
///
/// Steps (thesis 2-2-3 and 4-1-2, METHODS §4-5): the SCoRE system over every frame,
/// its weakest right singular vector as the SARA axis, the rotation of the child since
/// the first frame split into its turn about the axis (the joint angle) and the rest
/// (off-axis motion), the kind from the two ranges, and the centre from SCoRE (the
/// minimum-norm point of the axis for a hinge) kept only if the first and second halves
/// of the motion agree on it ([`FunctionalJointOptions::centre_tolerance_mm`]).
///
/// ```
/// use phalanx_core::functional_joint::{analyse, FunctionalJointOptions, JointKind};
/// use phalanx_core::math::{Rotation3, Vector3};
/// use phalanx_core::pose::Pose;
/// // A hinge about the parent's y axis through (0, 0, 30) mm, turned 0-80° and back.
/// let frames: Vec<(f64, Pose, Pose)> = (0..400)
///     .map(|i| {
///         let t = f64::from(i) / 100.0;
///         let angle = 80f64.to_radians() * 0.5 * (1.0 - (t * std::f64::consts::PI).cos());
///         let r = Rotation3::from_axis_angle(&Vector3::y_axis(), angle);
///         let c = Vector3::new(0.0, 0.0, 30.0);
///         (t, Pose::identity(), Pose::new(r, c - r * Vector3::new(0.0, 0.0, -20.0)))
///     })
///     .collect();
/// let joint = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
/// assert_eq!(joint.kind, JointKind::Hinge);
/// assert!((joint.angle_deg.range - 80.0).abs() < 1e-6);
/// assert!(joint.axis_in_parent.cross(&Vector3::y()).norm() < 1e-9);
/// let centre = joint.centre.unwrap();
/// assert!((centre.in_parent_mm - nalgebra::Point3::new(0.0, 0.0, 30.0)).norm() < 1e-6);
/// ```
pub fn analyse(
    frames: &[(f64, Pose, Pose)],
    options: &FunctionalJointOptions,
) -> Result<FunctionalJoint, FunctionalJointError> {
    let n = frames.len();
    if n < MIN_JOINT_FRAMES {
        return Err(FunctionalJointError::TooFewFrames {
            frames: n,
            needed: MIN_JOINT_FRAMES,
        });
    }
    for (index, (t, p, c)) in frames.iter().enumerate() {
        let finite = t.is_finite()
            && [p, c].iter().all(|pose| {
                pose.translation.iter().all(|v| v.is_finite())
                    && pose.rotation.matrix().iter().all(|v| v.is_finite())
            });
        if !finite {
            return Err(FunctionalJointError::NonFinite { index });
        }
    }
    let pairs: Vec<(Pose, Pose)> = frames.iter().map(|(_, p, c)| (*p, *c)).collect();
    let rel0 = relative_rotation(&pairs[0].0, &pairs[0].1);
    let motions: Vec<Rotation3> = pairs
        .iter()
        .map(|(p, c)| motion_in_parent(&relative_rotation(p, c), &rel0))
        .collect();
    let scale = (n as f64).sqrt();
    let mut warnings = Vec::new();

    let fit = match score("joint", &pairs, true) {
        Ok(fit) => fit,
        Err(JointError::NoRelativeMotion {
            singular_values, ..
        }) => {
            // The receivers turned together: no axis, no centre.
            let peak = motions
                .iter()
                .map(|m| rotation_angle(m).to_degrees())
                .fold(0.0, f64::max);
            warnings.push(format!(
                "the receivers did not turn relative to each other (at most {peak:.2}°): no axis and no centre"
            ));
            let trace = frames
                .iter()
                .zip(&motions)
                .map(|((t, _, _), m)| JointTrace {
                    t_s: *t,
                    angle_deg: 0.0,
                    off_axis_deg: rotation_angle(m).to_degrees(),
                })
                .collect();
            return Ok(FunctionalJoint {
                frames_used: n,
                axis_in_parent: Vector3::zeros(),
                axis_in_child: Vector3::zeros(),
                angle_deg: AngleRangeDeg {
                    min: 0.0,
                    max: 0.0,
                    range: 0.0,
                },
                off_axis_rms_deg: 0.0,
                off_axis_p95_deg: peak,
                centre: None,
                centre_rms_mm: f64::NAN,
                centre_halves_mm: None,
                singular_values: singular_values.map(|s| s / scale),
                kind: JointKind::None,
                warnings,
                trace,
            });
        }
        // `score` fails otherwise only on too few frames, checked above.
        Err(_) => {
            return Err(FunctionalJointError::TooFewFrames {
                frames: n,
                needed: MIN_JOINT_FRAMES,
            });
        }
    };
    let line = sara_axis(&fit);
    let sign = flexion_sign(&line.dir_in_parent, &motions);
    let axis_in_parent = line.dir_in_parent * sign;
    let axis_in_child = line.dir_in_child * sign;

    let mut angles = Vec::with_capacity(n);
    let mut swings = Vec::with_capacity(n);
    for m in &motions {
        let (theta, swing) = twist_and_swing(m, &axis_in_parent);
        angles.push(theta.to_degrees());
        swings.push(swing.to_degrees());
    }
    let min = angles.iter().copied().fold(f64::INFINITY, f64::min);
    let max = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let range = max - min;
    let off_axis_rms_deg = (swings.iter().map(|s| s * s).sum::<f64>() / n as f64).sqrt();
    let off_axis_p95_deg = percentile(&swings, 0.95);
    let kind = if !(range >= options.min_range_deg) && !(off_axis_p95_deg >= options.min_range_deg)
    {
        JointKind::None
    } else if off_axis_p95_deg >= options.ball_off_axis_deg {
        JointKind::Ball
    } else {
        JointKind::Hinge
    };

    // The ball's centre is a point: solve with every direction; the hinge's is a line:
    // the minimum-norm point on it.
    let centre_fit = if kind == JointKind::Ball {
        score("joint", &pairs, false).unwrap_or(fit)
    } else {
        fit
    };
    let centre_rms_mm = centre_fit.residual_rms_mm;
    let across = |v: Vector3| {
        if kind == JointKind::Ball {
            v
        } else {
            v - axis_in_parent * axis_in_parent.dot(&v)
        }
    };
    // The halves: each must turn enough on its own to fix the same things.
    let half = n / 2;
    let moved_enough = |range_of: &[f64]| {
        let lo = range_of.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = range_of.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        hi - lo >= options.min_range_deg
    };
    let centre_halves_mm = if half >= MIN_JOINT_FRAMES
        && moved_enough(&angles[..half])
        && moved_enough(&angles[half..])
    {
        let drop_weakest = kind != JointKind::Ball;
        match (
            score("joint", &pairs[..half], drop_weakest),
            score("joint", &pairs[half..], drop_weakest),
        ) {
            (Ok(a), Ok(b)) => Some(across(a.centre_in_parent - b.centre_in_parent).norm()),
            _ => None,
        }
    } else {
        None
    };

    let centre_point = FunctionalCentre {
        in_parent_mm: centre_fit.centre_in_parent,
        in_child_mm: centre_fit.centre_in_child,
    };
    let centre = match (kind, centre_halves_mm) {
        (JointKind::None, _) => {
            warnings.push(format!(
                "the joint turned through only {range:.1}° about its main axis and {off_axis_p95_deg:.1}° about others (need {:.0}°): no axis and no centre can be trusted",
                options.min_range_deg
            ));
            None
        }
        (_, Some(d)) if !(d <= options.centre_tolerance_mm) => {
            warnings.push(format!(
                "no centre: the point fixed in both receivers moves by {d:.1} mm between the first and second half of the motion (tolerance {:.1} mm), so the rotation has no fixed centre (a receiver turned by hand, or a joint that slides); the least-squares point leaves {centre_rms_mm:.1} mm RMS unexplained",
                options.centre_tolerance_mm
            ));
            None
        }
        (_, None) => {
            warnings.push(
                "the centre could not be checked: one half of the motion turned too little to be fitted on its own"
                    .to_owned(),
            );
            Some(centre_point)
        }
        (_, Some(_)) => Some(centre_point),
    };
    if kind == JointKind::Hinge && centre.is_some() {
        warnings.push(
            "hinge: the centre slides freely along the axis; the point given is the one nearest both receivers' origins"
                .to_owned(),
        );
    }
    let trace = frames
        .iter()
        .zip(angles.iter().zip(&swings))
        .map(|((t, _, _), (&angle_deg, &off_axis_deg))| JointTrace {
            t_s: *t,
            angle_deg,
            off_axis_deg,
        })
        .collect();
    Ok(FunctionalJoint {
        frames_used: n,
        axis_in_parent,
        axis_in_child,
        angle_deg: AngleRangeDeg { min, max, range },
        off_axis_rms_deg,
        off_axis_p95_deg,
        centre,
        centre_rms_mm,
        centre_halves_mm,
        singular_values: fit.singular_values.map(|s| s / scale),
        kind,
        warnings,
        trace,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A joint about a fixed point `c_p` (parent) / `c_c` (child), rotating about `axis`
    /// by `angle(t)` and about `second` by `second_angle(t)`.
    fn joint(
        n: usize,
        axis: Vector3,
        second: Vector3,
        angle: impl Fn(f64) -> f64,
        second_angle: impl Fn(f64) -> f64,
    ) -> Vec<(f64, Pose, Pose)> {
        let c_p = Vector3::new(10.0, -5.0, 30.0);
        let c_c = Vector3::new(-3.0, 2.0, -25.0);
        (0..n)
            .map(|i| {
                let t = i as f64 / 100.0;
                let rp = Rotation3::new(Vector3::new(0.2 * t.sin(), 0.1, 0.3 * t));
                let tp = Vector3::new(200.0 + t, 10.0, -5.0);
                let rel = Rotation3::new(second.normalize() * second_angle(t))
                    * Rotation3::new(axis.normalize() * angle(t));
                let rc = rp * rel;
                let tc = tp + rp * c_p - rc * c_c;
                (t, Pose::new(rp, tp), Pose::new(rc, tc))
            })
            .collect()
    }

    #[test]
    fn a_ball_joint_gives_its_centre_as_a_point() {
        let frames = joint(
            1000,
            Vector3::y(),
            Vector3::z(),
            |t| 1.2 * (t * 2.0).sin().abs(),
            |t| 0.5 * (t * 1.3).sin(),
        );
        let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
        assert_eq!(j.kind, JointKind::Ball);
        let c = j.centre.unwrap();
        assert!((c.in_parent_mm.coords - Vector3::new(10.0, -5.0, 30.0)).norm() < 1e-6);
        assert!(j.centre_rms_mm < 1e-6);
    }

    #[test]
    fn a_hand_held_rotation_has_no_centre() {
        // The child turns about an axis whose position slides with the angle.
        let mut frames = joint(
            800,
            Vector3::y(),
            Vector3::z(),
            |t| 1.5 * (t * 1.5).sin().abs(),
            |_| 0.0,
        );
        let span = frames.len() as f64;
        for (i, (_, _, c)) in frames.iter_mut().enumerate() {
            c.translation += Vector3::new(40.0 * (i as f64 / span), 0.0, 0.0);
        }
        let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
        assert_eq!(j.kind, JointKind::Hinge);
        assert!(j.centre.is_none(), "{j:?}");
        assert!(j.warnings.iter().any(|w| w.contains("no centre")));
        assert!((j.angle_deg.range - 1.5f64.to_degrees()).abs() < 0.5);
    }

    #[test]
    fn a_rigid_pair_is_kind_none() {
        let frames = joint(200, Vector3::y(), Vector3::z(), |_| 0.3, |_| 0.0);
        let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
        assert_eq!(j.kind, JointKind::None);
        assert!(j.centre.is_none());
        assert!(!j.warnings.is_empty());
    }

    #[test]
    fn too_little_motion_is_kind_none() {
        let frames = joint(300, Vector3::y(), Vector3::z(), |t| 0.1 * t.sin(), |_| 0.0);
        let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
        assert_eq!(j.kind, JointKind::None);
        assert!(j.centre.is_none());
    }

    #[test]
    fn too_few_frames_is_an_error() {
        let frames = joint(5, Vector3::y(), Vector3::z(), |t| t, |_| 0.0);
        assert!(matches!(
            analyse(&frames, &FunctionalJointOptions::default()),
            Err(FunctionalJointError::TooFewFrames { .. })
        ));
    }
}
