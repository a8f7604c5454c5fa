//! Choosing, from a first build's quality figures, between the artefact-aware estimators
//! and the thesis's plain ones, joint by joint (METHODS §5-6).

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{BuildOptions, JointQuality, ModelQuality, PerJoint, SelectionReason};
use crate::sample::Joint;

/// Below this, a residual structure is immaterial whatever the noise, mm.
pub(crate) const IMMATERIAL_RESIDUAL_MM: f64 = 0.02;

/// A skin-mounted receiver cannot slide on its bone by more than the dorsal skin over the
/// joint lengthens: its depth over the joint centre (at most about 10 mm, at the MP)
/// times the angle, i.e. 10 mm per radian, 16 mm per 90°.
pub const MAX_DRIFT_PER_90DEG_MM: f64 = 10.0 * std::f64::consts::FRAC_PI_2;

/// The MP's coupled abduction turns its flexion axis at the reference posture away from
/// the grasp's mean hinge axis by a few degrees (thesis 4-2-2, Fig. 4.14: the MP's
/// adduction in the grasp); beyond this the expansion is fitting something else.
pub const MAX_REFERENCE_AXIS_FROM_HINGE_DEG: f64 = 10.0;

/// Which estimators the data support ([`choose_estimators`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorChoice {
    /// Per joint, whether its centre is the drifting-offset solve.
    pub drift: PerJoint<bool>,
    /// Whether the MP takes its flexion axis at the reference posture.
    pub mp_reference_axis: bool,
    /// Why, one per decision.
    pub reasons: Vec<SelectionReason>,
}

/// Chooses, from a build's quality figures, between the artefact-aware estimators and the
/// thesis's plain ones, joint by joint (the aim: never worse than plain SCoRE +
/// SARA on data harder than our simulator). Nothing here knows which estimator is closer
/// to the truth; it asks whether the data bear the extra model out.
///
/// The drifting-offset centre ([`crate::joint::score_with_drift`]) extrapolates: it finds
/// the centre at the reference posture from how the offset moves over the grasp. That
/// is right when the receivers' offsets really move linearly with the angle (skin
/// sliding) and the rest is white noise; it is wrong, by centimetres, when the residual
/// holds smooth errors the slide model does not describe (the Liberty's systematic
/// error is a smooth function of each receiver's orientation, repeatable cycle after
/// cycle): its extra freedom then fits them and the extrapolation amplifies them. So a
/// joint keeps the drifting-offset centre only when
///
/// 0. the tracker is clean: the stylus pivot's residual is at its own noise floor (the
///    stylus is rigid and its tip fixed, so whatever it holds beyond white noise is the
///    tracker's systematic error, [`PivotFit::systematic_mm`](crate::pivot::PivotFit::systematic_mm)); a Liberty at its
///    published accuracy (0.76 mm, 0.15° RMS) shows it at once, and the same smooth
///    error in the finger's receivers is what the drift would fit;
/// 1. the model is adequate: what its residual holds beyond the white noise (measured
///    from the data, [`residual_noise_floor_mm`](super::residual_noise_floor_mm)), `√(r² − r_noise²)`, is no larger than
///    the noise itself (or [`IMMATERIAL_RESIDUAL_MM`]): the slide model then describes
///    every systematic part of the data;
/// 2. the drift is physically possible: no receiver slides more than
///    [`MAX_DRIFT_PER_90DEG_MM`] per 90°;
/// 3. for the PIP, the DIP kept its drifting-offset centre too (the PIP's solve takes
///    the middle receiver's drift from the DIP's).
///
/// The MP keeps its flexion axis at the reference posture unless it is more than
/// [`MAX_REFERENCE_AXIS_FROM_HINGE_DEG`] from the grasp's hinge axis. After the build,
/// [`build_model_with_drifts`](super::build_model_with_drifts) also falls back to plain SCoRE when a drifting-offset
/// centre puts a bone outside the human range and plain SCoRE does not.
pub fn choose_estimators(quality: &ModelQuality, options: &BuildOptions) -> EstimatorChoice {
    let mut reasons = Vec::new();
    let j = &quality.joints;
    let pivot = &quality.pivot;
    let systematic = pivot.systematic_mm();
    let pivot_noise = pivot.noise_floor_mm.unwrap_or(0.0);
    let device_clean = systematic <= pivot_noise.max(IMMATERIAL_RESIDUAL_MM);
    if options.artefact_drift && !device_clean {
        reasons.push(SelectionReason::TrackerError {
            pivot_rms_mm: pivot.rms_mm,
            systematic_mm: systematic,
            noise_floor_mm: pivot_noise,
        });
    }
    let mut adequate = |joint: Joint, q: &JointQuality| -> bool {
        if !options.artefact_drift {
            return false;
        }
        let Some(d) = q.drift else {
            reasons.push(SelectionReason::NoDriftSolve { joint });
            return false;
        };
        let noise = q.residual_noise_floor_mm.unwrap_or(0.0);
        let beyond = (d.residual_rms_mm.powi(2) - noise * noise).max(0.0).sqrt();
        let slide = d.drift_per_90deg_mm[0].max(d.drift_per_90deg_mm[1]);
        if !(slide <= MAX_DRIFT_PER_90DEG_MM) {
            reasons.push(SelectionReason::SlideBeyondSkin {
                joint,
                slide_mm: slide,
            });
            return false;
        }
        if beyond <= noise.max(IMMATERIAL_RESIDUAL_MM) {
            reasons.push(SelectionReason::DriftAtNoiseFloor {
                joint,
                residual_mm: d.residual_rms_mm,
                noise_floor_mm: noise,
                beyond_mm: beyond,
            });
            true
        } else {
            reasons.push(SelectionReason::DriftSystematic {
                joint,
                residual_mm: d.residual_rms_mm,
                noise_floor_mm: noise,
                beyond_mm: beyond,
            });
            false
        }
    };
    let mp = device_clean && adequate(Joint::Mp, &j.mp);
    let dip = device_clean && adequate(Joint::Dip, &j.dip);
    let mut pip = device_clean && adequate(Joint::Pip, &j.pip);
    if pip && !dip {
        reasons.push(SelectionReason::PipWithoutDip);
        pip = false;
    }
    let mp_reference_axis = options.mp_reference_axis
        && match j.mp.reference_axis_from_hinge_deg {
            Some(a) if a <= MAX_REFERENCE_AXIS_FROM_HINGE_DEG => {
                reasons.push(SelectionReason::MpReferenceAxis { from_hinge_deg: a });
                true
            }
            Some(a) => {
                reasons.push(SelectionReason::MpReferenceAxisTooFar { from_hinge_deg: a });
                false
            }
            None => {
                reasons.push(SelectionReason::MpReferenceAxisUndefined);
                false
            }
        };
    EstimatorChoice {
        drift: PerJoint { mp, pip, dip },
        mp_reference_axis,
        reasons,
    }
}
