//! The five digits of a hand and the names their joints carry in files.
//!
//! A single-digit session names its joints bare (`mp`, `pip`, `dip`, `tip`); a
//! hand session names them `DIGIT.JOINT` (`thumb.cmc`, `index.pip`, …), as
//! `docs/FORMATS.md` and the hand's design (HAND.md) define.

use crate::sample::{Joint, Segment};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A digit of the hand: the thumb or one of the four fingers.
///
/// Every digit is a chain of three joints and a tip, and the code holds them in the
/// finger's slots, by their place in the chain ([`Joint`]): for a finger `mp`, `pip`,
/// `dip`, `tip` are what they say; for the thumb the slots `mp`, `pip`, `dip`, `tip`
/// hold its `cmc`, `mp`, `ip`, `tip` ([`Digit::joint_name`]). Its receivers likewise
/// ([`Digit::station_name`]): a thumb's `proximal` slot ([`Segment::Proximal`]) is the
/// receiver on its first metacarpal, its `middle` slot the one on its proximal
/// phalanx. Names in files are always the digit's own (HAND.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Digit {
    /// The thumb: joints `cmc`, `mp`, `ip`, `tip`.
    Thumb,
    /// The index finger: joints `mp`, `pip`, `dip`, `tip`.
    Index,
    /// The middle finger.
    Middle,
    /// The ring finger.
    Ring,
    /// The little finger.
    Little,
}

impl Digit {
    /// Every digit, thumb first, as a hand's `digits` lists them.
    pub const ALL: [Digit; 5] = [
        Digit::Thumb,
        Digit::Index,
        Digit::Middle,
        Digit::Ring,
        Digit::Little,
    ];

    /// The name used in files and on the command line: `thumb`, `index`, `middle`,
    /// `ring`, `little`.
    pub fn name(self) -> &'static str {
        match self {
            Digit::Thumb => "thumb",
            Digit::Index => "index",
            Digit::Middle => "middle",
            Digit::Ring => "ring",
            Digit::Little => "little",
        }
    }

    /// Whether this is the thumb (whose chain starts at the CMC saddle).
    pub fn is_thumb(self) -> bool {
        self == Digit::Thumb
    }

    /// The file names of the digit's four points, proximal to distal: a finger's
    /// `mp`, `pip`, `dip`, `tip`; the thumb's `cmc`, `mp`, `ip`, `tip`.
    pub fn joint_names(self) -> [&'static str; 4] {
        if self.is_thumb() {
            ["cmc", "mp", "ip", "tip"]
        } else {
            ["mp", "pip", "dip", "tip"]
        }
    }

    /// The names of the two receivers that roam onto this digit for its pass: a
    /// finger's `proximal` and `middle`, the thumb's `metacarpal` and `proximal`.
    pub fn roaming_stations(self) -> [&'static str; 2] {
        if self.is_thumb() {
            ["metacarpal", "proximal"]
        } else {
            ["proximal", "middle"]
        }
    }

    /// A joint's name in a hand file: `DIGIT.JOINT`, e.g. `thumb.cmc`.
    pub fn qualified(self, joint: &str) -> String {
        format!("{}.{joint}", self.name())
    }

    /// The file name of the joint in a chain slot: a finger's `mp`, `pip`, `dip`,
    /// `tip`; the thumb's `cmc`, `mp`, `ip`, `tip` for the slots `Mp`, `Pip`, `Dip`,
    /// `Tip`.
    pub fn joint_name(self, slot: Joint) -> &'static str {
        let i = Joint::ALL.iter().position(|&j| j == slot).unwrap_or(3);
        self.joint_names()[i]
    }

    /// The chain slot of a joint named in this digit's terms (`thumb`: `cmc` → `Mp`,
    /// `mp` → `Pip`, `ip` → `Dip`, `tip` → `Tip`); `None` for a name the digit does
    /// not have (a finger's `ip`, the thumb's `pip`).
    pub fn joint_slot(self, name: &str) -> Option<Joint> {
        self.joint_names()
            .iter()
            .position(|&n| n == name)
            .map(|i| Joint::ALL[i])
    }

    /// A chain slot's `DIGIT.JOINT` name in a hand file: `thumb.cmc` for
    /// `(Thumb, Mp)`, `index.pip` for `(Index, Pip)`.
    pub fn qualified_joint(self, slot: Joint) -> String {
        self.qualified(self.joint_name(slot))
    }

    /// The name of a receiver slot in this digit's pass files: the finger's
    /// `dorsum`, `proximal`, `middle`, `distal`, `stylus`; the thumb's `dorsum`,
    /// `metacarpal` (slot `Proximal`), `proximal` (slot `Middle`), `distal`, `stylus`.
    pub fn station_name(self, slot: Segment) -> &'static str {
        match (self.is_thumb(), slot) {
            (true, Segment::Proximal) => "metacarpal",
            (true, Segment::Middle) => "proximal",
            _ => slot.name(),
        }
    }

    /// The receiver slot of a station named in this digit's pass files (the inverse
    /// of [`Digit::station_name`]); `None` for a name the digit has not (the thumb's
    /// `middle`, a finger's `metacarpal`).
    pub fn station_slot(self, name: &str) -> Option<Segment> {
        Segment::ALL
            .into_iter()
            .find(|&s| self.station_name(s) == name)
    }
}

impl fmt::Display for Digit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A digit name that is none of `thumb`, `index`, `middle`, `ring`, `little`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown digit {0:?} (expected thumb, index, middle, ring or little)")]
pub struct UnknownDigit(pub String);

impl FromStr for Digit {
    type Err = UnknownDigit;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Digit::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| UnknownDigit(s.to_owned()))
    }
}

/// Splits a hand file's joint name `DIGIT.JOINT` into its digit and joint; a bare
/// name (a single-digit file) gives `None` for the digit.
pub fn split_qualified(name: &str) -> Result<(Option<Digit>, &str), UnknownDigit> {
    match name.split_once('.') {
        Some((digit, joint)) => Ok((Some(digit.parse()?), joint)),
        None => Ok((None, name)),
    }
}

/// A `DIGIT.JOINT` name that names no joint of a hand.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum QualifiedJointError {
    /// The part before the dot is not a digit.
    #[error(transparent)]
    Digit(#[from] UnknownDigit),
    /// The digit has no joint of that name.
    #[error("{digit} has no joint {joint:?} (expected {})", digit.joint_names().join(", "))]
    Joint {
        /// The digit.
        digit: Digit,
        /// The joint name found.
        joint: String,
    },
    /// No `DIGIT.` part: a single-digit file's bare name, where a hand file needs
    /// `DIGIT.JOINT`.
    #[error("{0:?} is not DIGIT.JOINT (e.g. thumb.cmc, index.pip)")]
    Bare(String),
}

/// Parses a hand file's `DIGIT.JOINT` name into its digit and chain slot
/// (`thumb.ip` → `(Thumb, Dip)`).
pub fn parse_qualified_joint(name: &str) -> Result<(Digit, Joint), QualifiedJointError> {
    let (digit, joint) = split_qualified(name)?;
    let digit = digit.ok_or_else(|| QualifiedJointError::Bare(name.to_owned()))?;
    let slot = digit
        .joint_slot(joint)
        .ok_or_else(|| QualifiedJointError::Joint {
            digit,
            joint: joint.to_owned(),
        })?;
    Ok((digit, slot))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for d in Digit::ALL {
            assert_eq!(d.name().parse::<Digit>(), Ok(d));
        }
        assert!("pinky".parse::<Digit>().is_err());
    }

    #[test]
    fn qualified_names_split() {
        assert_eq!(Digit::Thumb.qualified("cmc"), "thumb.cmc");
        assert_eq!(
            split_qualified("index.pip"),
            Ok((Some(Digit::Index), "pip"))
        );
        assert_eq!(split_qualified("pip"), Ok((None, "pip")));
        assert!(split_qualified("toe.pip").is_err());
    }

    #[test]
    fn thumb_joints_and_stations() {
        assert_eq!(Digit::Thumb.joint_names(), ["cmc", "mp", "ip", "tip"]);
        assert_eq!(Digit::Ring.joint_names(), ["mp", "pip", "dip", "tip"]);
        assert_eq!(Digit::Thumb.roaming_stations(), ["metacarpal", "proximal"]);
    }

    #[test]
    fn slots_and_names_round_trip() {
        for d in Digit::ALL {
            for j in Joint::ALL {
                assert_eq!(d.joint_slot(d.joint_name(j)), Some(j));
                assert_eq!(parse_qualified_joint(&d.qualified_joint(j)), Ok((d, j)));
            }
            for s in Segment::ALL {
                assert_eq!(d.station_slot(d.station_name(s)), Some(s));
            }
            let [a, b] = d.roaming_stations();
            assert_eq!(d.station_slot(a), Some(Segment::Proximal));
            assert_eq!(d.station_slot(b), Some(Segment::Middle));
        }
        assert_eq!(Digit::Thumb.qualified_joint(Joint::Dip), "thumb.ip");
        assert_eq!(Digit::Thumb.station_slot("middle"), None);
        assert_eq!(Digit::Index.joint_slot("ip"), None);
        assert!(parse_qualified_joint("pip").is_err());
        assert!(parse_qualified_joint("thumb.pip").is_err());
    }
}
