//! The plots under the step: its quality figure over time against the limit,
//! and the joint angles.

use super::BAD;
use crate::session::{HISTORY_S, Live};
use egui::{RichText, Ui};
use egui_plot::{HLine, Legend, Line, Plot, PlotPoints};

/// The quality plot (for steps with a figure) and the angle plot.
pub(super) fn plots_ui(ui: &mut Ui, l: &Live) {
    let now = l.frame.as_ref().map_or(0.0, |f| f.t_s);
    let p = &l.protocol;
    if let Some(q) = p.quality() {
        ui.label(RichText::new(format!("{} over time", q.name)).strong());
        let points: PlotPoints = l.quality.iter().map(|(t, v)| [t - now, *v]).collect();
        Plot::new("quality_plot")
            .height(130.0)
            .include_y(0.0)
            .include_y(q.limit * 1.5)
            .include_x(-HISTORY_S * 2.0)
            .include_x(0.0)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .x_axis_label("s")
            .show(ui, |plot| {
                plot.line(Line::new(q.name, points));
                plot.hline(HLine::new("limit", q.limit).color(BAD));
            });
    }
    let signed = matches!(p.model(), Some(Ok(_)));
    ui.label(
        RichText::new(if signed {
            "Joint flexion (ISB joint coordinate system, as phalanx angles; °)"
        } else {
            "Joint angles (rotation since the reference posture, °)"
        })
        .strong(),
    );
    Plot::new("angles_plot")
        .height(170.0)
        .legend(Legend::default())
        .include_y(0.0)
        .include_y(90.0)
        .include_x(-HISTORY_S)
        .include_x(0.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .x_axis_label("s")
        .show(ui, |plot| {
            for (k, name) in ["mp", "pip", "dip"].iter().enumerate() {
                let points: PlotPoints = l
                    .angles
                    .iter()
                    .filter_map(|(t, a)| Some([t - now, a[k]?]))
                    .collect();
                plot.line(Line::new(*name, points));
            }
        });
}
