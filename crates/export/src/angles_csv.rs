//! `angles.csv` (FORMATS.md): one row per joint (`mp`, `pip`, `dip`) per frame,
//! `frame,t_s,joint,flexion_deg,abduction_deg,rotation_deg`; a degree of freedom the
//! method does not estimate is an empty field, never a zero.

use crate::error::{ExportError, write_atomic};
use phalanx_core::hand_capture::parse_joint_name;
use phalanx_core::kinematics::angles::{ANGLE_JOINTS, FingerAngles};
use phalanx_core::sample::Joint;
use phalanx_session::{Problem, table};
use std::fmt::Write as _;
use std::path::Path;

/// The header of `angles.csv` (the session crate writes it).
pub use phalanx_session::ANGLES_HEADER;

/// The angle columns, in file order.
pub const ANGLE_COLUMNS: [&str; 3] = ["flexion_deg", "abduction_deg", "rotation_deg"];

pub use phalanx_session::{AnglesRowOf, HandAnglesRow, HandJoint};

/// A row of a single digit's `angles.csv` (joints `mp`, `pip`, `dip`).
pub type AnglesRow = AnglesRowOf<Joint>;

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
    check_rows(path, rows, |i| 2 + i as u64)?;
    write_atomic(path, render(rows).as_bytes())
}

/// Checks the order and values of rows; `line(i)` is the line of row `i`.
fn check_rows<K: AngleJoint>(
    path: &Path,
    rows: &[AnglesRowOf<K>],
    line: impl Fn(usize) -> u64,
) -> Result<(), ExportError> {
    let bad = |i: usize, field: &str, problem: String| ExportError::Invalid {
        path: path.to_owned(),
        line: line(i),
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
/// Read by the session crate's CSV reader, as every file of ours is.
pub fn read_angles(path: &Path) -> Result<Vec<AnglesRow>, ExportError> {
    read_rows(path)
}

/// Reads a hand's `angles.csv` (joints `DIGIT.JOINT`), as [`read_angles`] does.
pub fn read_hand_angles(path: &Path) -> Result<Vec<HandAnglesRow>, ExportError> {
    read_rows(path)
}

/// The columns the readers read (others are ignored); the angles carry six decimals
/// as [`write_angles`] writes them.
const SCHEMA: table::Schema = table::Schema {
    required: &[
        "frame",
        "t_s",
        "joint",
        ANGLE_COLUMNS[0],
        ANGLE_COLUMNS[1],
        ANGLE_COLUMNS[2],
    ],
    optional: &[],
    precise: &ANGLE_COLUMNS,
};

/// The rows of `path`, read by the session crate's CSV reader
/// ([`phalanx_session::table::read_rows`]) as every file of ours is.
fn read_rows<K: AngleJoint>(path: &Path) -> Result<Vec<AnglesRowOf<K>>, ExportError> {
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    // A joint field that names no joint of this kind, said in this crate's words.
    let mut not_a_joint = None;
    let read = table::read_rows(path, &SCHEMA, |row| {
        let frame = row.u64(0)?;
        let t_s = row.f64(1)?;
        let name = row.text(2);
        let Some(joint) = K::parse_field(name) else {
            not_a_joint = Some(ExportError::Invalid {
                path: path.to_owned(),
                line: row.line,
                field: "joint".to_owned(),
                problem: K::not_a_joint(name),
            });
            // Stops the reading; the error above is the one returned.
            return Err(row.error(
                2,
                Problem::UnknownJoint {
                    text: name.to_owned(),
                },
            ));
        };
        let mut angles_deg = [None; 3];
        for (k, angle) in angles_deg.iter_mut().enumerate() {
            // An empty field: a degree of freedom the method does not estimate.
            if !row.text(3 + k).is_empty() {
                *angle = Some(row.f64(3 + k)?);
            }
        }
        rows.push(AnglesRowOf {
            frame,
            t_s,
            joint,
            angles_deg,
        });
        lines.push(row.line);
        Ok(())
    });
    if let Some(e) = not_a_joint {
        return Err(e);
    }
    read?;
    check_rows(path, &rows, |i| lines[i])?;
    Ok(rows)
}
#[cfg(test)]
mod tests {
    // Tests fail by panicking.
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn rows() -> Vec<AnglesRow> {
        (0..3u64)
            .flat_map(|f| {
                ANGLE_JOINTS.into_iter().map(move |joint| AnglesRow {
                    frame: 10 + f,
                    t_s: f as f64 / 240.0,
                    joint,
                    angles_deg: [Some(12.5 + f as f64), None, Some(-0.25)],
                })
            })
            .collect()
    }

    #[test]
    fn angles_read_back_as_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.csv");
        write_angles(&path, &rows()).unwrap();
        let read = read_angles(&path).unwrap();
        // Written with six decimals: these values are exact in them.
        let mut want = rows();
        for r in &mut want {
            r.t_s = format!("{:.6}", r.t_s).parse().unwrap();
        }
        assert_eq!(read, want);
    }

    #[test]
    fn a_bad_row_is_named_by_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.csv");
        let bad = |text: &str| {
            read_angles(&path_with(&path, text))
                .unwrap_err()
                .to_string()
        };
        let name = path.display().to_string();
        // An empty line is skipped but counted.
        let text = format!("{ANGLES_HEADER}\n1,0.0,mp,1.0,,2.0\n\n2,0.1,pip,x,,\n");
        assert_eq!(
            bad(&text),
            format!("{name}:4: field flexion_deg: \"x\" is not a number")
        );
        let text = format!("{ANGLES_HEADER}\n1,0.0,knee,1.0,,2.0\n");
        assert!(bad(&text).starts_with(&format!("{name}:2: field joint: ")));
        let text = format!("{ANGLES_HEADER}\n1,0.0,tip,1.0,,2.0\n");
        assert!(bad(&text).starts_with(&format!("{name}:2: field joint: tip has no angles")));
        let text = format!("{ANGLES_HEADER}\n2,0.0,mp,1.0,,2.0\n\n1,0.1,mp,1.0,,2.0\n");
        assert!(bad(&text).starts_with(&format!("{name}:4: field frame: ")));
        let text = "frame,t_s,joint,flexion_deg\n1,0.0,mp,1.0\n";
        assert!(bad(text).starts_with(&format!("{name}:1: field abduction_deg: ")));
    }

    #[test]
    fn a_hands_joints_are_read_by_their_digit_and_named_in_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.csv");
        let text = format!("{ANGLES_HEADER}\n1,0.0,thumb.cmc,1.0,2.0,\n1,0.0,index.pip,3.0,,\n");
        let rows = read_hand_angles(&path_with(&path, &text)).unwrap();
        let joints: Vec<String> = rows.iter().map(|r| r.joint.to_string()).collect();
        assert_eq!(joints, ["thumb.cmc", "index.pip"]);
        assert_eq!(rows[0].angles_deg, [Some(1.0), Some(2.0), None]);
        let text = format!("{ANGLES_HEADER}\n1,0.0,thumb.cmc,1.0,2.0,\n\n2,0.1,pip,3.0,,\n");
        let err = read_hand_angles(&path_with(&path, &text))
            .unwrap_err()
            .to_string();
        let name = path.display().to_string();
        assert!(
            err.starts_with(&format!(
                "{name}:4: field joint: \"pip\" is not DIGIT.JOINT"
            )),
            "{err}"
        );
    }

    fn path_with(path: &Path, text: &str) -> std::path::PathBuf {
        std::fs::write(path, text).unwrap();
        path.to_owned()
    }
}
