//! The studio window: steps on the left, the live 3D finger in the centre, the
//! current step's instructions, figures and plots on the right, the device's
//! statistics at the bottom. It only draws: everything else runs on the
//! session's threads.

use crate::device::{self, DeviceChoice, DeviceCommand, DeviceEvent};
use crate::recorder::{self, RecorderMsg};
use crate::session::{self, Command, HISTORY_S, IgtlRequest, Input, Live, lock};
use crate::view3d::{OrbitCamera, Scene, finger_view_ui};
use egui::{Color32, RichText, Ui};
use egui_plot::{HLine, Legend, Line, Plot, PlotPoints};
use phalanx_core::capture::SessionMeta;
use phalanx_core::math::Point3;
use phalanx_core::sample::{Hand, Segment};
use phalanx_liberty::protocol::Rate;
use phalanx_liberty::settings::{Hemisphere, Settings};
use phalanx_session::protocol::{
    Gates, LANDMARKS, Phase, Protocol, Step, StepStatus, landmark_description,
};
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
    camera: OrbitCamera,
    camera_placed: bool,
    /// The camera frames the hand until the user moves it (double-click: again).
    camera_follows: bool,
    subject: String,
    setup: DeviceSetup,
    /// Presses the buttons itself (`--autopilot`): a demonstration, or a
    /// session filmed for the documentation.
    autopilot: Option<crate::session::Autopilot>,
    /// The OpenIGTLink switch, as the user is editing it.
    igtl: IgtlForm,
}

/// The OpenIGTLink switch's fields.
#[derive(Debug, Clone, PartialEq, Eq)]
struct IgtlForm {
    /// The port, as typed.
    port: String,
    /// Listen on every interface, not only this computer.
    all_interfaces: bool,
}

impl Default for IgtlForm {
    fn default() -> Self {
        // The protocol's port, as 3D Slicer's OpenIGTLinkIF expects by default.
        Self {
            port: "18944".into(),
            all_interfaces: false,
        }
    }
}

/// The device part of the setup step, as the user is editing it.
#[derive(Debug, Clone)]
struct DeviceSetup {
    /// The device streaming now.
    current: DeviceChoice,
    /// `None`: the simulated Liberty; else the port (a serial port's path, `usb:BUS:ADDR`).
    port: Option<String>,
    /// The serial ports and USB units this machine offers (refreshed on demand).
    ports: Vec<phalanx_liberty::port::PortEntry>,
    rs232: bool,
    baud: u32,
    /// The unit's settings the lab chooses (rate, hemisphere, filters, buffering,
    /// the distortion item).
    settings: Settings,
}

impl DeviceSetup {
    fn new(current: &DeviceChoice) -> Self {
        let (port, rs232, baud, settings) = match current {
            DeviceChoice::Simulated { .. } => (None, false, 115_200, Settings::default()),
            DeviceChoice::Port {
                path,
                link,
                baud,
                settings,
            } => (
                Some(path.clone()),
                matches!(link, phalanx_liberty::driver::Link::Rs232 { .. }),
                *baud,
                *settings,
            ),
        };
        Self {
            current: current.clone(),
            port,
            ports: phalanx_liberty::port::list().0,
            rs232,
            baud,
            settings,
        }
    }

    /// The device the fields describe.
    fn chosen(&self, simulated: &DeviceChoice) -> DeviceChoice {
        match &self.port {
            None => simulated.clone(),
            Some(path) => DeviceChoice::Port {
                path: path.clone(),
                link: if self.rs232 && !is_usb_unit(path) {
                    phalanx_liberty::driver::Link::Rs232 { baud: self.baud }
                } else {
                    phalanx_liberty::driver::Link::Usb
                },
                baud: self.baud,
                settings: self.settings,
            },
        }
    }
}

/// Device frames buffered between the device and session threads: two seconds.
const FRAME_BUFFER: usize = 480;

/// A figure that passes its gate.
const GOOD: Color32 = Color32::from_rgb(110, 210, 110);
/// A figure that fails it, and messages that need the user.
const BAD: Color32 = Color32::from_rgb(235, 110, 90);

impl Studio {
    /// Starts the device, session and recorder threads.
    pub fn start(config: &StudioConfig) -> anyhow::Result<Self> {
        let (frames_tx, frames_rx) = mpsc::sync_channel::<DeviceEvent>(FRAME_BUFFER);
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
            camera: OrbitCamera::default(),
            camera_placed: false,
            camera_follows: true,
            subject: config.subject.clone(),
            setup: DeviceSetup::new(&config.device),
            autopilot: None,
            igtl: IgtlForm::default(),
        })
    }

    /// The studio presses the buttons itself as a user following the
    /// instructions would, while the window shows what happens.
    #[must_use]
    pub fn with_autopilot(mut self) -> Self {
        self.autopilot = Some(crate::session::Autopilot::default());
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
        let mut commands = Vec::new();
        egui::Panel::bottom("status").show(ui, |ui| status_bar_ui(ui, &l));
        egui::Panel::left("steps")
            .default_size(230.0)
            .resizable(false)
            .show(ui, |ui| {
                steps_ui(ui, &l.protocol, &mut commands);
                if let Some(resumed) = &l.resumed {
                    ui.separator();
                    ui.label(RichText::new(resumed).small());
                }
            });
        egui::Panel::right("step")
            .default_size(430.0)
            .resizable(false)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let mut switch = None;
                    step_ui(
                        ui,
                        &l,
                        &mut self.subject,
                        (&mut self.setup, &mut switch),
                        &mut self.igtl,
                        &mut commands,
                    );
                    if let Some(choice) = switch {
                        device::send(&self.device, DeviceCommand::Switch(choice.clone()));
                        self.setup.current = choice;
                        self.camera_placed = false;
                    }
                });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            let scene = scene_of(&l);
            if self.camera_follows {
                let rect = ui.available_rect_before_wrap();
                let aspect = f64::from(rect.width()) / f64::from(rect.height().max(1.0));
                // The first view jumps to the hand; after that the camera glides.
                let step = if self.camera_placed { 0.08 } else { 1.0 };
                let points = framed_points(&scene, l.protocol.current());
                self.camera.frame_points(&points, aspect, step);
                self.camera_placed |= !points.is_empty();
            }
            let input = finger_view_ui(ui, &mut self.camera, &scene);
            if input.moved {
                self.camera_follows = false;
            }
            if input.reframe {
                self.camera_follows = true;
                self.camera_placed = false;
            }
        });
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

/// What the camera keeps in view: the hand's receivers and skeleton, and the
/// stylus while it is being used (parked, it would shrink the hand).
fn framed_points(scene: &Scene, step: Step) -> Vec<Point3> {
    let mut points: Vec<Point3> = scene.receivers.iter().map(|(p, _, _)| *p).collect();
    if let Some(joints) = &scene.skeleton {
        points.extend(joints.iter().flatten());
    }
    points.extend(scene.landmarks.iter().map(|(p, _)| *p));
    if matches!(step, Step::StylusPivot | Step::Landmarks)
        && let Some((receiver, tip)) = &scene.stylus
    {
        points.push(*receiver);
        points.extend(tip);
    }
    points
}

fn scene_of(l: &Live) -> Scene {
    let mut scene = Scene::default();
    let Some(frame) = &l.frame else {
        return scene;
    };
    let meta = l.protocol.meta();
    for s in &frame.samples {
        let role = meta.stations.segment(s.station);
        if role == Some(Segment::Stylus) {
            continue;
        }
        let m = s.pose.rotation.matrix();
        let axes = [
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
        ];
        let label = role.map_or_else(
            || format!("{}", s.station),
            |r| format!("{} {r}", s.station),
        );
        scene
            .receivers
            .push((s.pose.translation.into(), axes, label));
    }
    if let Some(p) = meta
        .stations
        .station(Segment::Stylus)
        .and_then(|st| frame.pose(st))
    {
        scene.stylus = Some((p.translation.into(), l.protocol.stylus_tip(frame)));
    }
    // Landmarks are where the stylus touched them, in the world: they mean
    // something only while the hand holds that posture.
    if l.protocol.current() == Step::Landmarks {
        scene.landmarks = l
            .protocol
            .landmark_statuses()
            .into_iter()
            .filter_map(|s| Some((s.world_mm?, s.label.to_owned())))
            .collect();
    }
    scene.skeleton = l.skeleton;
    scene
}

fn steps_ui(ui: &mut Ui, protocol: &Protocol, commands: &mut Vec<Command>) {
    ui.heading("Session");
    ui.label(format!(
        "Subject {} · {} {}",
        protocol.meta().subject,
        protocol.meta().hand,
        protocol.meta().finger
    ));
    ui.separator();
    for step in Step::ALL {
        let status = protocol.status(step);
        let (mark, colour, note) = match &status {
            StepStatus::Done => ("[x]", Color32::from_rgb(110, 200, 110), "done".to_owned()),
            StepStatus::Current => (">>", Color32::from_rgb(250, 200, 80), "current".to_owned()),
            StepStatus::Waiting(reason) => ("[ ]", Color32::GRAY, reason.clone()),
        };
        ui.horizontal(|ui| {
            ui.label(RichText::new(mark).color(colour).strong());
            ui.label(RichText::new(step.title()).color(colour).strong());
        });
        ui.horizontal(|ui| {
            ui.add_space(18.0);
            ui.label(RichText::new(note).small().color(Color32::GRAY));
            if status == StepStatus::Done
                && step != Step::Setup
                && ui.small_button(format!("Redo {}", step.title())).clicked()
            {
                commands.push(Command::Redo(step));
            }
        });
        ui.add_space(4.0);
    }
}

fn quality_ui(ui: &mut Ui, protocol: &Protocol) {
    if let Some(q) = protocol.quality() {
        let colour = if q.passes() { GOOD } else { BAD };
        let value = if q.unit == "mm" {
            format!("{:.2} {}", q.value, q.unit)
        } else {
            format!("{:.0} {}", q.value, q.unit)
        };
        let limit = if q.lower_is_better {
            "at most"
        } else {
            "at least"
        };
        ui.label(
            RichText::new(format!(
                "{}: {value} (needs {limit} {} {})",
                q.name,
                if q.unit == "mm" {
                    format!("{:.2}", q.limit)
                } else {
                    format!("{:.0}", q.limit)
                },
                q.unit
            ))
            .color(colour)
            .strong()
            .size(16.0),
        );
    } else {
        ui.label(RichText::new("no quality figure yet").color(Color32::GRAY));
    }
}

/// What the model and trials steps show where the others show their gate's
/// figure: whether a model exists, and the live IK's residual.
fn live_figure_ui(ui: &mut Ui, l: &Live) {
    let p = &l.protocol;
    let (text, colour) = match p.current() {
        Step::Model => match p.model() {
            Some(Ok(_)) => ("model built: its report is below".to_owned(), GOOD),
            Some(Err(_)) => ("the model could not be built".to_owned(), BAD),
            None if l.building => ("building the model…".to_owned(), Color32::GRAY),
            None => ("no model yet: press Build model".to_owned(), Color32::GRAY),
        },
        Step::Trials => match (&l.tracker, &l.ik_quality) {
            (None, _) => (
                "no two-receiver tracking: build the model first".to_owned(),
                BAD,
            ),
            (Some(_), None) => (
                "IK: waiting for the dorsum and fingertip receivers".to_owned(),
                Color32::GRAY,
            ),
            // Beyond any right model (phalanx_core::plausibility), from the first frame.
            (Some(_), Some(q)) if q.implausible => (
                format!(
                    "IK residual {:.1} mm: this cannot be right (a right model stays under {:.0} mm): \
                     a model of another subject, another station map or other units?",
                    q.residual_mm,
                    phalanx_core::plausibility::IK_LIMIT_MM
                ),
                BAD,
            ),
            (Some(_), Some(q)) => (
                format!(
                    "IK residual: {:.2} mm (its level {:.2} mm)",
                    q.residual_mm, q.baseline_mm
                ),
                if q.suspect || q.alarm_since_frame.is_some() {
                    BAD
                } else {
                    GOOD
                },
            ),
        },
        _ => return quality_ui(ui, p),
    };
    ui.label(RichText::new(text).color(colour).strong().size(16.0));
}

/// The two-receiver IK over the trial being recorded (or the last one), and a
/// slipped receiver in words.
fn trial_ik_ui(ui: &mut Ui, l: &Live) {
    let t = &l.ik_trial;
    if t.frames == 0 {
        return;
    }
    let mean = t.mean_residual_mm().map_or_else(
        || "none solved".to_owned(),
        |m| format!("mean residual {m:.2} mm"),
    );
    ui.label(format!(
        "this trial: {} of {} frames tracked, {} suspect, {mean}",
        t.tracked, t.frames, t.suspect
    ));
    if let Some(frame) = t.alarm_since_frame {
        ui.colored_label(
            BAD,
            format!(
                "The IK's residual has stayed high since frame {frame}: the fingertip or \
                 dorsum receiver may have slipped, or metal is near the field. Check the \
                 tape, then start the trial again."
            ),
        );
    }
}

fn step_ui(
    ui: &mut Ui,
    l: &Live,
    subject: &mut String,
    (setup, switch): (&mut DeviceSetup, &mut Option<DeviceChoice>),
    igtl: &mut IgtlForm,
    commands: &mut Vec<Command>,
) {
    let p = &l.protocol;
    let step = p.current();
    ui.heading(step.title());
    ui.label(RichText::new(p.instructions()).size(15.0));
    ui.add_space(6.0);
    live_figure_ui(ui, l);
    ui.separator();
    let recording = p.phase() == Phase::Recording;
    match step {
        Step::Setup => {
            ui.horizontal(|ui| {
                let label = ui.label("Subject");
                let r = ui.text_edit_singleline(subject).labelled_by(label.id);
                if r.lost_focus() && *subject != p.meta().subject {
                    commands.push(Command::SetSubject(subject.clone()));
                }
            });
            ui.horizontal(|ui| {
                ui.label("Hand");
                for hand in [Hand::Right, Hand::Left] {
                    if ui
                        .selectable_label(p.meta().hand == hand, hand.to_string())
                        .clicked()
                        && p.meta().hand != hand
                    {
                        commands.push(Command::SetHand(hand));
                    }
                }
                ui.label(format!("· finger {}", p.meta().finger));
            });
            ui.label(format!(
                "Device: {} at {:.0} Hz",
                p.meta().device,
                p.meta().rate_hz
            ));
            if let Some(step) = &l.bring_up {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label(format!("bringing the Liberty up: {step}"));
                });
            }
            let now = l.frame.as_ref();
            if let Some(f) = now {
                let streaming: Vec<String> = f.stations().map(|s| s.to_string()).collect();
                ui.label(format!("Stations streaming: {}", streaming.join(", ")));
            }
            egui::Grid::new("stations").striped(true).show(ui, |ui| {
                ui.strong("receiver");
                ui.strong("station");
                ui.strong("seen");
                ui.end_row();
                for seg in Segment::ALL {
                    ui.label(seg.name());
                    let st = p.meta().stations.station(seg);
                    let mut n = st.map_or(0, u32::from);
                    let r = ui.add(
                        egui::DragValue::new(&mut n)
                            .range(1..=16)
                            .speed(0.05)
                            .custom_formatter(|v, _| {
                                if v < 1.0 {
                                    "—".to_owned()
                                } else {
                                    format!("{v:.0}")
                                }
                            }),
                    );
                    r.on_hover_text(format!(
                        "the station the {} receiver is plugged into",
                        seg.name()
                    ));
                    if n >= 1 && Some(n) != st.map(u32::from) {
                        commands.push(Command::SetStation(seg, n));
                    }
                    let seen = st.and_then(|st| now.and_then(|f| f.pose(st))).is_some();
                    ui.label(if seen { "seen" } else { "NOT SEEN" });
                    ui.end_row();
                }
            });
            ui.add_space(4.0);
            *switch = device_setup_ui(ui, setup, subject);
            ui.add_space(4.0);
            if ui.button("Next").clicked() {
                commands.push(Command::Next);
            }
        }
        Step::StylusPivot | Step::Reference => {
            if step == Step::StylusPivot {
                ui.label(format!(
                    "{} frames · swing {:.0}°",
                    p.frames(Step::StylusPivot),
                    p.pivot_swing_deg()
                ));
            } else {
                ui.label(format!("{} frames recorded", p.frames(Step::Reference)));
            }
            start_stop_next_ui(ui, recording, commands);
        }
        Step::Landmarks => landmarks_ui(ui, p, commands),
        Step::Grasp => {
            if let Some(m) = p.metronome() {
                let fill = if m.flexing() {
                    m.phase() * 2.0
                } else {
                    2.0 - m.phase() * 2.0
                };
                // The bar is drawn in f32: the narrowing is only for display.
                #[allow(clippy::cast_possible_truncation)]
                let fill = fill as f32;
                let text = if m.flexing() { "Flex" } else { "Extend" };
                ui.add(
                    egui::ProgressBar::new(fill)
                        .text(RichText::new(text).strong())
                        .fill(if m.flexing() {
                            Color32::from_rgb(200, 120, 60)
                        } else {
                            Color32::from_rgb(70, 130, 200)
                        }),
                );
            }
            ui.label(
                RichText::new(format!(
                    "Cycles: {} of {}",
                    p.cycles(),
                    p.gates().grasp_cycles
                ))
                .size(18.0)
                .strong(),
            );
            start_stop_next_ui(ui, recording, commands);
        }
        Step::Model => {
            ui.horizontal(|ui| {
                if ui
                    .add_enabled(!l.building, egui::Button::new("Build model"))
                    .clicked()
                {
                    commands.push(Command::BuildModel);
                }
                if l.building {
                    ui.spinner();
                    ui.label("building…");
                }
                if ui.button("Next").clicked() {
                    commands.push(Command::Next);
                }
            });
            if let Some(Err(e)) = p.model() {
                ui.colored_label(BAD, e);
            }
        }
        Step::Trials => {
            ui.horizontal(|ui| {
                if ui.button("Start trial").clicked() {
                    commands.push(Command::Start);
                }
                if ui.button("Stop trial").clicked() {
                    commands.push(Command::Stop);
                }
            });
            if recording {
                ui.label(
                    RichText::new(format!("recording {}…", p.next_trial_name()))
                        .color(Color32::RED),
                );
            }
            trial_ik_ui(ui, l);
            for t in p.trials() {
                ui.label(format!("recorded trials/{t}.csv"));
            }
        }
    }
    if matches!(step, Step::Setup | Step::Trials) {
        igtl_ui(ui, l, igtl, commands);
    }
    if let Some(message) = &l.message {
        ui.add_space(4.0);
        ui.colored_label(BAD, message);
    }
    if let Some(report) = &l.report {
        ui.separator();
        report_ui(ui, report);
    }
    ui.separator();
    plots_ui(ui, l);
}

/// The device chooser of the setup step: the simulated Liberty or a serial
/// port, with its link. Returns the device to switch to when the user connects.
fn device_setup_ui(ui: &mut Ui, setup: &mut DeviceSetup, subject: &str) -> Option<DeviceChoice> {
    let simulated = match &setup.current {
        DeviceChoice::Simulated {
            subject: _,
            seed,
            speed,
        } => DeviceChoice::Simulated {
            subject: subject.to_owned(),
            seed: *seed,
            speed: *speed,
        },
        DeviceChoice::Port { .. } => DeviceChoice::Simulated {
            subject: subject.to_owned(),
            seed: 1,
            speed: 1.0,
        },
    };
    let mut switch = None;
    ui.horizontal(|ui| {
        let text = setup
            .port
            .clone()
            .unwrap_or_else(|| "simulated Liberty".into());
        egui::ComboBox::from_label("device")
            .selected_text(text)
            .width(220.0)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut setup.port, None, "simulated Liberty");
                for p in setup.ports.clone() {
                    // A serial port by its path; a USB unit with its state.
                    let label = if is_usb_unit(&p.spec) {
                        format!("{} ({})", p.spec, usb_state(&p))
                    } else {
                        p.spec.clone()
                    };
                    ui.selectable_value(&mut setup.port, Some(p.spec.clone()), label)
                        .on_hover_text(&p.description);
                }
            });
        if ui
            .button("Refresh")
            .on_hover_text("list the serial ports and the USB units again")
            .clicked()
        {
            setup.ports = phalanx_liberty::port::list().0;
        }
    });
    if let Some(entry) = setup
        .ports
        .iter()
        .find(|p| Some(&p.spec) == setup.port.as_ref() && !p.usable)
    {
        ui.label(RichText::new(&entry.description).small().color(BAD));
    }
    if setup.port.as_deref().is_some_and(is_usb_unit) {
        ui.label(
            RichText::new("USB, bulk transfers (no tty)")
                .small()
                .color(Color32::GRAY),
        );
    } else if setup.port.is_some() {
        ui.horizontal(|ui| {
            ui.selectable_value(&mut setup.rs232, false, "USB");
            ui.selectable_value(&mut setup.rs232, true, "RS-232");
            if setup.rs232 {
                egui::ComboBox::from_label("baud")
                    .selected_text(setup.baud.to_string())
                    .show_ui(ui, |ui| {
                        // The manual's three (p. 51): a Liberty runs at no other.
                        for b in phalanx_liberty::port::RS232_BAUDS {
                            ui.selectable_value(&mut setup.baud, b, b.to_string());
                        }
                    });
            }
        });
        unit_settings_ui(ui, &mut setup.settings);
    } else if setup.ports.is_empty() {
        ui.label(
            RichText::new("no serial port and no Liberty on USB found")
                .small()
                .color(Color32::GRAY),
        );
    }
    let chosen = setup.chosen(&simulated);
    let differs = chosen != setup.current;
    // A unit waiting for its firmware cannot be opened: the message above says why.
    let usable = setup.port.as_ref().is_none_or(|port| {
        setup
            .ports
            .iter()
            .find(|p| &p.spec == port)
            .is_none_or(|p| p.usable)
    });
    if ui
        .add_enabled(differs && usable, egui::Button::new("Connect"))
        .on_hover_text("stop the current device and stream from this one")
        .clicked()
    {
        switch = Some(chosen);
    }
    switch
}

/// The hemispheres of the manual's table (p. 34), and tracking.
const HEMISPHERES: [(&str, Hemisphere); 7] = [
    ("+X forward", Hemisphere::Zenith([1.0, 0.0, 0.0])),
    ("−X back", Hemisphere::Zenith([-1.0, 0.0, 0.0])),
    ("+Y right", Hemisphere::Zenith([0.0, 1.0, 0.0])),
    ("−Y left", Hemisphere::Zenith([0.0, -1.0, 0.0])),
    ("+Z lower", Hemisphere::Zenith([0.0, 0.0, 1.0])),
    ("−Z upper", Hemisphere::Zenith([0.0, 0.0, -1.0])),
    ("tracking", Hemisphere::Tracking),
];

/// The Liberty's settings a lab chooses, applied and read back at Connect.
fn unit_settings_ui(ui: &mut Ui, settings: &mut Settings) {
    egui::Grid::new("unit settings").show(ui, |ui| {
        ui.label("rate");
        ui.horizontal(|ui| {
            ui.selectable_value(&mut settings.rate, Rate::Hz240, "240 Hz");
            ui.selectable_value(&mut settings.rate, Rate::Hz120, "120 Hz");
        });
        ui.end_row();
        ui.label("hemisphere");
        let current = HEMISPHERES
            .iter()
            .find(|(_, h)| *h == settings.hemisphere)
            .map_or_else(|| settings.hemisphere.to_string(), |(n, _)| (*n).to_owned());
        egui::ComboBox::from_id_salt("hemisphere")
            .selected_text(current)
            .show_ui(ui, |ui| {
                for (name, h) in HEMISPHERES {
                    ui.selectable_value(&mut settings.hemisphere, h, name);
                }
            })
            .response
            .on_hover_text("the side of the transmitter the receivers stay on (p. 33)");
        ui.end_row();
        let on_off = |ui: &mut Ui, value: &mut bool, hover: &str| {
            ui.horizontal(|ui| {
                ui.selectable_value(value, true, "on");
                ui.selectable_value(value, false, "off");
            })
            .response
            .on_hover_text(hover);
        };
        ui.label("adaptive filters");
        on_off(
            ui,
            &mut settings.filters,
            "the unit's own smoothing of positions and angles (on by default)",
        );
        ui.end_row();
        ui.label("USB buffering");
        on_off(
            ui,
            &mut settings.usb_buffering,
            "on: no frame lost when the computer is late; off: real-time frames",
        );
        ui.end_row();
        ui.label("distortion level");
        on_off(
            ui,
            &mut settings.distortion,
            "the unit's own distortion warning in every record (output item 11)",
        );
        ui.end_row();
    });
}

/// Whether a port names a Liberty on USB (`usb`, `usb:BUS:ADDR`) rather than a path.
fn is_usb_unit(spec: &str) -> bool {
    matches!(
        phalanx_liberty::port::PortSpec::parse(spec),
        Ok(phalanx_liberty::port::PortSpec::Usb(_))
    )
}

/// A USB unit's state in two words, for the device list.
fn usb_state(entry: &phalanx_liberty::port::PortEntry) -> &'static str {
    if entry.usable {
        "Liberty on USB, ready"
    } else if entry.description.contains("firmware") {
        "Liberty on USB, no firmware"
    } else {
        "not a Liberty"
    }
}

fn start_stop_next_ui(ui: &mut Ui, recording: bool, commands: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        if ui.button("Start").clicked() {
            commands.push(Command::Start);
        }
        if ui
            .add_enabled(recording, egui::Button::new("Stop"))
            .clicked()
        {
            commands.push(Command::Stop);
        }
        if ui.button("Next").clicked() {
            commands.push(Command::Next);
        }
        if recording {
            ui.label(RichText::new("recording…").color(Color32::RED));
        }
    });
}

fn landmarks_ui(ui: &mut Ui, p: &Protocol, commands: &mut Vec<Command>) {
    egui::Grid::new("landmarks").striped(true).show(ui, |ui| {
        ui.strong("landmark");
        ui.strong("frames");
        ui.strong("spread");
        ui.strong("");
        ui.end_row();
        for s in p.landmark_statuses() {
            ui.label(s.label)
                .on_hover_text(landmark_description(s.label));
            ui.label(s.frames.to_string());
            ui.label(
                s.repeatability_mm
                    .map_or_else(|| "—".to_owned(), |r| format!("{r:.2} mm")),
            );
            if ui.button(format!("Capture {}", s.label)).clicked() {
                commands.push(Command::Capture(s.label));
            }
            ui.end_row();
        }
    });
    if let Some(label) = p.capturing_landmark() {
        ui.label(RichText::new(format!("capturing {label}…")).color(Color32::RED));
    } else if let Some(next) = p.next_landmark() {
        ui.label(format!("Space captures {next}."));
    } else {
        // One line in every case, so that the buttons below never move under the pointer.
        ui.label("All four landmarks captured.");
    }
    debug_assert!(LANDMARKS.len() == 4);
    if ui.button("Next").clicked() {
        commands.push(Command::Next);
    }
}

fn report_ui(ui: &mut Ui, r: &crate::report::ModelReport) {
    ui.heading("Model report");
    ui.label(format!(
        "Stylus pivot RMS {:.2} mm{} · reference sway {:.2}°",
        r.pivot_rms_mm,
        r.stylus_tip_error_mm
            .map_or_else(String::new, |e| format!(" (tip error {e:.2} mm)")),
        r.reference_sway_deg
    ));
    egui::Grid::new("lengths").striped(true).show(ui, |ui| {
        ui.strong("segment");
        ui.strong("length");
        ui.strong("error vs truth");
        ui.end_row();
        for (k, name) in ["proximal", "middle", "distal"].iter().enumerate() {
            ui.label(*name);
            ui.label(format!("{:.2} mm", r.lengths_mm[k]));
            ui.label(
                r.length_errors_mm
                    .map_or_else(|| "—".to_owned(), |e| format!("{:+.2} mm", e[k])),
            );
            ui.end_row();
        }
    });
    ui.add_space(4.0);
    egui::Grid::new("joints").striped(true).show(ui, |ui| {
        for h in [
            "joint",
            "cycles",
            "range",
            "centre–axis",
            "centre err",
            "axis err",
        ] {
            ui.strong(h);
        }
        ui.end_row();
        for j in &r.joints {
            ui.label(j.joint.name());
            ui.label(j.cycles.to_string());
            ui.label(format!("{:.0}°", j.range_deg));
            ui.label(
                j.centre_to_axis_mm
                    .map_or_else(|| "—".into(), |v| format!("{v:.2} mm")),
            );
            ui.label(
                j.centre_error_mm
                    .map_or_else(|| "—".into(), |v| format!("{v:.2} mm")),
            );
            ui.label(
                j.axis_error_deg
                    .map_or_else(|| "—".into(), |v| format!("{v:.2}°")),
            );
            ui.end_row();
        }
    });
    if let Some(ok) = r.within_tolerances() {
        let (text, colour) = if ok {
            (
                "within the model tolerances against the simulated truth",
                GOOD,
            )
        } else {
            (
                "outside the model tolerances against the simulated truth",
                BAD,
            )
        };
        ui.colored_label(colour, text);
    }
}

/// The OpenIGTLink switch: a port and on/off. The stream goes on while the session
/// records (the session thread hands each frame to the server, which never waits for
/// a client), whatever the step.
fn igtl_ui(ui: &mut Ui, l: &Live, form: &mut IgtlForm, commands: &mut Vec<Command>) {
    if let Some(st) = &l.igtl {
        // Streaming (perhaps started with --igtl): the field shows the port in use.
        form.port = st.address.port().to_string();
    }
    ui.separator();
    ui.label(RichText::new("OpenIGTLink (3D Slicer and other clients)").strong());
    ui.horizontal(|ui| {
        let label = ui.label("Port");
        ui.add_enabled(
            l.igtl.is_none(),
            egui::TextEdit::singleline(&mut form.port).desired_width(60.0),
        )
        .labelled_by(label.id);
        ui.add_enabled(
            l.igtl.is_none(),
            egui::Checkbox::new(&mut form.all_interfaces, "all interfaces"),
        );
        if l.igtl.is_some() {
            if ui.button("Stream off").clicked() {
                commands.push(Command::Igtl(None));
            }
        } else if ui.button("Stream on").clicked() {
            match form.port.trim().parse::<u16>() {
                Ok(port) => commands.push(Command::Igtl(Some(IgtlRequest {
                    port,
                    all_interfaces: form.all_interfaces,
                }))),
                Err(_) => form.port = "18944".into(),
            }
        }
    });
    match &l.igtl {
        Some(st) => {
            let s = &st.stats;
            ui.label(format!(
                "streaming on {}: {} client{} · {} messages sent · {} dropped as slow",
                st.address,
                s.clients,
                if s.clients == 1 { "" } else { "s" },
                s.messages_sent,
                s.dropped_slow
            ));
            ui.label(
                RichText::new(
                    "a TRANSFORM per segment (dorsum, proximal, middle, distal: origin at its proximal joint, mm) and per receiver (station_N), every frame",
                )
                .small(),
            );
        }
        None => {
            ui.label(RichText::new("off").small());
        }
    }
}

fn plots_ui(ui: &mut Ui, l: &Live) {
    let now = l.frame.as_ref().map_or(0.0, |f| f.t_s);
    let p = &l.protocol;
    if let Some(q) = p.quality() {
        ui.label(RichText::new(format!("{} over time", q.name)).strong());
        let points: PlotPoints = l.quality.iter().map(|(t, v)| [t - now, *v]).collect();
        Plot::new("quality_plot")
            .height(130.0)
            .include_y(0.0)
            .include_y(q.limit * 1.5)
            .include_x(-HISTORY_S * 2.0)
            .include_x(0.0)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .x_axis_label("s")
            .show(ui, |plot| {
                plot.line(Line::new(q.name, points));
                plot.hline(HLine::new("limit", q.limit).color(BAD));
            });
    }
    let signed = matches!(p.model(), Some(Ok(_)));
    ui.label(
        RichText::new(if signed {
            "Joint flexion (ISB joint coordinate system, as phalanx angles; °)"
        } else {
            "Joint angles (rotation since the reference posture, °)"
        })
        .strong(),
    );
    Plot::new("angles_plot")
        .height(170.0)
        .legend(Legend::default())
        .include_y(0.0)
        .include_y(90.0)
        .include_x(-HISTORY_S)
        .include_x(0.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .x_axis_label("s")
        .show(ui, |plot| {
            for (k, name) in ["mp", "pip", "dip"].iter().enumerate() {
                let points: PlotPoints = l
                    .angles
                    .iter()
                    .filter_map(|(t, a)| Some([t - now, a[k]?]))
                    .collect();
                plot.line(Line::new(*name, points));
            }
        });
}

fn status_bar_ui(ui: &mut Ui, l: &Live) {
    let rec = l.recorder.lock().map(|r| r.clone()).unwrap_or_default();
    ui.horizontal(|ui| {
        let d = &l.device;
        ui.label(format!(
            "device: {}",
            if d.name.is_empty() { "—" } else { &d.name }
        ));
        ui.separator();
        ui.label(format!("rate {:.1} Hz", d.rate_hz));
        ui.separator();
        ui.label(format!("dropped {}", d.dropped));
        ui.separator();
        ui.label(format!("resyncs {}", d.resyncs));
        ui.separator();
        ui.label(format!(
            "link: {}",
            if d.link.is_empty() { "—" } else { &d.link }
        ));
        if let Some((station, level)) = d.worst_distortion() {
            ui.separator();
            let (text, colour) = match level {
                0 => ("distortion: none".to_owned(), GOOD),
                1 => (
                    format!("distortion: minor (station {station})"),
                    Color32::YELLOW,
                ),
                _ => (format!("distortion: significant (station {station})"), BAD),
            };
            ui.colored_label(colour, text)
                .on_hover_text("the Liberty's own warning of a distorted field (output item 11)");
        }
        ui.separator();
        ui.label(format!(
            "recorded {} of {} frames",
            rec.frames_written, l.frames_recorded
        ));
        ui.separator();
        ui.label(format!("session {}", l.dir.display()));
        ui.separator();
        match &l.igtl {
            Some(st) => ui.label(format!(
                "igtl {} ({} client{})",
                st.address,
                st.stats.clients,
                if st.stats.clients == 1 { "" } else { "s" }
            )),
            None => ui.label("igtl off"),
        };
        if let Some(e) = &l.device_error {
            ui.colored_label(Color32::RED, e);
        }
        if let Some(e) = &rec.error {
            ui.colored_label(Color32::RED, e);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::{NodeT, Queryable};
    use phalanx_liberty::port::PortEntry;

    fn entry(spec: &str, description: &str, usable: bool) -> PortEntry {
        PortEntry {
            spec: spec.into(),
            description: description.into(),
            usable,
        }
    }

    /// The chooser offers USB units beside the serial ports; a USB unit has no
    /// RS-232 choice and connects as a USB link; one without firmware says why.
    #[test]
    fn the_device_chooser_lists_usb_units_beside_serial_ports() {
        let simulated = DeviceChoice::Simulated {
            subject: "A".into(),
            seed: 1,
            speed: 1.0,
        };
        let mut setup = DeviceSetup::new(&simulated);
        setup.ports = vec![
            entry("/dev/ttyS0", "serial port", true),
            entry("usb:1:14", "Liberty on USB (0f44:ff20), ready", true),
            entry(
                "usb:1:15",
                "Liberty on USB (0f44:ff21), waiting for its firmware: fxload …",
                false,
            ),
        ];
        setup.port = Some("usb:1:14".into());
        setup.rs232 = true;
        let mut h = Harness::builder()
            .with_size(egui::vec2(520.0, 300.0))
            .build_ui_state(
                |ui, (setup, switch): &mut (DeviceSetup, Option<DeviceChoice>)| {
                    if let Some(to) = device_setup_ui(ui, setup, "A") {
                        *switch = Some(to);
                    }
                },
                (setup, None),
            );
        h.run();
        h.get_by_label("USB, bulk transfers (no tty)");
        assert!(
            h.query_by_label("RS-232").is_none(),
            "no RS-232 choice for a USB unit"
        );
        h.get_by_label("Connect").click();
        h.run();
        assert_eq!(
            h.state().1,
            Some(DeviceChoice::Port {
                path: "usb:1:14".into(),
                link: phalanx_liberty::driver::Link::Usb,
                baud: 115_200,
                settings: Settings::default(),
            })
        );
        // The chooser is labelled "device", its value the port chosen.
        h.get_by_label("device").click();
        h.run();
        h.get_by_label("usb:1:15 (Liberty on USB, no firmware)")
            .click();
        h.run();
        h.get_by_label_contains("waiting for its firmware");
        assert!(
            h.get_by_label("Connect").accesskit_node().is_disabled(),
            "a unit without firmware cannot be connected"
        );
        if let Some(dir) = std::env::var_os("PHALANX_SCREENSHOTS") {
            h.state_mut().0.ports[2].description =
                phalanx_liberty::port::usb_entry(&phalanx_liberty::usb::UsbUnit {
                    at: phalanx_liberty::usb::UsbAddress {
                        bus: "1".into(),
                        address: 15,
                    },
                    product_id: phalanx_liberty::usb::PRODUCT_NEEDS_FIRMWARE,
                    product: None,
                    serial: None,
                })
                .description;
            h.run();
            let image = h.render().expect("renders");
            image
                .save(std::path::Path::new(&dir).join("device-chooser-firmware.png"))
                .expect("saves");
            h.get_by_label("device").click();
            h.run();
            let image = h.render().expect("renders");
            image
                .save(std::path::Path::new(&dir).join("device-chooser.png"))
                .expect("saves");
        }
    }
}
