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

mod blocks;
pub mod layout;
mod plan;
mod plus;
mod report;
mod row;
mod source;
mod stats;
mod writer;

pub use layout::{
    Clock, LAYOUT_FORMAT, Layout, Missing, Orientation, ReceiverColumns, Shape, TimeColumn,
    TimeParts, TimeUnit, Units, parse_layout, read_layout,
};
use plan::{Header, OrientationColumns, Plan, plan_layout, plan_pimgr};
pub use report::{ImportReport, SkippedRows};
use report::{hint_note, skipped_note};
use row::{OutFrame, Record, RowError, RowReader, row_err};
pub use stats::{IntervalStats, StationStats};
use writer::{Emit, MAX_PENDING_FRAMES, StationState, Writer};

use crate::error::{Problem, SessionError};
use crate::recording::RECORDING_HEADER;
use crate::scan::{self, Fields};
use crate::sink::Sink;
use phalanx_core::hemisphere::{
    AMBIGUOUS_FLAG, ChainKey, Decision, MirrorCounts, MirrorOptions, MirrorRepair, Side,
    SideEvidence, SideVerdict,
};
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
    /// 4×4 homogeneous transforms `[R t; 0 0 0 1]` in text blocks, one per frame, one
    /// receiver, at a stated rate (FORMATS.md, "matrix blocks").
    MatrixBlocks {
        /// The rate the frames were recorded at, Hz: `t_s = block / rate`.
        rate_hz: f64,
        /// The station the receiver becomes.
        station: Station,
    },
    /// A PLUS toolkit sequence file (`.mha`, `.seq.nrrd`): every `…Transform` frame
    /// field a receiver, honouring its `…TransformStatus`; image data ignored.
    Plus,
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
    /// The hemisphere zenith the device was set to, when known (`repair-hemisphere
    /// --hemisphere`); a layout's `hemisphere` is used when this is `None`. It decides the
    /// side of a mirrored stretch that no other receiver decides (METHODS §13).
    pub hemisphere: Option<[f64; 3]>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            units: None,
            drop_repeats: false,
            skip_bad_rows: false,
            repair_hemisphere: true,
            mirror: MirrorOptions::default(),
            hemisphere: None,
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
    /// The last line of the file is cut short (the file ends inside it).
    #[error(
        "{source}: the file ends inside this line (cut short while it was written); --skip-bad-rows skips it"
    )]
    CutShort {
        /// The row's error.
        source: SessionError,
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
///
/// The side of each mirrored stretch is decided from the whole recording (METHODS §13):
/// the file is read once to find the crossings and gather the evidence, and, where that
/// changes any side the first reading took, once more to write the decided sides.
pub fn import_file(
    input: &Path,
    source_kind: &ImportSource,
    output: &Path,
    options: &ImportOptions,
) -> Result<ImportReport, ImportError> {
    let result =
        import_inner(input, source_kind, output, options, None).and_then(|(report, evidence)| {
            let sides = evidence.decide();
            if sides.iter().all(|v| v.side == Side::AsTracked) {
                return Ok(ImportReport { sides, ..report });
            }
            let (report, _) = import_inner(input, source_kind, output, options, Some(&sides))?;
            Ok(ImportReport { sides, ..report })
        });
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
    sides: Option<&[SideVerdict]>,
) -> Result<(ImportReport, SideEvidence), ImportError> {
    let made_layout;
    let mut made: Option<Made> = None;
    let (layout, kind) = match source_kind {
        ImportSource::Layout(l) => (Some(l), "layout"),
        ImportSource::PiMgr => (None, "pimgr"),
        ImportSource::Phalanx => {
            made_layout = Layout::phalanx();
            (Some(&made_layout), "phalanx")
        }
        ImportSource::MatrixBlocks { rate_hz, station } => {
            let m = blocks::read(input, *rate_hz, *station, options.skip_bad_rows)?;
            made_layout = m.layout.clone();
            made = Some(m);
            (Some(&made_layout), "matrix-blocks")
        }
        ImportSource::Plus => {
            let m = plus::read(input, options.skip_bad_rows)?;
            made_layout = m.layout.clone();
            made = Some(m);
            (Some(&made_layout), "plus")
        }
    };
    let delimiter = layout.map_or(b',', |l| l.delimiter);
    let mut pre_skipped: BTreeMap<String, SkippedRows> = BTreeMap::new();
    let mut tools = Vec::new();
    let mut src = match made {
        Some(m) => {
            pre_skipped = m.skipped;
            tools = m.tools;
            RecordSource::from_records(input, delimiter, m.records)?
        }
        None => RecordSource::open(input, delimiter)?,
    };
    let mut fields = Fields::default();
    let split = |fields: &mut Fields, record: &str| {
        if delimiter == b' ' {
            fields.split_blanks(record.as_bytes());
        } else {
            fields.split(record.as_bytes(), delimiter);
        }
    };
    // A preamble before the header (layout `header_line`) is skipped.
    let want = layout.and_then(|l| l.header_line);
    let header = loop {
        let Some((line, record)) = src.next_record()? else {
            break None;
        };
        match want {
            Some(w) if line < w => {}
            Some(w) if line > w => {
                return Err(SessionError::invalid(
                    input,
                    w,
                    "header_line",
                    Problem::Layout {
                        message: format!(
                            "the layout puts the header on line {w}, which is empty (the next line with text is {line})"
                        ),
                    },
                )
                .into());
            }
            _ => break Some((line, record.to_owned())),
        }
    };
    let Some((header_line, header_record)) = header else {
        return Err(
            SessionError::invalid(input, want.unwrap_or(1), "header", Problem::Empty).into(),
        );
    };
    let header_record = header_record.as_str();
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
            let mut reader = RowReader {
                plan: &plan,
                missing: Vec::new(),
            };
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
    let clock = plan.clock();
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
    let zenith = options
        .hemisphere
        .or(layout.and_then(|l| l.hemisphere))
        .map(Vector3::from);
    let mut emit = Emit::new(zenith, options.mirror.slack_mm, sides);

    let mut reader = RowReader {
        plan: &plan,
        missing: Vec::new(),
    };
    let mut stations: Vec<StationState> = (0..=MAX_STATION)
        .map(|_| StationState {
            last_raw: None,
            repair: None,
            held: VecDeque::new(),
            stats: StationStats::default(),
        })
        .collect();
    let mut skipped: BTreeMap<String, SkippedRows> = pre_skipped;
    let mut cut_last_line = None;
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
                        writer: &mut Writer,
                        emit: &mut Emit|
     -> Result<(), SessionError> {
        let seq = *pending_base + pending.len() as u64;
        let mut frame = frame;
        for (k, r) in frame.records.iter_mut().enumerate() {
            let st = &mut stations[usize::from(r.station)];
            if !options.repair_hemisphere {
                r.decision = Some((Decision::Keep, 0));
                continue;
            }
            let repair = st
                .repair
                .get_or_insert_with(|| MirrorRepair::new(options.mirror));
            let fed = repair.feed(frame.t_s, &r.pose.translation, &r.pose.rotation);
            let chain = repair.chain();
            if let Some((n, d)) = fed.held {
                for _ in 0..n {
                    if let Some((fseq, idx)) = st.held.pop_front()
                        && let Some(f) = fseq
                            .checked_sub(*pending_base)
                            .and_then(|i| pending.get_mut(usize::try_from(i).ok()?))
                    {
                        f.records[idx].decision = Some((d, chain));
                    }
                }
            }
            match fed.current {
                Some(d) => r.decision = Some((d, chain)),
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
                    let chain = repair.chain();
                    for (fseq, idx) in st.held.drain(..) {
                        if let Some(f) = fseq
                            .checked_sub(*pending_base)
                            .and_then(|i| pending.get_mut(usize::try_from(i).ok()?))
                        {
                            f.records[idx].decision = Some((d, chain));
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
            emit.emit(&mut done, writer)?;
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
                // Fewer fields than the header names, on a last line without its
                // line end: the file was cut short inside this row.
                let short = fields.len() < names.len();
                let err = SessionError::invalid(input, line, e.column.clone(), e.problem);
                let cut = short && src.last_was_cut();
                if !options.skip_bad_rows {
                    if cut {
                        return Err(ImportError::CutShort { source: err });
                    }
                    return Err(err.into());
                }
                let reason = if cut {
                    cut_last_line = Some(line);
                    "the last line, cut short".to_owned()
                } else {
                    reason_of(&err, &e.column)
                };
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
        for &s in &reader.missing {
            stations[usize::from(s)].stats.missing += 1;
        }
        if recs.is_empty() && !reader.missing.is_empty() {
            // No receiver was seen in this row: no frame, but a wide row without a
            // frame column still takes its frame number.
            if !long && plan.frame.is_none() {
                next_frame += 1;
            }
            continue;
        }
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
                        plan.time_column()
                            .map_or_else(|| "time".to_owned(), |t| reader_name(&plan, t)),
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
                    &mut emit,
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
            &mut emit,
        )?;
    }
    // Whatever is still held stays on its station's current side.
    for st in &mut stations {
        if let Some(repair) = st.repair.as_mut()
            && let Some((_, d)) = repair.release()
        {
            let chain = repair.chain();
            for (fseq, idx) in st.held.drain(..) {
                if let Some(f) = fseq
                    .checked_sub(pending_base)
                    .and_then(|i| pending.get_mut(usize::try_from(i).ok()?))
                {
                    f.records[idx].decision = Some((d, chain));
                }
            }
        }
    }
    for mut f in pending.drain(..) {
        emit.emit(&mut f, &mut writer)?;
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
        emit.counts(k, &mut stats.mirror);
        // `k` indexes 0..=16.
        #[allow(clippy::cast_possible_truncation)]
        per_station.insert(k as Station, stats);
    }
    let duration_s = last_frame.map_or(0.0, |(_, t, _)| t - t0.unwrap_or(t));
    let report = ImportReport {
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
        hemisphere: options.hemisphere.or(layout.and_then(|l| l.hemisphere)),
        cut_last_line,
        tools,
        sides: Vec::new(),
    };
    Ok((report, emit.evidence))
}

/// What a reader of another format (matrix blocks, PLUS) made of a file: records in
/// the layout's columns, each with the line of the file it came from.
pub(super) struct Made {
    pub(super) layout: Layout,
    pub(super) records: Vec<(u64, String)>,
    /// Parts of the file skipped as bad (with `--skip-bad-rows`).
    pub(super) skipped: BTreeMap<String, SkippedRows>,
    /// The receivers' names in the file and the stations they became.
    pub(super) tools: Vec<(Station, String)>,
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
