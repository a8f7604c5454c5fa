//! Forward kinematics from every receiver, inverse kinematics from two.

pub mod fk;
pub mod ik;
pub mod tracker;
