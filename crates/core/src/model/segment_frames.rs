//! The segment frames of the advanced calibration (thesis 2-2-3-2, eq. 2.5-2.7,
//! METHODS §2): per segment, `x` along the bone towards its proximal end, `y` the
//! sagittal plane's normal, `z = x × y`; and each one in its receiver's frame, `R_SSeg`.

use super::PerReceiver;
use crate::capture::JointPositions;
use crate::math::{Matrix3, Rotation3, Vector3};
use crate::pose::Pose;

/// The segment frame of the advanced calibration (thesis eq. 2.5-2.7, METHODS §2):
/// `x` along the bone towards its proximal end, `y` the plane normal, `z = x × y`.
pub(super) fn segment_frame(towards_proximal: &Vector3, y: &Vector3) -> Rotation3 {
    let x = (towards_proximal - y * y.dot(towards_proximal))
        .try_normalize(1e-12)
        .unwrap_or_else(|| y.cross(&Vector3::z()).normalize());
    let z = x.cross(y);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, *y, z]))
}

/// The receiver-to-segment rotations `R_SSeg` at the reference posture: the dorsum's
/// frame along the landmark line, each phalanx's along its bone between the joint
/// centres (`reference`), `y` the plane normal, each taken into its receiver's frame.
pub(super) fn segment_in_receiver(
    line_direction: &Vector3,
    y: &Vector3,
    reference: &JointPositions,
    receivers: &PerReceiver<Pose>,
) -> PerReceiver<Rotation3> {
    let seg_world = PerReceiver {
        dorsum: segment_frame(line_direction, y),
        proximal: segment_frame(&(reference.mp - reference.pip), y),
        middle: segment_frame(&(reference.pip - reference.dip), y),
        distal: segment_frame(&(reference.dip - reference.tip), y),
    };
    PerReceiver {
        dorsum: receivers.dorsum.rotation.inverse() * seg_world.dorsum,
        proximal: receivers.proximal.rotation.inverse() * seg_world.proximal,
        middle: receivers.middle.rotation.inverse() * seg_world.middle,
        distal: receivers.distal.rotation.inverse() * seg_world.distal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_frame_is_a_right_handed_rotation_with_y_the_normal() {
        let y = Vector3::new(0.1, 1.0, 0.05).normalize();
        let r = segment_frame(&Vector3::new(-1.0, 0.2, 0.3), &y);
        let m = r.matrix();
        assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-12);
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        assert!((m.column(1) - y).norm() < 1e-12);
        // x is the bone direction with its normal component removed.
        assert!(m.column(0).dot(&Vector3::new(-1.0, 0.2, 0.3)) > 0.0);
    }
}
