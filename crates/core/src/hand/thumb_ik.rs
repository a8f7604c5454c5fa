//! The thumb's two-receiver IK (METHODS §18): the chain CMC (two axes), MP, IP from
//! the dorsum and the thumbnail receiver.
//!
//! In the dorsum's frame at the reference posture the chain is a product of
//! rotations about four lines, `P(q) = L₁(q₁) L₂(q₂) L₃(q₃) L₄(q₄)`: the CMC's
//! flexion axis (fixed in the dorsum), its abduction axis (fixed in the metacarpal,
//! placed at the reference), the MP and the IP axes at the reference. The thumbnail
//! receiver's motion since the reference, seen from the dorsum, is `P(q)`; the four
//! angles are the least-squares fit of the IP centre's position and the receiver's
//! orientation (weighted in mm per radian), by Levenberg-Marquardt from the expected
//! angles (the previous frames') or from the reference.

use super::DigitModel;
use crate::kinematics::ik::{
    ChainAngles, IkError, IkMethod, IkSolution, InverseKinematics, Posture,
};
use crate::math::{Point3, Rotation3, Vector3};
use crate::pose::{Pose, rotation_vector};
use nalgebra::{SMatrix, SVector, Unit};

/// A rotation about a line.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Line {
    a: Vector3,
    c: Point3,
}

impl Line {
    fn pose(&self, angle: f64) -> Pose {
        let r = Rotation3::from_axis_angle(&Unit::new_unchecked(self.a), angle);
        Pose::new(r, self.c.coords - r * self.c.coords)
    }
}

/// The thumb's chain IK; built from a thumb's [`DigitModel`].
#[derive(Debug, Clone, PartialEq)]
pub struct ThumbChain {
    dorsum_ref: Pose,
    distal_ref_inv: Pose,
    /// CMC flexion, CMC abduction, MP, IP: world frame at the reference.
    lines: [Line; 4],
    /// The CMC's common-perpendicular feet at the reference, world (on the flexion
    /// axis; on the abduction axis).
    cmc_feet: [Point3; 2],
    mp_ref: Point3,
    ip_ref: Point3,
    ip_in_distal: Point3,
    tip_in_distal: Point3,
    weight_mm_per_rad: f64,
    max_iterations: usize,
}

/// The orientation weight of the thumb chain's least squares, mm per radian: the
/// finger chain's (`ChainOptions::orientation_weight_mm_per_rad`), for the same
/// reason (the two receivers on rigid places, their orientations known to 0.05°).
const WEIGHT_MM_PER_RAD: f64 = 160.0;

/// A misfit beyond which a frame is solved from the reference as well as from the
/// expected angles, mm: several times what the soft-tissue artefact and the
/// tracker's error leave on a good start.
const RESTART_MM: f64 = 3.0;

fn finite(what: &'static str, v: &[f64]) -> Result<(), IkError> {
    match v.iter().find(|x| !x.is_finite()) {
        None => Ok(()),
        // The value that is not finite is the one reported.
        Some(&value) => Err(IkError::InvalidModel { what, value }),
    }
}

fn unit(what: &'static str, v: &Vector3) -> Result<Vector3, IkError> {
    let n = v.norm();
    if n.is_finite() && n > 1e-9 {
        Ok(v / n)
    } else {
        Err(IkError::InvalidModel { what, value: n })
    }
}

impl ThumbChain {
    /// Prepares the IK of a thumb model (its chain and its CMC).
    pub fn new(model: &DigitModel) -> Result<Self, IkError> {
        let cmc = model.cmc.as_ref().ok_or(IkError::MissingModelPart {
            what: "the thumb's CMC",
        })?;
        let chain = &model.chain;
        let d = chain.reference_receivers.dorsum;
        let distal = chain.reference_receivers.distal;
        let flex = &cmc.flexion_in_dorsum;
        let abd = cmc.abduction_in_dorsum();
        let l1 = Line {
            a: unit("the CMC flexion axis", &d.transform_vector(&flex.direction))?,
            c: d.transform_point(&flex.point_mm),
        };
        let l2 = Line {
            a: unit(
                "the CMC abduction axis",
                &d.transform_vector(&abd.direction),
            )?,
            c: d.transform_point(&abd.point_mm),
        };
        let l3 = Line {
            a: unit("the thumb MP axis", &chain.axes.pip)?,
            c: chain.reference.pip,
        };
        let l4 = Line {
            a: unit("the thumb IP axis", &chain.axes.dip)?,
            c: chain.reference.dip,
        };
        for l in [&l1, &l2, &l3, &l4] {
            finite("a thumb axis's point", l.c.coords.as_slice())?;
        }
        let ip_in_distal = chain.joints.dip.centre_in_child_mm;
        let tip_in_distal = chain.tip_in_distal_mm;
        finite("the thumb IP centre", ip_in_distal.coords.as_slice())?;
        finite("the thumb tip", tip_in_distal.coords.as_slice())?;
        Ok(Self {
            dorsum_ref: d,
            distal_ref_inv: distal.inverse(),
            lines: [l1, l2, l3, l4],
            cmc_feet: [l1.c, l2.c],
            mp_ref: chain.reference.pip,
            ip_ref: distal.transform_point(&ip_in_distal),
            ip_in_distal,
            tip_in_distal,
            weight_mm_per_rad: WEIGHT_MM_PER_RAD,
            max_iterations: 12,
        })
    }

    /// The chain's pose and each line's current place (direction, point).
    fn forward(&self, q: &[f64; 4]) -> (Pose, [Line; 4]) {
        let mut p = Pose::identity();
        let mut moved = self.lines;
        for (k, line) in self.lines.iter().enumerate() {
            moved[k] = Line {
                a: p.rotation * line.a,
                c: p.transform_point(&line.c),
            };
            p = p * line.pose(q[k]);
        }
        (p, moved)
    }

    /// `[IP position misfit (3); weight · orientation misfit (3)]` and its Jacobian.
    fn misfit(&self, q: &[f64; 4], target: &Pose) -> (SVector<f64, 6>, SMatrix<f64, 6, 4>) {
        let (p, lines) = self.forward(q);
        let x = p.transform_point(&self.ip_ref);
        let xt = target.transform_point(&self.ip_ref);
        let dx = xt - x;
        let rot =
            rotation_vector(&(target.rotation * p.rotation.inverse())) * self.weight_mm_per_rad;
        let r = SVector::<f64, 6>::new(dx.x, dx.y, dx.z, rot.x, rot.y, rot.z);
        let mut j = SMatrix::<f64, 6, 4>::zeros();
        for (k, l) in lines.iter().enumerate() {
            let v = l.a.cross(&(x - l.c));
            let w = l.a * self.weight_mm_per_rad;
            // r decreases as the chain moves towards the target: ∂r/∂q = −(v; w).
            j.set_column(k, &-SVector::<f64, 6>::new(v.x, v.y, v.z, w.x, w.y, w.z));
        }
        (r, j)
    }

    /// The angles fitted to the thumbnail receiver's motion since the reference
    /// (dorsum frame at the reference), from `start`; with the misfit's norm and the
    /// iterations taken.
    fn refine(&self, start: [f64; 4], target: &Pose) -> ([f64; 4], f64, usize) {
        let mut q = start;
        let (mut r, mut j) = self.misfit(&q, target);
        let mut cost = r.norm_squared();
        let mut mu = 1e-6;
        let mut iterations = 0;
        for _ in 0..self.max_iterations {
            iterations += 1;
            let mut a = j.transpose() * j;
            for k in 0..4 {
                a[(k, k)] += mu * (1.0 + a[(k, k)]);
            }
            let Some(chol) = a.cholesky() else {
                mu *= 10.0;
                continue;
            };
            let step = -chol.solve(&(j.transpose() * r));
            let trial = [0, 1, 2, 3].map(|k| q[k] + step[k]);
            let (rt, jt) = self.misfit(&trial, target);
            let ct = rt.norm_squared();
            if ct <= cost {
                q = trial;
                r = rt;
                j = jt;
                let done = step.norm() < 1e-10 || cost - ct < 1e-14 * (1.0 + cost);
                cost = ct;
                mu = (mu * 0.1).max(1e-9);
                if done {
                    break;
                }
            } else {
                mu *= 10.0;
            }
        }
        (q, cost.sqrt(), iterations)
    }

    /// The joints at angles `q` for a dorsum pose and the thumbnail receiver (world).
    fn joints(&self, q: &[f64; 4], dorsum_motion: &Pose, distal: &Pose) -> [Point3; 4] {
        let l1 = self.lines[0].pose(q[0]);
        let l12 = l1 * self.lines[1].pose(q[1]);
        let foot2 = l1.transform_point(&self.cmc_feet[1]);
        let cmc = Point3::from((self.cmc_feet[0].coords + foot2.coords) / 2.0);
        [
            dorsum_motion.transform_point(&cmc),
            dorsum_motion.transform_point(&l12.transform_point(&self.mp_ref)),
            distal.transform_point(&self.ip_in_distal),
            distal.transform_point(&self.tip_in_distal),
        ]
    }
}

fn check_pose(receiver: &'static str, pose: &Pose) -> Result<(), IkError> {
    let ok = pose.translation.iter().all(|c| c.is_finite())
        && pose.rotation.matrix().iter().all(|c| c.is_finite());
    if ok {
        Ok(())
    } else {
        Err(IkError::NonFinitePose { receiver })
    }
}

impl InverseKinematics for ThumbChain {
    fn method(&self) -> IkMethod {
        IkMethod::UserAxis
    }

    /// The joints in the finger's slots: `mp` the CMC, `pip` the MP, `dip` the IP;
    /// the angles likewise (`mp_flexion` and `mp_abduction` the CMC's two, `pip` the
    /// MP's, `dip` the IP's, no twist).
    fn solve(
        &self,
        dorsum: &Pose,
        distal: &Pose,
        previous: Option<&IkSolution>,
    ) -> Result<IkSolution, IkError> {
        check_pose("dorsum", dorsum)?;
        check_pose("distal", distal)?;
        let dorsum_motion = *dorsum * self.dorsum_ref.inverse();
        let target = dorsum_motion.inverse() * *distal * self.distal_ref_inv;
        let start = previous.map_or([0.0; 4], |p| {
            let a = p.angles;
            [a.mp_flexion_rad, a.mp_abduction_rad, a.pip_rad, a.dip_rad]
        });
        let (mut q, mut residual, mut iterations) = self.refine(start, &target);
        if previous.is_some() && residual > RESTART_MM {
            // A poor start (a jump, a long gap): try from the reference as well.
            let (q0, r0, i0) = self.refine([0.0; 4], &target);
            iterations += i0;
            if r0 < residual {
                (q, residual) = (q0, r0);
            }
        }
        let [cmc, mp, ip, tip] = self.joints(&q, &dorsum_motion, distal);
        Ok(IkSolution {
            joints: crate::capture::JointPositions {
                mp: cmc,
                pip: mp,
                dip: ip,
                tip,
            },
            angles: ChainAngles {
                mp_flexion_rad: q[0],
                mp_abduction_rad: q[1],
                pip_rad: q[2],
                dip_rad: q[3],
                mp_twist_rad: 0.0,
            },
            posture: Posture::Flexion,
            miss_mm: 0.0,
            residual_mm: residual,
            iterations,
            consistency_level: None,
            residual_level_mm: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A thumb in the world at the reference: CMC axes 4.6 mm apart at 87°, the MP
    /// 46 mm and the IP 78 mm along the bone, the thumbnail receiver beyond it.
    fn chain() -> ThumbChain {
        let a1 = Vector3::new(0.2, 1.0, 0.1).normalize();
        let c1 = Point3::new(0.0, 0.0, 0.0);
        let bone = Vector3::new(1.0, 0.0, 0.2).normalize();
        let a2 = (bone.cross(&a1).normalize() + a1 * 0.05).normalize();
        let c2 = c1 + a1.cross(&a2).normalize() * 4.6;
        let mp = c1 + bone * 46.0;
        let ip = mp + bone * 32.0;
        let a_mp = (a1 + Vector3::new(0.0, 0.0, 0.15)).normalize();
        let a_ip = (a1 + Vector3::new(0.1, 0.0, -0.1)).normalize();
        let distal_ref = Pose::new(
            Rotation3::new(Vector3::new(0.1, 0.2, -0.3)),
            (ip + bone * 12.0 + Vector3::new(0.0, 0.0, 6.0)).coords,
        );
        let dorsum_ref = Pose::new(
            Rotation3::new(Vector3::new(0.0, 0.1, 0.2)),
            Vector3::new(-50.0, 10.0, 8.0),
        );
        ThumbChain {
            dorsum_ref,
            distal_ref_inv: distal_ref.inverse(),
            lines: [
                Line { a: a1, c: c1 },
                Line { a: a2, c: c2 },
                Line { a: a_mp, c: mp },
                Line { a: a_ip, c: ip },
            ],
            cmc_feet: [c1, c2],
            mp_ref: mp,
            ip_ref: ip,
            ip_in_distal: distal_ref.inverse_transform_point(&ip),
            tip_in_distal: distal_ref.inverse_transform_point(&(ip + bone * 20.0)),
            weight_mm_per_rad: WEIGHT_MM_PER_RAD,
            max_iterations: 12,
        }
    }

    #[test]
    fn exact_frames_give_the_chains_angles_and_joints() {
        let ik = chain();
        let distal_ref = ik.distal_ref_inv.inverse();
        let mut previous: Option<IkSolution> = None;
        let mut worst = 0.0f64;
        for i in 0..200 {
            let s = f64::from(i) / 200.0;
            // Circumduction of the CMC, the MP and IP flexing: inside HAND.md's ranges.
            let q = [
                0.5 * (6.0 * s).sin(),
                0.35 * (6.0 * s).cos(),
                0.8 * s,
                1.2 * (3.0 * s).sin().abs(),
            ];
            let dorsum = Pose::new(
                Rotation3::new(Vector3::new(0.3 * s, -0.2, 0.1)),
                Vector3::new(100.0 * s, 20.0, -30.0),
            );
            let dorsum_motion = dorsum * ik.dorsum_ref.inverse();
            let (p, _) = ik.forward(&q);
            let distal = dorsum_motion * p * distal_ref;
            let sol = ik.solve(&dorsum, &distal, previous.as_ref()).unwrap();
            let got = sol.angles;
            let got = [
                got.mp_flexion_rad,
                got.mp_abduction_rad,
                got.pip_rad,
                got.dip_rad,
            ];
            for k in 0..4 {
                worst = worst.max((got[k] - q[k]).abs());
            }
            let truth = ik.joints(&q, &dorsum_motion, &distal);
            let placed = [
                sol.joints.mp,
                sol.joints.pip,
                sol.joints.dip,
                sol.joints.tip,
            ];
            for (a, b) in placed.iter().zip(&truth) {
                assert!((a - b).norm() < 1e-6, "frame {i}: {}", (a - b).norm());
            }
            assert!(sol.residual_mm < 1e-6);
            previous = Some(sol);
        }
        assert!(worst < 1e-8, "{worst}");
    }
}
