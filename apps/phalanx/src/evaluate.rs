//! `phalanx evaluate`.

/// Arguments of `phalanx evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("phalanx evaluate is not built yet")
}
