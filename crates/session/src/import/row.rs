//! One record of the input read through its plan: time, frame, station, position in
//! millimetres and `R_WS`, or the column and the reason it cannot be taken.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{
    Clock, Decision, Euler, Fields, MAX_STATION, Matrix3, OrientationColumns, Plan, Pose, Problem,
    Rotation3, Station, Vector3, project_to_rotation, quaternion_rotation, scan,
};

/// One receiver's record, converted.
#[derive(Debug, Clone)]
pub(super) struct Record {
    pub(super) station: Station,
    /// The numbers as read, for the repeat check.
    pub(super) raw: [u64; 13],
    pub(super) pose: Pose,
    pub(super) flags: String,
    /// The row's host time, s, when the clock is the host's.
    pub(super) host_t_s: Option<f64>,
    /// The row's extra columns, already joined and quoted for the output.
    pub(super) extras: std::rc::Rc<str>,
    /// Our own format: the row's `frame` to `roll_deg` as written.
    pub(super) text: Option<String>,
    /// The hemisphere repair's decision and the receiver's continuous run it belongs to
    /// ([`phalanx_core::hemisphere::MirrorRepair::chain`]).
    pub(super) decision: Option<(Decision, u32)>,
}

/// One output frame being assembled or waiting for the hemisphere repair.
#[derive(Debug, Clone)]
pub(super) struct OutFrame {
    pub(super) frame: u64,
    pub(super) t_s: f64,
    pub(super) records: Vec<Record>,
}

pub(super) struct RowError {
    pub(super) column: String,
    pub(super) problem: Problem,
}

pub(super) fn row_err(column: impl Into<String>, problem: Problem) -> RowError {
    RowError {
        column: column.into(),
        problem,
    }
}

pub(super) struct RowReader<'p> {
    pub(super) plan: &'p Plan,
    /// The stations of the last row whose record was no sample (layout `missing`).
    pub(super) missing: Vec<Station>,
}

impl RowReader<'_> {
    pub(super) fn name(&self, i: usize) -> String {
        self.plan
            .header
            .get(i)
            .filter(|n| !n.is_empty())
            .cloned()
            .unwrap_or_else(|| format!("column {}", i + 1))
    }

    pub(super) fn number(
        &mut self,
        fields: &Fields,
        record: &str,
        i: usize,
    ) -> Result<f64, RowError> {
        if i >= fields.len() {
            return Err(row_err(
                self.name(i),
                Problem::MissingField {
                    fields: fields.len(),
                    expected: self.plan.header.len(),
                },
            ));
        }
        let raw = fields.text(record, i);
        let replaced;
        let text = if self.plan.decimal == b',' && raw.contains(',') {
            replaced = raw.replace(',', ".");
            replaced.as_str()
        } else {
            raw
        };
        match scan::parse_number(text) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(row_err(
                self.name(i),
                Problem::NotFinite {
                    text: text.to_owned(),
                },
            )),
            None => Err(row_err(
                self.name(i),
                Problem::NotANumber {
                    text: text.to_owned(),
                },
            )),
        }
    }

    pub(super) fn integer(
        &mut self,
        fields: &Fields,
        record: &str,
        i: usize,
    ) -> Result<u64, RowError> {
        let v = self.number(fields, record, i)?;
        if v < 0.0 || v.fract() != 0.0 || v > 9.0e15 {
            return Err(row_err(
                self.name(i),
                Problem::NotAnInteger {
                    text: fields.text(record, i).to_owned(),
                },
            ));
        }
        // Whole, non-negative and below 2^53: exact.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        Ok(v as u64)
    }

    /// The receiver's orientation and the numbers it was made of.
    pub(super) fn rotation(
        &mut self,
        fields: &Fields,
        record: &str,
        o: &OrientationColumns,
        raw: &mut [u64; 13],
    ) -> Result<Rotation3, RowError> {
        let mut get = |this: &mut Self, k: usize, i: usize| -> Result<f64, RowError> {
            let v = this.number(fields, record, i)?;
            raw[3 + k] = v.to_bits();
            Ok(v)
        };
        match o {
            OrientationColumns::Wxyz(c) | OrientationColumns::Xyzw(c) => {
                let v = [
                    get(self, 0, c[0])?,
                    get(self, 1, c[1])?,
                    get(self, 2, c[2])?,
                    get(self, 3, c[3])?,
                ];
                let (w, x, y, z) = match o {
                    OrientationColumns::Wxyz(_) => (v[0], v[1], v[2], v[3]),
                    _ => (v[3], v[0], v[1], v[2]),
                };
                let norm = (w * w + x * x + y * y + z * z).sqrt();
                // float32 sources carry ~1e-7; a tenth is far beyond rounding: the
                // columns are not a rotation's quaternion.
                if !((norm - 1.0).abs() <= 0.1) {
                    return Err(row_err(self.name(c[0]), Problem::NotAQuaternion { norm }));
                }
                Ok(quaternion_rotation(w / norm, x / norm, y / norm, z / norm))
            }
            OrientationColumns::Euler(c) => {
                let (a, e, r) = (
                    get(self, 0, c[0])?,
                    get(self, 1, c[1])?,
                    get(self, 2, c[2])?,
                );
                Ok(Euler::from_deg(a, e, r).to_rotation())
            }
            OrientationColumns::Matrix(c) => {
                let mut m = Matrix3::zeros();
                for (k, &i) in c.iter().enumerate() {
                    m[(k / 3, k % 3)] = get(self, k, i)?;
                }
                let orthogonality = (m.transpose() * m - Matrix3::identity()).norm();
                let determinant = m.determinant();
                // Written rotations are orthonormal to their printed precision; 1e-2
                // allows float32 and 4-decimal output, not another matrix.
                if !(orthogonality <= 1e-2) || !(determinant > 0.0) {
                    return Err(row_err(
                        self.name(c[0]),
                        Problem::NotARotation {
                            orthogonality,
                            determinant,
                        },
                    ));
                }
                Ok(project_to_rotation(&m))
            }
        }
    }

    pub(super) fn flags(&self, fields: &Fields, record: &str) -> Result<String, RowError> {
        let Some(i) = self.plan.flags else {
            return Ok(String::new());
        };
        if i >= fields.len() {
            return Ok(String::new());
        }
        let text = fields.text(record, i);
        if let Some(letter) = text.chars().find(|c| !crate::table::is_flag_letter(*c)) {
            return Err(row_err(
                self.name(i),
                Problem::BadFlag {
                    text: text.to_owned(),
                    letter,
                },
            ));
        }
        Ok(text.to_owned())
    }

    pub(super) fn extras(&self, fields: &Fields, record: &str) -> String {
        let mut out = String::new();
        for &i in &self.plan.extras {
            out.push(',');
            let text = if i < fields.len() {
                fields.text(record, i)
            } else {
                ""
            };
            if text.contains([',', '"', '\n', '\r']) {
                out.push('"');
                out.push_str(&text.replace('"', "\"\""));
                out.push('"');
            } else {
                out.push_str(text);
            }
        }
        out
    }

    /// Whether the receiver's record in this row is no sample (layout `missing`): its
    /// status column says so, one of its columns holds a missing word, or its position
    /// and orientation are all exactly zero.
    fn is_missing(
        &mut self,
        fields: &Fields,
        record: &str,
        r: &super::plan::ReceiverPlan,
    ) -> Result<bool, RowError> {
        let m = &self.plan.missing;
        if let Some(i) = r.status {
            let text = fields.text(record, i);
            if !m.status_ok.iter().any(|ok| ok.eq_ignore_ascii_case(text)) {
                return Ok(true);
            }
        }
        if !m.words.is_empty() || m.all_zeros {
            let mut cols: Vec<usize> = r.position.to_vec();
            match &r.orientation {
                OrientationColumns::Wxyz(c) | OrientationColumns::Xyzw(c) => cols.extend(c),
                OrientationColumns::Euler(c) => cols.extend(c),
                OrientationColumns::Matrix(c) => cols.extend(c),
            }
            if !m.words.is_empty()
                && cols.iter().any(|&i| {
                    let text = fields.text(record, i);
                    m.words.iter().any(|w| w.eq_ignore_ascii_case(text))
                })
            {
                return Ok(true);
            }
            if m.all_zeros {
                let mut zeros = true;
                for &i in &cols {
                    if self.number(fields, record, i)? != 0.0 {
                        zeros = false;
                        break;
                    }
                }
                return Ok(zeros);
            }
        }
        Ok(false)
    }

    /// A data row: its frame number and time (if the layout has them) and its records.
    pub(super) fn row(
        &mut self,
        fields: &Fields,
        record: &str,
        units_mm: f64,
        out: &mut Vec<Record>,
    ) -> Result<(Option<u64>, Option<f64>), RowError> {
        out.clear();
        let plan = self.plan;
        let frame = plan
            .frame
            .map(|i| self.integer(fields, record, i))
            .transpose()?;
        let mut time = plan
            .time
            .map(|(i, unit, _)| self.number(fields, record, i).map(|v| v * unit.s()))
            .transpose()?;
        if let Some((parts, _)) = &plan.time_parts {
            let mut t = 0.0;
            for &(i, scale) in parts {
                t += self.number(fields, record, i)? * scale;
            }
            time = Some(t);
        }
        let host = (plan.clock() == Clock::Host
            && (plan.time.is_some() || plan.time_parts.is_some()))
        .then_some(time)
        .flatten();
        self.missing.clear();
        let flags = self.flags(fields, record)?;
        let extras: std::rc::Rc<str> = self.extras(fields, record).into();
        let station_of_row = match plan.station {
            Some(i) => {
                let v = self.integer(fields, record, i).map_err(|e| RowError {
                    problem: match e.problem {
                        Problem::NotAnInteger { text } | Problem::NotANumber { text } => {
                            Problem::NotAnInteger { text }
                        }
                        p => p,
                    },
                    ..e
                })?;
                let s = u8::try_from(v)
                    .ok()
                    .filter(|s| (1..=MAX_STATION).contains(s))
                    .ok_or_else(|| {
                        row_err(
                            self.name(i),
                            Problem::StationOutOfRange {
                                text: v.to_string(),
                            },
                        )
                    })?;
                Some(s)
            }
            None => None,
        };
        for r in &plan.receivers {
            if self.is_missing(fields, record, r)? {
                self.missing.push(station_of_row.unwrap_or(r.station));
                continue;
            }
            let mut raw = [0u64; 13];
            let mut p = [0.0; 3];
            for (k, &i) in r.position.iter().enumerate() {
                p[k] = self.number(fields, record, i)?;
                raw[k] = p[k].to_bits();
            }
            let rotation = self.rotation(fields, record, &r.orientation, &mut raw)?;
            let text = plan.keep_text.then(|| {
                let mut cols: Vec<usize> = Vec::with_capacity(9);
                cols.extend(plan.frame);
                cols.extend(plan.time.map(|t| t.0));
                cols.extend(plan.station);
                cols.extend(r.position);
                if let OrientationColumns::Euler(c) = &r.orientation {
                    cols.extend(c);
                }
                cols.iter()
                    .map(|&i| fields.text(record, i))
                    .collect::<Vec<_>>()
                    .join(",")
            });
            out.push(Record {
                text,
                station: station_of_row.unwrap_or(r.station),
                raw,
                pose: Pose::new(rotation, Vector3::new(p[0], p[1], p[2]) * units_mm),
                flags: flags.clone(),
                host_t_s: host,
                extras: extras.clone(),
                decision: None,
            });
        }
        Ok((frame, time))
    }
}
