//! One capture session in memory: what `phalanx-session` reads from and writes to
//! a session folder (FORMATS.md), what `synth` simulates and what `model` consumes.

use crate::math::{Point3, Vector3};
use crate::sample::{Frame, Hand, Joint, Segment, StationMap};
use serde::{Deserialize, Serialize};

/// The contents of `session.json`, without its `format` tag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionMeta {
    /// Subject identifier, e.g. `A`.
    pub subject: String,
    /// Which hand.
    pub hand: Hand,
    /// Which finger (`index`).
    pub finger: String,
    /// The device's sampling rate.
    pub rate_hz: f64,
    /// Segment roles to station numbers.
    pub stations: StationMap,
    /// When the session was created (RFC 3339).
    pub created: String,
    /// `simulated`, or the device's name.
    pub device: String,
    /// What the unit was found and left at (FORMATS.md `device_settings`);
    /// `None` in files written before it existed. Boxed: it is larger than the
    /// rest of the struct and most code never looks at it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device_settings: Option<Box<DeviceSettings>>,
}

/// How a recording's device was set up (FORMATS.md `device_settings`): the
/// values the driver read back from the unit, so that a recording says how it
/// was made. Every field but `link` is optional: an import knows only its source.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DeviceSettings {
    /// `usb`, `rs232`, `pty`, `simulated` or `import`.
    pub link: String,
    /// The unit's WhoAmI text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub whoami: Option<String>,
    /// `in` or `cm` (the unit's), `mm` or `m` (an import's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
    /// The sampling rate, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// The output list's item codes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_list: Option<Vec<i64>>,
    /// The hemisphere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hemisphere: Option<HemisphereSetting>,
    /// The position filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_filter: Option<FilterSetting>,
    /// The attitude filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attitude_filter: Option<FilterSetting>,
    /// USB buffering on or off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub usb_buffering: Option<bool>,
    /// The path of an imported file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// The hemisphere of operation: a zenith vector, or hemisphere tracking.
/// In JSON a 3-array or the string `"tracking"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HemisphereSetting {
    /// The zenith of the hemisphere, in the transmitter frame.
    Zenith([f64; 3]),
    /// The unit follows the receiver across the hemisphere boundary.
    Tracking,
}

/// An adaptive filter: its parameters F, FLow, FHigh, FACTOR, or off.
/// In JSON a 4-array or the string `"off"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterSetting {
    /// On with these parameters.
    On([f64; 4]),
    /// Off.
    Off,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum VectorOrWord {
    Vector(Vec<f64>),
    Word(String),
}

impl Serialize for HemisphereSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            HemisphereSetting::Zenith(v) => v.serialize(s),
            HemisphereSetting::Tracking => s.serialize_str("tracking"),
        }
    }
}

impl<'de> Deserialize<'de> for HemisphereSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match VectorOrWord::deserialize(d)? {
            VectorOrWord::Vector(v) => <[f64; 3]>::try_from(v)
                .map(HemisphereSetting::Zenith)
                .map_err(|v| serde::de::Error::invalid_length(v.len(), &"3 numbers")),
            VectorOrWord::Word(w) if w == "tracking" => Ok(HemisphereSetting::Tracking),
            VectorOrWord::Word(w) => Err(serde::de::Error::custom(format!(
                "hemisphere {w:?}: expected [x, y, z] or \"tracking\""
            ))),
        }
    }
}

impl Serialize for FilterSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            FilterSetting::On(v) => v.serialize(s),
            FilterSetting::Off => s.serialize_str("off"),
        }
    }
}

impl<'de> Deserialize<'de> for FilterSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match VectorOrWord::deserialize(d)? {
            VectorOrWord::Vector(v) => <[f64; 4]>::try_from(v)
                .map(FilterSetting::On)
                .map_err(|v| serde::de::Error::invalid_length(v.len(), &"4 numbers")),
            VectorOrWord::Word(w) if w == "off" => Ok(FilterSetting::Off),
            VectorOrWord::Word(w) => Err(serde::de::Error::custom(format!(
                "filter {w:?}: expected [F, FLow, FHigh, FACTOR] or \"off\""
            ))),
        }
    }
}

/// The frames captured while the stylus tip rested on one landmark.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LandmarkRecording {
    /// `tip`, `dip`, `pip`, `mp`, or `target_N`.
    pub label: String,
    /// The frames, every station.
    pub frames: Vec<Frame>,
}

/// A further recording under `trials/` (same schema as `grasp.csv`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trial {
    /// The file stem, e.g. `two_receiver` for `trials/two_receiver.csv`.
    pub name: String,
    /// The frames.
    pub frames: Vec<Frame>,
}

/// Every recording of one session, as captured.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// `session.json`.
    pub meta: SessionMeta,
    /// `stylus_pivot.csv`.
    pub stylus_pivot: Vec<Frame>,
    /// `reference.csv`.
    pub reference: Vec<Frame>,
    /// `landmarks.csv`, one entry per label in file order.
    pub landmarks: Vec<LandmarkRecording>,
    /// `grasp.csv`.
    pub grasp: Vec<Frame>,
    /// `trials/*.csv`.
    pub trials: Vec<Trial>,
}

impl Capture {
    /// The frames of a landmark label, if captured.
    pub fn landmark(&self, label: &str) -> Option<&LandmarkRecording> {
        self.landmarks.iter().find(|l| l.label == label)
    }

    /// A trial by name, if recorded.
    pub fn trial(&self, name: &str) -> Option<&Trial> {
        self.trials.iter().find(|t| t.name == name)
    }
}

/// One position per joint and the fingertip.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointPositions {
    /// Metacarpophalangeal joint centre.
    pub mp: Point3,
    /// Proximal interphalangeal joint centre.
    pub pip: Point3,
    /// Distal interphalangeal joint centre.
    pub dip: Point3,
    /// Fingertip.
    pub tip: Point3,
}

impl JointPositions {
    /// The position of one joint.
    pub fn get(&self, joint: Joint) -> Point3 {
        match joint {
            Joint::Mp => self.mp,
            Joint::Pip => self.pip,
            Joint::Dip => self.dip,
            Joint::Tip => self.tip,
        }
    }
}

/// One axis per hinge-like joint, unit vectors whose positive rotation is flexion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointAxes {
    /// MP flexion axis.
    pub mp: Vector3,
    /// PIP axis.
    pub pip: Vector3,
    /// DIP axis.
    pub dip: Vector3,
}

/// Bone lengths in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentLengths {
    /// `|mp − pip|`.
    pub proximal: f64,
    /// `|pip − dip|`.
    pub middle: f64,
    /// `|dip − tip|`.
    pub distal: f64,
}

/// The ground truth of a simulated session (`truth.json` without its `format` tag):
/// world frame at the reference posture, plus sensor-frame quantities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Joint centres and fingertip at the reference posture.
    pub reference: JointPositions,
    /// Joint axes at the reference posture (MP: its pure flexion axis).
    pub axes: JointAxes,
    /// Bone lengths.
    pub lengths_mm: SegmentLengths,
    /// The stylus tip in the stylus receiver's frame.
    pub stylus_tip_in_sensor_mm: Vector3,
}

/// One joint's position at one frame: a row of `joints.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample {
    /// The device frame counter.
    pub frame: u64,
    /// Device time, seconds.
    pub t_s: f64,
    /// Which joint.
    pub joint: Joint,
    /// Its position in the world frame, mm.
    pub position: Point3,
}

/// The true joint positions of one recording (`truth/<name>.joints.csv`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TruthRecording {
    /// The recording's name: `stylus_pivot`, `reference`, `landmarks`, `grasp`, or a trial's name.
    pub name: String,
    /// One row per joint per frame.
    pub joints: Vec<JointSample>,
}

/// Which receivers of one recording a [`CaptureRequest`] asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Receivers {
    /// Every receiver.
    All,
    /// Only the receivers on these segments (by the session's station map).
    Only(&'static [Segment]),
}

impl Receivers {
    /// Whether a sample of a receiver on `segment` (`None`: a station the map does not
    /// name) is asked for.
    pub fn keeps(self, segment: Option<Segment>) -> bool {
        match self {
            Receivers::All => true,
            Receivers::Only(kept) => segment.is_some_and(|s| kept.contains(&s)),
        }
    }

    /// `frames` with only the samples asked for; a frame left empty goes, as a reader
    /// that leaves the other receivers out gives them.
    pub fn project(self, frames: &[Frame], map: &StationMap) -> Vec<Frame> {
        if self == Receivers::All {
            return frames.to_vec();
        }
        frames
            .iter()
            .map(|f| Frame {
                samples: f
                    .samples
                    .iter()
                    .filter(|s| self.keeps(map.segment(s.station)))
                    .copied()
                    .collect(),
                ..f.clone()
            })
            .filter(|f| !f.samples.is_empty())
            .collect()
    }
}

/// What a computation reads of a [`Capture`]: of each recording of the session's
/// steps, which receivers, and whether the trials at all. A reader interprets it
/// (`phalanx_session::read_capture_for` maps each recording to its file) and may leave
/// out what is not asked for: the computation's result is the same
/// ([`crate::model::BUILD_READS`] is a model build's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaptureRequest {
    /// Of [`Capture::stylus_pivot`].
    pub stylus_pivot: Receivers,
    /// Of [`Capture::reference`].
    pub reference: Receivers,
    /// Of [`Capture::landmarks`] (every label).
    pub landmarks: Receivers,
    /// Of [`Capture::grasp`].
    pub grasp: Receivers,
    /// Whether [`Capture::trials`] are read.
    pub trials: bool,
}

impl CaptureRequest {
    /// Everything: every receiver of every recording, and the trials.
    pub const ALL: CaptureRequest = CaptureRequest {
        stylus_pivot: Receivers::All,
        reference: Receivers::All,
        landmarks: Receivers::All,
        grasp: Receivers::All,
        trials: true,
    };

    /// `capture` with only what is asked for: what a reader that leaves the rest out
    /// gives.
    pub fn project(&self, capture: &Capture) -> Capture {
        let map = &capture.meta.stations;
        Capture {
            meta: capture.meta.clone(),
            stylus_pivot: self.stylus_pivot.project(&capture.stylus_pivot, map),
            reference: self.reference.project(&capture.reference, map),
            landmarks: capture
                .landmarks
                .iter()
                .map(|l| LandmarkRecording {
                    label: l.label.clone(),
                    frames: self.landmarks.project(&l.frames, map),
                })
                .collect(),
            grasp: self.grasp.project(&capture.grasp, map),
            trials: if self.trials {
                capture.trials.clone()
            } else {
                Vec::new()
            },
        }
    }
}
