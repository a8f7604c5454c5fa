//! `phalanx joint`: one functional joint between any two receivers (FORMATS.md,
//! joint.json): SCoRE centre, SARA axis, the angle about it, off-axis motion, the kind,
//! and the centre with its uncertainty: a point where the motion fixes one, the axis
//! line for a hinge, nothing where the motion fixes neither (METHODS §12).

use anyhow::{Context as _, anyhow, bail};
use phalanx_core::functional_joint::{FunctionalJoint, FunctionalJointOptions, analyse};
use phalanx_core::math::Vector3;
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Segment, Station};
use phalanx_session::atomic::{AtomicFile, write_atomic};
use plotters::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};

/// Arguments of `phalanx joint`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
RECEIVER is a station number (1-16), or a segment name (dorsum, proximal, middle, distal, \
stylus) when a session.json lies beside the recording or one folder up. The axis is \
oriented so that the motion's largest excursion from the first frame is positive. The \
centre comes with its uncertainty (an RMS radius, mm): a block bootstrap of the fit and \
the disagreement of the motion's two halves, split by the angle about the axis (not by \
time). A hinge leaves the centre's place along its axis free: the axis line is given (a \
point on it nearest both receivers' origins, and its direction), not a point. The centre \
is null only where the motion fixes neither (too little motion, or an uncertainty larger \
than the centre's distance to the receivers). The verdict line says which, in words. A \
recording whose hemisphere side the import could not decide (flag h) is refused.")]
pub struct Args {
    /// The recording CSV (a trial, a grasp, an imported file).
    pub recording: PathBuf,
    /// The parent (proximal-side) receiver.
    #[arg(long, value_name = "RECEIVER")]
    pub parent: String,
    /// The child (distal-side) receiver.
    #[arg(long, value_name = "RECEIVER")]
    pub child: String,
    /// Write joint.json here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Plot the angle about the axis and the off-axis rotation over time to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// A station from a number or a segment name (through a session.json near the recording).
fn station(recording: &Path, text: &str) -> anyhow::Result<Station> {
    if let Ok(n) = text.parse::<u8>() {
        if (1..=16).contains(&n) {
            return Ok(n);
        }
        bail!("receiver {text}: a station is 1-16");
    }
    let segment: Segment = text
        .parse()
        .map_err(|e| anyhow!("receiver {text:?}: not a station number, and {e}"))?;
    let dir = recording.parent().unwrap_or(Path::new("."));
    for candidate in [dir.join("session.json"), dir.join("../session.json")] {
        if candidate.is_file() {
            let meta = phalanx_session::read_session_meta(&candidate)?;
            return meta.stations.station(segment).with_context(|| {
                format!("{}: no station is mapped to {segment}", candidate.display())
            });
        }
    }
    bail!(
        "receiver {text:?}: a segment name needs a session.json beside {} (or give the station number)",
        recording.display()
    )
}

fn vec3(v: &Vector3) -> serde_json::Value {
    json!([v.x, v.y, v.z])
}

/// joint.json (FORMATS.md), with the extra figures after the contract's.
pub fn joint_json(parent: Station, child: Station, j: &FunctionalJoint) -> serde_json::Value {
    let centre = |f: fn(&phalanx_core::functional_joint::FunctionalCentre) -> Vector3| {
        j.centre
            .as_ref()
            .map_or(serde_json::Value::Null, |c| vec3(&f(c)))
    };
    json!({
        "format": "phalanx-joint/1",
        "parent": parent,
        "child": child,
        "frames_used": j.frames_used,
        "axis_in_parent": vec3(&j.axis_in_parent),
        "axis_in_child": vec3(&j.axis_in_child),
        "angle_deg": { "min": j.angle_deg.min, "max": j.angle_deg.max, "range": j.angle_deg.range },
        "off_axis_rms_deg": j.off_axis_rms_deg,
        "centre_in_parent_mm": centre(|c| c.in_parent_mm.coords),
        "centre_in_child_mm": centre(|c| c.in_child_mm.coords),
        "centre_rms_mm": j.centre_rms_mm,
        "kind": j.kind.name(),
        "warnings": j.warnings,
        "off_axis_p95_deg": j.off_axis_p95_deg,
        "centre_halves_mm": j.centre_halves_mm,
        "singular_values": j.singular_values,
        "centre_uncertainty_mm": j.centre_uncertainty_mm,
        "centre_bootstrap_mm": j.centre_bootstrap_mm,
        "centre_verdict": j.centre_verdict.name(),
        "verdict": j.verdict,
        "axis_line": j.axis_line.as_ref().map_or(serde_json::Value::Null, |l| json!({
            "point_in_parent_mm": vec3(&l.point_in_parent_mm.coords),
            "direction_in_parent": vec3(&j.axis_in_parent),
            "point_in_child_mm": vec3(&l.point_in_child_mm.coords),
            "direction_in_child": vec3(&j.axis_in_child),
            "uncertainty_mm": l.uncertainty_mm,
        })),
    })
}

fn print_table(recording: &Path, parent: Station, child: Station, j: &FunctionalJoint) {
    let v = |v: &Vector3| format!("[{:7.4}, {:7.4}, {:7.4}]", v.x, v.y, v.z);
    println!(
        "joint {parent} -> {child} in {}: {} frames with both receivers",
        recording.display(),
        j.frames_used
    );
    println!("  kind              {}", j.kind.name());
    println!("  axis in parent    {}", v(&j.axis_in_parent));
    println!("  axis in child     {}", v(&j.axis_in_child));
    println!(
        "  angle about axis  {:.1} to {:.1} deg (range {:.1} deg), from the first frame",
        j.angle_deg.min, j.angle_deg.max, j.angle_deg.range
    );
    println!(
        "  off-axis          {:.2} deg RMS, {:.2} deg at the 95th percentile",
        j.off_axis_rms_deg, j.off_axis_p95_deg
    );
    let u = j
        .centre_uncertainty_mm
        .map_or_else(String::new, |u| format!(" ± {u:.1}"));
    match (&j.centre, &j.axis_line) {
        (Some(c), _) => {
            println!("  centre in parent  {}{u} mm", v(&c.in_parent_mm.coords));
            println!("  centre in child   {}{u} mm", v(&c.in_child_mm.coords));
        }
        (None, Some(l)) => {
            println!(
                "  axis line, parent {} mm + s {}{u} mm across",
                v(&l.point_in_parent_mm.coords),
                v(&j.axis_in_parent)
            );
            println!(
                "  axis line, child  {} mm + s {}",
                v(&l.point_in_child_mm.coords),
                v(&j.axis_in_child)
            );
        }
        (None, None) => println!("  centre            not determined (see the verdict)"),
    }
    println!("  verdict           {}", j.verdict);
    println!(
        "  SCoRE residual    {}{}",
        j.centre_rms_mm.map_or_else(
            || "none (the receivers did not turn relative to each other)".to_owned(),
            |r| format!("{r:.2} mm RMS")
        ),
        j.centre_halves_mm.map_or_else(String::new, |d| format!(
            "; the two halves' centres {d:.2} mm apart"
        ))
    );
    for w in &j.warnings {
        println!("  warning: {w}");
    }
}

/// Plots the angle about the axis and the off-axis rotation over time (PNG, written
/// through [`AtomicFile`]: under its partial name, synced, renamed).
pub fn plot(path: &Path, title: &str, j: &FunctionalJoint) -> anyhow::Result<()> {
    const W: u32 = 1000;
    const H: u32 = 700;
    // The font comes with the binary: no system font is needed.
    let _ = plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        epaint_default_fonts::UBUNTU_LIGHT,
    );
    let mut buf = vec![255u8; (W * H * 3) as usize];
    let e = |e: &dyn std::fmt::Display| anyhow!("{}: cannot draw the plot: {e}", path.display());
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(|x| e(&x))?;
        let (top, bottom) = root.split_vertically(H * 55 / 100);
        let t0 = j.trace.first().map_or(0.0, |t| t.t_s);
        let t1 = j.trace.last().map_or(1.0, |t| t.t_s).max(t0 + 1e-3);
        let pad = |lo: f64, hi: f64| {
            let span = (hi - lo).max(1.0);
            (lo - 0.05 * span, hi + 0.05 * span)
        };
        let (a0, a1) = pad(j.angle_deg.min, j.angle_deg.max);
        let mut chart = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .caption(
                format!(
                    "angle about the axis: {:.1} to {:.1} deg (range {:.1})",
                    j.angle_deg.min, j.angle_deg.max, j.angle_deg.range
                ),
                ("sans-serif", 18),
            )
            .build_cartesian_2d(t0..t1, a0..a1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("angle (deg)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(
                j.trace.iter().map(|t| (t.t_s, t.angle_deg)),
                BLUE.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
        let off_max = j
            .trace
            .iter()
            .map(|t| t.off_axis_deg)
            .fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .caption(
                format!(
                    "off-axis rotation: {:.2} deg RMS, {:.2} deg p95",
                    j.off_axis_rms_deg, j.off_axis_p95_deg
                ),
                ("sans-serif", 18),
            )
            .build_cartesian_2d(t0..t1, 0.0..off_max * 1.1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("off-axis (deg)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(
                j.trace.iter().map(|t| (t.t_s, t.off_axis_deg)),
                RED.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    let mut file = AtomicFile::create(path)?;
    let encode = |out: &mut AtomicFile| -> Result<(), png::EncodingError> {
        let mut encoder = png::Encoder::new(out, W, H);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&buf)?;
        writer.finish()
    };
    if let Err(err) = encode(&mut file) {
        file.discard();
        return Err(anyhow!("{}: cannot write: {err}", path.display()));
    }
    file.commit()?;
    Ok(())
}

/// Runs `phalanx joint`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let parent = station(&args.recording, &args.parent)?;
    let child = station(&args.recording, &args.child)?;
    if parent == child {
        bail!("--parent and --child are both station {parent}");
    }
    let (frames, warnings) = phalanx_session::read_recording(&args.recording, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    if let Some((station, n)) =
        phalanx_core::hemisphere::ambiguous_samples(&frames, Some(&[parent, child])).first()
    {
        bail!(
            "{}: the input is ambiguous: {n} samples of station {station} have a hemisphere side nothing in the recording decides (flag h, left as the device reported them by the import), so the joint cannot be analysed; re-import stating the hemisphere the device was set to (the layout's \"hemisphere\", repair-hemisphere --hemisphere)",
            args.recording.display()
        );
    }
    let pairs: Vec<(f64, Pose, Pose)> = frames
        .iter()
        .filter_map(|f| Some((f.t_s, *f.pose(parent)?, *f.pose(child)?)))
        .collect();
    let options = FunctionalJointOptions::default();
    let joint = analyse(&pairs, &options).with_context(|| {
        format!(
            "{}: stations {parent} and {child}",
            args.recording.display()
        )
    })?;
    print_table(&args.recording, parent, child, &joint);
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&joint_json(parent, child, &joint))?;
        write_atomic(path, format!("{text}\n").as_bytes())?;
    }
    if let Some(path) = &args.plot {
        let title = format!(
            "{}: joint {parent} -> {child} ({})",
            args.recording
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            joint.kind.name()
        );
        plot(path, &title, &joint)?;
    }
    Ok(())
}
