//! The unit that flows through everything: one receiver's pose at one device frame,
//! and the grouping of samples into frames.

use crate::pose::Pose;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

/// A Liberty station number, 1 to 16.
pub type Station = u8;

/// The highest station number a Liberty has.
pub const MAX_STATION: Station = 16;

/// One receiver's pose at one device frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The device's frame counter.
    pub frame: u64,
    /// Device time in seconds from the recording's first frame.
    pub t_s: f64,
    /// The station (receiver) number, 1 to 16.
    pub station: Station,
    /// The receiver's pose in the transmitter frame, mm.
    pub pose: Pose,
    /// A runtime error letter the device attached (e.g. `u`, out of the
    /// compensation map): the record is suspect, not lost.
    pub flag: Option<char>,
}

/// All the samples of one device frame, in ascending station order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// The device's frame counter.
    pub frame: u64,
    /// Device time in seconds from the recording's first frame.
    pub t_s: f64,
    /// One sample per station present in this frame; a dropped station is absent.
    pub samples: Vec<Sample>,
}

impl Frame {
    /// An empty frame.
    pub fn new(frame: u64, t_s: f64) -> Self {
        Self {
            frame,
            t_s,
            samples: Vec::new(),
        }
    }

    /// The sample of a station, if that station is present in this frame.
    pub fn sample(&self, station: Station) -> Option<&Sample> {
        self.samples.iter().find(|s| s.station == station)
    }

    /// The pose of a station, if that station is present in this frame.
    pub fn pose(&self, station: Station) -> Option<&Pose> {
        self.sample(station).map(|s| &s.pose)
    }

    /// Adds a sample (its `frame` and `t_s` are set to the frame's), keeping station order.
    /// A second sample of the same station replaces the first.
    pub fn insert(&mut self, station: Station, pose: Pose, flag: Option<char>) {
        let sample = Sample {
            frame: self.frame,
            t_s: self.t_s,
            station,
            pose,
            flag,
        };
        // Stations mostly arrive in ascending order: append without a search.
        if self
            .samples
            .last()
            .is_none_or(|last| last.station < station)
        {
            self.samples.push(sample);
            return;
        }
        match self.samples.binary_search_by_key(&station, |s| s.station) {
            Ok(i) => self.samples[i] = sample,
            Err(i) => self.samples.insert(i, sample),
        }
    }

    /// The stations present in this frame, ascending.
    pub fn stations(&self) -> impl Iterator<Item = Station> + '_ {
        self.samples.iter().map(|s| s.station)
    }
}

/// Groups consecutive samples that share a frame number into frames.
///
/// Samples are taken in the order given; a frame number that reappears later
/// after another frame starts a new frame (readers reject that case earlier).
///
/// ```
/// use phalanx_core::sample::{group_frames, Sample};
/// use phalanx_core::pose::Pose;
/// let s = |frame, station| Sample { frame, t_s: 0.0, station, pose: Pose::identity(), flag: None };
/// let frames = group_frames([s(7, 1), s(7, 2), s(9, 1)]);
/// assert_eq!(frames.len(), 2);
/// assert_eq!(frames[1].frame, 9);
/// assert!(frames[1].pose(2).is_none());
/// ```
pub fn group_frames(samples: impl IntoIterator<Item = Sample>) -> Vec<Frame> {
    let mut frames: Vec<Frame> = Vec::new();
    for sample in samples {
        match frames.last_mut() {
            Some(last) if last.frame == sample.frame => {
                last.insert(sample.station, sample.pose, sample.flag);
            }
            _ => {
                let mut frame = Frame::new(sample.frame, sample.t_s);
                frame.insert(sample.station, sample.pose, sample.flag);
                frames.push(frame);
            }
        }
    }
    frames
}

/// The role of a receiver: the segment it is taped to, or the stylus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Segment {
    /// The hand dorsum, carried by the metacarpal.
    Dorsum,
    /// The proximal phalanx.
    Proximal,
    /// The middle phalanx.
    Middle,
    /// The distal phalanx (the fingertip receiver).
    Distal,
    /// The digitising stylus.
    Stylus,
}

impl Segment {
    /// Every role, proximal to distal, then the stylus.
    pub const ALL: [Segment; 5] = [
        Segment::Dorsum,
        Segment::Proximal,
        Segment::Middle,
        Segment::Distal,
        Segment::Stylus,
    ];

    /// The name used in files: `dorsum`, `proximal`, `middle`, `distal`, `stylus`.
    pub fn name(self) -> &'static str {
        match self {
            Segment::Dorsum => "dorsum",
            Segment::Proximal => "proximal",
            Segment::Middle => "middle",
            Segment::Distal => "distal",
            Segment::Stylus => "stylus",
        }
    }
}

impl fmt::Display for Segment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a segment role.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown segment {0:?} (expected dorsum, proximal, middle, distal or stylus)")]
pub struct UnknownSegment(pub String);

impl FromStr for Segment {
    type Err = UnknownSegment;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Segment::ALL
            .into_iter()
            .find(|seg| seg.name() == s)
            .ok_or_else(|| UnknownSegment(s.to_owned()))
    }
}

/// A joint of the finger chain, and the fingertip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Joint {
    /// Metacarpophalangeal joint.
    Mp,
    /// Proximal interphalangeal joint.
    Pip,
    /// Distal interphalangeal joint.
    Dip,
    /// The fingertip (middle of the distal edge of the nail).
    Tip,
}

impl Joint {
    /// Every joint, proximal to distal.
    pub const ALL: [Joint; 4] = [Joint::Mp, Joint::Pip, Joint::Dip, Joint::Tip];

    /// The name used in files: `mp`, `pip`, `dip`, `tip`.
    pub fn name(self) -> &'static str {
        match self {
            Joint::Mp => "mp",
            Joint::Pip => "pip",
            Joint::Dip => "dip",
            Joint::Tip => "tip",
        }
    }
}

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a joint.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown joint {0:?} (expected mp, pip, dip or tip)")]
pub struct UnknownJoint(pub String);

impl FromStr for Joint {
    type Err = UnknownJoint;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Joint::ALL
            .into_iter()
            .find(|j| j.name() == s)
            .ok_or_else(|| UnknownJoint(s.to_owned()))
    }
}

/// Which hand a session measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Hand {
    /// The right hand.
    #[default]
    Right,
    /// The left hand.
    Left,
}

impl Hand {
    /// `right` or `left`.
    pub fn name(self) -> &'static str {
        match self {
            Hand::Right => "right",
            Hand::Left => "left",
        }
    }
}

impl fmt::Display for Hand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Hand {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "right" => Ok(Hand::Right),
            "left" => Ok(Hand::Left),
            other => Err(format!("unknown hand {other:?} (expected right or left)")),
        }
    }
}

/// Why a station map is not valid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum StationMapError {
    /// A station number outside 1-16.
    #[error("segment {segment}: station {station} is outside 1-{MAX_STATION}")]
    OutOfRange {
        /// The role.
        segment: Segment,
        /// The offending number.
        station: u32,
    },
    /// One station carries two roles.
    #[error("station {station} is mapped to both {first} and {second}")]
    SharedStation {
        /// The station.
        station: Station,
        /// The first role mapped to it.
        first: Segment,
        /// The second role mapped to it.
        second: Segment,
    },
    /// One role given two stations.
    #[error("segment {segment} is mapped to two stations, {first} and {second}")]
    DuplicateSegment {
        /// The role.
        segment: Segment,
        /// The first station.
        first: u32,
        /// The second station.
        second: u32,
    },
}

/// Which station carries which segment role. Each role at most once, each station at most once.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "BTreeMap<Segment, u32>", into = "BTreeMap<Segment, u32>")]
pub struct StationMap {
    roles: BTreeMap<Segment, Station>,
}

impl StationMap {
    /// Builds a map from `(role, station)` pairs, rejecting out-of-range numbers,
    /// a role given twice and a station shared by two roles.
    ///
    /// ```
    /// use phalanx_core::sample::{Segment, StationMap};
    /// let map = StationMap::new([(Segment::Dorsum, 1), (Segment::Distal, 4)]).unwrap();
    /// assert_eq!(map.station(Segment::Distal), Some(4));
    /// assert_eq!(map.segment(1), Some(Segment::Dorsum));
    /// assert!(StationMap::new([(Segment::Dorsum, 17)]).is_err());
    /// ```
    pub fn new(pairs: impl IntoIterator<Item = (Segment, u32)>) -> Result<Self, StationMapError> {
        let mut roles: BTreeMap<Segment, Station> = BTreeMap::new();
        for (segment, station) in pairs {
            let in_range = (1..=u32::from(MAX_STATION)).contains(&station);
            let Some(st) = u8::try_from(station).ok().filter(|_| in_range) else {
                return Err(StationMapError::OutOfRange { segment, station });
            };
            if let Some(&first) = roles.get(&segment) {
                return Err(StationMapError::DuplicateSegment {
                    segment,
                    first: u32::from(first),
                    second: station,
                });
            }
            if let Some((&first, _)) = roles.iter().find(|&(_, &s)| s == st) {
                return Err(StationMapError::SharedStation {
                    station: st,
                    first,
                    second: segment,
                });
            }
            roles.insert(segment, st);
        }
        Ok(Self { roles })
    }

    /// The usual five-receiver numbering: dorsum 1, proximal 2, middle 3, distal 4, stylus 5.
    pub fn standard() -> Self {
        let roles = Segment::ALL.into_iter().zip(1..).collect();
        Self { roles }
    }

    /// The station carrying a role, if mapped.
    pub fn station(&self, segment: Segment) -> Option<Station> {
        self.roles.get(&segment).copied()
    }

    /// The role a station carries, if any.
    pub fn segment(&self, station: Station) -> Option<Segment> {
        self.roles
            .iter()
            .find(|&(_, &s)| s == station)
            .map(|(&seg, _)| seg)
    }

    /// `(role, station)` pairs in role order.
    pub fn iter(&self) -> impl Iterator<Item = (Segment, Station)> + '_ {
        self.roles.iter().map(|(&seg, &st)| (seg, st))
    }

    /// The mapped stations, in role order.
    pub fn stations(&self) -> impl Iterator<Item = Station> + '_ {
        self.roles.values().copied()
    }

    /// This map without one role (e.g. a two-receiver trial without `proximal`).
    #[must_use]
    pub fn without(&self, segment: Segment) -> Self {
        let mut roles = self.roles.clone();
        roles.remove(&segment);
        Self { roles }
    }
}

impl TryFrom<BTreeMap<Segment, u32>> for StationMap {
    type Error = StationMapError;
    fn try_from(map: BTreeMap<Segment, u32>) -> Result<Self, Self::Error> {
        Self::new(map)
    }
}

impl From<StationMap> for BTreeMap<Segment, u32> {
    fn from(map: StationMap) -> Self {
        map.roles
            .into_iter()
            .map(|(k, v)| (k, u32::from(v)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn station_map_rejects_shared_stations_and_duplicates() {
        let err = StationMap::new([(Segment::Dorsum, 3), (Segment::Distal, 3)]).unwrap_err();
        assert!(matches!(
            err,
            StationMapError::SharedStation { station: 3, .. }
        ));
        let err = StationMap::new([(Segment::Dorsum, 3), (Segment::Dorsum, 4)]).unwrap_err();
        assert!(matches!(err, StationMapError::DuplicateSegment { .. }));
        let err = StationMap::new([(Segment::Stylus, 0)]).unwrap_err();
        assert!(matches!(
            err,
            StationMapError::OutOfRange { station: 0, .. }
        ));
    }

    #[test]
    fn dropouts_stay_missing() {
        let mk = |frame, station| Sample {
            frame,
            t_s: frame as f64 / 240.0,
            station,
            pose: Pose::identity(),
            flag: None,
        };
        let frames = group_frames([mk(10, 2), mk(10, 1), mk(11, 1), mk(13, 2)]);
        assert_eq!(frames.len(), 3);
        assert_eq!(frames[0].stations().collect::<Vec<_>>(), vec![1, 2]);
        assert!(frames[1].pose(2).is_none());
        assert_eq!(frames[2].frame, 13);
    }

    #[test]
    fn names_round_trip() {
        for s in Segment::ALL {
            assert_eq!(s.name().parse::<Segment>().unwrap(), s);
        }
        for j in Joint::ALL {
            assert_eq!(j.name().parse::<Joint>().unwrap(), j);
        }
        assert!("thumb".parse::<Segment>().is_err());
    }
}
