//! The points of a `joints.csv` on a frame grid: what C3D and TRC files hold.

use crate::error::ExportError;
use crate::grid::FrameGrid;
use phalanx_core::capture::JointSample;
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
        let mut frames: Vec<(u64, f64)> = Vec::new();
        for s in joints {
            if frames.last().is_none_or(|(f, _)| *f != s.frame) {
                frames.push((s.frame, s.t_s));
            }
        }
        let grid = FrameGrid::of(path, &frames, rate_hz)?;
        let mut points = vec![vec![None; Joint::ALL.len()]; grid.count];
        for s in joints {
            let k = grid.index(s.frame).ok_or_else(|| {
                ExportError::unusable(path, format!("frame {} is off the grid", s.frame))
            })?;
            let j = Joint::ALL
                .iter()
                .position(|&j| j == s.joint)
                .unwrap_or_default();
            points[k][j] = Some(s.position);
        }
        Ok(Self {
            labels: Joint::ALL.iter().map(|j| j.name().to_owned()).collect(),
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
