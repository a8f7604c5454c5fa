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
//! motion is a compromise, and its uncertainty says so (METHODS §12): the centres of
//! the motion's two halves split by the angle about the axis (not by time), and a block
//! bootstrap of the fit. A pure hinge leaves the point along its axis free: it gets the
//! axis line, not a point. Only a system the motion cannot fix gets neither.

// `!(x >= limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::joint::{
    JointError, MIN_JOINT_FRAMES, flexion_sign, motion_in_parent, relative_rotation, sara_axis,
    score, twist_angle,
};
use crate::math::{Matrix3, Point3, Rotation3, Vector3};
use crate::pose::{Pose, rotation_angle};
use nalgebra::{Matrix6, SymmetricEigen, Unit, Vector6};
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
    /// Least rotation across the main axis, degrees RMS (`off_axis_rms_deg`), for the
    /// centre's place along the axis to be fixed, and so for a point: below it, what
    /// fixes that place would be the device's orientation noise, not motion (0.15° RMS
    /// per receiver, manual static accuracy, about 0.2° between two; 1° is five times
    /// that). A pure hinge gets the axis line.
    pub point_off_axis_deg: f64,
    /// Bootstrap replicates of the centre (METHODS §12): 200 put the RMS spread to
    /// within about 5 % (its relative standard error is `1/√(2·200)`).
    pub bootstrap_replicates: usize,
    /// Contiguous blocks of frames the bootstrap resamples: whole stretches of the
    /// recording, so that slow skin motion, correlated over many frames, is resampled
    /// with its correlation (a frame-by-frame bootstrap would count thousands of
    /// correlated frames as independent and claim a far smaller spread).
    pub bootstrap_blocks: usize,
}

impl Default for FunctionalJointOptions {
    fn default() -> Self {
        Self {
            min_range_deg: 15.0,
            ball_off_axis_deg: 15.0,
            point_off_axis_deg: 1.0,
            bootstrap_replicates: 200,
            bootstrap_blocks: 20,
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
    /// In the parent receiver's frame, mm.
    pub in_parent_mm: Point3,
    /// In the child receiver's frame, mm.
    pub in_child_mm: Point3,
}

/// The axis as a line fixed in both receivers, where the motion fixes its place: a
/// point on it (the one nearest both receivers' origins, the minimum-norm SCoRE
/// solution) and the direction, `axis_in_parent` / `axis_in_child`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FunctionalAxisLine {
    /// A point on the line in the parent receiver's frame, mm.
    pub point_in_parent_mm: Point3,
    /// The same point in the child receiver's frame, mm.
    pub point_in_child_mm: Point3,
    /// The line's uncertainty across its direction (RMS radius, parent frame), mm.
    pub uncertainty_mm: f64,
}

/// What the motion fixes of the centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CentreVerdict {
    /// A point, with its uncertainty.
    Point,
    /// Only the axis line (a hinge: the place along the axis is free).
    AxisLine,
    /// Nothing: too little motion, or a system the motion leaves ill-conditioned.
    None,
}

impl CentreVerdict {
    /// `point`, `axis_line` or `none`.
    pub fn name(self) -> &'static str {
        match self {
            CentreVerdict::Point => "point",
            CentreVerdict::AxisLine => "axis_line",
            CentreVerdict::None => "none",
        }
    }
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
    /// The centre as a point, `None` when the motion does not fix one (a hinge: see
    /// `axis_line`; otherwise `warnings` say why).
    pub centre: Option<FunctionalCentre>,
    /// The axis as a line, where the motion fixes its place.
    pub axis_line: Option<FunctionalAxisLine>,
    /// What the motion fixes: a point, the axis line, or nothing.
    pub centre_verdict: CentreVerdict,
    /// The verdict in one plain sentence.
    pub verdict: String,
    /// The uncertainty of `centre` (RMS radius), or of the axis line across the axis
    /// when there is no point, mm (METHODS §12): the bootstrap spread and half the
    /// halves' disagreement, added in quadrature.
    pub centre_uncertainty_mm: Option<f64>,
    /// The bootstrap's part of it (RMS radius of the replicates' centres), mm.
    pub centre_bootstrap_mm: Option<f64>,
    /// RMS of `|t_P + R_P c_P − t_C − R_C c_C|` of the SCoRE fit (given with or without
    /// a centre: it says how far the motion is from turning about a fixed point), mm;
    /// `None` when the receivers did not turn relative to each other (no fit to judge).
    pub centre_rms_mm: Option<f64>,
    /// How far apart the centres fitted to the two halves of the motion are, the halves
    /// split at the middle of the angle's range about the axis (by motion, not time),
    /// mm: of the point when there is one, else across the axis; `None` when a half
    /// cannot be fitted.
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
/// (off-axis motion), the kind from the two ranges, and the centre from SCoRE with its
/// uncertainty (METHODS §12): a point where the motion fixes one, else the axis line
/// (the minimum-norm point of the axis and its direction), else nothing.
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
/// // A pure hinge: the axis line through (0, 0, 30) mm, no point along it.
/// assert!(joint.centre.is_none());
/// let line = joint.axis_line.unwrap();
/// assert!((line.point_in_parent_mm - nalgebra::Point3::new(0.0, 0.0, 30.0)).norm() < 1e-6);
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
                axis_line: None,
                centre_verdict: CentreVerdict::None,
                verdict: "no centre: the receivers did not turn relative to each other".to_owned(),
                centre_uncertainty_mm: None,
                centre_bootstrap_mm: None,
                centre_rms_mm: None,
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

    let judged = judge_centre(
        &pairs,
        &angles,
        &axis_in_parent,
        kind,
        off_axis_rms_deg >= options.point_off_axis_deg,
        options,
    );
    warnings.extend(judged.warnings.iter().cloned());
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
        centre: judged.centre,
        axis_line: judged.axis_line,
        centre_verdict: judged.verdict_kind,
        verdict: judged.verdict,
        centre_uncertainty_mm: judged.uncertainty_mm,
        centre_bootstrap_mm: judged.bootstrap_mm,
        centre_rms_mm: judged.rms_mm,
        centre_halves_mm: judged.halves_mm,
        singular_values: fit.singular_values.map(|s| s / scale),
        kind,
        warnings,
        trace,
    })
}

/// The SCoRE normal equations summed over some frames: `Σ R_Pᵀ R_C`, `Aᵀ b` and the
/// count (the Gram matrix is `[[N I, −M], [−Mᵀ, N I]]`, `crate::joint::score`).
#[derive(Debug, Clone, Copy)]
struct Normal {
    n: f64,
    m: Matrix3,
    atb: Vector6<f64>,
}

impl Normal {
    fn zero() -> Self {
        Self {
            n: 0.0,
            m: Matrix3::zeros(),
            atb: Vector6::zeros(),
        }
    }

    fn of(p: &Pose, c: &Pose) -> Self {
        let (rp, rc) = (p.rotation.matrix(), c.rotation.matrix());
        let b = c.translation - p.translation;
        let bp = rp.tr_mul(&b);
        let bc = -rc.tr_mul(&b);
        Self {
            n: 1.0,
            m: rp.tr_mul(rc),
            atb: Vector6::new(bp.x, bp.y, bp.z, bc.x, bc.y, bc.z),
        }
    }

    fn add(&mut self, o: &Self) {
        self.n += o.n;
        self.m += o.m;
        self.atb += o.atb;
    }

    /// The centre (parent, child) in full (`line == false`), or the minimum-norm point
    /// with the weakest direction dropped (`line`); `None` where the receivers did not
    /// turn relative to each other (three directions null, as `score` decides).
    fn solve(&self, line: bool) -> Option<(Vector3, Vector3)> {
        let mut ata = Matrix6::<f64>::identity() * self.n;
        ata.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-self.m));
        ata.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-self.m.transpose()));
        let eig = SymmetricEigen::new(ata);
        let mut order: Vec<usize> = (0..6).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let largest = eig.eigenvalues[order[0]];
        let ratio = |rank: usize| (eig.eigenvalues[order[rank]].max(0.0) / largest).sqrt();
        // The same null test as `score`: σ₄ / σ₁ above 1e-6; a point needs σ₆ too.
        if !(largest > 0.0) || !(ratio(3) > 1e-6) || !line && !(ratio(5) > 1e-6) {
            return None;
        }
        let mut x = Vector6::zeros();
        for (rank, &k) in order.iter().enumerate() {
            if ratio(rank) <= 1e-6 || (line && rank == 5) {
                continue;
            }
            let v = eig.eigenvectors.column(k);
            x += v * (v.dot(&self.atb) / eig.eigenvalues[k]);
        }
        Some((
            Vector3::new(x[0], x[1], x[2]),
            Vector3::new(x[3], x[4], x[5]),
        ))
    }
}

/// A reproducible stream of indices (SplitMix64, Steele et al. 2014): the bootstrap's
/// draws, the same on every run.
struct Draws(u64);

impl Draws {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // `n` is a block count: the remainder fits.
        #[allow(clippy::cast_possible_truncation)]
        let k = (z % n as u64) as usize;
        k
    }
}

/// What [`judge_centre`] found.
struct Judged {
    centre: Option<FunctionalCentre>,
    axis_line: Option<FunctionalAxisLine>,
    verdict_kind: CentreVerdict,
    verdict: String,
    uncertainty_mm: Option<f64>,
    bootstrap_mm: Option<f64>,
    rms_mm: Option<f64>,
    halves_mm: Option<f64>,
    warnings: Vec<String>,
}

/// One candidate (the point, or the axis line) with its uncertainty.
struct Candidate {
    cp: Vector3,
    cc: Vector3,
    /// RMS radius of the bootstrap replicates (across the axis for the line), mm.
    boot: f64,
    /// The halves' disagreement across the axis and the RMS of it their own bootstraps
    /// explain, mm.
    halves: Option<(f64, f64)>,
    /// `√(boot² + (excess/2)²)`, `excess² = d² − noise²` (not below 0), mm.
    uncertainty: f64,
    /// Distance from the centre to the nearer receiver's origin, mm.
    lever: f64,
}

impl Candidate {
    /// A centre less certain than its distance to the nearer receiver locates nothing
    /// between them: the motion does not fix it (METHODS §12).
    fn fixed(&self) -> bool {
        self.uncertainty <= self.lever
    }

    fn describe(&self, what: &str) -> String {
        let halves = self.halves.map_or_else(
            || "; the halves of the arc could not be fitted apart".to_owned(),
            |(d, noise)| {
                if d > 2.0 * noise {
                    format!(
                        "; the two halves of the arc put it {d:.1} mm apart, more than the noise explains: the centre moves with the angle (a joint that rolls or slides, skin motion, or a receiver turned by hand), and the one given is the motion's average"
                    )
                } else {
                    format!("; the two halves of the arc agree within {d:.1} mm")
                }
            },
        );
        format!(
            "{what} ±{:.1} mm (RMS radius; bootstrap ±{:.1} mm){halves}",
            self.uncertainty, self.boot
        )
    }
}

/// The centre, its uncertainty and the verdict (METHODS §12).
#[allow(clippy::too_many_lines)]
fn judge_centre(
    pairs: &[(Pose, Pose)],
    angles_deg: &[f64],
    axis: &Vector3,
    kind: JointKind,
    turns_across: bool,
    options: &FunctionalJointOptions,
) -> Judged {
    let n = pairs.len();
    let normals: Vec<Normal> = pairs.iter().map(|(p, c)| Normal::of(p, c)).collect();
    let sum = |range: &mut dyn Iterator<Item = usize>| {
        let mut acc = Normal::zero();
        for i in range {
            acc.add(&normals[i]);
        }
        acc
    };
    let all = sum(&mut (0..n));
    let rms = |(cp, cc): (Vector3, Vector3)| {
        let ss: f64 = pairs
            .iter()
            .map(|(p, c)| {
                (p.translation + p.rotation * cp - c.translation - c.rotation * cc).norm_squared()
            })
            .sum();
        (ss / n as f64).sqrt()
    };
    let across = |v: Vector3, line: bool| {
        if line { v - axis * axis.dot(&v) } else { v }
    };
    // Halves by motion: the frames below and above the middle of the angle's range.
    let lo = angles_deg.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = angles_deg.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mid = 0.5 * (lo + hi);
    let lower: Vec<usize> = (0..n).filter(|&i| angles_deg[i] <= mid).collect();
    let upper: Vec<usize> = (0..n).filter(|&i| angles_deg[i] > mid).collect();
    let halves_ok = lower.len() >= MIN_JOINT_FRAMES && upper.len() >= MIN_JOINT_FRAMES;
    let (half_a, half_b) = (
        sum(&mut lower.iter().copied()),
        sum(&mut upper.iter().copied()),
    );
    // Blocks of contiguous frames for the bootstrap.
    let blocks_n = options.bootstrap_blocks.clamp(2, n.max(2));
    let blocks: Vec<Normal> = (0..blocks_n)
        .map(|b| sum(&mut (b * n / blocks_n..(b + 1) * n / blocks_n)))
        .collect();
    // The RMS radius (across the axis for the line) of the centres solved on
    // resamples of `blocks`; `None` where a tenth of the resamples cannot be solved: a
    // system the motion does not fix.
    let bootstrap = |blocks: &[Normal], line: bool| -> Option<f64> {
        let k = blocks.len();
        let mut draws = Draws(0x05EE_D0FC_E27E);
        let mut replicates: Vec<Vector3> = Vec::with_capacity(options.bootstrap_replicates);
        let mut failed = 0usize;
        for _ in 0..options.bootstrap_replicates {
            let mut acc = Normal::zero();
            for _ in 0..k {
                acc.add(&blocks[draws.below(k)]);
            }
            match acc.solve(line) {
                Some((rp, _)) => replicates.push(rp),
                None => failed += 1,
            }
        }
        if replicates.len() < 2 || failed * 10 > options.bootstrap_replicates {
            return None;
        }
        let mean = replicates.iter().sum::<Vector3>() / replicates.len() as f64;
        Some(
            (replicates
                .iter()
                .map(|r| across(r - mean, line).norm_squared())
                .sum::<f64>()
                / (replicates.len() - 1) as f64)
                .sqrt(),
        )
    };
    // The same blocks restricted to each half.
    let half_blocks = |members: &[usize]| -> Vec<Normal> {
        let mut inside = vec![false; n];
        for &i in members {
            inside[i] = true;
        }
        (0..blocks_n)
            .map(|b| sum(&mut (b * n / blocks_n..(b + 1) * n / blocks_n).filter(|&i| inside[i])))
            .collect()
    };
    let (blocks_a, blocks_b) = (half_blocks(&lower), half_blocks(&upper));
    // The halves' disagreement across the axis (the axis line of each half: a half
    // arc seldom fixes the place along the axis on its own, and a centre that moves
    // with the angle, as a rolling joint's does, moves across it), and how much of it
    // their own noise explains; `None` where a half cannot be solved on its own.
    let halves = if halves_ok {
        match (
            half_a.solve(true),
            half_b.solve(true),
            bootstrap(&blocks_a, true),
            bootstrap(&blocks_b, true),
        ) {
            (Some((a, _)), Some((b, _)), Some(ba), Some(bb)) => {
                Some((across(a - b, true).norm(), ba.hypot(bb)))
            }
            _ => None,
        }
    } else {
        None
    };
    // Only the disagreement beyond the halves' noise is the centre moving with the
    // angle; half of it is the full fit's distance from either end.
    let excess = halves.map_or(0.0, |(d, noise): (f64, f64)| {
        (d * d - noise * noise).max(0.0).sqrt()
    });
    let candidate = |line: bool, lever: Option<f64>| -> Option<Candidate> {
        let (cp, cc) = all.solve(line)?;
        let boot = bootstrap(&blocks, line)?;
        Some(Candidate {
            cp,
            cc,
            boot,
            halves,
            uncertainty: boot.hypot(0.5 * excess),
            lever: lever.unwrap_or_else(|| cp.norm().min(cc.norm())),
        })
    };
    let none = |verdict: String, rms_mm: Option<f64>| Judged {
        centre: None,
        axis_line: None,
        verdict_kind: CentreVerdict::None,
        warnings: vec![verdict.clone()],
        verdict,
        uncertainty_mm: None,
        bootstrap_mm: None,
        rms_mm,
        halves_mm: None,
    };
    let line_rms = all.solve(true).map(rms);
    if kind == JointKind::None {
        return none(
            format!(
                "no centre: the joint turned through too little (need {:.0}° about some axis) for an axis or a centre to be trusted",
                options.min_range_deg
            ),
            line_rms,
        );
    }
    // The lever is the distance from the receivers to the axis line's point nearest
    // them: a point solved along a free axis may lie anywhere, its own distance says
    // nothing.
    let line_candidate = candidate(true, None);
    let lever = line_candidate.as_ref().map(|l| l.lever);
    let line = line_candidate.filter(Candidate::fixed);
    let axis_line = line.as_ref().map(|l| FunctionalAxisLine {
        point_in_parent_mm: Point3::from(l.cp),
        point_in_child_mm: Point3::from(l.cc),
        uncertainty_mm: l.uncertainty,
    });
    if let Some(p) =
        candidate(false, lever).filter(|p| (turns_across || kind == JointKind::Ball) && p.fixed())
    {
        return Judged {
            centre: Some(FunctionalCentre {
                in_parent_mm: Point3::from(p.cp),
                in_child_mm: Point3::from(p.cc),
            }),
            axis_line,
            verdict_kind: CentreVerdict::Point,
            verdict: p.describe("centre (a point) known to"),
            uncertainty_mm: Some(p.uncertainty),
            bootstrap_mm: Some(p.boot),
            rms_mm: Some(rms((p.cp, p.cc))),
            halves_mm: p.halves.map(|h| h.0),
            warnings: Vec::new(),
        };
    }
    if let Some(l) = line {
        return Judged {
            centre: None,
            axis_line,
            verdict_kind: CentreVerdict::AxisLine,
            verdict: l.describe(
                "the motion turns about one axis, so the centre's place along it is free: the axis line (a point on it nearest both receivers' origins, and its direction) is known across the axis to",
            ),
            uncertainty_mm: Some(l.uncertainty),
            bootstrap_mm: Some(l.boot),
            rms_mm: line_rms,
            halves_mm: l.halves.map(|h| h.0),
            warnings: vec![
                "hinge: the centre slides freely along the axis; the axis line is given, not a point"
                    .to_owned(),
            ],
        };
    }
    let unexplained = line_rms.map_or_else(String::new, |r| {
        format!(", and leaves {r:.1} mm RMS unexplained")
    });
    none(
        format!(
            "no centre: the motion does not fix one (the least-squares point is less certain than its distance to the receivers{unexplained})"
        ),
        line_rms,
    )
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
        assert!(
            j.centre_rms_mm.is_some_and(|r| r < 1e-6),
            "{:?}",
            j.centre_rms_mm
        );
    }

    #[test]
    fn a_centre_that_moves_with_the_angle_says_so_in_its_uncertainty() {
        // The child turns about y through a centre that slides 20 mm along x (parent
        // frame) as the angle goes from 0 to 1.5 rad: a joint that rolls.
        let mut frames = joint(
            800,
            Vector3::y(),
            Vector3::z(),
            |t| 1.5 * (t * 1.5).sin().abs(),
            |_| 0.0,
        );
        for (t, p, c) in &mut frames {
            let angle = 1.5 * (*t * 1.5).sin().abs();
            c.translation += p.rotation * Vector3::new(20.0 * angle / 1.5, 0.0, 0.0);
        }
        let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
        assert_eq!(j.kind, JointKind::Hinge);
        assert_eq!(j.centre_verdict, CentreVerdict::AxisLine, "{}", j.verdict);
        // The halves by angle hold the centre's two ends of travel: about 10 mm apart
        // (the means of 0-10 and 10-20 mm), and the uncertainty holds half of it.
        let d = j.centre_halves_mm.unwrap();
        assert!((5.0..15.0).contains(&d), "{d}");
        assert!(j.centre_uncertainty_mm.unwrap() >= 0.5 * d);
        assert!(j.verdict.contains("moves with the angle"), "{}", j.verdict);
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

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal as Gauss};

    /// A slow 3-D wobble, `rms_mm` RMS: five sinusoids per axis between 0.3 and 2 Hz
    /// with random phases, the shape of skin sliding over a bone as the leg swings.
    fn wobble(rng: &mut ChaCha8Rng, rms_mm: f64) -> impl Fn(f64) -> Vector3 + use<> {
        let waves: Vec<[(f64, f64); 3]> = (0..5)
            .map(|_| {
                std::array::from_fn(|_| {
                    (
                        rng.random_range(0.3..2.0) * std::f64::consts::TAU,
                        rng.random_range(0.0..std::f64::consts::TAU),
                    )
                })
            })
            .collect();
        // Each sinusoid has mean square 1/2; 5 per axis, 3 axes: scale to rms_mm.
        let scale = rms_mm / (0.5f64 * 5.0 * 3.0).sqrt();
        move |t| {
            let mut w = Vector3::zeros();
            for wave in &waves {
                for (k, (f, ph)) in wave.iter().enumerate() {
                    w[k] += scale * (f * t + ph).sin();
                }
            }
            w
        }
    }

    /// A knee flexed in open chain (the shank swung by the thigh muscles, the thigh
    /// nearly still), 120 Hz: flexion 0-90° about the thigh receiver's y axis, with the
    /// tibia's coupled internal rotation (the screw-home: 10° about the shank's long
    /// axis over the first 22° of flexion) and up to 3° of ab/adduction, about a centre
    /// fixed in both bones (the truth:
    /// `KNEE_IN_THIGH`). The shank receiver slides on the skin by `wobble_mm` RMS, and
    /// both carry the Liberty's static noise (manual: 0.8 mm RMS position, 0.15° RMS
    /// orientation). `flexion(t)` is in 0..=1.
    const KNEE_IN_THIGH: Vector3 = Vector3::new(15.0, -10.0, -180.0);
    const KNEE_IN_SHANK: Vector3 = Vector3::new(-10.0, 25.0, 140.0);

    // `seconds * 120` is a small positive frame count.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    fn knee(
        seed: u64,
        seconds: f64,
        wobble_mm: f64,
        coupled: bool,
        flexion: impl Fn(f64) -> f64,
    ) -> Vec<(f64, Pose, Pose)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let skin = wobble(&mut rng, wobble_mm);
        let pos = Gauss::new(0.0, 0.8 / 3f64.sqrt()).unwrap();
        let ang = Gauss::new(0.0, 0.15f64.to_radians() / 3f64.sqrt()).unwrap();
        let n = (seconds * 120.0) as usize;
        (0..n)
            .map(|i| {
                let t = i as f64 / 120.0;
                let f = flexion(t);
                let rp = Rotation3::new(Vector3::new(0.03 * (0.4 * t).sin(), 0.02, 1.2));
                let tp = Vector3::new(450.0, 120.0 + 3.0 * (0.3 * t).sin(), -60.0);
                // The screw-home: the tibia's rotation runs over the first 22° of
                // flexion only, and the ab/adduction peaks mid-range.
                let (rot, abd) = if coupled {
                    (
                        10f64.to_radians() * (f / 0.25).min(1.0),
                        3f64.to_radians() * (f * std::f64::consts::PI).sin(),
                    )
                } else {
                    (0.0, 0.0)
                };
                let rel = Rotation3::new(Vector3::y() * (90f64.to_radians() * f))
                    * Rotation3::new(Vector3::x() * abd)
                    * Rotation3::new(Vector3::z() * rot);
                let rc = rp * rel;
                let tc = tp + rp * KNEE_IN_THIGH - rc * KNEE_IN_SHANK;
                let mut noisy = |r: Rotation3, t: Vector3, extra: Vector3| {
                    let dr = Rotation3::new(Vector3::from_fn(|_, _| ang.sample(&mut rng)));
                    let dt = Vector3::from_fn(|_, _| pos.sample(&mut rng));
                    Pose::new(dr * r, t + r * extra + dt)
                };
                let parent = noisy(rp, tp, Vector3::zeros());
                let child = noisy(rc, tc, skin(t));
                (t, parent, child)
            })
            .collect()
    }

    fn flex_cycles(t: f64) -> f64 {
        // Three flexion-extension cycles in 12 s, 0 to 90° and back.
        0.5 * (1.0 - (t * std::f64::consts::TAU / 4.0).cos())
    }

    /// The knee with 4 mm RMS skin wobble: the centre is a point (the screw-home
    /// rotation fixes its place along the flexion axis, loosely: 10° of it) whose
    /// uncertainty, an RMS radius, covers the truth with a coverage factor of 2 (for a
    /// 3-D normal error, |e| ≤ 2 × its RMS radius holds 99 % of the time), on every one
    /// of five seeds; the axis line, which the whole 90° arc fixes, covers it across the
    /// axis (2-D: 98 %) to less than the wobble itself (the motion averages the skin's
    /// sliding).
    #[test]
    fn a_knee_with_skin_wobble_gets_a_centre_whose_uncertainty_covers_the_truth() {
        for seed in 1..=5 {
            let frames = knee(seed, 12.0, 4.0, true, flex_cycles);
            let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
            let u = j.centre_uncertainty_mm.unwrap();
            let c = j
                .centre
                .unwrap_or_else(|| panic!("seed {seed}: {}", j.verdict));
            let err = (c.in_parent_mm.coords - KNEE_IN_THIGH).norm();
            eprintln!(
                "seed {seed}: {} ; error {err:.2} mm, u {u:.2} mm, rms {:?} mm, halves {:?}",
                j.verdict, j.centre_rms_mm, j.centre_halves_mm
            );
            assert_eq!(j.centre_verdict, CentreVerdict::Point);
            assert!(
                err <= 2.0 * u,
                "seed {seed}: error {err} mm, uncertainty {u} mm"
            );
            let line = j.axis_line.unwrap();
            let off = KNEE_IN_THIGH - line.point_in_parent_mm.coords;
            let across = (off - j.axis_in_parent * j.axis_in_parent.dot(&off)).norm();
            eprintln!(
                "seed {seed}: line {across:.2} mm off the truth, u {:.2} mm",
                line.uncertainty_mm
            );
            assert!(
                across <= 2.0 * line.uncertainty_mm,
                "seed {seed}: {across} mm"
            );
            assert!(
                line.uncertainty_mm < 4.0,
                "seed {seed}: {}",
                line.uncertainty_mm
            );
        }
    }

    /// The same knee flexed during the first 6 s only, then held still for 6 s: halves
    /// by time would compare a motion with none; halves by angle both hold motion, and
    /// the centre is still found within its uncertainty.
    #[test]
    fn a_motion_whose_second_half_is_still_is_split_by_angle() {
        for seed in 1..=3 {
            let frames = knee(seed, 12.0, 4.0, true, |t| flex_cycles(t.min(6.0)));
            let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
            let d = j
                .centre_halves_mm
                .unwrap_or_else(|| panic!("{}", j.verdict));
            let u = j.centre_uncertainty_mm.unwrap();
            let c = j
                .centre
                .unwrap_or_else(|| panic!("seed {seed}: {}", j.verdict));
            let err = (c.in_parent_mm.coords - KNEE_IN_THIGH).norm();
            eprintln!(
                "seed {seed}: {} ; error {err:.2} mm, halves {d:.2} mm",
                j.verdict
            );
            assert!(
                err <= 2.0 * u,
                "seed {seed}: error {err} mm, uncertainty {u} mm"
            );
        }
    }

    /// A pure hinge (no coupled rotation) with the Liberty's noise and no skin motion:
    /// the place along the axis is free, so the axis line is given, not a point; the
    /// true centre lies on it within twice its uncertainty (2-D across the axis: 98 %
    /// coverage for a normal error), its direction is the truth's.
    #[test]
    fn a_pure_hinge_gives_the_axis_line() {
        for seed in 1..=3 {
            let frames = knee(seed, 12.0, 0.0, false, flex_cycles);
            let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
            assert_eq!(j.kind, JointKind::Hinge);
            assert_eq!(j.centre_verdict, CentreVerdict::AxisLine, "{}", j.verdict);
            assert!(j.centre.is_none());
            let line = j.axis_line.unwrap();
            let u = j.centre_uncertainty_mm.unwrap();
            let off = KNEE_IN_THIGH - line.point_in_parent_mm.coords;
            let across = (off - j.axis_in_parent * j.axis_in_parent.dot(&off)).norm();
            let tilt = j
                .axis_in_parent
                .cross(&Vector3::y())
                .norm()
                .asin()
                .to_degrees();
            eprintln!(
                "seed {seed}: {} ; {across:.2} mm off the line, tilt {tilt:.3}°",
                j.verdict
            );
            assert!(across <= 2.0 * u, "{across} mm, uncertainty {u} mm");
            // 0.15° of orientation noise over 1440 frames tilts the axis by far less
            // than a degree.
            assert!(tilt < 0.5, "{tilt}°");
        }
    }
}
