//! The left panel: the session's steps with their status and a Redo button for
//! each step done.

use crate::session::Command;
use crate::snapshot::ProtocolView;
use egui::{Color32, RichText, Ui};
use phalanx_session::protocol::{Step, StepStatus};

/// The steps, the current one marked.
pub(super) fn steps_ui(ui: &mut Ui, protocol: &ProtocolView, commands: &mut Vec<Command>) {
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
