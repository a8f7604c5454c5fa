//! OpenSim's marker file, `.trc`, as its `TRCFileAdapter` reads it
//! (`TimeSeriesTableVec3`): tab-separated, three header lines (`PathFileType`, the
//! eight metadata keys, their values), the labels line, the `X1 Y1 Z1 …` line, a blank
//! line, then one row per frame, `Frame#` from 1 and `Time` in seconds. A missing point
//! is three empty fields.
//!
//! OpenSim's tokenizer drops an empty field at the very end of a line (`a⇥b⇥` reads as
//! two fields), so a row whose last point is missing ends with one more tab than its
//! fields need; a reader splitting on tabs sees one extra empty field there.

use crate::error::{ExportError, write_atomic};
use crate::markers::MarkerTable;
use std::fmt::Write as _;
use std::path::Path;

/// One delimited row, with the extra trailing tab OpenSim needs when it ends empty.
pub(crate) fn push_row(out: &mut String, fields: &[String]) {
    out.push_str(&fields.join("\t"));
    if fields.last().is_some_and(String::is_empty) {
        out.push('\t');
    }
    out.push('\n');
}

/// Rate with as many decimals as it needs, at most six.
pub(crate) fn rate_text(rate_hz: f64) -> String {
    let s = format!("{rate_hz:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// The text of a TRC file of the table (millimetres).
pub fn render_trc(name: &str, table: &MarkerTable) -> String {
    let n = table.labels.len();
    let frames = table.points.len();
    let rate = rate_text(table.grid.rate_hz());
    let mut out = String::with_capacity(64 * (frames + 6) * n.max(1));
    let _ = writeln!(out, "PathFileType\t4\t(X/Y/Z)\t{name}");
    out.push_str(
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n",
    );
    let _ = writeln!(
        out,
        "{rate}\t{rate}\t{frames}\t{n}\tmm\t{rate}\t1\t{frames}"
    );
    let mut labels = vec!["Frame#".to_owned(), "Time".to_owned()];
    for l in &table.labels {
        labels.extend([l.clone(), String::new(), String::new()]);
    }
    push_row(&mut out, &labels);
    let mut axes = vec![String::new(), String::new()];
    for i in 1..=n {
        axes.extend([format!("X{i}"), format!("Y{i}"), format!("Z{i}")]);
    }
    push_row(&mut out, &axes);
    out.push('\n');
    for (k, row) in table.points.iter().enumerate() {
        let mut fields = vec![(k + 1).to_string(), format!("{:.6}", table.grid.time_s(k))];
        for p in row {
            match p {
                Some(p) => fields.extend([p.x, p.y, p.z].map(|v| format!("{v:.6}"))),
                None => fields.extend([String::new(), String::new(), String::new()]),
            }
        }
        push_row(&mut out, &fields);
    }
    out
}

/// Writes a TRC file (under `NAME.partial`, renamed when complete).
pub fn write_trc(path: &Path, table: &MarkerTable) -> Result<(), ExportError> {
    if table.points.is_empty() {
        return Err(ExportError::unusable(path, "no frames to write"));
    }
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    write_atomic(path, render_trc(&name, table).as_bytes())
}
