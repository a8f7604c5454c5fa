//! `phalanx evaluate HANDDIR`: a hand session folder (FORMATS.md). Each finger's pass
//! gets the single-finger evaluation (the thesis's tables, [`super::report`]) on its
//! own receivers (the thumb's has none: its CMC is no finger's MP); the hand model
//! ([`HandModel::build`]) is built once; with `truth.json`, the hand's figures against
//! the truth ([`super::hand_truth`]).

use super::hand_truth::{HandTruthFigures, finger_recordings, finger_truth, hand_truth_figures};
use super::{Report, report};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandCapture, HandModel};
use phalanx_core::hand_capture::{HandTruth, HandTruthRecording};
use phalanx_core::model::BuildOptions;
use std::fmt::Write as _;
use std::path::Path;

/// The `format` of `phalanx evaluate HANDDIR --json` (FORMATS.md).
pub const HAND_EVALUATION_FORMAT: &str = "phalanx-hand-evaluation/1";

/// One pass's single-finger evaluation, or why it has none.
pub enum PassReport {
    /// The thesis's tables of the pass.
    Done(Box<Report>),
    /// None for this pass, and why (the thumb's; a finger's whose single-digit
    /// evaluation failed, the hand model's build then says more).
    Failed(String),
}

/// What `phalanx evaluate HANDDIR` prints.
pub struct HandReport {
    /// Subject.
    pub subject: String,
    /// Which hand.
    pub hand: phalanx_core::sample::Hand,
    /// Per pass, thumb first.
    pub passes: Vec<(Digit, PassReport)>,
    /// The hand model and its tracking against the truth.
    pub truth: Option<HandTruthFigures>,
}

/// Evaluates a hand session folder.
pub fn hand_report(dir: &Path, options: &BuildOptions) -> anyhow::Result<HandReport> {
    let (capture, warnings) = phalanx_session::hand::read_hand(dir)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    let truth = phalanx_session::hand::read_hand_truth(dir)?;
    let build = HandBuildOptions {
        finger: *options,
        ..HandBuildOptions::default()
    };
    // As `model build`: a digit that does not build is left out, with a warning.
    let model = crate::hand_model::build_leaving_out(
        dir,
        &capture,
        &build,
        "left out of the hand's figures",
    )?;
    hand_report_of(dir, &capture, truth.as_ref(), &model, options)
}

/// The evaluation of a hand folder already read (`truth`: its `truth.json` and
/// `truth/`, if any) and its hand model already built: each finger pass's tables,
/// then the model against the truth. `phalanx batch` makes its hand entries' with it.
pub fn hand_report_of(
    dir: &Path,
    capture: &HandCapture,
    truth: Option<&(HandTruth, Vec<HandTruthRecording>)>,
    model: &HandModel,
    options: &BuildOptions,
) -> anyhow::Result<HandReport> {
    let mut passes = Vec::new();
    for pass in &capture.passes {
        let digit = pass.digit;
        let name = dir.join(digit.name()).display().to_string();
        let pass_truth = truth.and_then(|(t, r)| {
            let d = t.digits.iter().find(|d| d.digit == digit)?;
            Some((
                finger_truth(d, t.stylus_tip_in_sensor_mm),
                finger_recordings(digit, r),
            ))
        });
        if digit.is_thumb() {
            // The thesis's tables are a finger's: its build's gates (an MP hinge
            // crossing the sagittal plane, METHODS §17) are not the thumb's CMC.
            passes.push((
                digit,
                PassReport::Failed(
                    "the thesis's tables are a finger's; the thumb's model (its CMC's two axes) is the hand's, below".to_owned(),
                ),
            ));
            continue;
        }
        let one = report(&name, &pass.capture, pass_truth.as_ref(), options);
        passes.push((
            digit,
            match one {
                Ok(r) => PassReport::Done(Box::new(r)),
                Err(e) => {
                    eprintln!("phalanx: warning: no single-digit evaluation of {name}: {e:#}");
                    PassReport::Failed(format!("{e:#}"))
                }
            },
        ));
    }
    let truth = truth
        .map(|(t, r)| hand_truth_figures(capture, model, t, r))
        .transpose()?;
    Ok(HandReport {
        subject: capture.meta.subject.clone(),
        hand: capture.meta.hand,
        passes,
        truth,
    })
}

impl HandReport {
    /// The `--json` document (FORMATS.md, "The evaluation of a hand").
    pub fn to_json(&self) -> anyhow::Result<serde_json::Value> {
        let mut passes = serde_json::Map::new();
        for (digit, p) in &self.passes {
            let value = match p {
                PassReport::Done(r) => r.to_json()?,
                PassReport::Failed(e) => serde_json::json!({ "error": e }),
            };
            passes.insert(digit.name().to_owned(), value);
        }
        Ok(serde_json::json!({
            "format": HAND_EVALUATION_FORMAT,
            "subject": self.subject,
            "hand": self.hand,
            "digits": self.passes.iter().map(|(d, _)| d.name()).collect::<Vec<_>>(),
            "passes": passes,
            "truth": self.truth,
        }))
    }

    /// The tables: each pass's, then the hand's against the truth.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        for (digit, p) in &self.passes {
            let _ = writeln!(s, "== {digit} pass ==");
            match p {
                PassReport::Done(r) => s.push_str(&r.to_table()),
                PassReport::Failed(e) => {
                    let _ = writeln!(s, "no single-digit evaluation: {e}");
                }
            }
            s.push('\n');
        }
        if let Some(t) = &self.truth {
            s.push_str("== hand ==\n");
            s.push_str(&t.to_table());
        }
        s
    }
}
