//! Receiver poses: a rotation and a translation in millimetres (thesis 2-2-2, METHODS §1).
//!
//! A point `q_S` fixed to a sensor is at `p_W = t_WS + R_WS · q_S` in the world
//! (transmitter) frame. Orientation comes from the Liberty's Euler angles,
//! `R_WS = Rz(az) · Ry(el) · Rx(roll)`.

use crate::math::{Matrix3, Point3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform from a sensor frame `S` into the world frame `W`.
///
/// ```
/// use phalanx_core::pose::{Euler, Pose};
/// use phalanx_core::math::{Point3, Vector3};
/// let pose = Pose::from_liberty(Vector3::new(10.0, 0.0, 0.0), Euler::from_deg(90.0, 0.0, 0.0));
/// let p = pose.transform_point(&Point3::new(1.0, 0.0, 0.0));
/// assert!((p - Point3::new(10.0, 1.0, 0.0)).norm() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// `R_WS`: columns are the sensor axes expressed in the world frame.
    pub rotation: Rotation3,
    /// `t_WS`: the sensor origin in the world frame, millimetres.
    pub translation: Vector3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// A pose from its parts.
    pub fn new(rotation: Rotation3, translation: Vector3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// The identity: sensor frame and world frame coincide.
    pub fn identity() -> Self {
        Self::new(Rotation3::identity(), Vector3::zeros())
    }

    /// A pose from a Liberty position (mm) and Euler angles.
    pub fn from_liberty(position_mm: Vector3, euler: Euler) -> Self {
        Self::new(euler.to_rotation(), position_mm)
    }

    /// The Liberty Euler angles of this pose's rotation.
    pub fn euler(&self) -> Euler {
        Euler::from_rotation(&self.rotation)
    }

    /// `t + R q`: a point given in the sensor frame, expressed in the world frame.
    pub fn transform_point(&self, q: &Point3) -> Point3 {
        Point3::from(self.translation + self.rotation * q.coords)
    }

    /// `Rᵀ (p − t)`: a world point expressed in the sensor frame.
    pub fn inverse_transform_point(&self, p: &Point3) -> Point3 {
        Point3::from(self.rotation.inverse() * (p.coords - self.translation))
    }

    /// `R v`: a direction given in the sensor frame, expressed in the world frame.
    pub fn transform_vector(&self, v: &Vector3) -> Vector3 {
        self.rotation * v
    }

    /// `Rᵀ v`: a world direction expressed in the sensor frame.
    pub fn inverse_transform_vector(&self, v: &Vector3) -> Vector3 {
        self.rotation.inverse() * v
    }

    /// The inverse transform (world into sensor).
    #[must_use]
    pub fn inverse(&self) -> Self {
        let r = self.rotation.inverse();
        Self::new(r, -(r * self.translation))
    }

    /// `self ∘ other`: first `other`, then `self` (`R₁R₂`, `t₁ + R₁t₂`).
    #[must_use]
    pub fn compose(&self, other: &Self) -> Self {
        Self::new(
            self.rotation * other.rotation,
            self.translation + self.rotation * other.translation,
        )
    }

    /// This pose expressed in the frame of `parent`: `parent⁻¹ ∘ self`.
    #[must_use]
    pub fn relative_to(&self, parent: &Self) -> Self {
        parent.inverse().compose(self)
    }
}

impl std::ops::Mul for Pose {
    type Output = Pose;
    fn mul(self, rhs: Pose) -> Pose {
        self.compose(&rhs)
    }
}

/// Liberty Euler angles, in radians: azimuth about Z, elevation about Y, roll about X,
/// `R = Rz(az) · Ry(el) · Rx(roll)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Euler {
    /// Rotation about the world Z axis, radians.
    pub azimuth_rad: f64,
    /// Rotation about the once-rotated Y axis, radians, in [−π/2, π/2].
    pub elevation_rad: f64,
    /// Rotation about the twice-rotated X axis, radians.
    pub roll_rad: f64,
}

impl Euler {
    /// Angles from degrees, as the device and the files give them.
    pub fn from_deg(azimuth_deg: f64, elevation_deg: f64, roll_deg: f64) -> Self {
        Self {
            azimuth_rad: azimuth_deg.to_radians(),
            elevation_rad: elevation_deg.to_radians(),
            roll_rad: roll_deg.to_radians(),
        }
    }

    /// `[azimuth, elevation, roll]` in degrees.
    pub fn to_deg(&self) -> [f64; 3] {
        [
            self.azimuth_rad.to_degrees(),
            self.elevation_rad.to_degrees(),
            self.roll_rad.to_degrees(),
        ]
    }

    /// `Rz(az) · Ry(el) · Rx(roll)`, the matrix of LIBERTY.md: nalgebra's
    /// `from_euler_angles(roll, pitch, yaw)` is exactly this product (yaw about Z,
    /// pitch about Y, roll about X), entry for entry the same arithmetic. The inverse,
    /// [`Euler::from_rotation`], is ours: it follows the Liberty's rule at gimbal lock.
    pub fn to_rotation(&self) -> Rotation3 {
        Rotation3::from_euler_angles(self.roll_rad, self.elevation_rad, self.azimuth_rad)
    }

    /// The angles of a rotation: azimuth and roll in (−π, π], elevation in [−π/2, π/2].
    ///
    /// At gimbal lock (elevation ±90°) azimuth and roll are not separable; roll is
    /// then reported as 0 and the whole turn as azimuth.
    pub fn from_rotation(rotation: &Rotation3) -> Self {
        let m = rotation.matrix();
        let sin_el = (-m[(2, 0)]).clamp(-1.0, 1.0);
        let elevation_rad = sin_el.asin();
        let cos_el = m[(0, 0)].hypot(m[(1, 0)]);
        let (azimuth_rad, roll_rad) = if cos_el > 1e-9 {
            (m[(1, 0)].atan2(m[(0, 0)]), m[(2, 1)].atan2(m[(2, 2)]))
        } else {
            ((-m[(0, 1)]).atan2(m[(1, 1)]), 0.0)
        };
        Self {
            azimuth_rad: wrap_half_open(azimuth_rad),
            elevation_rad,
            roll_rad: wrap_half_open(roll_rad),
        }
    }
}

/// An angle wrapped into (−π, π].
pub(crate) fn wrap_half_open(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = angle_rad.rem_euclid(two_pi);
    if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// The chordal L2 mean of rotations: the rotation nearest (Frobenius) to their
/// arithmetic mean, found by SVD. `None` for an empty slice.
///
/// For rotations within a few degrees of each other (a static posture) it agrees
/// with the geodesic mean to far below the noise.
pub fn mean_rotation(rotations: &[Rotation3]) -> Option<Rotation3> {
    if rotations.is_empty() {
        return None;
    }
    let sum: Matrix3 = rotations.iter().map(nalgebra::Rotation::matrix).sum();
    Some(project_to_rotation(&sum))
}

/// The proper rotation nearest to a 3×3 matrix (Frobenius norm), by SVD.
pub fn project_to_rotation(m: &Matrix3) -> Rotation3 {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Rotation3::from_matrix_unchecked(u * d * v_t)
}

/// The mean pose: mean translation and chordal mean rotation. `None` for an empty slice.
pub fn mean_pose(poses: &[Pose]) -> Option<Pose> {
    let rotations: Vec<Rotation3> = poses.iter().map(|p| p.rotation).collect();
    let rotation = mean_rotation(&rotations)?;
    let translation = poses.iter().map(|p| p.translation).sum::<Vector3>() / poses.len() as f64;
    Some(Pose::new(rotation, translation))
}

/// The angle of the rotation taking `a` to `b`, radians in [0, π].
pub fn angle_between(a: &Rotation3, b: &Rotation3) -> f64 {
    rotation_angle(&a.rotation_to(b))
}

/// The angle of a rotation, radians in [0, π], robust where `acos` is not
/// (near 0 and π, and for matrices a rounding away from orthonormal).
pub fn rotation_angle(r: &Rotation3) -> f64 {
    axis_sine_angle(r).2
}

/// The rotation vector (axis × angle, radians) of a rotation: the logarithm map, stable
/// near the identity where `acos` of the trace is not. Its norm is [`rotation_angle`].
///
/// ```
/// use phalanx_core::math::{Rotation3, Vector3};
/// use phalanx_core::pose::rotation_vector;
/// let v = Vector3::new(0.1, -0.2, 0.3);
/// assert!((rotation_vector(&Rotation3::new(v)) - v).norm() < 1e-12);
/// ```
pub fn rotation_vector(r: &Rotation3) -> Vector3 {
    let (vee, sin, angle) = axis_sine_angle(r);
    if sin < 1e-12 {
        vee * 0.5
    } else {
        vee * (0.5 * angle / sin)
    }
}

/// Of a rotation `R`: the vector `vee(R − Rᵀ) = 2 sin θ · axis`, `sin θ` and
/// `θ = atan2(sin θ, (tr R − 1) / 2)`.
fn axis_sine_angle(r: &Rotation3) -> (Vector3, f64, f64) {
    let m = r.matrix();
    let vee = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    let sin = 0.5 * vee.norm();
    let cos = 0.5 * (m.trace() - 1.0);
    (vee, sin, sin.atan2(cos))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Liberty's matrix as LIBERTY.md writes it, entry by entry: nalgebra's Euler
    /// constructor must give it bit for bit (recordings are read through it).
    #[test]
    #[allow(clippy::float_cmp)]
    fn nalgebras_euler_constructor_is_the_liberty_matrix_bit_for_bit() {
        for (az, el, roll) in [(30.0, -20.0, 50.0), (-170.0, 89.0, 3.0), (0.1, 0.2, -179.9)] {
            let e = Euler::from_deg(az, el, roll);
            let (sa, ca) = e.azimuth_rad.sin_cos();
            let (se, ce) = e.elevation_rad.sin_cos();
            let (sr, cr) = e.roll_rad.sin_cos();
            #[rustfmt::skip]
            let m = Matrix3::new(
                ca * ce, ca * se * sr - sa * cr, ca * se * cr + sa * sr,
                sa * ce, sa * se * sr + ca * cr, sa * se * cr - ca * sr,
                -se,     ce * sr,                ce * cr,
            );
            assert_eq!(*e.to_rotation().matrix(), m);
        }
    }
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn euler_deg() -> impl Strategy<Value = (f64, f64, f64)> {
        (-179.9..180.0f64, -89.0..89.0f64, -179.9..180.0f64)
    }

    #[test]
    fn matrix_matches_liberty_md_for_single_axes() {
        let r = Euler::from_deg(90.0, 0.0, 0.0).to_rotation();
        assert_relative_eq!(r * Vector3::x(), Vector3::y(), epsilon = 1e-12);
        let r = Euler::from_deg(0.0, 90.0, 0.0).to_rotation();
        assert_relative_eq!(r * Vector3::x(), -Vector3::z(), epsilon = 1e-12);
        let r = Euler::from_deg(0.0, 0.0, 90.0).to_rotation();
        assert_relative_eq!(r * Vector3::y(), Vector3::z(), epsilon = 1e-12);
    }

    #[test]
    fn composition_order_is_z_then_y_then_x() {
        let e = Euler::from_deg(30.0, -20.0, 50.0);
        let expected = Rotation3::from_axis_angle(&Vector3::z_axis(), e.azimuth_rad)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), e.elevation_rad)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), e.roll_rad);
        assert_relative_eq!(e.to_rotation(), expected, epsilon = 1e-12);
    }

    #[test]
    fn gimbal_lock_keeps_the_rotation() {
        let r = Euler::from_deg(40.0, 90.0, 25.0).to_rotation();
        let back = Euler::from_rotation(&r).to_rotation();
        assert_relative_eq!(r, back, epsilon = 1e-9);
    }

    #[test]
    fn angles_are_half_open() {
        assert_relative_eq!(wrap_half_open(-std::f64::consts::PI), std::f64::consts::PI);
        let e = Euler::from_rotation(&Euler::from_deg(180.0, 0.0, -180.0).to_rotation());
        assert_relative_eq!(e.azimuth_rad, std::f64::consts::PI, epsilon = 1e-12);
        assert_relative_eq!(e.roll_rad, std::f64::consts::PI, epsilon = 1e-12);
    }

    #[test]
    fn mean_of_spread_rotations_is_the_centre() {
        let centre = Euler::from_deg(20.0, 10.0, -30.0).to_rotation();
        let spread: Vec<Rotation3> = [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()]
            .iter()
            .map(|axis| centre * Rotation3::new(axis * 0.02))
            .collect();
        let mean = mean_rotation(&spread).unwrap();
        let err = angle_between(&mean, &centre);
        assert!(err < 1e-9, "{err} {mean:?} {centre:?}");
        assert!(mean_rotation(&[]).is_none());
    }

    proptest! {
        #[test]
        fn euler_round_trips_away_from_gimbal_lock((az, el, roll) in euler_deg()) {
            let e = Euler::from_deg(az, el, roll);
            let back = Euler::from_rotation(&e.to_rotation());
            let [a2, e2, r2] = back.to_deg();
            prop_assert!((wrap_half_open((a2 - az).to_radians())).abs() < 1e-9);
            prop_assert!((e2 - el).abs() < 1e-9);
            prop_assert!((wrap_half_open((r2 - roll).to_radians())).abs() < 1e-9);
        }

        #[test]
        fn rotations_stay_orthonormal((az, el, roll) in euler_deg(), (a2, e2, r2) in euler_deg()) {
            let r = Euler::from_deg(az, el, roll).to_rotation() * Euler::from_deg(a2, e2, r2).to_rotation();
            let m = r.matrix();
            prop_assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((m.determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn a_point_fixed_in_a_receiver_maps_back_to_itself(
            (az, el, roll) in euler_deg(),
            t in prop::array::uniform3(-500.0..500.0f64),
            q in prop::array::uniform3(-100.0..100.0f64),
        ) {
            let pose = Pose::from_liberty(Vector3::from(t), Euler::from_deg(az, el, roll));
            let q = Point3::from(q);
            let back = pose.inverse_transform_point(&pose.transform_point(&q));
            prop_assert!((back - q).norm() < 1e-9);
            let via_inverse = pose.inverse().transform_point(&pose.transform_point(&q));
            prop_assert!((via_inverse - q).norm() < 1e-9);
            let rel = pose.relative_to(&pose);
            prop_assert!((rel.translation).norm() < 1e-9);
        }
    }
}
