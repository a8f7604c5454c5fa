//! `phalanx export`: our files out to the lab's tools (FORMATS.md, Exports). A hand's
//! joints.csv or angles.csv (joints `DIGIT.JOINT`) keeps its names: points and
//! columns `thumb.cmc`, `index.pip`, … (`index.mp_flexion` in MOT).

use anyhow::{Context as _, bail};
use phalanx_export::angles_csv::{ANGLES_HEADER, read_angles, read_hand_angles};
use phalanx_export::c3d::write_c3d;
use phalanx_export::markers::MarkerTable;
use phalanx_export::mot::{hand_mot_columns, write_hand_mot, write_mot};
use phalanx_export::trc::write_trc;
use std::path::{Path, PathBuf};

/// The format written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// C3D points (from a joints.csv): mp, pip, dip, tip in mm (a hand's DIGIT.JOINT); a missing point has residual −1.
    C3d,
    /// OpenSim's marker file (from a joints.csv); a missing point is empty.
    Trc,
    /// OpenSim's motion file (from an angles.csv), inDegrees=yes; an angle not estimated is empty.
    Mot,
}

/// Arguments of `phalanx export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A joints.csv (for c3d, trc) or an angles.csv (for mot).
    pub input: PathBuf,
    /// The format to write.
    #[arg(long = "to", value_enum)]
    pub to: Format,
    /// The file to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// The device's rate, Hz, when the input cannot tell it (a single frame). C3D and TRC
    /// are written at the device rate over the frame counter's step (every 8th frame of
    /// 240 Hz: 30 Hz); frames lost in between are the format's "no data".
    #[arg(long)]
    pub rate: Option<f64>,
}

/// What kind of our files a path holds, by its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// `joints.csv`.
    Joints,
    /// `angles.csv`.
    Angles,
}

/// The kind of a file by its header line.
pub fn input_kind(path: &Path) -> anyhow::Result<Input> {
    let text = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let first = text.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let header = String::from_utf8_lossy(first);
    let header = header.trim_end();
    if header.starts_with(phalanx_session::JOINTS_HEADER) {
        Ok(Input::Joints)
    } else if header.starts_with(ANGLES_HEADER) {
        Ok(Input::Angles)
    } else {
        bail!(
            "{}:1: field header: {header:?} is neither a joints.csv ({}) nor an angles.csv ({ANGLES_HEADER})",
            path.display(),
            phalanx_session::JOINTS_HEADER
        )
    }
}

/// Whether a joints.csv or angles.csv is a hand's: its first row's `joint` is
/// `DIGIT.JOINT` (FORMATS.md); a file without rows is a single digit's.
pub fn is_hand_file(path: &Path) -> anyhow::Result<bool> {
    let text = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.split(|&b| b == b'\n');
    let header = String::from_utf8_lossy(lines.next().unwrap_or(&[])).into_owned();
    let Some(column) = header.trim_end().split(',').position(|h| h == "joint") else {
        return Ok(false);
    };
    let row = String::from_utf8_lossy(lines.next().unwrap_or(&[])).into_owned();
    Ok(row
        .split(',')
        .nth(column)
        .is_some_and(|joint| joint.contains('.')))
}

/// Writes one export; returns its summary line.
pub fn export(
    input: &Path,
    to: Format,
    output: &Path,
    rate: Option<f64>,
) -> anyhow::Result<String> {
    let kind = input_kind(input)?;
    let hand = is_hand_file(input)?;
    match (to, kind) {
        (Format::C3d | Format::Trc, Input::Joints) => {
            let table = if hand {
                let joints = phalanx_session::hand::read_hand_joints(input)?;
                MarkerTable::from_hand_joints(input, &joints, rate)?
            } else {
                let joints = phalanx_session::read_joints(input)?;
                MarkerTable::from_joints(input, &joints, rate)?
            };
            let gaps = table.frames_with_gaps();
            let (frames, rate_hz) = (table.points.len(), table.grid.rate_hz());
            if to == Format::C3d {
                let w = write_c3d(output, &table)?;
                Ok(format!(
                    "c3d: {} frames of {} points at {:.3} Hz ({} missing, residual -1) to {}",
                    w.frames,
                    w.points,
                    w.rate_hz,
                    w.missing,
                    output.display()
                ))
            } else {
                write_trc(output, &table)?;
                Ok(format!(
                    "trc: {frames} frames of {} points at {rate_hz:.3} Hz, mm ({gaps} frames with a missing point) to {}",
                    table.labels.len(),
                    output.display()
                ))
            }
        }
        (Format::Mot, Input::Angles) if hand => {
            let rows = read_hand_angles(input)?;
            write_hand_mot(output, &rows)?;
            let frames = rows.chunk_by(|a, b| a.frame == b.frame).count();
            Ok(format!(
                "mot: {frames} frames of {} angles, degrees, to {}",
                hand_mot_columns(&rows).len(),
                output.display()
            ))
        }
        (Format::Mot, Input::Angles) => {
            let rows = read_angles(input)?;
            write_mot(output, &rows)?;
            let frames = rows.chunk_by(|a, b| a.frame == b.frame).count();
            Ok(format!(
                "mot: {frames} frames of 9 angles, degrees, to {}",
                output.display()
            ))
        }
        (Format::C3d | Format::Trc, Input::Angles) => bail!(
            "{}: an angles.csv goes to --to mot; c3d and trc take a joints.csv (points)",
            input.display()
        ),
        (Format::Mot, Input::Joints) => bail!(
            "{}: a joints.csv goes to --to c3d or trc; mot takes an angles.csv (phalanx angles)",
            input.display()
        ),
    }
}

/// Runs `phalanx export`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let line = export(&args.input, args.to, &args.output, args.rate)?;
    eprintln!("{line}");
    Ok(())
}
