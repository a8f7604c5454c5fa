//! The live quality figures behind the protocol's gates: simple, closed-form
//! estimates that can be updated at 240 Hz while a step records.
//!
//! They are the protocol's own, deliberately light: the model builder re-derives
//! everything from the recorded files with phalanx-core's full methods.

use phalanx_core::math::{Matrix3, Point3, Rotation3, Vector3};
use phalanx_core::pose::{Pose, angle_between};
use std::collections::VecDeque;

/// The stylus pivot solved from running sums (thesis 3-1-1, METHODS §3).
///
/// Each frame says `t_i + R_i q = p`; the least-squares solution of the stacked
/// system `[R_i  −I] [q; p] = −t_i` only needs `n`, `S = Σ R_i`, `Σ t_i`,
/// `Σ R_iᵀ t_i` and `Σ |t_i|²`, so the live figure costs the same at frame ten
/// and at frame ten thousand. Eliminating `p = (Σ t + S q) / n` leaves the 3×3
/// system `(n I − Sᵀ S / n) q = Sᵀ Σ t / n − Σ Rᵀ t`.
#[derive(Debug, Clone, Default)]
pub struct PivotAccumulator {
    n: usize,
    sum_r: Matrix3,
    sum_t: Vector3,
    sum_rt_t: Vector3,
    sum_t2: f64,
    first: Option<Rotation3>,
    max_swing_rad: f64,
}

/// A pivot solution and its residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PivotSolution {
    /// The stylus tip in the stylus receiver's frame, mm.
    pub tip_in_sensor_mm: Vector3,
    /// The pivot point in the world frame, mm.
    pub pivot_mm: Point3,
    /// RMS of `|t_i + R_i q − p|` over the frames, mm.
    pub rms_mm: f64,
    /// Frames used.
    pub frames: usize,
}

impl PivotAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self {
            sum_r: Matrix3::zeros(),
            ..Self::default()
        }
    }

    /// Adds one stylus receiver pose.
    pub fn push(&mut self, pose: &Pose) {
        let r = pose.rotation.matrix();
        let t = pose.translation;
        self.n += 1;
        self.sum_r += r;
        self.sum_t += t;
        self.sum_rt_t += r.transpose() * t;
        self.sum_t2 += t.norm_squared();
        match &self.first {
            None => self.first = Some(pose.rotation),
            Some(first) => {
                self.max_swing_rad = self.max_swing_rad.max(angle_between(first, &pose.rotation));
            }
        }
    }

    /// Frames so far.
    pub fn frames(&self) -> usize {
        self.n
    }

    /// The largest rotation of the stylus away from its first pose, degrees:
    /// a pivot is only determined when the stylus has been swung.
    pub fn swing_deg(&self) -> f64 {
        self.max_swing_rad.to_degrees()
    }

    /// The least-squares pivot, or `None` while the system is singular (fewer
    /// than two distinct orientations).
    pub fn solve(&self) -> Option<PivotSolution> {
        if self.n < 2 {
            return None;
        }
        let n = self.n as f64;
        let s = self.sum_r;
        let m = Matrix3::identity() * n - s.transpose() * s / n;
        // The smallest eigenvalue of `m` / n measures how far the orientations are
        // from all being equal; below this the tip is not determined.
        let min_eig = m.symmetric_eigenvalues().min();
        // Written so that a NaN eigenvalue also refuses.
        if min_eig.is_nan() || min_eig / n <= 1e-4 {
            return None;
        }
        let rhs = s.transpose() * self.sum_t / n - self.sum_rt_t;
        let q = m.try_inverse()? * rhs;
        let p = (self.sum_t + s * q) / n;
        // Σ|R q + t − p|² expanded into the running sums.
        let sum_sq = n * q.norm_squared() + self.sum_t2 + n * p.norm_squared()
            - 2.0 * p.dot(&self.sum_t)
            + 2.0 * q.dot(&self.sum_rt_t)
            - 2.0 * q.dot(&(s.transpose() * p));
        Some(PivotSolution {
            tip_in_sensor_mm: q,
            pivot_mm: Point3::from(p),
            rms_mm: (sum_sq.max(0.0) / n).sqrt(),
            frames: self.n,
        })
    }
}

/// RMS distance of points from their mean, mm (`None` when empty).
pub fn rms_spread_mm(points: &[Point3]) -> Option<f64> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().map(|p| p.coords).sum::<Vector3>() / n;
    let sum_sq: f64 = points
        .iter()
        .map(|p| (p.coords - mean).norm_squared())
        .sum();
    Some((sum_sq / n).sqrt())
}

/// The mean of points (`None` when empty).
pub fn mean_point(points: &[Point3]) -> Option<Point3> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    Some(Point3::from(
        points.iter().map(|p| p.coords).sum::<Vector3>() / n,
    ))
}

/// Stillness of the hand over a sliding window of device time: for each hand
/// receiver, the RMS deviation of its positions from their mean; the figure is
/// the worst receiver's, so that one moving finger segment is enough to fail.
#[derive(Debug, Clone)]
pub struct StillnessWindow {
    window_s: f64,
    /// `(t_s, positions per watched receiver, in the order given)`.
    frames: VecDeque<(f64, Vec<Option<Vector3>>)>,
}

impl StillnessWindow {
    /// A window of `window_s` seconds.
    pub fn new(window_s: f64) -> Self {
        Self {
            window_s,
            frames: VecDeque::new(),
        }
    }

    /// Adds one frame's positions of the watched receivers (`None`: dropped out).
    pub fn push(&mut self, t_s: f64, positions: Vec<Option<Vector3>>) {
        // A device clock that jumps back is a new stream: the old window says nothing about it.
        if self.frames.back().is_some_and(|(t, _)| *t > t_s) {
            self.frames.clear();
        }
        self.frames.push_back((t_s, positions));
        while self
            .frames
            .front()
            .is_some_and(|(t, _)| t_s - *t > self.window_s)
        {
            self.frames.pop_front();
        }
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.frames.clear();
    }

    /// The time the window currently spans, seconds.
    pub fn span_s(&self) -> f64 {
        match (self.frames.front(), self.frames.back()) {
            (Some((a, _)), Some((b, _))) => b - a,
            _ => 0.0,
        }
    }

    /// The worst receiver's RMS deviation over the window, mm (`None` when empty).
    pub fn stillness_mm(&self) -> Option<f64> {
        let receivers = self.frames.back()?.1.len();
        (0..receivers)
            .filter_map(|k| {
                let points: Vec<Point3> = self
                    .frames
                    .iter()
                    .filter_map(|(_, ps)| ps.get(k).copied().flatten())
                    .map(Point3::from)
                    .collect();
                rms_spread_mm(&points)
            })
            .reduce(f64::max)
    }
}

/// Live grasp cycle counting from the angle between the fingertip and dorsum
/// receivers (thesis 3-2-2, METHODS §6, before any axis is known: the magnitude of
/// the relative rotation away from the extended finger).
///
/// A cycle is one flexion followed by one extension: the angle must rise above
/// 60 % of the range seen so far and then fall below 30 % of it, with the range
/// at least `min_range_deg`, so that sway and noise never count.
#[derive(Debug, Clone)]
pub struct CycleCounter {
    baseline: Option<Rotation3>,
    min_range_rad: f64,
    max_rad: f64,
    flexed: bool,
    cycles: usize,
    last_angle_rad: Option<f64>,
}

impl CycleCounter {
    /// A counter; `baseline` is the distal-in-dorsum rotation of the extended
    /// finger (the reference posture), or `None` to take the first frame's.
    pub fn new(baseline: Option<Rotation3>, min_range_deg: f64) -> Self {
        Self {
            baseline,
            min_range_rad: min_range_deg.to_radians(),
            max_rad: 0.0,
            flexed: false,
            cycles: 0,
            last_angle_rad: None,
        }
    }

    /// Adds one frame's dorsum and distal receiver poses; returns the angle, radians.
    pub fn push(&mut self, dorsum: &Pose, distal: &Pose) -> f64 {
        let relative = dorsum.rotation.inverse() * distal.rotation;
        let baseline = *self.baseline.get_or_insert(relative);
        let angle = angle_between(&baseline, &relative);
        self.max_rad = self.max_rad.max(angle);
        if self.max_rad >= self.min_range_rad {
            if !self.flexed && angle > 0.6 * self.max_rad {
                self.flexed = true;
            } else if self.flexed && angle < 0.3 * self.max_rad {
                self.flexed = false;
                self.cycles += 1;
            }
        }
        self.last_angle_rad = Some(angle);
        angle
    }

    /// Complete cycles so far.
    pub fn cycles(&self) -> usize {
        self.cycles
    }

    /// The largest flexion seen, degrees.
    pub fn range_deg(&self) -> f64 {
        self.max_rad.to_degrees()
    }

    /// The latest angle, degrees.
    pub fn angle_deg(&self) -> Option<f64> {
        self.last_angle_rad.map(f64::to_degrees)
    }
}

/// The visual metronome of the grasp step: flex during the first half of each
/// period, extend during the second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metronome {
    /// The period, seconds (the thesis asks for two).
    pub period_s: f64,
    /// Time since the grasp recording started, seconds.
    pub elapsed_s: f64,
}

impl Metronome {
    /// The beat number (0-based), i.e. the cycle the tempo is in.
    pub fn beat(&self) -> u64 {
        if self.period_s > 0.0 && self.elapsed_s > 0.0 {
            // Truncation is the intent: the beat is the whole periods elapsed.
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let beat = (self.elapsed_s / self.period_s).floor() as u64;
            beat
        } else {
            0
        }
    }

    /// Position within the period, 0 to 1.
    pub fn phase(&self) -> f64 {
        if self.period_s > 0.0 {
            (self.elapsed_s / self.period_s).rem_euclid(1.0)
        } else {
            0.0
        }
    }

    /// Whether the tempo asks for flexion now (else extension).
    pub fn flexing(&self) -> bool {
        self.phase() < 0.5
    }
}
