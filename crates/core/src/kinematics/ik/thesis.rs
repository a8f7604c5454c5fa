//! Algorithm 5.1 of the thesis (5-1), with the corrected law of cosines (METHODS §9).

use super::{
    ChainAngles, IkError, IkMethod, IkSolution, InverseKinematics, Posture, check_length,
    check_point, check_pose, check_unit, rotate,
};
use crate::capture::JointPositions;
use crate::math::{Point3, Vector3};
use crate::model::FingerModel;
use crate::pose::Pose;

/// The thesis's triangulation IK (thesis 5-1, algorithm 5.1), on axes orthogonal to
/// the bones.
///
/// Per frame: `p_mp = t_D + R_D v_drm`, `p_dip = t_T + R_T v_trd`, `d = |p_mp − p_dip|`.
/// The angle `β` at the DIP of the triangle MP-PIP-DIP follows from the law of
/// cosines `cos β = (l1² + d² − l2²) / (2 l1 d)` (the thesis prints a typo there);
/// `α` is the angle between DIP→tip and DIP→MP; the middle phalanx is DIP→tip
/// rotated by `θ = ±(α + β)` about the fingertip receiver's `y` axis, the sign
/// chosen by whether `(DIP→tip) × (DIP→MP)` points along `y` (flexion) or against
/// it (over-extension). When `d ≥ l1 + l2` no triangle exists: the finger is
/// stretched and the PIP is put on the segment DIP→MP, `l1` from the DIP (for a
/// straight finger this is the thesis's `θ = 180°`).
///
/// `y` is the distal segment frame's `y` axis (METHODS §2: the sagittal plane's
/// normal, orthogonal to the bone), taken from the model's `segment_in_receiver`,
/// so the method is the thesis's whichever axes the model holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ThesisTriangulation {
    /// `v_drm`: the MP centre in the dorsum receiver's frame.
    mp_in_dorsum: Point3,
    /// `v_trd`: the DIP centre in the distal receiver's frame.
    dip_in_distal: Point3,
    /// The fingertip in the distal receiver's frame.
    tip_in_distal: Point3,
    /// The distal segment's `y` axis in the distal receiver's frame, oriented so that
    /// positive rotation is flexion.
    y_in_distal: Vector3,
    /// `l1`: middle phalanx.
    middle_mm: f64,
    /// `l2`: proximal phalanx.
    proximal_mm: f64,
}

impl ThesisTriangulation {
    /// Prepares the method for a model (its centres, tip, lengths and the distal
    /// segment frame).
    ///
    /// [`solver`](super::solver) has an example that runs both methods against the truth.
    pub fn new(model: &FingerModel) -> Result<Self, IkError> {
        let y_seg = model.segment_in_receiver.distal * Vector3::y();
        let mut y_in_distal = check_unit("the distal segment frame's y axis", &y_seg)?;
        // The segment frame's y is the sagittal normal up to its sign (left and right
        // hands differ); the model's DIP axis says which way flexion turns.
        if y_in_distal.dot(&model.joints.dip.axis_in_child) < 0.0 {
            y_in_distal = -y_in_distal;
        }
        Ok(Self {
            mp_in_dorsum: check_point("the MP centre", &model.joints.mp.centre_in_parent_mm)?,
            dip_in_distal: check_point("the DIP centre", &model.joints.dip.centre_in_child_mm)?,
            tip_in_distal: check_point("the fingertip", &model.tip_in_distal_mm)?,
            y_in_distal,
            middle_mm: check_length("the middle phalanx length", model.lengths_mm.middle)?,
            proximal_mm: check_length("the proximal phalanx length", model.lengths_mm.proximal)?,
        })
    }
}

impl InverseKinematics for ThesisTriangulation {
    fn method(&self) -> IkMethod {
        IkMethod::Thesis
    }

    fn solve(
        &self,
        dorsum: &Pose,
        distal: &Pose,
        _previous: Option<&IkSolution>,
    ) -> Result<IkSolution, IkError> {
        check_pose("dorsum", dorsum)?;
        check_pose("distal", distal)?;
        let (l1, l2) = (self.middle_mm, self.proximal_mm);
        let mp = dorsum.transform_point(&self.mp_in_dorsum);
        let dip = distal.transform_point(&self.dip_in_distal);
        let tip = distal.transform_point(&self.tip_in_distal);
        let y = distal.transform_vector(&self.y_in_distal);
        let v_dt = tip - dip;
        let v_dm = mp - dip;
        let d = v_dm.norm();
        let dt = v_dt.norm();
        if d < 1e-9 {
            return Err(IkError::Degenerate {
                what: "the MP and DIP centres coincide",
                value_mm: d,
            });
        }
        if dt < 1e-9 {
            return Err(IkError::Degenerate {
                what: "the DIP centre and the fingertip coincide",
                value_mm: dt,
            });
        }
        let n_dm = v_dm / d;
        let n_dt = v_dt / dt;
        // The method assumes the MP lies in the plane through the DIP normal to `y`;
        // how far it is off is this method's own quality figure.
        let out_of_plane_mm = v_dm.dot(&y).abs();
        let alpha = n_dt.dot(&n_dm).clamp(-1.0, 1.0).acos();

        let (n_dp, posture, miss_mm) = if d >= l1 + l2 {
            (n_dm, Posture::Stretched, d - (l1 + l2))
        } else {
            let cos_beta = (l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d);
            // A DIP-MP distance shorter than |l1 − l2| cannot close the triangle either;
            // clamping folds the PIP flat and the miss reports it.
            let miss = ((l2 - l1).abs() - d).max(0.0);
            let beta = cos_beta.clamp(-1.0, 1.0).acos();
            let v_co = v_dt.cross(&v_dm);
            let (theta, posture) = if v_co.dot(&y) >= 0.0 {
                (alpha + beta, Posture::Flexion)
            } else {
                (-(alpha + beta), Posture::OverExtension)
            };
            (rotate(&y, theta, &n_dt), posture, miss)
        };
        let pip = dip + n_dp * l1;

        // The thesis's angles in its own terms: the PIP angle is the turn from the
        // proximal to the middle bone, the DIP angle that from the middle to the distal.
        let prox = pip - mp;
        let mid = dip - pip;
        let pip_rad = signed_angle(&prox, &mid, &y);
        let dip_rad = signed_angle(&mid, &v_dt, &y);
        Ok(IkSolution {
            joints: JointPositions { mp, pip, dip, tip },
            angles: ChainAngles {
                mp_flexion_rad: 0.0,
                mp_abduction_rad: 0.0,
                pip_rad,
                dip_rad,
                mp_twist_rad: 0.0,
            },
            posture,
            miss_mm,
            residual_mm: out_of_plane_mm.hypot(miss_mm),
            iterations: 0,
            consistency_level: None,
            residual_level_mm: None,
        })
    }
}

/// The signed angle from `a` to `b` about `axis` (exact when both are normal to it).
pub(crate) fn signed_angle(a: &Vector3, b: &Vector3, axis: &Vector3) -> f64 {
    a.cross(b).dot(axis).atan2(a.dot(b))
}
