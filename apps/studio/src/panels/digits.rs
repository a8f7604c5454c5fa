//! Each digit, live: its two-receiver IK residual, and the distortion witness
//! (the gap between a joint's centre as each of its two receivers places it,
//! against its floor from the model's recordings, `digits.rs`) beside the
//! unit's own distortion level for the digit's stations (output item 11).

use super::{BAD, GOOD};
use crate::digits::DigitLive;
use crate::session::Live;
use egui::{Color32, RichText, Ui};

/// The unit's distortion level in words.
fn unit_level(level: Option<u8>) -> (&'static str, Color32) {
    match level {
        None => ("—", Color32::GRAY),
        Some(0) => ("none", GOOD),
        Some(1) => ("minor", Color32::YELLOW),
        Some(_) => ("significant", BAD),
    }
}

/// One row per digit, and in words the witness that is beyond its floor.
pub(super) fn digits_ui(ui: &mut Ui, l: &Live) {
    if l.digits.is_empty() {
        return;
    }
    ui.label(RichText::new("Digits, live").strong());
    egui::Grid::new("digits").striped(true).show(ui, |ui| {
        for h in ["digit", "IK residual", "witness (gap / floor)", "unit"] {
            ui.strong(h);
        }
        ui.end_row();
        for d in &l.digits {
            digit_row(ui, d, l);
            ui.end_row();
        }
    });
    for d in &l.digits {
        for w in d.witness.iter().filter(|w| w.alarm) {
            ui.colored_label(
                BAD,
                format!(
                    "{} {}: its two receivers place the centre {:.1} mm apart (floor {:.1} mm): \
                     a receiver slipped, or metal is near the field.",
                    d.digit,
                    w.floor.joint.name(),
                    w.gap_mm.unwrap_or(w.peak_mm),
                    w.floor.floor_mm
                ),
            );
        }
    }
}

fn digit_row(ui: &mut Ui, d: &DigitLive, l: &Live) {
    ui.label(&d.digit);
    match d.ik_residual_mm {
        Some((r, level)) => {
            ui.colored_label(
                if d.ik_alarm { BAD } else { GOOD },
                format!("{r:.2} mm (level {level:.2})"),
            );
        }
        None => {
            ui.label("—");
        }
    }
    ui.horizontal(|ui| {
        for w in &d.witness {
            let colour = if w.alarm {
                BAD
            } else if w.gap_mm.is_some() {
                GOOD
            } else {
                Color32::GRAY
            };
            let gap = w
                .gap_mm
                .map_or_else(|| "—".to_owned(), |g| format!("{g:.1}"));
            ui.colored_label(
                colour,
                format!("{} {gap}/{:.1}", w.floor.joint.name(), w.floor.floor_mm),
            )
            .on_hover_text(format!(
                "reference posture: {:.2} ± {:.2} mm; grasp up to {:.2} mm; peak {:.2} mm",
                w.floor.reference_mean_mm, w.floor.reference_sd_mm, w.floor.grasp_max_mm, w.peak_mm
            ));
        }
    });
    let (text, colour) = unit_level(d.unit_distortion(&l.device.distortion));
    ui.colored_label(colour, text).on_hover_text(
        "the Liberty's own distortion level for this digit's stations (output item 11)",
    );
}
