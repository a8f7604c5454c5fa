//! A hand session in memory: what `phalanx-session` reads from and writes to a hand
//! folder (`docs/FORMATS.md`, "The session folder of a hand"), and what `synth`
//! simulates for a whole hand.
//!
//! A hand is captured in *passes*, one digit at a time (HAND.md): each pass is a
//! single-digit [`Capture`] whose `meta.finger` is the digit's name. Inside a pass
//! the station roles are the finger's [`Segment`]s, whatever the digit: the
//! chain's three segments are `proximal`, `middle`, `distal` in order. On disk a
//! thumb pass names them `metacarpal`, `proximal`, `distal` ([`station_name`]):
//! the thumb's metacarpal is its chain's first segment (the role
//! [`Segment::Proximal`]), its proximal phalanx the second ([`Segment::Middle`]).
//! Likewise a digit's four points are [`Joint`]s in chain order, named in files by
//! [`Digit::joint_names`] (`thumb.cmc` is the thumb's [`Joint::Mp`]).

use crate::capture::{Capture, CaptureRequest, JointPositions, Receivers, SegmentLengths, Trial};
use crate::digit::Digit;
use crate::math::{Point3, Vector3};
use crate::sample::{Hand, Joint, Segment, Station};

/// The file name of a station role in a pass of `digit`: a finger's `dorsum`,
/// `proximal`, `middle`, `distal`, `stylus`; the thumb's `dorsum`, `metacarpal`,
/// `proximal`, `distal`, `stylus`.
pub fn station_name(digit: Digit, segment: Segment) -> &'static str {
    match (digit.is_thumb(), segment) {
        (true, Segment::Proximal) => "metacarpal",
        (true, Segment::Middle) => "proximal",
        (_, other) => other.name(),
    }
}

/// The station role a pass of `digit` means by `name` ([`station_name`]'s inverse);
/// `None` for a name that digit's pass does not have (a thumb pass naming `middle`,
/// a finger pass naming `metacarpal`).
pub fn segment_of(digit: Digit, name: &str) -> Option<Segment> {
    Segment::ALL
        .into_iter()
        .find(|&s| station_name(digit, s) == name)
}

/// A joint's name in a hand file, `DIGIT.JOINT`: the digit's point at chain place
/// `joint` (`Joint::Mp` is the thumb's `cmc`).
pub fn joint_name(digit: Digit, joint: Joint) -> String {
    let k = Joint::ALL.iter().position(|&j| j == joint).unwrap_or(0);
    digit.qualified(digit.joint_names()[k])
}

/// Parses a hand file's joint name `DIGIT.JOINT` into its digit and chain place.
pub fn parse_joint_name(name: &str) -> Option<(Digit, Joint)> {
    let (digit, joint) = name.split_once('.')?;
    let digit: Digit = digit.parse().ok()?;
    let k = digit.joint_names().iter().position(|&j| j == joint)?;
    Some((digit, Joint::ALL[k]))
}

/// The stations that stay on the hand all session (the hand's `session.json`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HandStations {
    /// The dorsum receiver.
    pub dorsum: Station,
    /// Each digit's distal receiver (the nails), in the order of `digits`.
    pub distal: Vec<(Digit, Station)>,
    /// The stylus, if mapped.
    pub stylus: Option<Station>,
}

impl HandStations {
    /// The distal station of a digit, if mapped.
    pub fn distal_of(&self, digit: Digit) -> Option<Station> {
        self.distal
            .iter()
            .find(|&&(d, _)| d == digit)
            .map(|&(_, s)| s)
    }

    /// Every mapped station with its file name (`dorsum`, `thumb.distal`, …, `stylus`).
    pub fn named(&self) -> Vec<(String, Station)> {
        let mut out = vec![("dorsum".to_owned(), self.dorsum)];
        out.extend(
            self.distal
                .iter()
                .map(|&(d, s)| (format!("{}.distal", d.name()), s)),
        );
        out.extend(self.stylus.map(|s| ("stylus".to_owned(), s)));
        out
    }
}

/// The hand's `session.json`, without its `format` tag.
#[derive(Debug, Clone, PartialEq)]
pub struct HandMeta {
    /// Subject identifier.
    pub subject: String,
    /// Which hand.
    pub hand: Hand,
    /// The digits captured, thumb first (each has a pass folder of its name).
    pub digits: Vec<Digit>,
    /// The stations that stay.
    pub stations: HandStations,
    /// When the session was created (RFC 3339).
    pub created: String,
    /// `simulated`, or the device's name.
    pub device: String,
}

/// One digit's pass: a single-digit session (its folder), and the thumb's extra
/// recordings `circumduction.csv` and `opposition.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct DigitPass {
    /// The digit (`capture.meta.finger` is its name).
    pub digit: Digit,
    /// The pass folder's recordings.
    pub capture: Capture,
    /// Recordings beside the single-digit files, by file stem (the thumb's
    /// `circumduction`, `opposition`; empty for a finger).
    pub extra: Vec<Trial>,
}

/// Every recording of a hand session.
#[derive(Debug, Clone, PartialEq)]
pub struct HandCapture {
    /// The hand's `session.json`.
    pub meta: HandMeta,
    /// One pass per digit, in the order of `meta.digits`.
    pub passes: Vec<DigitPass>,
    /// The hand's `trials/*.csv` (`six_receiver`, `pinch`), by name.
    pub trials: Vec<Trial>,
}

/// What a computation reads of a [`HandCapture`]: of each pass's steps what `pass`
/// asks, of its other recordings (the thumb's `circumduction`, `opposition`) the
/// receivers `motions` names, and whether the hand's trials at all. A reader
/// (`phalanx_session::hand::read_hand_for`) may leave out what is not asked for: the
/// computation's result is the same ([`crate::hand::HAND_BUILD_READS`] is a hand
/// model build's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HandRequest {
    /// Of each pass's steps (`pass.trials` is of the pass folder's own `trials/`).
    pub pass: CaptureRequest,
    /// Of each pass's other recordings ([`DigitPass::extra`]).
    pub motions: Receivers,
    /// Whether [`HandCapture::trials`] are read.
    pub trials: bool,
}

impl HandRequest {
    /// Everything: every receiver of every recording, and the trials.
    pub const ALL: HandRequest = HandRequest {
        pass: CaptureRequest::ALL,
        motions: Receivers::All,
        trials: true,
    };

    /// `hand` with only what is asked for: what a reader that leaves the rest out
    /// gives.
    pub fn project(&self, hand: &HandCapture) -> HandCapture {
        HandCapture {
            meta: hand.meta.clone(),
            passes: hand
                .passes
                .iter()
                .map(|p| DigitPass {
                    digit: p.digit,
                    capture: self.pass.project(&p.capture),
                    extra: p
                        .extra
                        .iter()
                        .map(|t| Trial {
                            name: t.name.clone(),
                            frames: self.motions.project(&t.frames, &p.capture.meta.stations),
                        })
                        .collect(),
                })
                .collect(),
            trials: if self.trials {
                hand.trials.clone()
            } else {
                Vec::new()
            },
        }
    }
}

impl HandCapture {
    /// The pass of a digit, if captured.
    pub fn pass(&self, digit: Digit) -> Option<&DigitPass> {
        self.passes.iter().find(|p| p.digit == digit)
    }

    /// A hand trial by name, if recorded.
    pub fn trial(&self, name: &str) -> Option<&Trial> {
        self.trials.iter().find(|t| t.name == name)
    }
}

/// The true thumb CMC: two axes that neither cross nor meet at a right angle
/// (HAND.md), world frame at the reference posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmcTruth {
    /// The flexion-extension axis (fixed in the dorsum), unit, positive into flexion.
    pub flexion_axis: Vector3,
    /// Its foot on the two axes' common perpendicular.
    pub flexion_point: Point3,
    /// The abduction-adduction axis (fixed in the metacarpal) at the reference
    /// posture, unit, positive into palmar abduction.
    pub abduction_axis: Vector3,
    /// Its foot on the common perpendicular.
    pub abduction_point: Point3,
}

impl CmcTruth {
    /// The joint's reported point: the midpoint of the common perpendicular.
    pub fn centre(&self) -> Point3 {
        Point3::from((self.flexion_point.coords + self.abduction_point.coords) * 0.5)
    }

    /// The length of the common perpendicular, mm.
    pub fn separation_mm(&self) -> f64 {
        (self.abduction_point - self.flexion_point).norm()
    }

    /// The angle between the two axes, degrees (0-90).
    pub fn angle_deg(&self) -> f64 {
        self.flexion_axis
            .dot(&self.abduction_axis)
            .abs()
            .clamp(0.0, 1.0)
            .acos()
            .to_degrees()
    }
}

/// The ground truth of one digit, world frame at the reference posture; points and
/// axes in chain order (the thumb's `reference.mp` is its `cmc`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DigitTruth {
    /// Which digit.
    pub digit: Digit,
    /// The digit's four points at the reference posture (a finger's `mp`, `pip`,
    /// `dip`, `tip`; the thumb's `cmc`, `mp`, `ip`, `tip`).
    pub reference: JointPositions,
    /// The hinge axes of the second and third joints (a finger's PIP and DIP, the
    /// thumb's MP and IP), and the first joint's flexion axis (a finger's MP; the
    /// thumb's CMC flexion-extension axis), unit, positive into flexion:
    /// `[first, second, third]`.
    pub axes: [Vector3; 3],
    /// The chain's three segment lengths between its points (a finger's proximal,
    /// middle, distal phalanx; the thumb's metacarpal, proximal, distal).
    pub lengths_mm: SegmentLengths,
    /// A finger's metacarpal length (drawn, lays out its MP on the dorsum); `None`
    /// for the thumb, whose metacarpal is `lengths_mm.proximal`.
    pub metacarpal_mm: Option<f64>,
    /// The thumb's CMC axes; `None` for a finger.
    pub cmc: Option<CmcTruth>,
}

/// The ground truth of a simulated hand session (`truth.json` of a hand folder).
#[derive(Debug, Clone, PartialEq)]
pub struct HandTruth {
    /// Per digit, in the order of the hand's `digits`.
    pub digits: Vec<DigitTruth>,
    /// The stylus tip in the stylus receiver's frame.
    pub stylus_tip_in_sensor_mm: Vector3,
    /// The subject's hand-size factor (1 = the table's means).
    pub hand_size: f64,
}

/// One point of one digit at one frame: a row of a hand's `joints.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandJointSample {
    /// The device frame counter.
    pub frame: u64,
    /// Device time, seconds.
    pub t_s: f64,
    /// Which digit.
    pub digit: Digit,
    /// Which of its points, in chain order ([`joint_name`] gives the file name).
    pub joint: Joint,
    /// Its position in the world frame, mm.
    pub position: Point3,
}

/// The true joint positions of one recording of a hand session
/// (`truth/<name>.joints.csv`, or `truth/<digit>/<name>.joints.csv` for a pass's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HandTruthRecording {
    /// The recording's name: a hand trial's (`six_receiver`, `pinch`), or a pass
    /// recording's (`stylus_pivot`, `reference`, `landmarks`, `grasp`,
    /// `circumduction`, `opposition`).
    pub name: String,
    /// The pass it belongs to; `None` for a hand trial.
    pub digit: Option<Digit>,
    /// One row per point per digit per frame.
    pub joints: Vec<HandJointSample>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thumb_stations_are_named_for_its_bones() {
        assert_eq!(station_name(Digit::Thumb, Segment::Proximal), "metacarpal");
        assert_eq!(station_name(Digit::Thumb, Segment::Middle), "proximal");
        assert_eq!(station_name(Digit::Index, Segment::Middle), "middle");
        for d in Digit::ALL {
            for s in Segment::ALL {
                assert_eq!(segment_of(d, station_name(d, s)), Some(s));
            }
        }
        assert_eq!(segment_of(Digit::Thumb, "middle"), None);
        assert_eq!(segment_of(Digit::Ring, "metacarpal"), None);
    }

    #[test]
    fn joint_names_round_trip() {
        assert_eq!(joint_name(Digit::Thumb, Joint::Mp), "thumb.cmc");
        assert_eq!(joint_name(Digit::Thumb, Joint::Dip), "thumb.ip");
        assert_eq!(joint_name(Digit::Little, Joint::Pip), "little.pip");
        for d in Digit::ALL {
            for j in Joint::ALL {
                assert_eq!(parse_joint_name(&joint_name(d, j)), Some((d, j)));
            }
        }
        assert_eq!(parse_joint_name("thumb.pip"), None);
        assert_eq!(parse_joint_name("mp"), None);
    }
}
