//! `phalanx fk`.

/// Arguments of `phalanx fk`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("phalanx fk is not built yet")
}
