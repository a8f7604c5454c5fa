//! One device frame of a hand as OpenIGTLink messages (FORMATS.md, "Streaming out
//! live"): `dorsum` once, then a `TRANSFORM` per segment of every digit placed in the
//! frame, named `DIGIT.SEGMENT` by the digit's own bones (`index.proximal`,
//! `index.middle`, `index.distal`; `thumb.metacarpal`, `thumb.proximal`,
//! `thumb.distal`), then every raw receiver (`station_N`) as for a finger.

use crate::finger::{DeviceClock, named_frame_messages};
use crate::server::FrameMessages;
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::station_name;
use phalanx_core::kinematics::segments::SegmentFrames;
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Segment};
use std::time::Instant;

/// The device name of a digit's segment: `DIGIT.SEGMENT` (the thumb's chain slots
/// `proximal`, `middle` are its `metacarpal`, `proximal`).
pub fn segment_device_name(digit: Digit, segment: Segment) -> String {
    digit.qualified(station_name(digit, segment))
}

/// The digit whose `dorsum` frame a hand streams: the first finger placed in the frame
/// (its origin that finger's MP), the thumb's (origin its CMC) only when no finger is.
fn dorsum_digit(digits: &[(Digit, SegmentFrames)]) -> Option<usize> {
    let known = |(_, s): &&(Digit, SegmentFrames)| s.dorsum.is_some();
    digits
        .iter()
        .position(|d| known(&d) && !d.0.is_thumb())
        .or_else(|| digits.iter().position(|d| known(&d)))
}

/// The named poses of a hand's frame: `dorsum` once ([`dorsum_digit`]), then every
/// digit's known proximal, middle and distal segments.
pub fn hand_poses(digits: &[(Digit, SegmentFrames)]) -> Vec<(String, Pose)> {
    let mut out = Vec::with_capacity(1 + 3 * digits.len());
    if let Some(dorsum) = dorsum_digit(digits).and_then(|k| digits[k].1.dorsum) {
        out.push(("dorsum".to_owned(), dorsum));
    }
    for (digit, segments) in digits {
        for (segment, pose) in segments.known() {
            if segment != Segment::Dorsum {
                out.push((segment_device_name(*digit, segment), *pose));
            }
        }
    }
    out
}

/// The messages of one device frame of a hand ([`hand_poses`], then the receivers).
pub fn hand_frame_messages(
    clock: &mut DeviceClock,
    born: Instant,
    frame: &Frame,
    digits: &[(Digit, SegmentFrames)],
) -> FrameMessages {
    let poses = hand_poses(digits);
    named_frame_messages(clock, born, frame, poses.iter().map(|(n, p)| (n, p)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(with_dorsum: bool) -> SegmentFrames {
        let p = Some(Pose::identity());
        SegmentFrames {
            dorsum: if with_dorsum { p } else { None },
            proximal: p,
            middle: None,
            distal: p,
        }
    }

    #[test]
    fn names_are_the_digits_bones_and_the_dorsum_comes_once() {
        let poses = hand_poses(&[
            (Digit::Thumb, frames(true)),
            (Digit::Index, frames(true)),
            (Digit::Middle, frames(true)),
        ]);
        let names: Vec<&str> = poses.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "dorsum",
                "thumb.metacarpal",
                "thumb.distal",
                "index.proximal",
                "index.distal",
                "middle.proximal",
                "middle.distal"
            ]
        );
        assert!(
            names
                .iter()
                .all(|n| n.len() <= crate::message::DEVICE_NAME_SIZE)
        );
        let longest = [Digit::Thumb, Digit::Middle, Digit::Little]
            .into_iter()
            .flat_map(|d| Segment::ALL.map(|s| segment_device_name(d, s)))
            .map(|n| n.len())
            .max();
        assert!(longest <= Some(crate::message::DEVICE_NAME_SIZE));
        // Only the thumb placed: its dorsum frame.
        let poses = hand_poses(&[(Digit::Thumb, frames(true)), (Digit::Index, frames(false))]);
        assert_eq!(poses[0].0, "dorsum");
    }
}
