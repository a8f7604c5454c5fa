//! The step's headline figure: its gate's quality figure against the limit, or
//! for the model and trials steps whether a model exists and the live IK's residual.

use super::{BAD, GOOD};
use crate::session::Live;
use crate::snapshot::ProtocolView;
use egui::{Color32, RichText, Ui};
use phalanx_session::protocol::Step;

/// The gate's figure and its limit, green when it passes.
pub(super) fn quality_ui(ui: &mut Ui, protocol: &ProtocolView) {
    quality_figure_ui(ui, protocol.quality());
}

/// A quality figure and its limit, green when it passes (any step's, a hand
/// step's too).
pub(super) fn quality_figure_ui(ui: &mut Ui, quality: Option<phalanx_session::protocol::Quality>) {
    if let Some(q) = quality {
        let colour = if q.passes() { GOOD } else { BAD };
        let value = if q.unit == "mm" {
            format!("{:.2} {}", q.value, q.unit)
        } else {
            format!("{:.0} {}", q.value, q.unit)
        };
        let limit = if q.lower_is_better {
            "at most"
        } else {
            "at least"
        };
        ui.label(
            RichText::new(format!(
                "{}: {value} (needs {limit} {} {})",
                q.name,
                if q.unit == "mm" {
                    format!("{:.2}", q.limit)
                } else {
                    format!("{:.0}", q.limit)
                },
                q.unit
            ))
            .color(colour)
            .strong()
            .size(16.0),
        );
    } else {
        ui.label(RichText::new("no quality figure yet").color(Color32::GRAY));
    }
}

/// What the model and trials steps show where the others show their gate's
/// figure: whether a model exists, and the live IK's residual.
pub(super) fn live_figure_ui(ui: &mut Ui, l: &Live) {
    let p = &l.protocol;
    let (text, colour) = match p.current() {
        Step::Model => match p.model() {
            Some(Ok(_)) => ("model built: its report is below".to_owned(), GOOD),
            Some(Err(_)) => ("the model could not be built".to_owned(), BAD),
            None if l.building => ("building the model…".to_owned(), Color32::GRAY),
            None => ("no model yet: press Build model".to_owned(), Color32::GRAY),
        },
        Step::Trials => match (l.tracking, &l.ik_quality) {
            (false, _) => (
                "no two-receiver tracking: build the model first".to_owned(),
                BAD,
            ),
            (true, None) => (
                "IK: waiting for the dorsum and fingertip receivers".to_owned(),
                Color32::GRAY,
            ),
            // Beyond any right model (phalanx_core::plausibility), from the first frame.
            (true, Some(q)) if q.implausible => (
                format!(
                    "IK residual {:.1} mm: this cannot be right (a right model stays under {:.0} mm): \
                     a model of another subject, another station map or other units?",
                    q.residual_mm,
                    phalanx_core::plausibility::IK_LIMIT_MM
                ),
                BAD,
            ),
            (true, Some(q)) => (
                format!(
                    "IK residual: {:.2} mm (its level {:.2} mm)",
                    q.residual_mm, q.baseline_mm
                ),
                if q.suspect || q.alarm_since_frame.is_some() {
                    BAD
                } else {
                    GOOD
                },
            ),
        },
        _ => return quality_ui(ui, p),
    };
    ui.label(RichText::new(text).color(colour).strong().size(16.0));
}
