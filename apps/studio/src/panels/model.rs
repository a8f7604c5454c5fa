//! The model step (thesis 4-1): the Build model button, the failure if any,
//! and the model report against the simulated truth.

use super::{BAD, GOOD};
use crate::session::{Command, Live};
use egui::Ui;

/// The Build model and Next buttons, and why the model could not be built.
pub(super) fn model_step_ui(ui: &mut Ui, l: &Live, commands: &mut Vec<Command>) {
    let p = &l.protocol;
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!l.building, egui::Button::new("Build model"))
            .clicked()
        {
            commands.push(Command::BuildModel);
        }
        if l.building {
            ui.spinner();
            ui.label("building…");
        }
        if ui.button("Next").clicked() {
            commands.push(Command::Next);
        }
    });
    if let Some(Err(e)) = p.model() {
        ui.colored_label(BAD, e.to_string());
    }
}

/// The model report: bone lengths, joints, and the errors against the truth when known.
pub(super) fn report_ui(ui: &mut Ui, r: &crate::report::ModelReport) {
    ui.heading("Model report");
    ui.label(format!(
        "Stylus pivot RMS {:.2} mm{} · reference sway {:.2}°",
        r.pivot_rms_mm,
        r.stylus_tip_error_mm
            .map_or_else(String::new, |e| format!(" (tip error {e:.2} mm)")),
        r.reference_sway_deg
    ));
    egui::Grid::new("lengths").striped(true).show(ui, |ui| {
        ui.strong("segment");
        ui.strong("length");
        ui.strong("error vs truth");
        ui.end_row();
        for (k, name) in ["proximal", "middle", "distal"].iter().enumerate() {
            ui.label(*name);
            ui.label(format!("{:.2} mm", r.lengths_mm[k]));
            ui.label(
                r.length_errors_mm
                    .map_or_else(|| "—".to_owned(), |e| format!("{:+.2} mm", e[k])),
            );
            ui.end_row();
        }
    });
    ui.add_space(4.0);
    egui::Grid::new("joints").striped(true).show(ui, |ui| {
        for h in [
            "joint",
            "cycles",
            "range",
            "centre–axis",
            "centre err",
            "axis err",
        ] {
            ui.strong(h);
        }
        ui.end_row();
        for j in &r.joints {
            ui.label(j.joint.name());
            ui.label(j.cycles.to_string());
            ui.label(format!("{:.0}°", j.range_deg));
            ui.label(
                j.centre_to_axis_mm
                    .map_or_else(|| "—".into(), |v| format!("{v:.2} mm")),
            );
            ui.label(
                j.centre_error_mm
                    .map_or_else(|| "—".into(), |v| format!("{v:.2} mm")),
            );
            ui.label(
                j.axis_error_deg
                    .map_or_else(|| "—".into(), |v| format!("{v:.2}°")),
            );
            ui.end_row();
        }
    });
    if let Some(ok) = r.within_tolerances() {
        let (text, colour) = if ok {
            (
                "within the model tolerances against the simulated truth",
                GOOD,
            )
        } else {
            (
                "outside the model tolerances against the simulated truth",
                BAD,
            )
        };
        ui.colored_label(colour, text);
    }
}
