//! `phalanx evaluate --subjects N --digits …`: a study of simulated hands
//! (`phalanx_synth::hand`), each built ([`HandModel::build`]) and held against its
//! truth ([`super::hand_truth`]), then the figures of HAND.md's targets over them all:
//! the thumb CMC's axes, six-receiver tracking per joint, the pinch.
//!
//! Every figure is the mean and the worst over its units: a CMC axis figure over the
//! hands; a tracking figure over the hands × the digits' joints of its group (each
//! unit one joint's RMS over the six-receiver trial); the pinch over the hands × the
//! fingers (each unit one finger's RMS error at contact). A hand whose model cannot
//! be built is counted and named, never left out silently.

use super::hand_truth::{HandTruthFigures, hand_truth_figures};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel};
use phalanx_core::sample::Hand;
use phalanx_synth::hand::{HandSubject, simulate_hand};
use phalanx_synth::{Realism, SimConfig};
use serde::Serialize;
use std::fmt::Write as _;

/// The `format` of the study's `--json`.
pub const HAND_STUDY_FORMAT: &str = "phalanx-hand-study/1";

/// What the study simulates.
#[derive(Debug, Clone)]
pub struct HandStudyOptions {
    /// Subjects (seeds `first_seed` .. `first_seed + subjects`).
    pub subjects: usize,
    /// The realism preset.
    pub realism: Realism,
    /// The hands of each subject.
    pub hands: Vec<Hand>,
    /// The first seed.
    pub first_seed: u64,
    /// The device rate, Hz.
    pub rate_hz: f64,
    /// The digits of every hand, thumb first.
    pub digits: Vec<Digit>,
    /// The hand build.
    pub build: HandBuildOptions,
}

/// One simulated hand of the study.
#[derive(Debug, Clone, Serialize)]
pub struct HandSession {
    /// Its subject's seed (the subject is `s<seed>`).
    pub seed: u64,
    /// Which hand.
    pub hand: Hand,
    /// Its figures, or why its model could not be built.
    #[serde(flatten)]
    pub outcome: HandOutcome,
}

/// A hand's figures, or its failure.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HandOutcome {
    /// Built and evaluated.
    Figures(Box<HandTruthFigures>),
    /// The build or the evaluation failed.
    Error(String),
}

/// One line of the summary: a figure's mean and worst over its units.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryLine {
    /// What it is.
    pub figure: String,
    /// Its unit, `mm` or `deg`.
    pub unit: &'static str,
    /// HAND.md's target (thesis preset, against truth), at most.
    pub target: Option<f64>,
    /// Units counted.
    pub n: usize,
    /// Their mean (`None` without units).
    pub mean: Option<f64>,
    /// Their largest.
    pub worst: Option<f64>,
    /// Units within the target.
    pub within_target: Option<usize>,
}

/// The study.
#[derive(Debug, Clone, Serialize)]
pub struct HandStudy {
    /// `phalanx-hand-study/1`.
    pub format: &'static str,
    /// Subjects.
    pub subjects: usize,
    /// The realism.
    pub realism: &'static str,
    /// The digits.
    pub digits: Vec<Digit>,
    /// The first seed.
    pub first_seed: u64,
    /// The rate, Hz.
    pub rate_hz: f64,
    /// Every hand.
    pub sessions: Vec<HandSession>,
    /// HAND.md's figures over every hand built.
    pub summary: Vec<SummaryLine>,
    /// Per `DIGIT.JOINT` of the six-receiver trial: the joint's RMS, mean and worst
    /// over the hands, mm.
    pub six_receiver_joints: Vec<SummaryLine>,
}

/// Simulates, builds and evaluates one hand of the study.
pub fn study_hand(options: &HandStudyOptions, k: usize, hand: Hand) -> HandSession {
    let seed = options.first_seed + k as u64;
    let mut subject = HandSubject::random(&format!("s{seed}"), seed);
    if options.realism == Realism::Thesis {
        subject = subject.realistic();
    }
    let config = options.realism.config(SimConfig {
        seed,
        hand,
        rate_hz: options.rate_hz,
        keep_every: 1,
        ..SimConfig::default()
    });
    let sim = simulate_hand(&subject, &config, &options.digits);
    let outcome = HandModel::build(&sim.capture, &options.build)
        .map_err(|e| format!("hand model: {e}"))
        .and_then(|model| {
            hand_truth_figures(&sim.capture, &model, &sim.truth, &sim.truth_joints)
                .map_err(|e| format!("{e:#}"))
        });
    HandSession {
        seed,
        hand,
        outcome: match outcome {
            Ok(f) => HandOutcome::Figures(Box::new(f)),
            Err(e) => HandOutcome::Error(e),
        },
    }
}

fn line(figure: &str, unit: &'static str, target: Option<f64>, values: &[f64]) -> SummaryLine {
    let n = values.len();
    SummaryLine {
        figure: figure.to_owned(),
        unit,
        target,
        n,
        mean: (n > 0).then(|| values.iter().sum::<f64>() / n as f64),
        worst: values.iter().copied().reduce(f64::max),
        within_target: target.map(|t| values.iter().filter(|&&v| v <= t).count()),
    }
}

/// The joints of a tracking group: the fingers' `mp`, `pip`, `dip` or the thumb's
/// `cmc`, `mp`, `ip` (not the tips: HAND.md's targets name the joints).
fn tracking_values(figures: &[&HandTruthFigures], thumb: bool) -> Vec<f64> {
    figures
        .iter()
        .filter_map(|f| f.six_receiver.as_ref())
        .flat_map(|t| &t.joints)
        .filter(|j| {
            let (d, joint) = j.name.split_once('.').unwrap_or_default();
            (d == "thumb") == thumb && joint != "tip"
        })
        .filter_map(|j| j.rms_mm)
        .collect()
}

impl HandStudy {
    /// The study's summary of its hands.
    pub fn of(options: &HandStudyOptions, sessions: Vec<HandSession>) -> Self {
        let figures: Vec<&HandTruthFigures> = sessions
            .iter()
            .filter_map(|s| match &s.outcome {
                HandOutcome::Figures(f) => Some(f.as_ref()),
                HandOutcome::Error(_) => None,
            })
            .collect();
        let cmc: Vec<_> = figures.iter().filter_map(|f| f.cmc).collect();
        let mut summary = Vec::new();
        if options.digits.contains(&Digit::Thumb) {
            let direction = |v: Vec<f64>, name| line(name, "deg", Some(3.0), &v);
            let place = |v: Vec<f64>, name| line(name, "mm", Some(2.0), &v);
            summary.extend([
                direction(
                    cmc.iter().map(|c| c.flexion.direction_deg).collect(),
                    "thumb CMC flexion axis, direction",
                ),
                place(
                    cmc.iter().map(|c| c.flexion.place_mm).collect(),
                    "thumb CMC flexion axis, place",
                ),
                direction(
                    cmc.iter().map(|c| c.abduction.direction_deg).collect(),
                    "thumb CMC abduction axis, direction",
                ),
                place(
                    cmc.iter().map(|c| c.abduction.place_mm).collect(),
                    "thumb CMC abduction axis, place",
                ),
            ]);
        }
        if options.digits.iter().any(|d| !d.is_thumb()) {
            summary.push(line(
                "six-receiver finger MP/PIP/DIP, RMS",
                "mm",
                Some(3.0),
                &tracking_values(&figures, false),
            ));
        }
        if options.digits.contains(&Digit::Thumb) {
            summary.push(line(
                "six-receiver thumb CMC/MP/IP, RMS",
                "mm",
                Some(4.0),
                &tracking_values(&figures, true),
            ));
            let pinch: Vec<f64> = figures
                .iter()
                .filter_map(|f| f.pinch.as_ref())
                .flatten()
                .filter_map(|p| p.error_rms_mm)
                .collect();
            if options.digits.len() > 1 {
                summary.push(line(
                    "pinch thumb tip to fingertip at contact, RMS error",
                    "mm",
                    Some(3.0),
                    &pinch,
                ));
            }
        }
        let mut names: Vec<String> = Vec::new();
        for f in &figures {
            for j in f.six_receiver.iter().flat_map(|t| &t.joints) {
                if !names.contains(&j.name) {
                    names.push(j.name.clone());
                }
            }
        }
        let six_receiver_joints = names
            .iter()
            .map(|name| {
                let v: Vec<f64> = figures
                    .iter()
                    .filter_map(|f| f.six_receiver.as_ref())
                    .flat_map(|t| &t.joints)
                    .filter(|j| &j.name == name)
                    .filter_map(|j| j.rms_mm)
                    .collect();
                line(name, "mm", None, &v)
            })
            .collect();
        Self {
            format: HAND_STUDY_FORMAT,
            subjects: options.subjects,
            realism: options.realism.name(),
            digits: options.digits.clone(),
            first_seed: options.first_seed,
            rate_hz: options.rate_hz,
            sessions,
            summary,
            six_receiver_joints,
        }
    }

    /// The tables.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let failed: Vec<&HandSession> = self
            .sessions
            .iter()
            .filter(|s| matches!(s.outcome, HandOutcome::Error(_)))
            .collect();
        let digits: Vec<&str> = self.digits.iter().map(|d| d.name()).collect();
        let _ = writeln!(
            s,
            "Whole-hand study: {} hands ({} subjects, seeds {}-{}), realism {}, digits {}, {} Hz; {} built",
            self.sessions.len(),
            self.subjects,
            self.first_seed,
            self.first_seed + self.subjects.saturating_sub(1) as u64,
            self.realism,
            digits.join(","),
            self.rate_hz,
            self.sessions.len() - failed.len()
        );
        for f in &failed {
            if let HandOutcome::Error(e) = &f.outcome {
                let _ = writeln!(s, "  FAILED s{} {} hand: {e}", f.seed, f.hand);
            }
        }
        let row = |s: &mut String, l: &SummaryLine, width: usize| {
            let v = |x: Option<f64>| x.map_or_else(|| "-".to_owned(), |x| format!("{x:.2}"));
            let target = l
                .target
                .map_or_else(|| "-".to_owned(), |t| format!("<= {t}"));
            let within = l
                .within_target
                .map_or_else(String::new, |k| format!("{k}/{}", l.n));
            let _ = writeln!(
                s,
                "{:<width$} {:>4} {:>8} {:>8} {:>8} {:>5} {:>7}",
                l.figure,
                l.unit,
                v(l.mean),
                v(l.worst),
                target,
                l.n,
                within
            );
        };
        let _ = writeln!(
            s,
            "{:<52} {:>4} {:>8} {:>8} {:>8} {:>5} {:>7}",
            "figure (HAND.md targets, against truth)",
            "unit",
            "mean",
            "worst",
            "target",
            "n",
            "within"
        );
        for l in &self.summary {
            row(&mut s, l, 52);
        }
        let _ = writeln!(s, "\nSix-receiver tracking per joint (each hand's RMS)");
        let _ = writeln!(
            s,
            "{:<12} {:>4} {:>8} {:>8} {:>8} {:>5}",
            "joint", "unit", "mean", "worst", "target", "n"
        );
        for l in &self.six_receiver_joints {
            row(&mut s, l, 12);
        }
        s
    }
}

/// Runs the study, calling `progress` after each hand.
pub fn run_hand_study(options: &HandStudyOptions, mut progress: impl FnMut()) -> HandStudy {
    let mut sessions = Vec::new();
    for k in 0..options.subjects {
        for &hand in &options.hands {
            sessions.push(study_hand(options, k, hand));
            progress();
        }
    }
    HandStudy::of(options, sessions)
}
