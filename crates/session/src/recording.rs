//! Recording CSVs (`stylus_pivot.csv`, `reference.csv`, `grasp.csv`,
//! `trials/*.csv`): long format, one row per station per frame (FORMATS.md).

use crate::error::{Problem, SessionError, Warning};
use crate::sink::Sink;
use crate::table::{self, CutLine, Row, Schema};
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, MAX_STATION, Sample, Station, StationMap};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The header a [`RecordingWriter`] writes: FORMATS.md's columns, then `flags`.
pub const RECORDING_HEADER: &str =
    "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags";

pub(crate) const SAMPLE_COLUMNS: [&str; 9] = [
    "frame",
    "t_s",
    "station",
    "x_mm",
    "y_mm",
    "z_mm",
    "azimuth_deg",
    "elevation_deg",
    "roll_deg",
];

pub(crate) const PRECISE_COLUMNS: &[&str] = &[
    "x_mm",
    "y_mm",
    "z_mm",
    "azimuth_deg",
    "elevation_deg",
    "roll_deg",
];

const SCHEMA: Schema = Schema {
    required: &SAMPLE_COLUMNS,
    optional: &["flags"],
    precise: PRECISE_COLUMNS,
};

/// What a reader got, its warnings, and where a dropped cut line began (byte offset).
pub(crate) type Read<T> = (T, Vec<Warning>, Option<u64>);

/// The ordering rules every long-format file obeys: frame numbers never go
/// back, the rows of one frame are adjacent and share its `t_s`, and time
/// never goes back from one frame to the next.
#[derive(Default)]
pub(crate) struct Order {
    last: Option<(u64, f64, u64)>,
}

impl Order {
    /// Checks a row; `Ok(true)` when it starts a new frame.
    pub fn check(
        &mut self,
        path: &Path,
        line: u64,
        frame: u64,
        t_s: f64,
    ) -> Result<bool, SessionError> {
        let Some((last_frame, last_t_s, last_line)) = self.last else {
            self.last = Some((frame, t_s, line));
            return Ok(true);
        };
        if frame == last_frame {
            // Compared exactly: the rows of one frame are written from one value.
            #[allow(clippy::float_cmp)]
            if t_s != last_t_s {
                return Err(SessionError::invalid(
                    path,
                    line,
                    "t_s",
                    Problem::TimeMismatch {
                        frame,
                        t_s,
                        frame_t_s: last_t_s,
                    },
                ));
            }
            self.last = Some((frame, t_s, line));
            return Ok(false);
        }
        if frame < last_frame {
            return Err(SessionError::invalid(
                path,
                line,
                "frame",
                Problem::FrameBackwards {
                    frame,
                    previous: last_frame,
                    previous_line: last_line,
                },
            ));
        }
        if t_s < last_t_s {
            return Err(SessionError::invalid(
                path,
                line,
                "t_s",
                Problem::TimeBackwards {
                    frame,
                    t_s,
                    previous: last_t_s,
                },
            ));
        }
        self.last = Some((frame, t_s, line));
        Ok(true)
    }

    /// The frame of the last accepted row.
    pub fn frame(&self) -> Option<u64> {
        self.last.map(|(f, _, _)| f)
    }
}

/// Collects checked rows into frames, dropping (and counting) stations the
/// station map does not know.
pub(crate) struct FrameCollector<'a> {
    path: &'a Path,
    stations: Option<&'a StationMap>,
    order: Order,
    /// Stations seen in the current frame, mapped or not (bit `s`).
    seen: u32,
    current: Option<Frame>,
    unmapped: BTreeMap<Station, (u64, u64)>,
}

impl<'a> FrameCollector<'a> {
    pub fn new(path: &'a Path, stations: Option<&'a StationMap>) -> Self {
        Self {
            path,
            stations,
            order: Order::default(),
            seen: 0,
            current: None,
            unmapped: BTreeMap::new(),
        }
    }

    /// Whether the next row of `frame` would continue the current frame.
    pub fn continues(&self, frame: u64) -> bool {
        self.order.frame() == Some(frame)
    }

    /// Adds one row; returns the previous frame when this row starts a new one.
    pub fn push(&mut self, line: u64, sample: Sample) -> Result<Option<Frame>, SessionError> {
        let new_frame = self
            .order
            .check(self.path, line, sample.frame, sample.t_s)?;
        let mut done = None;
        if new_frame {
            done = self.take();
            // Room for as many stations as the frame before: one allocation per frame.
            let stations = self.seen.count_ones().max(1) as usize;
            self.seen = 0;
            self.current = Some(Frame {
                frame: sample.frame,
                t_s: sample.t_s,
                samples: Vec::with_capacity(stations),
            });
        }
        let bit = 1u32 << sample.station;
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                self.path,
                line,
                "station",
                Problem::DuplicateStation {
                    station: sample.station,
                    frame: sample.frame,
                },
            ));
        }
        self.seen |= bit;
        let mapped = self
            .stations
            .is_none_or(|map| map.segment(sample.station).is_some());
        if mapped {
            if let Some(frame) = self.current.as_mut() {
                frame.insert(sample.station, sample.pose, sample.flag);
            }
        } else {
            let entry = self.unmapped.entry(sample.station).or_insert((line, 0));
            entry.1 += 1;
        }
        Ok(done)
    }

    /// The frame being collected, if it holds any sample.
    pub fn take(&mut self) -> Option<Frame> {
        self.current.take().filter(|f| !f.samples.is_empty())
    }

    /// Warnings about the unmapped stations seen.
    pub fn warnings(&self) -> Vec<Warning> {
        self.unmapped
            .iter()
            .map(|(&station, &(first_line, rows))| Warning::UnmappedStation {
                path: self.path.to_owned(),
                station,
                first_line,
                rows,
            })
            .collect()
    }
}

/// Parses the nine sample columns, starting at required column `first`.
pub(crate) fn parse_sample(row: &Row<'_>, first: usize) -> Result<Sample, SessionError> {
    let frame = row.u64(first)?;
    let t_s = row.f64(first + 1)?;
    let station = row.station(first + 2)?;
    let x = row.f64(first + 3)?;
    let y = row.f64(first + 4)?;
    let z = row.f64(first + 5)?;
    let az = row.angle_deg(first + 6)?;
    let el = row.angle_deg(first + 7)?;
    let roll = row.angle_deg(first + 8)?;
    let flag = row.flag(0)?;
    Ok(Sample {
        frame,
        t_s,
        station,
        pose: Pose::from_liberty(Vector3::new(x, y, z), Euler::from_deg(az, el, roll)),
        flag,
    })
}

fn read_recording_bytes(
    path: &Path,
    data: &[u8],
    stations: Option<&StationMap>,
    cut: CutLine,
) -> Result<Read<Vec<Frame>>, SessionError> {
    // Rows of ~90 bytes, ~5 stations a frame: a good first guess.
    let mut frames = Vec::with_capacity(data.len() / 450);
    let mut collector = FrameCollector::new(path, stations);
    let dropped = table::for_each_row(path, data, &SCHEMA, cut, |row| {
        let sample = parse_sample(row, 0)?;
        if let Some(done) = collector.push(row.line, sample)? {
            frames.push(done);
        }
        Ok(())
    })?;
    frames.extend(collector.take());
    let mut warnings = collector.warnings();
    if let Some((line, _)) = dropped {
        warnings.push(Warning::DroppedCutLine {
            path: path.to_owned(),
            line,
        });
    }
    Ok((frames, warnings, dropped.map(|(_, byte)| byte)))
}

/// Reads a recording CSV into frames.
///
/// With a station map, rows of stations it does not map are ignored with a
/// [`Warning::UnmappedStation`]; with `None` every station is kept. A station
/// missing from a frame stays missing. Columns are found by header name in any
/// order; unknown columns are ignored; the optional `flags` column fills
/// [`Sample::flag`]. CRLF line ends and a UTF-8 byte-order mark are accepted.
///
/// ```
/// # let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("grasp.csv");
/// std::fs::write(&path, "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg\n\
///     7,0.000000,1,1.0,2.0,3.0,0.0,0.0,0.0\n\
///     9,0.008333,1,1.0,2.0,3.0,0.0,0.0,0.0\n").unwrap();
/// let (frames, warnings) = phalanx_session::read_recording(&path, None).unwrap();
/// assert_eq!(frames.len(), 2);
/// assert_eq!(frames[1].frame, 9);
/// assert!(warnings.is_empty());
/// ```
pub fn read_recording(
    path: &Path,
    stations: Option<&StationMap>,
) -> Result<(Vec<Frame>, Vec<Warning>), SessionError> {
    table::with_bytes(path, |data| {
        let (frames, warnings, _) = read_recording_bytes(path, data, stations, CutLine::Check)?;
        Ok((frames, warnings))
    })
}

/// Reads the unfinished recording a [`RecordingWriter`] left at `partial`
/// (`<name>.partial`) when it was dropped without [`RecordingWriter::finish`]:
/// every complete row, with a cut last line dropped (and reported as
/// [`Warning::DroppedCutLine`]).
pub fn read_partial_recording(
    partial: &Path,
    stations: Option<&StationMap>,
) -> Result<(Vec<Frame>, Vec<Warning>), SessionError> {
    let data = table::read_bytes(partial)?;
    let (frames, warnings, _) = read_recording_bytes(partial, &data, stations, CutLine::Drop)?;
    Ok((frames, warnings))
}

/// Completes an interrupted recording: reads `<path>.partial`, cuts off a line
/// the interruption left unfinished, and renames it to `path`. Returns the
/// frames it holds (every station) and the warnings.
///
/// Until this is done, a session folder treats the `.partial` as not there:
/// [`crate::read_capture`] reports it as [`Warning::UnfinishedRecording`], and
/// if the finished file is missing, the [`SessionError::MissingFile`] error names
/// the partial.
pub fn recover_recording(path: &Path) -> Result<(Vec<Frame>, Vec<Warning>), SessionError> {
    let partial = crate::sink::partial_path(path);
    let data = table::read_bytes(&partial)?;
    let (frames, warnings, cut_at) = read_recording_bytes(&partial, &data, None, CutLine::Drop)?;
    crate::sink::promote(&partial, path, cut_at)?;
    Ok((frames, warnings))
}

/// Appends one sample row to `buf`.
pub(crate) fn format_sample(buf: &mut String, frame: u64, t_s: f64, sample: &Sample) {
    let p = &sample.pose.translation;
    let [az, el, roll] = sample.pose.euler().to_deg();
    // Writing to a String cannot fail.
    let _ = write!(
        buf,
        "{frame},{t_s:.6},{},{:.6},{:.6},{:.6},{az:.6},{el:.6},{roll:.6},",
        sample.station, p.x, p.y, p.z
    );
    if let Some(flag) = sample.flag {
        buf.push(flag);
    }
}

/// Checks that a sample can be written so that the readers accept it back.
pub(crate) fn check_writable(
    path: &Path,
    line: u64,
    t_s: f64,
    sample: &Sample,
) -> Result<(), SessionError> {
    let bad = |field: &str, problem| Err(SessionError::invalid(path, line, field, problem));
    if !(1..=MAX_STATION).contains(&sample.station) {
        return bad(
            "station",
            Problem::StationOutOfRange {
                text: sample.station.to_string(),
            },
        );
    }
    if !t_s.is_finite() {
        return bad(
            "t_s",
            Problem::NotFinite {
                text: t_s.to_string(),
            },
        );
    }
    let p = &sample.pose.translation;
    for (name, v) in [("x_mm", p.x), ("y_mm", p.y), ("z_mm", p.z)] {
        if !v.is_finite() {
            return bad(
                name,
                Problem::NotFinite {
                    text: v.to_string(),
                },
            );
        }
    }
    if sample.pose.rotation.matrix().iter().any(|v| !v.is_finite()) {
        return bad(
            "azimuth_deg",
            Problem::NotFinite {
                text: "NaN".to_owned(),
            },
        );
    }
    if let Some(flag) = sample.flag
        && !table::is_flag_letter(flag)
    {
        return bad(
            "flags",
            Problem::BadFlag {
                text: flag.to_string(),
                letter: flag,
            },
        );
    }
    Ok(())
}

/// Streams a recording to disk as it is captured.
///
/// [`RecordingWriter::create`] writes the header to `<name>.partial`; every
/// [`write_sample`](Self::write_sample) or [`write_frame`](Self::write_frame)
/// appends and flushes, so a crash keeps every row handed to the writer;
/// [`finish`](Self::finish) syncs and renames the file into place. Dropped
/// without `finish`, the `.partial` file stays on disk, readable by
/// [`read_partial_recording`] and completed by [`recover_recording`].
///
/// The writer refuses rows the readers would refuse (frames going back, a
/// station twice in a frame, non-finite numbers), so what it writes reads back.
///
/// ```
/// use phalanx_core::pose::Pose;
/// use phalanx_core::sample::Frame;
/// # let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("grasp.csv");
/// let mut writer = phalanx_session::RecordingWriter::create(&path).unwrap();
/// let mut frame = Frame::new(0, 0.0);
/// frame.insert(1, Pose::identity(), None);
/// writer.write_frame(&frame).unwrap();
/// writer.finish().unwrap();
/// let (frames, _) = phalanx_session::read_recording(&path, None).unwrap();
/// assert_eq!(frames, vec![frame]);
/// ```
pub struct RecordingWriter {
    sink: Sink,
    order: Order,
    seen: u32,
    buf: String,
    distortion: bool,
}

/// The header of a [`RecordingWriter::create_with_distortion`]: the recording
/// columns, `flags`, then `distortion` (FORMATS.md: the Liberty's output item 11).
pub const RECORDING_HEADER_WITH_DISTORTION: &str =
    "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags,distortion";

impl RecordingWriter {
    /// Starts writing the recording that will be `path` once finished.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, RECORDING_HEADER)?,
            order: Order::default(),
            seen: 0,
            buf: String::with_capacity(128),
            distortion: false,
        })
    }

    /// The same, with a `distortion` column after `flags`, filled by
    /// [`write_sample_with_distortion`](Self::write_sample_with_distortion).
    pub fn create_with_distortion(path: &Path) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, RECORDING_HEADER_WITH_DISTORTION)?,
            order: Order::default(),
            seen: 0,
            buf: String::with_capacity(128),
            distortion: true,
        })
    }

    /// The file being written until [`finish`](Self::finish).
    pub fn partial_path(&self) -> &Path {
        self.sink.partial()
    }

    fn row(
        &mut self,
        frame: u64,
        t_s: f64,
        sample: &Sample,
        distortion: Option<u8>,
    ) -> Result<(), SessionError> {
        let line = self.sink.next_line;
        check_writable(self.sink.partial(), line, t_s, sample)?;
        let new_frame = self.order.check(self.sink.partial(), line, frame, t_s)?;
        if new_frame {
            self.seen = 0;
        }
        let bit = 1u32 << sample.station;
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                self.sink.partial(),
                line,
                "station",
                Problem::DuplicateStation {
                    station: sample.station,
                    frame,
                },
            ));
        }
        self.seen |= bit;
        self.buf.clear();
        format_sample(&mut self.buf, frame, t_s, sample);
        if self.distortion {
            self.buf.push(',');
            if let Some(d) = distortion {
                let _ = write!(self.buf, "{d}");
            }
        }
        self.sink.write_line(&self.buf)
    }

    /// Appends one sample (its own `frame` and `t_s`) and flushes.
    pub fn write_sample(&mut self, sample: &Sample) -> Result<(), SessionError> {
        self.row(sample.frame, sample.t_s, sample, None)?;
        self.sink.flush()
    }

    /// Appends one sample with the unit's distortion level (0-2; `None`: not
    /// reported, an empty field) and flushes.
    pub fn write_sample_with_distortion(
        &mut self,
        sample: &Sample,
        distortion: Option<u8>,
    ) -> Result<(), SessionError> {
        self.row(sample.frame, sample.t_s, sample, distortion)?;
        self.sink.flush()
    }

    /// Appends every sample of a frame (under the frame's `frame` and `t_s`) and flushes.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), SessionError> {
        for sample in &frame.samples {
            self.row(frame.frame, frame.t_s, sample, None)?;
        }
        self.sink.flush()
    }

    /// Syncs the file and renames it into place; returns its final path.
    pub fn finish(self) -> Result<PathBuf, SessionError> {
        self.sink.finish()
    }
}

/// Writes a whole recording (through a [`RecordingWriter`], so it appears
/// under `path` only once complete).
pub fn write_recording(path: &Path, frames: &[Frame]) -> Result<(), SessionError> {
    let mut writer = RecordingWriter::create(path)?;
    for frame in frames {
        writer.write_frame(frame)?;
    }
    writer.finish().map(|_| ())
}
