//! The points of a `joints.csv` (a single digit's or a hand's) on a frame grid: what
//! C3D and TRC files hold.

use crate::error::ExportError;
use crate::grid::FrameGrid;
use phalanx_core::capture::JointSample;
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::HandJointSample;
use phalanx_core::math::Point3;
use phalanx_core::sample::Joint;
use std::path::Path;

/// Points (markers) sampled on a frame grid, millimetres; `None` where a point is
/// missing from a frame (never made up).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTable {
    /// The point labels, in column order.
    pub labels: Vec<String>,
    /// The frames.
    pub grid: FrameGrid,
    /// `points[k][j]`: point `j` at grid frame `k`.
    pub points: Vec<Vec<Option<Point3>>>,
}

impl MarkerTable {
    /// The joints of `joints.csv` (`mp`, `pip`, `dip`, `tip`, in that order) on the grid
    /// of its frames ([`FrameGrid::of`]; `rate_hz` is the device's, when the file
    /// cannot tell it).
    pub fn from_joints(
        path: &Path,
        joints: &[JointSample],
        rate_hz: Option<f64>,
    ) -> Result<Self, ExportError> {
        let labels = Joint::ALL.iter().map(|j| j.name().to_owned()).collect();
        let rows = joints.iter().map(|s| (s.frame, s.t_s, s.joint, s.position));
        Self::from_rows(path, labels, rows, rate_hz, |j| {
            Joint::ALL.iter().position(|&k| k == j)
        })
    }

    /// The joints of a hand's `joints.csv` (`DIGIT.JOINT`): a column per point of every
    /// digit in the file, thumb first, proximal to distal (`thumb.cmc`, …,
    /// `index.mp`, …), on the grid of its frames.
    pub fn from_hand_joints(
        path: &Path,
        joints: &[HandJointSample],
        rate_hz: Option<f64>,
    ) -> Result<Self, ExportError> {
        let mut digits: Vec<Digit> = joints.iter().map(|s| s.digit).collect();
        digits.sort();
        digits.dedup();
        let columns: Vec<(Digit, Joint)> = digits
            .iter()
            .flat_map(|&d| Joint::ALL.map(|j| (d, j)))
            .collect();
        let labels = columns.iter().map(|&(d, j)| d.qualified_joint(j)).collect();
        let rows = joints
            .iter()
            .map(|s| (s.frame, s.t_s, (s.digit, s.joint), s.position));
        Self::from_rows(path, labels, rows, rate_hz, |k| {
            columns.iter().position(|&c| c == k)
        })
    }

    fn from_rows<K: Copy>(
        path: &Path,
        labels: Vec<String>,
        rows: impl Iterator<Item = (u64, f64, K, Point3)> + Clone,
        rate_hz: Option<f64>,
        column: impl Fn(K) -> Option<usize>,
    ) -> Result<Self, ExportError> {
        let mut frames: Vec<(u64, f64)> = Vec::new();
        for (frame, t_s, _, _) in rows.clone() {
            if frames.last().is_none_or(|(f, _)| *f != frame) {
                frames.push((frame, t_s));
            }
        }
        let grid = FrameGrid::of(path, &frames, rate_hz)?;
        let mut points = vec![vec![None; labels.len()]; grid.count];
        for (frame, _, key, position) in rows {
            let k = grid.index(frame).ok_or_else(|| {
                ExportError::unusable(path, format!("frame {frame} is off the grid"))
            })?;
            let j = column(key).unwrap_or_default();
            points[k][j] = Some(position);
        }
        Ok(Self {
            labels,
            grid,
            points,
        })
    }

    /// Grid frames in which at least one point is missing.
    pub fn frames_with_gaps(&self) -> usize {
        self.points
            .iter()
            .filter(|row| row.iter().any(Option::is_none))
            .count()
    }
}
