//! The grasp (thesis 3-2-2, 4-1-2; METHODS.md §6): ten flexion-extension cycles
//! at a two-second tempo, the metronome that paces them, and the live cycle
//! counter on the distal-to-dorsum angle from the reference posture. The
//! recording runs on for a tail after the last cycle so that the model's cycle
//! extraction sees the whole extension.

use super::figures::{CycleCounter, Metronome};
use super::{Blocked, Protocol, Quality, Record, RecordingFile, Step, rebased};
use phalanx_core::sample::{Frame, Segment};

impl Protocol {
    /// The grasp cycles counted so far.
    pub fn cycles(&self) -> usize {
        self.grasp.cycles()
    }

    /// The latest distal-to-dorsum angle of the grasp, degrees.
    pub fn grasp_angle_deg(&self) -> Option<f64> {
        self.grasp.angle_deg()
    }

    /// The metronome, while the grasp records.
    pub fn metronome(&self) -> Option<Metronome> {
        let active = self.active.as_ref()?;
        if active.file != RecordingFile::Grasp {
            return None;
        }
        let elapsed_s = match (active.start_t_s, self.last_t_s) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        Some(Metronome {
            period_s: self.gates.grasp_period_s,
            elapsed_s,
        })
    }

    /// The grasp's figure: cycles counted against cycles asked for.
    pub(super) fn grasp_quality(&self) -> Quality {
        Quality {
            name: "grasp cycles",
            value: self.grasp.cycles() as f64,
            unit: "cycles",
            limit: self.gates.grasp_cycles as f64,
            lower_is_better: false,
        }
    }

    /// Forgets the grasp recording; the counter's zero is the reference
    /// posture's relative rotation when given.
    pub(super) fn clear_grasp(&mut self, reference: Option<phalanx_core::math::Rotation3>) {
        self.grasp_frames.clear();
        self.grasp_done_t_s = None;
        self.grasp = CycleCounter::new(reference, self.gates.min_cycle_range_deg);
    }

    /// Takes one frame of the grasp; true once the tail after the last cycle
    /// asked for has been recorded.
    pub(super) fn record_grasp(&mut self, frame: &Frame, start: f64) -> (Record, bool) {
        let st = &self.meta.stations;
        if let (Some(d), Some(t)) = (
            st.station(Segment::Dorsum).and_then(|s| frame.pose(s)),
            st.station(Segment::Distal).and_then(|s| frame.pose(s)),
        ) {
            self.grasp.push(d, t);
        }
        self.grasp_frames.push(frame.clone());
        let record = rebased(RecordingFile::Grasp, None, frame, start);
        let mut stop = false;
        if self.grasp.cycles() >= self.gates.grasp_cycles {
            let done_at = *self.grasp_done_t_s.get_or_insert(frame.t_s);
            stop = frame.t_s - done_at >= self.gates.grasp_tail_s;
        }
        (record, stop)
    }

    /// The grasp gate: recorded, with the cycles asked for.
    pub(super) fn check_grasp(&self) -> Result<(), Blocked> {
        if self.grasp_frames.is_empty() {
            return Err(Blocked::NothingRecorded { step: Step::Grasp });
        }
        if self.grasp.cycles() < self.gates.grasp_cycles {
            return Err(Blocked::TooFewCycles {
                cycles: self.grasp.cycles(),
                needed: self.gates.grasp_cycles,
            });
        }
        Ok(())
    }
}
