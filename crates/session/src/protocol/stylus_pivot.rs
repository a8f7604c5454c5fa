//! The stylus pivot calibration (thesis 3-1-1; METHODS.md §3): the stylus tip
//! held in a dimple while the stylus swings in a cone; the tip in the stylus
//! receiver's frame is the least-squares pivot, gated on its residual, its frame
//! count and how far the stylus swung.

use super::figures::{PivotAccumulator, PivotSolution};
use super::{Blocked, Protocol, Quality, Record, RecordingFile, Step, rebased};
use phalanx_core::math::Point3;
use phalanx_core::pivot::{PivotError, PivotFit, fit_pivot};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Segment};

impl Protocol {
    /// The stylus pivot so far (or accepted).
    pub fn pivot(&self) -> Option<PivotSolution> {
        self.pivot_tip.or_else(|| self.pivot.solve())
    }

    /// The accepted pivot calibration, with the method's quality figures.
    pub fn pivot_fit(&self) -> Option<&PivotFit> {
        self.pivot_fit.as_ref()
    }

    /// How far the stylus has swung in the pivot recording, degrees.
    pub fn pivot_swing_deg(&self) -> f64 {
        self.pivot.swing_deg()
    }

    /// The stylus tip in the world at a frame, once the pivot is known.
    pub fn stylus_tip(&self, frame: &Frame) -> Option<Point3> {
        let q = self.pivot()?.tip_in_sensor_mm;
        let stylus = frame.pose(self.meta.stations.station(Segment::Stylus)?)?;
        Some(stylus.transform_point(&Point3::from(q)))
    }

    /// The pivot's live figure: the running solution's RMS.
    pub(super) fn pivot_quality(&self) -> Option<Quality> {
        self.pivot().map(|s| Quality {
            name: "pivot RMS",
            value: s.rms_mm,
            unit: "mm",
            limit: self.gates.pivot_rms_mm,
            lower_is_better: true,
        })
    }

    /// Forgets the pivot recording and its solution.
    pub(super) fn clear_pivot(&mut self) {
        self.pivot = PivotAccumulator::new();
        self.pivot_frames.clear();
        self.pivot_tip = None;
        self.pivot_fit = None;
    }

    /// Takes one frame of the pivot recording.
    pub(super) fn record_pivot(&mut self, frame: &Frame, start: f64) -> Record {
        if let Some(p) = self
            .meta
            .stations
            .station(Segment::Stylus)
            .and_then(|st| frame.pose(st))
        {
            self.pivot.push(p);
        }
        self.pivot_frames.push(frame.clone());
        rebased(RecordingFile::StylusPivot, None, frame, start)
    }

    /// Keeps an accepted fit; the live solution follows it from now on.
    pub(super) fn set_pivot_fit(&mut self, fit: PivotFit) {
        self.pivot_tip = Some(PivotSolution {
            tip_in_sensor_mm: fit.tip_in_sensor_mm,
            pivot_mm: fit.pivot_world,
            rms_mm: fit.rms_mm,
            frames: fit.frames_used,
        });
        self.pivot_fit = Some(fit);
    }

    /// The pivot gate: enough frames, enough swing, and the method's fit within
    /// the RMS limit. Returns the fit the model will use.
    pub(super) fn check_pivot(&self) -> Result<PivotFit, Blocked> {
        if self.pivot_frames.is_empty() {
            return Err(Blocked::NothingRecorded {
                step: Step::StylusPivot,
            });
        }
        if self.pivot.frames() < self.gates.pivot_min_frames {
            return Err(Blocked::TooFewFrames {
                got: self.pivot.frames(),
                needed: self.gates.pivot_min_frames,
            });
        }
        if self.pivot.swing_deg() < self.gates.pivot_min_swing_deg {
            return Err(Blocked::TooLittleSwing {
                swing_deg: self.pivot.swing_deg(),
                needed_deg: self.gates.pivot_min_swing_deg,
            });
        }
        // The gate uses the method's own fit (METHODS §3: least squares, frames
        // beyond 3 RMS rejected, solved again), the one the model will use.
        let poses = self.stylus_poses();
        let fit = match fit_pivot(&poses) {
            Ok(fit) => fit,
            Err(PivotError::TooFewFrames { frames, needed }) => {
                return Err(Blocked::TooFewFrames {
                    got: frames,
                    needed,
                });
            }
            Err(PivotError::DidNotSwing {
                swing_deg,
                needed_deg,
            }) => {
                return Err(Blocked::TooLittleSwing {
                    swing_deg,
                    needed_deg,
                });
            }
            Err(_) => return Err(Blocked::PivotUndetermined),
        };
        if fit.rms_mm > self.gates.pivot_rms_mm {
            return Err(Blocked::PivotRms {
                rms_mm: fit.rms_mm,
                limit_mm: self.gates.pivot_rms_mm,
            });
        }
        Ok(fit)
    }

    fn stylus_poses(&self) -> Vec<Pose> {
        let Some(st) = self.meta.stations.station(Segment::Stylus) else {
            return Vec::new();
        };
        self.pivot_frames
            .iter()
            .filter_map(|f| f.pose(st).copied())
            .collect()
    }
}
