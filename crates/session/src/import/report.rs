//! What an import found and did: its report, the rows it skipped and why.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::*;

pub(super) fn hint_note(hint: Option<&str>) -> String {
    hint.map_or_else(String::new, |h| format!(" ({h})"))
}

pub(super) fn skipped_note(skipped: u64) -> String {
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
    /// The hemisphere zenith the layout (or the options) state, if any.
    pub hemisphere: Option<[f64; 3]>,
    /// The last line, cut short (the file ended inside it) and skipped.
    pub cut_last_line: Option<u64>,
    /// The receivers' names in the file and the stations they became (PLUS).
    pub tools: Vec<(Station, String)>,
    /// The side of every receiver's continuous run and what decided it (METHODS §13).
    pub sides: Vec<phalanx_core::hemisphere::SideVerdict>,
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

    /// Samples whose hemisphere side nothing decides, left as the device reported them
    /// and flagged `h`, over all stations.
    pub fn ambiguous(&self) -> u64 {
        self.stations.values().map(|s| s.mirror.ambiguous).sum()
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
            if s.missing > 0 {
                write!(f, "; {} rows without it (not seen)", s.missing)?;
            }
            let m = &s.mirror;
            if m.ambiguous > 0 {
                write!(
                    f,
                    "; hemisphere: {} samples of ambiguous side left as reported (flag {})",
                    m.ambiguous,
                    phalanx_core::hemisphere::AMBIGUOUS_FLAG
                )?;
            }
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
            } else if m.ambiguous == 0 {
                write!(f, "; hemisphere mirrors: none")?;
            }
            writeln!(f)?;
        }
        for (station, name) in &self.tools {
            writeln!(f, "  station {station}: {name}")?;
        }
        if let Some(line) = self.cut_last_line {
            writeln!(
                f,
                "  the last line ({line}) is cut short (the file ends inside it): skipped"
            )?;
        }
        for v in self.sides.iter().filter(|v| v.tally.crossings > 0) {
            writeln!(f, "  hemisphere side: {v}")?;
        }
        if self.ambiguous() > 0 {
            writeln!(
                f,
                "  WARNING: the hemisphere side of {} samples is ambiguous: they are left as the device reported them (flag {}), and `phalanx joint` and `model build` refuse them; state the hemisphere the device was set to (the layout's \"hemisphere\", or repair-hemisphere --hemisphere) if the receivers worked inside it",
                self.ambiguous(),
                phalanx_core::hemisphere::AMBIGUOUS_FLAG
            )?;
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
