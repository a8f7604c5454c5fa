//! Simulated subjects with ground truth.
