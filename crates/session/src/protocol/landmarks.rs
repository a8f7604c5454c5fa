//! The dorsal landmarks (thesis 3-2-1): the stylus tip held on `tip`, `dip`,
//! `pip` and `mp` in turn, each averaged in the receiver of the segment under
//! it; its repeatability (the spread of the tip points in that frame) is the
//! gate. `landmarks.csv` is long format grouped by label: a recaptured label
//! restarts the file with the other labels' rows replayed, and frame numbers
//! and times never go back within it (FORMATS.md, landmarks.csv).

use super::{Active, Blocked, Protocol, Quality, Record, RecordingFile, Step, figures, rebased};
use phalanx_core::capture::LandmarkRecording;
use phalanx_core::digit::Digit;
use phalanx_core::math::Point3;
use phalanx_core::model::landmark_carrier;
use phalanx_core::sample::{Frame, Joint, Segment};

/// The landmarks of the protocol, distal to proximal as they are digitised.
pub const LANDMARK_JOINTS: [Joint; 4] = [Joint::Tip, Joint::Dip, Joint::Pip, Joint::Mp];

/// The labels of [`LANDMARK_JOINTS`] as `landmarks.csv` writes them.
pub const LANDMARKS: [&str; 4] = ["tip", "dip", "pip", "mp"];

/// One landmark's frames as the protocol holds them: parsed once, when captured
/// or read back from the folder.
#[derive(Debug, Clone)]
pub(super) struct Captured {
    /// The joint whose dorsal skin point it is.
    pub joint: Joint,
    /// Its frames, shifted to run on from the landmarks before it.
    pub frames: Vec<Frame>,
}

impl Captured {
    /// The protocol's landmark of a recording read from `landmarks.csv`, its
    /// label the digit's own (a thumb's `cmc`, `mp`, `ip`, `tip`; a finger's
    /// bare joint names); `None` for a label that is not a joint's (the file
    /// may carry targets too).
    pub fn from_recording(rec: &LandmarkRecording, digit: Digit) -> Option<Self> {
        Some(Self {
            joint: digit.joint_slot(&rec.label)?,
            frames: rec.frames.clone(),
        })
    }

    /// As the model builder takes it (the digit's own label).
    pub fn to_recording(&self, digit: Digit) -> LandmarkRecording {
        LandmarkRecording {
            label: digit.joint_name(self.joint).to_owned(),
            frames: self.frames.clone(),
        }
    }
}

/// One landmark's capture, as the landmarks table shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkStatus {
    /// The landmark's joint.
    pub joint: Joint,
    /// Its label: `tip`, `dip`, `pip` or `mp` (a thumb's `tip`, `ip`, `mp`, `cmc`).
    pub label: &'static str,
    /// Frames captured (0: not captured).
    pub frames: usize,
    /// RMS spread of the tip points in the landmark's receiver frame, mm.
    pub repeatability_mm: Option<f64>,
    /// The averaged landmark in the world frame, mm.
    pub world_mm: Option<Point3>,
}

impl Protocol {
    /// The label being captured, while a landmark records.
    pub fn capturing_landmark(&self) -> Option<&'static str> {
        let digit = self.digit();
        self.active.as_ref()?.label.map(|j| digit.joint_name(j))
    }

    /// The first landmark not yet captured, in protocol order.
    pub fn next_landmark(&self) -> Option<&'static str> {
        let digit = self.digit();
        self.next_landmark_joint().map(|j| digit.joint_name(j))
    }

    /// The session's digit: its `finger` (`index` when that names no digit, as
    /// the single-finger protocol has always read it). Landmark labels are
    /// its own (`Digit::joint_name`): a finger's the bare joint names.
    pub fn digit(&self) -> Digit {
        self.meta.finger.parse().unwrap_or(Digit::Index)
    }

    /// The first landmark not yet captured, in protocol order, as its joint.
    pub fn next_landmark_joint(&self) -> Option<Joint> {
        LANDMARK_JOINTS
            .into_iter()
            .find(|&j| self.captured(j).is_none())
    }

    /// Every landmark's capture, in protocol order.
    pub fn landmark_statuses(&self) -> Vec<LandmarkStatus> {
        let digit = self.digit();
        LANDMARK_JOINTS
            .into_iter()
            .map(|joint| {
                let rec = self.captured(joint);
                let (repeatability_mm, world_mm) = rec
                    .and_then(|r| self.landmark_figures(r))
                    .map_or((None, None), |(s, w)| (Some(s), Some(w)));
                LandmarkStatus {
                    joint,
                    label: digit.joint_name(joint),
                    frames: rec.map_or(0, |r| r.frames.len()),
                    repeatability_mm,
                    world_mm,
                }
            })
            .collect()
    }

    /// Captures the landmark of a label (`tip`, `dip`, `pip` or `mp`; the
    /// thumb's `tip`, `ip`, `mp`, `cmc`): see [`Protocol::capture_joint`]. Any
    /// other label is refused.
    pub fn capture_landmark(&mut self, label: &str) -> Result<Vec<Record>, Blocked> {
        self.require_current("Capture", Step::Landmarks)?;
        let joint = self
            .digit()
            .joint_slot(label)
            .ok_or_else(|| Blocked::UnknownLandmark {
                label: label.to_owned(),
            })?;
        self.capture_joint(joint)
    }

    /// Captures one landmark (again, if it was captured before): the next
    /// `landmark_duration_s` of frames are its rows in `landmarks.csv`.
    pub fn capture_joint(&mut self, joint: Joint) -> Result<Vec<Record>, Blocked> {
        self.require_current("Capture", Step::Landmarks)?;
        if self.active.is_some() {
            return Err(Blocked::StillRecording {
                step: Step::Landmarks,
            });
        }
        let mut out = Vec::new();
        let recapture = self.captured(joint).is_some();
        if recapture || self.landmarks.is_empty() {
            // The file is long format grouped by label: a recaptured label
            // restarts it with the other labels' rows replayed, in capture order.
            self.landmarks.retain(|r| r.joint != joint);
            out.push(Record::Begin(RecordingFile::Landmarks));
            let t0 = self.landmarks_t0();
            let digit = self.digit();
            for rec in &self.landmarks {
                for f in &rec.frames {
                    out.push(rebased(
                        RecordingFile::Landmarks,
                        Some(digit.joint_name(rec.joint).to_owned()),
                        f,
                        t0.unwrap_or(f.t_s),
                    ));
                }
            }
        }
        self.landmarks.push(Captured {
            joint,
            frames: Vec::new(),
        });
        self.active = Some(Active {
            file: RecordingFile::Landmarks,
            label: Some(joint),
            start_t_s: None,
            frames: 0,
            shift: None,
        });
        Ok(out)
    }

    /// Takes one frame of the landmark being captured; true once it covers the
    /// duration asked for.
    pub(super) fn record_landmark(&mut self, frame: &Frame, covered_s: f64) -> (Record, bool) {
        let rate_hz = self.meta.rate_hz;
        let (joint, shift) = match self.active.as_mut() {
            Some(active) => {
                let joint = active.label;
                let shift = *active
                    .shift
                    .get_or_insert_with(|| landmark_shift(&self.landmarks, joint, frame, rate_hz));
                (joint, shift)
            }
            None => (None, (0, 0.0)),
        };
        let frame = &shifted(frame, shift);
        let t0 = self.landmarks_t0().unwrap_or(frame.t_s);
        if let Some(rec) = self.landmarks.iter_mut().find(|r| Some(r.joint) == joint) {
            rec.frames.push(frame.clone());
        }
        let digit = self.digit();
        let label = joint.map(|j| digit.joint_name(j).to_owned());
        let record = rebased(RecordingFile::Landmarks, label, frame, t0);
        (record, covered_s >= self.gates.landmark_duration_s)
    }

    /// A landmark stopped before its time is still a capture: its spread
    /// decides. One stopped before any frame is no capture.
    pub(super) fn end_landmark(&mut self, joint: Joint) {
        self.landmarks
            .retain(|r| r.joint != joint || !r.frames.is_empty());
    }

    /// The landmarks' figure: the worst spread of those captured.
    pub(super) fn landmarks_quality(&self) -> Option<Quality> {
        let worst = self
            .landmark_statuses()
            .iter()
            .filter_map(|l| l.repeatability_mm)
            .reduce(f64::max)?;
        Some(Quality {
            name: "worst landmark spread",
            value: worst,
            unit: "mm",
            limit: self.gates.landmark_repeatability_mm,
            lower_is_better: true,
        })
    }

    /// The landmarks gate: all four captured, each seen and repeatable.
    pub(super) fn check_landmarks(&self) -> Result<(), Blocked> {
        let missing: Vec<Joint> = LANDMARK_JOINTS
            .into_iter()
            .filter(|&j| self.captured(j).is_none())
            .collect();
        if !missing.is_empty() {
            return Err(Blocked::LandmarkMissing { labels: missing });
        }
        for status in self.landmark_statuses() {
            let Some(spread) = status.repeatability_mm else {
                return Err(Blocked::LandmarkUnseen {
                    label: status.joint,
                    segment: landmark_carrier(status.joint),
                });
            };
            if spread > self.gates.landmark_repeatability_mm {
                return Err(Blocked::LandmarkRepeatability {
                    label: status.joint,
                    repeatability_mm: spread,
                    limit_mm: self.gates.landmark_repeatability_mm,
                });
            }
        }
        Ok(())
    }

    /// A landmark's capture, if any.
    fn captured(&self, joint: Joint) -> Option<&Captured> {
        self.landmarks.iter().find(|r| r.joint == joint)
    }

    /// Repeatability (spread in the landmark's receiver frame) and world mean.
    fn landmark_figures(&self, rec: &Captured) -> Option<(f64, Point3)> {
        let q = Point3::from(self.pivot()?.tip_in_sensor_mm);
        let stylus = self.meta.stations.station(Segment::Stylus)?;
        // The receiver of the segment under the landmark (FORMATS.md,
        // landmarks.csv); the dorsum's while that one is unmapped.
        let carrier = self
            .meta
            .stations
            .station(landmark_carrier(rec.joint))
            .or_else(|| self.meta.stations.station(Segment::Dorsum))?;
        let mut local = Vec::new();
        let mut world = Vec::new();
        for f in &rec.frames {
            let (Some(s), Some(c)) = (f.pose(stylus), f.pose(carrier)) else {
                continue;
            };
            let p = s.transform_point(&q);
            world.push(p);
            local.push(c.inverse_transform_point(&p));
        }
        Some((
            figures::rms_spread_mm(&local)?,
            figures::mean_point(&world)?,
        ))
    }

    /// The time of the earliest landmark frame: `landmarks.csv` runs from it.
    fn landmarks_t0(&self) -> Option<f64> {
        self.landmarks
            .iter()
            .filter_map(|r| r.frames.first())
            .map(|f| f.t_s)
            .reduce(f64::min)
    }
}

/// The shift that puts a landmark capture starting at `first` after every
/// other label's frames (frame numbers and device time never go back within
/// `landmarks.csv`); none when the device's clock already runs on.
fn landmark_shift(
    landmarks: &[Captured],
    joint: Option<Joint>,
    first: &Frame,
    rate_hz: f64,
) -> (u64, f64) {
    let last = landmarks
        .iter()
        .filter(|r| Some(r.joint) != joint)
        .filter_map(|r| r.frames.last())
        .max_by_key(|f| f.frame);
    let Some(last) = last else {
        return (0, 0.0);
    };
    if first.frame > last.frame && first.t_s > last.t_s {
        return (0, 0.0);
    }
    // Saturating: a landmarks.csv reopened from disk may end at any counter.
    let frames = last.frame.saturating_add(1).saturating_sub(first.frame);
    let t_s = (last.t_s + 1.0 / rate_hz.max(1.0) - first.t_s).max(0.0);
    (frames, t_s)
}

fn shifted(frame: &Frame, (frames, t_s): (u64, f64)) -> Frame {
    let mut frame = frame.clone();
    if frames == 0 && t_s == 0.0 {
        return frame;
    }
    // At the counter's end the frame repeats the last one's number, which the
    // writer refuses with the file and line rather than wrapping around.
    frame.frame = frame.frame.saturating_add(frames);
    frame.t_s += t_s;
    for s in &mut frame.samples {
        s.frame = frame.frame;
        s.t_s = frame.t_s;
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(frame: u64, t_s: f64) -> Frame {
        Frame {
            frame,
            t_s,
            samples: Vec::new(),
        }
    }

    /// A landmarks.csv reopened from disk whose counter is at its end: the
    /// next capture is shifted as far as the counter goes, without overflow.
    #[test]
    fn a_landmark_after_the_counters_end_saturates() {
        let landmarks = [Captured {
            joint: Joint::Tip,
            frames: vec![frame(u64::MAX, 10.0)],
        }];
        let shift = landmark_shift(&landmarks, Some(Joint::Dip), &frame(5, 0.5), 240.0);
        assert_eq!(shift.0, u64::MAX - 5);
        let shifted = shifted(&frame(5, 0.5), shift);
        assert_eq!(shifted.frame, u64::MAX);
        assert!(shifted.t_s > 10.0);
    }

    #[test]
    fn the_labels_are_the_joints_names() {
        assert_eq!(LANDMARK_JOINTS.map(Joint::name), LANDMARKS);
    }
}
