//! phalanx-studio: the guided capture session and the live 3D finger.

use anyhow::Context;
use clap::Parser;
use phalanx_core::digit::Digit;
use phalanx_liberty::driver::LinkKind;
use phalanx_session::protocol::Step;
use phalanx_session::protocol::hand::{HandStep, PassStep};
use phalanx_studio::autopilot::Autopilot;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::session::{Command, IgtlRequest};
use phalanx_studio::{Studio, StudioConfig};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The guided capture session: runs on a simulated Liberty unless `--port` is given.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// A Liberty's port: `usb` (the only Liberty on USB), `usb:BUS:ADDR`, or a
    /// device path (e.g. /dev/ttyS0); without it, a simulated device.
    #[arg(long)]
    port: Option<String>,
    /// The Liberty's link: `usb` (a unit on USB, a tty made for one, a pseudo-terminal) or `rs232`.
    #[arg(long, value_enum, default_value = "usb")]
    link: LinkKind,
    /// The RS-232 baud rate: 38400, 57600 or 115200 (the unit's power-on rate).
    #[arg(long, default_value_t = phalanx_liberty::port::DEFAULT_RS232_BAUD)]
    baud: u32,
    /// The session folder (default: a new <subject>-<unix time> in the per-user
    /// data folder: $XDG_DATA_HOME/phalanx/sessions or
    /// ~/.local/share/phalanx/sessions on Linux, ~/Library/Application
    /// Support/phalanx/sessions on macOS, %APPDATA%\phalanx\sessions on
    /// Windows). A folder that already holds a session (its session.json) is
    /// reopened where it stopped: finished steps done, unfinished recordings
    /// recovered.
    #[arg(long, visible_alias = "session")]
    out: Option<PathBuf>,
    /// The subject identifier (simulated: `A`-`E` are the preset subjects). A
    /// reopened session keeps its own.
    #[arg(long, default_value = "A")]
    subject: String,
    /// The simulated device's seed (default 1). A reopened simulated session
    /// keeps its own (the folder's simulator.json).
    #[arg(long)]
    seed: Option<u64>,
    /// The simulated device's speed, a multiple of real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// No window: the same device, session and recorder threads, with an
    /// autopilot pressing the buttons as the simulated subject follows the
    /// instructions. Prints a status line every 100 ms; simulated device only.
    #[arg(long)]
    headless: bool,
    /// With a window: the autopilot presses the buttons while you watch (a
    /// demonstration of the whole session; simulated device only).
    #[arg(long, conflicts_with = "headless")]
    autopilot: bool,
    /// With --headless: stop once this step is done (`trials`: one trial recorded).
    #[arg(long, value_enum, default_value = "trials")]
    until: Until,
    /// Start the 3D view with the joint centres and axes shown (its checkbox).
    #[arg(long)]
    joints: bool,
    /// The digits of the session: `all`, a list such as `thumb,index,middle`,
    /// or one digit (`index`: the single-finger session, the default). Several
    /// digits make a whole-hand session (HAND.md): the simulated device
    /// becomes a whole hand on a 16-station unit. A reopened folder keeps its own.
    #[arg(long, default_value = "index")]
    digits: String,
    /// Stream the live finger over OpenIGTLink on this port (on this computer's
    /// loopback) from the start, as the setup and trial steps' switch does.
    #[arg(long)]
    igtl: Option<u16>,
}

/// The step after which `--headless` stops (`--until`), by its short name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Until {
    /// The setup step.
    Setup,
    /// The stylus pivot.
    Pivot,
    /// The reference posture.
    Reference,
    /// The four landmarks.
    Landmarks,
    /// The grasp cycles.
    Grasp,
    /// The model built.
    Model,
    /// One trial recorded.
    Trials,
}

impl From<Until> for Step {
    fn from(until: Until) -> Self {
        match until {
            Until::Setup => Step::Setup,
            Until::Pivot => Step::StylusPivot,
            Until::Reference => Step::Reference,
            Until::Landmarks => Step::Landmarks,
            Until::Grasp => Step::Grasp,
            Until::Model => Step::Model,
            Until::Trials => Step::Trials,
        }
    }
}

/// `--digits`: `all` or a comma-separated list of digit names.
fn parse_digits(text: &str) -> Result<Vec<Digit>, String> {
    if text == "all" {
        return Ok(Digit::ALL.to_vec());
    }
    text.split(',')
        .map(|d| d.trim().parse::<Digit>().map_err(|e| e.to_string()))
        .collect()
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let dir = args.out.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        phalanx_studio::paths::sessions_dir().join(format!("{}-{secs}", args.subject))
    });
    // Shown in full in the setup step and the status bar, wherever the studio was started.
    let dir = phalanx_studio::paths::absolute(&dir);
    // A reopened session is of its own subject, whom the simulated device must be.
    let subject = match saved_subject(&dir)? {
        Some(saved) => {
            if saved != args.subject {
                eprintln!(
                    "{}: reopening the session of subject {saved}",
                    dir.display()
                );
            }
            saved
        }
        None => args.subject.clone(),
    };
    // ... and of its own simulated subject: a random subject is made from its seed.
    let seed = match (saved_seed(&dir)?, args.seed) {
        (Some(saved), Some(asked)) if saved != asked => {
            eprintln!(
                "{}: reopening the session simulated with seed {saved}, not {asked}",
                dir.display()
            );
            saved
        }
        (Some(saved), _) => saved,
        (None, asked) => asked.unwrap_or(1),
    };
    let device = match &args.port {
        Some(_) if args.headless || args.autopilot => {
            anyhow::bail!(
                "--headless and --autopilot drive the simulated subject; they cannot be used with --port"
            )
        }
        Some(path) => DeviceChoice::Port {
            path: path.clone(),
            link: args.link.link(args.baud),
            baud: args.baud,
            settings: phalanx_liberty::settings::Settings::default(),
        },
        None => DeviceChoice::Simulated {
            subject: subject.clone(),
            seed,
            speed: args.speed,
        },
    };
    let config = StudioConfig {
        device,
        dir,
        subject,
    };
    let digits = parse_digits(&args.digits).map_err(|e| anyhow::anyhow!("--digits: {e}"))?;
    let studio = Studio::start_with_digits(&config, &digits).context("cannot start the session")?;
    if let Some(port) = args.igtl {
        studio.command(Command::Igtl(Some(IgtlRequest {
            port,
            all_interfaces: false,
        })));
    }
    if matches!(config.device, DeviceChoice::Simulated { .. }) {
        save_seed(&config.dir, seed)?;
    }
    if args.headless {
        return headless(studio, args.until.into());
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("phalanx-studio")
            .with_inner_size([1400.0, 860.0]),
        ..Default::default()
    };
    let studio = if args.autopilot {
        studio.with_autopilot()
    } else {
        studio
    };
    let studio = if args.joints {
        studio.with_joints_shown()
    } else {
        studio
    };
    eframe::run_native(
        "phalanx-studio",
        options,
        Box::new(|_cc| Ok(Box::new(studio))),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
}

fn saved_subject(dir: &Path) -> anyhow::Result<Option<String>> {
    let path = dir.join(phalanx_session::SESSION_JSON);
    if !path.is_file() {
        return Ok(None);
    }
    if phalanx_session::hand::is_hand_folder(dir) {
        return Ok(Some(phalanx_session::hand::read_hand_meta(&path)?.subject));
    }
    Ok(Some(phalanx_session::read_session_meta(&path)?.subject))
}

/// The file of a session folder that names the simulated device's seed. Not
/// part of FORMATS.md: only the studio reads it, and a folder without it (a
/// real tracker's, another tool's) is opened as before.
const SIMULATOR_JSON: &str = "simulator.json";

fn saved_seed(dir: &Path) -> anyhow::Result<Option<u64>> {
    let path = dir.join(SIMULATOR_JSON);
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read it", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}:{}: not JSON: {e}", path.display(), e.line()))?;
    let seed = value
        .get("seed")
        .and_then(serde_json::Value::as_u64)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: field seed: missing or not a whole number",
                path.display()
            )
        })?;
    Ok(Some(seed))
}

/// Writes simulator.json (whole or not at all: the `.partial` rule, synced)
/// unless the folder already has it.
fn save_seed(dir: &Path, seed: u64) -> anyhow::Result<()> {
    let path = dir.join(SIMULATOR_JSON);
    if path.is_file() {
        return Ok(());
    }
    let text = format!("{}\n", serde_json::json!({ "seed": seed }));
    phalanx_session::atomic::write_atomic(&path, text.as_bytes())?;
    Ok(())
}

/// Whether a whole-hand session has done `until`: the first pass's step for
/// the single-finger step names, the hand's model, a trial recorded.
fn hand_done(h: &phalanx_studio::hand::HandView, until: Step) -> bool {
    let done = |s: HandStep| h.steps.iter().any(|&(x, d)| x == s && d);
    let first = h.plan.as_ref().ok().map(|p| p.digits[0]);
    let pass = |s: PassStep| first.is_some_and(|d| done(HandStep::Pass(d, s)));
    match until {
        Step::Setup => done(HandStep::Setup),
        Step::StylusPivot => done(HandStep::StylusPivot),
        Step::Reference => pass(PassStep::Reference),
        Step::Landmarks => pass(PassStep::Landmarks),
        Step::Grasp => pass(PassStep::Grasp),
        Step::Model => done(HandStep::Model),
        Step::Trials => !h.trials.is_empty(),
    }
}

/// How often the headless run reports.
const REPORT_EVERY: Duration = Duration::from_millis(100);

/// Runs the session without a window until `until` is done, printing on
/// stdout what it does: `resumed …` once when the folder was reopened, `step
/// <title>` at each step, and a `status` line every 100 ms with the frames the
/// session thread received, handed to the recorder and the recorder wrote.
fn headless(mut studio: Studio, until: Step) -> anyhow::Result<()> {
    let mut pilot = Autopilot::default();
    let mut step = None;
    let mut hand_step = None;
    let mut message = None;
    let mut last_report = Instant::now();
    if let Some(r) = &studio.live().resumed {
        println!("resumed {r}");
    }
    let outcome = loop {
        std::thread::sleep(Duration::from_millis(2));
        let l = studio.live();
        let command = pilot.next(&l, studio.commands_sent());
        let p = &l.protocol;
        if let Some(h) = &l.hand {
            if hand_step != Some(h.current) {
                hand_step = Some(h.current);
                println!("step {}", h.current);
            }
        } else if step != Some(p.current()) {
            step = Some(p.current());
            println!("step {}", p.current());
        }
        if message != l.message {
            message.clone_from(&l.message);
            if let Some(m) = &message {
                println!("message {m}");
            }
        }
        let (written, recorder_error) = (l.recorder.frames_written, l.recorder.error.clone());
        if last_report.elapsed() >= REPORT_EVERY {
            last_report = Instant::now();
            println!(
                "status step={} phase={:?} step_frames={} cycles={} received={} recorded={} written={} dropped={}",
                p.current().title().to_lowercase().replace(' ', "_"),
                p.phase(),
                p.frames(p.current()),
                p.cycles(),
                l.frames_received,
                l.frames_recorded,
                written,
                l.device.dropped,
            );
        }
        let done = match &l.hand {
            Some(h) => hand_done(h, until),
            None if until == Step::Trials => !p.trials().is_empty(),
            None => p.is_done(until),
        };
        if let Some(Some(Err(e))) = l.hand.as_ref().map(|h| &h.model) {
            break Err(anyhow::anyhow!("the hand model could not be built: {e}"));
        }
        if done {
            break Ok(());
        }
        if let Some(e) = recorder_error {
            break Err(anyhow::anyhow!("recording failed: {e}"));
        }
        if let Some(e) = &l.device_error {
            break Err(anyhow::anyhow!("device failed: {e}"));
        }
        if let Some(Err(e)) = p.model() {
            break Err(anyhow::anyhow!("the model could not be built: {e}"));
        }
        drop(l);
        if let Some(c) = command {
            studio.command(c);
        }
    };
    studio.shutdown();
    let l = studio.live();
    let written = studio.recorder_stats().frames_written;
    if let Some(h) = &l.hand {
        for (d, r) in &h.reports {
            println!(
                "digit {d} lengths_mm={:.1},{:.1},{:.1} pivot_rms_mm={:.2}",
                r.lengths_mm[0], r.lengths_mm[1], r.lengths_mm[2], r.pivot_rms_mm
            );
        }
        if let Some((sep, angle)) = h.cmc {
            println!("thumb cmc separation_mm={sep:.1} angle_deg={angle:.1}");
        }
        let (frames, placed) = h.trial_placed;
        println!(
            "trials {} six_receiver_frames={frames} digit_placements={placed}",
            h.trials.join(",")
        );
    }
    println!(
        "finished step={} recorded={} written={written} dropped={} dir={}",
        l.hand.as_ref().map_or_else(
            || l.protocol.current().to_string(),
            |h| h.current.to_string()
        ),
        l.frames_recorded,
        l.device.dropped,
        l.dir.display()
    );
    outcome
}
