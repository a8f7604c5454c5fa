//! OpenSim's motion file, `.mot` (the Storage format), from `angles.csv`: a header
//! (`name`, `version=1`, `nRows`, `nColumns`, `inDegrees=yes`, `endheader`), then a
//! tab-separated table, `time` and one column per joint and angle
//! (`mp_flexion`, `mp_abduction`, `mp_rotation`, `pip_flexion`, …), one row per frame.
//! A degree of freedom not estimated, or a joint missing from a frame, is an empty field.
//! A hand's (`DIGIT.JOINT` joints) has a column per joint of every digit in the file and
//! angle, thumb first: `thumb.cmc_flexion`, …, `index.mp_flexion`, ….
//!
//! OpenSim reads it with `TimeSeriesTable` (empty fields are NaN). Its older `Storage`
//! reader splits on any white space, so it cannot read empty fields at all (it shifts
//! the values that follow): give it only files without them (`fk` angles of frames
//! with every receiver present).

use crate::angles_csv::{AngleJoint, AnglesRow, AnglesRowOf, HandAnglesRow, HandJoint};
use crate::error::{ExportError, write_atomic};
use crate::trc::push_row;
use phalanx_core::kinematics::angles::ANGLE_JOINTS;
use std::fmt::Write as _;
use std::path::Path;

/// The angle names of the columns.
const ANGLES: [&str; 3] = ["flexion", "abduction", "rotation"];

fn columns_of<K: AngleJoint>(joints: &[K]) -> Vec<String> {
    joints
        .iter()
        .flat_map(|j| ANGLES.iter().map(move |a| format!("{j}_{a}")))
        .collect()
}

/// The column labels after `time`: `mp_flexion`, `mp_abduction`, …, `dip_rotation`.
pub fn mot_columns() -> Vec<String> {
    columns_of(&ANGLE_JOINTS)
}

/// The joints of a hand's MOT columns: every digit in the rows, thumb first, its three
/// joints with angles (a finger's `mp`, `pip`, `dip`; the thumb's `cmc`, `mp`, `ip`).
pub fn hand_mot_joints(rows: &[HandAnglesRow]) -> Vec<HandJoint> {
    let mut digits: Vec<_> = rows.iter().map(|r| r.joint.digit).collect();
    digits.sort();
    digits.dedup();
    digits
        .into_iter()
        .flat_map(|digit| ANGLE_JOINTS.map(|joint| HandJoint { digit, joint }))
        .collect()
}

/// The column labels after `time` of a hand's MOT ([`hand_mot_joints`]):
/// `thumb.cmc_flexion`, …, `index.mp_flexion`, ….
pub fn hand_mot_columns(rows: &[HandAnglesRow]) -> Vec<String> {
    columns_of(&hand_mot_joints(rows))
}

/// One row per frame: `(t_s, angles of each joint in turn)`, from rows frame by frame.
fn frames_by<K: AngleJoint>(rows: &[AnglesRowOf<K>], joints: &[K]) -> Vec<(f64, Vec<Option<f64>>)> {
    let mut out: Vec<(u64, f64, Vec<Option<f64>>)> = Vec::new();
    for r in rows {
        if out.last().is_none_or(|(f, _, _)| *f != r.frame) {
            out.push((r.frame, r.t_s, vec![None; 3 * joints.len()]));
        }
        let Some(j) = joints.iter().position(|&j| j == r.joint) else {
            continue;
        };
        if let Some((_, _, values)) = out.last_mut() {
            values[3 * j..3 * j + 3].copy_from_slice(&r.angles_deg);
        }
    }
    out.into_iter().map(|(_, t, v)| (t, v)).collect()
}

fn render_with<K: AngleJoint>(rows: &[AnglesRowOf<K>], joints: &[K]) -> String {
    let frames = frames_by(rows, joints);
    let columns = columns_of(joints);
    let mut out = String::with_capacity(100 * (frames.len() + 8));
    let _ = write!(
        out,
        "angles\nversion=1\nnRows={}\nnColumns={}\ninDegrees=yes\nendheader\n",
        frames.len(),
        columns.len() + 1
    );
    let mut header = vec!["time".to_owned()];
    header.extend(columns);
    push_row(&mut out, &header);
    for (t, values) in frames {
        let mut fields = vec![format!("{t:.6}")];
        fields.extend(
            values
                .into_iter()
                .map(|v| v.map(|v| format!("{v:.6}")).unwrap_or_default()),
        );
        push_row(&mut out, &fields);
    }
    out
}

/// The text of a MOT file of these angle rows.
pub fn render_mot(rows: &[AnglesRow]) -> String {
    render_with(rows, &ANGLE_JOINTS)
}

/// The text of a hand's MOT file ([`hand_mot_columns`]).
pub fn render_hand_mot(rows: &[HandAnglesRow]) -> String {
    render_with(rows, &hand_mot_joints(rows))
}

/// Writes a MOT file (under `NAME.partial`, renamed when complete).
pub fn write_mot(path: &Path, rows: &[AnglesRow]) -> Result<(), ExportError> {
    if rows.is_empty() {
        return Err(ExportError::unusable(path, "no angles to write"));
    }
    write_atomic(path, render_mot(rows).as_bytes())
}

/// Writes a hand's MOT file (under `NAME.partial`, renamed when complete).
pub fn write_hand_mot(path: &Path, rows: &[HandAnglesRow]) -> Result<(), ExportError> {
    if rows.is_empty() {
        return Err(ExportError::unusable(path, "no angles to write"));
    }
    write_atomic(path, render_hand_mot(rows).as_bytes())
}
