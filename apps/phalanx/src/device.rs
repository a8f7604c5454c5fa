//! `phalanx device …`: serve a simulated Liberty, identify a unit, record from it.

use anyhow::{Context, bail};
use phalanx_core::sample::{Frame, Station};
use phalanx_liberty::driver::{self, Driver, DriverConfig, DriverEvent, Link};
use phalanx_liberty::sim::{Pacing, SimConfig, SimulatedLiberty};
use phalanx_liberty::source::{self, ReplaySource, SharedSource};
use phalanx_liberty::transport::{SerialTransport, Transport};
use phalanx_session::RecordingWriter;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Subcommands of `phalanx device`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Serve a simulated Liberty; the first line on stdout is the device path.
    Sim(SimArgs),
    /// Identify the unit and print its WhoAmI and station map.
    Probe(ProbeArgs),
    /// Bring the unit up and record N seconds of continuous output to a recording CSV.
    Record(RecordArgs),
}

/// The link options shared by `probe` and `record`.
#[derive(Debug, clap::Args)]
pub struct LinkArgs {
    /// The link kind: `usb` (also a pseudo-terminal) or `rs232`.
    #[arg(long, default_value = "usb", value_parser = ["usb", "rs232"])]
    link: String,
    /// Baud rate of an RS-232 link.
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
}

impl LinkArgs {
    fn link(&self) -> Link {
        if self.link == "rs232" {
            Link::Rs232 { baud: self.baud }
        } else {
            Link::Usb
        }
    }
}

/// Arguments of `phalanx device sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Serve on a new pseudo-terminal (the only way served so far).
    #[arg(long)]
    pty: bool,
    /// Replay a session folder (its recordings in capture order) or one recording CSV.
    #[arg(long, conflicts_with = "subject")]
    replay: Option<PathBuf>,
    /// Stream a live simulated subject (A-E or any other id for a random one).
    #[arg(long)]
    subject: Option<String>,
    /// Seed of the simulated subject.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output as fast as the link takes it instead of at 240/120 Hz.
    #[arg(long)]
    fast: bool,
}

/// Arguments of `phalanx device probe`.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// The serial device path (e.g. /dev/ttyUSB0, or the path `device sim` printed).
    port: String,
    #[command(flatten)]
    link: LinkArgs,
}

/// Arguments of `phalanx device record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The serial device path.
    port: String,
    /// Seconds of device time to record.
    #[arg(long)]
    seconds: f64,
    /// The recording CSV to write.
    #[arg(short = 'o', long = "out")]
    out: PathBuf,
    #[command(flatten)]
    link: LinkArgs,
}

/// Runs a `phalanx device` subcommand.
pub fn run(command: &Command) -> anyhow::Result<()> {
    match command {
        Command::Sim(args) => sim(args),
        Command::Probe(args) => probe(args),
        Command::Record(args) => record(args),
    }
}

fn open(port: &str, link: &LinkArgs) -> anyhow::Result<SerialTransport> {
    Ok(SerialTransport::open(port, link.baud)?)
}

fn recordings_of(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_owned()];
    }
    let mut files: Vec<PathBuf> = ["stylus_pivot.csv", "reference.csv", "grasp.csv"]
        .iter()
        .map(|f| path.join(f))
        .filter(|p| p.is_file())
        .collect();
    if let Ok(dir) = std::fs::read_dir(path.join("trials")) {
        let mut trials: Vec<PathBuf> = dir
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "csv"))
            .collect();
        trials.sort();
        files.extend(trials);
    }
    files
}

fn replay_source(path: &Path) -> anyhow::Result<(SharedSource, Vec<Station>)> {
    let files = recordings_of(path);
    if files.is_empty() {
        bail!(
            "{}: no recording to replay (expected a recording CSV, or a session folder with grasp.csv)",
            path.display()
        );
    }
    let mut frames: Vec<Frame> = Vec::new();
    for file in &files {
        let (f, warnings) = phalanx_session::read_recording(file, None)?;
        for w in warnings {
            eprintln!("phalanx: warning: {w}");
        }
        frames.extend(f);
    }
    let mut stations: Vec<Station> = frames.iter().flat_map(Frame::stations).collect();
    stations.sort_unstable();
    stations.dedup();
    eprintln!(
        "replaying {} frames of stations {:?} from {} file(s)",
        frames.len(),
        stations,
        files.len()
    );
    Ok((source::shared(ReplaySource::new(frames)), stations))
}

fn live_source(id: &str, seed: u64) -> (SharedSource, Vec<Station>) {
    use phalanx_core::synth;
    let config = synth::SimConfig {
        seed,
        ..synth::SimConfig::default()
    };
    let stations: Vec<Station> = config.stations.stations().collect();
    let mut live = synth::LiveSubject::new(synth::Subject::from_id(id, seed), config);
    live.set_activity(synth::Activity::Grasp);
    (source::shared(live), stations)
}

fn sim(args: &SimArgs) -> anyhow::Result<()> {
    if !args.pty {
        bail!("phalanx device sim: say --pty (a pseudo-terminal is the only link served)");
    }
    let (src, stations) = match (&args.replay, &args.subject) {
        (Some(path), _) => replay_source(path)?,
        (None, Some(id)) => live_source(id, args.seed),
        (None, None) => live_source("A", args.seed),
    };
    let (controller, device) = SerialTransport::pty_pair()?;
    let path = device.name();
    let pacing = if args.fast {
        Pacing::AsFastAsLinkAllows
    } else {
        Pacing::RealTime
    };
    let config = SimConfig::new(stations).with_pacing(pacing);
    let mut handle = SimulatedLiberty::new(config, src)
        .spawn(controller.with_write_stall(Duration::from_millis(50)))
        .context("cannot start the simulator thread")?;
    let mut stdout = std::io::stdout();
    writeln!(stdout, "{path}")?;
    stdout.flush()?;
    // Our own handle on the device end keeps the pseudo-terminal alive between clients.
    let _keep_open = device;
    let report = handle.join()?;
    eprintln!("simulator ended: {report:?}");
    Ok(())
}

fn probe(args: &ProbeArgs) -> anyhow::Result<()> {
    let mut t = open(&args.port, &args.link)?;
    let config = DriverConfig {
        link: args.link.link(),
        ..DriverConfig::default()
    };
    let info = driver::probe(&mut t, &config).with_context(|| args.port.clone())?;
    println!("{}", info.who_am_i.text);
    let stations: Vec<String> = info.stations().iter().map(ToString::to_string).collect();
    println!("stations: {}", stations.join(","));
    Ok(())
}

fn record(args: &RecordArgs) -> anyhow::Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds {}: expected a positive number", args.seconds);
    }
    let t = open(&args.port, &args.link)?;
    let config = DriverConfig {
        link: args.link.link(),
        ..DriverConfig::default()
    };
    let mut driver = Driver::start(Box::new(t), config).with_context(|| args.port.clone())?;
    let stations: Vec<String> = driver
        .info()
        .stations()
        .iter()
        .map(ToString::to_string)
        .collect();
    eprintln!(
        "{}: {}, stations {}",
        args.port,
        driver.info().who_am_i.model,
        stations.join(",")
    );
    let mut writer = RecordingWriter::create(&args.out)?;
    let started = Instant::now();
    let wall_limit = Duration::from_secs_f64(args.seconds * 2.0 + 10.0);
    let mut last_status = Instant::now();
    let mut written = 0u64;
    let mut disconnected = None;
    let mut device_s = 0.0;
    'outer: loop {
        if started.elapsed() > wall_limit {
            break;
        }
        match driver.events().recv_timeout(Duration::from_millis(50)) {
            Ok(DriverEvent::Sample(s)) => {
                if s.t_s >= args.seconds {
                    break 'outer;
                }
                device_s = s.t_s;
                writer.write_sample(&s)?;
                written += 1;
            }
            Ok(DriverEvent::HemisphereFlip { station, frame }) => {
                eprintln!("\nwarning: station {station} flipped hemisphere at frame {frame}");
            }
            Ok(DriverEvent::DeviceError {
                command,
                station,
                code,
            }) => {
                eprintln!(
                    "\nwarning: the unit answered {:?} (station {station}) with {code}",
                    char::from(command)
                );
            }
            Ok(DriverEvent::Silent { since_last_byte }) => {
                eprintln!("\nwarning: no data for {} ms", since_last_byte.as_millis());
            }
            Ok(DriverEvent::Disconnected { reason, .. }) => {
                disconnected = Some(reason);
                break;
            }
            Ok(_) | Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_status.elapsed() > Duration::from_millis(500) {
            let s = driver.stats();
            eprint!(
                "\r{device_s:6.1}/{:.1} s  {} frames  {:5.1} Hz  dropped {}  resyncs {}  skipped {} B  rejected {}   ",
                args.seconds,
                s.frames,
                s.rate_hz,
                s.dropped_frames,
                s.resyncs,
                s.skipped_bytes,
                s.rejected_records
            );
            last_status = Instant::now();
        }
    }
    driver.stop();
    let stats = driver.stats();
    let path = writer.finish()?;
    eprintln!(
        "\n{written} samples ({:.2} s) written to {}; {} frames, {} dropped, {} resyncs, {} bytes skipped, {} rejected",
        device_s,
        path.display(),
        stats.frames,
        stats.dropped_frames,
        stats.resyncs,
        stats.skipped_bytes,
        stats.rejected_records
    );
    if let Some(reason) = disconnected {
        bail!(
            "{}: disconnected after {device_s:.2} s of data ({reason}); the {written} samples received are in {}",
            args.port,
            path.display()
        );
    }
    if device_s + 1.0 / 120.0 < args.seconds {
        bail!(
            "{}: only {device_s:.2} s of data arrived in {:.0} s; the {written} samples received are in {}",
            args.port,
            wall_limit.as_secs_f64(),
            path.display()
        );
    }
    Ok(())
}
