//! Importing recordings made elsewhere (FORMATS.md): another tool's CSV, described by
//! a [`Layout`] or known by name (PiMgr, our own format), turned into a recording CSV.
//!
//! The file streams through: one record is read, checked, converted to millimetres and
//! `R_WS`, grouped into frames, checked for repeats and hemisphere mirrors, and written
//! to `<out>.partial`, renamed into place once everything was read. Memory holds a
//! read buffer, the frames a hemisphere repair is still deciding (bounded) and
//! fixed-size statistics: it does not grow with the file.
//!
//! Units are never guessed. Every row that cannot be taken is an error naming the
//! file, the line and the column, or, with [`ImportOptions::skip_bad_rows`], a
//! skip counted by reason in the [`ImportReport`].

// `!(x <= limit)` on purpose: a NaN must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod layout;
mod source;
mod stats;

pub use layout::{
    Clock, LAYOUT_FORMAT, Layout, Orientation, ReceiverColumns, Shape, TimeColumn, TimeUnit, Units,
    parse_layout, read_layout,
};
pub use stats::{IntervalStats, StationStats};

use crate::error::{Problem, SessionError};
use crate::recording::RECORDING_HEADER;
use crate::scan::{self, Fields};
use crate::sink::Sink;
use phalanx_core::hemisphere::{Decision, MirrorCounts, MirrorOptions, MirrorRepair};
use phalanx_core::math::{Matrix3, Rotation3, Vector3};
use phalanx_core::pose::{Euler, Pose, project_to_rotation};
use phalanx_core::sample::{MAX_STATION, Station};
use source::RecordSource;
use std::collections::{BTreeMap, VecDeque};
use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};

/// What the input is.
// Made once per import: boxing the layout would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum ImportSource {
    /// A file described by a layout.
    Layout(Layout),
    /// Polhemus PiMgr's CSV export, as FieldTrip's `liberty_csv.m` reads it: columns
    /// matched case-insensitively, `sensor`, `sample` (the frame counter), `timestamp`
    /// (the device's, ms), three `position…` then three `orientation…` columns (Euler
    /// degrees: azimuth, elevation, roll; four are read as a quaternion, w first, the
    /// Liberty's output item 7), long shape; every other column (`marker`, `sync`, …)
    /// kept as an extra column.
    PiMgr,
    /// Our own recording CSV (FORMATS.md), e.g. to repair hemisphere mirrors in a
    /// `device record` file: every extra column and every flag is kept.
    Phalanx,
}

/// How to import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The unit of positions, when the layout does not state it (`--units`); required
    /// for PiMgr. A layout that states one and a different `units` here is an error.
    pub units: Option<Units>,
    /// Drop a receiver's record that repeats its previous one bit for bit (a host
    /// program writing its last value again, not a new sample).
    pub drop_repeats: bool,
    /// Skip rows that cannot be read, counting them by reason, instead of failing.
    pub skip_bad_rows: bool,
    /// Find and undo hemisphere mirrors ([`phalanx_core::hemisphere`]).
    pub repair_hemisphere: bool,
    /// The repair's thresholds.
    pub mirror: MirrorOptions,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            units: None,
            drop_repeats: false,
            skip_bad_rows: false,
            repair_hemisphere: true,
            mirror: MirrorOptions::default(),
        }
    }
}

/// Why an import failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// Reading or writing failed, or a row could not be taken (file, line, column).
    #[error(transparent)]
    Session(#[from] SessionError),
    /// Positions have no stated unit.
    #[error(
        "{}: the unit of positions is not stated: give --units in|cm|mm|m or \"units\" in the layout{}",
        .path.display(),
        hint_note(.hint.as_deref())
    )]
    UnitsNotStated {
        /// The input.
        path: PathBuf,
        /// What the first positions look like, if a row could be read.
        hint: Option<String>,
    },
    /// The layout and `--units` disagree.
    #[error("the layout says positions are in {layout}, --units says {given}")]
    UnitsDisagree {
        /// The layout's.
        layout: &'static str,
        /// The option's.
        given: &'static str,
    },
    /// Nothing could be imported.
    #[error("{}: no rows to import{}", .path.display(), skipped_note(*.skipped))]
    Empty {
        /// The input.
        path: PathBuf,
        /// Rows skipped as bad.
        skipped: u64,
    },
}

fn hint_note(hint: Option<&str>) -> String {
    hint.map_or_else(String::new, |h| format!(" ({h})"))
}

fn skipped_note(skipped: u64) -> String {
    if skipped > 0 {
        format!(" ({skipped} bad rows skipped)")
    } else {
        String::new()
    }
}

/// Rows skipped for one reason.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedRows {
    /// How many.
    pub rows: u64,
    /// The first one's error (file, line, column).
    pub first: String,
}

/// What an import found.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportReport {
    /// The input file.
    pub input: PathBuf,
    /// The output file.
    pub output: PathBuf,
    /// What the input was read as (`layout`, `pimgr`, `phalanx`).
    pub source: &'static str,
    /// Positions' unit.
    pub units: Units,
    /// Data rows read.
    pub rows: u64,
    /// Frames written.
    pub frames: u64,
    /// Records (station rows) written.
    pub records: u64,
    /// Per station: records, repeats, mirrors.
    pub stations: BTreeMap<Station, StationStats>,
    /// The clock `t_s` came from.
    pub clock: Clock,
    /// Intervals between frames.
    pub intervals: IntervalStats,
    /// Duration, s.
    pub duration_s: f64,
    /// Rows skipped, by reason.
    pub skipped: BTreeMap<String, SkippedRows>,
    /// Whether repeats were dropped.
    pub repeats_dropped: bool,
    /// Extra columns kept, by their output names.
    pub extra_columns: Vec<String>,
    /// The hemisphere zenith the layout states, if any.
    pub hemisphere: Option<[f64; 3]>,
}

impl ImportReport {
    /// Repeats over all stations.
    pub fn repeats(&self) -> u64 {
        self.stations.values().map(|s| s.repeats).sum()
    }

    /// Samples restored from hemisphere mirrors over all stations.
    pub fn mirrored(&self) -> u64 {
        self.stations.values().map(|s| s.mirror.restored).sum()
    }

    /// Rows skipped over all reasons.
    pub fn skipped_rows(&self) -> u64 {
        self.skipped.values().map(|s| s.rows).sum()
    }
}

impl fmt::Display for ImportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "import {} ({}, positions in {}): {} rows -> {} frames, {} records in {}",
            self.input.display(),
            self.source,
            self.units.name(),
            self.rows,
            self.frames,
            self.records,
            self.output.display()
        )?;
        let clock = match self.clock {
            Clock::Host => "host clock (kept as host_t_s; the source had no device clock)",
            Clock::Device => "device clock",
        };
        let i = &self.intervals;
        writeln!(
            f,
            "  time: {:.3} s from the {clock}; {:.1} frames/s; interval median {:.2} ms, p95 {:.2} ms, max {:.1} ms, jitter (SD) {:.2} ms",
            self.duration_s,
            i.rate_hz(),
            i.median_s() * 1e3,
            i.quantile_s(0.95) * 1e3,
            i.max_s * 1e3,
            i.sd_s() * 1e3,
        )?;
        let gaps = i.gaps();
        if gaps > 0 {
            writeln!(
                f,
                "  bursts: frames arrive in {} bursts, parted by {gaps} gaps of at least {}x the mean interval (longest {:.1} ms); {} intervals are exactly 0",
                gaps + 1,
                stats::GAP_FACTOR,
                i.max_s * 1e3,
                i.zero,
            )?;
        }
        for (station, s) in &self.stations {
            let new = s.records - s.repeats;
            let per_s = if self.duration_s > 0.0 {
                new as f64 / self.duration_s
            } else {
                0.0
            };
            write!(
                f,
                "  station {station}: {} records, {} repeats (bit for bit the record before){}, {per_s:.1} new samples/s",
                s.records,
                s.repeats,
                if self.repeats_dropped {
                    " dropped"
                } else {
                    " kept"
                },
            )?;
            let m = &s.mirror;
            if m.restored + m.dropped + m.resettled > 0 {
                write!(
                    f,
                    "; hemisphere: {} mirrored stretches, {} samples restored (flag m), {} dropped while the device switched sides",
                    m.stretches, m.restored, m.dropped
                )?;
                if m.resettled > 0 {
                    write!(
                        f,
                        ", {} jumps passed on unchanged (faster than any hand)",
                        m.resettled
                    )?;
                }
            } else {
                write!(f, "; hemisphere mirrors: none")?;
            }
            writeln!(f)?;
        }
        if let Some([x, y, z]) = self.hemisphere {
            writeln!(f, "  hemisphere zenith (from the layout): [{x}, {y}, {z}]")?;
        }
        if !self.extra_columns.is_empty() {
            writeln!(f, "  extra columns kept: {}", self.extra_columns.join(", "))?;
        }
        if self.skipped.is_empty() {
            write!(f, "  bad rows: none")?;
        } else {
            write!(f, "  bad rows skipped: {}", self.skipped_rows())?;
            for (reason, s) in &self.skipped {
                write!(f, "\n    {} x {reason}; first: {}", s.rows, s.first)?;
            }
        }
        Ok(())
    }
}

/// The column indices of one receiver.
#[derive(Debug, Clone)]
enum OrientationColumns {
    Wxyz([usize; 4]),
    Xyzw([usize; 4]),
    Euler([usize; 3]),
    Matrix([usize; 9]),
}

#[derive(Debug, Clone)]
struct ReceiverPlan {
    station: Station,
    position: [usize; 3],
    orientation: OrientationColumns,
}

/// The columns resolved against the file's header.
#[derive(Debug, Clone)]
struct Plan {
    decimal: u8,
    header: Vec<String>,
    time: Option<(usize, TimeUnit, Clock)>,
    rate_hz: Option<f64>,
    frame: Option<usize>,
    flags: Option<usize>,
    station: Option<usize>,
    receivers: Vec<ReceiverPlan>,
    extras: Vec<usize>,
    extra_names: Vec<String>,
    /// Keep each row's own text for its numbers (our own format: a record left as it is
    /// is written back byte for byte).
    keep_text: bool,
}

/// Lower case, letters and digits only: how headers are compared leniently.
fn normalise(name: &str) -> String {
    name.chars()
        .filter(char::is_ascii_alphanumeric)
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

struct Header<'a> {
    path: &'a Path,
    line: u64,
    names: &'a [String],
}

impl Header<'_> {
    /// The column named `name`: exactly, or else the one column equal to it ignoring
    /// case, blanks and punctuation.
    fn find(&self, name: &str, field: &str) -> Result<usize, SessionError> {
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return Ok(i);
        }
        let want = normalise(name);
        let loose: Vec<usize> = (0..self.names.len())
            .filter(|&i| !want.is_empty() && normalise(&self.names[i]) == want)
            .collect();
        match loose.as_slice() {
            [i] => Ok(*i),
            [] => Err(SessionError::invalid(
                self.path,
                self.line,
                field,
                Problem::Layout {
                    message: format!(
                        "the layout names column {name:?}, which the header does not have (it has {})",
                        self.names
                            .iter()
                            .filter(|n| !n.is_empty())
                            .map(|n| format!("{n:?}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                },
            )),
            _ => Err(SessionError::invalid(
                self.path,
                self.line,
                field,
                Problem::Layout {
                    message: format!(
                        "column {name:?} matches several header columns when case and punctuation are ignored; spell it exactly"
                    ),
                },
            )),
        }
    }

    fn find_all<const N: usize>(
        &self,
        names: &[String; N],
        field: &str,
    ) -> Result<[usize; N], SessionError> {
        let mut out = [0; N];
        for (o, n) in out.iter_mut().zip(names) {
            *o = self.find(n, field)?;
        }
        Ok(out)
    }
}

const OUR_COLUMNS: [&str; 11] = [
    "frame",
    "t_s",
    "station",
    "x_mm",
    "y_mm",
    "z_mm",
    "azimuth_deg",
    "elevation_deg",
    "roll_deg",
    "flags",
    "host_t_s",
];

fn receiver_plan(
    h: &Header<'_>,
    r: &ReceiverColumns,
    field: &str,
) -> Result<ReceiverPlan, SessionError> {
    let position = h.find_all(&r.position, &format!("{field}.position"))?;
    let f = format!("{field}.{}", r.orientation.key());
    let orientation = match &r.orientation {
        Orientation::QuaternionWxyz(c) => OrientationColumns::Wxyz(h.find_all(c, &f)?),
        Orientation::QuaternionXyzw(c) => OrientationColumns::Xyzw(h.find_all(c, &f)?),
        Orientation::EulerDeg(c) => OrientationColumns::Euler(h.find_all(c, &f)?),
        Orientation::Matrix(c) => OrientationColumns::Matrix(h.find_all(c, &f)?),
    };
    Ok(ReceiverPlan {
        station: r.station,
        position,
        orientation,
    })
}

fn used_columns(plan: &Plan) -> Vec<usize> {
    let mut used: Vec<usize> = plan
        .receivers
        .iter()
        .flat_map(|r| {
            let mut v: Vec<usize> = r.position.to_vec();
            match &r.orientation {
                OrientationColumns::Wxyz(c) | OrientationColumns::Xyzw(c) => v.extend(c),
                OrientationColumns::Euler(c) => v.extend(c),
                OrientationColumns::Matrix(c) => v.extend(c),
            }
            v
        })
        .collect();
    used.extend(plan.time.map(|t| t.0));
    used.extend(plan.frame);
    used.extend(plan.flags);
    used.extend(plan.station);
    used
}

/// Gives the columns nobody asked for their output names.
fn keep_extras(plan: &mut Plan, lower: bool) {
    let used = used_columns(plan);
    for (i, name) in plan.header.iter().enumerate() {
        if used.contains(&i) || name.is_empty() {
            continue;
        }
        let mut out = if lower { normalise(name) } else { name.clone() };
        if out.is_empty() {
            continue;
        }
        if OUR_COLUMNS.contains(&out.as_str()) || plan.extra_names.contains(&out) {
            // Never shadow one of ours (the recording's own host_t_s is ours too).
            if out != "host_t_s" || plan.time.is_some_and(|t| t.2 == Clock::Host) {
                out = format!("source_{out}");
            }
        }
        plan.extras.push(i);
        plan.extra_names.push(out);
    }
}

fn plan_layout(layout: &Layout, h: &Header<'_>, lower_extras: bool) -> Result<Plan, SessionError> {
    let mut plan = Plan {
        decimal: layout.decimal,
        header: h.names.to_vec(),
        time: layout
            .time
            .as_ref()
            .map(|t| {
                h.find(&t.column, "time.column")
                    .map(|i| (i, t.unit, t.clock))
            })
            .transpose()?,
        rate_hz: layout.rate_hz,
        frame: layout
            .frame
            .as_ref()
            .map(|c| h.find(c, "frame"))
            .transpose()?,
        flags: None,
        station: None,
        receivers: Vec::new(),
        extras: Vec::new(),
        extra_names: Vec::new(),
        keep_text: false,
    };
    // A flags column the file lacks is no error: there is nothing to keep.
    plan.flags = layout.flags.as_ref().and_then(|c| h.find(c, "flags").ok());
    match &layout.shape {
        Shape::Wide(receivers) => {
            for (k, r) in receivers.iter().enumerate() {
                plan.receivers
                    .push(receiver_plan(h, r, &format!("receivers.{k}"))?);
            }
        }
        Shape::Long {
            station_column,
            receiver,
        } => {
            plan.station = Some(h.find(station_column, "station_column")?);
            plan.receivers.push(receiver_plan(h, receiver, "receiver")?);
        }
    }
    keep_extras(&mut plan, lower_extras);
    // Our own host_t_s column stays what it was.
    Ok(plan)
}

fn plan_pimgr(h: &Header<'_>) -> Result<Plan, SessionError> {
    let norm: Vec<String> = h.names.iter().map(|n| normalise(n)).collect();
    let one = |want: &[&str], what: &str| -> Result<usize, SessionError> {
        norm.iter()
            .position(|n| want.contains(&n.as_str()))
            .ok_or_else(|| {
                SessionError::invalid(
                    h.path,
                    h.line,
                    what,
                    Problem::Layout {
                        message: format!(
                            "PiMgr's CSV has a {what:?} column (FieldTrip's liberty_csv.m); this header has none"
                        ),
                    },
                )
            })
    };
    let station = one(&["sensor"], "sensor")?;
    let frame = one(&["sample"], "sample")?;
    let time = one(&["timestamp"], "timestamp")?;
    let starting = |prefix: &str| -> Vec<usize> {
        (0..norm.len())
            .filter(|&i| norm[i].starts_with(prefix))
            .collect()
    };
    let pos = starting("position");
    let ori = starting("orientation");
    let bad = |what: &str, n: usize, need: &str| {
        SessionError::invalid(
            h.path,
            h.line,
            what,
            Problem::Layout {
                message: format!("PiMgr's CSV has {need} {what}… columns; this header has {n}"),
            },
        )
    };
    let [px, py, pz] = pos.as_slice() else {
        return Err(bad("position", pos.len(), "three"));
    };
    let orientation = match ori.as_slice() {
        [a, e, r] => OrientationColumns::Euler([*a, *e, *r]),
        [w, x, y, z] => OrientationColumns::Wxyz([*w, *x, *y, *z]),
        _ => {
            return Err(bad(
                "orientation",
                ori.len(),
                "three (Euler) or four (quaternion)",
            ));
        }
    };
    let mut plan = Plan {
        decimal: b'.',
        header: h.names.to_vec(),
        time: Some((time, TimeUnit::Millisecond, Clock::Device)),
        rate_hz: None,
        frame: Some(frame),
        flags: None,
        station: Some(station),
        receivers: vec![ReceiverPlan {
            station: 0,
            position: [*px, *py, *pz],
            orientation,
        }],
        extras: Vec::new(),
        extra_names: Vec::new(),
        keep_text: false,
    };
    keep_extras(&mut plan, true);
    Ok(plan)
}

/// One receiver's record, converted.
#[derive(Debug, Clone)]
struct Record {
    station: Station,
    /// The numbers as read, for the repeat check.
    raw: [u64; 13],
    pose: Pose,
    flags: String,
    /// The row's host time, s, when the clock is the host's.
    host_t_s: Option<f64>,
    /// The row's extra columns, already joined and quoted for the output.
    extras: std::rc::Rc<str>,
    /// Our own format: the row's `frame` to `roll_deg` as written.
    text: Option<String>,
    decision: Option<Decision>,
}

/// One output frame being assembled or waiting for the hemisphere repair.
#[derive(Debug, Clone)]
struct OutFrame {
    frame: u64,
    t_s: f64,
    records: Vec<Record>,
}

struct RowError {
    column: String,
    problem: Problem,
}

fn row_err(column: impl Into<String>, problem: Problem) -> RowError {
    RowError {
        column: column.into(),
        problem,
    }
}

struct RowReader<'p> {
    plan: &'p Plan,
}

impl RowReader<'_> {
    fn name(&self, i: usize) -> String {
        self.plan
            .header
            .get(i)
            .filter(|n| !n.is_empty())
            .cloned()
            .unwrap_or_else(|| format!("column {}", i + 1))
    }

    fn number(&mut self, fields: &Fields, record: &str, i: usize) -> Result<f64, RowError> {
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

    fn integer(&mut self, fields: &Fields, record: &str, i: usize) -> Result<u64, RowError> {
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
    fn rotation(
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

    fn flags(&self, fields: &Fields, record: &str) -> Result<String, RowError> {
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

    fn extras(&self, fields: &Fields, record: &str) -> String {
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

    /// A data row: its frame number and time (if the layout has them) and its records.
    fn row(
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
        let time = plan
            .time
            .map(|(i, unit, _)| self.number(fields, record, i).map(|v| v * unit.s()))
            .transpose()?;
        let host = plan.time.filter(|t| t.2 == Clock::Host).and(time);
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

/// Per-station running state.
struct StationState {
    last_raw: Option<[u64; 13]>,
    repair: Option<MirrorRepair>,
    /// Held records: (frame sequence number, index in that frame).
    held: VecDeque<(u64, usize)>,
    stats: StationStats,
}

/// More frames than this waiting on a hemisphere decision are released as they are:
/// it bounds memory when a receiver that was held back drops out for a long time.
const MAX_PENDING_FRAMES: usize = 4096;

struct Writer {
    sink: Sink,
    line: String,
    frames: u64,
    records: u64,
    host_column: bool,
}

impl Writer {
    fn write(&mut self, frame: &OutFrame) -> Result<(), SessionError> {
        let mut wrote = false;
        for r in &frame.records {
            if r.decision == Some(Decision::Drop) {
                continue;
            }
            self.line.clear();
            if let Some(text) = &r.text {
                if r.decision == Some(Decision::Restore) {
                    for (k, field) in text.split(',').enumerate() {
                        if k > 0 {
                            self.line.push(',');
                        }
                        if (3..6).contains(&k) {
                            negate_text(field, &mut self.line);
                        } else {
                            self.line.push_str(field);
                        }
                    }
                } else {
                    self.line.push_str(text);
                }
                self.line.push(',');
                self.line.push_str(&r.flags);
                self.line.push_str(&r.extras);
                self.sink.write_line(&self.line)?;
                self.records += 1;
                wrote = true;
                continue;
            }
            let p = &r.pose.translation;
            let [az, el, roll] = r.pose.euler().to_deg();
            // Writing to a String cannot fail.
            let _ = write!(
                self.line,
                "{},{:.6},{},{:.6},{:.6},{:.6},{az:.6},{el:.6},{roll:.6},{}",
                frame.frame, frame.t_s, r.station, p.x, p.y, p.z, r.flags
            );
            if self.host_column {
                match r.host_t_s {
                    Some(h) => {
                        let _ = write!(self.line, ",{h}");
                    }
                    None => self.line.push(','),
                }
            }
            self.line.push_str(&r.extras);
            self.sink.write_line(&self.line)?;
            self.records += 1;
            wrote = true;
        }
        self.frames += u64::from(wrote);
        Ok(())
    }
}

/// Appends the text of `−x` for the number written `x` (exactly: only the sign changes).
fn negate_text(x: &str, out: &mut String) {
    if let Some(rest) = x.strip_prefix('-') {
        out.push_str(rest);
    } else {
        out.push('-');
        out.push_str(x.strip_prefix('+').unwrap_or(x));
    }
}

/// What the first positions look like, to help state the units (never to choose them).
fn units_hint(distance: f64) -> String {
    let looks = if distance < 2.5 {
        "metres"
    } else if distance < 80.0 {
        "inches (the Liberty's power-on default) or centimetres"
    } else {
        "millimetres"
    };
    format!(
        "the first receiver is {distance:.4} units from the transmitter: that looks like {looks}, but the file does not say"
    )
}

/// Imports `input` into the recording CSV `output` (written under `<output>.partial`
/// and renamed at the end; nothing is left under `output` on failure).
pub fn import_file(
    input: &Path,
    source_kind: &ImportSource,
    output: &Path,
    options: &ImportOptions,
) -> Result<ImportReport, ImportError> {
    let result = import_inner(input, source_kind, output, options);
    if result.is_err() {
        let _ = std::fs::remove_file(crate::sink::partial_path(output));
    }
    result
}

#[allow(clippy::too_many_lines)]
fn import_inner(
    input: &Path,
    source_kind: &ImportSource,
    output: &Path,
    options: &ImportOptions,
) -> Result<ImportReport, ImportError> {
    let phalanx_layout;
    let (layout, kind) = match source_kind {
        ImportSource::Layout(l) => (Some(l), "layout"),
        ImportSource::PiMgr => (None, "pimgr"),
        ImportSource::Phalanx => {
            phalanx_layout = Layout::phalanx();
            (Some(&phalanx_layout), "phalanx")
        }
    };
    let delimiter = layout.map_or(b',', |l| l.delimiter);
    let mut src = RecordSource::open(input, delimiter)?;
    let mut fields = Fields::default();
    let split = |fields: &mut Fields, record: &str| {
        if delimiter == b' ' {
            fields.split_blanks(record.as_bytes());
        } else {
            fields.split(record.as_bytes(), delimiter);
        }
    };
    let Some((header_line, header_record)) = src.next_record()? else {
        return Err(SessionError::invalid(input, 1, "header", Problem::Empty).into());
    };
    split(&mut fields, header_record);
    let names: Vec<String> = (0..fields.len())
        .map(|i| fields.text(header_record, i).to_owned())
        .collect();
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            continue;
        }
        if let Some(first) = names[..i].iter().position(|n| n == name) {
            return Err(SessionError::invalid(
                input,
                header_line,
                name.clone(),
                Problem::DuplicateColumn { first: first + 1 },
            )
            .into());
        }
    }
    let header = Header {
        path: input,
        line: header_line,
        names: &names,
    };
    let mut plan = match layout {
        Some(l) => plan_layout(l, &header, false)?,
        None => plan_pimgr(&header)?,
    };
    plan.keep_text = matches!(source_kind, ImportSource::Phalanx);
    let stated = layout.and_then(|l| l.units);
    let units = match (stated, options.units) {
        (Some(a), Some(b)) if a != b && kind != "phalanx" => {
            return Err(ImportError::UnitsDisagree {
                layout: a.name(),
                given: b.name(),
            });
        }
        (Some(a), _) => a,
        (None, Some(b)) => b,
        (None, None) => {
            // Read one row to say what the numbers look like.
            let mut reader = RowReader { plan: &plan };
            let mut recs = Vec::new();
            let mut hint = None;
            if let Some((_, record)) = src.next_record()? {
                let record = record.to_owned();
                split(&mut fields, &record);
                if reader.row(&fields, &record, 1.0, &mut recs).is_ok()
                    && let Some(r) = recs.first()
                {
                    hint = Some(units_hint(r.pose.translation.norm()));
                }
            }
            return Err(ImportError::UnitsNotStated {
                path: input.to_owned(),
                hint,
            });
        }
    };
    let units_mm = units.mm();
    let clock = plan.time.map_or(Clock::Device, |t| t.2);
    let host_column = clock == Clock::Host;
    let mut header_out = RECORDING_HEADER.to_owned();
    if host_column {
        header_out.push_str(",host_t_s");
    }
    for name in &plan.extra_names {
        header_out.push(',');
        header_out.push_str(name);
    }
    let mut writer = Writer {
        sink: Sink::create(output, &header_out)?,
        line: String::with_capacity(160),
        frames: 0,
        records: 0,
        host_column,
    };

    let mut reader = RowReader { plan: &plan };
    let mut stations: Vec<StationState> = (0..=MAX_STATION)
        .map(|_| StationState {
            last_raw: None,
            repair: None,
            held: VecDeque::new(),
            stats: StationStats::default(),
        })
        .collect();
    let mut skipped: BTreeMap<String, SkippedRows> = BTreeMap::new();
    let mut pending: VecDeque<OutFrame> = VecDeque::new();
    // The sequence number of `pending[0]`.
    let mut pending_base: u64 = 0;
    let mut current: Option<OutFrame> = None;
    let mut recs: Vec<Record> = Vec::new();
    let mut rows: u64 = 0;
    let mut next_frame: u64 = 0;
    let mut t0: Option<f64> = None;
    let mut last_frame: Option<(u64, f64, u64)> = None;
    let mut intervals = IntervalStats::default();
    let packing = options.drop_repeats && plan.frame.is_none();
    let long = plan.station.is_some();

    // Hands a finished frame to the repair (or straight to the queue).
    let finish_frame = |frame: OutFrame,
                        pending: &mut VecDeque<OutFrame>,
                        pending_base: &mut u64,
                        stations: &mut [StationState],
                        writer: &mut Writer|
     -> Result<(), SessionError> {
        let seq = *pending_base + pending.len() as u64;
        let mut frame = frame;
        for (k, r) in frame.records.iter_mut().enumerate() {
            let st = &mut stations[usize::from(r.station)];
            if !options.repair_hemisphere {
                r.decision = Some(Decision::Keep);
                continue;
            }
            let repair = st
                .repair
                .get_or_insert_with(|| MirrorRepair::new(options.mirror));
            let fed = repair.feed(frame.t_s, &r.pose.translation, &r.pose.rotation);
            if let Some((n, d)) = fed.held {
                for _ in 0..n {
                    if let Some((fseq, idx)) = st.held.pop_front()
                        && let Some(f) = fseq
                            .checked_sub(*pending_base)
                            .and_then(|i| pending.get_mut(usize::try_from(i).ok()?))
                    {
                        f.records[idx].decision = Some(d);
                    }
                }
            }
            match fed.current {
                Some(d) => r.decision = Some(d),
                None => st.held.push_back((seq, k)),
            }
        }
        pending.push_back(frame);
        // Release the oldest frames if too many wait.
        if pending.len() > MAX_PENDING_FRAMES {
            for st in stations.iter_mut() {
                if let Some(repair) = st.repair.as_mut()
                    && let Some((_, d)) = repair.release()
                {
                    for (fseq, idx) in st.held.drain(..) {
                        if let Some(f) = fseq
                            .checked_sub(*pending_base)
                            .and_then(|i| pending.get_mut(usize::try_from(i).ok()?))
                        {
                            f.records[idx].decision = Some(d);
                        }
                    }
                }
            }
        }
        while let Some(front) = pending.front() {
            if front.records.iter().any(|r| r.decision.is_none()) {
                break;
            }
            let Some(mut done) = pending.pop_front() else {
                break;
            };
            *pending_base += 1;
            for r in &mut done.records {
                if r.decision == Some(Decision::Restore) {
                    r.pose.translation = -r.pose.translation;
                    if !r.flags.contains('m') {
                        r.flags.push('m');
                    }
                }
            }
            writer.write(&done)?;
        }
        Ok(())
    };

    while let Some((line, record)) = src.next_record()? {
        rows += 1;
        split(&mut fields, record);
        let parsed = reader.row(&fields, record, units_mm, &mut recs);
        let (row_frame, row_time) = match parsed {
            Ok(v) => v,
            Err(e) => {
                let err = SessionError::invalid(input, line, e.column.clone(), e.problem);
                if !options.skip_bad_rows {
                    return Err(err.into());
                }
                let reason = reason_of(&err, &e.column);
                skipped
                    .entry(reason)
                    .or_insert_with(|| SkippedRows {
                        rows: 0,
                        first: err.to_string(),
                    })
                    .rows += 1;
                continue;
            }
        };
        // Repeats, per station.
        recs.retain(|r| {
            let st = &mut stations[usize::from(r.station)];
            let repeat = st.last_raw == Some(r.raw);
            st.last_raw = Some(r.raw);
            st.stats.records += 1;
            if repeat {
                st.stats.repeats += 1;
            }
            !(repeat && options.drop_repeats)
        });
        if recs.is_empty() {
            continue;
        }
        // The frame this row belongs to: with a frame column, a long file's rows of one
        // frame number; without, a wide row, or long rows while their stations ascend
        // (a Liberty sends a frame's stations in ascending order).
        let new_frame = match (&current, row_frame) {
            (None, _) => true,
            (Some(c), Some(f)) => !(long && f == c.frame),
            (Some(c), None) => {
                if long || packing {
                    let last = c.records.last().map_or(0, |r| r.station);
                    recs.iter().any(|r| r.station <= last)
                        || c.records
                            .iter()
                            .any(|a| recs.iter().any(|b| a.station == b.station))
                } else {
                    true
                }
            }
        };
        let frame_number = row_frame.unwrap_or(next_frame);
        let check = |frame_number: u64, t: f64| -> Result<(), RowError> {
            if let Some((prev_frame, prev_t, prev_line)) = last_frame {
                if frame_number < prev_frame || (frame_number == prev_frame && row_frame.is_some())
                {
                    return Err(row_err(
                        plan.frame
                            .map_or_else(|| "frame".to_owned(), |i| reader_name(&plan, i)),
                        Problem::FrameBackwards {
                            frame: frame_number,
                            previous: prev_frame,
                            previous_line: prev_line,
                        },
                    ));
                }
                if t < prev_t {
                    return Err(row_err(
                        plan.time
                            .map_or_else(|| "time".to_owned(), |t| reader_name(&plan, t.0)),
                        Problem::TimeBackwards {
                            frame: frame_number,
                            t_s: t,
                            previous: prev_t,
                        },
                    ));
                }
            }
            Ok(())
        };
        if new_frame {
            let t_abs =
                row_time.unwrap_or_else(|| frame_number as f64 / plan.rate_hz.unwrap_or(1.0));
            if let Err(e) = check(frame_number, t_abs) {
                let err = SessionError::invalid(input, line, e.column.clone(), e.problem);
                if !options.skip_bad_rows {
                    return Err(err.into());
                }
                skipped
                    .entry(reason_of(&err, &e.column))
                    .or_insert_with(|| SkippedRows {
                        rows: 0,
                        first: err.to_string(),
                    })
                    .rows += 1;
                continue;
            }
            let base = *t0.get_or_insert(t_abs);
            let t_s = t_abs - base;
            if let Some((_, prev_t, _)) = last_frame {
                intervals.push(t_abs - prev_t);
            }
            last_frame = Some((frame_number, t_abs, line));
            if let Some(done) = current.take() {
                finish_frame(
                    done,
                    &mut pending,
                    &mut pending_base,
                    &mut stations,
                    &mut writer,
                )?;
            }
            current = Some(OutFrame {
                frame: frame_number,
                t_s,
                records: Vec::with_capacity(recs.len()),
            });
            next_frame = frame_number + 1;
        }
        let Some(c) = current.as_mut() else {
            continue;
        };
        if let Some(dup) = recs
            .iter()
            .find(|r| c.records.iter().any(|a| a.station == r.station))
        {
            let column = plan
                .station
                .map_or_else(|| "station".to_owned(), |i| reader_name(&plan, i));
            let err = SessionError::invalid(
                input,
                line,
                column.clone(),
                Problem::DuplicateStation {
                    station: dup.station,
                    frame: c.frame,
                },
            );
            if !options.skip_bad_rows {
                return Err(err.into());
            }
            skipped
                .entry(reason_of(&err, &column))
                .or_insert_with(|| SkippedRows {
                    rows: 0,
                    first: err.to_string(),
                })
                .rows += 1;
            continue;
        }
        c.records.append(&mut recs);
        c.records.sort_by_key(|r| r.station);
    }
    if let Some(done) = current.take() {
        finish_frame(
            done,
            &mut pending,
            &mut pending_base,
            &mut stations,
            &mut writer,
        )?;
    }
    // Whatever is still held stays on its station's current side.
    for st in &mut stations {
        if let Some(repair) = st.repair.as_mut()
            && let Some((_, d)) = repair.release()
        {
            for (fseq, idx) in st.held.drain(..) {
                if let Some(f) = fseq
                    .checked_sub(pending_base)
                    .and_then(|i| pending.get_mut(usize::try_from(i).ok()?))
                {
                    f.records[idx].decision = Some(d);
                }
            }
        }
    }
    for mut f in pending.drain(..) {
        for r in &mut f.records {
            if r.decision == Some(Decision::Restore) {
                r.pose.translation = -r.pose.translation;
                if !r.flags.contains('m') {
                    r.flags.push('m');
                }
            }
        }
        writer.write(&f)?;
    }
    if writer.records == 0 {
        return Err(ImportError::Empty {
            path: input.to_owned(),
            skipped: skipped.values().map(|s| s.rows).sum(),
        });
    }
    let (frames, records) = (writer.frames, writer.records);
    writer.sink.finish()?;
    let mut per_station = BTreeMap::new();
    for (k, st) in stations.into_iter().enumerate() {
        if st.stats.records == 0 {
            continue;
        }
        let mut stats = st.stats;
        stats.mirror = st.repair.map_or_else(MirrorCounts::default, |r| r.counts());
        // `k` indexes 0..=16.
        #[allow(clippy::cast_possible_truncation)]
        per_station.insert(k as Station, stats);
    }
    let duration_s = last_frame.map_or(0.0, |(_, t, _)| t - t0.unwrap_or(t));
    Ok(ImportReport {
        input: input.to_owned(),
        output: output.to_owned(),
        source: kind,
        units,
        rows,
        frames,
        records,
        stations: per_station,
        clock,
        intervals,
        duration_s,
        skipped,
        repeats_dropped: options.drop_repeats,
        extra_columns: plan.extra_names.clone(),
        hemisphere: layout.and_then(|l| l.hemisphere),
    })
}

/// The rotation of the unit quaternion `w + xi + yj + zk` (Hamilton's convention, as the
/// Liberty's output item 7 and every common tool write it): `q` and `−q` give the same.
fn quaternion_rotation(w: f64, x: f64, y: f64, z: f64) -> Rotation3 {
    #[rustfmt::skip]
    let m = Matrix3::new(
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z),       2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),       1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),       2.0 * (y * z + w * x),       1.0 - 2.0 * (x * x + y * y),
    );
    Rotation3::from_matrix_unchecked(m)
}

fn reader_name(plan: &Plan, i: usize) -> String {
    plan.header
        .get(i)
        .filter(|n| !n.is_empty())
        .cloned()
        .unwrap_or_else(|| format!("column {}", i + 1))
}

/// A skip's reason: the column and the kind of problem, without the row's values.
fn reason_of(err: &SessionError, column: &str) -> String {
    let kind = match err.problem() {
        Some(Problem::NotANumber { .. }) => "not a number",
        Some(Problem::NotFinite { .. }) => "not a finite number",
        Some(Problem::NotAnInteger { .. }) => "not a non-negative integer",
        Some(Problem::StationOutOfRange { .. }) => "station outside 1-16",
        Some(Problem::MissingField { .. }) => "row too short",
        Some(Problem::NotAQuaternion { .. }) => "not a unit quaternion",
        Some(Problem::NotARotation { .. }) => "not a rotation matrix",
        Some(Problem::FrameBackwards { .. }) => "frame goes backwards",
        Some(Problem::TimeBackwards { .. }) => "time goes backwards",
        Some(Problem::DuplicateStation { .. }) => "station twice in a frame",
        Some(Problem::BadFlag { .. }) => "bad flags",
        _ => "unreadable",
    };
    format!("{column}: {kind}")
}
