//! `phalanx model …`.

/// Subcommands of `phalanx model`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {}

pub fn run(command: &Command) -> anyhow::Result<()> {
    match *command {}
}
