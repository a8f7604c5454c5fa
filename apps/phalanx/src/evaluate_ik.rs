//! The chapter-5 part of `phalanx evaluate`: the thesis's Tables 5.1 and 5.2 for both
//! IK methods, and with truth, each method's error per joint.
//!
//! `thesis` runs on the orthogonal-axis model (as in the thesis), `user-axis` on the
//! user-axis model. The figures come from `phalanx_core::kinematics::evaluation`.

use phalanx_core::capture::{Capture, TruthRecording};
use phalanx_core::kinematics::evaluation::{
    DistanceStats, TruthErrors, TwoVsFour, error_against_truth, two_vs_four,
};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::model::FingerModel;
use phalanx_core::sample::{Frame, Joint};
use std::fmt::Write as _;

/// The figures behind the tables, for one session.
#[derive(Debug, Clone)]
pub struct IkEvaluation {
    /// Tables 5.1 and 5.2 on the grasp, per method.
    pub two_vs_four: Vec<TwoVsFour>,
    /// Per recording with truth, per method: the error of every joint.
    pub against_truth: Vec<(String, TruthErrors)>,
}

fn model_for<'a>(
    method: IkMethod,
    user: &'a FingerModel,
    orthogonal: &'a FingerModel,
) -> &'a FingerModel {
    match method {
        IkMethod::Thesis => orthogonal,
        IkMethod::UserAxis => user,
    }
}

/// Computes the chapter-5 figures: two- against four-receiver joints on the grasp,
/// and, for every recording with a truth (the grasp and the trials), each method's
/// error per joint.
pub fn evaluate_ik(
    capture: &Capture,
    user: &FingerModel,
    orthogonal: &FingerModel,
    truth: Option<&[TruthRecording]>,
) -> anyhow::Result<IkEvaluation> {
    let mut two = Vec::new();
    for method in IkMethod::ALL {
        let model = model_for(method, user, orthogonal);
        two.push(
            two_vs_four(model, method, &capture.grasp)
                .map_err(|e| anyhow::anyhow!("grasp.csv, {method}: {e}"))?,
        );
    }
    let mut against_truth = Vec::new();
    if let Some(truth) = truth {
        let recordings: Vec<(&str, &[Frame])> =
            std::iter::once(("grasp", capture.grasp.as_slice()))
                .chain(
                    capture
                        .trials
                        .iter()
                        .map(|t| (t.name.as_str(), t.frames.as_slice())),
                )
                .collect();
        for (name, frames) in recordings {
            let Some(rec) = truth.iter().find(|r| r.name == name) else {
                continue;
            };
            for method in IkMethod::ALL {
                let model = model_for(method, user, orthogonal);
                let errors = error_against_truth(model, method, frames, &rec.joints)
                    .map_err(|e| anyhow::anyhow!("{name}, {method}: {e}"))?;
                against_truth.push((name.to_owned(), errors));
            }
        }
    }
    Ok(IkEvaluation {
        two_vs_four: two,
        against_truth,
    })
}

fn r(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_owned(), |r| format!("{r:.2}"))
}

fn ms(d: &DistanceStats) -> String {
    format!("{:.2} ({:.2})", d.mean_mm, d.sd_mm)
}

impl IkEvaluation {
    /// The tables as text, thesis values alongside.
    pub fn to_table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "Table 5.1  Pearson r, PIP centre 2R vs 4R (dorsum receiver frame); thesis: X, Z >= 0.96, Y >= 0.86 (one subject 0.65)"
        );
        let _ = writeln!(out, "  {:<10} {:>6} {:>6} {:>6}", "method", "X", "Y", "Z");
        for t in &self.two_vs_four {
            let [x, y, z] = t.pip_pearson;
            let _ = writeln!(
                out,
                "  {:<10} {:>6} {:>6} {:>6}",
                t.method.name(),
                r(x),
                r(y),
                r(z)
            );
        }
        let _ = writeln!(
            out,
            "Table 5.2  mean (SD) distance 2R vs 4R, mm; thesis: PIP 2.4-5.6, MP 0.6-1.5"
        );
        let _ = writeln!(
            out,
            "  {:<10} {:>14} {:>14} {:>8} {:>8}",
            "method", "PIP", "MP", "frames", "skipped"
        );
        for t in &self.two_vs_four {
            let _ = writeln!(
                out,
                "  {:<10} {:>14} {:>14} {:>8} {:>8}",
                t.method.name(),
                ms(&t.pip),
                ms(&t.mp),
                t.pip.n,
                t.tracker.missing_dorsum + t.tracker.missing_distal
            );
        }
        if !self.against_truth.is_empty() {
            let _ = writeln!(out, "Two-receiver IK against truth, mean (SD) error, mm");
            let _ = writeln!(
                out,
                "  {:<14} {:<10} {:>13} {:>13} {:>13} {:>13}",
                "recording", "method", "MP", "PIP", "DIP", "tip"
            );
            for (name, e) in &self.against_truth {
                let cells: Vec<String> = Joint::ALL.iter().map(|j| ms(e.get(*j))).collect();
                let _ = writeln!(
                    out,
                    "  {:<14} {:<10} {:>13} {:>13} {:>13} {:>13}",
                    name,
                    e.method.name(),
                    cells[0],
                    cells[1],
                    cells[2],
                    cells[3]
                );
            }
        }
        out
    }
}
