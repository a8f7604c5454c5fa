//! `kinematics::fk`.
