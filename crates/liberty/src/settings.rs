//! What a lab chooses of the unit ([`Settings`]: rate, hemisphere, adaptive
//! filters, USB buffering, the distortion item), shared by `device record`,
//! `stream` and the studio's setup; and what the driver read back from the
//! unit ([`UnitSettings`]), which goes into `session.json` as `device_settings`.

use crate::protocol::{Format, Item, OutputList, Rate, Units};
use crate::reply::{StationMaps, WhoAmI};
use phalanx_core::capture::{DeviceSettings, FilterSetting, HemisphereSetting};
use phalanx_core::sample::Station;
use std::fmt;

/// The adaptive filter's factory parameters F, FLow, FHigh, FACTOR (pp. 45, 47).
pub const FILTER_ON: [f64; 4] = [0.2, 0.2, 0.8, 0.95];
/// The parameters that turn an adaptive filter off (`X0,1,0,0`, p. 45).
pub const FILTER_OFF: [f64; 4] = [0.0, 1.0, 0.0, 0.0];

/// The hemisphere of operation (p. 33).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hemisphere {
    /// A zenith vector: the receivers stay on its side of the transmitter.
    Zenith([f64; 3]),
    /// Hemisphere tracking (`H*,0,0,0`): the unit follows a receiver that starts
    /// in the hemisphere set before.
    Tracking,
}

impl Hemisphere {
    /// The `H` parameters: the zenith, or zero for tracking.
    pub fn vector(self) -> [f64; 3] {
        match self {
            Hemisphere::Zenith(v) => v,
            Hemisphere::Tracking => [0.0; 3],
        }
    }

    /// Reads `tracking`, a name (`+x`, `-x`, `+y`, `-y`, `+z`/`lower`,
    /// `-z`/`upper`, `forward`, `back`, the table of p. 34) or `x,y,z`.
    ///
    /// ```
    /// use phalanx_liberty::settings::Hemisphere;
    /// assert_eq!("lower".parse(), Ok(Hemisphere::Zenith([0.0, 0.0, 1.0])));
    /// assert_eq!("0,-1,0".parse(), Ok(Hemisphere::Zenith([0.0, -1.0, 0.0])));
    /// assert_eq!("tracking".parse(), Ok(Hemisphere::Tracking));
    /// assert!("0,0,0".parse::<Hemisphere>().is_err());
    /// ```
    pub fn parse(text: &str) -> Result<Self, String> {
        let t = text.trim().to_ascii_lowercase();
        let named = match t.as_str() {
            "tracking" | "track" => return Ok(Hemisphere::Tracking),
            "+x" | "x" | "forward" => Some([1.0, 0.0, 0.0]),
            "-x" | "back" => Some([-1.0, 0.0, 0.0]),
            "+y" | "y" | "right" => Some([0.0, 1.0, 0.0]),
            "-y" | "left" => Some([0.0, -1.0, 0.0]),
            "+z" | "z" | "lower" => Some([0.0, 0.0, 1.0]),
            "-z" | "upper" => Some([0.0, 0.0, -1.0]),
            _ => None,
        };
        if let Some(v) = named {
            return Ok(Hemisphere::Zenith(v));
        }
        let parts: Vec<f64> = t
            .split(',')
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("{text:?}: expected tracking, +x, -x, +y, -y, +z, -z or x,y,z"))?;
        match parts.as_slice() {
            [x, y, z] if [x, y, z].iter().all(|v| v.is_finite()) => {
                if x * x + y * y + z * z < 1e-12 {
                    Err(format!(
                        "{text:?}: a zero vector is hemisphere tracking: say tracking"
                    ))
                } else {
                    Ok(Hemisphere::Zenith([*x, *y, *z]))
                }
            }
            _ => Err(format!("{text:?}: expected three numbers x,y,z")),
        }
    }
}

impl std::str::FromStr for Hemisphere {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

impl fmt::Display for Hemisphere {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Hemisphere::Tracking => f.write_str("tracking"),
            Hemisphere::Zenith([x, y, z]) => write!(f, "{x},{y},{z}"),
        }
    }
}

/// The choices a lab makes of the unit: one struct for every command that
/// brings a unit up (`device record`, `stream`, the studio).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// 120 or 240 Hz.
    pub rate: Rate,
    /// The hemisphere for every station.
    pub hemisphere: Hemisphere,
    /// The adaptive position and attitude filters on (the unit's default, with
    /// its factory parameters) or off.
    pub filters: bool,
    /// USB output buffering (p. 59): on (the default; no frame lost when the host
    /// is late, but frames may come late) or off (real-time frames).
    pub usb_buffering: bool,
    /// The unit's distortion level (output item 11) in every record, for the
    /// recording's `distortion` column.
    pub distortion: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rate: Rate::Hz240,
            hemisphere: Hemisphere::Zenith([1.0, 0.0, 0.0]),
            filters: true,
            usb_buffering: true,
            distortion: true,
        }
    }
}

impl Settings {
    /// The output list these settings ask of every station.
    pub fn output_list(&self) -> OutputList {
        if self.distortion {
            OutputList::capture_with_distortion()
        } else {
            OutputList::capture()
        }
    }

    /// The adaptive filter parameters.
    pub fn filter(&self) -> [f64; 4] {
        if self.filters { FILTER_ON } else { FILTER_OFF }
    }
}

/// What the driver read back from the unit.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitSettings {
    /// The unit's identification.
    pub who_am_i: WhoAmI,
    /// Detected and active stations.
    pub maps: StationMaps,
    /// The output format: as found (a probe), or as left (binary, a bring-up).
    pub format: Format,
    /// Echo mode: as found (a probe), or as left (off, a bring-up); `None` when
    /// the unit did not answer `^E`.
    pub echo: Option<bool>,
    /// Units.
    pub units: Units,
    /// Rate.
    pub rate: Rate,
    /// Each streaming station's output list (item codes).
    pub output_lists: Vec<(Station, Vec<i64>)>,
    /// Each streaming station's hemisphere vector as the unit reports it.
    pub hemispheres: Vec<(Station, [f32; 3])>,
    /// Whether hemisphere tracking was asked for (the unit reports the vector it
    /// tracks from, so tracking cannot be read back).
    pub tracking: bool,
    /// The position filter, F, FLow, FHigh, FACTOR.
    pub position_filter: [f32; 4],
    /// The attitude filter.
    pub attitude_filter: [f32; 4],
    /// USB buffering; `None` when the unit refused the question.
    pub usb_buffering: Option<bool>,
}

/// Reads a filter reply in the order F, FLow, FHigh, FACTOR whichever way the
/// unit lists it (table 2-27 lists the position filter's high value before its
/// low one, table 2-29 the attitude filter's after): FLow never exceeds FHigh,
/// except in a filter that is off (FLow 1).
pub fn filter_in_order(v: [f32; 4]) -> [f32; 4] {
    let [f, a, b, factor] = v;
    if is_off(v) {
        return [f, 1.0, if is_one(a) { b } else { a }, factor];
    }
    [f, a.min(b), a.max(b), factor]
}

/// Whether filter parameters turn the filter off (FLow 1.0, p. 44).
pub fn is_off(v: [f32; 4]) -> bool {
    is_one(v[1]) || is_one(v[2])
}

/// 1.0 exactly as sent (`X0,1,0,0`) or within a float's rounding.
fn is_one(x: f32) -> bool {
    (x - 1.0).abs() < 1e-6
}

fn filter_setting(v: [f32; 4]) -> FilterSetting {
    let v = filter_in_order(v);
    if is_off(v) {
        FilterSetting::Off
    } else {
        FilterSetting::On(v.map(|x| round(f64::from(x))))
    }
}

/// f32 as the shortest decimal that reads back to it, as f64 (0.2f32 → 0.2).
fn round(x: f64) -> f64 {
    #[allow(clippy::cast_possible_truncation)]
    let f = x as f32;
    f.to_string().parse().unwrap_or(x)
}

impl UnitSettings {
    /// The stations that stream.
    pub fn stations(&self) -> Vec<Station> {
        self.maps.streaming_stations()
    }

    /// The record for `session.json` (FORMATS.md `device_settings`); `link` is
    /// `usb`, `rs232` or `pty`. Stations that disagree are not merged: the first
    /// streaming station's list and hemisphere are recorded (the driver sets them
    /// all alike).
    pub fn to_record(&self, link: &str) -> DeviceSettings {
        let hemisphere = if self.tracking {
            Some(HemisphereSetting::Tracking)
        } else {
            self.hemispheres
                .first()
                .map(|(_, v)| HemisphereSetting::Zenith(v.map(|x| round(f64::from(x)))))
        };
        DeviceSettings {
            link: link.to_owned(),
            whoami: Some(self.who_am_i.text.clone()),
            units: Some(self.units.name().to_owned()),
            rate_hz: Some(f64::from(self.rate.hz())),
            output_list: self.output_lists.first().map(|(_, l)| l.clone()),
            hemisphere,
            position_filter: Some(filter_setting(self.position_filter)),
            attitude_filter: Some(filter_setting(self.attitude_filter)),
            usb_buffering: self.usb_buffering,
            source: None,
        }
    }

    /// The settings as `key: value` lines (what `device probe` prints).
    pub fn lines(&self) -> Vec<String> {
        let join = |v: &[f32]| {
            v.iter()
                .map(|x| round(f64::from(*x)).to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let filter = |v: [f32; 4]| {
            let v = filter_in_order(v);
            if is_off(v) {
                "off".to_owned()
            } else {
                join(&v)
            }
        };
        let mut out = vec![
            format!(
                "format: {}",
                match self.format {
                    Format::Ascii => "ascii",
                    Format::Binary => "binary",
                }
            ),
            format!("units: {}", self.units.name()),
            format!("rate_hz: {}", self.rate.hz()),
        ];
        for (s, list) in &self.output_lists {
            let codes: Vec<String> = list.iter().map(ToString::to_string).collect();
            out.push(format!("output_list {s}: {}", codes.join(",")));
        }
        for (s, h) in &self.hemispheres {
            out.push(format!("hemisphere {s}: {}", join(h)));
        }
        out.push(format!("position_filter: {}", filter(self.position_filter)));
        out.push(format!("attitude_filter: {}", filter(self.attitude_filter)));
        out.push(format!(
            "usb_buffering: {}",
            self.usb_buffering
                .map_or("not answered".to_owned(), |b| if b { "on" } else { "off" }
                    .to_owned())
        ));
        if let Some(e) = self.echo {
            out.push(format!("echo: {}", if e { "on" } else { "off" }));
        }
        out
    }

    /// Whether every streaming station's list holds the distortion item.
    pub fn has_distortion(&self) -> bool {
        let code = i64::from(Item::Distortion.code());
        !self.output_lists.is_empty() && self.output_lists.iter().all(|(_, l)| l.contains(&code))
    }
}
