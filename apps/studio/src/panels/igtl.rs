//! The OpenIGTLink switch of the setup and trials steps (a port, all
//! interfaces, on/off) and the stream's statistics.

use crate::session::{Command, IgtlRequest, Live};
use egui::{RichText, Ui};

/// The OpenIGTLink switch's fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct IgtlForm {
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

/// The OpenIGTLink switch: a port and on/off. The stream goes on while the session
/// records (the session thread hands each frame to the server, which never waits for
/// a client), whatever the step.
pub(super) fn igtl_ui(ui: &mut Ui, l: &Live, form: &mut IgtlForm, commands: &mut Vec<Command>) {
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
            let what = if l.hand.is_some() {
                "a TRANSFORM for the dorsum and per segment of every digit the six receivers place in the trials (DIGIT.SEGMENT: index.proximal, thumb.metacarpal, …: origin at its proximal joint, mm) and per receiver (station_N), every frame"
            } else {
                "a TRANSFORM per segment (dorsum, proximal, middle, distal: origin at its proximal joint, mm) and per receiver (station_N), every frame"
            };
            ui.label(RichText::new(what).small());
        }
        None => {
            ui.label(RichText::new("off").small());
        }
    }
}
