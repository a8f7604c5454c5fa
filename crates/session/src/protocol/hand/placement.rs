//! Where the roaming receivers sit (HAND.md, "Receivers and passes"): before a
//! digit's pass records anything, its roaming pair must be on that digit, not
//! left on the digit before. Two checks, both from the receivers alone:
//!
//! - **Within reach** ([`placement`]): the outer roaming receiver (a finger's
//!   middle phalanx, the thumb's proximal phalanx) lies no farther from the
//!   named digit's nail receiver than the two phalanges between them are long;
//!   the inner receiver no farther from the outer than its own two bones.
//! - **Moving with the digit** ([`co_motion`]), while the digit bends (the
//!   placement step asks for two bends; the grasp has ten): the named digit's
//!   nail travels tens of millimetres relative to the dorsum, and a receiver
//!   on the same digit, one joint away, travels with it: their distance
//!   changes only by what the one joint between them does to two receivers
//!   taped on its dorsal side. A receiver left on another digit keeps its
//!   distance to that digit's nail instead, which names it.
//!
//! Nearness alone cannot tell: at rest a finger's middle phalanx lies about as
//! near its neighbour's nail as its own (the simulated hands put them 23 and
//! 26 mm, 28 and 26 mm apart).

use super::HandBlocked;
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::HandStations;
use phalanx_core::math::Point3;
use phalanx_core::sample::{Frame, Station};

/// The longest that each digit's two outer phalanges can put its outer roaming
/// receiver from its nail receiver, mm: the sum of the two bones' mean + 3 SD
/// (HAND.md's table after Buryanov & Kotiuk 2010: a finger's middle and
/// distal phalanges, the thumb's proximal and distal) and 5 mm of the distal
/// pad the nail receiver may sit over. Index (22.4 + 7.5) + (15.8 + 6.9) + 5 =
/// 57.6; middle 26.3 + 9.0 + 17.4 + 5.7 + 5 = 63.4; ring 25.7 + 9.9 + 17.3 + 6.6 +
/// 5 = 64.5; little 18.1 + 7.5 + 16.0 + 7.5 + 5 = 54.1; thumb 31.6 + 9.3 + 21.7 +
/// 4.8 + 5 = 72.4.
pub fn outer_reach_mm(digit: Digit) -> f64 {
    match digit {
        Digit::Thumb => 72.4,
        Digit::Index => 57.6,
        Digit::Middle => 63.4,
        Digit::Ring => 64.5,
        Digit::Little => 54.1,
    }
}

/// The longest between the two roaming receivers of a digit, mm: its inner two
/// bones' mean + 3 SD (a finger's proximal and middle phalanges, the thumb's
/// metacarpal and proximal phalanx), same table.
pub fn pair_reach_mm(digit: Digit) -> f64 {
    match digit {
        Digit::Thumb => 46.2 + 11.7 + 31.6 + 9.3,
        Digit::Index => 39.8 + 14.7 + 22.4 + 7.5,
        Digit::Middle => 44.6 + 11.4 + 26.3 + 9.0,
        Digit::Ring => 41.4 + 11.7 + 25.7 + 9.9,
        Digit::Little => 32.7 + 8.4 + 18.1 + 7.5,
    }
}

/// How much the distance between a digit's outer roaming receiver and its nail
/// receiver may change over its grasp, mm. The one joint between them (DIP; the
/// thumb's IP) flexes up to 90°; a receiver taped on the dorsal side of each
/// bone sits at most 10 mm above the joint's axis (skin, tape, the receiver's
/// half-height), and a 90° flexion carries two such points apart by at most
/// √2 × 10 mm ≈ 14 mm beyond their distance along the bones: 15 mm.
pub const CO_MOTION_MM: f64 = 15.0;

/// The least travel of the nail receiver relative to the dorsum over a grasp
/// for the co-motion check to mean anything, mm: twice [`CO_MOTION_MM`]. A
/// grasp that passes its own gate (ten cycles of at least 20° at the distal
/// receiver) moves the nail 30 mm and more.
pub const CO_MOTION_MIN_TRAVEL_MM: f64 = 2.0 * CO_MOTION_MM;

/// Where the roaming pair is found.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The digit the pass names.
    pub digit: Digit,
    /// The outer roaming receiver.
    pub outer: Station,
    /// Its mean distance to each digit's nail receiver seen, mm, nearest first.
    pub to_nails_mm: Vec<(Digit, f64)>,
    /// How much each of those distances changed over the frames, mm (least and
    /// largest): a nail on the same digit keeps it.
    pub ranges_mm: Vec<(Digit, f64)>,
    /// The named digit's nail and the outer receiver over the frames.
    pub co: Option<CoMotion>,
    /// The mean distance between the two roaming receivers, mm.
    pub pair_mm: Option<f64>,
}

impl Placement {
    /// The distance to the named digit's nail, mm.
    pub fn to_own_nail_mm(&self) -> Option<f64> {
        self.to_nails_mm
            .iter()
            .find(|(d, _)| *d == self.digit)
            .map(|&(_, mm)| mm)
    }

    /// The digit whose nail the outer receiver is nearest.
    pub fn nearest(&self) -> Option<Digit> {
        self.to_nails_mm.first().map(|&(d, _)| d)
    }

    /// Another digit whose nail keeps its distance to the outer receiver best
    /// (where the pair is, when it is not on the named digit).
    pub fn kept_by(&self) -> Option<Digit> {
        self.ranges_mm
            .iter()
            .filter(|(d, r)| *d != self.digit && *r <= CO_MOTION_MM)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|&(d, _)| d)
    }

    /// The gate: the pair within reach of the named digit's nail, and (once the
    /// digit has bent) moving with it.
    pub fn check(&self) -> Result<(), HandBlocked> {
        let misplaced = |why: String| HandBlocked::Misplaced {
            digit: self.digit,
            why,
        };
        let own = self.to_own_nail_mm().ok_or_else(|| {
            misplaced(format!(
                "the {}'s nail receiver is not seen; check its cable",
                self.digit
            ))
        })?;
        let bent = self
            .co
            .filter(|c| c.nail_travel_mm >= CO_MOTION_MIN_TRAVEL_MM);
        if let Some(co) = bent {
            co.check(self.digit, self.outer).map_err(|e| match (e, self.kept_by()) {
                (HandBlocked::Misplaced { digit, why }, Some(on)) => HandBlocked::Misplaced {
                    digit,
                    why: format!(
                        "{why}; it keeps its distance to the {on}'s nail: the pair is still on the {on}"
                    ),
                },
                (e, _) => e,
            })?;
        }
        let reach = outer_reach_mm(self.digit);
        if own > reach {
            let on = self
                .nearest()
                .filter(|&d| d != self.digit)
                .map_or_else(String::new, |d| format!(" (it is nearest the {d}'s)"));
            return Err(misplaced(format!(
                "roaming receiver {} is {own:.0} mm from the {}'s nail, farther than the two \
                 phalanges between them reach ({reach:.0} mm){on}",
                self.outer, self.digit
            )));
        }
        if let Some(pair) = self.pair_mm {
            let reach = pair_reach_mm(self.digit);
            if pair > reach {
                return Err(misplaced(format!(
                    "the two roaming receivers are {pair:.0} mm apart, more than the {}'s two \
                     bones they sit on reach ({reach:.0} mm)",
                    self.digit
                )));
            }
        }
        if bent.is_none() {
            return Err(HandBlocked::Bend { digit: self.digit });
        }
        Ok(())
    }
}

/// Where the roaming pair `pair` (inner, outer) is found over `frames`: the mean
/// distance of the outer receiver to each digit's nail receiver, and between
/// the two; `None` without a frame that holds the outer receiver.
pub fn placement(
    frames: &[&Frame],
    digit: Digit,
    pair: [Station; 2],
    stations: &HandStations,
) -> Option<Placement> {
    let [inner, outer] = pair;
    let mean_distance = |a: Station, b: Station| -> Option<f64> {
        let d: Vec<f64> = frames
            .iter()
            .filter_map(|f| {
                Some(distance(
                    f.pose(a)?.translation.into(),
                    f.pose(b)?.translation.into(),
                ))
            })
            .collect();
        (!d.is_empty()).then(|| d.iter().sum::<f64>() / d.len() as f64)
    };
    if !frames.iter().any(|f| f.pose(outer).is_some()) {
        return None;
    }
    let mut to_nails_mm: Vec<(Digit, f64)> = stations
        .distal
        .iter()
        .filter_map(|&(d, s)| Some((d, mean_distance(outer, s)?)))
        .collect();
    to_nails_mm.sort_by(|a, b| a.1.total_cmp(&b.1));
    let owned: Vec<Frame> = frames.iter().map(|f| (*f).clone()).collect();
    let ranges_mm = stations
        .distal
        .iter()
        .filter_map(|&(d, s)| {
            let c = co_motion(&owned, stations.dorsum, outer, s)?;
            Some((d, c.distance_mm.1 - c.distance_mm.0))
        })
        .collect();
    let co = stations
        .distal_of(digit)
        .and_then(|nail| co_motion(&owned, stations.dorsum, outer, nail));
    Some(Placement {
        digit,
        outer,
        to_nails_mm,
        ranges_mm,
        co,
        pair_mm: mean_distance(inner, outer),
    })
}

fn distance(a: Point3, b: Point3) -> f64 {
    (a - b).norm()
}

/// What the grasp shows of the outer roaming receiver and the nail receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoMotion {
    /// The nail receiver's travel relative to the dorsum (largest distance from
    /// its first position in the dorsum's frame), mm.
    pub nail_travel_mm: f64,
    /// The least and largest distance between the outer roaming receiver and
    /// the nail receiver, mm.
    pub distance_mm: (f64, f64),
}

impl CoMotion {
    /// The gate: the outer receiver travels with the nail.
    pub fn check(&self, digit: Digit, outer: Station) -> Result<(), HandBlocked> {
        let (lo, hi) = self.distance_mm;
        if self.nail_travel_mm >= CO_MOTION_MIN_TRAVEL_MM && hi - lo > CO_MOTION_MM {
            return Err(HandBlocked::Misplaced {
                digit,
                why: format!(
                    "as the {digit} bent, its nail moved {:.0} mm, but its distance to roaming \
                     receiver {outer} went from {lo:.0} to {hi:.0} mm (a receiver on the same \
                     digit keeps it within {CO_MOTION_MM:.0} mm): that receiver is on another digit",
                    self.nail_travel_mm
                ),
            });
        }
        Ok(())
    }
}

/// The co-motion of the outer roaming receiver and the nail receiver over a
/// grasp's frames; `None` without a frame holding all three receivers.
pub fn co_motion(
    frames: &[Frame],
    dorsum: Station,
    outer: Station,
    nail: Station,
) -> Option<CoMotion> {
    let mut first = None;
    let mut travel = 0f64;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in frames {
        let (Some(d), Some(o), Some(n)) = (f.pose(dorsum), f.pose(outer), f.pose(nail)) else {
            continue;
        };
        let nail_in_dorsum = d.inverse_transform_point(&n.translation.into());
        let start = *first.get_or_insert(nail_in_dorsum);
        travel = travel.max(distance(nail_in_dorsum, start));
        let gap = distance(o.translation.into(), n.translation.into());
        lo = lo.min(gap);
        hi = hi.max(gap);
    }
    first.map(|_| CoMotion {
        nail_travel_mm: travel,
        distance_mm: (lo, hi),
    })
}
