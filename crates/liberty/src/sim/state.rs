//! The unit's settings: the configuration `^K` saves and `^W`/`^Y` restore
//! (the fields of table 2-58), the station bitmap, the state a previous client
//! left, the saved slots' names (`^X`, p. 57) and re-initialisation (`^Y`, p. 74).

use super::commands::{Outcome, Refusal};
use super::{FACTORY_FILTER, LeftState, STATIONS, SimulatedLiberty, UNDEFINED_ID};
use crate::protocol::{self, CONFIG_ID, ErrorCode, Format, OutputList, Rate, Units};
use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::sample::Station;
use std::fmt::Write as _;
use std::time::Instant;

/// One station's part of a configuration.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct StationCfg {
    pub(super) list: OutputList,
    /// The hemisphere zenith; zero turns on hemisphere tracking.
    pub(super) hemisphere: [f64; 3],
    pub(super) boresight_ref: [f64; 3],
    pub(super) boresight: Option<Rotation3>,
    /// `A`'s parameters as given (origin, +X point, +Y point; p. 24).
    pub(super) alignment: [f64; 9],
    /// The alignment frame they make (rotation, origin in mm).
    pub(super) alignment_frame: Option<(Rotation3, Vector3)>,
    pub(super) stylus_mode: u8,
    pub(super) tip_offset: [f64; 3],
}

pub(super) const DEFAULT_ALIGNMENT: [f64; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

impl StationCfg {
    pub(super) fn factory() -> Self {
        Self {
            list: OutputList::power_on(),
            hemisphere: [1.0, 0.0, 0.0],
            boresight_ref: [0.0; 3],
            boresight: None,
            alignment: DEFAULT_ALIGNMENT,
            alignment_frame: None,
            stylus_mode: 0,
            tip_offset: [0.0; 3],
        }
    }
}

/// What `^K` saves and `^W`/`^Y` restore (the fields of table 2-58).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Config {
    pub(super) id: String,
    pub(super) format: Format,
    pub(super) units: Units,
    pub(super) rate: Rate,
    pub(super) sync: bool,
    pub(super) compensation: u8,
    pub(super) enabled: u16,
    pub(super) echo: bool,
    pub(super) buffering: bool,
    pub(super) position_filter: [f64; 4],
    pub(super) attitude_filter: [f64; 4],
    pub(super) mounting: [f64; 3],
    pub(super) baud_code: u8,
    pub(super) parity: u8,
    pub(super) stations: Vec<StationCfg>,
}

impl Config {
    pub(super) fn factory() -> Self {
        Self {
            id: "Default".to_owned(),
            format: Format::Ascii,
            units: Units::Inches,
            rate: Rate::Hz240,
            sync: false,
            compensation: 0,
            enabled: 0xFFFF,
            echo: false,
            buffering: true,
            position_filter: FACTORY_FILTER,
            attitude_filter: FACTORY_FILTER,
            mounting: [0.0; 3],
            baud_code: 7,
            parity: 0,
            stations: vec![StationCfg::factory(); STATIONS],
        }
    }
}

/// The bitmap of the detected stations (bit 0: station 1).
pub(super) fn bitmap(stations: &[Station]) -> u16 {
    stations
        .iter()
        .filter(|s| protocol::station_in_range(u32::from(**s)))
        .fold(0, |m, s| m | 1 << (s - 1))
}

impl SimulatedLiberty {
    /// The state a previous client left (formats, echo, streaming): see [`LeftState`].
    pub(super) fn apply_left_state(&mut self) {
        let left = self.config.left;
        if let Some(f) = left.format {
            self.state.format = f;
        }
        self.state.echo |= left.echo;
        self.continuous = left.streaming;
    }

    /// `^Y` (p. 74): the start-up configuration, after a self-test.
    pub(super) fn reinitialise(&mut self) {
        self.state = self.slots[usize::from(self.startup)]
            .clone()
            .unwrap_or_else(Config::factory);
        self.continuous = false;
        self.last_reported = [None; STATIONS];
        self.last_emitted = None;
        self.self_test_until = Some(Instant::now() + self.config.reinit_silence);
        self.config.left = LeftState::default();
    }

    /// `^X` (p. 57): names the current configuration, or reads every slot's name.
    pub(super) fn config_id(&mut self, rest: &str) -> Result<Outcome, Refusal> {
        let id = rest.trim();
        if id.is_empty() {
            let slot_id =
                |s: &Option<Config>| s.as_ref().map_or(UNDEFINED_ID.to_owned(), |c| c.id.clone());
            let ids = [
                self.state.id.clone(),
                slot_id(&self.slots[0]),
                slot_id(&self.slots[1]),
                slot_id(&self.slots[2]),
                slot_id(&self.slots[3]),
                slot_id(&self.slots[usize::from(self.startup)]),
            ];
            let binary: Vec<u8> = ids.iter().flat_map(|i| Self::id16(i)).collect();
            let mut text = String::new();
            for i in [&ids[0], &ids[2], &ids[3], &ids[4]] {
                let _ = write!(text, "{:<16} ", i.chars().take(15).collect::<String>());
            }
            return Ok(Outcome::Reply(self.reply(
                CONFIG_ID,
                0,
                &binary,
                text.trim_end(),
            )));
        }
        if id.len() > 15 {
            return Err((ErrorCode::ParameterAboveLimit, 0));
        }
        id.clone_into(&mut self.state.id);
        Ok(Outcome::Set)
    }
}
