//! OpenSim's motion file, `.mot` (the Storage format), from `angles.csv`: a header
//! (`name`, `version=1`, `nRows`, `nColumns`, `inDegrees=yes`, `endheader`), then a
//! tab-separated table, `time` and one column per joint and angle
//! (`mp_flexion`, `mp_abduction`, `mp_rotation`, `pip_flexion`, …), one row per frame.
//! A degree of freedom not estimated, or a joint missing from a frame, is an empty field.
//!
//! OpenSim reads it with `TimeSeriesTable` (empty fields are NaN). Its older `Storage`
//! reader splits on any white space, so it cannot read empty fields at all (it shifts
//! the values that follow): give it only files without them (`fk` angles of frames
//! with every receiver present).

use crate::angles_csv::AnglesRow;
use crate::error::{ExportError, write_atomic};
use crate::trc::push_row;
use phalanx_core::kinematics::angles::ANGLE_JOINTS;
use std::fmt::Write as _;
use std::path::Path;

/// The angle names of the columns.
const ANGLES: [&str; 3] = ["flexion", "abduction", "rotation"];

/// The column labels after `time`: `mp_flexion`, `mp_abduction`, …, `dip_rotation`.
pub fn mot_columns() -> Vec<String> {
    ANGLE_JOINTS
        .iter()
        .flat_map(|j| ANGLES.iter().map(move |a| format!("{j}_{a}")))
        .collect()
}

/// One row per frame: `(t_s, [9 angles])`, from rows frame by frame.
pub fn frames_of(rows: &[AnglesRow]) -> Vec<(f64, [Option<f64>; 9])> {
    let mut out: Vec<(u64, f64, [Option<f64>; 9])> = Vec::new();
    for r in rows {
        if out.last().is_none_or(|(f, _, _)| *f != r.frame) {
            out.push((r.frame, r.t_s, [None; 9]));
        }
        let Some(j) = ANGLE_JOINTS.iter().position(|&j| j == r.joint) else {
            continue;
        };
        if let Some((_, _, values)) = out.last_mut() {
            values[3 * j..3 * j + 3].copy_from_slice(&r.angles_deg);
        }
    }
    out.into_iter().map(|(_, t, v)| (t, v)).collect()
}

/// The text of a MOT file of these angle rows.
pub fn render_mot(rows: &[AnglesRow]) -> String {
    let frames = frames_of(rows);
    let columns = mot_columns();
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
        fields.extend(values.map(|v| v.map(|v| format!("{v:.6}")).unwrap_or_default()));
        push_row(&mut out, &fields);
    }
    out
}

/// Writes a MOT file (under `NAME.partial`, renamed when complete).
pub fn write_mot(path: &Path, rows: &[AnglesRow]) -> Result<(), ExportError> {
    if rows.is_empty() {
        return Err(ExportError::unusable(path, "no angles to write"));
    }
    write_atomic(path, render_mot(rows).as_bytes())
}
