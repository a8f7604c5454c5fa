//! `phalanx pivot`: a stylus pivot calibration on its own (FORMATS.md, pivot.json):
//! the tip in the receiver's frame and the pivot point, by the session's own stylus
//! step (`phalanx_core::pivot::fit_pivot`, METHODS §3: least squares, frames beyond
//! three RMS rejected, solved again), from a recording or any file `phalanx import`
//! reads.

use crate::import::{FormatArg, UnitsArg, source_of};
use anyhow::{Context as _, bail};
use phalanx_core::math::Vector3;
use phalanx_core::pivot::{PivotFit, fit_pivot_with};
use phalanx_core::pose::Pose;
use phalanx_core::sample::Station;
use phalanx_session::atomic::write_atomic;
use phalanx_session::import::{ImportOptions, ImportSource, Units, import_file};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Arguments of `phalanx pivot`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
The stylus tip rests on one point while the stylus swings (at least 20 frames, a swing \
of 10 degrees or more). The tip and the pivot solve t_i + R_i q = p by least squares; \
frames beyond three RMS are rejected and the system solved again, as the session's \
stylus step does. Pratt's sphere fit of the receiver positions is reported as a \
cross-check. RECORDING is a recording CSV, or any file phalanx import reads (give \
--layout or --format as for import; hemisphere mirrors are then repaired first).")]
pub struct Args {
    /// The recording (or a file to import first).
    pub recording: PathBuf,
    /// The stylus's station.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub station: u8,
    /// Write pivot.json here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// The layout of a file to import (as `phalanx import --layout`).
    #[arg(long, conflicts_with = "format")]
    pub layout: Option<PathBuf>,
    /// A known format of a file to import (as `phalanx import --format`).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// The unit of positions of a file to import, when its layout does not state it.
    #[arg(long, value_enum)]
    pub units: Option<UnitsArg>,
    /// The rate of a matrix-blocks file, Hz.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Keep every frame: one least-squares solve, no rejection beyond three RMS
    /// (the answer scikit-surgery and PLUS publish).
    #[arg(long = "keep-outliers")]
    pub keep_outliers: bool,
}

fn vec3(v: &Vector3) -> serde_json::Value {
    json!([v.x, v.y, v.z])
}

/// pivot.json (FORMATS.md).
pub fn pivot_json(
    recording: &Path,
    station: Station,
    fit: &PivotFit,
    rejected: bool,
) -> serde_json::Value {
    json!({
        "format": "phalanx-pivot/1",
        "recording": recording.display().to_string(),
        "station": station,
        "tip_in_sensor_mm": vec3(&fit.tip_in_sensor_mm),
        "pivot_mm": vec3(&fit.pivot_world.coords),
        "rms_mm": fit.rms_mm,
        "mean_mm": fit.mean_mm,
        "sd_mm": fit.sd_mm,
        "frames_used": fit.frames_used,
        "frames_rejected": fit.frames_rejected,
        "rejection": if rejected { "beyond 3 RMS" } else { "none" },
        "swing_deg": fit.swing_deg,
        "noise_floor_mm": fit.noise_floor_mm,
        "systematic_mm": fit.systematic_mm(),
        "sphere": fit.sphere.map(|s| json!({
            "centre_mm": vec3(&s.centre.coords),
            "radius_mm": s.radius_mm,
            "rms_mm": s.rms_mm,
        })),
        "sphere_disagreement_mm": fit.sphere_disagreement_mm,
    })
}

/// The one-line summary.
pub fn summary(recording: &Path, station: Station, fit: &PivotFit) -> String {
    let v = |v: &Vector3| format!("[{:.3}, {:.3}, {:.3}]", v.x, v.y, v.z);
    format!(
        "pivot station {station} in {}: tip {} mm in the receiver's frame, pivot {} mm, RMS {:.3} mm over {} frames ({} rejected beyond 3 RMS), swing {:.1} deg{}",
        recording.display(),
        v(&fit.tip_in_sensor_mm),
        v(&fit.pivot_world.coords),
        fit.rms_mm,
        fit.frames_used,
        fit.frames_rejected,
        fit.swing_deg,
        fit.sphere_disagreement_mm
            .map_or_else(String::new, |d| format!(
                "; sphere fit's tip {d:.2} mm from it"
            )),
    )
}

/// A path for the import's recording, removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The station's poses in `args.recording`, imported first when it is not ours.
fn poses(args: &Args) -> anyhow::Result<Vec<Pose>> {
    let source = source_of(
        &args.recording,
        args.layout.as_deref(),
        args.format,
        args.rate,
        args.station,
    )?;
    let direct = matches!(source, ImportSource::Phalanx) && args.format.is_none();
    let (frames, warnings) = if direct {
        phalanx_session::read_recording(&args.recording, None)?
    } else {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let scratch = Scratch(
            std::env::temp_dir().join(format!("phalanx-pivot-{}-{nanos}.csv", std::process::id())),
        );
        let options = ImportOptions {
            units: args.units.map(Units::from),
            ..ImportOptions::default()
        };
        let report = import_file(&args.recording, &source, &scratch.0, &options)
            .with_context(|| format!("import {}", args.recording.display()))?;
        eprintln!("{report}");
        phalanx_session::read_recording(&scratch.0, None)?
    };
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    Ok(frames
        .iter()
        .filter_map(|f| f.pose(args.station).copied())
        .collect())
}

/// Runs `phalanx pivot`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let poses = poses(args)?;
    if poses.is_empty() {
        bail!(
            "{}: station {} has no samples",
            args.recording.display(),
            args.station
        );
    }
    let fit = fit_pivot_with(&poses, !args.keep_outliers)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.recording.display()))?;
    if let Some(path) = &args.json {
        let mut text = serde_json::to_string_pretty(&pivot_json(
            &args.recording,
            args.station,
            &fit,
            !args.keep_outliers,
        ))?;
        text.push('\n');
        write_atomic(path, text.as_bytes())?;
    }
    println!("{}", summary(&args.recording, args.station, &fit));
    Ok(())
}
