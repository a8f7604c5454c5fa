//! The studio: starts the device, session and recorder threads, and each frame
//! draws the session thread's latest snapshot through [`StudioView`] (no lock
//! held while it draws) and sends the session thread what the user (or the
//! autopilot) pressed.

use crate::autopilot::Autopilot;
use crate::device::{self, DeviceChoice, DeviceCommand, DeviceEvent};
use crate::hand::HandSession;
use crate::panels::StudioView;
use crate::recorder::{self, RecorderMsg, RecorderStats};
use crate::session::{self, Command, Input, Live, SessionState, Snapshots};
use egui::Ui;
use phalanx_core::capture::SessionMeta;
use phalanx_core::digit::Digit;
use phalanx_core::sample::Hand;
use phalanx_session::protocol::hand::{HandGates, HandProtocol, HandSetup, reopen_hand};
use phalanx_session::protocol::{Gates, Protocol, Step};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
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
    snapshots: Snapshots,
    recorder: Arc<Mutex<RecorderStats>>,
    inputs: Sender<Input>,
    /// Commands sent to the session thread, in all.
    sent: AtomicU64,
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
        Self::start_with_digits(config, &[])
    }

    /// Starts the studio on a whole-hand session of `digits` when they are
    /// several (one, or none: the single-finger session; a folder that holds a
    /// hand session is reopened as one whatever `digits` says).
    pub fn start_with_digits(config: &StudioConfig, digits: &[Digit]) -> anyhow::Result<Self> {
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
        let hand_folder = phalanx_session::hand::is_hand_folder(&config.dir);
        let (protocol, resumed) = if hand_folder {
            (Protocol::new(meta.clone(), Gates::default()), None)
        } else {
            session::open(&config.dir, meta.clone(), Gates::default())?
        };
        let mut state = SessionState::new(protocol, config.dir.clone(), info.truth.clone());
        let (rec_tx, rec_rx) = mpsc::channel::<RecorderMsg>();
        let rec_stats = state.recorder.clone();
        let recorder_thread = recorder::spawn(config.dir.clone(), rec_rx, rec_stats.clone())?;
        state.device_kind = Some(info.kind);
        if let Some(resumed) = &resumed {
            session::restore(&mut state, resumed, &rec_tx);
        }
        if hand_folder || digits.len() > 1 {
            state.device_kind = Some(info.kind);
            let fresh = HandSetup {
                subject: meta.subject.clone(),
                hand: meta.hand,
                digits: digits.to_vec(),
                unit_stations: crate::hand_session::unit_stations(&state),
                rate_hz: meta.rate_hz,
                created: meta.created.clone(),
                device: meta.device.clone(),
            };
            let gates = HandGates::default();
            match reopen_hand(&config.dir, &fresh, &gates)? {
                Some(r) => {
                    for rec in r.records {
                        let _ = rec_tx.send(RecorderMsg::Hand(rec));
                    }
                    state.resumed =
                        Some(format!("Reopened {}: {}", config.dir.display(), r.summary));
                    let mut hand = HandSession::new(r.protocol);
                    // The folder's valid model.json, read back: its report and
                    // trackers, not a build (a build only on the model's redo).
                    if let Some(Ok(model)) = hand.protocol.model().cloned()
                        && let Err(e) = hand.take_model(&model)
                    {
                        state.message = Some(e);
                    }
                    state.hand = Some(hand);
                }
                None => state.hand = Some(HandSession::new(HandProtocol::new(fresh, gates))),
            }
        }
        let snapshots = Snapshots::new(Live::of(&state));
        let (inputs_tx, inputs_rx) = mpsc::channel::<Input>();
        let session_thread = {
            let snapshots = snapshots.clone();
            let inputs_tx = inputs_tx.clone();
            let device_tx = device_tx.clone();
            std::thread::Builder::new()
                .name("session".into())
                .spawn(move || {
                    session::run(
                        state, &snapshots, &frames_rx, &inputs_rx, &inputs_tx, &rec_tx, &device_tx,
                    );
                })?
        };
        Ok(Self {
            snapshots,
            recorder: rec_stats,
            inputs: inputs_tx,
            sent: AtomicU64::new(0),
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

    /// The 3D view starts with the joint centres and axes shown.
    #[must_use]
    pub fn with_joints_shown(mut self) -> Self {
        self.view.view3d.joints = true;
        self
    }

    /// The session thread's latest snapshot (for tests and scripts).
    pub fn live(&self) -> Arc<Live> {
        self.snapshots.latest()
    }

    /// The recorder's figures now (they move on after the session thread's
    /// last snapshot, until the recorder has written everything).
    pub fn recorder_stats(&self) -> RecorderStats {
        self.recorder
            .lock()
            .map_or_else(|e| e.into_inner().clone(), |r| r.clone())
    }

    /// Whether the 3D view draws shaded solids (eframe's wgpu renderer is in use).
    pub fn view_solid(&self) -> bool {
        self.view.view3d.solid
    }

    /// Sends a command to the session thread.
    pub fn command(&self, command: Command) {
        self.sent.fetch_add(1, Ordering::Relaxed);
        let _ = self.inputs.send(Input::Command(command));
    }

    /// Commands sent so far: the snapshot whose `commands_taken` reaches it
    /// shows what they did.
    pub fn commands_sent(&self) -> u64 {
        self.sent.load(Ordering::Relaxed)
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
        let l = self.snapshots.latest();
        let out = self.view.window_ui(ui, &l);
        let mut commands = out.commands;
        if let Some(choice) = out.switch {
            device::send(&self.device, DeviceCommand::Switch(choice));
        }
        // Space captures the next landmark, as a foot pedal or a helper's key would.
        if ui.input(|i| i.key_pressed(egui::Key::Space))
            && l.protocol.current() == Step::Landmarks
            && let Some(next) = l.protocol.next_landmark()
        {
            commands.push(Command::Capture(next));
        }
        for c in commands {
            self.command(c);
        }
        let sent = self.commands_sent();
        if let Some(c) = self.autopilot.as_mut().and_then(|p| p.next(&l, sent)) {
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
    fn ui(&mut self, ui: &mut Ui, frame: &mut eframe::Frame) {
        // The shaded view needs eframe's wgpu renderer; without it (another
        // backend) the painter draws the scene as lines.
        if !self.view.view3d.solid
            && let Some(render_state) = frame.wgpu_render_state()
        {
            crate::view3d::gpu::install(render_state);
            self.view.view3d.solid = true;
        }
        self.studio_ui(ui);
    }
}
