//! The device chooser of the setup step: the simulated Liberty, a serial port
//! (USB or RS-232 link, baud) or a Liberty on USB, with the unit's settings.

use super::BAD;
use super::unit_settings::unit_settings_ui;
use crate::device::DeviceChoice;
use egui::{Color32, RichText, Ui};
use phalanx_liberty::port::PortEntry;
use phalanx_liberty::settings::Settings;

/// The device part of the setup step, as the user is editing it.
#[derive(Debug, Clone)]
pub(super) struct DeviceSetup {
    /// The device streaming now.
    pub(super) current: DeviceChoice,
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
    pub(super) fn new(current: &DeviceChoice, ports: Vec<PortEntry>) -> Self {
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
            ports,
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

/// The device chooser of the setup step: the simulated Liberty or a serial
/// port, with its link. Returns the device to switch to when the user connects.
pub(super) fn device_setup_ui(
    ui: &mut Ui,
    setup: &mut DeviceSetup,
    subject: &str,
) -> Option<DeviceChoice> {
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
        // A unit on USB takes the same settings (rate, hemisphere, filters, USB
        // buffering, distortion level) as one on a serial line.
        unit_settings_ui(ui, &mut setup.settings);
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

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::{NodeT, Queryable};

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
        let mut setup = DeviceSetup::new(
            &simulated,
            vec![
                entry("/dev/ttyS0", "serial port", true),
                entry("usb:1:14", "Liberty on USB (0f44:ff20), ready", true),
                entry(
                    "usb:1:15",
                    "Liberty on USB (0f44:ff21), waiting for its firmware: fxload …",
                    false,
                ),
            ],
        );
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
