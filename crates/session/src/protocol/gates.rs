//! The thresholds and durations of the protocol's gates ([`Gates`]): the pivot
//! residual of thesis 3-1-1, the still reference posture of 2-2-3, the landmark
//! repeatability of 3-2-1 and the ten grasp cycles at a two-second tempo of 3-2-2.

/// The thresholds and durations of the gates. The defaults follow the thesis
/// (pivot 1 mm, ten cycles at 2 s) and the simulated device's noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Gates {
    /// Largest accepted pivot RMS, mm (thesis: 0.5 mm mean).
    pub pivot_rms_mm: f64,
    /// Fewest frames for a pivot.
    pub pivot_min_frames: usize,
    /// Least swing of the stylus, degrees: below it the tip is ill-determined.
    pub pivot_min_swing_deg: f64,
    /// Largest accepted stillness (worst receiver's RMS deviation), mm.
    pub still_rms_mm: f64,
    /// The stillness figure's sliding window, seconds.
    pub stillness_window_s: f64,
    /// How long the reference posture is recorded, seconds.
    pub reference_duration_s: f64,
    /// How long each landmark is recorded, seconds.
    pub landmark_duration_s: f64,
    /// Largest accepted landmark repeatability (RMS spread of the tip points), mm.
    pub landmark_repeatability_mm: f64,
    /// Cycles the grasp asks for.
    pub grasp_cycles: usize,
    /// The metronome's period, seconds.
    pub grasp_period_s: f64,
    /// The least flexion for a cycle to count, degrees.
    pub min_cycle_range_deg: f64,
    /// How long the grasp keeps recording after the last cycle, seconds: the
    /// live counter completes a cycle before the finger is fully open, and the
    /// model's cycle extraction needs the whole extension.
    pub grasp_tail_s: f64,
    /// How recently every mapped station must have been seen for setup, seconds.
    pub station_seen_within_s: f64,
}

impl Default for Gates {
    fn default() -> Self {
        Self {
            pivot_rms_mm: 1.0,
            pivot_min_frames: 480,
            pivot_min_swing_deg: 15.0,
            still_rms_mm: 1.0,
            stillness_window_s: 1.0,
            reference_duration_s: 2.0,
            landmark_duration_s: 0.5,
            landmark_repeatability_mm: 1.0,
            grasp_cycles: 10,
            grasp_period_s: 2.0,
            min_cycle_range_deg: 20.0,
            grasp_tail_s: 1.0,
            station_seen_within_s: 1.0,
        }
    }
}
