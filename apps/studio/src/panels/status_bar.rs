//! The bottom bar: the device's rate, drops, resyncs, link and distortion, the
//! frames recorded and written, the session folder and the OpenIGTLink stream.

use super::{BAD, GOOD};
use crate::session::Live;
use egui::{Color32, Ui};

/// The device's and the recorder's statistics in one line.
pub(super) fn status_bar_ui(ui: &mut Ui, l: &Live) {
    let rec = &l.recorder;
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
