//! `phalanx ik`.

/// Arguments of `phalanx ik`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("phalanx ik is not built yet")
}
