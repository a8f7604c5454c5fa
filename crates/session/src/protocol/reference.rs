//! The static reference posture (thesis 2-2-3): hand flat on the table, finger
//! stretched, every receiver still. Its frames fix each receiver-to-segment
//! calibration and the zero of the grasp's flexion counter; the gate is the
//! worst receiver's RMS deviation over the whole recording.

use super::{Blocked, Protocol, Quality, Record, RecordingFile, Step, rebased};
use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::pose::mean_rotation;
use phalanx_core::sample::{Frame, Segment};

impl Protocol {
    /// The stillness figure: live (over the sliding window) while the step is
    /// current and not yet recorded or recording, else over the recording.
    pub(super) fn reference_quality(&self) -> Option<Quality> {
        let live = self.current == Step::Reference
            && (self.reference_frames.is_empty() || self.active.is_some());
        let still = if live {
            self.stillness.stillness_mm()
        } else {
            self.reference_still.stillness_mm()
        };
        still.map(|value| Quality {
            name: "stillness",
            value,
            unit: "mm",
            limit: self.gates.still_rms_mm,
            lower_is_better: true,
        })
    }

    /// The positions of the hand's receivers in a frame (stillness input).
    pub(super) fn hand_positions(&self, frame: &Frame) -> Vec<Option<Vector3>> {
        [
            Segment::Dorsum,
            Segment::Proximal,
            Segment::Middle,
            Segment::Distal,
        ]
        .into_iter()
        .filter_map(|seg| self.meta.stations.station(seg))
        .map(|st| frame.pose(st).map(|p| p.translation))
        .collect()
    }

    /// The distal-in-dorsum rotation at the reference posture, once captured.
    pub(super) fn reference_relative(&self) -> Option<Rotation3> {
        let d = self.meta.stations.station(Segment::Dorsum)?;
        let t = self.meta.stations.station(Segment::Distal)?;
        let rel: Vec<Rotation3> = self
            .reference_frames
            .iter()
            .filter_map(|f| Some(f.pose(d)?.rotation.inverse() * f.pose(t)?.rotation))
            .collect();
        mean_rotation(&rel)
    }

    /// Forgets the reference recording.
    pub(super) fn clear_reference(&mut self) {
        self.reference_frames.clear();
        self.reference_still.clear();
    }

    /// Takes one frame of the reference recording; true once it covers the
    /// duration asked for.
    pub(super) fn record_reference(
        &mut self,
        frame: &Frame,
        positions: Vec<Option<Vector3>>,
        start: f64,
        covered_s: f64,
    ) -> (Record, bool) {
        self.reference_still.push(frame.t_s, positions);
        self.reference_frames.push(frame.clone());
        let record = rebased(RecordingFile::Reference, None, frame, start);
        (record, covered_s >= self.gates.reference_duration_s)
    }

    /// The reference gate: recorded, and the hand still over the whole recording.
    pub(super) fn check_reference(&self) -> Result<(), Blocked> {
        if self.reference_frames.is_empty() {
            return Err(Blocked::NothingRecorded {
                step: Step::Reference,
            });
        }
        let stillness_mm = self.reference_still.stillness_mm().unwrap_or(f64::INFINITY);
        if stillness_mm > self.gates.still_rms_mm {
            return Err(Blocked::HandMoving {
                stillness_mm,
                limit_mm: self.gates.still_rms_mm,
            });
        }
        Ok(())
    }
}
