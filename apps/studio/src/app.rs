//! The studio: starts the device, session and recorder threads, and each frame
//! draws the shared state through [`StudioView`] and sends the session thread
//! what the user (or the autopilot) pressed.

use crate::autopilot::Autopilot;
use crate::device::{self, DeviceChoice, DeviceCommand, DeviceEvent};
use crate::panels::StudioView;
use crate::recorder::{self, RecorderMsg};
use crate::session::{self, Command, Input, Live, lock};
use egui::Ui;
use phalanx_core::capture::SessionMeta;
use phalanx_core::sample::Hand;
use phalanx_session::protocol::{Gates, Step};
use std::path::PathBuf;
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// How the studio starts.
#[derive(Debug, Clone, PartialEq)]
pub struct StudioConfig {
    /// The device.
    pub device: DeviceChoice,
    /// The session folder.
    pub dir: PathBuf,
    /// The subject identifier.
    pub subject: String,
}

/// The application.
pub struct Studio {
    live: Arc<Mutex<Live>>,
    inputs: Sender<Input>,
    device: Sender<DeviceCommand>,
    threads: Vec<JoinHandle<()>>,
    /// The fields being edited and the camera.
    view: StudioView,
    /// Presses the buttons itself (`--autopilot`): a demonstration, or a
    /// session filmed for the documentation.
    autopilot: Option<Autopilot>,
}

/// Device time buffered between the device and session threads, s.
const BUFFER_S: f64 = 2.0;
/// The Liberty's highest rate, Hz.
const MAX_RATE_HZ: f64 = 240.0;

/// Device frames buffered between the device and session threads: two seconds
/// of device time at the device's pace. A simulated device run faster than real
/// time (`--speed`, the tests at 25×) fills a fixed count that much sooner: 480
/// frames are 80 ms at 25×, a stall a loaded machine gives the session thread,
/// and frames would be dropped that no device would drop. Sized to the speed,
/// the buffer holds the same two seconds of device time as at 1×, so that a
/// drop still means the session thread fell seconds behind: real loss.
fn frame_buffer(device: &DeviceChoice) -> usize {
    let speed = match device {
        // The channel allocates its slots up front: past 50× the bound stops growing
        // (24,000 frames, a few MB).
        DeviceChoice::Simulated { speed, .. } if speed.is_finite() => speed.clamp(1.0, 50.0),
        // Unpaced (infinite speed) runs as fast as the consumer: two seconds at 1×
        // is as good as any count.
        DeviceChoice::Simulated { .. } | DeviceChoice::Port { .. } => 1.0,
    };
    // At most 2 s × 240 Hz × 50: far below usize::MAX.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let frames = (BUFFER_S * MAX_RATE_HZ * speed).ceil() as usize;
    frames
}

impl Studio {
    /// Starts the device, session and recorder threads.
    pub fn start(config: &StudioConfig) -> anyhow::Result<Self> {
        let (frames_tx, frames_rx) =
            mpsc::sync_channel::<DeviceEvent>(frame_buffer(&config.device));
        let (device_tx, device_rx) = mpsc::channel();
        let (info, device_thread) = device::spawn(&config.device, frames_tx, device_rx)?;
        let meta = SessionMeta {
            subject: config.subject.clone(),
            hand: Hand::Right,
            finger: "index".into(),
            rate_hz: info.rate_hz,
            stations: info.stations.clone(),
            created: phalanx_session::now_rfc3339(),
            device: info.name.clone(),
            device_settings: info.settings.clone().map(Box::new),
        };
        std::fs::create_dir_all(&config.dir)?;
        // A folder that holds a session is reopened where it stopped.
        let (protocol, resumed) = session::open(&config.dir, meta, Gates::default())?;
        let live = Arc::new(Mutex::new(Live::new(
            protocol,
            config.dir.clone(),
            info.truth.clone(),
        )));
        let (rec_tx, rec_rx) = mpsc::channel::<RecorderMsg>();
        let rec_stats = lock(&live).recorder.clone();
        let recorder_thread = recorder::spawn(config.dir.clone(), rec_rx, rec_stats)?;
        lock(&live).device_kind = Some(info.kind);
        if let Some(resumed) = &resumed {
            session::restore(&mut lock(&live), resumed, &rec_tx);
        }
        let (inputs_tx, inputs_rx) = mpsc::channel::<Input>();
        let session_thread = {
            let live = live.clone();
            let inputs_tx = inputs_tx.clone();
            let device_tx = device_tx.clone();
            std::thread::Builder::new()
                .name("session".into())
                .spawn(move || {
                    session::run(
                        &live, &frames_rx, &inputs_rx, &inputs_tx, &rec_tx, &device_tx,
                    );
                })?
        };
        Ok(Self {
            live,
            inputs: inputs_tx,
            device: device_tx,
            threads: vec![device_thread, session_thread, recorder_thread],
            view: StudioView::new(&config.device, &config.subject),
            autopilot: None,
        })
    }

    /// The studio presses the buttons itself as a user following the
    /// instructions would, while the window shows what happens.
    #[must_use]
    pub fn with_autopilot(mut self) -> Self {
        self.autopilot = Some(Autopilot::default());
        self
    }

    /// The shared live state (for tests and scripts).
    pub fn live(&self) -> &Arc<Mutex<Live>> {
        &self.live
    }

    /// Sends a command to the session thread.
    pub fn command(&self, command: Command) {
        let _ = self.inputs.send(Input::Command(command));
    }

    /// Stops the device and waits for every thread, so that the recorder has
    /// written everything it was given.
    pub fn shutdown(&mut self) {
        device::send(&self.device, DeviceCommand::Stop);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }

    /// The whole window.
    pub fn studio_ui(&mut self, ui: &mut Ui) {
        let live = self.live.clone();
        let l = lock(&live);
        let out = self.view.window_ui(ui, &l);
        let mut commands = out.commands;
        if let Some(choice) = out.switch {
            device::send(&self.device, DeviceCommand::Switch(choice));
        }
        if let Some(pilot) = self.autopilot.as_mut() {
            commands.extend(pilot.next(&l));
        }
        drop(l);
        // Space captures the next landmark, as a foot pedal or a helper's key would.
        if ui.input(|i| i.key_pressed(egui::Key::Space)) {
            let l = lock(&live);
            if l.protocol.current() == Step::Landmarks
                && let Some(next) = l.protocol.next_landmark()
            {
                commands.push(Command::Capture(next));
            }
        }
        for c in commands {
            self.command(c);
        }
        ui.ctx()
            .request_repaint_after(std::time::Duration::from_millis(16));
    }
}

impl Drop for Studio {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl eframe::App for Studio {
    fn ui(&mut self, ui: &mut Ui, _frame: &mut eframe::Frame) {
        self.studio_ui(ui);
    }
}
