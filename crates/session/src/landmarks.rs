//! `landmarks.csv`: the recording schema with a leading `label` column; the rows
//! of one label are the frames captured while the stylus tip rested on it.

use crate::error::{Problem, SessionError, Warning};
use crate::recording::{
    FrameCollector, Order, PRECISE_COLUMNS, Read, check_writable, format_sample, parse_sample,
};
use crate::sink::Sink;
use crate::table::{self, CutLine, Schema};
use phalanx_core::capture::LandmarkRecording;
use phalanx_core::sample::{Frame, Sample, StationMap};
use std::path::{Path, PathBuf};

/// The header a [`LandmarksWriter`] writes.
pub const LANDMARKS_HEADER: &str =
    "label,frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags";

const SCHEMA: Schema = Schema {
    required: &[
        "label",
        "frame",
        "t_s",
        "station",
        "x_mm",
        "y_mm",
        "z_mm",
        "azimuth_deg",
        "elevation_deg",
        "roll_deg",
    ],
    optional: &["flags"],
    precise: PRECISE_COLUMNS,
};

fn read_landmarks_bytes(
    path: &Path,
    data: &[u8],
    stations: Option<&StationMap>,
    cut: CutLine,
) -> Result<Read<Vec<LandmarkRecording>>, SessionError> {
    let mut out: Vec<LandmarkRecording> = Vec::new();
    // The line each label's rows began on, to name it if it comes back.
    let mut first_lines: Vec<u64> = Vec::new();
    let mut collector = FrameCollector::new(path, stations);
    let dropped = table::for_each_row(path, data, &SCHEMA, cut, |row| {
        let label = row.text(0);
        if label.is_empty() {
            return Err(row.error(0, Problem::EmptyLabel));
        }
        let sample = parse_sample(row, 1)?;
        let same_label = out.last().is_some_and(|l| l.label == label);
        if !same_label {
            if collector.continues(sample.frame)
                && let Some(current) = out.last()
            {
                return Err(row.error(
                    0,
                    Problem::LabelSplitsFrame {
                        frame: sample.frame,
                        first: current.label.clone(),
                        second: label.to_owned(),
                    },
                ));
            }
            if let Some(i) = out.iter().position(|l| l.label == label) {
                return Err(row.error(
                    0,
                    Problem::LabelRepeated {
                        label: label.to_owned(),
                        first_line: first_lines[i],
                    },
                ));
            }
        }
        if let Some(done) = collector.push(row.line, sample)?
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
            first_lines.push(row.line);
        }
        Ok(())
    })?;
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
