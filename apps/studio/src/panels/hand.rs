//! The whole-hand session's panels (HAND.md): the digit choice and the
//! station plan in the setup, the hand's steps on the left, the prompt that
//! says where the roaming receivers go and what the placement check found,
//! the thumb's motions, the hand model's report per digit and the trials.
//! The pass steps a single finger also has (pivot, reference, landmarks,
//! grasp) are drawn by the single finger's panels on the pass's protocol.

use super::recording::start_stop_next_ui;
use super::{BAD, GOOD, grasp, landmarks, recording};
use crate::hand::{DIGIT_CHOICES, HandView};
use crate::session::{Command, Live};
use egui::{Color32, RichText, Ui};
use phalanx_core::digit::Digit;
use phalanx_core::sample::Station;
use phalanx_session::protocol::Phase;
use phalanx_session::protocol::hand::{HandStep, PassStep, StationRole};

/// The digit choice: the whole hand, thumb-index-middle, or one finger (the
/// single-finger session).
pub(super) fn digit_choice_ui(ui: &mut Ui, asked: &[Digit], commands: &mut Vec<Command>) {
    ui.horizontal_wrapped(|ui| {
        ui.label("Digits");
        for (name, digits) in DIGIT_CHOICES {
            let chosen = if digits.len() == 1 {
                asked.len() <= 1
            } else {
                asked == digits
            };
            if ui.selectable_label(chosen, name).clicked() && !chosen {
                commands.push(Command::SetDigits(digits.to_vec()));
            }
        }
    });
}

/// The left panel: every step of the hand's session, the current one marked,
/// a Redo button on each done one.
pub(super) fn hand_steps_ui(ui: &mut Ui, l: &Live, h: &HandView, commands: &mut Vec<Command>) {
    ui.heading("Hand session");
    let digits: Vec<&str> = h
        .plan
        .as_ref()
        .map(|p| p.digits.iter().map(|d| d.name()).collect())
        .unwrap_or_default();
    ui.label(format!(
        "Subject {} · {} hand · {}",
        l.protocol.meta().subject,
        l.protocol.meta().hand,
        digits.join(", ")
    ));
    ui.separator();
    egui::ScrollArea::vertical().show(ui, |ui| {
        let mut digit = None;
        for &(step, done) in &h.steps {
            if let HandStep::Pass(d, _) = step
                && digit != Some(d)
            {
                digit = Some(d);
                ui.label(RichText::new(format!("{d}")).strong());
            }
            let current = step == h.current;
            let (mark, colour) = if current {
                (">>", Color32::from_rgb(250, 200, 80))
            } else if done {
                ("[x]", Color32::from_rgb(110, 200, 110))
            } else {
                ("[ ]", Color32::GRAY)
            };
            let title = match step {
                HandStep::Pass(_, s) => format!("  {}", s.title()),
                s => s.to_string(),
            };
            ui.horizontal(|ui| {
                ui.label(RichText::new(mark).color(colour).strong());
                ui.label(RichText::new(title).color(colour));
                if done && !current && step != HandStep::Setup && ui.small_button("Redo").clicked()
                {
                    commands.push(Command::RedoHand(step));
                }
            });
        }
    });
}

/// The setup: the digits, the station plan (what each station carries, when)
/// and the unit's budget.
fn hand_setup_ui(ui: &mut Ui, l: &Live, h: &HandView, commands: &mut Vec<Command>) {
    digit_choice_ui(ui, &h.asked, commands);
    ui.horizontal(|ui| {
        ui.label("Hand");
        for hand in [
            phalanx_core::sample::Hand::Right,
            phalanx_core::sample::Hand::Left,
        ] {
            if ui
                .selectable_label(h.hand == hand, hand.to_string())
                .clicked()
                && h.hand != hand
            {
                commands.push(Command::SetHand(hand));
            }
        }
    });
    ui.label(format!(
        "Unit: {} stations · device {}",
        h.unit_stations,
        l.protocol.meta().device
    ));
    match &h.plan {
        Ok(plan) => {
            ui.label(
                RichText::new(format!(
                    "Station plan: {} of {} stations, {} roaming pair{}, {} pass{}",
                    plan.stations_used(),
                    plan.unit_stations,
                    plan.pairs.len(),
                    if plan.pairs.len() == 1 { "" } else { "s" },
                    plan.passes.len(),
                    if plan.passes.len() == 1 { "" } else { "es" },
                ))
                .strong(),
            );
            let frame = l.frame.as_ref();
            egui::Grid::new("hand_plan").striped(true).show(ui, |ui| {
                for head in ["station", "carries", "seen"] {
                    ui.strong(head);
                }
                ui.end_row();
                for (s, role, what) in plan.describe() {
                    // Keyed by the role: the row keeps its editor while its number changes.
                    ui.push_id(role, |ui| {
                        station_ui(ui, plan.unit_stations, role, s, commands);
                    });
                    ui.label(what);
                    let seen = frame.and_then(|f| f.pose(s)).is_some();
                    ui.colored_label(
                        if seen { GOOD } else { BAD },
                        if seen { "seen" } else { "NOT SEEN" },
                    );
                    ui.end_row();
                }
            });
            let passes: Vec<String> = plan
                .passes
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    format!(
                        "pass {}: {}",
                        i + 1,
                        p.iter().map(|d| d.name()).collect::<Vec<_>>().join(" + ")
                    )
                })
                .collect();
            ui.label(passes.join(" · "));
            ui.weak(
                "Drag or type a station number to match where the receivers are plugged in; \
                 choosing other digits makes the default plan again.",
            );
        }
        Err(e) => {
            ui.colored_label(BAD, format!("{e}."));
        }
    }
    ui.add_space(4.0);
    let ok = h.plan.is_ok();
    if ui.add_enabled(ok, egui::Button::new("Next")).clicked() {
        commands.push(Command::Next);
    }
}

/// A role's station in the plan, to change (the session refuses one another role has).
fn station_ui(
    ui: &mut Ui,
    unit: usize,
    role: StationRole,
    station: Station,
    commands: &mut Vec<Command>,
) {
    let mut n = u32::from(station);
    let most = u32::try_from(unit).unwrap_or(u32::MAX).max(1);
    ui.add(egui::DragValue::new(&mut n).range(1..=most).speed(0.05))
        .on_hover_text(format!("the station {role} is plugged into"));
    if n != u32::from(station) {
        commands.push(Command::SetHandStation(role, n));
    }
}

/// The placement prompt's figures: the outer roaming receiver's distance to
/// every nail, the named digit's first when it is the nearest.
fn placement_ui(ui: &mut Ui, h: &HandView, digit: Digit, commands: &mut Vec<Command>) {
    if let Some(p) = &h.placement {
        let ok = p.check().is_ok();
        ui.colored_label(
            if ok { GOOD } else { BAD },
            match p.nearest() {
                Some(n) if n == digit && ok => format!("the roaming pair is on the {digit}"),
                Some(n) if n != digit => {
                    format!("the roaming pair looks to be on the {n}, not the {digit}")
                }
                _ => format!("the roaming pair is not where the {digit}'s would be"),
            },
        );
        egui::Grid::new("placement").striped(true).show(ui, |ui| {
            ui.strong(format!("receiver {} to the nail of", p.outer));
            ui.strong("mm");
            ui.end_row();
            for (d, mm) in &p.to_nails_mm {
                ui.label(d.name());
                ui.label(format!("{mm:.1}"));
                ui.end_row();
            }
            if let Some(pair) = p.pair_mm {
                ui.label("the two roaming receivers apart");
                ui.label(format!("{pair:.1}"));
                ui.end_row();
            }
        });
    } else {
        ui.colored_label(BAD, "the roaming receivers are not seen");
    }
    if ui.button("Next").clicked() {
        commands.push(Command::Next);
    }
}

/// The hand model: Build, then one report row per digit.
fn hand_model_ui(ui: &mut Ui, l: &Live, h: &HandView, commands: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!l.building, egui::Button::new("Build model"))
            .clicked()
        {
            commands.push(Command::BuildModel);
        }
        if l.building {
            ui.spinner();
            ui.label("building every digit…");
        }
        if ui
            .add_enabled(matches!(h.model, Some(Ok(()))), egui::Button::new("Next"))
            .clicked()
        {
            commands.push(Command::Next);
        }
    });
    if let Some(Err(e)) = &h.model {
        ui.colored_label(BAD, format!("the hand model could not be built: {e}"));
    }
}

/// The hand model's report: per digit its bone lengths, each joint's grasp
/// range and centre-to-axis distance, and the thumb's CMC axes.
pub fn hand_report_ui(ui: &mut Ui, h: &HandView) {
    if h.reports.is_empty() {
        return;
    }
    ui.label(RichText::new("Hand model, per digit").strong());
    egui::Grid::new("hand_report").striped(true).show(ui, |ui| {
        for head in [
            "digit",
            "bones (mm)",
            "joint: range°, centre-axis mm",
            "pivot mm",
        ] {
            ui.strong(head);
        }
        ui.end_row();
        for (d, r) in &h.reports {
            ui.label(d.name());
            ui.label(format!(
                "{:.1} / {:.1} / {:.1}",
                r.lengths_mm[0], r.lengths_mm[1], r.lengths_mm[2]
            ));
            let joints: Vec<String> = r
                .joints
                .iter()
                .map(|j| {
                    format!(
                        "{} {:.0}°, {}",
                        d.joint_name(j.joint),
                        j.range_deg,
                        j.centre_to_axis_mm
                            .map_or_else(|| "—".to_owned(), |m| format!("{m:.1}"))
                    )
                })
                .collect();
            ui.label(joints.join(" · "));
            ui.label(format!("{:.2}", r.pivot_rms_mm));
            ui.end_row();
        }
    });
    if let Some((sep, angle)) = h.cmc {
        ui.label(format!(
            "thumb CMC: two axes {sep:.1} mm apart at {angle:.0}° (the metacarpal relative to the dorsum; not trapeziometacarpal angles)"
        ));
    }
}

/// The hand's trials: Start trial / Stop trial, what was recorded, how many
/// digits the six receivers placed.
fn hand_trials_ui(ui: &mut Ui, h: &HandView, commands: &mut Vec<Command>) {
    let recording = h.phase == Phase::Recording;
    ui.horizontal(|ui| {
        if ui
            .add_enabled(
                !recording,
                egui::Button::new(format!("Start trial ({})", h.next_trial)),
            )
            .clicked()
        {
            commands.push(Command::Start);
        }
        if ui
            .add_enabled(recording, egui::Button::new("Stop trial"))
            .clicked()
        {
            commands.push(Command::Stop);
        }
        if recording {
            ui.label(
                RichText::new(format!("recording… {} frames", h.recording_frames))
                    .color(Color32::RED),
            );
        }
    });
    if !h.trials.is_empty() {
        ui.label(format!("recorded: {}", h.trials.join(", ")));
    }
    let (frames, placed) = h.trial_placed;
    if frames > 0 {
        let digits = h.plan.as_ref().map_or(1, |p| p.digits.len());
        ui.label(format!(
            "six receivers placed {:.0} % of the digit-frames ({placed} of {})",
            100.0 * placed as f64 / (frames * digits) as f64,
            frames * digits
        ));
    }
}

/// The right panel's body for the current hand step.
pub(super) fn hand_step_ui(ui: &mut Ui, l: &Live, h: &HandView, commands: &mut Vec<Command>) {
    let p = &l.protocol;
    match h.current {
        HandStep::Setup => hand_setup_ui(ui, l, h, commands),
        HandStep::StylusPivot | HandStep::Pass(_, PassStep::Reference) => {
            recording::pivot_or_reference_ui(ui, p, commands);
        }
        HandStep::Pass(d, PassStep::Place) => placement_ui(ui, h, d, commands),
        HandStep::Pass(_, PassStep::Landmarks) => landmarks::landmarks_ui(ui, p, commands),
        HandStep::Pass(_, PassStep::Grasp) => grasp::grasp_step_ui(ui, p, commands),
        HandStep::Pass(_, PassStep::Circumduction | PassStep::Opposition) => {
            ui.label(format!("{} frames", h.recording_frames));
            start_stop_next_ui(ui, h.phase == Phase::Recording, commands);
        }
        HandStep::Model => hand_model_ui(ui, l, h, commands),
        HandStep::Trials => hand_trials_ui(ui, h, commands),
    }
}
