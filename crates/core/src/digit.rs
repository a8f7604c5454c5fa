//! The five digits of a hand and the names their joints carry in files.
//!
//! A single-digit session names its joints bare (`mp`, `pip`, `dip`, `tip`); a
//! hand session names them `DIGIT.JOINT` (`thumb.cmc`, `index.pip`, …), as
//! `docs/FORMATS.md` and the hand's design (HAND.md) define.

use std::fmt;
use std::str::FromStr;

/// A digit of the hand: the thumb or one of the four fingers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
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
}
