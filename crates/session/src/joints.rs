//! `joints.csv`: joint positions per frame, written by `fk`, `ik` and the
//! simulator's `truth/<recording>.joints.csv`; a hand's `joints.csv` and
//! `angles.csv` streamed row by row (joints named `DIGIT.JOINT`, FORMATS.md).

use crate::error::{Problem, SessionError};
use crate::recording::Order;
use crate::sink::Sink;
use crate::table::{self, CutLine, Schema};
use phalanx_core::capture::JointSample;
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::{HandJointSample, joint_name};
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

/// The bit of a hand joint among a frame's rows: four per digit, in [`Digit::ALL`]'s order.
fn hand_joint_bit(digit: Digit, joint: Joint) -> u32 {
    let d = Digit::ALL.iter().position(|&x| x == digit).unwrap_or(0);
    1u32 << (4 * d + joint_bit(joint).trailing_zeros() as usize)
}

/// A hand file written row by row under its partial name: each row's values
/// checked finite, its frame in order and its `DIGIT.JOINT` new in its frame (an
/// error names the partial file, the line and the field).
struct HandLines {
    sink: Sink,
    order: Order,
    seen: u32,
    buf: String,
}

impl HandLines {
    fn create(path: &Path, header: &str) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, header)?,
            order: Order::default(),
            seen: 0,
            buf: String::with_capacity(80),
        })
    }

    /// Checks one row and writes `frame,t_s,DIGIT.JOINT` and what `rest` appends.
    fn row(
        &mut self,
        (frame, t_s): (u64, f64),
        (digit, joint): (Digit, Joint),
        values: &[(&str, Option<f64>)],
        rest: impl FnOnce(&mut String),
    ) -> Result<(), SessionError> {
        let partial = self.sink.partial();
        let line = self.sink.next_line;
        for &(name, v) in values {
            if let Some(v) = v.filter(|v| !v.is_finite()) {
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
        if self.order.check(partial, line, frame, t_s)? {
            self.seen = 0;
        }
        let bit = hand_joint_bit(digit, joint);
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                partial,
                line,
                "joint",
                Problem::DuplicateJoint {
                    joint: joint_name(digit, joint),
                    frame,
                },
            ));
        }
        self.seen |= bit;
        self.buf.clear();
        // Writing to a String cannot fail.
        let _ = write!(self.buf, "{frame},{t_s:.6},{}", joint_name(digit, joint));
        rest(&mut self.buf);
        self.sink.write_line(&self.buf)
    }
}

/// A hand file streamed to `<name>.partial`, one flush per frame;
/// [`finish`](Self::finish) renames it into place, [`discard`](Self::discard) removes
/// it. `K` says which file: [`HandJointsWriter`] or [`HandAnglesWriter`].
pub struct HandFileWriter<K> {
    lines: HandLines,
    kind: std::marker::PhantomData<K>,
}

/// The kind of [`HandJointsWriter`].
#[derive(Debug)]
pub enum JointsFile {}

/// The kind of [`HandAnglesWriter`].
#[derive(Debug)]
pub enum AnglesFile {}

impl<K> HandFileWriter<K> {
    fn create_with(path: &Path, header: &str) -> Result<Self, SessionError> {
        HandLines::create(path, header).map(|lines| Self {
            lines,
            kind: std::marker::PhantomData,
        })
    }

    /// Syncs the file and renames it into place; returns its final path.
    pub fn finish(self) -> Result<PathBuf, SessionError> {
        self.lines.sink.finish()
    }

    /// Abandons the file: its partial is removed, nothing is written.
    pub fn discard(self) {
        self.lines.sink.discard();
    }
}

/// Streams a hand's `joints.csv` (FORMATS.md: the single digit's schema, joints named
/// `DIGIT.JOINT`) to `<name>.partial`, one flush per frame ([`HandFileWriter`]).
pub type HandJointsWriter = HandFileWriter<JointsFile>;

impl HandJointsWriter {
    /// Starts writing the file that will be `path` once finished.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        Self::create_with(path, JOINTS_HEADER)
    }

    /// Appends the rows of one frame (frames increasing, each `DIGIT.JOINT` once a
    /// frame, every value finite) and flushes once.
    pub fn write_frame(&mut self, samples: &[HandJointSample]) -> Result<(), SessionError> {
        for s in samples {
            let p = s.position;
            self.lines.row(
                (s.frame, s.t_s),
                (s.digit, s.joint),
                &[
                    ("t_s", Some(s.t_s)),
                    ("x_mm", Some(p.x)),
                    ("y_mm", Some(p.y)),
                    ("z_mm", Some(p.z)),
                ],
                |buf| {
                    let _ = write!(buf, ",{:.6},{:.6},{:.6}", p.x, p.y, p.z);
                },
            )?;
        }
        self.lines.sink.flush()
    }
}

/// The header of `angles.csv`, a single digit's and a hand's alike.
pub const ANGLES_HEADER: &str = "frame,t_s,joint,flexion_deg,abduction_deg,rotation_deg";

/// One row of `angles.csv`: one joint in one frame, degrees; `None` is a degree of
/// freedom not estimated (an empty field, never a zero). `K` is the joint field's type:
/// a single digit's [`Joint`], a hand's [`HandJoint`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnglesRowOf<K> {
    /// The device frame counter.
    pub frame: u64,
    /// Device time, s.
    pub t_s: f64,
    /// A single digit's `mp`, `pip` or `dip`; a hand's `DIGIT.JOINT`.
    pub joint: K,
    /// `[flexion, abduction, rotation]`, degrees.
    pub angles_deg: [Option<f64>; 3],
}

/// A joint of a hand file: a digit and its chain slot (the thumb's `cmc` is its
/// [`Joint::Mp`]), written `DIGIT.JOINT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct HandJoint {
    /// The digit.
    pub digit: Digit,
    /// Its chain slot.
    pub joint: Joint,
}

impl std::fmt::Display for HandJoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.digit.qualified_joint(self.joint))
    }
}

/// One row of a hand's `angles.csv`: one joint of one digit in one frame (the
/// thumb's `cmc` in its `Joint::Mp` slot; never a `tip`). The same type the export
/// crate reads a hand's `angles.csv` into.
pub type HandAnglesRow = AnglesRowOf<HandJoint>;

/// Streams a hand's `angles.csv` (FORMATS.md: the single digit's schema, joints named
/// `DIGIT.JOINT`) like [`HandJointsWriter`].
pub type HandAnglesWriter = HandFileWriter<AnglesFile>;

impl HandAnglesWriter {
    /// Starts writing the file that will be `path` once finished.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        Self::create_with(path, ANGLES_HEADER)
    }

    /// Appends the rows of one frame and flushes once; a `tip` row is refused.
    pub fn write_frame(&mut self, rows: &[HandAnglesRow]) -> Result<(), SessionError> {
        for r in rows {
            if r.joint.joint == Joint::Tip {
                return Err(SessionError::invalid(
                    self.lines.sink.partial(),
                    self.lines.sink.next_line,
                    "joint",
                    Problem::UnknownJoint {
                        text: r.joint.to_string(),
                    },
                ));
            }
            let [f, a, x] = r.angles_deg;
            self.lines.row(
                (r.frame, r.t_s),
                (r.joint.digit, r.joint.joint),
                &[
                    ("t_s", Some(r.t_s)),
                    ("flexion_deg", f),
                    ("abduction_deg", a),
                    ("rotation_deg", x),
                ],
                |buf| {
                    for v in r.angles_deg {
                        buf.push(',');
                        if let Some(v) = v {
                            let _ = write!(buf, "{v:.6}");
                        }
                    }
                },
            )?;
        }
        self.lines.sink.flush()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::atomic::partial_path;

    fn sample(frame: u64, digit: Digit, joint: Joint, x: f64) -> HandJointSample {
        HandJointSample {
            frame,
            t_s: frame as f64 / 8.0,
            digit,
            joint,
            position: Point3::new(x, 2.0, 3.0),
        }
    }

    #[test]
    fn a_hands_joints_stream_under_their_partial_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("joints.csv");
        let mut w = HandJointsWriter::create(&path).unwrap();
        let frame0 = [
            sample(0, Digit::Thumb, Joint::Mp, 1.0),
            sample(0, Digit::Index, Joint::Mp, 2.0),
        ];
        w.write_frame(&frame0).unwrap();
        // Until finished only the partial exists.
        assert!(partial_path(&path).exists() && !path.exists());
        w.write_frame(&[sample(4, Digit::Index, Joint::Tip, 5.0)])
            .unwrap();
        w.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text.lines().nth(1),
            Some("0,0.000000,thumb.cmc,1.000000,2.000000,3.000000")
        );
        let back = crate::hand::read_hand_joints(&path).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[2], sample(4, Digit::Index, Joint::Tip, 5.0));
    }

    #[test]
    fn a_bad_row_names_its_line_and_field_and_discard_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("joints.csv");
        let mut w = HandJointsWriter::create(&path).unwrap();
        let twice = [
            sample(0, Digit::Index, Joint::Pip, 1.0),
            sample(0, Digit::Index, Joint::Pip, 1.0),
        ];
        let e = w.write_frame(&twice).unwrap_err().to_string();
        assert!(e.contains(":3:") && e.contains("joint"), "{e}");
        let e = w
            .write_frame(&[sample(1, Digit::Index, Joint::Dip, f64::NAN)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("x_mm"), "{e}");
        w.discard();
        assert!(!path.exists() && !partial_path(&path).exists());

        let path = dir.path().join("angles.csv");
        let mut w = HandAnglesWriter::create(&path).unwrap();
        let row = |frame, joint, f: Option<f64>| HandAnglesRow {
            frame,
            t_s: 0.5,
            joint: HandJoint {
                digit: Digit::Thumb,
                joint,
            },
            angles_deg: [f, Some(2.0), None],
        };
        w.write_frame(&[row(1, Joint::Mp, Some(10.0))]).unwrap();
        let e = w
            .write_frame(&[row(0, Joint::Pip, Some(1.0))])
            .unwrap_err()
            .to_string();
        assert!(e.contains(":3:") && e.contains("frame"), "{e}");
        let e = w
            .write_frame(&[row(2, Joint::Tip, Some(1.0))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("thumb.tip"), "{e}");
        w.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            format!("{ANGLES_HEADER}\n1,0.500000,thumb.cmc,10.000000,2.000000,\n")
        );
    }
}
