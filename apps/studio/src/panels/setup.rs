//! The setup step: the subject, the hand, the station of each receiver and
//! whether the device sees it, and the device chooser below.

use super::device::{DeviceSetup, device_setup_ui};
use crate::device::DeviceChoice;
use crate::session::{Command, Live};
use egui::Ui;
use phalanx_core::sample::{Hand, Segment};

/// The setup step's fields. Returns the device to switch to when the user connects.
pub(super) fn setup_step_ui(
    ui: &mut Ui,
    l: &Live,
    subject: &mut String,
    setup: &mut DeviceSetup,
    commands: &mut Vec<Command>,
) -> Option<DeviceChoice> {
    let p = &l.protocol;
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
    ui.horizontal_wrapped(|ui| {
        ui.label("Session folder");
        ui.label(egui::RichText::new(l.dir.display().to_string()).monospace())
            .on_hover_text(
                "every recording of this session is written here (--out chooses another)",
            );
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
    let switch = device_setup_ui(ui, setup, subject);
    ui.add_space(4.0);
    if ui.button("Next").clicked() {
        commands.push(Command::Next);
    }
    switch
}
