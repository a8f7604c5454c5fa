//! The sagittal plane (thesis 4-1-3, METHODS §7): the plane through the four landmarks'
//! line and the world vertical, its normal oriented like the flexion axes, and the joint
//! centres at the reference posture where each joint's axis crosses it.

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::joint_fit::JointEstimate;
use super::{ModelError, SagittalPlane};
use crate::capture::JointAxes;
use crate::joint::{LineFit, fit_line};
use crate::math::{Point3, Vector3};
use crate::pose::Pose;
use crate::sample::Joint;

/// The sagittal plane through the landmarks and the world vertical (METHODS §7).
pub(super) fn sagittal_plane(landmarks: &[Point3; 4]) -> Result<SagittalPlane, ModelError> {
    let Some(LineFit {
        point,
        direction: dir,
        along_rms_mm: along,
        across_rms_mm: across,
    }) = fit_line(landmarks)
    else {
        return Err(ModelError::PlaneUndefined {
            angle_from_vertical_deg: 0.0,
            spread_mm: 0.0,
        });
    };
    // From the fingertip towards the MP.
    let towards_mp = landmarks[0] - landmarks[3];
    let dir = if dir.dot(&towards_mp) < 0.0 {
        -dir
    } else {
        dir
    };
    let normal = dir.cross(&Vector3::z());
    let angle_from_vertical_deg = dir.angle(&Vector3::z()).to_degrees();
    if !(along > 1.0) || !(normal.norm() > 0.1) {
        return Err(ModelError::PlaneUndefined {
            angle_from_vertical_deg,
            spread_mm: along,
        });
    }
    Ok(SagittalPlane {
        point,
        normal: normal.normalize(),
        line_direction: dir,
        line_rms_mm: across,
    })
}

/// Turns the plane's normal to the side of the flexion axes (their sum), so that a
/// positive rotation about it is flexion, as about each joint's axis.
pub(super) fn orient_like_flexion(plane: &mut SagittalPlane, axes: &JointAxes) {
    if plane.normal.dot(&(axes.mp + axes.pip + axes.dip)) < 0.0 {
        plane.normal = -plane.normal;
    }
}

/// A joint's centre at the reference posture (4-1-3): where the line along which its
/// centre is undetermined (the axis, or the drifting-offset solve's undetermined
/// direction) crosses the sagittal plane. An axis within 60° of the plane does not cross
/// it well: [`ModelError::AxisInPlane`].
pub(super) fn centre_on_plane(
    plane: &SagittalPlane,
    joint: Joint,
    estimate: &JointEstimate,
    parent: &Pose,
) -> Result<Point3, ModelError> {
    let p0 = parent.transform_point(&estimate.point_in_parent);
    let a = parent.rotation * estimate.line_in_parent;
    let cos = a.dot(&plane.normal);
    if cos.abs() < 0.5 {
        return Err(ModelError::AxisInPlane {
            joint,
            angle_deg: cos.abs().acos().to_degrees(),
        });
    }
    Ok(p0 + a * ((plane.point - p0).dot(&plane.normal) / cos))
}

/// A point's distance from the plane, mm.
pub(super) fn distance_from_plane(plane: &SagittalPlane, p: &Point3) -> f64 {
    (p - plane.point).dot(&plane.normal).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_horizontal_finger_has_a_horizontal_normal_and_a_vertical_finger_none() {
        // Landmarks along world x (tip at +x, MP at 0): the line runs towards −x, the
        // normal is (−x) × z = +y.
        let lm = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(40.0, 0.1, 0.0),
            Point3::new(65.0, -0.1, 0.0),
            Point3::new(85.0, 0.0, 0.0),
        ];
        let plane = sagittal_plane(&lm).unwrap();
        assert!((plane.line_direction - -Vector3::x()).norm() < 1e-3);
        assert!((plane.normal - Vector3::y()).norm() < 1e-3);
        let vertical = lm.map(|p| Point3::new(0.0, 0.0, p.x));
        assert!(matches!(
            sagittal_plane(&vertical),
            Err(ModelError::PlaneUndefined { .. })
        ));
    }
}
