//! `phalanx repair-hemisphere`: hemisphere mirrors found and undone in a recording CSV
//! of our own format (a `device record` file, say), every other column and flag kept.

use anyhow::Context as _;
use phalanx_session::import::{ImportOptions, ImportSource, import_file};
use std::path::PathBuf;

/// Arguments of `phalanx repair-hemisphere`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
A receiver whose position jumps to about -p while its orientation runs on smoothly has \
crossed the hemisphere the device was set to: the continuous side (the side of the \
receiver's first sample) is restored and the rows are flagged m. Samples reported while \
the device switched sides (its position filter blends p and -p) are dropped. A recording \
without mirrors is written back unchanged.")]
pub struct Args {
    /// The recording CSV (FORMATS.md).
    pub input: PathBuf,
    /// Where to write the repaired recording.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Runs `phalanx repair-hemisphere`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let report = import_file(
        &args.input,
        &ImportSource::Phalanx,
        &args.output,
        &ImportOptions::default(),
    )
    .with_context(|| format!("repair-hemisphere {}", args.input.display()))?;
    println!("{report}");
    Ok(())
}
