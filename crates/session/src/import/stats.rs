//! Figures an import reports, kept in fixed memory however long the file.

// `!(x > 0.0)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use phalanx_core::hemisphere::MirrorCounts;

/// What one station's records were.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StationStats {
    /// Records read (repeats included).
    pub records: u64,
    /// Records that repeat the station's previous one bit for bit.
    pub repeats: u64,
    /// The hemisphere repair's counts.
    pub mirror: MirrorCounts,
    /// Rows in which the receiver was not seen (layout `missing`: all zeros, a
    /// missing word, a status not OK): left out of their frames.
    pub missing: u64,
}

const BINS_PER_DECADE: f64 = 20.0;
/// The histogram spans 10⁻⁷ s to 10³ s.
const LOWEST_DECADE: f64 = -7.0;
const BINS: usize = 200;

/// The intervals between consecutive frames: exact count, sum, spread and extremes, and
/// a log-spaced histogram (5 % wide bins) for quantiles and gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalStats {
    /// Intervals seen.
    pub count: u64,
    /// Intervals of exactly zero (a host clock too coarse to part two frames).
    pub zero: u64,
    /// Their sum, s.
    pub sum_s: f64,
    sum_sq: f64,
    /// The longest, s.
    pub max_s: f64,
    bins: Vec<u64>,
}

impl Default for IntervalStats {
    fn default() -> Self {
        Self {
            count: 0,
            zero: 0,
            sum_s: 0.0,
            sum_sq: 0.0,
            max_s: 0.0,
            bins: vec![0; BINS],
        }
    }
}

/// A gap is an interval at least this many times the mean: the host stalled, and the
/// frames queued meanwhile arrive together (a burst).
pub const GAP_FACTOR: f64 = 10.0;

impl IntervalStats {
    // Clamped into the histogram before the cast.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    fn bin(dt: f64) -> usize {
        ((dt.log10() - LOWEST_DECADE) * BINS_PER_DECADE)
            .floor()
            .clamp(0.0, (BINS - 1) as f64) as usize
    }

    fn lower_edge(k: usize) -> f64 {
        10f64.powf(LOWEST_DECADE + k as f64 / BINS_PER_DECADE)
    }

    /// Adds one interval, s.
    pub fn push(&mut self, dt_s: f64) {
        self.count += 1;
        self.sum_s += dt_s;
        self.sum_sq += dt_s * dt_s;
        self.max_s = self.max_s.max(dt_s);
        if dt_s > 0.0 {
            self.bins[Self::bin(dt_s)] += 1;
        } else {
            self.zero += 1;
        }
    }

    /// The mean interval, s.
    pub fn mean_s(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_s / self.count as f64
        }
    }

    /// Frames per second over the recording.
    pub fn rate_hz(&self) -> f64 {
        let m = self.mean_s();
        if m > 0.0 { 1.0 / m } else { 0.0 }
    }

    /// The standard deviation of the intervals (the jitter), s.
    pub fn sd_s(&self) -> f64 {
        if self.count < 2 {
            return 0.0;
        }
        let n = self.count as f64;
        let m = self.sum_s / n;
        ((self.sum_sq / n - m * m).max(0.0) * n / (n - 1.0)).sqrt()
    }

    /// The `q` quantile of the intervals (to the histogram's 5 %), s.
    pub fn quantile_s(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = (q * self.count as f64).ceil().max(1.0);
        let mut seen = self.zero as f64;
        if seen >= target {
            return 0.0;
        }
        for (k, &c) in self.bins.iter().enumerate() {
            seen += c as f64;
            if seen >= target {
                // The bin's middle, in log.
                return 10f64.powf(LOWEST_DECADE + (k as f64 + 0.5) / BINS_PER_DECADE);
            }
        }
        self.max_s
    }

    /// The median interval, s.
    pub fn median_s(&self) -> f64 {
        self.quantile_s(0.5)
    }

    /// Intervals at least [`GAP_FACTOR`] times the mean (to the histogram's 5 %).
    pub fn gaps(&self) -> u64 {
        let threshold = GAP_FACTOR * self.mean_s();
        if !(threshold > 0.0) {
            return 0;
        }
        self.bins
            .iter()
            .enumerate()
            .filter(|&(k, _)| Self::lower_edge(k) >= threshold)
            .map(|(_, &c)| c)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_clock_has_no_gaps_and_a_bursty_one_does() {
        let mut steady = IntervalStats::default();
        for _ in 0..1000 {
            steady.push(1.0 / 240.0);
        }
        assert!((steady.rate_hz() - 240.0).abs() < 1e-6);
        assert!(steady.sd_s() < 1e-9);
        assert_eq!(steady.gaps(), 0);
        assert!((steady.median_s() * 240.0 - 1.0).abs() < 0.06);
        let mut bursty = IntervalStats::default();
        for i in 0..1000 {
            bursty.push(if i % 40 == 39 { 0.1 } else { 1e-5 });
        }
        assert_eq!(bursty.gaps(), 25);
        assert!(bursty.median_s() < 2e-5);
    }
}
