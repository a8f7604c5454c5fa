//! Aliases so that every module reads the same: `f64` throughout, millimetres for lengths.

/// A point in millimetres.
pub type Point3 = nalgebra::Point3<f64>;
/// A free vector (a direction or a displacement, millimetres where it has a length).
pub type Vector3 = nalgebra::Vector3<f64>;
/// A proper rotation, stored as an orthonormal 3×3 matrix.
pub type Rotation3 = nalgebra::Rotation3<f64>;
/// A general 3×3 matrix.
pub type Matrix3 = nalgebra::Matrix3<f64>;
/// A unit quaternion.
pub type UnitQuaternion = nalgebra::UnitQuaternion<f64>;
