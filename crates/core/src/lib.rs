#![doc = include_str!("../README.md")]

pub mod capture;
pub mod math;
pub mod pose;
pub mod sample;
