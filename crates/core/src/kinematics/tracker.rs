//! `kinematics::tracker`.
