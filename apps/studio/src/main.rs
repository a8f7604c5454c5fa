//! phalanx-studio: the guided capture session and the live 3D finger.

use anyhow::Context;
use clap::Parser;
use phalanx_liberty::driver::Link;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::{Studio, StudioConfig};
use std::path::PathBuf;

/// The guided capture session: runs on a simulated Liberty unless `--port` is given.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// A Liberty's serial device (e.g. /dev/ttyUSB0); without it, a simulated device.
    #[arg(long)]
    port: Option<String>,
    /// The Liberty's link: `usb` (also a pseudo-terminal) or `rs232`.
    #[arg(long, default_value = "usb", value_parser = ["usb", "rs232"])]
    link: String,
    /// The serial port's baud rate (what an RS-232 link carries).
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// The session folder to record into (default: sessions/<subject>-<unix time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The subject identifier (simulated: `A`-`E` are the preset subjects).
    #[arg(long, default_value = "A")]
    subject: String,
    /// The simulated device's noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The simulated device's speed, a multiple of real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let device = match args.port {
        Some(path) => DeviceChoice::Port {
            path,
            link: if args.link == "rs232" {
                Link::Rs232 { baud: args.baud }
            } else {
                Link::Usb
            },
            baud: args.baud,
        },
        None => DeviceChoice::Simulated {
            subject: args.subject.clone(),
            seed: args.seed,
            speed: args.speed,
        },
    };
    let dir = args.out.unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from("sessions").join(format!("{}-{secs}", args.subject))
    });
    let config = StudioConfig {
        device,
        dir,
        subject: args.subject,
    };
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("phalanx-studio")
            .with_inner_size([1400.0, 860.0]),
        ..Default::default()
    };
    let studio = Studio::start(&config).context("cannot start the session")?;
    eframe::run_native(
        "phalanx-studio",
        options,
        Box::new(|_cc| Ok(Box::new(studio))),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
}
