//! The grasp step (thesis 4-1-2): the metronome's bar and the cycles counted.

use super::recording::start_stop_next_ui;
use crate::session::Command;
use crate::snapshot::ProtocolView;
use egui::{Color32, RichText, Ui};
use phalanx_session::protocol::Phase;

/// The metronome, the cycles counted so far and the recording buttons.
pub(super) fn grasp_step_ui(ui: &mut Ui, p: &ProtocolView, commands: &mut Vec<Command>) {
    let recording = p.phase() == Phase::Recording;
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
