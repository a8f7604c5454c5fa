//! The whole hand (HAND.md, METHODS §17-18): a capture of several digits in passes,
//! the hand model built from it (one model per digit in the dorsum receiver's frame,
//! the thumb's CMC with its two axes) and the tracker that places every digit from the
//! dorsum and each digit's distal receiver.
//!
//! The entry points:
//!
//! - [`HandCapture`]: what `phalanx-session` reads from a hand session folder (each
//!   pass a single-digit [`Capture`], `trials/` of the whole hand);
//! - [`HandModel::build`]: the hand model from a capture; [`HandModel::to_json`] and
//!   [`HandModel::from_json`] its `model.json` (FORMATS.md);
//! - [`HandTracker`]: every digit, frame by frame.
//!
//! A single-finger session is a one-digit hand ([`HandCapture::single`],
//! [`HandModel::from_finger`]); its model is exactly [`crate::model::build_model`]'s.
//!
//! Every digit lives in the finger's slots ([`crate::digit::Digit`]): the thumb's
//! `cmc`, `mp`, `ip`, `tip` in `Joint::Mp`, `Pip`, `Dip`, `Tip`, its metacarpal and
//! proximal-phalanx receivers in `Segment::Proximal` and `Middle`.

mod build;
mod file;
mod thumb_ik;
mod tracker;

pub use build::{
    CMC_RECORDINGS, DigitBuildError, DigitBuilt, HAND_BUILD_READS, HandBuildOptions,
    HandModelError, build_digit,
};
pub use file::{HAND_MODEL_FORMAT, HandModelFileError};
pub use thumb_ik::ThumbChain;
pub use tracker::{HandFrame, HandTracker, HandTrackerError};

use crate::capture::Capture;
use crate::digit::Digit;
use crate::model::{CmcModel, FingerModel};
use crate::sample::{Hand, Segment, Station};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub use crate::hand_capture::{
    DigitPass, HandCapture, HandJointSample, HandMeta, HandRequest, HandStations,
};

/// A hand's station map that cannot be (`model.json`'s `stations`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum HandStationsError {
    /// A key that is none of `dorsum`, `stylus`, `DIGIT.distal`.
    #[error(
        "stations: unknown key {0:?} (expected dorsum, stylus or DIGIT.distal, e.g. thumb.distal)"
    )]
    UnknownKey(String),
    /// No `dorsum`.
    #[error("stations: no dorsum station")]
    NoDorsum,
    /// A number outside 1-16.
    #[error("stations: {key} is station {station}, outside 1-16")]
    OutOfRange {
        /// The key.
        key: String,
        /// The number.
        station: u32,
    },
    /// Two keys with the same station.
    #[error("stations: {first} and {second} are both station {station}")]
    Shared {
        /// The station.
        station: Station,
        /// The first key.
        first: String,
        /// The second key.
        second: String,
    },
}

/// The hand's stations from their file form: a flat map `"dorsum"`,
/// `"DIGIT.distal"`, `"stylus"` to station numbers.
pub fn hand_stations_from_map(
    map: BTreeMap<String, u32>,
) -> Result<HandStations, HandStationsError> {
    let mut distal = Vec::new();
    let mut stylus = None;
    let mut dorsum = None;
    let mut seen: BTreeMap<Station, String> = BTreeMap::new();
    for (key, number) in map {
        let station = u8::try_from(number)
            .ok()
            .filter(|s| (1..=crate::sample::MAX_STATION).contains(s))
            .ok_or_else(|| HandStationsError::OutOfRange {
                key: key.clone(),
                station: number,
            })?;
        if let Some(first) = seen.get(&station) {
            return Err(HandStationsError::Shared {
                station,
                first: first.clone(),
                second: key,
            });
        }
        seen.insert(station, key.clone());
        match key.as_str() {
            "dorsum" => dorsum = Some(station),
            "stylus" => stylus = Some(station),
            other => {
                let digit = other
                    .strip_suffix(".distal")
                    .and_then(|d| d.parse::<Digit>().ok())
                    .ok_or_else(|| HandStationsError::UnknownKey(key.clone()))?;
                distal.push((digit, station));
            }
        }
    }
    distal.sort_by_key(|&(d, _)| d);
    Ok(HandStations {
        dorsum: dorsum.ok_or(HandStationsError::NoDorsum)?,
        distal,
        stylus,
    })
}

/// `model.json`'s `stations` of a hand: [`HandStations`] as its flat map.
mod stations_serde {
    use super::{HandStations, hand_stations_from_map};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::collections::BTreeMap;

    pub(super) fn serialize<S: Serializer>(s: &HandStations, ser: S) -> Result<S::Ok, S::Error> {
        let map: BTreeMap<String, u32> = s
            .named()
            .into_iter()
            .map(|(k, v)| (k, u32::from(v)))
            .collect();
        map.serialize(ser)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<HandStations, D::Error> {
        let map = BTreeMap::<String, u32>::deserialize(d)?;
        hand_stations_from_map(map).map_err(serde::de::Error::custom)
    }
}

impl DigitPass {
    /// A recording of the pass by name: `grasp`, `reference`, a top-level recording
    /// (`circumduction`, `opposition`) or a trial.
    pub fn recording(&self, name: &str) -> Option<&[crate::sample::Frame]> {
        match name {
            "grasp" => Some(&self.capture.grasp),
            "reference" => Some(&self.capture.reference),
            _ => self
                .extra
                .iter()
                .chain(&self.capture.trials)
                .find(|t| t.name == name)
                .map(|t| t.frames.as_slice()),
        }
    }
}

/// Why a hand capture's passes do not make one hand.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum HandCaptureError {
    /// A digit in `digits` has no pass.
    #[error("{digit}/: missing pass (session.json lists {digit} in digits)")]
    MissingPass {
        /// The digit.
        digit: Digit,
    },
    /// A pass for a digit not in `digits`, or twice.
    #[error("{digit}/: a pass the hand's digits do not list once")]
    UnexpectedPass {
        /// The digit.
        digit: Digit,
    },
    /// A pass's `finger` is not its digit.
    #[error("{digit}/session.json: finger is {found:?}, expected {digit:?}")]
    WrongFinger {
        /// The pass's digit.
        digit: Digit,
        /// Its `finger`.
        found: String,
    },
    /// A pass's station differs from the hand's.
    #[error(
        "{digit}/session.json: {station} is station {pass}, the hand's session.json has {hand}"
    )]
    StationMismatch {
        /// The pass.
        digit: Digit,
        /// `dorsum` or `DIGIT.distal`.
        station: String,
        /// The pass's number (0: none).
        pass: Station,
        /// The hand's number (0: none).
        hand: Station,
    },
    /// A pass of another subject or hand.
    #[error("{digit}/session.json: {field} is {pass:?}, the hand's is {hand:?}")]
    OtherSession {
        /// The pass.
        digit: Digit,
        /// `subject` or `hand`.
        field: &'static str,
        /// The pass's value.
        pass: String,
        /// The hand's value.
        hand: String,
    },
}

impl HandCapture {
    /// A single-digit session as a one-digit hand: its stations, subject and hand
    /// are the session's; a `finger` that is not a digit name is taken as `index`.
    pub fn single(capture: Capture) -> Self {
        let digit = capture.meta.finger.parse().unwrap_or(Digit::Index);
        let st = &capture.meta.stations;
        let stations = HandStations {
            dorsum: st.station(Segment::Dorsum).unwrap_or(1),
            distal: st
                .station(Segment::Distal)
                .map(|s| vec![(digit, s)])
                .unwrap_or_default(),
            stylus: st.station(Segment::Stylus),
        };
        let meta = HandMeta {
            subject: capture.meta.subject.clone(),
            hand: capture.meta.hand,
            digits: vec![digit],
            stations,
            created: capture.meta.created.clone(),
            device: capture.meta.device.clone(),
        };
        Self {
            meta,
            passes: vec![DigitPass {
                digit,
                capture,
                extra: Vec::new(),
            }],
            trials: Vec::new(),
        }
    }

    /// Checks that the passes make one hand (HAND.md): one pass per listed digit, each
    /// of the hand's subject and hand, its `finger` its digit, its dorsum and distal
    /// stations the hand's. The first problem found is returned.
    pub fn check(&self) -> Result<(), HandCaptureError> {
        for &digit in &self.meta.digits {
            if self.pass(digit).is_none() {
                return Err(HandCaptureError::MissingPass { digit });
            }
        }
        for (i, pass) in self.passes.iter().enumerate() {
            let digit = pass.digit;
            let listed = self.meta.digits.contains(&digit);
            let twice = self.passes[..i].iter().any(|p| p.digit == digit);
            if !listed || twice {
                return Err(HandCaptureError::UnexpectedPass { digit });
            }
            let meta = &pass.capture.meta;
            if meta.finger != digit.name() {
                return Err(HandCaptureError::WrongFinger {
                    digit,
                    found: meta.finger.clone(),
                });
            }
            if meta.subject != self.meta.subject {
                return Err(HandCaptureError::OtherSession {
                    digit,
                    field: "subject",
                    pass: meta.subject.clone(),
                    hand: self.meta.subject.clone(),
                });
            }
            if meta.hand != self.meta.hand {
                return Err(HandCaptureError::OtherSession {
                    digit,
                    field: "hand",
                    pass: meta.hand.name().to_owned(),
                    hand: self.meta.hand.name().to_owned(),
                });
            }
            let pairs = [
                (
                    "dorsum".to_owned(),
                    meta.stations.station(Segment::Dorsum),
                    Some(self.meta.stations.dorsum),
                ),
                (
                    digit.qualified("distal"),
                    meta.stations.station(Segment::Distal),
                    self.meta.stations.distal_of(digit),
                ),
            ];
            for (station, p, h) in pairs {
                if p != h {
                    return Err(HandCaptureError::StationMismatch {
                        digit,
                        station,
                        pass: p.unwrap_or(0),
                        hand: h.unwrap_or(0),
                    });
                }
            }
        }
        Ok(())
    }
}

/// One digit's model: its chain as a [`FingerModel`] (in the finger's slots, the
/// thumb's `cmc`, `mp`, `ip` in `mp`, `pip`, `dip`) and, for the thumb, its CMC.
///
/// In a thumb's chain the `mp` slot (`joints.mp`, `reference.mp`, `axes.mp`) holds
/// the CMC as the two-axis fit places it: the midpoint of the common perpendicular
/// and the flexion axis; [`DigitModel::cmc`] holds both axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DigitModel {
    /// The chain, built by the finger's steps on the digit's receivers.
    #[serde(flatten)]
    pub chain: FingerModel,
    /// The thumb's CMC, two axes (`None` for a finger).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cmc: Option<CmcModel>,
}

/// The model of a hand: one [`DigitModel`] per digit, all in the frame of the one
/// dorsum receiver (HAND.md). `model.json` of a hand session (FORMATS.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandModel {
    /// Subject identifier.
    pub subject: String,
    /// Which hand.
    pub hand: Hand,
    /// The stations that stay on: dorsum, each digit's distal, the stylus.
    #[serde(with = "stations_serde")]
    pub stations: HandStations,
    /// One model per digit, thumb first.
    pub digits: BTreeMap<Digit, DigitModel>,
}

impl HandModel {
    /// A finger's model as a one-digit hand (the digit from its `finger`, `index`
    /// when that is no digit name).
    pub fn from_finger(model: FingerModel) -> Self {
        let digit = model.finger.parse().unwrap_or(Digit::Index);
        let st = &model.stations;
        let stations = HandStations {
            dorsum: st.station(Segment::Dorsum).unwrap_or(1),
            distal: st
                .station(Segment::Distal)
                .map(|s| vec![(digit, s)])
                .unwrap_or_default(),
            stylus: None,
        };
        Self {
            subject: model.subject.clone(),
            hand: model.hand,
            stations,
            digits: BTreeMap::from([(
                digit,
                DigitModel {
                    chain: model,
                    cmc: None,
                },
            )]),
        }
    }

    /// A digit's model.
    pub fn digit(&self, digit: Digit) -> Option<&DigitModel> {
        self.digits.get(&digit)
    }

    /// The digits modelled, thumb first.
    pub fn digit_list(&self) -> Vec<Digit> {
        self.digits.keys().copied().collect()
    }
}
