//! The user-axis IK (METHODS §9, beyond the thesis: its outlook in 5-2).

use super::thesis::signed_angle;
use super::{
    ChainAngles, IkError, IkMethod, IkSolution, InverseKinematics, JointLimits, Posture,
    check_length, check_point, check_pose, check_unit,
};
use crate::capture::JointPositions;
use crate::math::{Point3, Rotation3, Vector3};
use crate::model::FingerModel;
use crate::pose::{Pose, rotation_vector, wrap_half_open};
use nalgebra::{SMatrix, SVector, Unit};

/// The chain's angles: MP flexion, MP abduction, PIP, DIP, MP twist.
type Q = [f64; 5];

/// Settings of [`UserAxisChain`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainOptions {
    /// The joint ranges: a root of the closed form outside them is rejected, and the
    /// chain refinement stays inside them.
    pub limits: JointLimits,
    /// Report the PIP of the refined chain (`true`, the default: it uses the fingertip
    /// receiver's orientation too, and is exact on exact data) or of the closed form
    /// (`false`). The refinement runs either way: its misfit is the frame's residual.
    pub refine_pip: bool,
    /// How many millimetres of DIP position one radian of fingertip orientation
    /// misfit is worth in the chain's least squares (and its residual).
    pub orientation_weight_mm_per_rad: f64,
    /// Levenberg-Marquardt steps (tried or taken) at most per frame.
    pub max_iterations: usize,
    /// Levenberg-Marquardt damping added to the normal equations (relative to
    /// their trace), at least.
    pub damping_mm2: f64,
    /// The spread of the MP twist about none, rad. The twist is the small, smooth
    /// difference between the model's MP axis and the joint's motion; a prior on
    /// it keeps the chain from trading it against the PIP and DIP where the data
    /// hardly tell them apart. In the chain's least squares the prior weighs
    /// `(residual level / twist_sd)²`: on exact data (a zero residual level) the
    /// data alone decide. Absolute rather than from frame to frame, so that a
    /// wrong frame does not carry its twist on.
    pub twist_sd_rad: f64,
    /// The spread of the other four angles about the expected ones (the previous
    /// frames extrapolated: continuity), rad, weighed like the twist's.
    pub angle_sd_rad: f64,
    /// The spread of a root's implied MP twist about none in the root choice, rad
    /// (looser than [`ChainOptions::twist_sd_rad`]: a root's twist carries the
    /// closed form's noise).
    pub root_twist_sd_rad: f64,
    /// The weight of each new frame in the running residual level
    /// ([`IkSolution::residual_level_mm`]).
    pub residual_memory: f64,
    /// The expected spread of a root's rigid-proximal inconsistency (the change of the
    /// cosine between the PIP axis and the proximal bone) under noise: each root is
    /// scored by its inconsistency over this, squared, plus the prior (joint ranges,
    /// continuity, PIP and DIP bent alike), and the lower score is kept.
    pub consistency_sd: f64,
    /// The weight of each new frame in the running level of the inconsistency
    /// ([`IkSolution::consistency_level`]), which replaces `consistency_sd` once
    /// there is a previous frame.
    pub consistency_memory: f64,
    /// How far the expected angles (the previous frames extrapolated) are trusted
    /// in the root choice, rad: the prior's scale.
    pub continuity_sd_rad: f64,
}

impl Default for ChainOptions {
    fn default() -> Self {
        Self {
            limits: JointLimits::default(),
            refine_pip: true,
            // One degree of orientation misfit counts as much as ~2.8 mm at the DIP.
            // The dorsum and fingertip receivers carry no soft-tissue artefact, so
            // their relative orientation is known to the Liberty's 0.05°, and the
            // chain's orientation depends only on the model's axis directions; the
            // DIP position the chain must reach depends on the model's centres, which
            // the artefact of the grasp moves by tenths of a millimetre. Measured on
            // simulated subjects (examples/ik_diagnosis.rs `options_sweep`, fresh
            // seeds): PIP error falls from 20 to ~80 mm/rad and is flat beyond.
            orientation_weight_mm_per_rad: 160.0,
            // Three to four steps from the closed form on noisy frames; more change
            // nothing measurable (examples/ik_diagnosis.rs `options_sweep`, `IK_ITER`).
            max_iterations: 6,
            damping_mm2: 1e-6,
            // The twist grows with the MP flexion by a fraction of the model's MP axis
            // error (1-3° in the simulated sessions): a degree or two at most.
            twist_sd_rad: 2.0f64.to_radians(),
            // Continuity: only where the data leave the chain free (near the straight
            // finger, the split between PIP and DIP) does a weight of
            // (0.1 mm / 5°)² count.
            angle_sd_rad: 5.0f64.to_radians(),
            // The mirror root's implied twist runs to 5-12° on tilted fingers.
            root_twist_sd_rad: 3.0f64.to_radians(),
            // About 20 frames of memory.
            residual_memory: 0.05,
            // ~1 mm of MP/PIP error (model and soft-tissue artefact) across a ~45 mm
            // proximal phalanx, plus the receiver's orientation noise.
            consistency_sd: 0.03,
            // About 20 frames of memory.
            consistency_memory: 0.05,
            // The expected angles are the refined chain's, extrapolated: they differ
            // from a root's implied angles by the noise and the model's error, and by
            // the motion's curvature; ~10° keeps them a tie-breaker.
            continuity_sd_rad: 0.2,
        }
    }
}

/// A rotation about the line through `c` along the unit `a`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Screw {
    a: Vector3,
    c: Point3,
}

impl Screw {
    fn pose(&self, angle_rad: f64) -> Pose {
        let r = Rotation3::from_axis_angle(&Unit::new_unchecked(self.a), angle_rad);
        Pose::new(r, self.c.coords - r * self.c.coords)
    }
}

/// The user-axis IK: the model's estimated axes, closed form then the whole chain.
///
/// *Circle meets sphere* (METHODS §9). In the distal receiver's frame the PIP centre
/// turns about the model's DIP axis as the DIP flexes by `θ`, so it lies on a circle
/// `o + e1 cos θ + e2 sin θ`; it also lies on the sphere of radius `l2` (proximal)
/// around the MP centre. That is `A cos θ + B sin θ = C`: two roots (the PIP on
/// either side of the MP-DIP line). Each root's chain angles are scored by a prior:
/// outside the joint ranges, far from the expected angles (continuity), or, with no
/// expectation, PIP and DIP bent opposite ways (the thesis's flexion /
/// over-extension decision in joint terms). Where the circle misses the sphere, the
/// nearest point is taken and the
/// miss reported. No assumption that the MP lies in a plane normal to any axis.
///
/// *The whole chain.* dorsum → MP → PIP → DIP, as a product of rotations about the
/// model's axes through its joint centres at the reference posture. The MP is
/// abduction about the proximal segment frame's `z` (the bone's dorsal-palmar
/// direction at the reference, fixed in the dorsum), then flexion about the
/// model's MP axis, then a twist about the proximal bone: with the twist the MP is
/// a ball joint, so the chain holds the true motion whatever the estimated MP axis
/// (an estimated axis of a joint that abducts as it flexes is a compromise). Its
/// five angles start from the closed form and are refined by Levenberg-Marquardt,
/// inside the joint limits, so that the chain's distal frame matches the fingertip
/// receiver (DIP position and orientation, the orientation weighted by
/// [`ChainOptions::orientation_weight_mm_per_rad`]). Six constraints for five
/// angles; the misfit is the frame's residual, and it jumps when a receiver slips.
/// With an expected solution, priors hold the twist near none and the other angles
/// near the expected ones, weighted by the running level of the residual over
/// their spreads: they matter only where the data leave the chain free (near the
/// straight finger) and not at all on exact data, where the chain is exact.
///
/// *Which root.* The fingertip receiver's orientation, which the circle ignores,
/// tells the roots apart without any MP model: the PIP axis is fixed in both the
/// proximal and the middle phalanx, so its angle to the MP → PIP bone is the
/// reference's. Each root fixes the middle's orientation (hence the PIP axis) and
/// the bone; the mirror root breaks the angle unless the finger is planar. The root
/// kept minimises that inconsistency (over its noise, squared) plus the prior,
/// which also charges a root whose implied MP twist is large (the mirror, made to
/// fit by turning the proximal phalanx about itself), and the chain is refined from
/// it. The reported PIP is the refined chain's ([`ChainOptions::refine_pip`], the
/// default) or that root's.
#[derive(Debug, Clone, PartialEq)]
pub struct UserAxisChain {
    options: ChainOptions,
    mp_in_dorsum: Point3,
    dip_in_distal: Point3,
    tip_in_distal: Point3,
    /// The PIP circle in the distal receiver's frame: centre, and the two radius vectors.
    circle_centre: Point3,
    circle_e1: Vector3,
    circle_e2: Vector3,
    proximal_mm: f64,
    /// The chain at the reference posture, world frame.
    dorsum_ref: Pose,
    distal_ref_inv: Pose,
    mp: Screw,
    abduction: Screw,
    /// The proximal phalanx's turn about its own bone: the MP is not a universal
    /// joint of the model's flexion axis (an estimated axis of a joint that abducts
    /// as it flexes is a compromise), so the chain leaves it free.
    twist: Screw,
    pip: Screw,
    dip: Screw,
    pip_ref: Point3,
    /// Unit MP→PIP at the reference.
    proximal_dir_ref: Vector3,
}

/// One root of the closed form, with the chain angles it implies.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    pip_w: Point3,
    q: Q,
    cost: f64,
    /// How far the PIP axis's angle to the proximal bone is from the reference's.
    inconsistency: f64,
}

impl UserAxisChain {
    /// Prepares the IK for a model: its joint centres and axes in the receiver frames,
    /// the reference receiver poses and the proximal length.
    ///
    /// [`solver`](super::solver) has an example that runs both methods against the truth.
    pub fn new(model: &FingerModel, options: ChainOptions) -> Result<Self, IkError> {
        let j = &model.joints;
        let distal_ref = model.reference_receivers.distal;
        let dorsum_ref = model.reference_receivers.dorsum;
        let proximal_mm = check_length("the proximal phalanx length", model.lengths_mm.proximal)?;
        check_length(
            "the orientation weight",
            options.orientation_weight_mm_per_rad,
        )?;
        let mp_in_dorsum = check_point("the MP centre", &j.mp.centre_in_parent_mm)?;
        let dip_in_distal = check_point("the DIP centre", &j.dip.centre_in_child_mm)?;
        let tip_in_distal = check_point("the fingertip", &model.tip_in_distal_mm)?;
        let dip_axis_in_distal = check_unit("the DIP axis", &j.dip.axis_in_child)?;
        let pip_ref = check_point("the reference PIP", &model.reference.pip)?;

        // The circle: the reference PIP, seen from the distal receiver, turned about the DIP axis.
        let pip0 = distal_ref.inverse_transform_point(&pip_ref);
        let u = pip0 - dip_in_distal;
        let u_par = dip_axis_in_distal * dip_axis_in_distal.dot(&u);
        let circle_e1 = u - u_par;
        check_length("the PIP's distance from the DIP axis", circle_e1.norm())?;
        // R(a, −θ)·e1 = e1 cos θ − (a × e1) sin θ: the middle turns by −θ relative to the distal.
        let circle_e2 = -dip_axis_in_distal.cross(&circle_e1);
        let circle_centre = dip_in_distal + u_par;

        let c_mp = dorsum_ref.transform_point(&mp_in_dorsum);
        let c_dip = distal_ref.transform_point(&dip_in_distal);
        let a_mp = check_unit(
            "the MP axis",
            &dorsum_ref.transform_vector(&j.mp.axis_in_parent),
        )?;
        let a_pip = check_unit("the PIP axis", &model.axes.pip)?;
        let a_dip = distal_ref.transform_vector(&dip_axis_in_distal);
        let proximal_dir_ref = check_unit("the proximal bone", &(pip_ref - c_mp))?;
        // Abduction turns the proximal phalanx about its own dorsal-palmar direction at
        // the reference, fixed in the dorsum: the proximal segment frame's `−z`
        // (METHODS §2: `x` along the bone towards the MP, `y` the sagittal normal
        // oriented like the flexion axes, `z = x × y`; so `−z` = distal bone × `y`, the
        // dorsal side, as the simulator's abduction axis). Not `a_mp × bone`: with a
        // tilted MP axis that would twist the phalanx about the bone.
        let z_seg = -(model.reference_receivers.proximal.rotation
            * (model.segment_in_receiver.proximal * Vector3::z()));
        let a_abd = check_unit(
            "the MP abduction axis (the proximal segment frame's z)",
            &z_seg,
        )?;
        if a_abd.cross(&a_mp).norm() < 0.1 {
            return Err(IkError::InvalidModel {
                what: "the angle between the MP flexion and abduction axes (sin)",
                value: a_abd.cross(&a_mp).norm(),
            });
        }
        Ok(Self {
            options,
            mp_in_dorsum,
            dip_in_distal,
            tip_in_distal,
            circle_centre,
            circle_e1,
            circle_e2,
            proximal_mm,
            dorsum_ref,
            distal_ref_inv: distal_ref.inverse(),
            mp: Screw { a: a_mp, c: c_mp },
            abduction: Screw { a: a_abd, c: c_mp },
            twist: Screw {
                a: proximal_dir_ref,
                c: c_mp,
            },
            pip: Screw {
                a: a_pip,
                c: pip_ref,
            },
            dip: Screw { a: a_dip, c: c_dip },
            pip_ref,
            proximal_dir_ref,
        })
    }

    /// The options this IK runs with.
    pub fn options(&self) -> &ChainOptions {
        &self.options
    }

    /// The chain refined from `start` to one frame's receivers without any prior:
    /// the angles and the weighted misfit `[DIP position (3); weight · rotation
    /// vector (3)]`, mm (what a calibration of the chain from a recording minimises).
    pub fn misfit(
        &self,
        dorsum: &Pose,
        distal: &Pose,
        start: &ChainAngles,
    ) -> (ChainAngles, [f64; 6]) {
        let dorsum_motion = *dorsum * self.dorsum_ref.inverse();
        let motion = dorsum_motion.inverse() * *distal * self.distal_ref_inv;
        let (q, _, _, frames) = self.refine(start.to_array(), &motion, None, None);
        let r = self.residual(&frames, &motion);
        (ChainAngles::from_array(q), r)
    }

    /// The chain's angles implied by a closed-form root: MP flexion and abduction
    /// from the proximal bone's direction, DIP from the root, MP twist and PIP from
    /// what rotation is left (`motion` is the distal's motion since the reference,
    /// in the dorsum's reference coordinates).
    fn implied_angles(&self, pip_ref_coords: &Point3, motion: &Pose, dip_rad: f64) -> Q {
        let a_mp = self.mp.a;
        let a_abd = self.abduction.a;
        let u0 = self.proximal_dir_ref;
        let u = (pip_ref_coords - self.mp.c).normalize();
        // Abduction about `a_abd` leaves the bone's component along `a_abd` alone, so
        // flexion alone must bring it there: `A + B cos q1 + C sin q1 = u · a_abd`,
        // with the root nearer the reference kept.
        let along = a_mp * a_mp.dot(&u0);
        let (ca, cb, cc) = (
            along.dot(&a_abd),
            (u0 - along).dot(&a_abd),
            a_mp.cross(&u0).dot(&a_abd),
        );
        let (phase, amplitude) = (cc.atan2(cb), cb.hypot(cc));
        let spread = ((u.dot(&a_abd) - ca) / amplitude.max(1e-12))
            .clamp(-1.0, 1.0)
            .acos();
        let (r1, r2) = (
            wrap_half_open(phase + spread),
            wrap_half_open(phase - spread),
        );
        let q1 = if r1.abs() <= r2.abs() { r1 } else { r2 };
        let r_flex = Rotation3::from_axis_angle(&Unit::new_unchecked(a_mp), q1);
        let v = r_flex * u0;
        let perp = |x: &Vector3| x - a_abd * a_abd.dot(x);
        let q2 = signed_angle(&perp(&v), &perp(&u), &a_abd);
        let r12 = Rotation3::from_axis_angle(&Unit::new_unchecked(a_abd), q2) * r_flex;
        let r4 = Rotation3::from_axis_angle(&Unit::new_unchecked(self.dip.a), dip_rad);
        // What is left is the twist about the bone, then the PIP: the twist is what
        // carries the PIP axis to where the middle phalanx has it.
        let left = r12.inverse() * motion.rotation * r4.inverse();
        let u0_perp = |x: &Vector3| x - u0 * u0.dot(x);
        let twist = signed_angle(&u0_perp(&self.pip.a), &u0_perp(&(left * self.pip.a)), &u0);
        let r3 = Rotation3::from_axis_angle(&Unit::new_unchecked(u0), -twist) * left;
        let m = r3.matrix();
        let vee = Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
        let q3 = (0.5 * vee.dot(&self.pip.a)).atan2(0.5 * (m.trace() - 1.0));
        [q1, q2, q3, dip_rad, twist]
    }

    /// How far a root is from a rigid proximal phalanx, independent of any MP model:
    /// the PIP axis is fixed in both the proximal and the middle phalanx, so its
    /// angle to the proximal bone (MP → PIP) stays what it was at the reference. The
    /// root fixes the middle phalanx's orientation (the distal's, turned back by the
    /// DIP angle) and so the PIP axis; it also fixes the bone. The true root keeps
    /// the angle (exactly, on an exact model); the mirror root does not, unless the
    /// finger is planar (METHODS §9).
    fn inconsistency(&self, pip_ref_coords: &Point3, motion: &Pose, dip_rad: f64) -> f64 {
        let u = (pip_ref_coords - self.mp.c).normalize();
        let r4 = Rotation3::from_axis_angle(&Unit::new_unchecked(self.dip.a), dip_rad);
        let a_pip = motion.rotation * r4.inverse() * self.pip.a;
        (u.dot(&a_pip) - self.proximal_dir_ref.dot(&self.pip.a)).abs()
    }

    /// The chain's motions since the reference: after the MP abduction, after the
    /// whole MP (abduction, flexion, twist), after the PIP, and of the distal (after
    /// the DIP).
    fn forward(&self, q: &Q) -> [Pose; 4] {
        let t1 = self.abduction.pose(q[1]);
        let t12 = t1 * self.mp.pose(q[0]) * self.twist.pose(q[4]);
        let t123 = t12 * self.pip.pose(q[2]);
        let t1234 = t123 * self.dip.pose(q[3]);
        [t1, t12, t123, t1234]
    }

    /// The weighted misfit of the chain at `q` to the measured distal motion:
    /// `[DIP position (3); weight · rotation vector (3)]`, mm.
    fn residual(&self, frames: &[Pose; 4], motion: &Pose) -> [f64; 6] {
        let x_chain = frames[2].transform_point(&self.dip.c);
        let x_meas = motion.transform_point(&self.dip.c);
        let dp = x_chain - x_meas;
        let dr = rotation_vector(&(frames[3].rotation * motion.rotation.inverse()))
            * self.options.orientation_weight_mm_per_rad;
        [dp.x, dp.y, dp.z, dr.x, dr.y, dr.z]
    }

    /// `JᵀJ` and `Jᵀr` of the chain's misfit at `frames` (each joint's axis and a
    /// point on it, moved by the joints before it).
    fn normal_equations(
        &self,
        frames: &[Pose; 4],
        r: &[f64; 6],
    ) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
        let w = self.options.orientation_weight_mm_per_rad;
        let x = frames[2].transform_point(&self.dip.c);
        let axes = [
            (frames[0].transform_vector(&self.mp.a), self.mp.c),
            (self.abduction.a, self.abduction.c),
            (
                frames[1].transform_vector(&self.pip.a),
                frames[1].transform_point(&self.pip.c),
            ),
            (
                frames[2].transform_vector(&self.dip.a),
                frames[2].transform_point(&self.dip.c),
            ),
            (frames[1].transform_vector(&self.twist.a), self.twist.c),
        ];
        let mut jt = [[0.0; 6]; 5];
        for (col, (a, p)) in jt.iter_mut().zip(&axes) {
            let v = a.cross(&(x - p));
            *col = [v.x, v.y, v.z, w * a.x, w * a.y, w * a.z];
        }
        let dot = |a: &[f64; 6], b: &[f64; 6]| {
            a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
        };
        let mut h = SMatrix::<f64, 5, 5>::zeros();
        let mut g = SVector::<f64, 5>::zeros();
        for i in 0..5 {
            for k in 0..=i {
                let v = dot(&jt[i], &jt[k]);
                h[(i, k)] = v;
                h[(k, i)] = v;
            }
            g[i] = dot(&jt[i], r);
        }
        (h, g)
    }

    /// Levenberg-Marquardt (damped Gauss-Newton) over the chain's angles, inside the limits (METHODS §9).
    fn refine(
        &self,
        q0: Q,
        motion: &Pose,
        expected: Option<Q>,
        level: Option<f64>,
    ) -> (Q, f64, usize, [Pose; 4]) {
        // The twist's prior is absolute (about none); the others' the expected angles.
        let prior = level.map(|_| {
            let mut p = expected.unwrap_or(q0);
            if expected.is_none() {
                p[..4].copy_from_slice(&q0[..4]);
            }
            p[4] = 0.0;
            p
        });
        let limits = self.options.limits.to_array();
        let mut q = q0;
        for (qi, lim) in q.iter_mut().zip(&limits) {
            *qi = lim.clamp(*qi);
        }
        let mut frames = self.forward(&q);
        let mut r = self.residual(&frames, motion);
        let mut iterations = 0;
        let mut damping = self.options.damping_mm2;
        // The priors' weights, mm² per rad²: the data's misfit level over each sd.
        let mu: [f64; 5] = level.map_or([0.0; 5], |level| {
            let (a, t) = (
                (level / self.options.angle_sd_rad).powi(2),
                (level / self.options.twist_sd_rad).powi(2),
            );
            [a, a, a, a, t]
        });
        let mut normal = self.normal_equations(&frames, &r);
        for _ in 0..self.options.max_iterations {
            iterations += 1;
            let (mut h, mut g) = normal;
            let lambda = damping * (1.0 + h.trace());
            for i in 0..5 {
                h[(i, i)] += lambda + mu[i];
                if let Some(p) = prior {
                    g[i] += mu[i] * (q[i] - p[i]);
                }
            }
            let Some(step) = solve_spd(&h, &g) else {
                break;
            };
            let mut next = q;
            for i in 0..5 {
                next[i] = limits[i].clamp(q[i] + step[i]);
            }
            let next_frames = self.forward(&next);
            let next_r = self.residual(&next_frames, motion);
            let objective = |q: &Q, r: &[f64; 6]| {
                let pull = prior.map_or(0.0, |p| {
                    (0..5).map(|i| mu[i] * (q[i] - p[i]).powi(2)).sum::<f64>()
                });
                r.iter().map(|x| x * x).sum::<f64>() + pull
            };
            if objective(&next, &next_r) > objective(&q, &r) * (1.0 + 1e-12) {
                // Levenberg-Marquardt: a step that does not pay is retried shorter
                // and turned towards the gradient (near the straight finger the chain
                // is singular and the Gauss-Newton step overshoots).
                damping *= 10.0;
                continue;
            }
            let moved = (0..5).map(|i| (next[i] - q[i]).abs()).fold(0.0, f64::max);
            q = next;
            frames = next_frames;
            r = next_r;
            damping = (damping * 0.1).max(self.options.damping_mm2);
            // Gauss-Newton converges quadratically: after a step of 10 µrad (under half
            // a micrometre at the fingertip) what is left is far below any figure
            // reported.
            if moved < 1e-5 {
                break;
            }
            normal = self.normal_equations(&frames, &r);
        }
        (q, norm6(&r), iterations, frames)
    }
}

/// `x` with `h x = −g` for a symmetric positive definite `h`, by Cholesky; `None`
/// when `h` is not positive definite. Written out for 5×5: the generic
/// decomposition costs a sixth of a frame.
// Index loops are the triangular solves as written in every textbook.
#[allow(clippy::needless_range_loop)]
fn solve_spd(h: &SMatrix<f64, 5, 5>, g: &SVector<f64, 5>) -> Option<[f64; 5]> {
    let mut l = [[0.0f64; 5]; 5];
    for i in 0..5 {
        for j in 0..=i {
            let mut sum = h[(i, j)];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                // NaN is not positive either.
                if sum.is_nan() || sum <= 0.0 {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 5];
    for i in 0..5 {
        let mut sum = -g[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = [0.0f64; 5];
    for i in (0..5).rev() {
        let mut sum = y[i];
        for k in i + 1..5 {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    Some(x)
}

fn norm6(r: &[f64; 6]) -> f64 {
    r.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl InverseKinematics for UserAxisChain {
    fn method(&self) -> IkMethod {
        IkMethod::UserAxis
    }

    fn solve(
        &self,
        dorsum: &Pose,
        distal: &Pose,
        previous: Option<&IkSolution>,
    ) -> Result<IkSolution, IkError> {
        check_pose("dorsum", dorsum)?;
        check_pose("distal", distal)?;
        let l2 = self.proximal_mm;
        let mp = dorsum.transform_point(&self.mp_in_dorsum);
        let dip = distal.transform_point(&self.dip_in_distal);
        let tip = distal.transform_point(&self.tip_in_distal);

        // Circle meets sphere, in the distal receiver's frame.
        let m = distal.inverse_transform_point(&mp);
        let w = self.circle_centre - m;
        let (e1, e2) = (self.circle_e1, self.circle_e2);
        let a = 2.0 * e1.dot(&w);
        let b = 2.0 * e2.dot(&w);
        let c = l2 * l2 - w.norm_squared() - e1.norm_squared();
        let amplitude = a.hypot(b);
        if amplitude < 1e-9 {
            return Err(IkError::Degenerate {
                what: "the MP centre lies on the DIP axis",
                value_mm: (w - e1.normalize() * e1.normalize().dot(&w)).norm(),
            });
        }
        let phase = b.atan2(a);
        let ratio = c / amplitude;
        let roots: [f64; 2] = if ratio.abs() <= 1.0 {
            let spread = ratio.acos();
            [phase + spread, phase - spread]
        } else if ratio > 1.0 {
            [phase, phase]
        } else {
            [phase + std::f64::consts::PI; 2]
        };
        let circle = |theta: f64| {
            let (s, co) = theta.sin_cos();
            self.circle_centre + e1 * co + e2 * s
        };

        // The distal receiver's motion since the reference, in the dorsum's
        // reference coordinates: the chain's target.
        let dorsum_motion = *dorsum * self.dorsum_ref.inverse();
        let motion = dorsum_motion.inverse() * *distal * self.distal_ref_inv;
        let prior = previous
            .map(|p| p.angles.to_array())
            .filter(|p| p.iter().all(|x| x.is_finite()));
        let limits = self.options.limits.to_array();
        let candidates = roots.map(|theta| {
            let theta = wrap_half_open(theta);
            let pip_w = distal.transform_point(&circle(theta));
            let q = self.implied_angles(
                &dorsum_motion.inverse_transform_point(&pip_w),
                &motion,
                theta,
            );
            let outside: f64 = q.iter().zip(&limits).map(|(x, l)| l.violation(*x)).sum();
            // With an expected solution, the root nearest it in PIP and DIP (continuity);
            // without, the thesis's decision in joint terms: PIP and DIP bent opposite
            // ways is the mirror of the triangle (figure 5.2).
            // The MP twist is smooth: a root whose twist jumps is the mirror, made to fit
            // by turning the proximal phalanx about itself.
            let prior_cost = prior.map_or_else(
                || (-q[2] * q[3]).max(0.0),
                |p| (q[2] - p[2]).powi(2) + (q[3] - p[3]).powi(2),
            ) / self.options.continuity_sd_rad.powi(2)
                + (q[4] / self.options.root_twist_sd_rad).powi(2);
            let cost = 1e4 * outside + prior_cost;
            let inconsistency = self.inconsistency(
                &dorsum_motion.inverse_transform_point(&pip_w),
                &motion,
                theta,
            );
            Candidate {
                inconsistency,
                pip_w,
                q,
                cost: if cost.is_finite() {
                    cost
                } else {
                    f64::INFINITY
                },
            }
        });
        // The rigid proximal phalanx decides (the fingertip receiver's orientation
        // that the circle ignores); where it cannot (a planar finger fits both roots,
        // or noise hides the difference), the prior does.
        // The inconsistency's noise scale: measured on the frames before (the kept
        // roots' running RMS), the configured figure until there are any.
        let measured_level = previous
            .and_then(|p| p.consistency_level)
            .filter(|x| x.is_finite());
        let measured = measured_level.is_some();
        let level = measured_level.unwrap_or(self.options.consistency_sd);
        let sd = level.max(1e-12);
        let score = |c: &Candidate| (c.inconsistency / sd).powi(2) + c.cost;
        let pick_second = score(&candidates[1]) < score(&candidates[0]);
        let chosen = candidates[usize::from(pick_second)];
        let residual_level = previous
            .and_then(|p| p.residual_level_mm)
            .filter(|x| x.is_finite());
        let (q, residual_mm, mut iterations, chain) =
            self.refine(chosen.q, &motion, prior, residual_level);
        let chain_pip = dorsum_motion.transform_point(&chain[1].transform_point(&self.pip_ref));
        iterations = iterations.max(1);
        let miss_mm = ((chosen.pip_w - mp).norm() - l2).abs();
        if !(residual_mm.is_finite() && q.iter().all(|x| x.is_finite())) {
            return Err(IkError::Degenerate {
                what: "the chain refinement did not converge",
                value_mm: residual_mm,
            });
        }
        let pip = if self.options.refine_pip {
            chain_pip
        } else {
            chosen.pip_w
        };
        // ratio < −1: even the circle's nearest point is farther from the MP than `l2`.
        let posture = if ratio < -1.0 {
            Posture::Stretched
        } else if q[2] >= 0.0 {
            Posture::Flexion
        } else {
            Posture::OverExtension
        };
        Ok(IkSolution {
            joints: JointPositions { mp, pip, dip, tip },
            angles: ChainAngles::from_array(q),
            posture,
            miss_mm,
            residual_mm,
            iterations,
            // A first frame starts the level from its own root (one sample) rather
            // than the configured figure, which would linger for many frames.
            consistency_level: Some(if measured {
                let a = self.options.consistency_memory;
                ((1.0 - a) * level * level + a * chosen.inconsistency.powi(2)).sqrt()
            } else {
                chosen.inconsistency
            }),
            residual_level_mm: Some(residual_level.map_or(residual_mm, |level| {
                let a = self.options.residual_memory;
                ((1.0 - a) * level * level + a * residual_mm * residual_mm).sqrt()
            })),
        })
    }
}
