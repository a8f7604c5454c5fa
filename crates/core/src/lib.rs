#![doc = include_str!("../README.md")]

pub mod anthropometry;
pub mod capture;
pub mod cycles;
pub mod digit;
pub mod functional_joint;
pub mod hemisphere;
pub mod joint;
pub mod kinematics;
pub mod math;
pub mod metrics;
pub mod model;
pub mod pivot;
pub mod plausibility;
pub mod pose;
pub mod sample;
pub mod stats;
