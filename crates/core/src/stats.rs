//! The statistics every figure is written with: the mean, the root mean square and the
//! two standard deviations, each named for its convention, and the two summaries built
//! from them ([`MeanSd`], [`DistanceStats`]).
//!
//! **Which standard deviation.** The thesis writes its figures as "AVE (STD)" without
//! saying which estimator STD is. Two are in use here, and each figure keeps the one it
//! has always been written with, so that no written figure changes:
//!
//! - [`sd_population`] (divide by `n`): every figure of chapters 3 and 4 — the stylus
//!   pivot error (3-1-1, `quality.pivot.sd_mm` in model.json and `phalanx evaluate`),
//!   each cycle's centre to the axis (4-2-1), the segment lengths over the grasps
//!   (Table 4.1), the fingertip error at maximal flexion (4-2-3) and at the target
//!   notches (4-2-4): all through [`MeanSd`]. These describe the spread of the values
//!   measured (the ten cycles of this session), not an estimate of a wider population's.
//! - [`sd_sample`] (divide by `n − 1`, Bessel's correction): the two- against
//!   four-receiver distances of chapter 5 (Tables 5.1 and 5.2) and each IK method's error
//!   against the truth, through [`DistanceStats`]: per-frame errors, read as a sample of
//!   the tracker's error distribution.
//!
//! The two differ by the factor `√(n / (n − 1))`: 5 % for the ten grasp cycles, under
//! 0.1 % for the thousands of frames of a chapter-5 figure. Changing either would alter a
//! figure `phalanx evaluate` has written on `data/A-E`, hence both, named.

use serde::{Deserialize, Serialize};

/// The arithmetic mean; 0 for no values.
///
/// ```
/// assert_eq!(phalanx_core::stats::mean(&[1.0, 2.0, 6.0]), 3.0);
/// assert_eq!(phalanx_core::stats::mean(&[]), 0.0);
/// ```
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.iter().sum::<f64>() / values.len() as f64
}

/// The root mean square `√(Σ v² / n)`; 0 for no values.
pub fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

/// The sum of squared deviations from `mean`.
fn squared_deviations(values: &[f64], mean: f64) -> f64 {
    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
}

/// The population standard deviation `√(Σ (v − m)² / n)` about the values' mean `m`;
/// 0 for no values. The convention of the thesis-style figures of chapters 3-4 (see the
/// module docs).
///
/// ```
/// use phalanx_core::stats::sd_population;
/// assert_eq!(sd_population(&[1.0, 3.0]), 1.0);
/// ```
pub fn sd_population(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (squared_deviations(values, mean(values)) / values.len() as f64).sqrt()
}

/// The sample standard deviation `√(Σ (v − m)² / (n − 1))` (Bessel's correction); 0 for
/// fewer than two values. The convention of the per-frame error figures of chapter 5
/// (see the module docs).
///
/// ```
/// use phalanx_core::stats::sd_sample;
/// assert_eq!(sd_sample(&[1.0, 3.0]), 2.0_f64.sqrt());
/// assert_eq!(sd_sample(&[5.0]), 0.0);
/// ```
pub fn sd_sample(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    (squared_deviations(values, mean(values)) / (values.len() - 1) as f64).sqrt()
}

/// A mean and a *population* standard deviation ([`sd_population`]), with the count: the
/// "AVE (STD)" of the thesis's chapter 3-4 figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub sd: f64,
    /// Number of values.
    pub n: usize,
}

impl MeanSd {
    /// Of a set of values (all zero for none).
    ///
    /// ```
    /// use phalanx_core::stats::MeanSd;
    /// let m = MeanSd::of(&[1.0, 3.0]);
    /// assert_eq!((m.mean, m.sd, m.n), (2.0, 1.0, 2));
    /// assert_eq!(m.to_string(), "2.00 (1.00)");
    /// ```
    pub fn of(values: &[f64]) -> Self {
        Self {
            mean: mean(values),
            sd: sd_population(values),
            n: values.len(),
        }
    }
}

impl std::fmt::Display for MeanSd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.2} ({:.2})", self.mean, self.sd)
    }
}

/// Mean, *sample* standard deviation ([`sd_sample`]) and largest of a set of distances:
/// the per-frame error figures of chapter 5.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DistanceStats {
    /// Mean, mm.
    pub mean_mm: f64,
    /// Sample standard deviation, mm (0 for a single value).
    pub sd_mm: f64,
    /// The largest, mm.
    pub max_mm: f64,
    /// How many.
    pub n: usize,
}

impl DistanceStats {
    /// The statistics of `values` (all zero for none).
    ///
    /// ```
    /// use phalanx_core::stats::DistanceStats;
    /// let d = DistanceStats::of(&[1.0, 3.0]);
    /// assert_eq!((d.mean_mm, d.max_mm, d.n), (2.0, 3.0, 2));
    /// assert_eq!(d.sd_mm, 2.0_f64.sqrt());
    /// ```
    pub fn of(values: &[f64]) -> Self {
        Self {
            mean_mm: mean(values),
            sd_mm: sd_sample(values),
            max_mm: values.iter().copied().fold(0.0, f64::max),
            n: values.len(),
        }
    }
}

// Exact equality on purpose: the summaries must be the very same arithmetic as the
// functions, bit for bit (the written figures depend on it).
#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn the_two_conventions_differ_by_bessels_factor() {
        let v = [0.3, 1.1, 0.7, 2.0, 0.9, 1.4, 0.2, 0.8, 1.7, 1.0];
        let n = v.len() as f64;
        let ratio = sd_sample(&v) / sd_population(&v);
        assert!((ratio - (n / (n - 1.0)).sqrt()).abs() < 1e-12);
        assert_eq!(MeanSd::of(&v).sd, sd_population(&v));
        assert_eq!(DistanceStats::of(&v).sd_mm, sd_sample(&v));
        assert_eq!(MeanSd::of(&v).mean, DistanceStats::of(&v).mean_mm);
    }

    #[test]
    fn empty_sets_are_all_zero() {
        assert_eq!(MeanSd::of(&[]), MeanSd::default());
        assert_eq!(DistanceStats::of(&[]), DistanceStats::default());
        assert_eq!(rms(&[]), 0.0);
    }
}
