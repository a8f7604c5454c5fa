//! Writing recordings: one row per sample, refused when the readers would refuse it.

use super::*;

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
    pub(super) sink: Sink,
    pub(super) order: Order,
    pub(super) seen: u32,
    pub(super) buf: String,
    pub(super) distortion: bool,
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

    pub(super) fn row(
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
