//! Hinges: the pose that turns a body about a fixed axis.

use nalgebra::Unit;
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_synth::rotation_about;

/// The pose of a rotation by `angle_rad` about the axis through `centre` along
/// `axis` (any length but zero): `p ↦ c + R (p − c)`, positive by the right-hand
/// rule about `axis`. A joint's flexion is this with its axis and centre.
pub fn about(centre: &Point3, axis: &Vector3, angle_rad: f64) -> Pose {
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(*axis), angle_rad);
    rotation_about(centre, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_centre_stays_and_a_point_turns_about_the_axis() {
        let c = Point3::new(10.0, -5.0, 2.0);
        let hinge = about(
            &c,
            &Vector3::new(0.0, 0.0, 3.0),
            std::f64::consts::FRAC_PI_2,
        );
        assert!((hinge.transform_point(&c) - c).norm() < 1e-12);
        // A point 1 mm along +x from the centre goes to +y, right-handed about +z.
        let p = hinge.transform_point(&(c + Vector3::x()));
        assert!((p - (c + Vector3::y())).norm() < 1e-12, "{p}");
    }
}
