//! The Liberty's settings a lab chooses in the setup step (rate, hemisphere,
//! filters, USB buffering, the distortion item), applied and read back at Connect.

use egui::Ui;
use phalanx_liberty::protocol::Rate;
use phalanx_liberty::settings::{Hemisphere, Settings};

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
pub(super) fn unit_settings_ui(ui: &mut Ui, settings: &mut Settings) {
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
