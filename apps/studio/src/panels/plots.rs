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
    let names = ["mp", "pip", "dip"].map(str::to_owned);
    angle_plot_ui(ui, "angles_plot", &names, &l.angles, now);
}

/// A hand session's angle plot: the digit chosen in its selector (the current
/// pass's digit until one is chosen), its joints by the digit's own names.
pub(super) fn hand_angles_ui(
    ui: &mut Ui,
    l: &Live,
    h: &crate::hand::HandView,
    chosen: &mut Option<phalanx_core::digit::Digit>,
) {
    let now = l.frame.as_ref().map_or(0.0, |f| f.t_s);
    let current = match h.current {
        phalanx_session::protocol::hand::HandStep::Pass(d, _) => Some(d),
        _ => None,
    };
    let digits: Vec<_> = h.angles.iter().map(|(d, _)| *d).collect();
    let shown = chosen
        .filter(|d| digits.contains(d))
        .or(current.filter(|d| digits.contains(d)))
        .or(digits.first().copied());
    ui.horizontal(|ui| {
        ui.label(RichText::new("Joint angles").strong());
        egui::ComboBox::from_label("of the digit")
            .selected_text(shown.map_or("—", |d| d.name()))
            .show_ui(ui, |ui| {
                for d in &digits {
                    if ui.selectable_label(shown == Some(*d), d.name()).clicked() {
                        *chosen = Some(*d);
                    }
                }
            });
        ui.label(
            RichText::new(if h.reports.is_empty() {
                "(rotation since the reference posture, °)"
            } else {
                "(ISB joint coordinate system flexion, °)"
            })
            .small(),
        );
    });
    let Some(d) = shown else {
        return;
    };
    let Some((_, history)) = h.angles.iter().find(|(x, _)| *x == d) else {
        return;
    };
    let names = d.joint_names().map(|j| format!("{d}.{j}"));
    angle_plot_ui(ui, "hand_angles_plot", &names[..3], history, now);
}

/// The last seconds of three joints' angles, one line each, `names` in order.
fn angle_plot_ui(
    ui: &mut Ui,
    id: &str,
    names: &[String],
    history: &std::collections::VecDeque<(f64, [Option<f64>; 3])>,
    now: f64,
) {
    Plot::new(id)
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
            for (k, name) in names.iter().enumerate().take(3) {
                let points: PlotPoints = history
                    .iter()
                    .filter_map(|(t, a)| Some([t - now, a[k]?]))
                    .collect();
                plot.line(Line::new(name.clone(), points));
            }
        });
}
