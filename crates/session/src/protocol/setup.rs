//! The setup step: subject, hand, finger, the station of every role (thesis 3-2:
//! receivers on the dorsum and on each phalanx, the stylus), and every receiver
//! seen streaming before anything is recorded.

use super::{Blocked, Protocol, Quality};
use phalanx_core::sample::{Segment, Station};

impl Protocol {
    /// The setup's figure: how many mapped receivers have been seen recently.
    pub(super) fn setup_quality(&self) -> Quality {
        let mapped = self.meta.stations.iter().count();
        let seen = mapped - self.unseen_stations().len();
        Quality {
            name: "receivers seen",
            value: seen as f64,
            unit: "receivers",
            limit: mapped as f64,
            lower_is_better: false,
        }
    }

    /// Mapped stations not seen within the gate's window of the latest frame.
    pub(super) fn unseen_stations(&self) -> Vec<(Segment, Station)> {
        let now = self.last_t_s.unwrap_or(f64::NEG_INFINITY);
        self.meta
            .stations
            .iter()
            .filter(|(_, st)| {
                self.last_seen
                    .get(st)
                    .is_none_or(|t| now - t > self.gates.station_seen_within_s)
            })
            .collect()
    }

    /// The setup gate: every role mapped, frames arriving, every receiver seen.
    pub(super) fn check_setup(&self) -> Result<(), Blocked> {
        self.check_roles()?;
        if self.last_t_s.is_none() {
            return Err(Blocked::NoFrames);
        }
        let missing = self.unseen_stations();
        if !missing.is_empty() {
            return Err(Blocked::StationsNotSeen {
                missing,
                within_s: self.gates.station_seen_within_s,
            });
        }
        Ok(())
    }

    /// Every role the protocol needs has a station.
    pub(super) fn check_roles(&self) -> Result<(), Blocked> {
        for seg in Segment::ALL {
            if self.meta.stations.station(seg).is_none() {
                return Err(Blocked::RoleUnmapped { segment: seg });
            }
        }
        Ok(())
    }
}
