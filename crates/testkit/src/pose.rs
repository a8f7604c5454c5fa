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
