//! Joint centre and axis from two receivers (thesis 2-2-3 "modified AJPE",
//! 4-1-2; METHODS §4-5).
//!
//! The centre is a point fixed in both adjacent receivers:
//! `t_P + R_P c_P = t_C + R_C c_C`, stacked over frames as
//! `[R_P  −R_C] [c_P; c_C] = t_C − t_P` (SCoRE, Ehrig et al. 2006). For a hinge the
//! system has a one-dimensional near-null space: its right singular vector is the
//! axis in both frames (SARA, Ehrig et al. 2007). The thesis instead fits a line
//! through per-cycle centres (eq. 4.1, Shakarji's NIST line fit).

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::math::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use crate::pose::Pose;
use nalgebra::{Matrix6, SymmetricEigen, Vector6};
use serde::{Deserialize, Serialize};

type M12 = nalgebra::SMatrix<f64, 12, 12>;
type V12 = nalgebra::SVector<f64, 12>;

/// Below this ratio of the smallest to the largest singular value a direction is
/// numerically null (exact, noise-free data): the minimum-norm solution drops it.
/// The normal equations put rounding at about √ε ≈ 1.5e-8 of the largest; a
/// Liberty's 0.05° orientation noise puts a hinge's weakest value near 1e-3.
const NULL_RATIO: f64 = 1e-6;

/// Fewest frame pairs a joint solve accepts.
pub(crate) const MIN_JOINT_FRAMES: usize = 10;

/// The (parent, child) receiver poses of the frames a joint solve takes, by position:
/// a slice of pairs, or frames picked out of a series by index without copying them (a
/// model build solves each joint over its whole grasp, over each cycle, over halves of
/// it: copies of 192-byte pairs cost it more than the sums).
pub(crate) trait PosePairs {
    /// How many pairs.
    fn count(&self) -> usize;
    /// Pair `i < count()`.
    fn pair(&self, i: usize) -> (&Pose, &Pose);
}

impl PosePairs for [(Pose, Pose)] {
    fn count(&self) -> usize {
        self.len()
    }
    fn pair(&self, i: usize) -> (&Pose, &Pose) {
        let (p, c) = &self[i];
        (p, c)
    }
}

/// Pairs `series[index[i]]`.
pub(crate) struct Picked<'a> {
    /// Every frame's pair.
    pub series: &'a [(&'a Pose, &'a Pose)],
    /// The frames taken, by position in `series`.
    pub index: &'a [usize],
}

impl PosePairs for Picked<'_> {
    fn count(&self) -> usize {
        self.index.len()
    }
    fn pair(&self, i: usize) -> (&Pose, &Pose) {
        self.series[self.index[i]]
    }
}

/// Why a joint solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum JointError {
    /// Too few frames with both receivers.
    #[error("{joint}: only {frames} frames hold both adjacent receivers (need {needed})")]
    TooFewFrames {
        /// The joint.
        joint: String,
        /// Frames found.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The two receivers did not move relative to each other.
    #[error(
        "{joint}: the adjacent receivers did not rotate relative to each other (singular values {singular_values:?}); record grasp.csv again with full flexion and extension"
    )]
    NoRelativeMotion {
        /// The joint.
        joint: String,
        /// The system's singular values, largest first.
        singular_values: [f64; 6],
    },
    /// The thesis's line fit is undefined: the per-cycle centres coincide (noise-free
    /// data) or too few cycles.
    #[error(
        "{joint}: the line fit through {cycles} per-cycle centres is undefined (their spread along the best line is {spread_mm:.2e} mm, across it {across_mm:.2e} mm)"
    )]
    LineFitUndefined {
        /// The joint.
        joint: String,
        /// Cycles given.
        cycles: usize,
        /// RMS spread along the principal direction, mm.
        spread_mm: f64,
        /// RMS spread across it, mm.
        across_mm: f64,
    },
}

/// A SCoRE solve: the centre in both receivers' frames and the system's conditioning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoreFit {
    /// The (minimum-norm along the axis, for a hinge) centre in the parent frame, mm.
    pub centre_in_parent: Point3,
    /// The same in the child frame, mm.
    pub centre_in_child: Point3,
    /// RMS of `|t_P + R_P c_P − t_C − R_C c_C|`, mm.
    pub residual_rms_mm: f64,
    /// Singular values of the stacked system, largest first.
    pub singular_values: [f64; 6],
    /// The right singular vector of the smallest singular value: `[a_P; a_C]`.
    pub null_vector: [f64; 6],
    /// Frames used.
    pub frames: usize,
}

/// The joint centre from two receivers over a set of frames (thesis 2-2-3, METHODS §4).
///
/// `drop_weakest` solves with the weakest direction removed (the minimum-norm
/// point of the best hinge line); otherwise it is removed only when numerically
/// null, so noise decides the slide along the axis, as in the thesis's per-cycle solve.
///
/// ```
/// use phalanx_core::joint::{distance_to_line, sara_axis, score};
/// use phalanx_core::math::{Point3, Rotation3, Vector3};
/// use phalanx_core::pose::Pose;
/// // A hinge: the child turns by up to 80° about `axis` through `c` (the same point in
/// // both receivers' frames here) while the parent moves about the room.
/// let c = Vector3::new(10.0, -5.0, 20.0);
/// let axis = Vector3::new(0.1, 1.0, 0.2).normalize();
/// let pairs: Vec<(Pose, Pose)> = (0..300)
///     .map(|i| {
///         let t = f64::from(i) / 300.0;
///         let parent = Pose::new(
///             Rotation3::new(Vector3::new(0.3 * t, -0.2 * t, 0.5 * t)),
///             Vector3::new(100.0 * t, 5.0, -30.0 * t),
///         );
///         let flex = Rotation3::new(axis * 1.4 * (6.0 * t).sin().abs());
///         (parent, parent * Pose::new(flex, c - flex * c))
///     })
///     .collect();
/// let fit = score("pip", &pairs, true)?;
/// // Exact data: the centre lies on the hinge's axis, the residual vanishes...
/// assert!(distance_to_line(&fit.centre_in_parent, &Point3::from(c), &axis) < 1e-6);
/// assert!(fit.residual_rms_mm < 1e-6);
/// // ...and SARA's axis is the hinge's (up to its sign).
/// let line = sara_axis(&fit);
/// assert!(line.dir_in_parent.cross(&axis).norm() < 1e-6);
/// # Ok::<(), phalanx_core::joint::JointError>(())
/// ```
pub fn score(
    joint: &str,
    pairs: &[(Pose, Pose)],
    drop_weakest: bool,
) -> Result<ScoreFit, JointError> {
    score_pairs(joint, pairs, drop_weakest)
}

/// [`score`] over any [`PosePairs`].
pub(crate) fn score_pairs<P: PosePairs + ?Sized>(
    joint: &str,
    pairs: &P,
    drop_weakest: bool,
) -> Result<ScoreFit, JointError> {
    let n = pairs.count();
    if n < MIN_JOINT_FRAMES {
        return Err(JointError::TooFewFrames {
            joint: joint.to_owned(),
            frames: n,
            needed: MIN_JOINT_FRAMES,
        });
    }
    let pairs = (0..n).map(|i| pairs.pair(i));
    // Rows `[R_P  −R_C] x = t_C − t_P`: the Gram matrix is `[[N I, −M], [−Mᵀ, N I]]` with
    // `M = Σ R_Pᵀ R_C` (rotations are orthonormal), so only `M` and `Aᵀ b` are summed.
    let mut m = Matrix3::zeros();
    let (mut bp, mut bc) = (Vector3::zeros(), Vector3::zeros());
    for (p, c) in pairs.clone() {
        let (rp, rc) = (p.rotation.matrix(), c.rotation.matrix());
        let b = c.translation - p.translation;
        m += rp.tr_mul(rc);
        bp += rp.tr_mul(&b);
        bc -= rc.tr_mul(&b);
    }
    let n_f = n as f64;
    let mut ata = Matrix6::<f64>::identity() * n_f;
    ata.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-m));
    ata.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-m.transpose()));
    let mut atb = Vector6::<f64>::zeros();
    atb.fixed_rows_mut::<3>(0).copy_from(&bp);
    atb.fixed_rows_mut::<3>(3).copy_from(&bc);
    let eig = SymmetricEigen::new(ata);
    let mut order: Vec<usize> = (0..6).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let singular_values: [f64; 6] =
        std::array::from_fn(|k| eig.eigenvalues[order[k]].max(0.0).sqrt());
    let largest = singular_values[0];
    // Rotations give a unit-norm 3×6 block per frame: σ₁ is about √(2N) whatever the
    // motion. Relative rotation shows only in σ₂…σ₆; a rigid pair leaves three of them null.
    if !(singular_values[3] > largest * 1e-6) {
        return Err(JointError::NoRelativeMotion {
            joint: joint.to_owned(),
            singular_values,
        });
    }
    let mut x = Vector6::zeros();
    for (rank, &k) in order.iter().enumerate() {
        let sigma = singular_values[rank];
        let null = sigma <= largest * NULL_RATIO;
        if null || (drop_weakest && rank == 5) {
            continue;
        }
        let v = eig.eigenvectors.column(k);
        x += v * (v.dot(&atb) / eig.eigenvalues[k]);
    }
    let weakest = eig.eigenvectors.column(order[5]);
    let null_vector: [f64; 6] = std::array::from_fn(|k| weakest[k]);
    let cp = Vector3::new(x[0], x[1], x[2]);
    let cc = Vector3::new(x[3], x[4], x[5]);
    let sum_sq: f64 = pairs
        .map(|(p, c)| {
            (p.translation + p.rotation * cp - c.translation - c.rotation * cc).norm_squared()
        })
        .sum();
    Ok(ScoreFit {
        centre_in_parent: Point3::from(cp),
        centre_in_child: Point3::from(cc),
        residual_rms_mm: (sum_sq / n as f64).sqrt(),
        singular_values,
        null_vector,
        frames: n,
    })
}

/// A SCoRE solve whose centre may drift in each receiver's frame linearly with the
/// joint angle: the first-order soft-tissue-artefact model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriftFit {
    /// The centre in the parent frame at angle 0 (the reference posture), mm.
    pub centre_in_parent: Point3,
    /// The same in the child frame, mm.
    pub centre_in_child: Point3,
    /// How far the centre moves in the parent frame per radian of flexion, mm/rad.
    pub drift_in_parent: Vector3,
    /// The same in the child frame, mm/rad.
    pub drift_in_child: Vector3,
    /// The direction in the parent frame along which `centre_in_parent` is undetermined
    /// (the hinge axis as the system sees it): the centre belongs anywhere on the line
    /// through `centre_in_parent` along it, unit.
    pub undetermined_in_parent: Vector3,
    /// RMS of the residual with the drift, mm.
    pub residual_rms_mm: f64,
    /// Frames used.
    pub frames: usize,
}

/// The joint centre at the reference posture when the receivers slide on the skin
/// (soft-tissue artefact, STA): SCoRE with each receiver's centre offset drifting
/// linearly with the joint angle, `c(θ) = c₀ + θ d`, solved for `c₀` (the offset at the
/// reference posture, where the landmarks and the truth are taken) and `d`.
///
/// Why this is a method and not a fit to one simulator: the STA of skin markers and
/// sensors is, to first order, a function of the adjacent joint angles (Cappello et al.
/// 2005, "double calibration", IEEE TBME 52(6); Dumas et al. 2014, J Biomech 47:476;
/// Bonci et al. 2014, J Biomech 47:2354, who drive the STA by the proximal and distal
/// joint kinematics); in the grasp the finger's joints flex together, so the joint's own
/// angle carries it. A rigid hinge is the special case `d = 0`, so exact data stay exact.
/// `drifting` says which receivers (parent, child) have their drift solved; the others
/// keep a fixed offset plus what `known` gives per frame (`(parent, child)` offsets,
/// mm, e.g. a drift measured by the neighbouring joint; empty for none). The drift is identifiable because a point fixed in one bone traces a circle
/// in the other receiver's frame while `c₀ + θd` is a straight line: over the grasp's
/// 60-90° the two part at second order in the angle. With both sides drifting, a shift
/// of `c₀` balanced by opposite drifts shows only at third order, so a receiver known
/// to be rigid should be held so. The components of `c₀` and `d` along the hinge axis
/// are undetermined (the weakest direction per drifting pair of the 12-column system,
/// dropped for the minimum-norm solution): the model fixes the centre along the axis by
/// the sagittal plane (METHODS §7). Thesis 2-2-3 (the centre from two receivers), extended.
pub fn score_with_drift(
    joint: &str,
    pairs: &[(Pose, Pose)],
    angles: &[f64],
    drifting: (bool, bool),
    known: &[(Vector3, Vector3)],
) -> Result<DriftFit, JointError> {
    score_with_drift_pairs(joint, pairs, angles, drifting, known)
}

/// [`score_with_drift`] over any [`PosePairs`].
pub(crate) fn score_with_drift_pairs<P: PosePairs + ?Sized>(
    joint: &str,
    pairs: &P,
    angles: &[f64],
    drifting: (bool, bool),
    known: &[(Vector3, Vector3)],
) -> Result<DriftFit, JointError> {
    let n = pairs.count().min(angles.len());
    let zero = (Vector3::zeros(), Vector3::zeros());
    let known_at = |i: usize| known.get(i).copied().unwrap_or(zero);
    if n < MIN_JOINT_FRAMES {
        return Err(JointError::TooFewFrames {
            joint: joint.to_owned(),
            frames: n,
            needed: MIN_JOINT_FRAMES,
        });
    }
    // Rows `[R_P  uR_P  −R_C  −uR_C] x = t_C − t_P` with `u = θ − θ̄`: centring the
    // angle decorrelates the offset and drift columns (the offset at the reference is
    // `c₀ = c̄ − θ̄ d` afterwards). The Gram blocks reduce to `I`, `uI`, `u²I` and
    // `M = R_Pᵀ R_C`, so accumulate those 3×3 sums only.
    let frames = || (0..n).map(|i| pairs.pair(i)).zip(angles);
    let n_f = n as f64;
    let mean_angle = frames().map(|(_, &th)| th).sum::<f64>() / n_f;
    let pinned = |k: usize| (3..6).contains(&k) && !drifting.0 || k >= 9 && !drifting.1;
    // `Aᵀ r` for the residuals `r = b − A x`; at `x = 0` it is `Aᵀ b`.
    let gradient = |x: &V12| {
        let mut g = V12::zeros();
        let part = |k: usize| Vector3::new(x[k], x[k + 1], x[k + 2]);
        let (cp, dp, cc, dc) = (part(0), part(3), part(6), part(9));
        for (i, ((p, c), &th)) in frames().enumerate() {
            let u = th - mean_angle;
            let (kp, kc) = known_at(i);
            let r = c.translation + c.rotation * (cc + dc * u + kc)
                - p.translation
                - p.rotation * (cp + dp * u + kp);
            let rp = p.rotation.inverse() * r;
            let rc = -(c.rotation.inverse() * r);
            for k in 0..3 {
                g[k] += rp[k];
                g[k + 3] += rp[k] * u;
                g[k + 6] += rc[k];
                g[k + 9] += rc[k] * u;
            }
        }
        for k in 0..12 {
            if pinned(k) {
                g[k] = 0.0;
            }
        }
        g
    };
    let (mut s1, mut s2) = (0.0, 0.0);
    let (mut m0, mut m1, mut m2) = (Matrix3::zeros(), Matrix3::zeros(), Matrix3::zeros());
    for ((p, c), &th) in frames() {
        let u = th - mean_angle;
        let m = p.rotation.matrix().transpose() * c.rotation.matrix();
        s1 += u;
        s2 += u * u;
        m0 += m;
        m1 += m * u;
        m2 += m * (u * u);
    }
    let id = Matrix3::identity();
    let mut ata = M12::zeros();
    let blocks: [[Matrix3; 4]; 4] = [
        [id * n_f, id * s1, -m0, -m1],
        [id * s1, id * s2, -m1, -m2],
        [-m0.transpose(), -m1.transpose(), id * n_f, id * s1],
        [-m1.transpose(), -m2.transpose(), id * s1, id * s2],
    ];
    for (i, row) in blocks.iter().enumerate() {
        for (j, b) in row.iter().enumerate() {
            ata.fixed_view_mut::<3, 3>(3 * i, 3 * j).copy_from(b);
        }
    }
    // A receiver held rigid has no drift unknowns: pin them at 0 with a well-scaled row
    // (its gradient is zeroed, so they stay 0).
    for k in (0..12).filter(|&k| pinned(k)) {
        for j in 0..12 {
            ata[(k, j)] = 0.0;
            ata[(j, k)] = 0.0;
        }
        ata[(k, k)] = n_f;
    }
    let dropped = if drifting.0 && drifting.1 { 2 } else { 1 };
    let eig = SymmetricEigen::new(ata);
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let largest = eig.eigenvalues[order[0]].max(0.0);
    // A rigid pair leaves six directions null (three each for c₀ and d).
    if !(eig.eigenvalues[order[6]] > largest * 1e-12) {
        let singular_values: [f64; 6] =
            std::array::from_fn(|k| eig.eigenvalues[order[2 * k]].max(0.0).sqrt());
        return Err(JointError::NoRelativeMotion {
            joint: joint.to_owned(),
            singular_values,
        });
    }
    let solve = |g: &V12| {
        let mut x = V12::zeros();
        for &k in &order[..12 - dropped] {
            let v = eig.eigenvectors.column(k);
            x += v * (v.dot(g) / eig.eigenvalues[k]);
        }
        x
    };
    // One pass of iterative refinement on residuals computed from the rows themselves:
    // the normal equations square the weak directions' conditioning, the residuals do not.
    let mut x = solve(&gradient(&V12::zeros()));
    x += solve(&gradient(&x));
    // The dropped directions' parent-centre blocks all lie along the axis (a hinge);
    // the largest is the best conditioned.
    let undetermined_in_parent = order[12 - dropped..]
        .iter()
        .map(|&k| {
            let v = eig.eigenvectors.column(k);
            Vector3::new(v[0], v[1], v[2])
        })
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .and_then(|v| v.try_normalize(1e-12))
        .unwrap_or_else(Vector3::x);
    let part = |k: usize| Vector3::new(x[k], x[k + 1], x[k + 2]);
    let (cbar_p, dp, cbar_c, dc) = (part(0), part(3), part(6), part(9));
    let sum_sq: f64 = frames()
        .enumerate()
        .map(|(i, ((p, c), &th))| {
            let u = th - mean_angle;
            let (kp, kc) = known_at(i);
            (p.translation + p.rotation * (cbar_p + dp * u + kp)
                - c.translation
                - c.rotation * (cbar_c + dc * u + kc))
                .norm_squared()
        })
        .sum();
    let (cp, cc) = (cbar_p - dp * mean_angle, cbar_c - dc * mean_angle);
    Ok(DriftFit {
        centre_in_parent: Point3::from(cp),
        centre_in_child: Point3::from(cc),
        drift_in_parent: dp,
        drift_in_child: dc,
        undetermined_in_parent,
        residual_rms_mm: (sum_sq / n_f).sqrt(),
        frames: n,
    })
}

/// The degree of the flexion-axis expansion: the coupled abduction enters the rotation
/// vector at every order from the second (Baker-Campbell-Hausdorff), its terms falling
/// by about an order of magnitude per degree over the grasp's range.
pub const FLEXION_AXIS_DEGREE: usize = 5;

/// The flexion axis at the reference posture of a joint that is not a pure hinge
/// (the MP: a condyloid joint whose abduction is coupled to flexion), in the parent frame.
///
/// A single hinge fitted over the grasp returns a mean axis, tilted by the abduction
/// the joint picks up on the way. The rotation vector of the motion since the reference,
/// `ω(s)`, is expanded about the reference posture in the flexion angle `s`:
/// `ω = a s + b s² + c s³ + …` (to [`FLEXION_AXIS_DEGREE`]), and the flexion axis is the linear term's direction `a`
/// (the instantaneous axis at the reference posture, `dω/ds` at `s = 0`); the higher
/// terms take the coupled abduction, whatever its axis (a universal joint with the
/// abduction axis in either bone, Brand & Hollister 1999; a two-axis fit like van den
/// Bogert et al. 1994, J Biomech 27:1477, without fixing the second axis). `s` is the
/// twist about the current estimate, so two or three passes from the hinge axis
/// converge. On a pure hinge `ω = s a` exactly and the hinge axis is returned.
/// Returns `None` when the motions do not determine it.
pub fn flexion_axis_at_reference(motions: &[Rotation3], start: &Vector3) -> Option<Vector3> {
    type Basis = nalgebra::SVector<f64, FLEXION_AXIS_DEGREE>;
    let mut axis = start.try_normalize(1e-12)?;
    // Once: each motion as a quaternion (for the twist) and as a rotation vector.
    let prepared: Vec<(UnitQuaternion, Vector3)> = motions
        .iter()
        .map(|m| (UnitQuaternion::from_rotation_matrix(m), m.scaled_axis()))
        .collect();
    for _ in 0..3 {
        let twists: Vec<f64> = prepared
            .iter()
            .map(|(q, _)| crate::pose::wrap_half_open(2.0 * q.imag().dot(&axis).atan2(q.w)))
            .collect();
        // Powers of the angle scaled to [−1, 1] keep the monomials' Gram matrix usable.
        let scale = twists.iter().fold(0.0f64, |m, s| m.max(s.abs()));
        if !(scale > 1e-9) {
            return None;
        }
        let mut g = nalgebra::SMatrix::<f64, FLEXION_AXIS_DEGREE, FLEXION_AXIS_DEGREE>::zeros();
        let mut rhs = nalgebra::SMatrix::<f64, FLEXION_AXIS_DEGREE, 3>::zeros();
        for ((_, w), s) in prepared.iter().zip(&twists) {
            let mut phi = Basis::zeros();
            let mut power = s / scale;
            for k in 0..FLEXION_AXIS_DEGREE {
                phi[k] = power;
                power *= s / scale;
            }
            g += phi * phi.transpose();
            rhs += phi * w.transpose();
        }
        // Truncated pseudo-inverse: a grasp that dwells at a few angles leaves the higher
        // powers nearly collinear; their combination is then dropped, not blown up.
        let eig = SymmetricEigen::new(g);
        let top = eig.eigenvalues.max();
        let mut coeffs = nalgebra::SMatrix::<f64, FLEXION_AXIS_DEGREE, 3>::zeros();
        for k in 0..FLEXION_AXIS_DEGREE {
            let lambda = eig.eigenvalues[k];
            if lambda > top * 1e-12 {
                let v = eig.eigenvectors.column(k);
                coeffs += v * (v.transpose() * rhs) / lambda;
            }
        }
        let a = Vector3::new(coeffs[(0, 0)], coeffs[(0, 1)], coeffs[(0, 2)]);
        let next = a
            .try_normalize(1e-12)
            .filter(|v| v.iter().all(|x| x.is_finite()))?;
        axis = if next.dot(&axis) < 0.0 { -next } else { next };
    }
    Some(axis)
}

/// A joint axis as a line in the parent and child frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisLine {
    /// A point on the axis, parent frame, mm.
    pub point_in_parent: Point3,
    /// The unit direction, parent frame.
    pub dir_in_parent: Vector3,
    /// A point on the axis, child frame, mm.
    pub point_in_child: Point3,
    /// The unit direction, child frame.
    pub dir_in_child: Vector3,
}

/// The axis by SARA (Ehrig et al. 2007): the weakest right singular vector of the
/// SCoRE system, its halves the axis in the parent and child frames (METHODS §5).
///
/// See [`score`] for an example: on an exact hinge the line is the hinge's axis.
pub fn sara_axis(fit: &ScoreFit) -> AxisLine {
    let v = fit.null_vector;
    let dp = Vector3::new(v[0], v[1], v[2]);
    let dc = Vector3::new(v[3], v[4], v[5]);
    AxisLine {
        point_in_parent: fit.centre_in_parent,
        dir_in_parent: dp.try_normalize(0.0).unwrap_or_else(Vector3::x),
        point_in_child: fit.centre_in_child,
        dir_in_child: dc.try_normalize(0.0).unwrap_or_else(Vector3::x),
    }
}

/// A least-squares line through points (`fit_line`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// The points' mean `e`, a point of the line, mm.
    pub point: Point3,
    /// The unit direction `a`: the principal eigenvector of the scatter (its sign arbitrary).
    pub direction: Vector3,
    /// RMS spread of the points along the line, mm.
    pub along_rms_mm: f64,
    /// RMS spread of the points across it, mm.
    pub across_rms_mm: f64,
}

/// Shakarji's least-squares line through points (thesis eq. 4.1): `e` the mean,
/// `a` the principal eigenvector of the scatter, with the RMS spreads along and across
/// the line. `None` for fewer than two points.
pub(crate) fn fit_line(points: &[Point3]) -> Option<LineFit> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let e = points.iter().map(|p| p.coords).sum::<Vector3>() / n;
    let scatter: Matrix3 = points
        .iter()
        .map(|p| (p.coords - e) * (p.coords - e).transpose())
        .sum();
    let eig = SymmetricEigen::new(scatter / n);
    let imax = eig.eigenvalues.imax();
    let a = eig.eigenvectors.column(imax).into_owned();
    let along = eig.eigenvalues[imax].max(0.0).sqrt();
    let across = (eig.eigenvalues.sum() - eig.eigenvalues[imax])
        .max(0.0)
        .sqrt();
    Some(LineFit {
        point: Point3::from(e),
        direction: a,
        along_rms_mm: along,
        across_rms_mm: across,
    })
}

/// The thesis's axis of one joint ([`thesis_axis`]), in the parent receiver's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisAxis {
    /// A point of the axis (the per-cycle centres' mean), mm.
    pub point_in_parent: Point3,
    /// The unit direction (its sign arbitrary: `flexion_sign` orients it).
    pub dir_in_parent: Vector3,
}

/// The thesis's axis (eq. 4.1): the line through the per-cycle centres in the parent
/// frame. Undefined (an error, no division by zero) when the centres do not spread
/// along a line clearly more than across it, as on noise-free data.
pub fn thesis_axis(joint: &str, cycle_centres: &[Point3]) -> Result<ThesisAxis, JointError> {
    let undefined = |along: f64, across: f64| JointError::LineFitUndefined {
        joint: joint.to_owned(),
        cycles: cycle_centres.len(),
        spread_mm: along,
        across_mm: across,
    };
    let Some(line) = fit_line(cycle_centres) else {
        return Err(undefined(0.0, 0.0));
    };
    let (along, across) = (line.along_rms_mm, line.across_rms_mm);
    // The direction is meaningful only if the spread is well above rounding and
    // dominates the spread across: otherwise the eigenvector is arbitrary.
    if cycle_centres.len() < 3 || !(along > 1e-6) || !(along > 2.0 * across) {
        return Err(undefined(along, across));
    }
    Ok(ThesisAxis {
        point_in_parent: line.point,
        dir_in_parent: line.direction,
    })
}

/// Distance from a point to a line through `e` along unit `a`.
pub fn distance_to_line(p: &Point3, e: &Point3, a: &Vector3) -> f64 {
    (p - e).cross(a).norm()
}

/// The relative rotation of the child receiver in the parent receiver's frame.
pub(crate) fn relative_rotation(parent: &Pose, child: &Pose) -> Rotation3 {
    parent.rotation.inverse() * child.rotation
}

/// The rotation of the child since the reference, expressed in the parent frame:
/// `ΔR = R_PC · R_PC,refᵀ`.
pub(crate) fn motion_in_parent(rel: &Rotation3, rel_ref: &Rotation3) -> Rotation3 {
    rel * rel_ref.inverse()
}

/// The twist angle (radians, in (−π, π]) of a rotation about a unit axis
/// (swing-twist decomposition): the joint angle about a hinge axis (METHODS §8).
pub(crate) fn twist_angle(rotation: &Rotation3, axis: &Vector3) -> f64 {
    let q = UnitQuaternion::from_rotation_matrix(rotation);
    let w = q.w;
    let proj = q.imag().dot(axis);
    let angle = 2.0 * proj.atan2(w);
    crate::pose::wrap_half_open(angle)
}

/// The sign that makes `axis` a flexion axis: `+1` or `−1` by the mean projection
/// of the rotation vectors of the most flexed frames (the grasp flexes from the
/// stretched reference; true for either hand).
pub(crate) fn flexion_sign(axis_in_parent: &Vector3, motions: &[Rotation3]) -> f64 {
    let angles: Vec<f64> = motions.iter().map(Rotation3::angle).collect();
    flexion_sign_with(axis_in_parent, motions, &angles)
}

/// `flexion_sign` with the motions' rotation angles already at hand (parallel to
/// `motions`).
pub(crate) fn flexion_sign_with(
    axis_in_parent: &Vector3,
    motions: &[Rotation3],
    angles: &[f64],
) -> f64 {
    let peak = angles.iter().copied().fold(0.0, f64::max);
    let s: f64 = motions
        .iter()
        .zip(angles)
        .filter(|&(_, &a)| a >= 0.5 * peak)
        .map(|(m, _)| m.scaled_axis().dot(axis_in_parent))
        .sum();
    if s < 0.0 { -1.0 } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A hinge: parent receiver moving around, child rotating about a known axis through
    /// a known centre.
    fn hinge(n: usize, noise: f64, seed: u64) -> (Vec<(Pose, Pose)>, Vector3, Vector3, Vector3) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let c_p = Vector3::new(12.0, -3.0, -8.0);
        let a_p = Vector3::new(0.1, 1.0, 0.15).normalize();
        let c_c = Vector3::new(-10.0, 2.0, -7.0);
        let r_pc0 = Rotation3::new(Vector3::new(0.05, -0.1, 0.2));
        let pairs = (0..n)
            .map(|i| {
                let s = i as f64 / n as f64;
                let theta = 1.2 * (0.5 - 0.5 * (s * 20.0 * std::f64::consts::PI).cos());
                let rp = Rotation3::new(Vector3::new(0.3 * s, -0.2 + 0.1 * s, 1.0 + s));
                let tp = Vector3::new(200.0 + 10.0 * s, 30.0, -20.0 * s);
                let rel =
                    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a_p), theta) * r_pc0;
                let rc = rp * rel;
                // Joint centre world: tp + rp c_p = tc + rc c_c.
                let tc = tp + rp * c_p - rc * c_c;
                let mut jitter = || {
                    Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ) * noise
                };
                let tilt = Rotation3::new(jitter() * 0.02);
                (
                    Pose::new(rp, tp + jitter()),
                    Pose::new(tilt * rc, tc + jitter()),
                )
            })
            .collect();
        (pairs, c_p, a_p, c_c)
    }

    #[test]
    fn sara_recovers_the_axis_of_an_exact_hinge() {
        let (pairs, c_p, a_p, _) = hinge(2000, 0.0, 1);
        let fit = score("pip", &pairs, true).unwrap();
        assert!(fit.residual_rms_mm < 1e-9, "{fit:?}");
        assert!(fit.singular_values[5] < fit.singular_values[0] * 1e-6);
        let axis = sara_axis(&fit);
        assert!(axis.dir_in_parent.cross(&a_p).norm() < 1e-9);
        assert!(
            distance_to_line(
                &Point3::from(c_p),
                &axis.point_in_parent,
                &axis.dir_in_parent
            ) < 1e-9
        );
        // Halves agree in the world.
        let (p, c) = pairs[700];
        let wp = p.rotation * axis.dir_in_parent;
        let wc = c.rotation * axis.dir_in_child;
        assert!(wp.cross(&wc).norm() < 1e-9);
    }

    #[test]
    fn thesis_line_fit_is_undefined_on_exact_data_and_works_with_noise() {
        let (pairs, _, a_p, _) = hinge(2000, 0.0, 2);
        let centres: Vec<Point3> = pairs
            .chunks(200)
            .map(|c| score("dip", c, false).unwrap().centre_in_parent)
            .collect();
        assert!(matches!(
            thesis_axis("dip", &centres),
            Err(JointError::LineFitUndefined { .. })
        ));
        let (pairs, c_p, a_p2, _) = hinge(2000, 0.05, 3);
        assert_eq!(a_p, a_p2);
        let centres: Vec<Point3> = pairs
            .chunks(200)
            .map(|c| score("dip", c, false).unwrap().centre_in_parent)
            .collect();
        let ThesisAxis {
            point_in_parent: e,
            dir_in_parent: a,
        } = thesis_axis("dip", &centres).unwrap();
        let err = a.cross(&a_p).norm().asin().to_degrees();
        assert!(err < 3.0, "{err}");
        assert!(distance_to_line(&Point3::from(c_p), &e, &a) < 1.0);
    }

    /// A hinge whose child receiver slides on the skin linearly with the angle: plain
    /// SCoRE is biased, the drifting-offset solve recovers the centre at angle 0 and the
    /// drift exactly (up to the along-axis component).
    #[test]
    fn drifting_offset_recovers_a_sliding_receivers_centre() {
        let c_p = Vector3::new(12.0, -3.0, -8.0);
        let a_p = Vector3::new(0.1, 1.0, 0.15).normalize();
        let c_c = Vector3::new(-10.0, 2.0, -7.0);
        let slide = Vector3::new(0.6, -0.3, 0.5); // mm per radian, child frame
        let r0 = Rotation3::new(Vector3::new(0.05, -0.1, 0.2));
        let mut pairs = Vec::new();
        let mut angles = Vec::new();
        for i in 0..2000 {
            let s = f64::from(i) / 2000.0;
            let theta = 1.4 * (0.5 - 0.5 * (s * 20.0 * std::f64::consts::PI).cos());
            let rp = Rotation3::new(Vector3::new(0.3 * s, -0.2 + 0.1 * s, 1.0 + s));
            let tp = Vector3::new(200.0 + 10.0 * s, 30.0, -20.0 * s);
            let rc =
                rp * Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a_p), theta) * r0;
            // The receiver has slid by `theta * slide` in its own frame: the centre sits at
            // `c_c − theta·slide` in it.
            let tc = tp + rp * c_p - rc * (c_c - slide * theta);
            pairs.push((Pose::new(rp, tp), Pose::new(rc, tc)));
            angles.push(theta);
        }
        let plain = score("pip", &pairs, true).unwrap();
        let fit = score_with_drift("pip", &pairs, &angles, (false, true), &[]).unwrap();
        let off_axis = |p: &Point3| distance_to_line(&Point3::from(c_p), p, &a_p);
        assert!(off_axis(&plain.centre_in_parent) > 0.05, "{plain:?}");
        assert!(off_axis(&fit.centre_in_parent) < 1e-6, "{fit:?}");
        assert!(fit.residual_rms_mm < 1e-6, "{fit:?}");
        assert!(fit.undetermined_in_parent.cross(&a_p).norm() < 1e-6);
        let a_c = r0.inverse() * a_p;
        assert!(
            (fit.drift_in_child + slide).cross(&a_c).norm() < 1e-6,
            "{fit:?}"
        );
        assert!(fit.drift_in_parent.norm() < 1e-12);
        // A known drift given instead of solved gives the same centre.
        let known: Vec<(Vector3, Vector3)> = angles
            .iter()
            .map(|&t| (Vector3::zeros(), -slide * t))
            .collect();
        let given = score_with_drift("pip", &pairs, &angles, (false, false), &known).unwrap();
        assert!(off_axis(&given.centre_in_parent) < 1e-6, "{given:?}");
    }

    /// A universal joint (abduction about a parent-fixed axis growing with flexion²):
    /// the expansion about the reference gives the flexion axis, the mean hinge does not.
    #[test]
    fn flexion_axis_at_reference_of_a_coupled_joint() {
        let a = Vector3::new(0.05, 1.0, -0.1).normalize();
        let b = Vector3::new(0.0, 0.1, 1.0).normalize();
        let c = 3f64.to_radians() / 1.2f64.powi(2);
        let motions: Vec<Rotation3> = (0..1500)
            .map(|i| {
                let theta = 1.2 * (0.5 - 0.5 * (f64::from(i) * 0.02).cos());
                Rotation3::new(b * c * theta * theta) * Rotation3::new(a * theta)
            })
            .collect();
        let hinge: Vector3 = motions
            .iter()
            .map(Rotation3::scaled_axis)
            .sum::<Vector3>()
            .normalize();
        assert!(hinge.angle(&a).to_degrees() > 0.5);
        let est = flexion_axis_at_reference(&motions, &hinge).unwrap();
        assert!(
            est.angle(&a).to_degrees() < 0.01,
            "{}",
            est.angle(&a).to_degrees()
        );
        // A pure hinge returns its axis exactly.
        let pure: Vec<Rotation3> = (0..300)
            .map(|i| Rotation3::new(a * (f64::from(i) * 0.004)))
            .collect();
        let est = flexion_axis_at_reference(&pure, &Vector3::y()).unwrap();
        assert!(est.angle(&a) < 1e-9);
        assert!(flexion_axis_at_reference(&[Rotation3::identity(); 5], &a).is_none());
    }

    #[test]
    fn rigid_pair_is_an_error() {
        let pairs: Vec<(Pose, Pose)> = (0..50)
            .map(|i| {
                let r = Rotation3::new(Vector3::new(0.01 * f64::from(i), 0.0, 0.0));
                (Pose::new(r, Vector3::zeros()), Pose::new(r, Vector3::x()))
            })
            .collect();
        assert!(matches!(
            score("mp", &pairs, true),
            Err(JointError::NoRelativeMotion { .. })
        ));
    }

    #[test]
    fn twist_about_the_axis_is_the_hinge_angle() {
        let a = Vector3::new(0.2, 0.9, -0.1).normalize();
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), 0.8);
        assert!((twist_angle(&r, &a) - 0.8).abs() < 1e-12);
        assert!((twist_angle(&r, &-a) + 0.8).abs() < 1e-12);
        assert!((flexion_sign(&a, &[r]) - 1.0).abs() < 1e-12);
        assert!((flexion_sign(&-a, &[r]) + 1.0).abs() < 1e-12);
    }

    mod props {
        use super::super::*;
        use proptest::prelude::*;

        fn unit() -> impl Strategy<Value = Vector3> {
            prop::array::uniform3(-1.0..1.0f64)
                .prop_filter("non-zero", |v| Vector3::from(*v).norm() > 0.2)
                .prop_map(|v| Vector3::from(v).normalize())
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(32))]

            #[test]
            fn sara_recovers_any_exact_hinge(
                axis in unit(),
                c_p in prop::array::uniform3(-30.0..30.0f64),
                c_c in prop::array::uniform3(-30.0..30.0f64),
                r0 in prop::array::uniform3(-2.0..2.0f64),
                range in 0.5..1.5f64,
            ) {
                let (c_p, c_c) = (Vector3::from(c_p), Vector3::from(c_c));
                let r0 = Rotation3::new(Vector3::from(r0));
                let pairs: Vec<(Pose, Pose)> = (0..200)
                    .map(|i| {
                        let s = f64::from(i) / 200.0;
                        let rp = Rotation3::new(Vector3::new(s, 0.5 - s, 2.0 * s));
                        let tp = Vector3::new(100.0 * s, 20.0, -5.0);
                        let rel = Rotation3::from_axis_angle(
                            &nalgebra::Unit::new_normalize(axis),
                            range * (s * 12.0).sin(),
                        ) * r0;
                        let rc = rp * rel;
                        (Pose::new(rp, tp), Pose::new(rc, tp + rp * c_p - rc * c_c))
                    })
                    .collect();
                let fit = score("pip", &pairs, true).unwrap();
                let line = sara_axis(&fit);
                prop_assert!(line.dir_in_parent.cross(&axis).norm() < 1e-7);
                prop_assert!(distance_to_line(&Point3::from(c_p), &line.point_in_parent, &line.dir_in_parent) < 1e-6);
                prop_assert!(fit.residual_rms_mm < 1e-6);
            }

            #[test]
            fn twist_is_the_angle_about_the_axis(axis in unit(), theta in -3.0..3.0f64, swing in unit(), s in -0.5..0.5f64) {
                let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), theta);
                prop_assert!((twist_angle(&r, &axis) - theta).abs() < 1e-9);
                // A swing about a perpendicular axis before it leaves the twist alone.
                let perp = axis.cross(&swing);
                if perp.norm() > 0.1 {
                    let sw = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(perp), s);
                    let t = twist_angle(&(r * sw), &axis);
                    prop_assert!(t.is_finite());
                }
            }
        }
    }
}
