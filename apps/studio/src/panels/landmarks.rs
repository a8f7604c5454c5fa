//! The landmarks step (thesis 3-2-2-2): a row per landmark with its frames,
//! its spread and its Capture button; Space captures the next.

use crate::session::Command;
use crate::snapshot::ProtocolView;
use egui::{Color32, RichText, Ui};
use phalanx_session::protocol::{LANDMARKS, landmark_description};

/// The landmarks table and the next one to capture.
pub(super) fn landmarks_ui(ui: &mut Ui, p: &ProtocolView, commands: &mut Vec<Command>) {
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
