//! Many simulated subjects through the thesis's evaluation (METHODS §10, §15): the
//! thesis's own figures (3-1-1, 4-2-1, 4-2-2, 4-2-3, 4-2-4, 5-2) computed by the thesis's
//! method and by ours, and each of our departures from the thesis scored against the
//! truth, side by side with the thesis's method on the same data.
//!
//! The methods compared, each built from the same session:
//!
//! | name | centres | axes | MP axis | IK |
//! | --- | --- | --- | --- | --- |
//! | thesis | plain SCoRE | line fit (eq. 4.1) | hinge | algorithm 5.1 on the orthogonal model |
//! | SARA | plain SCoRE | SARA | hinge | |
//! | SARA + reference MP | plain SCoRE | SARA | reference posture | |
//! | drift | drifting offset everywhere | SARA | reference posture | |
//! | default | [`BuildOptions::default`]: chosen from the data | SARA | chosen | user-axis chain |
//!
//! `phalanx evaluate --subjects N --realism thesis` prints [`Study::to_table`]; the
//! example `thesis_study` does the same from the library.

use super::{Realism, SimConfig, SimulatedSession, TWO_RECEIVER_TRIAL, simulate_session};
use phalanx_core::kinematics::evaluation::{error_against_truth, two_vs_four};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::metrics::targets::{TargetOptions, evaluate_targets};
use phalanx_core::metrics::{MeanSd, fingertip_at_max_flexion, length_table, truth_errors};
use phalanx_core::model::{
    AxesKind, AxisMethod, BuildOptions, FingerModel, JointQuality, ModelError, ModelQuality,
    ModelSelection, build_model_report,
};
use phalanx_core::sample::Hand;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// What to simulate and how to build the default model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyOptions {
    /// Random subjects (each simulated once per hand).
    pub subjects: usize,
    /// How hard the sessions are.
    pub realism: Realism,
    /// The hands each subject is simulated with.
    pub hands: Vec<Hand>,
    /// The first subject's seed; subject `k` has `first_seed + k`.
    pub first_seed: u64,
    /// Device rate, Hz.
    pub rate_hz: f64,
    /// Keep every n-th frame (as the sessions under `data/`).
    pub keep_every: usize,
    /// The default model's build (ours).
    pub build: BuildOptions,
}

impl Default for StudyOptions {
    /// 20 subjects, both hands, the `thesis` realism, 240 Hz, every frame.
    fn default() -> Self {
        Self {
            subjects: 20,
            realism: Realism::Thesis,
            hands: vec![Hand::Right, Hand::Left],
            first_seed: 1000,
            rate_hz: 240.0,
            keep_every: 1,
            build: BuildOptions::default(),
        }
    }
}

/// The thesis's figures for one session, by one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThesisFigures {
    /// 3-1-1: `|t + R q − p|` over the pivot, mm.
    pub pivot_mm: MeanSd,
    /// 4-2-1: each cycle's centre to the DIP axis, mm.
    pub centre_to_axis_dip_mm: MeanSd,
    /// 4-2-1: the same for the PIP, mm.
    pub centre_to_axis_pip_mm: MeanSd,
    /// 4-2-2, Table 4.1: the SD over the grasps of the middle phalanx's length, mm.
    pub length_sd_middle_mm: f64,
    /// The same for the proximal phalanx, mm.
    pub length_sd_proximal_mm: f64,
    /// 4-2-3: the user-axis model's fingertip at maximal flexion against the distal
    /// receiver's, per cycle, mm.
    pub fingertip_user_mm: MeanSd,
    /// 4-2-3: the orthogonal-axis model's, mm.
    pub fingertip_orthogonal_mm: MeanSd,
    /// 4-2-4: the user-axis model's fingertip against the target notches, over the notch
    /// means, mm (when the session has the task).
    pub notch_user_mm: Option<MeanSd>,
    /// 4-2-4: the orthogonal-axis model's, mm.
    pub notch_orthogonal_mm: Option<MeanSd>,
    /// 5-2, Table 5.2: the PIP two- against four-receiver distance over the grasp, mean mm.
    pub two_vs_four_pip_mm: f64,
    /// 5-2, Table 5.2: the MP's, mean mm.
    pub two_vs_four_mp_mm: f64,
    /// 5-2, Table 5.1: Pearson's r of the PIP's X, Y, Z, two against four receivers, in
    /// the calibrated dorsum frame.
    pub pearson_pip: [Option<f64>; 3],
}

/// Each of our departures from the thesis against the truth, for one session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodErrors {
    /// Axis errors `[mp, pip, dip]`, degrees: the thesis's line fit (plain centres, hinge MP).
    pub axis_line_fit_deg: [f64; 3],
    /// The same with SARA.
    pub axis_sara_deg: [f64; 3],
    /// Centre errors `[mp, pip, dip]` at the reference posture, mm: plain SCoRE (SARA axes).
    pub centre_plain_mm: [f64; 3],
    /// The drifting-offset centre at every joint.
    pub centre_drift_mm: [f64; 3],
    /// The default build's.
    pub centre_default_mm: [f64; 3],
    /// The thesis method's (plain SCoRE, line-fit axes, hinge MP).
    pub centre_thesis_mm: [f64; 3],
    /// Bone length errors `|estimate − truth|` `[proximal, middle, distal]`, mm: plain.
    pub length_plain_mm: [f64; 3],
    /// The drifting-offset centres'.
    pub length_drift_mm: [f64; 3],
    /// The default build's.
    pub length_default_mm: [f64; 3],
    /// The MP axis error with the grasp's hinge axis, degrees.
    pub mp_axis_hinge_deg: f64,
    /// The MP axis error with the flexion axis at the reference posture, degrees.
    pub mp_axis_reference_deg: f64,
    /// The two-receiver trial's PIP error, mm (mean over frames): the thesis's pipeline
    /// (its model, orthogonal axes, algorithm 5.1).
    pub ik_pip_thesis_mm: f64,
    /// Algorithm 5.1 on the default build's orthogonal model.
    pub ik_pip_algorithm51_mm: f64,
    /// The user-axis chain on the default build's model.
    pub ik_pip_user_axis_mm: f64,
    /// The default build's fingertip (the `tip` landmark) at the reference posture, mm.
    pub tip_default_mm: f64,
    /// The same with the stylus corrected by its pivot ([`phalanx_core::pivot::StylusCorrection`]).
    pub tip_corrected_mm: f64,
    /// Centre errors `[mp, pip, dip]` of the default build with the stylus corrected, mm.
    pub centre_corrected_mm: [f64; 3],
    /// 4-2-4 with the stylus corrected (notches and landmarks), user axes, mm.
    pub notch_user_corrected_mm: Option<f64>,
    /// The pivot residual's RMS before and after the correction, mm.
    pub pivot_rms_corrected_mm: Option<[f64; 2]>,
}

/// One simulated session of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionStudy {
    /// The subject's name.
    pub subject: String,
    /// The hand.
    pub hand: Hand,
    /// The seed of subject and session.
    pub seed: u64,
    /// The thesis's figures by the thesis's method.
    pub thesis: ThesisFigures,
    /// The same figures by the default build (user-axis IK for 5-2).
    pub ours: ThesisFigures,
    /// Against the truth.
    pub truth: MethodErrors,
    /// What the default build chose and why.
    pub selection: Option<ModelSelection>,
}

/// A whole study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Study {
    /// How it was run.
    pub options: StudyOptions,
    /// Per session.
    pub sessions: Vec<SessionStudy>,
}

/// The subject and session `k` of a study (subject `s{seed}`, each hand), simulated with
/// the target task.
pub fn study_session(options: &StudyOptions, k: usize, hand: Hand) -> (SimulatedSession, u64) {
    study_session_with(options, k, hand, |_| {})
}

/// [`study_session`] with the subject changed by `adjust` before it is simulated (a
/// study of what one parameter costs, e.g. its landmark depths).
pub fn study_session_with(
    options: &StudyOptions,
    k: usize,
    hand: Hand,
    adjust: impl FnOnce(&mut crate::Subject),
) -> (SimulatedSession, u64) {
    let seed = options.first_seed + k as u64;
    let mut subject = options.realism.subject(&format!("s{seed}"), seed);
    adjust(&mut subject);
    let config = options.realism.config(SimConfig {
        seed,
        hand,
        rate_hz: options.rate_hz,
        keep_every: options.keep_every,
        targets: true,
        ..SimConfig::default()
    });
    (simulate_session(&subject, &config), seed)
}

/// The thesis's build: plain SCoRE centres, the line-fit axes, the MP's hinge axis.
pub fn thesis_build() -> BuildOptions {
    BuildOptions {
        axis_method: AxisMethod::Thesis,
        artefact_drift: false,
        mp_reference_axis: false,
        choose_centres_from_data: false,
        choose_mp_axis_from_data: false,
        ..BuildOptions::default()
    }
}

fn fixed(axis_method: AxisMethod, drift: bool, mp_reference_axis: bool) -> BuildOptions {
    BuildOptions {
        axis_method,
        artefact_drift: drift,
        mp_reference_axis,
        choose_centres_from_data: false,
        choose_mp_axis_from_data: false,
        ..BuildOptions::default()
    }
}

fn centre_to_axis(q: &JointQuality) -> MeanSd {
    MeanSd::of(
        q.cycle_centre_to_thesis_axis_mm
            .as_ref()
            .filter(|_| q.axis_method_used == AxisMethod::Thesis)
            .unwrap_or(&q.cycle_centre_to_sara_axis_mm),
    )
}

/// Why a session of the study could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A model could not be built.
    #[error("{subject} ({hand}): {source}")]
    Model {
        /// The subject.
        subject: String,
        /// The hand.
        hand: Hand,
        /// Why.
        source: ModelError,
    },
    /// An evaluation step failed.
    #[error("{subject} ({hand}): {what}")]
    Evaluation {
        /// The subject.
        subject: String,
        /// The hand.
        hand: Hand,
        /// What failed.
        what: String,
    },
}

struct Built {
    user: FingerModel,
    user_q: ModelQuality,
    orthogonal: FingerModel,
    orthogonal_q: ModelQuality,
}

fn figures(s: &SimulatedSession, b: &Built, ik: (IkMethod, bool)) -> Result<ThesisFigures, String> {
    let grasp = &s.capture.grasp;
    let q = &b.user_q;
    let lengths = length_table(&b.user, q, grasp);
    let targets = evaluate_targets(
        &s.capture,
        &b.user,
        &b.orthogonal,
        None,
        &TargetOptions::default(),
    )
    .map_err(|e| e.to_string())?;
    let (method, on_user) = ik;
    let ik_model = if on_user { &b.user } else { &b.orthogonal };
    let two = two_vs_four(ik_model, method, grasp).map_err(|e| e.to_string())?;
    Ok(ThesisFigures {
        pivot_mm: MeanSd {
            mean: q.pivot.mean_mm,
            sd: q.pivot.sd_mm,
            n: q.pivot.frames_used,
        },
        centre_to_axis_dip_mm: centre_to_axis(&q.joints.dip),
        centre_to_axis_pip_mm: centre_to_axis(&q.joints.pip),
        length_sd_middle_mm: lengths.middle.sd,
        length_sd_proximal_mm: lengths.proximal.sd,
        fingertip_user_mm: MeanSd::of(&fingertip_at_max_flexion(&b.user, q, grasp)),
        fingertip_orthogonal_mm: MeanSd::of(&fingertip_at_max_flexion(
            &b.orthogonal,
            &b.orthogonal_q,
            grasp,
        )),
        notch_user_mm: targets.as_ref().map(|t| t.all.user_model.of_notch_means),
        notch_orthogonal_mm: targets
            .as_ref()
            .map(|t| t.all.orthogonal_model.of_notch_means),
        two_vs_four_pip_mm: two.pip.mean_mm,
        two_vs_four_mp_mm: two.mp.mean_mm,
        pearson_pip: two.pip_pearson_calibrated,
    })
}

/// Evaluates one simulated session by every method of the study.
pub fn evaluate_session(
    s: &SimulatedSession,
    seed: u64,
    build: &BuildOptions,
) -> Result<SessionStudy, StudyError> {
    let subject = s.capture.meta.subject.clone();
    let hand = s.capture.meta.hand;
    let model_err = |source| StudyError::Model {
        subject: subject.clone(),
        hand,
        source,
    };
    let eval_err = |what: String| StudyError::Evaluation {
        subject: subject.clone(),
        hand,
        what,
    };
    let both = |options: &BuildOptions| -> Result<Built, StudyError> {
        let (user, user_q) = build_model_report(
            &s.capture,
            &BuildOptions {
                axes: AxesKind::User,
                ..*options
            },
        )
        .map_err(model_err)?;
        let (orthogonal, orthogonal_q) = build_model_report(
            &s.capture,
            &BuildOptions {
                axes: AxesKind::Orthogonal,
                ..*options
            },
        )
        .map_err(model_err)?;
        Ok(Built {
            user,
            user_q,
            orthogonal,
            orthogonal_q,
        })
    };
    let one = |options: BuildOptions| build_model_report(&s.capture, &options).map_err(model_err);
    let thesis = both(&thesis_build())?;
    let ours = both(build)?;
    let (sara, sara_q) = one(fixed(AxisMethod::Sara, false, false))?;
    let (sara_ref, sara_ref_q) = one(fixed(AxisMethod::Sara, false, true))?;
    let (drift, drift_q) = one(fixed(AxisMethod::Sara, true, true))?;
    let corrected = both(&BuildOptions {
        stylus_correction: true,
        ..*build
    })?;

    let errors = |m: &FingerModel, q: &ModelQuality| {
        truth_errors(m, q, &s.truth, &s.truth_joints, &s.capture.grasp)
    };
    let (e_thesis, e_sara, e_ref, e_drift, e_default) = (
        errors(&thesis.user, &thesis.user_q),
        errors(&sara, &sara_q),
        errors(&sara_ref, &sara_ref_q),
        errors(&drift, &drift_q),
        errors(&ours.user, &ours.user_q),
    );
    let e_corrected = errors(&corrected.user, &corrected.user_q);
    let corrected_notch = evaluate_targets(
        &s.capture,
        &corrected.user,
        &corrected.orthogonal,
        None,
        &TargetOptions::default(),
    )
    .map_err(|e| eval_err(e.to_string()))?
    .map(|t| t.all.user_model.of_notch_means.mean);
    let centres = |e: &phalanx_core::metrics::ModelTruthErrors| {
        [e.centre_mm.mp, e.centre_mm.pip, e.centre_mm.dip]
    };
    let axes = |e: &phalanx_core::metrics::ModelTruthErrors| {
        [e.axis_deg.mp, e.axis_deg.pip, e.axis_deg.dip]
    };
    let lengths = |e: &phalanx_core::metrics::ModelTruthErrors| e.length_mm.map(f64::abs);

    let trial = s
        .capture
        .trial(TWO_RECEIVER_TRIAL)
        .ok_or_else(|| eval_err("no two-receiver trial".to_owned()))?;
    let trial_truth = s
        .truth_joints
        .iter()
        .find(|r| r.name == TWO_RECEIVER_TRIAL)
        .ok_or_else(|| eval_err("no truth of the two-receiver trial".to_owned()))?;
    let ik = |m: &FingerModel, method| {
        error_against_truth(m, method, &trial.frames, &trial_truth.joints)
            .map(|e| e.pip.mean_mm)
            .map_err(|e| eval_err(e.to_string()))
    };
    let truth = MethodErrors {
        axis_line_fit_deg: axes(&e_thesis),
        axis_sara_deg: axes(&e_sara),
        centre_plain_mm: centres(&e_sara),
        centre_drift_mm: centres(&e_drift),
        centre_default_mm: centres(&e_default),
        centre_thesis_mm: centres(&e_thesis),
        length_plain_mm: lengths(&e_sara),
        length_drift_mm: lengths(&e_drift),
        length_default_mm: lengths(&e_default),
        mp_axis_hinge_deg: e_sara.axis_deg.mp,
        mp_axis_reference_deg: e_ref.axis_deg.mp,
        ik_pip_thesis_mm: ik(&thesis.orthogonal, IkMethod::Thesis)?,
        ik_pip_algorithm51_mm: ik(&ours.orthogonal, IkMethod::Thesis)?,
        ik_pip_user_axis_mm: ik(&ours.user, IkMethod::UserAxis)?,
        tip_default_mm: e_default.tip_mm,
        tip_corrected_mm: e_corrected.tip_mm,
        centre_corrected_mm: centres(&e_corrected),
        notch_user_corrected_mm: corrected_notch,
        pivot_rms_corrected_mm: corrected
            .user_q
            .stylus_correction
            .map(|c| [c.rms_before_mm, c.rms_after_mm]),
    };
    Ok(SessionStudy {
        subject: subject.clone(),
        hand,
        seed,
        thesis: figures(s, &thesis, (IkMethod::Thesis, false)).map_err(eval_err)?,
        ours: figures(s, &ours, (IkMethod::UserAxis, true)).map_err(eval_err)?,
        truth,
        selection: ours.user_q.selection.clone(),
    })
}

/// Runs the study: every subject, every hand, one after the other (`progress` is told
/// each finished session).
pub fn run_study(
    options: &StudyOptions,
    mut progress: impl FnMut(&SessionStudy),
) -> Result<Study, StudyError> {
    let mut sessions = Vec::new();
    for k in 0..options.subjects {
        for &hand in &options.hands {
            let (s, seed) = study_session(options, k, hand);
            let one = evaluate_session(&s, seed, &options.build)?;
            progress(&one);
            sessions.push(one);
        }
    }
    Ok(Study {
        options: options.clone(),
        sessions,
    })
}

/// The mean and SD of values pooled from groups given by their own mean, SD and count
/// (the thesis pools its subjects' repetitions).
pub fn pooled(groups: &[MeanSd]) -> MeanSd {
    let n: usize = groups.iter().map(|g| g.n).sum();
    if n == 0 {
        return MeanSd::default();
    }
    let mean = groups.iter().map(|g| g.mean * g.n as f64).sum::<f64>() / n as f64;
    let var = groups
        .iter()
        .map(|g| g.n as f64 * (g.sd * g.sd + (g.mean - mean).powi(2)))
        .sum::<f64>()
        / n as f64;
    MeanSd {
        mean,
        sd: var.max(0.0).sqrt(),
        n,
    }
}

/// A figure of the thesis and the spread it was reported with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThesisValue {
    /// The figure's name.
    pub name: &'static str,
    /// The reported mean (or the low end of a reported range), mm.
    pub mean: f64,
    /// The reported SD (or, for a range, half its width around its middle), mm.
    pub sd: f64,
}

/// The thesis's reported figures (METHODS §10), in the order of [`Study::to_table`].
pub const THESIS_VALUES: [ThesisValue; 9] = [
    ThesisValue {
        name: "3-1-1 stylus pivot error",
        mean: 0.5,
        sd: 0.3,
    },
    ThesisValue {
        name: "4-2-1 cycle centre to axis, DIP",
        mean: 0.2,
        sd: 0.1,
    },
    ThesisValue {
        name: "4-2-1 cycle centre to axis, PIP",
        mean: 0.3,
        sd: 0.1,
    },
    ThesisValue {
        name: "4-2-3 fingertip at max flexion, user axes",
        mean: 2.7,
        sd: 1.3,
    },
    ThesisValue {
        name: "4-2-3 fingertip at max flexion, orthogonal axes",
        mean: 5.4,
        sd: 3.4,
    },
    ThesisValue {
        name: "4-2-4 fingertip to the notches, user axes",
        mean: 2.6,
        sd: 0.9,
    },
    ThesisValue {
        name: "4-2-4 fingertip to the notches, orthogonal axes",
        mean: 4.7,
        sd: 1.7,
    },
    // Table 5.2's five subjects: PIP 2.4, 3.4, 2.4, 3.3, 5.6 (mean 3.4, SD 1.2).
    ThesisValue {
        name: "5-2 PIP two vs four receivers, per subject",
        mean: 3.42,
        sd: 1.18,
    },
    // MP 1.5, 1.2, 0.7, 0.6, 1.3 (mean 1.06, SD 0.35).
    ThesisValue {
        name: "5-2 MP two vs four receivers, per subject",
        mean: 1.06,
        sd: 0.35,
    },
];

/// Our value of each of [`THESIS_VALUES`] over a set of sessions, by one method: the
/// pooled mean and SD (per-frame or per-cycle figures pooled as the thesis pools its
/// subjects' repetitions; the 5-2 distances over the per-session means, as Table 5.2 is
/// per subject), and the SD of the per-session means (for the standard error of our mean).
pub fn thesis_figures_of(figures: &[&ThesisFigures]) -> [(MeanSd, f64); 9] {
    let group = |f: &dyn Fn(&ThesisFigures) -> Option<MeanSd>| {
        let groups: Vec<MeanSd> = figures.iter().filter_map(|x| f(x)).collect();
        let means: Vec<f64> = groups.iter().map(|g| g.mean).collect();
        (pooled(&groups), MeanSd::of(&means).sd)
    };
    let per_session = |f: &dyn Fn(&ThesisFigures) -> f64| {
        let v: Vec<f64> = figures.iter().map(|x| f(x)).collect();
        let m = MeanSd::of(&v);
        (m, m.sd)
    };
    [
        group(&|f| Some(f.pivot_mm)),
        group(&|f| Some(f.centre_to_axis_dip_mm)),
        group(&|f| Some(f.centre_to_axis_pip_mm)),
        group(&|f| Some(f.fingertip_user_mm)),
        group(&|f| Some(f.fingertip_orthogonal_mm)),
        group(&|f| f.notch_user_mm),
        group(&|f| f.notch_orthogonal_mm),
        per_session(&|f| f.two_vs_four_pip_mm),
        per_session(&|f| f.two_vs_four_mp_mm),
    ]
}

fn stats(values: impl Iterator<Item = f64>) -> (MeanSd, f64) {
    let v: Vec<f64> = values.collect();
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (MeanSd::of(&v), max)
}

impl Study {
    /// The thesis's figures by the thesis's method, over every session.
    pub fn thesis_figures(&self) -> [(MeanSd, f64); 9] {
        thesis_figures_of(&self.sessions.iter().map(|s| &s.thesis).collect::<Vec<_>>())
    }

    /// The same figures by the default build.
    pub fn our_figures(&self) -> [(MeanSd, f64); 9] {
        thesis_figures_of(&self.sessions.iter().map(|s| &s.ours).collect::<Vec<_>>())
    }

    /// Over all sessions, the largest amount by which the default build's worst centre
    /// error exceeds the better of plain SCoRE's and the drifting-offset centres' (mm;
    /// ≤ 0 where the default is the better one everywhere).
    pub fn default_excess_over_better_mm(&self) -> f64 {
        self.sessions
            .iter()
            .map(|s| {
                let worst = |c: &[f64; 3]| c.iter().copied().fold(0.0, f64::max);
                let t = &s.truth;
                worst(&t.centre_default_mm)
                    - worst(&t.centre_plain_mm).min(worst(&t.centre_drift_mm))
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The report: the thesis's figures (its method and ours) against its reported
    /// values, then each of our departures from the thesis against the truth.
    pub fn to_table(&self) -> String {
        let mut out = String::new();
        let w = &mut out;
        let o = &self.options;
        let _ = writeln!(
            w,
            "Study: {} sessions ({} subjects × {} hand(s)), realism {}, {} Hz{}",
            self.sessions.len(),
            o.subjects,
            o.hands.len(),
            o.realism,
            o.rate_hz,
            if o.keep_every > 1 {
                format!(", every {}th frame kept", o.keep_every)
            } else {
                String::new()
            }
        );
        let _ = writeln!(
            w,
            "\nThe thesis's figures: pooled mean (SD) over the sessions [SD of the session means]"
        );
        let _ = writeln!(
            w,
            "  {:<50} {:>12}  {:>22}  {:>22}",
            "figure", "thesis", "thesis method", "default build"
        );
        let th = self.thesis_figures();
        let ours = self.our_figures();
        for (k, v) in THESIS_VALUES.iter().enumerate() {
            let cell = |(m, s): (MeanSd, f64)| format!("{:.2} ({:.2}) [{s:.2}]", m.mean, m.sd);
            let _ = writeln!(
                w,
                "  {:<50} {:>12}  {:>22}  {:>22}",
                v.name,
                format!("{:.1} ({:.1})", v.mean, v.sd),
                cell(th[k]),
                cell(ours[k])
            );
        }
        let sd = |f: &dyn Fn(&SessionStudy) -> f64| stats(self.sessions.iter().map(f));
        let cell2 = |(m, max): (MeanSd, f64)| format!("{:.2} ({:.2}) max {max:.2}", m.mean, m.sd);
        let _ = writeln!(
            w,
            "  {:<50} {:>12}  {:>22}  {:>22}",
            "4-2-2 length SD over the grasps, middle",
            "< 0.2",
            cell2(sd(&|s| s.thesis.length_sd_middle_mm)),
            cell2(sd(&|s| s.ours.length_sd_middle_mm))
        );
        let _ = writeln!(
            w,
            "  {:<50} {:>12}  {:>22}  {:>22}",
            "4-2-2 length SD over the grasps, proximal",
            "< 0.2",
            cell2(sd(&|s| s.thesis.length_sd_proximal_mm)),
            cell2(sd(&|s| s.ours.length_sd_proximal_mm))
        );
        for (k, axis, bound) in [(0, "X", "≥ 0.96"), (1, "Y", "≥ 0.65"), (2, "Z", "≥ 0.96")] {
            let r = |f: &dyn Fn(&SessionStudy) -> Option<f64>| {
                let v: Vec<f64> = self.sessions.iter().filter_map(f).collect();
                let min = v.iter().copied().fold(f64::INFINITY, f64::min);
                format!("{:.2} min {min:.2}", MeanSd::of(&v).mean)
            };
            let _ = writeln!(
                w,
                "  {:<50} {:>12}  {:>22}  {:>22}",
                format!("5-2 Pearson r of the PIP's {axis} (calibrated dorsum)"),
                bound,
                r(&|s| s.thesis.pearson_pip[k]),
                r(&|s| s.ours.pearson_pip[k])
            );
        }

        let _ = writeln!(
            w,
            "\nOur departures from the thesis, against the truth: mean (SD) max over the sessions; 'better' counts the sessions where the second beats the first"
        );
        let _ = writeln!(
            w,
            "  {:<44} {:>26} {:>26} {:>8}",
            "figure", "thesis's / baseline", "ours", "better"
        );
        let row = |w: &mut String,
                   name: &str,
                   a: &dyn Fn(&SessionStudy) -> f64,
                   b: &dyn Fn(&SessionStudy) -> f64| {
            let wins = self.sessions.iter().filter(|s| b(s) < a(s)).count();
            let _ = writeln!(
                w,
                "  {:<44} {:>26} {:>26} {:>8}",
                name,
                cell2(sd(a)),
                cell2(sd(b)),
                format!("{wins}/{}", self.sessions.len())
            );
        };
        let _ = writeln!(w, "  SARA against the line fit (eq. 4.1), axis error [deg]");
        for (k, j) in [(1, "PIP"), (2, "DIP")] {
            row(
                w,
                &format!("    {j}: line fit → SARA"),
                &|s| s.truth.axis_line_fit_deg[k],
                &|s| s.truth.axis_sara_deg[k],
            );
        }
        let _ = writeln!(w, "  The MP axis [deg]");
        row(
            w,
            "    hinge → flexion axis at the reference",
            &|s| s.truth.mp_axis_hinge_deg,
            &|s| s.truth.mp_axis_reference_deg,
        );
        let _ = writeln!(w, "  Centres at the reference posture [mm]");
        for (k, j) in [(0, "MP"), (1, "PIP"), (2, "DIP")] {
            row(
                w,
                &format!("    {j}: plain SCoRE → drifting offset"),
                &|s| s.truth.centre_plain_mm[k],
                &|s| s.truth.centre_drift_mm[k],
            );
            row(
                w,
                &format!("    {j}: plain SCoRE → default (chosen)"),
                &|s| s.truth.centre_plain_mm[k],
                &|s| s.truth.centre_default_mm[k],
            );
            row(
                w,
                &format!("    {j}: thesis method → default"),
                &|s| s.truth.centre_thesis_mm[k],
                &|s| s.truth.centre_default_mm[k],
            );
        }
        let worst = |c: &[f64; 3]| c.iter().copied().fold(0.0, f64::max);
        let _ = writeln!(w, "  Bone lengths, largest |error| [mm]");
        row(
            w,
            "    plain SCoRE → drifting offset",
            &|s| worst(&s.truth.length_plain_mm),
            &|s| worst(&s.truth.length_drift_mm),
        );
        row(
            w,
            "    plain SCoRE → default (chosen)",
            &|s| worst(&s.truth.length_plain_mm),
            &|s| worst(&s.truth.length_default_mm),
        );
        let _ = writeln!(w, "  Two-receiver IK, PIP error on the free trial [mm]");
        row(
            w,
            "    thesis pipeline → user-axis (default)",
            &|s| s.truth.ik_pip_thesis_mm,
            &|s| s.truth.ik_pip_user_axis_mm,
        );
        row(
            w,
            "    algorithm 5.1 → user-axis (same build)",
            &|s| s.truth.ik_pip_algorithm51_mm,
            &|s| s.truth.ik_pip_user_axis_mm,
        );
        let _ = writeln!(
            w,
            "  Correcting the stylus by its pivot (item 4; default build, correction off → on) [mm]"
        );
        row(
            w,
            "    pivot residual RMS",
            &|s| s.truth.pivot_rms_corrected_mm.map_or(f64::NAN, |p| p[0]),
            &|s| s.truth.pivot_rms_corrected_mm.map_or(f64::NAN, |p| p[1]),
        );
        row(
            w,
            "    fingertip landmark at the reference",
            &|s| s.truth.tip_default_mm,
            &|s| s.truth.tip_corrected_mm,
        );
        for (k, j) in [(0, "MP"), (1, "PIP"), (2, "DIP")] {
            row(
                w,
                &format!("    {j} centre"),
                &|s| s.truth.centre_default_mm[k],
                &|s| s.truth.centre_corrected_mm[k],
            );
        }
        row(
            w,
            "    4-2-4 user-axis notches",
            &|s| s.ours.notch_user_mm.map_or(f64::NAN, |m| m.mean),
            &|s| s.truth.notch_user_corrected_mm.unwrap_or(f64::NAN),
        );
        let _ = writeln!(w, "  Against the thesis's own figures (no truth needed)");
        row(
            w,
            "    4-2-3 user-axis fingertip: thesis → default",
            &|s| s.thesis.fingertip_user_mm.mean,
            &|s| s.ours.fingertip_user_mm.mean,
        );
        row(
            w,
            "    4-2-4 user-axis notches: thesis → default",
            &|s| s.thesis.notch_user_mm.map_or(f64::NAN, |m| m.mean),
            &|s| s.ours.notch_user_mm.map_or(f64::NAN, |m| m.mean),
        );
        row(
            w,
            "    5-2 PIP 2R vs 4R: thesis → user-axis",
            &|s| s.thesis.two_vs_four_pip_mm,
            &|s| s.ours.two_vs_four_pip_mm,
        );
        let drift_joints: usize = self
            .sessions
            .iter()
            .filter_map(|s| s.selection.as_ref())
            .map(|sel| {
                [sel.centre.mp, sel.centre.pip, sel.centre.dip]
                    .iter()
                    .filter(|c| **c == phalanx_core::model::CentreMethod::Drift)
                    .count()
            })
            .sum();
        let reference_mp = self
            .sessions
            .iter()
            .filter_map(|s| s.selection.as_ref())
            .filter(|sel| sel.mp_axis == phalanx_core::model::MpAxisMethod::Reference)
            .count();
        let _ = writeln!(
            w,
            "\nThe default build chose the drifting-offset centre at {drift_joints} of {} joints and the reference-posture MP axis in {reference_mp} of {} sessions; its worst centre error exceeds the better of plain SCoRE's and the drifting offset's by at most {:.2} mm",
            3 * self.sessions.len(),
            self.sessions.len(),
            self.default_excess_over_better_mm()
        );
        out
    }
}
