//! `phalanx repair-hemisphere`: hemisphere mirrors found and undone in a recording CSV
//! of our own format (a `device record` file, say), every other column and flag kept.

use anyhow::{Context as _, bail};
use phalanx_session::import::{ImportOptions, ImportSource, import_file};
use std::path::PathBuf;

/// Arguments of `phalanx repair-hemisphere`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
A receiver whose position jumps to about -p while its orientation runs on smoothly has \
crossed the hemisphere the device was set to. Which side is the true one cannot be told \
from that receiver alone: it is decided for each continuous run from the whole recording \
(docs/METHODS.md section 13): a run that never crossed is where the device reports it; \
a run that crossed takes the side on which its distance to another receiver is plausible \
(two receivers of one limb are nearer each other than to the transmitter); failing that, \
the side that keeps most of it inside --hemisphere, when given. Restored rows are flagged \
m; samples reported while the device switched sides (its position filter blends p and -p) \
are dropped. A run whose side nothing decides is left as reported, flagged h, with a \
warning: `phalanx joint` and `model build` refuse it. A recording without mirrors is \
written back unchanged.")]
pub struct Args {
    /// The recording CSV (FORMATS.md).
    pub input: PathBuf,
    /// Where to write the repaired recording.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// The hemisphere zenith the device was set to (`X,Y,Z`, e.g. `1,0,0`, the Liberty's
    /// power-on default), if the receivers worked inside it.
    #[arg(long, value_name = "X,Y,Z")]
    pub hemisphere: Option<String>,
}

/// `X,Y,Z` as a non-zero vector.
fn zenith(text: &str) -> anyhow::Result<[f64; 3]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let mut v = [0.0; 3];
    if parts.len() != 3 {
        bail!("--hemisphere {text:?}: give three numbers X,Y,Z");
    }
    for (slot, part) in v.iter_mut().zip(&parts) {
        *slot = part
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--hemisphere {text:?}: {part:?} is not a number"))?;
    }
    if v.iter().all(|x| *x == 0.0) {
        bail!(
            "--hemisphere {text:?}: a zero zenith is hemisphere tracking, which folds nothing: give the zenith the device was set to"
        );
    }
    Ok(v)
}

/// Runs `phalanx repair-hemisphere`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let options = ImportOptions {
        hemisphere: args.hemisphere.as_deref().map(zenith).transpose()?,
        ..ImportOptions::default()
    };
    let report = import_file(&args.input, &ImportSource::Phalanx, &args.output, &options)
        .with_context(|| format!("repair-hemisphere {}", args.input.display()))?;
    println!("{report}");
    if report.ambiguous() > 0 {
        eprintln!(
            "phalanx: warning: {}: the hemisphere side of {} samples is ambiguous; left as reported, flagged h",
            args.input.display(),
            report.ambiguous()
        );
    }
    Ok(())
}
