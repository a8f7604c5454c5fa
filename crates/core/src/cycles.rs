//! Grasp cycles per joint (thesis 4-1-2, 3-2-2; METHODS §6).
//!
//! Per joint: the joint angle (the magnitude of the child receiver's rotation
//! relative to the parent since the reference posture, before the axis is known),
//! its angular velocity (a smoothed central difference), and the cycles: one
//! flexion plus one extension, trough to trough. Within each cycle only the dynamic
//! period, where the speed exceeds a fraction of the cycle's peak, is kept: the
//! thesis found that the static holds at full flexion and extension spoil the fit.

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use serde::{Deserialize, Serialize};

/// Settings of the cycle extraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleOptions {
    /// Fewest complete cycles accepted (the protocol asks for ten).
    pub min_cycles: usize,
    /// Least range of motion for a well-conditioned axis, degrees.
    pub min_range_deg: f64,
    /// A frame is dynamic when its speed exceeds this fraction of its cycle's peak speed.
    pub dynamic_fraction: f64,
    /// Half-width of the smoothing window, seconds.
    pub smoothing_s: f64,
}

impl Default for CycleOptions {
    fn default() -> Self {
        Self {
            min_cycles: 6,
            min_range_deg: 15.0,
            dynamic_fraction: 0.1,
            smoothing_s: 0.025,
        }
    }
}

/// Why the cycles of a joint could not be extracted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CycleError {
    /// Too few frames with both adjacent receivers.
    #[error(
        "{joint}: only {frames} grasp frames hold both adjacent receivers; record grasp.csv again with every receiver in range"
    )]
    TooFewFrames {
        /// The joint.
        joint: String,
        /// Frames found.
        frames: usize,
    },
    /// The joint barely moved.
    #[error(
        "{joint}: the grasp moved the joint through only {range_deg:.1}° (need at least {needed_deg:.0}°); record grasp.csv again, flexing the {joint} joint fully and stretching it back ten times"
    )]
    TooLittleMotion {
        /// The joint.
        joint: String,
        /// Range of motion found, degrees.
        range_deg: f64,
        /// Range needed, degrees.
        needed_deg: f64,
    },
    /// Too few complete flexion-extension cycles.
    #[error(
        "{joint}: found {found} complete flexion-extension cycles (need at least {needed}; the protocol asks for ten); record grasp.csv again: ten grasps at a two-second tempo, starting and ending stretched"
    )]
    TooFewCycles {
        /// The joint.
        joint: String,
        /// Cycles found.
        found: usize,
        /// Cycles needed.
        needed: usize,
    },
}

#[derive(PartialEq, Clone, Copy)]
enum Zone {
    Extended,
    Flexed,
}

/// One flexion-extension cycle, as indices into the joint's frame series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    /// The trough before the flexion.
    pub start: usize,
    /// The most flexed frame.
    pub peak: usize,
    /// The trough after the extension.
    pub end: usize,
    /// The dynamic frames of the cycle (ascending).
    pub dynamic: Vec<usize>,
}

/// A joint's angle signal and its cycles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointCycles {
    /// The smoothed angle per frame, radians.
    pub angle_rad: Vec<f64>,
    /// The angular velocity per frame, rad/s.
    pub speed_rad_s: Vec<f64>,
    /// Range of motion (2nd to 98th percentile), degrees.
    pub range_deg: f64,
    /// The complete cycles found.
    pub cycles: Vec<Cycle>,
}

fn smooth(values: &[f64], half: usize) -> Vec<f64> {
    let n = values.len();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for v in values {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + v);
    }
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(n);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// The value at fraction `p` of `values` in ascending order (what indexing the sorted
/// values at `round((n − 1) p)` gives), found by selection: `values` is reordered.
fn percentile(values: &mut [f64], p: f64) -> f64 {
    let idx = ((values.len() - 1) as f64 * p).round();
    // idx is within [0, len-1] by construction.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    *values
        .select_nth_unstable_by(idx as usize, f64::total_cmp)
        .1
}

/// Extracts the grasp cycles of a joint from its angle per frame (thesis 4-1-2).
///
/// `t_s` and `angle_rad` are parallel (frames holding both receivers).
///
/// ```
/// use phalanx_core::cycles::{CycleOptions, extract_cycles};
/// // Ten grasps at a two-second tempo, 0 to 70°, at 100 frames a second.
/// let t: Vec<f64> = (0..2000).map(|i| f64::from(i) / 100.0).collect();
/// let angle: Vec<f64> = t
///     .iter()
///     .map(|t| 35f64.to_radians() * (1.0 - (std::f64::consts::PI * t).cos()))
///     .collect();
/// let cycles = extract_cycles("pip", &t, &angle, &CycleOptions::default())?;
/// assert_eq!(cycles.cycles.len(), 10);
/// assert!((cycles.range_deg - 70.0).abs() < 1.0);
/// // The peak of the first cycle is at one second, 70° of flexion.
/// assert!((t[cycles.cycles[0].peak] - 1.0).abs() < 0.05);
/// # Ok::<(), phalanx_core::cycles::CycleError>(())
/// ```
pub fn extract_cycles(
    joint: &str,
    t_s: &[f64],
    angle_rad: &[f64],
    options: &CycleOptions,
) -> Result<JointCycles, CycleError> {
    let n = angle_rad.len().min(t_s.len());
    if n < 20 {
        return Err(CycleError::TooFewFrames {
            joint: joint.to_owned(),
            frames: n,
        });
    }
    let duration = t_s[n - 1] - t_s[0];
    let dt = if duration > 0.0 {
        duration / (n - 1) as f64
    } else {
        1.0
    };
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let half = ((options.smoothing_s / dt).round() as usize).clamp(1, n / 4);
    let angle = smooth(&angle_rad[..n], half);
    let speed: Vec<f64> = (0..n)
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half).min(n - 1);
            let span = t_s[hi] - t_s[lo];
            if span > 0.0 {
                (angle[hi] - angle[lo]) / span
            } else {
                0.0
            }
        })
        .collect();
    let mut scratch = angle.clone();
    let low = percentile(&mut scratch, 0.02);
    let high = percentile(&mut scratch, 0.98);
    let range_deg = (high - low).to_degrees();
    if !(range_deg >= options.min_range_deg) {
        return Err(CycleError::TooLittleMotion {
            joint: joint.to_owned(),
            range_deg,
            needed_deg: options.min_range_deg,
        });
    }
    let lo_th = low + 0.25 * (high - low);
    let hi_th = low + 0.75 * (high - low);
    // Alternating zones: extended (below lo_th) and flexed (above hi_th), with hysteresis.
    let mut zones: Vec<(Zone, usize, usize)> = Vec::new();
    let mut state: Option<Zone> = None;
    for (i, &a) in angle.iter().enumerate() {
        let z = if a <= lo_th {
            Some(Zone::Extended)
        } else if a >= hi_th {
            Some(Zone::Flexed)
        } else {
            None
        };
        match (z, state) {
            (Some(z), Some(s)) if z == s => {
                if let Some(last) = zones.last_mut() {
                    last.2 = i;
                }
            }
            (Some(z), _) => {
                zones.push((z, i, i));
                state = Some(z);
            }
            (None, _) => {}
        }
    }
    let argext = |lo: usize, hi: usize, max: bool| -> usize {
        (lo..=hi)
            .max_by(|&i, &j| {
                let o = angle[i].total_cmp(&angle[j]);
                if max { o } else { o.reverse() }
            })
            .unwrap_or(lo)
    };
    let mut cycles = Vec::new();
    for w in zones.windows(3) {
        if let [
            (Zone::Extended, a0, a1),
            (Zone::Flexed, b0, b1),
            (Zone::Extended, c0, c1),
        ] = *w
        {
            let start = argext(a0, a1, false);
            let peak = argext(b0, b1, true);
            let end = argext(c0, c1, false);
            let peak_speed = (start..=end).map(|i| speed[i].abs()).fold(0.0, f64::max);
            let dynamic: Vec<usize> = (start..=end)
                .filter(|&i| speed[i].abs() > options.dynamic_fraction * peak_speed)
                .collect();
            cycles.push(Cycle {
                start,
                peak,
                end,
                dynamic,
            });
        }
    }
    if cycles.len() < options.min_cycles {
        return Err(CycleError::TooFewCycles {
            joint: joint.to_owned(),
            found: cycles.len(),
            needed: options.min_cycles,
        });
    }
    Ok(JointCycles {
        angle_rad: angle,
        speed_rad_s: speed,
        range_deg,
        cycles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grasp(cycles: usize, amplitude_deg: f64) -> (Vec<f64>, Vec<f64>) {
        let rate = 240.0;
        let period = 2.0;
        // Hold 0.5 s stretched at each end.
        let total = 1.0 + period * cycles as f64;
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let n = (total * rate) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
        let a = t
            .iter()
            .map(|&t| {
                let s = t - 0.5;
                if s < 0.0 || s > period * cycles as f64 {
                    0.0
                } else {
                    amplitude_deg.to_radians()
                        * 0.5
                        * (1.0 - (std::f64::consts::TAU * s / period).cos())
                }
            })
            .collect();
        (t, a)
    }

    #[test]
    fn ten_cycles_are_found_with_their_peaks() {
        let (t, a) = grasp(10, 80.0);
        let c = extract_cycles("pip", &t, &a, &CycleOptions::default()).unwrap();
        assert_eq!(c.cycles.len(), 10);
        for (i, cycle) in c.cycles.iter().enumerate() {
            let peak_t = t[cycle.peak];
            assert!((peak_t - (1.5 + 2.0 * i as f64)).abs() < 0.05, "{peak_t}");
            assert!(!cycle.dynamic.is_empty());
            assert!(cycle.dynamic.len() < cycle.end - cycle.start + 1);
        }
        assert!((c.range_deg - 80.0).abs() < 2.0);
    }

    #[test]
    fn two_cycles_and_no_motion_are_errors_naming_the_joint() {
        let (t, a) = grasp(2, 80.0);
        let err = extract_cycles("dip", &t, &a, &CycleOptions::default()).unwrap_err();
        assert!(
            matches!(err, CycleError::TooFewCycles { found: 2, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("dip"));
        let (t, a) = grasp(10, 5.0);
        let err = extract_cycles("mp", &t, &a, &CycleOptions::default()).unwrap_err();
        assert!(matches!(err, CycleError::TooLittleMotion { .. }), "{err}");
        assert!(err.to_string().contains("mp"));
    }
}
