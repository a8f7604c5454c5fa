//! What the user reads: each step's instructions and where each landmark is, in
//! words a subject can follow (the protocol of thesis 3-2, spoken).

use super::{Protocol, Step};
use phalanx_core::digit::Digit;
use phalanx_core::sample::{Joint, Segment};

/// Where a landmark is on the finger, in words a subject can follow.
pub fn describe_landmark(joint: Joint) -> &'static str {
    match joint {
        Joint::Tip => "the middle of the distal edge of the nail",
        Joint::Dip => "the middle of the skin crease over the last finger joint (DIP)",
        Joint::Pip => "the middle of the skin crease over the middle finger joint (PIP)",
        Joint::Mp => "the middle of the crease over the knuckle (MP)",
    }
}

/// Where a landmark of a digit is, in words a subject can follow: a finger's
/// as [`describe_landmark`] says, the thumb's own (its slots hold `cmc`, `mp`,
/// `ip`, `tip`).
pub fn describe_digit_landmark(digit: Digit, joint: Joint) -> &'static str {
    if !digit.is_thumb() {
        return describe_landmark(joint);
    }
    match joint {
        Joint::Tip => "the middle of the distal edge of the thumbnail",
        Joint::Dip => "the middle of the skin crease over the thumb's last joint (IP)",
        Joint::Pip => "the middle of the knuckle at the base of the thumb's phalanx (MP)",
        Joint::Mp => "the base of the thumb's metacarpal, where it meets the wrist (CMC)",
    }
}

/// [`describe_landmark`] for a label (`tip`, `dip`, `pip`, `mp`, as
/// [`super::LandmarkStatus::label`] gives it); a label that is not a joint's is
/// said to be none of the protocol's.
pub fn landmark_description(label: &str) -> &'static str {
    label
        .parse()
        .map_or("no landmark of the protocol", describe_landmark)
}

impl Protocol {
    /// The current step's instructions, in words a subject can follow.
    pub fn instructions(&self) -> String {
        let st = |seg: Segment| {
            self.meta
                .stations
                .station(seg)
                .map_or_else(|| "(unassigned)".to_owned(), |s| s.to_string())
        };
        match self.current {
            Step::Setup => format!(
                "Tape receiver {} on the back of the hand, receiver {} on the first finger bone, \
                 receiver {} on the middle bone and receiver {} on the fingernail; the stylus is \
                 receiver {}. Rest the hand on the table. When every receiver shows as seen, press Next.",
                st(Segment::Dorsum),
                st(Segment::Proximal),
                st(Segment::Middle),
                st(Segment::Distal),
                st(Segment::Stylus),
            ),
            Step::StylusPivot => format!(
                "Put the stylus tip in the pivot dimple and press Start. Keep the tip in the dimple \
                 and swing the stylus slowly in a wide cone. When the pivot RMS is below {:.1} mm, press Next.",
                self.gates.pivot_rms_mm
            ),
            Step::Reference => format!(
                "Lay the hand flat on the table with the finger stretched, and keep completely still. \
                 When the stillness figure is green, press Start and hold still for {:.0} seconds.",
                self.gates.reference_duration_s
            ),
            Step::Landmarks => match self.next_landmark_joint() {
                Some(joint) => format!(
                    "Keep the hand in the reference posture. Rest the stylus tip on {} and press \
                     Capture {}; keep the stylus still until it is captured.",
                    describe_digit_landmark(self.digit(), joint),
                    self.digit().joint_name(joint)
                ),
                None => "All landmarks are captured. Capture any again if its spread is high, \
                         otherwise press Next."
                    .to_owned(),
            },
            Step::Grasp => format!(
                "Press Start, then close and open the finger with the metronome: close while the bar \
                 says Flex, open while it says Extend, one full grasp every {:.0} seconds. \
                 Recording stops by itself after {} grasps.",
                self.gates.grasp_period_s, self.gates.grasp_cycles
            ),
            Step::Model => "Press Build model. Check the quality table; redo any step whose \
                            figure is poor, then press Next."
                .to_owned(),
            Step::Trials => {
                "The proximal and middle receivers may be removed now. Press Start trial, \
                             move the finger freely, and press Stop trial when done."
                    .to_owned()
            }
        }
    }
}
