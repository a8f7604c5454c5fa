//! `landmarks.csv`: the recording schema with a leading `label` column; the rows
//! of one label are the frames captured while the stylus tip rested on it.

use crate::error::{Problem, SessionError, Warning};
use crate::recording::{
    FastRow, FrameCollector, Order, PRECISE_COLUMNS, Read, SAMPLE_COLUMNS, check_writable,
    format_sample, parse_sample,
};
use crate::sink::Sink;
use crate::table::{self, CutLine, Header, Records, RowSplitter, Schema};
use phalanx_core::capture::LandmarkRecording;
use phalanx_core::sample::{Frame, Sample, StationMap};
use std::path::{Path, PathBuf};

/// The header a [`LandmarksWriter`] writes.
pub const LANDMARKS_HEADER: &str =
    "label,frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags";

const REQUIRED: [&str; 10] = crate::recording::joined(["label"], SAMPLE_COLUMNS);

const SCHEMA: Schema = Schema {
    required: &REQUIRED,
    optional: &["flags"],
    precise: PRECISE_COLUMNS,
};

fn read_landmarks_bytes(
    path: &Path,
    data: &[u8],
    stations: Option<&StationMap>,
    cut: CutLine,
) -> Result<Read<Vec<LandmarkRecording>>, SessionError> {
    read_landmarks_with(path, data, stations, cut, true)
}

/// The landmarks of `data`; with `fast`, a plain row (a label of ASCII letters, digits,
/// `_` or `-` in the first column, then what [`FastRow`] reads) is parsed in one pass
/// in place, anything else through the checked path, so that either way a row gives the
/// same sample or the same error (tested against `fast = false`).
fn read_landmarks_with(
    path: &Path,
    data: &[u8],
    stations: Option<&StationMap>,
    cut: CutLine,
    fast: bool,
) -> Result<Read<Vec<LandmarkRecording>>, SessionError> {
    let mut out: Vec<LandmarkRecording> = Vec::new();
    // The line each label's rows began on, to name it if it comes back.
    let mut first_lines: Vec<u64> = Vec::new();
    let mut collector = FrameCollector::new(path, stations);
    let label_error = |line: u64, problem: Problem| {
        SessionError::invalid(path, line, SCHEMA.required[0], problem)
    };
    let mut on_row = |line: u64, label: &str, sample: Sample| -> Result<(), SessionError> {
        if label.is_empty() {
            return Err(label_error(line, Problem::EmptyLabel));
        }
        let same_label = out.last().is_some_and(|l| l.label == label);
        if !same_label {
            if collector.continues(sample.frame)
                && let Some(current) = out.last()
            {
                return Err(label_error(
                    line,
                    Problem::LabelSplitsFrame {
                        frame: sample.frame,
                        first: current.label.clone(),
                        second: label.to_owned(),
                    },
                ));
            }
            if let Some(i) = out.iter().position(|l| l.label == label) {
                return Err(label_error(
                    line,
                    Problem::LabelRepeated {
                        label: label.to_owned(),
                        first_line: first_lines[i],
                    },
                ));
            }
        }
        if let Some(done) = collector.push(line, sample)?
            && let Some(current) = out.last_mut()
        {
            // The finished frame belongs to the label before this row's.
            current.frames.push(done);
        }
        if !same_label {
            out.push(LandmarkRecording {
                label: label.to_owned(),
                frames: Vec::new(),
            });
            first_lines.push(line);
        }
        Ok(())
    };
    let bom = if data.starts_with(b"\xEF\xBB\xBF") {
        3
    } else {
        0
    };
    let data = &data[bom..];
    // Checked once for the whole file: every field is text from here on.
    let text = table::check_utf8(data, 1)
        .map_err(|at| table::utf8_error(path, at, &table::first_line_names(data)))?;
    let mut records = Records::new(data, 1);
    let Some(head) = records.next() else {
        return Err(SessionError::invalid(path, 1, "header", Problem::Empty));
    };
    let header = Header::parse(path, head.line, &text[head.start..head.end], &SCHEMA)?;
    // The fast path takes the label from the first column only.
    let fast = (fast && header.cols[0] == 0).then(|| FastRow::new(&header, 1));
    let mut rows = RowSplitter::new(path, &SCHEMA, &header);
    let mut dropped = None;
    loop {
        let at = records.position();
        if let Some(fast) = &fast
            && let Some(label) = plain_label(data, at)
            && let Some((sample, after)) = fast.sample_line(data, at)
        {
            let line = records.line;
            records.skip_line(after);
            // A plain label is ASCII, so text at the same bytes.
            on_row(line, &text[at..at + label], sample)?;
            continue;
        }
        let Some(record) = records.next() else {
            break;
        };
        if record.is_cut() && cut == CutLine::Drop {
            dropped = Some((record.line, (record.start + bom) as u64));
            break;
        }
        rows.with_row(text, &record, record.line, |row| {
            let sample = parse_sample(row, 1);
            let label = row.text(0);
            if label.is_empty() {
                return Err(row.error(0, Problem::EmptyLabel));
            }
            on_row(row.line, label, sample?)
        })?;
    }
    if let (Some(done), Some(current)) = (collector.take(), out.last_mut()) {
        current.frames.push(done);
    }
    let mut warnings = collector.warnings();
    if let Some((line, _)) = dropped {
        warnings.push(Warning::DroppedCutLine {
            path: path.to_owned(),
            line,
        });
    }
    Ok((out, warnings, dropped.map(|(_, byte)| byte)))
}

/// The length of the plain label (ASCII letters, digits, `_`, `-`; at least one) that
/// starts at `data[at]` and ends at a `,`; `None` for anything else.
fn plain_label(data: &[u8], at: usize) -> Option<usize> {
    let rest = data.get(at..)?;
    let len = rest
        .iter()
        .position(|&c| !(c.is_ascii_alphanumeric() || c == b'_' || c == b'-'))?;
    (len > 0 && rest[len] == b',').then_some(len)
}

/// Reads `landmarks.csv`: one [`LandmarkRecording`] per label, in file order.
///
/// Frame numbers increase across the whole file (device time runs on across
/// the labels); the rows of one label are contiguous and one frame never
/// carries two labels. Stations and columns are treated as by
/// [`crate::read_recording`].
pub fn read_landmarks(
    path: &Path,
    stations: Option<&StationMap>,
) -> Result<(Vec<LandmarkRecording>, Vec<Warning>), SessionError> {
    table::with_bytes(path, |data| {
        let (landmarks, warnings, _) = read_landmarks_bytes(path, data, stations, CutLine::Check)?;
        Ok((landmarks, warnings))
    })
}

/// Reads the unfinished `landmarks.csv` a [`LandmarksWriter`] left at `partial`
/// (`<name>.partial`), like [`crate::read_partial_recording`]: every complete
/// row, a cut last line dropped and reported.
pub fn read_partial_landmarks(
    partial: &Path,
    stations: Option<&StationMap>,
) -> Result<(Vec<LandmarkRecording>, Vec<Warning>), SessionError> {
    let data = table::read_bytes(partial)?;
    let (landmarks, warnings, _) = read_landmarks_bytes(partial, &data, stations, CutLine::Drop)?;
    Ok((landmarks, warnings))
}

/// Completes an interrupted `landmarks.csv` from `<path>.partial`, like
/// [`crate::recover_recording`].
pub fn recover_landmarks(
    path: &Path,
) -> Result<(Vec<LandmarkRecording>, Vec<Warning>), SessionError> {
    let partial = crate::sink::partial_path(path);
    let data = table::read_bytes(&partial)?;
    let (landmarks, warnings, cut_at) = read_landmarks_bytes(&partial, &data, None, CutLine::Drop)?;
    crate::sink::promote(&partial, path, cut_at)?;
    Ok((landmarks, warnings))
}

/// Streams `landmarks.csv` to disk, label by label, like
/// [`crate::RecordingWriter`]: rows go to `<name>.partial`, flushed per frame,
/// renamed into place by [`finish`](Self::finish).
pub struct LandmarksWriter {
    sink: Sink,
    order: Order,
    seen: u32,
    labels: Vec<(String, u64)>,
    buf: String,
}

impl LandmarksWriter {
    /// Starts writing the file that will be `path` once finished.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, LANDMARKS_HEADER)?,
            order: Order::default(),
            seen: 0,
            labels: Vec::new(),
            buf: String::with_capacity(128),
        })
    }

    /// The file being written until [`finish`](Self::finish).
    pub fn partial_path(&self) -> &Path {
        self.sink.partial()
    }

    fn row(
        &mut self,
        label: &str,
        frame: u64,
        t_s: f64,
        sample: &Sample,
    ) -> Result<(), SessionError> {
        let line = self.sink.next_line;
        let partial = self.sink.partial();
        let bad = |problem| SessionError::invalid(partial, line, "label", problem);
        if label.is_empty() {
            return Err(bad(Problem::EmptyLabel));
        }
        if label.contains([',', '"', '\n', '\r']) || label.trim() != label {
            return Err(bad(Problem::BadLabel {
                text: label.to_owned(),
            }));
        }
        let new_label = self.labels.last().is_none_or(|(l, _)| l != label);
        if new_label {
            if self.order.frame() == Some(frame)
                && let Some((first, _)) = self.labels.last()
            {
                return Err(bad(Problem::LabelSplitsFrame {
                    frame,
                    first: first.clone(),
                    second: label.to_owned(),
                }));
            }
            if let Some((_, first_line)) = self.labels.iter().find(|(l, _)| l == label) {
                return Err(bad(Problem::LabelRepeated {
                    label: label.to_owned(),
                    first_line: *first_line,
                }));
            }
        }
        check_writable(partial, line, t_s, sample)?;
        if self.order.check(partial, line, frame, t_s)? {
            self.seen = 0;
        }
        let bit = 1u32 << sample.station;
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                partial,
                line,
                "station",
                Problem::DuplicateStation {
                    station: sample.station,
                    frame,
                },
            ));
        }
        self.seen |= bit;
        if new_label {
            self.labels.push((label.to_owned(), line));
        }
        self.buf.clear();
        self.buf.push_str(label);
        self.buf.push(',');
        format_sample(&mut self.buf, frame, t_s, sample);
        self.sink.write_line(&self.buf)
    }

    /// Appends one sample of a landmark and flushes.
    pub fn write_sample(&mut self, label: &str, sample: &Sample) -> Result<(), SessionError> {
        self.row(label, sample.frame, sample.t_s, sample)?;
        self.sink.flush()
    }

    /// Appends a frame captured on a landmark and flushes.
    pub fn write_frame(&mut self, label: &str, frame: &Frame) -> Result<(), SessionError> {
        for sample in &frame.samples {
            self.row(label, frame.frame, frame.t_s, sample)?;
        }
        self.sink.flush()
    }

    /// Syncs the file and renames it into place; returns its final path.
    pub fn finish(self) -> Result<PathBuf, SessionError> {
        self.sink.finish()
    }
}

/// Writes a whole `landmarks.csv` (through a [`LandmarksWriter`]).
pub fn write_landmarks(path: &Path, landmarks: &[LandmarkRecording]) -> Result<(), SessionError> {
    let mut writer = LandmarksWriter::create(path)?;
    for landmark in landmarks {
        for frame in &landmark.frames {
            writer.write_frame(&landmark.label, frame)?;
        }
    }
    writer.finish().map(|_| ())
}

#[cfg(test)]
mod tests {
    // Tests fail by panicking.
    #![allow(clippy::unwrap_used)]

    use super::*;
    use phalanx_core::sample::Segment;

    type Outcome = Result<Read<Vec<LandmarkRecording>>, String>;

    fn both(data: &[u8], stations: Option<&StationMap>, cut: CutLine) -> (Outcome, Outcome) {
        let path = Path::new("landmarks.csv");
        let read =
            |fast| read_landmarks_with(path, data, stations, cut, fast).map_err(|e| e.to_string());
        (read(true), read(false))
    }

    const ROW: &str = "1,0.000000,3,1.250000,-2.500000,30.125000,10.000000,-20.000000,170.000000,";

    /// A file of `labels`' rows (four frames of stations 1 and 3 each), line ends `end`.
    fn file(labels: &[&str], end: &str, flags: &str) -> String {
        let mut text = format!("{LANDMARKS_HEADER}{end}");
        let mut frame = 0;
        for label in labels {
            for _ in 0..4 {
                for station in [1, 3] {
                    let row = ROW.replacen("1,", &format!("{frame},"), 1).replacen(
                        ",3,",
                        &format!(",{station},"),
                        1,
                    );
                    let t = format!("{:.6}", f64::from(frame) / 240.0);
                    let row = row.replacen("0.000000", &t, 1);
                    text += &[label, ",", &row, flags, end].concat();
                }
                frame += 1;
            }
        }
        text
    }

    #[test]
    fn the_fast_path_reads_what_the_checked_path_reads() {
        let map = StationMap::new([(Segment::Dorsum, 1)]).unwrap();
        let mut cases: Vec<String> = Vec::new();
        for end in ["\n", "\r\n"] {
            for flags in ["", "u", "m"] {
                cases.push(file(&["mp", "pip", "dip", "tip"], end, flags));
                cases.push(file(&["mp", "mp_2", "a-b"], end, flags));
                // Labels the fast path leaves to the checked one.
                cases.push(file(&["\"mp\"", " pip", "dïp", "t p"], end, flags));
                // Refusals: an empty label, a label that comes back, a bad number.
                cases.push(file(&["mp", "", "pip"], end, flags));
                cases.push(file(&["mp", "pip", "mp"], end, flags));
                cases.push(file(&["mp"], end, flags).replacen("1.250000", "1.2x", 1));
            }
        }
        // A BOM, a cut last line, a label splitting a frame.
        cases.push(format!("\u{feff}{}", file(&["mp", "pip"], "\n", "")));
        let cut = file(&["mp", "pip"], "\n", "");
        cases.push(cut[..cut.len() - 8].to_owned());
        let split = file(&["mp", "pip"], "\n", "");
        let mut lines: Vec<String> = split.lines().map(str::to_owned).collect();
        lines[8] = lines[8].replacen("mp,", "pip,", 1);
        cases.push(lines.join("\n") + "\n");
        let mut checked = 0;
        for case in &cases {
            for stations in [None, Some(&map)] {
                for cut in [CutLine::Check, CutLine::Drop] {
                    let (fast, slow) = both(case.as_bytes(), stations, cut);
                    assert_eq!(fast, slow, "{case}");
                    checked += usize::from(fast.is_ok());
                }
            }
        }
        // Both kinds of outcome are covered.
        assert!(checked > 20 && checked < cases.len() * 4, "{checked}");
    }

    #[test]
    fn a_plain_row_takes_the_fast_path() {
        let header = Header::parse(Path::new("l.csv"), 1, LANDMARKS_HEADER, &SCHEMA).unwrap();
        let row = format!("pip,{ROW}u\n");
        assert_eq!(plain_label(row.as_bytes(), 0), Some(3));
        let (sample, after) = FastRow::new(&header, 1)
            .sample_line(row.as_bytes(), 0)
            .unwrap();
        assert_eq!(
            (sample.frame, sample.station, sample.flag),
            (1, 3, Some('u'))
        );
        assert_eq!(after, row.len());
        for label in ["", "\"pip\"", " pip", "dïp"] {
            assert_eq!(
                plain_label(format!("{label},1").as_bytes(), 0),
                None,
                "{label}"
            );
        }
    }
}
