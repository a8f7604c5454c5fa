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
    /// A role the plan does not have (a digit not chosen, a pair beyond the plan's).
    #[error("this plan has no {role}")]
    NoSuchRole {
        /// The role asked for.
        role: StationRole,
    },
    /// A station outside the unit's.
    #[error("station {station} for {role} is not one of this unit's stations 1 to {unit}")]
    StationOutOfRange {
        /// The role.
        role: StationRole,
        /// The station asked for.
        station: usize,
        /// Stations the unit has.
        unit: usize,
    },
    /// Two roles on one station.
    #[error(
        "station {station} cannot carry {role}: it carries {other}; give {other} another station first"
    )]
    StationTaken {
        /// The station asked for.
        station: Station,
        /// The role it was asked for.
        role: StationRole,
        /// The role that has it.
        other: StationRole,
    },
}

/// What a station of the plan carries: a receiver that stays (the dorsum, a
/// digit's nail), one of a roaming pair, or the stylus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum StationRole {
    /// The dorsum receiver.
    Dorsum,
    /// A digit's distal (nail) receiver.
    Distal(Digit),
    /// A receiver of a roaming pair: `pair` from 0, `receiver` 0 the inner (a
    /// finger's proximal, the thumb's metacarpal), 1 the outer.
    Roaming {
        /// The pair, from 0.
        pair: usize,
        /// 0 the inner receiver, 1 the outer.
        receiver: usize,
    },
    /// The stylus.
    Stylus,
}

impl std::fmt::Display for StationRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StationRole::Dorsum => f.write_str("the dorsum"),
            StationRole::Distal(d) => write!(f, "the {d}'s distal receiver"),
            StationRole::Roaming { pair, receiver } => write!(
                f,
                "roaming pair {}'s {} receiver",
                pair + 1,
                if *receiver == 0 { "inner" } else { "outer" }
            ),
            StationRole::Stylus => f.write_str("the stylus"),
        }
    }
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

/// The roles of a hand's stations that stay (as its `session.json` maps them):
/// the dorsum, each distal receiver, the stylus.
pub(super) fn staying_roles(stations: &HandStations) -> Vec<(StationRole, Station)> {
    let mut out = vec![(StationRole::Dorsum, stations.dorsum)];
    out.extend(
        stations
            .distal
            .iter()
            .map(|&(d, s)| (StationRole::Distal(d), s)),
    );
    out.extend(stations.stylus.map(|s| (StationRole::Stylus, s)));
    out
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

    /// Every role of the plan with its station: the dorsum, each distal
    /// receiver, each roaming pair's two, the stylus.
    pub fn roles(&self) -> Vec<(StationRole, Station)> {
        let mut out = staying_roles(&self.stations);
        out.retain(|&(r, _)| r != StationRole::Stylus);
        for (pair, stations) in self.pairs.iter().enumerate() {
            for (receiver, &s) in stations.iter().enumerate() {
                out.push((StationRole::Roaming { pair, receiver }, s));
            }
        }
        out.extend(self.stations.stylus.map(|s| (StationRole::Stylus, s)));
        out
    }

    /// The station of `role`, if the plan has it.
    pub fn station_of(&self, role: StationRole) -> Option<Station> {
        self.roles()
            .into_iter()
            .find(|&(r, _)| r == role)
            .map(|(_, s)| s)
    }

    /// Puts `role` on `station`: one of the unit's stations, and not one
    /// another role has (the error names both). The passes stay as they are.
    pub fn set_station(&mut self, role: StationRole, station: usize) -> Result<(), PlanError> {
        if self.station_of(role).is_none() {
            return Err(PlanError::NoSuchRole { role });
        }
        let unit = self.unit_stations;
        let st = match Station::try_from(station) {
            Ok(s) if (1..=unit).contains(&station) => s,
            _ => {
                return Err(PlanError::StationOutOfRange {
                    role,
                    station,
                    unit,
                });
            }
        };
        if let Some((other, _)) = self
            .roles()
            .into_iter()
            .find(|&(r, s)| s == st && r != role)
        {
            return Err(PlanError::StationTaken {
                station: st,
                role,
                other,
            });
        }
        match role {
            StationRole::Dorsum => self.stations.dorsum = st,
            StationRole::Stylus => self.stations.stylus = Some(st),
            StationRole::Distal(d) => {
                if let Some(e) = self.stations.distal.iter_mut().find(|(x, _)| *x == d) {
                    e.1 = st;
                }
            }
            StationRole::Roaming { pair, receiver } => {
                if let Some(p) = self.pairs.get_mut(pair) {
                    p[receiver.min(1)] = st;
                }
            }
        }
        Ok(())
    }

    /// The default plan of `digits` on `unit_stations` with the `known` roles
    /// on their stations (a reopened folder's): a role not known keeps its
    /// default station unless a known one takes it, then moves to the lowest
    /// station free.
    pub fn with_stations(
        digits: &[Digit],
        unit_stations: usize,
        known: &[(StationRole, Station)],
    ) -> Result<Self, PlanError> {
        let mut plan = Self::new(digits, unit_stations)?;
        for &(role, station) in known {
            if plan.station_of(role) == Some(station) {
                continue;
            }
            let holder = plan
                .roles()
                .into_iter()
                .find(|&(r, s)| s == station && r != role)
                .map(|(r, _)| r);
            if let Some(other) = holder
                && !known.iter().any(|&(r, _)| r == other)
            {
                let used: Vec<Station> = plan.roles().into_iter().map(|(_, s)| s).collect();
                let free = (1..=plan.unit_stations)
                    .find(|&s| {
                        Station::try_from(s).is_ok_and(|s| s != station && !used.contains(&s))
                    })
                    .ok_or(PlanError::StationTaken {
                        station,
                        role,
                        other,
                    })?;
                plan.set_station(other, free)?;
            }
            plan.set_station(role, usize::from(station))?;
        }
        Ok(plan)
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

    /// One line per station: its role and what carries it and when, as the
    /// setup shows the plan; in the order of [`Self::roles`] (the stations'
    /// order on the default plan), which a changed station keeps.
    pub fn describe(&self) -> Vec<(Station, StationRole, String)> {
        let mut rows = vec![(
            self.stations.dorsum,
            StationRole::Dorsum,
            "dorsum: the back of the hand, all session".to_owned(),
        )];
        for &(d, s) in &self.stations.distal {
            let nail = if d.is_thumb() { "thumbnail" } else { "nail" };
            rows.push((
                s,
                StationRole::Distal(d),
                format!("{d}.distal: the {d}'s {nail}, all session"),
            ));
        }
        for (j, pair) in self.pairs.iter().enumerate() {
            let on: Vec<String> = self
                .passes
                .iter()
                .filter_map(|p| p.get(j))
                .map(|d| d.name().to_owned())
                .collect();
            for (k, &s) in pair.iter().enumerate() {
                let role = StationRole::Roaming {
                    pair: j,
                    receiver: k,
                };
                let names: Vec<String> = self
                    .passes
                    .iter()
                    .filter_map(|p| p.get(j))
                    .map(|d| format!("{d}.{}", d.roaming_stations()[k]))
                    .collect();
                rows.push((
                    s,
                    role,
                    format!(
                        "roaming: {} (passes: {})",
                        names.join(", "),
                        on.join(", then ")
                    ),
                ));
            }
        }
        if let Some(s) = self.stations.stylus {
            rows.push((s, StationRole::Stylus, "stylus".to_owned()));
        }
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
    fn a_station_moves_to_a_free_one_and_never_onto_another_role() {
        let mut plan = HandPlan::new(&[Digit::Thumb, Digit::Index, Digit::Middle], 8).unwrap();
        // 8 stations, 7 used: station 8 is free.
        plan.set_station(StationRole::Dorsum, 8).unwrap();
        assert_eq!(plan.stations.dorsum, 8);
        plan.set_station(
            StationRole::Roaming {
                pair: 0,
                receiver: 1,
            },
            1,
        )
        .unwrap();
        assert_eq!(plan.pairs, vec![[5, 1]]);
        let map = plan.pass_map(Digit::Index).unwrap();
        assert_eq!(map.station(Segment::Dorsum), Some(8));
        assert_eq!(map.station(Segment::Middle), Some(1));
        let err = plan
            .set_station(StationRole::Distal(Digit::Index), 7)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "station 7 cannot carry the index's distal receiver: it carries the stylus; give the \
             stylus another station first"
        );
        assert!(matches!(
            plan.set_station(StationRole::Stylus, 9),
            Err(PlanError::StationOutOfRange {
                station: 9,
                unit: 8,
                ..
            })
        ));
        assert!(matches!(
            plan.set_station(StationRole::Stylus, 0),
            Err(PlanError::StationOutOfRange { .. })
        ));
        assert_eq!(
            plan.set_station(StationRole::Distal(Digit::Ring), 6),
            Err(PlanError::NoSuchRole {
                role: StationRole::Distal(Digit::Ring)
            })
        );
        assert_eq!(plan.stations_used(), 7);
    }

    #[test]
    fn known_stations_displace_the_defaults_onto_free_ones() {
        // The dorsum on 7 (the default stylus's): the stylus moves to 8, the free one.
        let plan = HandPlan::with_stations(
            &[Digit::Thumb, Digit::Index, Digit::Middle],
            8,
            &[
                (StationRole::Dorsum, 7),
                (StationRole::Distal(Digit::Thumb), 1),
            ],
        )
        .unwrap();
        assert_eq!(plan.stations.dorsum, 7);
        assert_eq!(plan.stations.distal_of(Digit::Thumb), Some(1));
        assert_eq!(plan.stations.stylus, Some(8));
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
