//! `angles.csv` (FORMATS.md): one row per joint (`mp`, `pip`, `dip`) per frame,
//! `frame,t_s,joint,flexion_deg,abduction_deg,rotation_deg`; a degree of freedom the
//! method does not estimate is an empty field, never a zero.

use crate::error::{ExportError, write_atomic};
use phalanx_core::digit::Digit;
use phalanx_core::hand_capture::parse_joint_name;
use phalanx_core::kinematics::angles::{ANGLE_JOINTS, FingerAngles};
use phalanx_core::sample::Joint;
use std::fmt::Write as _;
use std::path::Path;

/// The header of `angles.csv`.
pub const ANGLES_HEADER: &str = "frame,t_s,joint,flexion_deg,abduction_deg,rotation_deg";

/// The angle columns, in file order.
pub const ANGLE_COLUMNS: [&str; 3] = ["flexion_deg", "abduction_deg", "rotation_deg"];

/// One row of `angles.csv`: one joint in one frame, degrees (`None`: not estimated).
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

/// A row of a single digit's `angles.csv` (joints `mp`, `pip`, `dip`).
pub type AnglesRow = AnglesRowOf<Joint>;

/// A row of a hand's `angles.csv` (joints `DIGIT.JOINT`: `thumb.cmc`, `index.pip`).
pub type HandAnglesRow = AnglesRowOf<HandJoint>;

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

/// What a row's `joint` field can be: a single digit's [`Joint`] or a hand's
/// [`HandJoint`].
pub trait AngleJoint: Copy + PartialEq + std::fmt::Display {
    /// The joint a field names, if any (a tip included: [`AngleJoint::no_angles`]
    /// refuses it).
    fn parse_field(text: &str) -> Option<Self>;
    /// Why a field names no joint.
    fn not_a_joint(text: &str) -> String;
    /// Why this joint has no angles (a tip), or `None`.
    fn no_angles(self) -> Option<String>;
}

impl AngleJoint for Joint {
    fn parse_field(text: &str) -> Option<Self> {
        text.parse().ok()
    }
    fn not_a_joint(text: &str) -> String {
        format!("{text:?} is not mp, pip or dip")
    }
    fn no_angles(self) -> Option<String> {
        (self == Joint::Tip).then(|| "tip has no angles (mp, pip or dip)".to_owned())
    }
}

impl AngleJoint for HandJoint {
    fn parse_field(text: &str) -> Option<Self> {
        parse_joint_name(text).map(|(digit, joint)| HandJoint { digit, joint })
    }
    fn not_a_joint(text: &str) -> String {
        format!("{text:?} is not DIGIT.JOINT (a finger's mp, pip, dip; the thumb's cmc, mp, ip)")
    }
    fn no_angles(self) -> Option<String> {
        (self.joint == Joint::Tip).then(|| {
            format!("{self} has no angles (a finger's mp, pip, dip; the thumb's cmc, mp, ip)")
        })
    }
}

/// The rows of one frame's angles: one per joint whose angles are known, in chain order.
pub fn rows_of(frame: u64, t_s: f64, angles: &FingerAngles) -> Vec<AnglesRow> {
    ANGLE_JOINTS
        .into_iter()
        .filter_map(|joint| {
            Some(AnglesRow {
                frame,
                t_s,
                joint,
                angles_deg: angles.get(joint)?.to_deg(),
            })
        })
        .collect()
}

fn field(out: &mut String, v: Option<f64>) {
    out.push(',');
    if let Some(v) = v {
        // Writing to a String cannot fail.
        let _ = write!(out, "{v:.6}");
    }
}

/// The text of `angles.csv` for these rows (header first).
fn render<K: AngleJoint>(rows: &[AnglesRowOf<K>]) -> String {
    let mut out = String::with_capacity(64 * (rows.len() + 1));
    out.push_str(ANGLES_HEADER);
    out.push('\n');
    for r in rows {
        let _ = write!(out, "{},{:.6},{}", r.frame, r.t_s, r.joint);
        for a in r.angles_deg {
            field(&mut out, a);
        }
        out.push('\n');
    }
    out
}

/// Writes `angles.csv` (under `NAME.partial`, renamed when complete). Rows must come
/// frame by frame in increasing order, each joint at most once per frame, every value
/// finite: anything else is an error naming the row, and nothing is written.
pub fn write_angles<K: AngleJoint>(
    path: &Path,
    rows: &[AnglesRowOf<K>],
) -> Result<(), ExportError> {
    check_rows(path, rows, 2)?;
    write_atomic(path, render(rows).as_bytes())
}

/// Checks the order and values of rows; `first_line` is the line of the first row.
fn check_rows<K: AngleJoint>(
    path: &Path,
    rows: &[AnglesRowOf<K>],
    first_line: u64,
) -> Result<(), ExportError> {
    let bad = |i: usize, field: &str, problem: String| ExportError::Invalid {
        path: path.to_owned(),
        line: first_line + i as u64,
        field: field.to_owned(),
        problem,
    };
    let mut seen: Vec<K> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if let Some(problem) = r.joint.no_angles() {
            return Err(bad(i, "joint", problem));
        }
        if !r.t_s.is_finite() {
            return Err(bad(i, "t_s", format!("{} is not finite", r.t_s)));
        }
        for (k, a) in r.angles_deg.iter().enumerate() {
            if a.is_some_and(|a| !a.is_finite()) {
                return Err(bad(i, ANGLE_COLUMNS[k], "not finite".into()));
            }
        }
        if let Some(prev) = i.checked_sub(1).map(|p| &rows[p]) {
            if r.frame < prev.frame {
                return Err(bad(
                    i,
                    "frame",
                    format!(
                        "{} after frame {}: frames must increase",
                        r.frame, prev.frame
                    ),
                ));
            }
            if r.frame == prev.frame {
                // The rows of one frame carry its one time, as written: exactly equal.
                #[allow(clippy::float_cmp)]
                let other_time = r.t_s != prev.t_s;
                if other_time {
                    return Err(bad(
                        i,
                        "t_s",
                        format!("{} differs from the frame's {}", r.t_s, prev.t_s),
                    ));
                }
            } else {
                if r.t_s < prev.t_s {
                    return Err(bad(i, "t_s", format!("{} goes back in time", r.t_s)));
                }
                seen.clear();
            }
        }
        if seen.contains(&r.joint) {
            return Err(bad(
                i,
                "joint",
                format!("{} twice in frame {}", r.joint, r.frame),
            ));
        }
        seen.push(r.joint);
    }
    Ok(())
}

/// Reads a single digit's `angles.csv`: its rows in file order. Columns are found by
/// name (others are ignored); a bad value is an error naming the file, line and field.
pub fn read_angles(path: &Path) -> Result<Vec<AnglesRow>, ExportError> {
    read_rows(path)
}

/// Reads a hand's `angles.csv` (joints `DIGIT.JOINT`), as [`read_angles`] does.
pub fn read_hand_angles(path: &Path) -> Result<Vec<HandAnglesRow>, ExportError> {
    read_rows(path)
}

fn read_rows<K: AngleJoint>(path: &Path) -> Result<Vec<AnglesRowOf<K>>, ExportError> {
    let bytes = std::fs::read(path).map_err(|e| ExportError::io(path, "cannot read", e))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .from_reader(bytes.as_slice());
    let invalid = |line: u64, field: &str, problem: String| ExportError::Invalid {
        path: path.to_owned(),
        line,
        field: field.to_owned(),
        problem,
    };
    let headers = reader
        .headers()
        .map_err(|e| invalid(1, "header", e.to_string()))?
        .clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| {
                invalid(
                    1,
                    name,
                    format!("missing column (expected {ANGLES_HEADER})"),
                )
            })
    };
    let (c_frame, c_t, c_joint) = (column("frame")?, column("t_s")?, column("joint")?);
    let c_angles = [
        column(ANGLE_COLUMNS[0])?,
        column(ANGLE_COLUMNS[1])?,
        column(ANGLE_COLUMNS[2])?,
    ];
    let mut rows = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let line = reader.position().line();
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = e.position().map_or(line, csv::Position::line);
                return Err(invalid(line, "row", e.to_string()));
            }
        }
        let line = record.position().map_or(line, csv::Position::line);
        let text = |c: usize| record.get(c).unwrap_or("").trim();
        let frame = text(c_frame).parse::<u64>().map_err(|_| {
            invalid(
                line,
                "frame",
                format!("{:?} is not a frame number", text(c_frame)),
            )
        })?;
        let number = |c: usize, name: &str| -> Result<f64, ExportError> {
            let s = text(c);
            let v: f64 = s
                .parse()
                .map_err(|_| invalid(line, name, format!("{s:?} is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(invalid(line, name, format!("{s:?} is not finite")))
            }
        };
        let t_s = number(c_t, "t_s")?;
        let joint = K::parse_field(text(c_joint))
            .ok_or_else(|| invalid(line, "joint", K::not_a_joint(text(c_joint))))?;
        let mut angles_deg = [None; 3];
        for (k, c) in c_angles.into_iter().enumerate() {
            if !text(c).is_empty() {
                angles_deg[k] = Some(number(c, ANGLE_COLUMNS[k])?);
            }
        }
        rows.push(AnglesRowOf {
            frame,
            t_s,
            joint,
            angles_deg,
        });
    }
    check_rows(path, &rows, 2)?;
    Ok(rows)
}
