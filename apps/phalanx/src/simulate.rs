//! `phalanx simulate`.

/// Arguments of `phalanx simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("phalanx simulate is not built yet")
}
