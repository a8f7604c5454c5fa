//! The commands that set a station's or the unit's parameter records: output
//! list (`O`, p. 39), hemisphere (`H`, p. 33), filters (`X`/`Y`, pp. 44-46,
//! table 2-29), boresight (`B`, p. 26), alignment (`A`, p. 24), serial port
//! (`^O`, p. 51), active stations (`^U`, p. 54) and WhoAmI (`^V`, p. 71).

use super::SimulatedLiberty;
use super::commands::{Outcome, Refusal, Stations, choice, number, numbers, station_field};
use super::replies::{f32s, fixed, i32s};
use crate::protocol::{
    ErrorCode, Item, MAX_ITEMS, MAX_RECORD_LEN, OutputList, RS232_CONFIG, STATION_ENABLE, WHO_AM_I,
};
use crate::reply::StationMaps;
use phalanx_core::math::{Matrix3, Rotation3, Vector3};
use phalanx_core::pose::Euler;
use phalanx_core::sample::{MAX_STATION, Station};

impl SimulatedLiberty {
    pub(super) fn output_list(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        // `O` alone, or `O,items`: every station (the station is optional, p. 39).
        let (st, rest) = match f.split_first() {
            None => (Stations::All, &f[..0]),
            Some((&"", rest)) => (Stations::All, rest),
            Some(_) => Self::station_and_rest(f)?,
        };
        if rest.is_empty() {
            let mut out = Vec::new();
            for i in st.indices() {
                let codes: Vec<i32> = self.state.stations[i]
                    .list
                    .items()
                    .iter()
                    .map(|it| i32::from(it.code()))
                    .chain([-1])
                    .collect();
                let text: Vec<String> = self.state.stations[i]
                    .list
                    .items()
                    .iter()
                    .map(|it| it.code().to_string())
                    .collect();
                #[allow(clippy::cast_possible_truncation)]
                let station = i as u8 + 1;
                out.extend(self.reply(b'O', station, &i32s(&codes), &text.join(" ")));
            }
            return Ok(Outcome::Reply(out));
        }
        let station = st.header();
        if rest.len() > MAX_ITEMS {
            return Err((ErrorCode::TooManyParameters, station));
        }
        let mut items = Vec::with_capacity(rest.len());
        for field in rest {
            let v = number(field)
                .map_err(|e| (e, station))?
                .ok_or((ErrorCode::InvalidParameter, station))?;
            #[allow(clippy::cast_possible_truncation)]
            let item = Item::from_code(v as i64)
                .filter(|_| v.fract() == 0.0)
                .ok_or((ErrorCode::InvalidParameter, station))?;
            items.push(item);
        }
        let list = OutputList::new(items);
        if list.record_len() > MAX_RECORD_LEN {
            return Err((ErrorCode::ParameterAboveLimit, station));
        }
        for i in st.indices() {
            self.state.stations[i].list = list.clone();
        }
        Ok(Outcome::Set)
    }

    pub(super) fn hemisphere(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let (st, rest) = Self::station_and_rest(f)?;
        if rest.is_empty() {
            let mut out = Vec::new();
            for i in st.indices() {
                let h = self.state.stations[i].hemisphere;
                let mut a = String::new();
                fixed(&mut a, &h, 7, 3, false);
                #[allow(clippy::cast_possible_truncation)]
                let station = i as u8 + 1;
                out.extend(self.reply(b'H', station, &f32s(&h), &a));
            }
            return Ok(Outcome::Reply(out));
        }
        for i in st.indices() {
            let h =
                numbers(rest, self.state.stations[i].hemisphere).map_err(|e| (e, st.header()))?;
            let s = &mut self.state.stations[i];
            s.hemisphere = h;
            self.last_reported[i] = None;
        }
        Ok(Outcome::Set)
    }

    pub(super) fn filter(&mut self, code: u8, f: &[&str]) -> Result<Outcome, Refusal> {
        let current = if code == b'X' {
            self.state.position_filter
        } else {
            self.state.attitude_filter
        };
        if f.is_empty() {
            let [s, low, high, factor] = current;
            // Table 2-27 lists the position filter's high value before its low
            // one; table 2-29 and the ASCII tables list low first.
            let binary = if code == b'X' {
                [s, high, low, factor]
            } else {
                current
            };
            let mut a = String::new();
            fixed(&mut a, &current, 6, 3, true);
            return Ok(Outcome::Reply(self.reply(code, 0, &f32s(&binary), &a)));
        }
        let v = numbers(f, current).map_err(|e| (e, 0))?;
        let [s, low, high, factor] = v;
        // FLow 1 disables the filter (p. 44), whatever the others say.
        let off = (low - 1.0).abs() < 1e-9;
        let limit = |ok_low: bool, ok_high: bool| {
            if !ok_low {
                Err((ErrorCode::ParameterBelowLimit, 0))
            } else if !ok_high {
                Err((ErrorCode::ParameterAboveLimit, 0))
            } else {
                Ok(())
            }
        };
        if !off {
            limit(s > 0.0, s < 1.0)?;
            limit(low > 0.0, low < high)?;
            limit(high > low, high < 1.0)?;
            limit(factor > 0.0, factor < 1.0)?;
        }
        if code == b'X' {
            self.state.position_filter = v;
        } else {
            self.state.attitude_filter = v;
        }
        Ok(Outcome::Set)
    }

    pub(super) fn boresight(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let (st, rest) = Self::station_and_rest(f)?;
        if rest.is_empty() {
            let b = self.state.stations[st.indices()[0]].boresight_ref;
            let mut a = String::new();
            fixed(&mut a, &b, 7, 2, true);
            return Ok(Outcome::Reply(self.reply(b'B', st.header(), &f32s(&b), &a)));
        }
        if rest.len() > 4 {
            return Err((ErrorCode::TooManyParameters, st.header()));
        }
        for i in st.indices() {
            let angles = numbers(
                &rest[..rest.len().min(3)],
                self.state.stations[i].boresight_ref,
            )
            .map_err(|e| (e, st.header()))?;
            let s = &mut self.state.stations[i];
            s.boresight_ref = angles;
            let reference = Euler::from_deg(angles[0], angles[1], angles[2]).to_rotation();
            let current = self.last_true[i].map_or(Rotation3::identity(), |p| p.rotation);
            s.boresight = Some(reference * current.inverse());
        }
        Ok(Outcome::Set)
    }

    pub(super) fn alignment(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let (st, rest) = Self::station_and_rest(f)?;
        if rest.is_empty() {
            let a = self.state.stations[st.indices()[0]].alignment;
            let mut text = String::new();
            for row in a.chunks(3) {
                fixed(&mut text, row, 7, 2, false);
                text.push_str("\r\n");
            }
            let text = text.trim_end_matches("\r\n").to_owned();
            return Ok(Outcome::Reply(self.reply(
                b'A',
                st.header(),
                &f32s(&a),
                &text,
            )));
        }
        for i in st.indices() {
            let p =
                numbers(rest, self.state.stations[i].alignment).map_err(|e| (e, st.header()))?;
            let mm = self.state.units.mm_per_unit();
            let o = Vector3::new(p[0], p[1], p[2]) * mm;
            let x = Vector3::new(p[3], p[4], p[5]) * mm - o;
            let y = Vector3::new(p[6], p[7], p[8]) * mm - o;
            let bad = (ErrorCode::InvalidParameter, st.header());
            let x = x.try_normalize(1e-9).ok_or(bad)?;
            let y = (y - x * x.dot(&y)).try_normalize(1e-9).ok_or(bad)?;
            let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]));
            let s = &mut self.state.stations[i];
            // Each alignment is relative to the frame before (p. 24).
            s.alignment_frame = Some(match s.alignment_frame {
                Some((r0, o0)) => (r0 * r, o0 + r0 * o),
                None => (r, o),
            });
            s.alignment = p;
        }
        Ok(Outcome::Set)
    }

    pub(super) fn rs232(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        if f.is_empty() {
            let baud = match self.state.baud_code {
                5 => 38_400,
                6 => 57_600,
                _ => 115_200,
            };
            let binary = i32s(&[
                i32::from(self.state.baud_code),
                i32::from(self.state.parity),
            ]);
            let text = format!("{baud:>6} {}", self.state.parity);
            return Ok(Outcome::Reply(self.reply(RS232_CONFIG, 0, &binary, &text)));
        }
        // The example of p. 52 sends four parameters; only the first two are defined.
        let rate = number(f[0]).map_err(|e| (e, 0))?;
        if let Some(rate) = rate {
            #[allow(clippy::cast_possible_truncation)]
            let code = match rate as i64 {
                384 => 5,
                576 => 6,
                1152 => 7,
                _ => return Err((ErrorCode::InvalidParameter, 0)),
            };
            self.state.baud_code = code;
        }
        if let Some(p) = f.get(1)
            && let Some(p) = number(p).map_err(|e| (e, 0))?
        {
            self.state.parity = match p {
                v if v.fract() == 0.0 && (0.0..=2.0).contains(&v) => {
                    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                    let v = v as u8;
                    v
                }
                _ => return Err((ErrorCode::InvalidParameter, 0)),
            };
        }
        Ok(Outcome::Set)
    }

    pub(super) fn station_maps(&self) -> StationMaps {
        StationMaps {
            detected: self.detected,
            active: self.detected & self.state.enabled,
        }
    }

    pub(super) fn station_enable(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        let maps = self.station_maps();
        let query = |sim: &Self, station: Station, sixteen: bool| {
            let text = if sixteen {
                (0..16)
                    .map(|i| {
                        if maps.active & (1 << i) != 0 {
                            '1'
                        } else {
                            '0'
                        }
                    })
                    .collect::<String>()
            } else {
                format!("{:04X}{:04X}", maps.detected, maps.active)
            };
            Outcome::Reply(sim.reply(STATION_ENABLE, station, &maps.to_payload(), &text))
        };
        match f {
            ["0"] => Ok(query(self, 0, false)),
            ["0", hex] => {
                let map =
                    u32::from_str_radix(hex, 16).map_err(|_| (ErrorCode::InvalidParameter, 0))?;
                #[allow(clippy::cast_possible_truncation)]
                let map = map as u16;
                self.state.enabled = map;
                Ok(Outcome::Set)
            }
            [st] => {
                let st = station_field(st).map_err(|e| (e, 0))?;
                Ok(query(self, st.header(), true))
            }
            [st, state] => {
                let st = station_field(st).map_err(|e| (e, 0))?;
                let on = choice(&[state], 0..=1).map_err(|e| (e, st.header()))? == 1;
                for i in st.indices() {
                    if on {
                        self.state.enabled |= 1 << i;
                    } else {
                        self.state.enabled &= !(1 << i);
                    }
                }
                Ok(Outcome::Set)
            }
            [] => Err((ErrorCode::TooFewParameters, 0)),
            _ => Err((ErrorCode::TooManyParameters, 0)),
        }
    }

    pub(super) fn who_am_i(&mut self, f: &[&str]) -> Result<Outcome, Refusal> {
        match f {
            [] => {
                let text = format!(
                    "Polhemus LIBERTY {MAX_STATION} Stations\r\n\r\n\
                     Boot Loader Version: 1.0 (phalanx simulated)\r\n\
                     System Controller Version: 3.0 (phalanx simulated)\r\n\
                     Source Controller Version: 1.0\r\n\
                     Sensor Processor Version: 1.0\r\n\
                     I/O Processor Version: 1.0\r\n\r\n\
                     Firmware Packet Load: phalanx-sim-revH"
                );
                let mut binary = vec![MAX_STATION, 0, 0];
                binary.extend_from_slice(text.as_bytes());
                binary.extend_from_slice(b"\r\n");
                let ascii = format!("\r\n{text}");
                Ok(Outcome::Reply(self.reply(WHO_AM_I, 0, &binary, &ascii)))
            }
            [st] => {
                let Stations::One(s) = station_field(st).map_err(|e| (e, 0))? else {
                    return Err((ErrorCode::InvalidStation, 0));
                };
                let serial = format!("{}-{s:02}", self.config.serial);
                let mut binary = i32s(&[1]);
                binary.extend_from_slice(serial.as_bytes());
                let text = format!("Station {s} ID: RX2\r\nStation {s} Serial Number: {serial}");
                Ok(Outcome::Reply(self.reply(WHO_AM_I, s, &binary, &text)))
            }
            _ => Err((ErrorCode::TooManyParameters, 0)),
        }
    }
}
