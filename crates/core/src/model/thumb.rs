//! The thumb's CMC in its chain's build (METHODS §17): the `mp` slot of the thumb's
//! chain is the two-axis fit of the metacarpal receiver's motion relative to the
//! dorsum over the thumb's motions, in place of the finger's SCoRE and SARA over the
//! grasp (the CMC moves only a little in a thumb's grasp, and its flexion axis does
//! not cross the thumb's sagittal plane).

use super::cmc::{CmcError, CmcHints, CmcModel, CmcOptions, fit_cmc};
use super::joint_fit::JointEstimate;
use super::{AxisMethod, JointQuality, PerReceiver};
use crate::joint::relative_rotation;
use crate::math::Vector3;
use crate::pose::{Pose, rotation_vector};
use crate::sample::{Frame, Hand, Station};

/// The thumb's `mp` slot in a chain build: the recordings its CMC's two-axis fit
/// reads and the fit's settings.
#[derive(Debug, Clone)]
pub(crate) struct ThumbCmc<'a> {
    /// Every thumb motion whose frames feed the fit (circumduction, opposition, grasp).
    pub(crate) recordings: Vec<&'a [Frame]>,
    /// The motions that flex the CMC from the reference posture (opposition, grasp):
    /// their mean turn gives the flexion axis its sign.
    pub(crate) flexing: Vec<&'a [Frame]>,
    /// The fit's settings.
    pub(crate) options: CmcOptions,
}

/// The CMC's two-axis fit ([`fit_cmc`]) over `thumb`'s recordings: the metacarpal
/// receiver (`stations.1`) in the dorsum receiver's frame (`stations.0`), the
/// reference posture's mean poses `refs`; `bone` the metacarpal's direction at the
/// reference (world), from the `cmc` towards the `mp` landmark.
pub(super) fn fit_thumb_cmc(
    thumb: &ThumbCmc<'_>,
    stations: (Station, Station),
    refs: &PerReceiver<Pose>,
    bone: &Vector3,
    hand: Hand,
) -> Result<CmcModel, CmcError> {
    let relative = |f: &Frame| -> Option<Pose> {
        let (d, m) = (f.pose(stations.0)?, f.pose(stations.1)?);
        Some(m.relative_to(d))
    };
    let motions: Vec<Pose> = thumb
        .recordings
        .iter()
        .flat_map(|frames| frames.iter().filter_map(relative))
        .collect();
    // The flexion hint: the mean turn of the metacarpal since the reference posture,
    // dorsum frame, over the motions that flex the CMC. Only its sign along the fitted
    // flexion axis is used (`CmcHints::flexion_in_dorsum`).
    let rel_ref = relative_rotation(&refs.dorsum, &refs.proximal);
    let flexion: Vector3 = thumb
        .flexing
        .iter()
        .flat_map(|frames| frames.iter())
        .filter_map(|f| {
            let (d, m) = (f.pose(stations.0)?, f.pose(stations.1)?);
            Some(rotation_vector(
                &(relative_rotation(d, m) * rel_ref.inverse()),
            ))
        })
        .sum();
    let hints = CmcHints {
        flexion_in_dorsum: flexion,
        bone_in_dorsum: refs.dorsum.inverse_transform_vector(bone),
        hand,
    };
    let reference = refs.proximal.relative_to(&refs.dorsum);
    fit_cmc(&motions, &reference, &hints, &thumb.options)
}

/// The `mp` slot's joint estimate from the CMC: the centre the midpoint of the common
/// perpendicular, the axis the flexion axis, both in the dorsum receiver's frame. Its
/// quality carries what applies of the fit: the flexion range, the metacarpal
/// receiver's misfit as the residual, the flexion axis as the `sara_axis`; no grasp
/// cycles or SCoRE singular values (the fit's own figures are `cmc.quality`).
pub(super) fn cmc_estimate(cmc: &CmcModel, refs: &PerReceiver<Pose>) -> JointEstimate {
    let axis = cmc.flexion_in_dorsum.direction;
    JointEstimate {
        drift: None,
        angle_frame: (relative_rotation(&refs.dorsum, &refs.proximal), axis),
        point_in_parent: cmc.centre_in_dorsum_mm,
        line_in_parent: axis,
        axis_in_parent: axis,
        quality: JointQuality {
            cycles: Vec::new(),
            range_deg: cmc.quality.flexion_range_deg,
            score_residual_rms_mm: cmc.quality.position_rms_mm,
            singular_values: [0.0; 6],
            sara_axis: refs.dorsum.transform_vector(&axis),
            thesis_axis: None,
            thesis_axis_error: None,
            sara_thesis_angle_deg: None,
            axis_method_used: AxisMethod::Sara,
            cycle_centre_to_sara_axis_mm: Vec::new(),
            cycle_centre_to_thesis_axis_mm: None,
            cycle_residual_rms_mm: Vec::new(),
            tilt_from_plane_normal_deg: 0.0,
            drift: None,
            residual_noise_floor_mm: None,
            reference_axis_from_hinge_deg: None,
        },
    }
}
