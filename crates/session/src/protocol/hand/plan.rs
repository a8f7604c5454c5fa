//! The station plan of a hand session (HAND.md, "Receivers and passes"): which
//! stations stay on all session (the dorsum, each digit's distal receiver, the
//! stylus), which pairs roam from digit to digit, how many digits one pass
//! instruments at once, and whether the unit has the stations for it.

use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::HandStations;
use phalanx_core::sample::{MAX_STATION, Segment, Station, StationMap};

/// Stations a hand of `digits` digits needs at the least: the dorsum, one
/// distal receiver per digit, one roaming pair, the stylus.
pub fn stations_needed(digits: usize) -> usize {
    1 + digits + 2 + 1
}

/// The unit cannot carry the hand asked for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// No digit chosen.
    #[error("choose at least one digit")]
    NoDigits,
    /// Fewer stations than the least the digits need.
    #[error(
        "{} need {needed} stations (the dorsum, {} distal receiver{}, the roaming pair, the stylus), \
         but this unit has {unit}: choose fewer digits{}",
        digit_list(.digits), .digits.len(), if .digits.len() == 1 { "" } else { "s" },
        fewer_hint(*.unit)
    )]
    TooFewStations {
        /// The digits asked for.
        digits: Vec<Digit>,
        /// Stations they need.
        needed: usize,
        /// Stations the unit has.
        unit: usize,
    },
}

fn fewer_hint(unit: usize) -> String {
    // The largest hand that fits: digits d with 1 + d + 2 + 1 <= unit.
    match unit.saturating_sub(4) {
        0 => ", or use a unit with at least 5 stations".to_owned(),
        n => {
            format!(" (this unit carries at most {n} in one session) or a unit with more stations")
        }
    }
}

fn digit_list(digits: &[Digit]) -> String {
    let names: Vec<&str> = digits.iter().map(|d| d.name()).collect();
    match names.len() {
        1 => format!("The {}", names[0]),
        _ => format!("The {}", names.join(", ")),
    }
}

/// The plan of a hand session: the stations that stay, the roaming pairs and
/// the passes.
///
/// Stations are numbered as `phalanx simulate` numbers them (HAND.md): the
/// dorsum 1, the distal receivers 2, 3, … in hand order, then the roaming
/// pairs, the stylus last. A unit with stations to spare takes several
/// roaming pairs, and one pass instruments as many digits as it has pairs
/// (16 stations: thumb, index and middle at once).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HandPlan {
    /// The digits, thumb first.
    pub digits: Vec<Digit>,
    /// The stations that stay.
    pub stations: HandStations,
    /// The roaming pairs: a finger's proximal and middle receivers (the
    /// thumb's metacarpal and proximal), one pair per digit of a pass.
    pub pairs: Vec<[Station; 2]>,
    /// The digits of each pass, in order.
    pub passes: Vec<Vec<Digit>>,
    /// The unit's stations.
    pub unit_stations: usize,
}

impl HandPlan {
    /// The plan of `digits` (in any order; taken thumb first, each once) on a
    /// unit of `unit_stations` stations (a Liberty has 4, 8 or 16).
    pub fn new(digits: &[Digit], unit_stations: usize) -> Result<Self, PlanError> {
        let digits: Vec<Digit> = Digit::ALL
            .into_iter()
            .filter(|d| digits.contains(d))
            .collect();
        if digits.is_empty() {
            return Err(PlanError::NoDigits);
        }
        let unit = unit_stations.min(usize::from(MAX_STATION));
        let n = digits.len();
        let needed = stations_needed(n);
        if unit < needed {
            return Err(PlanError::TooFewStations {
                digits,
                needed,
                unit,
            });
        }
        // Pairs left once the dorsum, the distal receivers and the stylus are on.
        let k = ((unit - n - 2) / 2).clamp(1, n);
        // At most 16 stations: every number fits a u8.
        #[allow(clippy::cast_possible_truncation)]
        let st = |i: usize| i as Station;
        let distal = digits.iter().copied().zip((2..).map(st)).collect();
        let pairs: Vec<[Station; 2]> = (0..k)
            .map(|j| [st(n + 2 + 2 * j), st(n + 3 + 2 * j)])
            .collect();
        Ok(Self {
            stations: HandStations {
                dorsum: 1,
                distal,
                stylus: Some(st(n + 2 + 2 * k)),
            },
            passes: digits.chunks(k).map(<[Digit]>::to_vec).collect(),
            digits,
            pairs,
            unit_stations: unit,
        })
    }

    /// Stations the plan uses.
    pub fn stations_used(&self) -> usize {
        self.stations.named().len() + 2 * self.pairs.len()
    }

    /// The pass `digit` is in, and its place in it.
    pub fn pass_of(&self, digit: Digit) -> Option<(usize, usize)> {
        self.passes
            .iter()
            .enumerate()
            .find_map(|(p, ds)| ds.iter().position(|&d| d == digit).map(|i| (p, i)))
    }

    /// The roaming pair on `digit` during its pass.
    pub fn pair_of(&self, digit: Digit) -> Option<[Station; 2]> {
        let (_, i) = self.pass_of(digit)?;
        self.pairs.get(i).copied()
    }

    /// Whether the roaming pairs are moved onto `digit`'s pass when it starts:
    /// true for the first digit of each pass; the others of the pass already
    /// wear theirs.
    pub fn moves_onto(&self, digit: Digit) -> bool {
        self.passes.iter().any(|p| p.first() == Some(&digit))
    }

    /// The digits after which `digit`'s pass comes (the digits of earlier passes).
    pub fn digits_before(&self, digit: Digit) -> Vec<Digit> {
        let Some((pass, _)) = self.pass_of(digit) else {
            return Vec::new();
        };
        self.passes[..pass].iter().flatten().copied().collect()
    }

    /// The station map of `digit`'s pass folder: the hand's dorsum and the
    /// digit's distal receiver, its roaming pair, the stylus (roles as
    /// `phalanx_core::hand_capture` defines them).
    pub fn pass_map(&self, digit: Digit) -> Option<StationMap> {
        let [a, b] = self.pair_of(digit)?;
        let mut pairs = vec![
            (Segment::Dorsum, u32::from(self.stations.dorsum)),
            (Segment::Proximal, u32::from(a)),
            (Segment::Middle, u32::from(b)),
            (Segment::Distal, u32::from(self.stations.distal_of(digit)?)),
        ];
        pairs.extend(
            self.stations
                .stylus
                .map(|s| (Segment::Stylus, u32::from(s))),
        );
        StationMap::new(pairs).ok()
    }

    /// The stations of the hand's trials: the dorsum and every distal receiver.
    pub fn staying(&self) -> Vec<Station> {
        let mut s = vec![self.stations.dorsum];
        s.extend(self.stations.distal.iter().map(|&(_, s)| s));
        s
    }

    /// One line per station: what carries it and when, as the setup shows the plan.
    pub fn describe(&self) -> Vec<(Station, String)> {
        let mut rows = vec![(
            self.stations.dorsum,
            "dorsum: the back of the hand, all session".to_owned(),
        )];
        for &(d, s) in &self.stations.distal {
            let nail = if d.is_thumb() { "thumbnail" } else { "nail" };
            rows.push((s, format!("{d}.distal: the {d}'s {nail}, all session")));
        }
        for (j, pair) in self.pairs.iter().enumerate() {
            let on: Vec<String> = self
                .passes
                .iter()
                .filter_map(|p| p.get(j))
                .map(|d| d.name().to_owned())
                .collect();
            for (k, &s) in pair.iter().enumerate() {
                let names: Vec<String> = self
                    .passes
                    .iter()
                    .filter_map(|p| p.get(j))
                    .map(|d| format!("{d}.{}", d.roaming_stations()[k]))
                    .collect();
                rows.push((
                    s,
                    format!(
                        "roaming: {} (passes: {})",
                        names.join(", "),
                        on.join(", then ")
                    ),
                ));
            }
        }
        if let Some(s) = self.stations.stylus {
            rows.push((s, "stylus".to_owned()));
        }
        rows.sort_by_key(|(s, _)| *s);
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_whole_hand_on_sixteen_stations_takes_four_digits_then_one() {
        let plan = HandPlan::new(&Digit::ALL, 16).expect("16 stations carry the hand");
        assert_eq!(plan.pairs.len(), 4);
        assert_eq!(
            plan.passes,
            vec![
                vec![Digit::Thumb, Digit::Index, Digit::Middle, Digit::Ring],
                vec![Digit::Little]
            ]
        );
        assert_eq!(plan.stations.stylus, Some(15));
        assert_eq!(plan.stations_used(), 15);
        assert!(plan.moves_onto(Digit::Thumb) && plan.moves_onto(Digit::Little));
        assert!(!plan.moves_onto(Digit::Index));
        assert_eq!(plan.pair_of(Digit::Little), Some([7, 8]));
    }

    #[test]
    fn thumb_index_middle_on_sixteen_stations_is_one_pass() {
        let plan = HandPlan::new(&[Digit::Middle, Digit::Thumb, Digit::Index], 16).unwrap();
        assert_eq!(plan.digits, [Digit::Thumb, Digit::Index, Digit::Middle]);
        assert_eq!(plan.passes.len(), 1);
        assert_eq!(plan.pair_of(Digit::Middle), Some([9, 10]));
    }

    #[test]
    fn an_eight_station_unit_takes_one_pair_and_refuses_the_whole_hand() {
        // The synthetic layout of HAND.md: one pair after the distal receivers.
        let plan = HandPlan::new(&[Digit::Thumb, Digit::Index, Digit::Middle], 8).unwrap();
        assert_eq!(plan.pairs, vec![[5, 6]]);
        assert_eq!(plan.stations.stylus, Some(7));
        assert_eq!(plan.passes.len(), 3);
        let err = HandPlan::new(&Digit::ALL, 8).unwrap_err();
        assert_eq!(
            err.to_string(),
            "The thumb, index, middle, ring, little need 9 stations (the dorsum, 5 distal \
             receivers, the roaming pair, the stylus), but this unit has 8: choose fewer digits \
             (this unit carries at most 4 in one session) or a unit with more stations"
        );
        assert_eq!(HandPlan::new(&[], 16).unwrap_err(), PlanError::NoDigits);
    }

    #[test]
    fn one_digit_is_the_single_finger_layout() {
        let plan = HandPlan::new(&[Digit::Index], 8).unwrap();
        let map = plan.pass_map(Digit::Index).unwrap();
        assert_eq!(map.station(Segment::Dorsum), Some(1));
        assert_eq!(map.station(Segment::Distal), Some(2));
        assert_eq!(map.station(Segment::Proximal), Some(3));
        assert_eq!(map.station(Segment::Stylus), Some(5));
    }
}
