//! The recording steps without a panel of their own (stylus pivot, thesis
//! 3-2-2-1; reference posture, thesis 4-1-1): their frame counts and the
//! Start / Stop / Next row they share with the grasp.

use crate::session::Command;
use crate::snapshot::ProtocolView;
use egui::{Color32, RichText, Ui};
use phalanx_session::protocol::Step;

/// The stylus pivot's or the reference posture's figures and buttons.
pub(super) fn pivot_or_reference_ui(ui: &mut Ui, p: &ProtocolView, commands: &mut Vec<Command>) {
    let step = p.current();
    let recording = p.phase() == phalanx_session::protocol::Phase::Recording;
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

/// Start, Stop and Next, and whether the step is recording.
pub(super) fn start_stop_next_ui(ui: &mut Ui, recording: bool, commands: &mut Vec<Command>) {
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
