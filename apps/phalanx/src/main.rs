//! The `phalanx` command line (FORMATS.md): every step of the method as a command on files.

mod angles;
mod batch;
mod device;
mod evaluate;
mod evaluate_ik;
mod export;
mod fk;
mod hand_angles;
mod hand_batch;
mod hand_model;
mod hand_track;
mod ik;
mod import;
mod joint;
mod model;
mod pivot;
mod repair;
mod simulate;
mod stream;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Skeletal finger models from a Polhemus Liberty, and two-receiver finger tracking.
#[derive(Debug, Parser)]
#[command(name = "phalanx", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write a simulated session folder, with truth.json and truth/.
    Simulate(simulate::Args),
    /// Build or inspect the skeletal finger model.
    #[command(subcommand)]
    Model(model::Command),
    /// Joint positions from the receivers on every segment.
    Fk(fk::Args),
    /// Joint positions from the dorsum and distal receivers alone.
    Ik(ik::Args),
    /// Build both models and print the thesis-style tables (with truth: errors too).
    Evaluate(evaluate::Args),
    /// Talk to a Liberty, or serve a simulated one.
    #[command(subcommand)]
    Device(device::Command),
    /// Joint angles (flexion, abduction, rotation; ISB JCS for the hand) of a recording.
    #[command(long_about = angles::LONG_ABOUT)]
    Angles(angles::Args),
    /// Write a joints.csv as C3D or TRC, or an angles.csv as MOT, for the lab's tools.
    Export(export::Args),
    /// Stream the live finger over OpenIGTLink from a real or simulated Liberty.
    Stream(stream::Args),
    /// Model, evaluation, angles and exports of every session folder under a root.
    Batch(batch::Args),
    /// Turn another tool's export (a layout, PiMgr's CSV) into a recording CSV.
    Import(import::Args),
    /// One functional joint between any two receivers: SCoRE centre, SARA axis, range.
    Joint(joint::Args),
    /// Find and undo hemisphere mirrors in a recording CSV.
    RepairHemisphere(repair::Args),
    /// Stylus pivot calibration of one receiver: its tip and the pivot point.
    Pivot(pivot::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(&args),
        Command::Model(cmd) => model::run(&cmd),
        Command::Fk(args) => fk::run(&args),
        Command::Ik(args) => ik::run(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Device(cmd) => device::run(&cmd),
        Command::Angles(args) => angles::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Stream(args) => stream::run(&args),
        Command::Batch(args) => batch::run(&args),
        Command::Import(args) => import::run(&args),
        Command::Joint(args) => joint::run(&args),
        Command::RepairHemisphere(args) => repair::run(&args),
        Command::Pivot(args) => pivot::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A result that cannot be right (FORMATS.md): its own status, 3.
        Err(err) if err.downcast_ref::<fk::CannotBeRight>().is_some() => {
            eprintln!("phalanx: {err}");
            ExitCode::from(3)
        }
        Err(err) => {
            eprintln!("phalanx: {}", one_line(&err));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, as `{:#}` prints them, but a cause whose text
/// the line already holds (an error that shows its source in its own message, as the
/// session's readers do) not said twice.
fn one_line(err: &anyhow::Error) -> String {
    let mut line = err.to_string();
    for cause in err.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}
