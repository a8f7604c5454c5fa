//! How long an adult's digit bones can be: the plausibility check of a model's bone
//! lengths, in one place (METHODS §11). The index finger's ranges are the thesis's
//! ([`INDEX_FINGER`]); every other digit's ([`bone_ranges`]) are Buryanov & Kotiuk's
//! means for that digit (HAND.md's table), taken between joint centres the same way.
//!
//! Sources:
//! - A. Buryanov and V. Kotiuk, "Proportions of hand segments", *International Journal
//!   of Morphology* 28(3):755-758, 2010 (radiographs of adult hands; cited elsewhere
//!   as "Alexander & Viktor 2010", the same paper by its authors' given names). Mean
//!   lengths for the index finger: proximal phalanx 39.78 mm, middle 22.38 mm, distal
//!   15.82 mm, with 3.84 mm of soft tissue past the distal bone.
//! - The thesis's Table 4.1: five adults' lengths between joint centres, the quantity a
//!   model holds: middle 24.1-26.5 mm (mean 25.26), proximal 38.3-43.3 mm (mean 40.84).
//!
//! A model's lengths run between joint centres (and, for the distal one, from the DIP
//! centre to the nail's distal edge, thesis 4-1-1), not between the bones' ends. For the
//! proximal phalanx the two agree (Table 4.1's mean is 3 % above Buryanov & Kotiuk's);
//! the middle phalanx measures 13 % longer between centres, so its reference is Table
//! 4.1's mean; the distal one's is the bone plus its soft tissue (19.66 mm). The
//! plausible range is each reference ± 30 %: wide enough for any adult hand (the
//! thesis's subjects lie within 6 % of theirs) and for the estimate's own error, narrow
//! enough to catch what the check is for: a recording in the wrong unit (inches read as
//! millimetres make a 40 mm phalanx 1.6 mm, centimetres 4 mm), receivers mapped to the
//! wrong segments, or a joint solve gone wrong by a centimetre (the 54 mm proximal
//! phalanx a drifting-offset centre once gave on realistic data, +36 %).

use crate::capture::SegmentLengths;
use crate::digit::Digit;
use serde::{Deserialize, Serialize};

/// One bone's reference length and its plausible range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoneRange {
    /// The bone (`proximal`, `middle`, `distal`).
    pub bone: &'static str,
    /// The reference length between joint centres, mm (module docs: where from).
    pub mean_mm: f64,
    /// Shortest plausible, mm.
    pub min_mm: f64,
    /// Longest plausible, mm.
    pub max_mm: f64,
    /// Where the reference comes from.
    pub source: &'static str,
}

/// The fraction either side of the reference that is still plausible.
pub const RANGE_FRACTION: f64 = 0.3;

const fn range(bone: &'static str, mean_mm: f64, source: &'static str) -> BoneRange {
    BoneRange {
        bone,
        mean_mm,
        min_mm: mean_mm * (1.0 - RANGE_FRACTION),
        max_mm: mean_mm * (1.0 + RANGE_FRACTION),
        source,
    }
}

/// The adult index finger: proximal, middle, distal.
pub const INDEX_FINGER: [BoneRange; 3] = [
    range("proximal", 39.78, "Buryanov & Kotiuk 2010"),
    range("middle", 25.26, "the thesis's Table 4.1"),
    range(
        "distal",
        15.82 + 3.84,
        "Buryanov & Kotiuk 2010, bone and soft tissue",
    ),
];

/// Buryanov & Kotiuk 2010's mean bone lengths, mm, of the middle, ring and little
/// fingers (proximal, middle, distal) and of the thumb (metacarpal, proximal,
/// distal), as HAND.md tabulates them.
const MEANS_MM: [(Digit, [f64; 3]); 4] = [
    (Digit::Middle, [44.6, 26.3, 17.4]),
    (Digit::Ring, [41.4, 25.7, 17.3]),
    (Digit::Little, [32.7, 18.1, 16.0]),
    (Digit::Thumb, [46.2, 31.6, 21.7]),
];

/// The soft tissue past the distal bone, mm (Buryanov & Kotiuk 2010's index finger;
/// taken for every digit).
const PAD_MM: f64 = 3.84;

/// A digit's three bones and their plausible ranges, proximal to distal (the thumb's
/// metacarpal, proximal and distal phalanx). The index finger's are [`INDEX_FINGER`];
/// another finger's are its bone means between joint centres the way the index's are
/// (the middle phalanx 25.26 / 22.38 = 13 % longer between centres than as a bone, the
/// distal one with its pad), each ± [`RANGE_FRACTION`].
pub fn bone_ranges(digit: Digit) -> [BoneRange; 3] {
    let Some((_, [p, m, d])) = MEANS_MM.iter().find(|(g, _)| *g == digit).copied() else {
        return INDEX_FINGER;
    };
    let source = "Buryanov & Kotiuk 2010, between joint centres";
    if digit.is_thumb() {
        // The thumb's metacarpal and proximal phalanx between the CMC, MP and IP
        // centres; no middle phalanx to scale.
        [
            range("metacarpal", p, source),
            range("proximal", m, source),
            range("distal", d + PAD_MM, source),
        ]
    } else {
        [
            range("proximal", p, source),
            range("middle", m * (25.26 / 22.38), source),
            range("distal", d + PAD_MM, source),
        ]
    }
}

/// A length this many times beyond the plausible range is a recording in another
/// unit (inches read as millimetres make a 40 mm phalanx 1.6 mm, centimetres 4 mm),
/// not a misplaced receiver.
pub const WRONG_UNIT_FACTOR: f64 = 5.0;

/// A bone length outside the human range. Its `Display` is the sentence to show, with
/// the likely cause.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthWarning {
    /// The bone and its plausible range.
    pub range: BoneRange,
    /// Its length in the model, mm.
    pub length_mm: f64,
}

impl LengthWarning {
    /// Whether the length is so far outside the range that the positions are probably
    /// not in millimetres ([`WRONG_UNIT_FACTOR`]).
    pub fn wrong_unit(&self) -> bool {
        let (r, v) = (&self.range, self.length_mm);
        v < r.min_mm / WRONG_UNIT_FACTOR || v > r.max_mm * WRONG_UNIT_FACTOR
    }
}

impl std::fmt::Display for LengthWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (r, v) = (&self.range, self.length_mm);
        let why = if self.wrong_unit() {
            "the recording's positions are probably not in millimetres"
        } else {
            "check the station map (which receiver is on which segment), the landmarks and the grasp"
        };
        let bone = if r.bone == "metacarpal" {
            "metacarpal".to_owned()
        } else {
            format!("{} phalanx", r.bone)
        };
        write!(
            f,
            "the {bone} is {v:.1} mm, outside the adult range {:.0}-{:.0} mm ({} mean {:.1} mm ± {:.0} %): {why}",
            r.min_mm,
            r.max_mm,
            r.source,
            r.mean_mm,
            RANGE_FRACTION * 100.0
        )
    }
}

/// Each of the model's bone lengths outside [`INDEX_FINGER`]'s range, with the likely
/// causes in words. Empty when every length is plausible.
///
/// ```
/// use phalanx_core::anthropometry::check_lengths;
/// use phalanx_core::capture::SegmentLengths;
/// let fine = SegmentLengths { proximal: 41.0, middle: 25.0, distal: 20.0 };
/// assert!(check_lengths(&fine).is_empty());
/// let inches = SegmentLengths { proximal: 1.6, middle: 1.0, distal: 0.8 };
/// assert_eq!(check_lengths(&inches).len(), 3);
/// ```
pub fn check_lengths(lengths: &SegmentLengths) -> Vec<LengthWarning> {
    check_digit_lengths(Digit::Index, lengths)
}

/// [`check_lengths`] against a digit's own ranges ([`bone_ranges`]).
pub fn check_digit_lengths(digit: Digit, lengths: &SegmentLengths) -> Vec<LengthWarning> {
    let values = [lengths.proximal, lengths.middle, lengths.distal];
    bone_ranges(digit)
        .iter()
        .zip(values)
        .filter(|(r, v)| !(r.min_mm..=r.max_mm).contains(v))
        .map(|(r, v)| LengthWarning {
            range: *r,
            length_mm: v,
        })
        .collect()
}

/// Whether every length is inside the human range.
pub fn lengths_plausible(lengths: &SegmentLengths) -> bool {
    check_lengths(lengths).is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_subjects_are_plausible_and_wrong_units_are_not() {
        // Table 4.1 (middle, proximal); a distal of 18-22 mm.
        for (middle, proximal) in [
            (24.1, 38.3),
            (26.2, 43.3),
            (25.0, 40.2),
            (24.5, 40.9),
            (26.5, 41.5),
        ] {
            let l = SegmentLengths {
                proximal,
                middle,
                distal: 20.0,
            };
            assert!(lengths_plausible(&l), "{l:?}");
        }
        let cm = SegmentLengths {
            proximal: 4.1,
            middle: 2.5,
            distal: 2.0,
        };
        let w = check_lengths(&cm);
        assert_eq!(w.len(), 3);
        assert!(w.iter().all(LengthWarning::wrong_unit), "{w:?}");
        assert!(w[0].to_string().contains("not in millimetres"), "{}", w[0]);
        let off = SegmentLengths {
            proximal: 54.0,
            middle: 25.0,
            distal: 20.0,
        };
        let w = check_lengths(&off);
        assert_eq!(w.len(), 1);
        assert!(!w[0].wrong_unit() && w[0].range.bone == "proximal", "{w:?}");
        assert!(w[0].to_string().contains("station map"), "{}", w[0]);
    }

    #[test]
    fn each_digit_is_checked_against_its_own_bones() {
        // A thumb of HAND.md's means between its CMC, MP and IP centres, pad included.
        let thumb = SegmentLengths {
            proximal: 46.0,
            middle: 32.0,
            distal: 25.0,
        };
        assert!(check_digit_lengths(Digit::Thumb, &thumb).is_empty());
        // Against the index finger's, its proximal phalanx (the middle slot) is long.
        let warnings = check_lengths(&thumb);
        assert_eq!(warnings.len(), 0, "{warnings:?}");
        let long = SegmentLengths {
            middle: 37.6,
            ..thumb
        };
        assert!(check_digit_lengths(Digit::Thumb, &long).is_empty());
        assert_eq!(check_lengths(&long).len(), 1);
        let w = check_digit_lengths(
            Digit::Thumb,
            &SegmentLengths {
                proximal: 20.0,
                ..thumb
            },
        );
        assert!(
            w[0].to_string().starts_with("the metacarpal is 20.0 mm"),
            "{}",
            w[0]
        );
        // A little finger's bones are a fifth shorter than the index's.
        let little = SegmentLengths {
            proximal: 26.0,
            middle: 16.0,
            distal: 15.0,
        };
        assert!(check_digit_lengths(Digit::Little, &little).is_empty());
        assert!(!check_lengths(&little).is_empty());
    }
}
