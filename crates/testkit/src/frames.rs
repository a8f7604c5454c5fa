//! Frames compared sample by sample: what a writer wrote against what its reader
//! read back, what a device sent against what the simulator produced.

use phalanx_core::pose::angle_between;
use phalanx_core::sample::Frame;

/// How far two frames may differ and still be the same. Each test states its own,
/// derived from what lies between the two (six written decimals, `f32` on the
/// link, a foreign format's precision).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Largest difference of the frames' times, seconds.
    pub t_s: f64,
    /// Largest difference of any position coordinate, mm.
    pub position_mm: f64,
    /// Largest angle between the orientations, radians.
    pub rotation_rad: f64,
    /// Whether the frame numbers must be equal (frame and samples).
    pub frame_numbers: bool,
    /// Whether the samples' flags must be equal.
    pub flags: bool,
}

impl Tolerance {
    /// Equal frame numbers and flags, and the given bounds.
    pub const fn new(t_s: f64, position_mm: f64, rotation_rad: f64) -> Self {
        Self {
            t_s,
            position_mm,
            rotation_rad,
            frame_numbers: true,
            flags: true,
        }
    }

    /// The same bounds without comparing frame numbers (a format that renumbers).
    #[must_use]
    pub const fn ignoring_frame_numbers(self) -> Self {
        Self {
            frame_numbers: false,
            ..self
        }
    }

    /// The same bounds without comparing flags (a format that does not carry them).
    #[must_use]
    pub const fn ignoring_flags(self) -> Self {
        Self {
            flags: false,
            ..self
        }
    }
}

/// How `b` differs from `a` beyond `tol`, or `None` when they are the same: the
/// same stations in the same order, each pose within the bounds.
pub fn frame_difference(a: &Frame, b: &Frame, tol: &Tolerance) -> Option<String> {
    if tol.frame_numbers && a.frame != b.frame {
        return Some(format!("frame {} vs {}", a.frame, b.frame));
    }
    if (a.t_s - b.t_s).abs() > tol.t_s {
        return Some(format!("frame {}: t_s {} vs {}", a.frame, a.t_s, b.t_s));
    }
    let stations = |f: &Frame| f.samples.iter().map(|s| s.station).collect::<Vec<_>>();
    if stations(a) != stations(b) {
        return Some(format!(
            "frame {}: stations {:?} vs {:?}",
            a.frame,
            stations(a),
            stations(b)
        ));
    }
    for (sa, sb) in a.samples.iter().zip(&b.samples) {
        let at = format!("frame {} station {}", a.frame, sa.station);
        if tol.flags && sa.flag != sb.flag {
            return Some(format!("{at}: flag {:?} vs {:?}", sa.flag, sb.flag));
        }
        if tol.frame_numbers && sb.frame != a.frame {
            return Some(format!("{at}: the sample says frame {}", sb.frame));
        }
        let dp = (sa.pose.translation - sb.pose.translation).amax();
        if dp > tol.position_mm {
            return Some(format!("{at}: position off by {dp} mm"));
        }
        let da = angle_between(&sa.pose.rotation, &sb.pose.rotation);
        if da > tol.rotation_rad {
            return Some(format!("{at}: orientation off by {da} rad"));
        }
    }
    None
}

/// Asserts that `b` holds the frames of `a` within `tol`, naming `what` and the
/// first difference when not.
pub fn assert_frames_close(what: &str, a: &[Frame], b: &[Frame], tol: &Tolerance) {
    assert_eq!(a.len(), b.len(), "{what}: frame count");
    for (fa, fb) in a.iter().zip(b) {
        if let Some(d) = frame_difference(fa, fb, tol) {
            panic!("{what}: {d}");
        }
    }
}

/// `frames` with only the samples of the receivers on `kept` (by `map`); a frame left
/// empty goes, as a reader leaves out a frame of unmapped stations only.
pub fn only_segments(
    frames: &[Frame],
    map: &phalanx_core::sample::StationMap,
    kept: &[phalanx_core::sample::Segment],
) -> Vec<Frame> {
    frames
        .iter()
        .map(|f| Frame {
            samples: f
                .samples
                .iter()
                .filter(|s| {
                    map.segment(s.station)
                        .is_some_and(|seg| kept.contains(&seg))
                })
                .copied()
                .collect(),
            ..f.clone()
        })
        .filter(|f| !f.samples.is_empty())
        .collect()
}

/// What a model build reads of `capture` (`phalanx_core::model::BUILD_READS`): of the
/// step recordings only the receivers it uses, the landmarks whole, no trials.
pub fn build_reads(capture: &phalanx_core::capture::Capture) -> phalanx_core::capture::Capture {
    phalanx_core::model::BUILD_READS.project(capture)
}

#[cfg(test)]
mod tests {
    use super::*;
    use phalanx_core::math::Vector3;
    use phalanx_core::pose::{Euler, Pose};

    fn frame(x: f64, flag: Option<char>) -> Frame {
        let mut f = Frame::new(3, 0.0125);
        let pose = Pose::from_liberty(Vector3::new(x, 2.0, 3.0), Euler::from_deg(10.0, 0.0, 0.0));
        f.insert(1, pose, flag);
        f
    }

    #[test]
    fn a_difference_beyond_a_bound_is_named_and_one_within_is_not() {
        let tol = Tolerance::new(1e-6, 1e-3, 1e-6);
        assert_eq!(
            frame_difference(&frame(1.0, None), &frame(1.0005, None), &tol),
            None
        );
        let d = frame_difference(&frame(1.0, None), &frame(1.01, None), &tol).unwrap_or_default();
        assert!(d.contains("position off"), "{d}");
        let d = frame_difference(&frame(1.0, None), &frame(1.0, Some('u')), &tol);
        assert!(d.is_some_and(|d| d.contains("flag")));
        let d = frame_difference(
            &frame(1.0, None),
            &frame(1.0, Some('u')),
            &tol.ignoring_flags(),
        );
        assert_eq!(d, None);
    }
}
