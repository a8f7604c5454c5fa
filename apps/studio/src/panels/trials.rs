//! The trials step (thesis 5-1): Start and Stop trial, the two-receiver IK over
//! the trial, and the trials recorded.

use super::BAD;
use crate::session::{Command, Live};
use egui::{Color32, RichText, Ui};
use phalanx_session::protocol::Phase;

/// The trial buttons, the trial's IK figures and the trials recorded.
pub(super) fn trials_step_ui(ui: &mut Ui, l: &Live, commands: &mut Vec<Command>) {
    let p = &l.protocol;
    let recording = p.phase() == Phase::Recording;
    ui.horizontal(|ui| {
        if ui.button("Start trial").clicked() {
            commands.push(Command::Start);
        }
        if ui.button("Stop trial").clicked() {
            commands.push(Command::Stop);
        }
    });
    if recording {
        ui.label(RichText::new(format!("recording {}…", p.next_trial_name())).color(Color32::RED));
    }
    trial_ik_ui(ui, l);
    for t in p.trials() {
        ui.label(format!("recorded trials/{t}.csv"));
    }
}

/// The two-receiver IK over the trial being recorded (or the last one), and a
/// slipped receiver in words.
fn trial_ik_ui(ui: &mut Ui, l: &Live) {
    let t = &l.ik_trial;
    if t.frames == 0 {
        return;
    }
    let mean = t.mean_residual_mm().map_or_else(
        || "none solved".to_owned(),
        |m| format!("mean residual {m:.2} mm"),
    );
    ui.label(format!(
        "this trial: {} of {} frames tracked, {} suspect, {mean}",
        t.tracked, t.frames, t.suspect
    ));
    if let Some(frame) = t.alarm_since_frame {
        ui.colored_label(
            BAD,
            format!(
                "The IK's residual has stayed high since frame {frame}: the fingertip or \
                 dorsum receiver may have slipped, or metal is near the field. Check the \
                 tape, then start the trial again."
            ),
        );
    }
}
