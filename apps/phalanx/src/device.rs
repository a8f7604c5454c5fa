//! `phalanx device …`: serve a simulated Liberty, identify a unit, record from it.

use anyhow::{Context, bail};
use phalanx_core::capture::DeviceSettings;
use phalanx_core::sample::{Frame, MAX_STATION, Station};
use phalanx_liberty::bringup::Progress;
use phalanx_liberty::driver::{self, Driver, DriverConfig, DriverEvent, Link, LinkKind};
use phalanx_liberty::protocol::{Format, Rate, Units};
use phalanx_liberty::settings::{Hemisphere, Settings};
use phalanx_liberty::sim::{LeftState, Pacing, SavedStart, SimConfig};
use phalanx_liberty::source::{self, ReplaySource, SharedSource};
use phalanx_liberty::transport::Transport;
use phalanx_session::RecordingWriter;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Subcommands of `phalanx device`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Serve a simulated Liberty; the first line on stdout is the device path.
    Sim(SimArgs),
    /// Identify the unit and print its WhoAmI, station map and settings.
    Probe(ProbeArgs),
    /// Bring the unit up and record N seconds of continuous output to a recording CSV.
    Record(RecordArgs),
    /// List the serial ports and the Liberty units on USB, one per line: the port
    /// to give (`/dev/ttyUSB0`, `usb:BUS:ADDR`), a tab, what it is.
    List,
}

/// The link options shared by `probe`, `record` and `stream`.
#[derive(Debug, clap::Args)]
pub struct LinkArgs {
    /// The link kind: `usb` (a unit on USB, a tty made for one, a pseudo-terminal) or `rs232`.
    #[arg(long, value_enum, default_value = "usb")]
    link: LinkKind,
    /// Baud rate of an RS-232 link: 38400, 57600 or 115200 (the unit's power-on rate).
    #[arg(long, default_value_t = phalanx_liberty::port::DEFAULT_RS232_BAUD)]
    baud: u32,
}

impl LinkArgs {
    /// The driver's link.
    pub fn link(&self) -> Link {
        self.link.link(self.baud)
    }
}

fn on_off(text: &str) -> Result<bool, String> {
    match text {
        "on" => Ok(true),
        "off" => Ok(false),
        other => Err(format!("{other:?}: expected on or off")),
    }
}

fn rate_hz(text: &str) -> Result<Rate, String> {
    text.parse()
        .ok()
        .and_then(Rate::from_hz)
        .ok_or_else(|| format!("{text:?}: a Liberty samples at 240 (R4) or 120 (R3) Hz"))
}

/// What a lab chooses of the unit: every command that brings one up takes these
/// (`device record`, `stream`).
#[derive(Debug, Clone, clap::Args)]
pub struct SettingsArgs {
    /// Sampling rate, Hz: 240 (`R4`) or 120 (`R3`).
    #[arg(long, default_value = "240", value_parser = rate_hz)]
    rate: Rate,
    /// The hemisphere of operation (p. 33): a zenith `+x` (forward, the unit's
    /// default), `-x`, `+y`, `-y`, `+z` (below the transmitter), `-z`, or `x,y,z`;
    /// or `tracking` (the unit follows each receiver from the hemisphere it starts in).
    #[arg(long, default_value = "+x", value_parser = Hemisphere::parse, allow_hyphen_values = true)]
    hemisphere: Hemisphere,
    /// The unit's adaptive position and attitude filters: `on` (its default,
    /// F 0.2, FLow 0.2, FHigh 0.8, FACTOR 0.95) or `off` (raw poses).
    #[arg(long, default_value = "on", value_parser = on_off, action = clap::ArgAction::Set)]
    filters: bool,
    /// USB output buffering: `on` (the unit's default: no frame lost when the
    /// host is late, frames may come late) or `off` (real-time frames).
    #[arg(long, default_value = "on", value_parser = on_off, action = clap::ArgAction::Set)]
    usb_buffering: bool,
    /// The unit's distortion level (output item 11) in a `distortion` column: `on` or `off`.
    #[arg(long, default_value = "on", value_parser = on_off, action = clap::ArgAction::Set)]
    distortion: bool,
}

impl Default for SettingsArgs {
    fn default() -> Self {
        let s = Settings::default();
        Self {
            rate: s.rate,
            hemisphere: s.hemisphere,
            filters: s.filters,
            usb_buffering: s.usb_buffering,
            distortion: s.distortion,
        }
    }
}

impl SettingsArgs {
    /// The settings.
    pub fn settings(&self) -> Settings {
        Settings {
            rate: self.rate,
            hemisphere: self.hemisphere,
            filters: self.filters,
            usb_buffering: self.usb_buffering,
            distortion: self.distortion,
        }
    }
}

fn format_name(text: &str) -> Result<Format, String> {
    match text {
        "ascii" => Ok(Format::Ascii),
        "binary" => Ok(Format::Binary),
        other => Err(format!("{other:?}: expected ascii or binary")),
    }
}

fn units_name(text: &str) -> Result<Units, String> {
    match text {
        "in" | "inches" => Ok(Units::Inches),
        "cm" => Ok(Units::Centimetres),
        other => Err(format!("{other:?}: expected in or cm")),
    }
}

/// Arguments of `phalanx device sim`.
// Each bool is a command-line switch of its own.
#[allow(clippy::struct_excessive_bools)]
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
    /// The unit powers on as the simulator starts and self-tests this long,
    /// silent (5-10 s on hardware, p. 86), then says `LIBERTY Ready!`.
    #[arg(long, default_value_t = 0.0)]
    boot_s: f64,
    /// No `LIBERTY Ready!` after the self-test (a unit on USB says nothing, p. 86).
    #[arg(long)]
    quiet_boot: bool,
    /// Another program left the unit streaming (continuous output, `C`).
    #[arg(long)]
    left_streaming: bool,
    /// Another program left the unit in this output format: `ascii` or `binary`.
    #[arg(long, value_parser = format_name)]
    left_format: Option<Format>,
    /// Another program left the unit in echo mode (`^E1`).
    #[arg(long)]
    left_echo: bool,
    /// The unit starts up in a saved configuration (slot 1, `^W1`) in these units: `in` or `cm`.
    #[arg(long, value_parser = units_name)]
    saved_units: Option<Units>,
    /// The saved start-up configuration's rate, Hz: 120 or 240.
    #[arg(long, value_parser = rate_hz)]
    saved_rate: Option<Rate>,
    /// The distortion level every receiver reports (output item 11): 0, 1 or 2.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=2))]
    distortion: u8,
    /// Commands the unit does not know, answered `Invalid Command` (a unit of
    /// older firmware): comma-separated, e.g. `O,@B,^E`.
    #[arg(long, value_delimiter = ',', value_parser = command_name)]
    refuse: Vec<u8>,
    /// A unit still busy with each command for this many milliseconds after
    /// executing it: a command arriving meanwhile is ignored (the manual gives no
    /// time for a command to take effect).
    #[arg(long, default_value_t = 0.0)]
    busy_ms: f64,
}

/// A command's reply byte from its name: `O`, `@B`, `^E`.
fn command_name(text: &str) -> Result<u8, String> {
    match text.as_bytes() {
        [b'^', c] if c.is_ascii_alphabetic() => Ok(c.to_ascii_uppercase() & 0x1F),
        [b'@', b'B' | b'b'] => Ok(b'@'),
        [c] if c.is_ascii_alphabetic() => Ok(c.to_ascii_uppercase()),
        _ => Err(format!("{text:?}: expected a command such as O, @B or ^E")),
    }
}

/// Arguments of `phalanx device probe`.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// The port: `usb` (the only Liberty on USB), `usb:BUS:ADDR`, or a device path
    /// (e.g. /dev/ttyS0, or the path `device sim` printed).
    port: String,
    #[command(flatten)]
    link: LinkArgs,
}

/// Arguments of `phalanx device record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The port: `usb`, `usb:BUS:ADDR`, or a device path (see `device probe`).
    port: String,
    /// Seconds of device time to record.
    #[arg(long)]
    seconds: f64,
    /// The recording CSV to write. In a session folder (its own or, for
    /// `trials/`, its parent holds `session.json`), the session's
    /// `device_settings` is updated too.
    #[arg(short = 'o', long = "out")]
    out: PathBuf,
    #[command(flatten)]
    settings: SettingsArgs,
    #[command(flatten)]
    link: LinkArgs,
}

/// Runs a `phalanx device` subcommand.
pub fn run(command: &Command) -> anyhow::Result<()> {
    match command {
        Command::Sim(args) => sim(args),
        Command::Probe(args) => probe(args),
        Command::Record(args) => record(args),
        Command::List => list(),
    }
}

/// Opens a port (`usb`, `usb:BUS:ADDR` or a device path) for `link`.
pub fn open(port: &str, link: &LinkArgs) -> anyhow::Result<Box<dyn Transport>> {
    Ok(phalanx_liberty::port::open(port, link.link())?)
}

/// `device list`: every port a Liberty may be on, one per line (FORMATS.md, "Device discovery").
fn list() -> anyhow::Result<()> {
    let (entries, usb_problem) = phalanx_liberty::port::list();
    let mut stdout = std::io::stdout().lock();
    for entry in &entries {
        writeln!(stdout, "{entry}")?;
    }
    if let Some(problem) = usb_problem {
        eprintln!("phalanx: warning: USB: {problem}");
    }
    if entries.is_empty() {
        eprintln!("no serial port and no Liberty on USB found");
    }
    Ok(())
}

/// The recordings of a session folder in capture order (pivot, reference,
/// landmarks, grasp, trials), or the one recording CSV given.
fn recordings_of(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_owned()];
    }
    let mut files: Vec<PathBuf> = [
        "stylus_pivot.csv",
        "reference.csv",
        "landmarks.csv",
        "grasp.csv",
    ]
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

fn read_frames(file: &Path) -> anyhow::Result<Vec<Frame>> {
    let (frames, warnings) = if file.file_name().is_some_and(|n| n == "landmarks.csv") {
        let (landmarks, warnings) = phalanx_session::read_landmarks(file, None)?;
        (
            landmarks.into_iter().flat_map(|l| l.frames).collect(),
            warnings,
        )
    } else {
        phalanx_session::read_recording(file, None)?
    };
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    Ok(frames)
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
        frames.extend(read_frames(file)?);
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
    use phalanx_synth as synth;
    let config = synth::SimConfig {
        seed,
        ..synth::SimConfig::default()
    };
    let stations: Vec<Station> = config.stations.stations().collect();
    let mut live = synth::LiveSubject::new(synth::Subject::from_id(id, seed), config);
    live.set_activity(synth::Activity::Grasp);
    let frames = source::FnSource::new(move |_| Some(live.next_frame()));
    (source::shared(frames), stations)
}

/// The simulated unit `device sim`'s options describe.
fn sim_config(args: &SimArgs, stations: Vec<Station>) -> anyhow::Result<SimConfig> {
    if !(args.boot_s.is_finite() && (0.0..=600.0).contains(&args.boot_s)) {
        bail!("--boot-s {}: expected seconds from 0 to 600", args.boot_s);
    }
    let pacing = if args.fast {
        Pacing::AsFastAsLinkAllows
    } else {
        Pacing::RealTime
    };
    let mut config = SimConfig::new(stations).with_pacing(pacing);
    if args.boot_s > 0.0 {
        config = config.with_boot(Duration::from_secs_f64(args.boot_s));
        config.ready_message = !args.quiet_boot;
    }
    config = config.left(LeftState {
        format: args.left_format,
        streaming: args.left_streaming,
        echo: args.left_echo,
    });
    if args.saved_units.is_some() || args.saved_rate.is_some() {
        config = config.with_saved(SavedStart::new(
            args.saved_units.unwrap_or_default(),
            args.saved_rate.unwrap_or_default(),
        ));
    }
    config.distortion = args.distortion;
    config.refuse.clone_from(&args.refuse);
    if !(args.busy_ms.is_finite() && (0.0..=5000.0).contains(&args.busy_ms)) {
        bail!(
            "--busy-ms {}: expected milliseconds from 0 to 5000",
            args.busy_ms
        );
    }
    config.busy = Duration::from_secs_f64(args.busy_ms / 1000.0);
    Ok(config)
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
    let config = sim_config(args, stations)?;
    let (mut handle, device) = phalanx_liberty::sim::serve_on_pty(config, src)?;
    let path = device.name();
    let mut stdout = std::io::stdout();
    writeln!(stdout, "{path}")?;
    stdout.flush()?;
    // Our own handle on the device end keeps the pseudo-terminal alive between clients.
    let _keep_open = device;
    let report = handle.join()?;
    eprintln!("simulator ended: {report:?}");
    Ok(())
}

/// Prints a bring-up step on stderr.
fn show_progress(p: &Progress) {
    eprintln!("bring-up: {p}");
}

fn probe(args: &ProbeArgs) -> anyhow::Result<()> {
    let mut t = open(&args.port, &args.link)?;
    let config = DriverConfig {
        link: args.link.link(),
        ..DriverConfig::default()
    };
    let info =
        driver::probe(&mut t, &config, &mut show_progress).with_context(|| args.port.clone())?;
    println!("{}", info.who_am_i().text);
    let stations: Vec<String> = info.stations().iter().map(ToString::to_string).collect();
    println!("stations: {}", stations.join(","));
    for line in info.settings.lines() {
        println!("{line}");
    }
    println!(
        "device_settings: {}",
        serde_json::to_string(&info.device_settings())?
    );
    Ok(())
}

/// Silence after which `record` gives up on a unit that was streaming.
const GIVE_UP: Duration = Duration::from_secs(2);

/// The session folder a recording is written into: the CSV's folder, or for
/// `trials/` its parent, when it holds `session.json`.
fn session_json_of(out: &Path) -> Option<PathBuf> {
    let dir = out.parent()?;
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let here = dir.join(phalanx_session::SESSION_JSON);
    if here.is_file() {
        return Some(here);
    }
    if dir.file_name().is_some_and(|n| n == "trials") {
        let up = dir.parent()?.join(phalanx_session::SESSION_JSON);
        return up.is_file().then_some(up);
    }
    None
}

/// Records what the unit was left at in the session's `session.json`.
fn update_session(out: &Path, settings: &DeviceSettings) -> anyhow::Result<()> {
    let Some(path) = session_json_of(out) else {
        return Ok(());
    };
    let mut meta = phalanx_session::read_session_meta(&path)?;
    meta.device_settings = Some(Box::new(settings.clone()));
    phalanx_session::write_session_meta(&path, &meta)?;
    eprintln!("device_settings recorded in {}", path.display());
    Ok(())
}

fn record(args: &RecordArgs) -> anyhow::Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds {}: expected a positive number", args.seconds);
    }
    let settings = args.settings.settings();
    let t = open(&args.port, &args.link)?;
    let config = DriverConfig {
        link: args.link.link(),
        settings,
        ..DriverConfig::default()
    };
    let mut driver = Driver::start_with_progress(t, config, &mut show_progress)
        .with_context(|| args.port.clone())?;
    let info = driver.info().clone();
    let stations: Vec<String> = info.stations().iter().map(ToString::to_string).collect();
    eprintln!(
        "{}: {}, stations {}",
        args.port,
        info.who_am_i().model,
        stations.join(",")
    );
    for line in info.settings.lines() {
        eprintln!("  {line}");
    }
    let device_settings = info.device_settings();
    eprintln!(
        "device_settings: {}",
        serde_json::to_string(&device_settings)?
    );
    let mut writer = if settings.distortion {
        RecordingWriter::create_with_distortion(&args.out)?
    } else {
        RecordingWriter::create(&args.out)?
    };
    let mut distortion: [Option<u8>; MAX_STATION as usize + 1] = [None; MAX_STATION as usize + 1];
    let started = Instant::now();
    let wall_limit = Duration::from_secs_f64(args.seconds * 2.0 + 10.0);
    let mut last_status = Instant::now();
    let mut written = 0u64;
    let mut disconnected = None;
    let mut device_s = 0.0;
    let mut last_sample = Instant::now();
    'outer: loop {
        // A unit that stopped sending for good (or a replay that ended) ends the recording.
        if started.elapsed() > wall_limit || (written > 0 && last_sample.elapsed() > GIVE_UP) {
            break;
        }
        match driver.events().recv_timeout(Duration::from_millis(50)) {
            Ok(DriverEvent::Sample(s)) => {
                if s.t_s >= args.seconds {
                    break 'outer;
                }
                device_s = s.t_s;
                if settings.distortion {
                    let level = distortion.get(usize::from(s.station)).copied().flatten();
                    writer.write_sample_with_distortion(&s, level)?;
                } else {
                    writer.write_sample(&s)?;
                }
                written += 1;
                last_sample = Instant::now();
            }
            Ok(DriverEvent::Distortion { station, level, .. }) => {
                if let Some(slot) = distortion.get_mut(usize::from(station)) {
                    if level > 0 && *slot != Some(level) {
                        eprintln!("\nwarning: station {station} reports distortion level {level}");
                    }
                    *slot = Some(level);
                }
            }
            Ok(DriverEvent::HemisphereFlip { station, frame }) => {
                eprintln!("\nwarning: station {station} flipped hemisphere at frame {frame}");
            }
            Ok(DriverEvent::DeviceError {
                command,
                station,
                code,
                text,
            }) => {
                eprintln!(
                    "\nwarning: the unit answered {} (station {station}) with {code} ({text})",
                    phalanx_liberty::protocol::printable(&[command])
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
                "\r{device_s:6.1}/{:.1} s  {} frames  {:5.1} Hz  dropped {}  resyncs {}  skipped {} B  rejected {}  distortion {}   ",
                args.seconds,
                s.frames,
                s.rate_hz,
                s.dropped_frames,
                s.resyncs,
                s.skipped_bytes,
                s.rejected_records,
                s.distortion.map_or("-".to_owned(), |d| d.to_string()),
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
    update_session(&args.out, &device_settings)?;
    if let Some(reason) = disconnected {
        bail!(
            "{}: disconnected after {device_s:.2} s of data ({reason}); the {written} samples received are in {}",
            args.port,
            path.display()
        );
    }
    if device_s + 1.0 / 120.0 < args.seconds {
        bail!(
            "{}: only {device_s:.2} s of data arrived (the unit fell silent or never streamed); \
             the {written} samples received are in {}",
            args.port,
            path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use phalanx_core::math::Vector3;
    use phalanx_core::pose::{Euler, Pose, angle_between};
    use phalanx_liberty::sim::{Fault, SimHandle};
    use phalanx_liberty::transport::SerialTransport;

    fn serve(
        src: SharedSource,
        stations: Vec<Station>,
        pacing: Pacing,
    ) -> (SimHandle, SerialTransport) {
        phalanx_testkit::sim_on_pty_shared(SimConfig::new(stations).with_pacing(pacing), src)
    }

    fn args(port: &str, seconds: f64, out: &Path) -> RecordArgs {
        RecordArgs {
            port: port.to_owned(),
            seconds,
            out: out.to_owned(),
            settings: SettingsArgs::default(),
            link: LinkArgs {
                link: LinkKind::Usb,
                baud: 115_200,
            },
        }
    }

    #[test]
    fn an_rs232_baud_the_liberty_does_not_run_at_is_refused_with_the_three_it_does() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = args("/dev/ttyS0", 1.0, &dir.path().join("out.csv"));
        a.link = LinkArgs {
            link: LinkKind::Rs232,
            baud: 9_600,
        };
        let err = format!("{:#}", record(&a).unwrap_err());
        assert!(err.contains("38400, 57600 or 115200"), "{err}");
    }

    #[test]
    fn a_pseudo_terminal_is_probed_as_a_usb_link_and_as_rs232() {
        let (src, stations) = live_source("A", 1);
        let (_sim, device) = serve(src, stations, Pacing::AsFastAsLinkAllows);
        for link in [LinkKind::Usb, LinkKind::Rs232] {
            let args = ProbeArgs {
                port: device.name(),
                link: LinkArgs { link, baud: 57_600 },
            };
            probe(&args).unwrap();
        }
    }

    #[test]
    fn a_recording_replayed_through_the_simulator_records_back_equal() {
        let dir = tempfile::tempdir().unwrap();
        let original = dir.path().join("grasp.csv");
        let mut w = RecordingWriter::create(&original).unwrap();
        let n = 480u32;
        for i in 0..n {
            let t = f64::from(i) / 240.0;
            let mut f = Frame::new(u64::from(i), t);
            for s in [1u8, 2, 4] {
                if s == 2 && i % 40 == 3 {
                    continue;
                }
                let p = Vector3::new(250.0 + 10.0 * t.sin(), f64::from(s) * 10.0, 30.0 - t);
                f.insert(
                    s,
                    Pose::from_liberty(p, Euler::from_deg(20.0 * t, -10.0, 5.0 * f64::from(s))),
                    None,
                );
            }
            w.write_frame(&f).unwrap();
        }
        w.finish().unwrap();
        let (src, stations) = replay_source(&original).unwrap();
        assert_eq!(stations, vec![1, 2, 4]);
        let (_sim, device) = serve(src, stations, Pacing::AsFastAsLinkAllows);
        let out = dir.path().join("back.csv");
        // The last frame is the one at `seconds`: everything before it is recorded.
        record(&args(&device.name(), f64::from(n - 1) / 240.0, &out)).unwrap();
        let (want, _) = phalanx_session::read_recording(&original, None).unwrap();
        let (got, _) = phalanx_session::read_recording(&out, None).unwrap();
        assert_eq!(got.len(), want.len() - 1);
        for (g, w) in got.iter().zip(&want) {
            assert!((g.t_s - w.t_s).abs() < 1e-9);
            assert_eq!(
                g.stations().collect::<Vec<_>>(),
                w.stations().collect::<Vec<_>>()
            );
            for (a, b) in g.samples.iter().zip(&w.samples) {
                // The CSV's 6 decimals, then f32 centimetres on the link.
                assert!((a.pose.translation - b.pose.translation).norm() < 1e-4);
                assert!(angle_between(&a.pose.rotation, &b.pose.rotation) < 1e-6);
            }
        }
    }

    #[test]
    fn a_pulled_cable_leaves_a_complete_readable_recording() {
        let (src, stations) = live_source("B", 3);
        let (sim, device) = serve(src, stations, Pacing::RealTime);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("grasp.csv");
        let a = args(&device.name(), 30.0, &out);
        let recorder = std::thread::spawn(move || record(&a));
        // Bring-up (every setting read back) takes about half a second; then 0.7 s of data.
        std::thread::sleep(Duration::from_millis(1200));
        sim.inject(Fault::Disconnect);
        let pulled = Instant::now();
        let result = recorder.join().unwrap();
        let took = pulled.elapsed();
        let err = result.unwrap_err().to_string();
        assert!(err.contains("disconnected"), "{err}");
        // Reported, the unit stopped and the file finished well within a second.
        assert!(took < Duration::from_millis(500), "{took:?}");
        let (frames, warnings) = phalanx_session::read_recording(&out, None).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        assert!(frames.len() > 48, "{} frames", frames.len());
        assert!(
            frames.windows(2).all(|w| w[1].frame == w[0].frame + 1),
            "no frame lost"
        );
        drop(device);
    }
}
