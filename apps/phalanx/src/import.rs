//! `phalanx import`: another tool's export turned into a recording CSV (FORMATS.md,
//! "Importing recordings made elsewhere").

use anyhow::{Context as _, bail};
use phalanx_session::import::{ImportOptions, ImportSource, Units, import_file, read_layout};
use std::path::{Path, PathBuf};

/// A known export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// Polhemus PiMgr's CSV export, as FieldTrip's liberty_csv.m reads it.
    Pimgr,
    /// Our own recording CSV (to repair hemisphere mirrors, keep every column).
    Phalanx,
    /// 4x4 homogeneous transforms in text blocks (one receiver; give --rate and --units).
    MatrixBlocks,
    /// A PLUS toolkit sequence file (.mha, .seq.nrrd): every transform a station.
    Plus,
}

/// A unit of positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitsArg {
    /// Inches (the Liberty's power-on default).
    In,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Metres.
    M,
}

impl From<UnitsArg> for Units {
    fn from(u: UnitsArg) -> Self {
        match u {
            UnitsArg::In => Units::Inch,
            UnitsArg::Cm => Units::Centimetre,
            UnitsArg::Mm => Units::Millimetre,
            UnitsArg::M => Units::Metre,
        }
    }
}

/// Arguments of `phalanx import`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Without --layout or --format, a layout named like the input with .layout.json \
(rec.csv -> rec.layout.json) beside it is used, or the input is read as our own format \
when its header is. Units are never guessed: the layout or --units states them. \
Hemisphere mirrors (a receiver jumping to -p while its orientation runs on) are restored \
to the side of the receiver's first sample and flagged m; samples the device reported \
while switching sides (its position filter blends the two) are dropped and counted.")]
pub struct Args {
    /// The file to import.
    pub input: PathBuf,
    /// The layout (phalanx-layout/1 JSON) describing the input's columns.
    #[arg(long, conflicts_with = "format")]
    pub layout: Option<PathBuf>,
    /// A known format instead of a layout.
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// The unit of positions, when the layout does not state it (required for PiMgr).
    #[arg(long, value_enum)]
    pub units: Option<UnitsArg>,
    /// Drop a receiver's record that repeats its previous one bit for bit; without a
    /// frame column, the remaining records are grouped into frames by ascending station.
    #[arg(long = "drop-repeats")]
    pub drop_repeats: bool,
    /// Skip rows that cannot be read (counted and reported by reason) instead of failing.
    #[arg(long = "skip-bad-rows")]
    pub skip_bad_rows: bool,
    /// Leave hemisphere mirrors as they are.
    #[arg(long = "keep-mirrors")]
    pub keep_mirrors: bool,
    /// The rate the frames were taken at, Hz (--format matrix-blocks).
    #[arg(long)]
    pub rate: Option<f64>,
    /// The station the receiver of a matrix-blocks file becomes.
    #[arg(long = "as-station", default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub as_station: u8,
    /// Where to write the recording CSV.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// `rec.csv` -> `rec.layout.json`.
pub fn layout_beside(input: &Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    input.with_file_name(format!("{stem}.layout.json"))
}

/// Whether the file's first line is our recording header.
fn is_our_format(input: &Path) -> bool {
    use std::io::BufRead as _;
    let Ok(file) = std::fs::File::open(input) else {
        return false;
    };
    let mut first = String::new();
    if std::io::BufReader::new(file).read_line(&mut first).is_err() {
        return false;
    }
    let names: Vec<&str> = first
        .trim_start_matches('\u{feff}')
        .trim()
        .split(',')
        .map(str::trim)
        .collect();
    ["frame", "t_s", "station", "x_mm", "azimuth_deg"]
        .iter()
        .all(|c| names.contains(c))
}

/// The source an import reads, from the arguments.
pub fn source_of(
    input: &Path,
    layout: Option<&Path>,
    format: Option<FormatArg>,
    rate: Option<f64>,
    station: u8,
) -> anyhow::Result<ImportSource> {
    if let Some(path) = layout {
        return Ok(ImportSource::Layout(read_layout(path)?));
    }
    match format {
        Some(FormatArg::Pimgr) => return Ok(ImportSource::PiMgr),
        Some(FormatArg::Phalanx) => return Ok(ImportSource::Phalanx),
        Some(FormatArg::Plus) => return Ok(ImportSource::Plus),
        Some(FormatArg::MatrixBlocks) => {
            let Some(rate_hz) = rate else {
                bail!(
                    "{}: --format matrix-blocks needs --rate HZ (the blocks carry no time)",
                    input.display()
                );
            };
            return Ok(ImportSource::MatrixBlocks { rate_hz, station });
        }
        None => {}
    }
    let beside = layout_beside(input);
    if beside.is_file() {
        return Ok(ImportSource::Layout(read_layout(&beside)?));
    }
    if is_our_format(input) {
        return Ok(ImportSource::Phalanx);
    }
    bail!(
        "{}: give --layout LAYOUT.json or --format pimgr|phalanx|matrix-blocks|plus (no {} beside it, and its header is not a recording CSV's)",
        input.display(),
        beside.display()
    )
}

/// Runs `phalanx import`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let source = source_of(
        &args.input,
        args.layout.as_deref(),
        args.format,
        args.rate,
        args.as_station,
    )?;
    let options = ImportOptions {
        units: args.units.map(Units::from),
        drop_repeats: args.drop_repeats,
        skip_bad_rows: args.skip_bad_rows,
        repair_hemisphere: !args.keep_mirrors,
        ..ImportOptions::default()
    };
    let report = import_file(&args.input, &source, &args.output, &options)
        .with_context(|| format!("import {}", args.input.display()))?;
    println!("{report}");
    Ok(())
}
