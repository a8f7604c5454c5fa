//! The window's panels, one per file, and [`StudioView`], which lays them out:
//! steps on the left, the live 3D finger in the centre, the current step's
//! instructions, figures and plots on the right, the device's statistics at
//! the bottom. They only draw the shared [`Live`] state and return the user's
//! commands, so that a test can draw any state without a thread.

mod device;
mod digits;
mod figure;
mod grasp;
mod hand;
mod igtl;
mod landmarks;
mod model;
mod plots;
mod recording;
mod scene;
mod setup;
mod status_bar;
mod steps;
mod trials;
mod unit_settings;

use crate::device::DeviceChoice;
use crate::session::{Command, Live};
use crate::view3d::{OrbitCamera, ViewOptions, finger_view_ui};
use device::DeviceSetup;
use egui::{Color32, RichText, Ui};
use igtl::IgtlForm;
use phalanx_liberty::port::PortEntry;
use phalanx_session::protocol::Step;

/// A figure that passes its gate.
const GOOD: Color32 = Color32::from_rgb(110, 210, 110);
/// A figure that fails it, and messages that need the user.
const BAD: Color32 = Color32::from_rgb(235, 110, 90);

/// What the window holds beside the shared state: the fields the user is
/// editing and the camera.
#[derive(Debug, Clone)]
pub struct StudioView {
    camera: OrbitCamera,
    camera_placed: bool,
    /// The camera frames the hand until the user moves it (double-click: again).
    camera_follows: bool,
    subject: String,
    setup: DeviceSetup,
    /// The OpenIGTLink switch, as the user is editing it.
    igtl: IgtlForm,
    /// How the 3D view draws (shaded once the GPU pipelines are installed).
    pub view3d: ViewOptions,
    /// The digit whose angles the plot shows (a hand session; `None`: the
    /// current pass's digit, or the first).
    pub angle_digit: Option<phalanx_core::digit::Digit>,
}

/// What the user asked for in one frame of the window.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewOutput {
    /// Commands for the session thread, in the order given.
    pub commands: Vec<Command>,
    /// The device to switch to (the setup step's Connect).
    pub switch: Option<DeviceChoice>,
}

impl StudioView {
    /// The window of a session on `device` of `subject`, listing this machine's ports.
    pub fn new(device: &DeviceChoice, subject: &str) -> Self {
        Self::with_ports(device, subject, phalanx_liberty::port::list().0)
    }

    /// The same with the device chooser offering `ports` (a test's, not this machine's).
    pub fn with_ports(device: &DeviceChoice, subject: &str, ports: Vec<PortEntry>) -> Self {
        Self {
            camera: OrbitCamera::default(),
            camera_placed: false,
            camera_follows: true,
            subject: subject.to_owned(),
            setup: DeviceSetup::new(device, ports),
            igtl: IgtlForm::default(),
            view3d: ViewOptions::default(),
            angle_digit: None,
        }
    }

    /// The whole window drawing `l`: returns what the user pressed.
    pub fn window_ui(&mut self, ui: &mut Ui, l: &Live) -> ViewOutput {
        let mut out = ViewOutput::default();
        let commands = &mut out.commands;
        egui::Panel::bottom("status").show(ui, |ui| status_bar::status_bar_ui(ui, l));
        egui::Panel::left("steps")
            .default_size(230.0)
            .resizable(false)
            .show(ui, |ui| {
                if let Some(h) = &l.hand {
                    hand::hand_steps_ui(ui, l, h, commands);
                } else {
                    steps::steps_ui(ui, &l.protocol, commands);
                }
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
                    if let Some(h) = &l.hand {
                        hand_right_ui(ui, l, h, &mut self.angle_digit, &mut self.igtl, commands);
                        return;
                    }
                    let switch = step_ui(
                        ui,
                        l,
                        &mut self.subject,
                        &mut self.setup,
                        &mut self.igtl,
                        commands,
                    );
                    if let Some(choice) = switch {
                        self.setup.current = choice.clone();
                        self.camera_placed = false;
                        out.switch = Some(choice);
                    }
                });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            let scene = scene::scene_of(l);
            ui.horizontal(|ui| {
                ui.checkbox(&mut self.view3d.joints, "joint centres and axes");
                if self.view3d.solid {
                    ui.label(
                        egui::RichText::new("shaded (GPU)")
                            .small()
                            .color(Color32::GRAY),
                    );
                }
            });
            if self.camera_follows {
                let rect = ui.available_rect_before_wrap();
                let aspect = f64::from(rect.width()) / f64::from(rect.height().max(1.0));
                // The first view jumps to the hand; after that the camera glides.
                let step = if self.camera_placed { 0.08 } else { 1.0 };
                let points = scene::framed_points(&scene, scene_step(l));
                self.camera.frame_points(&points, aspect, step);
                self.camera_placed |= !points.is_empty();
            }
            let input = finger_view_ui(ui, &mut self.camera, &scene, self.view3d);
            if input.moved {
                self.camera_follows = false;
            }
            if input.reframe {
                self.camera_follows = true;
                self.camera_placed = false;
            }
        });
        out
    }
}

/// The single-finger step the scene frames as (the stylus kept in view while
/// it is used): a hand session's pivot and landmarks as the finger's.
fn scene_step(l: &Live) -> Step {
    use phalanx_session::protocol::hand::{HandStep, PassStep};
    match l.hand.as_ref().map(|h| h.current) {
        None => l.protocol.current(),
        Some(HandStep::StylusPivot) => Step::StylusPivot,
        Some(HandStep::Pass(_, PassStep::Landmarks)) => Step::Landmarks,
        Some(HandStep::Trials) => Step::Trials,
        Some(_) => Step::Reference,
    }
}

/// The right panel of a hand session: the step's title, prompt, live figure,
/// its fields and buttons, the messages, the digits live, the hand report and
/// the plots (the angles of the digit chosen).
fn hand_right_ui(
    ui: &mut Ui,
    l: &Live,
    h: &crate::hand::HandView,
    angle_digit: &mut Option<phalanx_core::digit::Digit>,
    igtl: &mut IgtlForm,
    commands: &mut Vec<Command>,
) {
    use phalanx_session::protocol::hand::HandStep;
    ui.heading(h.current.to_string());
    ui.label(RichText::new(&h.instructions).size(15.0));
    ui.add_space(6.0);
    figure::quality_figure_ui(ui, h.quality);
    ui.separator();
    hand::hand_step_ui(ui, l, h, commands);
    if matches!(h.current, HandStep::Setup | HandStep::Trials) {
        igtl::igtl_ui(ui, l, igtl, commands);
    }
    if let Some(message) = &l.message {
        ui.add_space(4.0);
        ui.colored_label(BAD, message);
    }
    if matches!(h.current, HandStep::Model | HandStep::Trials) && !l.digits.is_empty() {
        ui.separator();
        digits::digits_ui(ui, l);
    }
    if !h.reports.is_empty() {
        ui.separator();
        hand::hand_report_ui(ui, h);
    }
    ui.separator();
    plots::hand_angles_ui(ui, l, h, angle_digit);
}

/// The right panel: the current step's title, instructions, figure, fields and
/// buttons, then the messages, the model report and the plots. Returns the
/// device to switch to when the user connects one.
fn step_ui(
    ui: &mut Ui,
    l: &Live,
    subject: &mut String,
    setup: &mut DeviceSetup,
    igtl: &mut IgtlForm,
    commands: &mut Vec<Command>,
) -> Option<DeviceChoice> {
    let p = &l.protocol;
    let step = p.current();
    ui.heading(step.title());
    ui.label(RichText::new(p.instructions()).size(15.0));
    ui.add_space(6.0);
    figure::live_figure_ui(ui, l);
    ui.separator();
    let mut switch = None;
    match step {
        Step::Setup => {
            hand::digit_choice_ui(ui, &[], commands);
            switch = setup::setup_step_ui(ui, l, subject, setup, commands);
        }
        Step::StylusPivot | Step::Reference => {
            recording::pivot_or_reference_ui(ui, p, commands);
        }
        Step::Landmarks => landmarks::landmarks_ui(ui, p, commands),
        Step::Grasp => grasp::grasp_step_ui(ui, p, commands),
        Step::Model => model::model_step_ui(ui, l, commands),
        Step::Trials => trials::trials_step_ui(ui, l, commands),
    }
    if matches!(step, Step::Setup | Step::Trials) {
        igtl::igtl_ui(ui, l, igtl, commands);
    }
    if let Some(message) = &l.message {
        ui.add_space(4.0);
        ui.colored_label(BAD, message);
    }
    if matches!(step, Step::Model | Step::Trials) && !l.digits.is_empty() {
        ui.separator();
        digits::digits_ui(ui, l);
    }
    if let Some(report) = &l.report {
        ui.separator();
        model::report_ui(ui, report);
    }
    ui.separator();
    plots::plots_ui(ui, l);
    switch
}
