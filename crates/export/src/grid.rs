//! The frame grid of an export: C3D and TRC hold one sample per frame at a constant
//! rate, while our files hold the device's frame counter (which may jump where frames
//! were lost, or by a constant step where only every n-th frame was kept).

use crate::error::ExportError;
use std::path::Path;

/// Evenly spaced frames: `first_frame + k · step` for `k` in `0..count`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameGrid {
    /// The device frame counter of the first frame.
    pub first_frame: u64,
    /// Device frames from one grid frame to the next.
    pub step: u64,
    /// Grid frames.
    pub count: usize,
    /// The device's rate, Hz (frame counter per second).
    pub device_rate_hz: f64,
    /// Device time of the first frame, s.
    pub t0_s: f64,
}

impl FrameGrid {
    /// The rate of the grid, Hz: the device's over the step.
    pub fn rate_hz(&self) -> f64 {
        self.device_rate_hz / self.step as f64
    }

    /// The grid index of a device frame, if it lies on the grid.
    pub fn index(&self, frame: u64) -> Option<usize> {
        let d = frame.checked_sub(self.first_frame)?;
        if d % self.step != 0 {
            return None;
        }
        usize::try_from(d / self.step)
            .ok()
            .filter(|&k| k < self.count)
    }

    /// The device frame of grid index `k`.
    pub fn frame(&self, k: usize) -> u64 {
        self.first_frame + k as u64 * self.step
    }

    /// The time of grid index `k`, s, on the device clock.
    pub fn time_s(&self, k: usize) -> f64 {
        self.t0_s + (k as f64 * self.step as f64) / self.device_rate_hz
    }

    /// The grid of these frames (`(frame counter, t_s)`, increasing). The step is the
    /// greatest common divisor of the counter's increments (frames lost in between
    /// become empty grid frames); the device rate is the counter over the time from the
    /// first frame to the last (a whole number of hertz when within 0.01 % of one),
    /// unless `rate_hz` (the device's) is given. One frame
    /// alone needs `rate_hz`. Times off the grid by more than a quarter of a device
    /// period are an error (the file's clock is not the frame counter's).
    pub fn of(
        path: &Path,
        frames: &[(u64, f64)],
        rate_hz: Option<f64>,
    ) -> Result<FrameGrid, ExportError> {
        let Some(&(first, t0)) = frames.first() else {
            return Err(ExportError::unusable(path, "no frames to export"));
        };
        let &(last, t_last) = frames.last().unwrap_or(&(first, t0));
        let step = frames
            .windows(2)
            .map(|w| w[1].0 - w[0].0)
            .fold(0, gcd)
            .max(1);
        let device_rate_hz = match rate_hz {
            Some(r) if r.is_finite() && r > 0.0 => r,
            Some(r) => {
                return Err(ExportError::unusable(
                    path,
                    format!("rate {r} Hz is not a positive number"),
                ));
            }
            None if last > first && t_last > t0 => {
                // Times carry six decimals: a rate within 0.01 % of a whole number of
                // hertz (the Liberty's 240 or 120) is that number.
                let raw = (last - first) as f64 / (t_last - t0);
                let whole = raw.round();
                if (raw - whole).abs() < 1e-4 * raw {
                    whole
                } else {
                    raw
                }
            }
            None => {
                return Err(ExportError::unusable(
                    path,
                    "the rate cannot be told from a single frame (or from times that do not advance); give --rate",
                ));
            }
        };
        let count = usize::try_from((last - first) / step + 1)
            .map_err(|_| ExportError::unusable(path, "too many frames"))?;
        let grid = FrameGrid {
            first_frame: first,
            step,
            count,
            device_rate_hz,
            t0_s: t0,
        };
        let tolerance = 0.25 / device_rate_hz;
        for &(frame, t) in frames {
            let expected = t0 + (frame - first) as f64 / device_rate_hz;
            if (t - expected).abs() > tolerance {
                return Err(ExportError::unusable(
                    path,
                    format!(
                        "frame {frame} is at t_s {t:.6}, but the frame counter at {device_rate_hz:.3} Hz puts it at {expected:.6}: the times are not the device clock's, so no constant rate can be written"
                    ),
                ));
            }
        }
        Ok(grid)
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_eighth_frame_with_one_lost_is_a_30_hz_grid_with_a_hole() {
        let frames: Vec<(u64, f64)> = [0u64, 8, 16, 32, 40]
            .iter()
            .map(|&f| (f + 100, f as f64 / 240.0))
            .collect();
        let g = FrameGrid::of(Path::new("j.csv"), &frames, None).unwrap();
        assert_eq!((g.step, g.count), (8, 6));
        assert!((g.rate_hz() - 30.0).abs() < 1e-9);
        // The lost frame is on the grid: an empty grid frame.
        assert_eq!(g.index(124), Some(3));
        assert_eq!(g.index(132), Some(4));
        assert_eq!(g.index(131), None);
        assert!((g.time_s(5) - 40.0 / 240.0).abs() < 1e-12);
    }

    #[test]
    fn a_single_frame_needs_the_rate_and_host_clock_times_are_refused() {
        let e = FrameGrid::of(Path::new("j.csv"), &[(5, 0.0)], None).unwrap_err();
        assert!(e.to_string().contains("--rate"), "{e}");
        let g = FrameGrid::of(Path::new("j.csv"), &[(5, 0.0)], Some(240.0)).unwrap();
        assert_eq!(g.count, 1);
        let jittery = [(0, 0.0), (1, 0.004), (2, 0.0125), (3, 0.0125)];
        let e = FrameGrid::of(Path::new("j.csv"), &jittery, None).unwrap_err();
        assert!(e.to_string().contains("not the device clock"), "{e}");
    }
}
