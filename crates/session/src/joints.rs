//! `joints.csv`: joint positions per frame, written by `fk`, `ik` and the
//! simulator's `truth/<recording>.joints.csv`.

use crate::error::{Problem, SessionError};
use crate::recording::Order;
use crate::sink::Sink;
use crate::table::{self, CutLine, Schema};
use phalanx_core::capture::JointSample;
use phalanx_core::math::Point3;
use phalanx_core::sample::Joint;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The header of `joints.csv`.
pub const JOINTS_HEADER: &str = "frame,t_s,joint,x_mm,y_mm,z_mm";

const SCHEMA: Schema = Schema {
    required: &["frame", "t_s", "joint", "x_mm", "y_mm", "z_mm"],
    optional: &[],
    precise: &["x_mm", "y_mm", "z_mm"],
};

fn joint_bit(joint: Joint) -> u8 {
    match joint {
        Joint::Mp => 1,
        Joint::Pip => 2,
        Joint::Dip => 4,
        Joint::Tip => 8,
    }
}

/// Reads a `joints.csv`: one [`JointSample`] per row, in file order.
///
/// Frames increase, the rows of one frame are adjacent and share its `t_s`,
/// and a joint appears at most once per frame; a joint absent from a frame
/// stays absent.
pub fn read_joints(path: &Path) -> Result<Vec<JointSample>, SessionError> {
    let data = table::read_bytes(path)?;
    let mut out = Vec::with_capacity(data.len() / 50);
    let mut order = Order::default();
    let mut seen = 0u8;
    table::for_each_row(path, &data, &SCHEMA, CutLine::Check, |row| {
        let frame = row.u64(0)?;
        let t_s = row.f64(1)?;
        let name = row.text(2);
        let joint: Joint = name.parse().map_err(|_| {
            row.error(
                2,
                Problem::UnknownJoint {
                    text: name.to_owned(),
                },
            )
        })?;
        let position = Point3::new(row.f64(3)?, row.f64(4)?, row.f64(5)?);
        if order.check(path, row.line, frame, t_s)? {
            seen = 0;
        }
        if seen & joint_bit(joint) != 0 {
            return Err(row.error(
                2,
                Problem::DuplicateJoint {
                    joint: joint.name().to_owned(),
                    frame,
                },
            ));
        }
        seen |= joint_bit(joint);
        out.push(JointSample {
            frame,
            t_s,
            joint,
            position,
        });
        Ok(())
    })?;
    Ok(out)
}

/// Streams a `joints.csv` to disk like [`crate::RecordingWriter`]: rows go to
/// `<name>.partial`, [`finish`](Self::finish) renames it into place.
pub struct JointsWriter {
    sink: Sink,
    order: Order,
    seen: u8,
    buf: String,
}

impl JointsWriter {
    /// Starts writing the file that will be `path` once finished.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, JOINTS_HEADER)?,
            order: Order::default(),
            seen: 0,
            buf: String::with_capacity(80),
        })
    }

    /// The file being written until [`finish`](Self::finish).
    pub fn partial_path(&self) -> &Path {
        self.sink.partial()
    }

    fn row(&mut self, sample: &JointSample) -> Result<(), SessionError> {
        let line = self.sink.next_line;
        let partial = self.sink.partial();
        let p = &sample.position;
        for (name, v) in [
            ("t_s", sample.t_s),
            ("x_mm", p.x),
            ("y_mm", p.y),
            ("z_mm", p.z),
        ] {
            if !v.is_finite() {
                return Err(SessionError::invalid(
                    partial,
                    line,
                    name,
                    Problem::NotFinite {
                        text: v.to_string(),
                    },
                ));
            }
        }
        if self.order.check(partial, line, sample.frame, sample.t_s)? {
            self.seen = 0;
        }
        let bit = joint_bit(sample.joint);
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                partial,
                line,
                "joint",
                Problem::DuplicateJoint {
                    joint: sample.joint.name().to_owned(),
                    frame: sample.frame,
                },
            ));
        }
        self.seen |= bit;
        self.buf.clear();
        // Writing to a String cannot fail.
        let _ = write!(
            self.buf,
            "{},{:.6},{},{:.6},{:.6},{:.6}",
            sample.frame, sample.t_s, sample.joint, p.x, p.y, p.z
        );
        self.sink.write_line(&self.buf)
    }

    /// Appends one joint position and flushes.
    pub fn write_sample(&mut self, sample: &JointSample) -> Result<(), SessionError> {
        self.row(sample)?;
        self.sink.flush()
    }

    /// Appends the joint positions of one frame and flushes once.
    pub fn write_frame(&mut self, samples: &[JointSample]) -> Result<(), SessionError> {
        for sample in samples {
            self.row(sample)?;
        }
        self.sink.flush()
    }

    /// Syncs the file and renames it into place; returns its final path.
    pub fn finish(self) -> Result<PathBuf, SessionError> {
        self.sink.finish()
    }
}

/// Writes a whole `joints.csv` (through a [`JointsWriter`]).
pub fn write_joints(path: &Path, joints: &[JointSample]) -> Result<(), SessionError> {
    let mut writer = JointsWriter::create(path)?;
    // One flush per frame, not per row.
    for chunk in joints.chunk_by(|a, b| a.frame == b.frame) {
        writer.write_frame(chunk)?;
    }
    writer.finish().map(|_| ())
}
