//! `kinematics::ik`.
