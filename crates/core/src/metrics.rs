//! The thesis's evaluation figures (thesis 4-2, METHODS §10), and, for simulated
//! sessions, the error of every estimate against the truth.
//!
//! - stylus pivot error (3-1-1: 0.5 mm mean, 0.3 SD);
//! - each cycle's centre to the axis (4-2-1: DIP 0.2 mm, PIP 0.3 mm);
//! - segment length mean and SD over the ten grasps (4-2-2, Table 4.1: SD < 0.2 mm);
//! - fingertip error at maximal flexion, orthogonal vs user axes (4-2-3: 5.4 vs 2.7 mm).

pub mod targets;
pub mod tolerances;

use crate::capture::{Capture, Truth, TruthRecording};
use crate::joint::DriftFit;
use crate::kinematics::fk::{fk_frame, joint_angle};
use crate::math::{Rotation3, Vector3};
use crate::model::{
    AxesKind, AxisMethod, BuildOptions, FingerModel, ModelError, ModelQuality, PerJoint,
    build_model_report, build_model_with_drifts,
};
use crate::sample::Segment;
use crate::sample::{Frame, Hand, Joint};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

pub use crate::stats::MeanSd;

/// Segment lengths over the grasp cycles (thesis Table 4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LengthTable {
    /// Proximal phalanx `|mp − pip|`: mean and SD of the per-cycle means.
    pub proximal: MeanSd,
    /// Intermediate (middle) phalanx `|pip − dip|`.
    pub middle: MeanSd,
    /// Distal phalanx `|dip − tip|`.
    pub distal: MeanSd,
    /// The per-cycle means `[proximal, middle, distal]`.
    pub per_cycle: Vec<[f64; 3]>,
}

/// Errors of one *model* against the truth: its centres, axes, lengths and stylus tip.
/// (One IK method's per-frame joint errors are
/// [`crate::kinematics::evaluation::IkTruthErrors`].)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelTruthErrors {
    /// Joint centre errors at the reference posture, mm.
    pub centre_mm: PerJoint<f64>,
    /// Fingertip error at the reference posture, mm.
    pub tip_mm: f64,
    /// Axis errors, degrees (a wrong sign shows as near 180°).
    pub axis_deg: PerJoint<f64>,
    /// Whether each axis points the truth's way (positive = flexion).
    pub axis_sign_right: PerJoint<bool>,
    /// Bone length errors (estimate − truth), mm, `[proximal, middle, distal]`.
    pub length_mm: [f64; 3],
    /// Stylus tip error, mm.
    pub stylus_tip_mm: f64,
    /// RMS of the fk joint positions against the true grasp joints, mm, when `truth/` holds them.
    /// (A joint's is `None` when no frame places it.)
    pub grasp_fk_rms_mm: Option<PerJoint<Option<f64>>>,
}

/// The figures of one axis method, for the SARA-versus-line-fit comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodFigures {
    /// The method.
    pub method: AxisMethod,
    /// Whether the line fit was defined on every joint (SARA: always).
    pub defined: bool,
    /// Each cycle's centre to the axis, per joint, mm.
    pub centre_to_axis_mm: PerJoint<MeanSd>,
    /// Fingertip error at maximal flexion, mm.
    pub fingertip_max_flexion_mm: MeanSd,
    /// Against the truth, when known.
    pub truth: Option<ModelTruthErrors>,
}

/// Everything `phalanx evaluate` reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Subject.
    pub subject: String,
    /// Hand.
    pub hand: Hand,
    /// The axis method of the user model.
    pub axis_method: AxisMethod,
    /// Stylus pivot residual: mean and SD of `|t + R q − p|`, mm.
    pub pivot_error_mm: MeanSd,
    /// Stylus pivot RMS, mm.
    pub pivot_rms_mm: f64,
    /// Pratt's sphere tip against the least-squares tip, mm.
    pub pivot_sphere_disagreement_mm: Option<f64>,
    /// Cycles found per joint.
    pub cycles: PerJoint<usize>,
    /// Each cycle's centre to the axis of the user model, mm (thesis 4-2-1).
    pub centre_to_axis_mm: PerJoint<MeanSd>,
    /// Angle between the estimated axis and the sagittal plane's normal, degrees.
    pub axis_tilt_deg: PerJoint<f64>,
    /// Angle between the SARA and the line-fit axes, degrees, where the fit is defined.
    pub sara_thesis_angle_deg: PerJoint<Option<f64>>,
    /// Model bone lengths, `[proximal, middle, distal]`, mm.
    pub model_lengths_mm: [f64; 3],
    /// Segment lengths over the grasp cycles (thesis Table 4.1).
    pub lengths: LengthTable,
    /// Fingertip error at maximal flexion, user-axis model (thesis 4-2-3).
    pub fingertip_user_mm: MeanSd,
    /// Fingertip error at maximal flexion, orthogonal-axis model.
    pub fingertip_orthogonal_mm: MeanSd,
    /// [`Evaluation::fingertip_user_mm`] with the middle receiver's drift taken out
    /// ([`fingertip_at_max_flexion_drift`]); `None` without the artefact model.
    #[serde(default)]
    pub fingertip_user_drift_mm: Option<MeanSd>,
    /// The same for the orthogonal-axis model.
    #[serde(default)]
    pub fingertip_orthogonal_drift_mm: Option<MeanSd>,
    /// fk: disagreement between the two receivers' placements of each joint over the grasp, mm.
    pub fk_disagreement_mm: PerJoint<MeanSd>,
    /// SARA against the thesis line fit.
    pub methods: Vec<MethodFigures>,
    /// The user model's errors against the truth, when known.
    pub truth: Option<ModelTruthErrors>,
}

fn frame_near(frames: &[Frame], t: f64) -> Option<&Frame> {
    let i = frames.partition_point(|f| f.t_s < t);
    let cand = [i.checked_sub(1), Some(i)];
    cand.iter()
        .flatten()
        .filter_map(|&k| frames.get(k))
        .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
}

/// Fingertip error at maximal flexion (thesis 4-2-3): per DIP cycle, the model
/// fingertip (DIP twist) against the tip fixed in the distal receiver.
pub fn fingertip_at_max_flexion(
    model: &FingerModel,
    quality: &ModelQuality,
    grasp: &[Frame],
) -> Vec<f64> {
    at_dip_peaks(quality, grasp, |f| {
        let f = fk_frame(model, f);
        Some((f.model_tip? - f.tip?).norm())
    })
}

/// `figure` at the grasp frame nearest each DIP cycle's peak flexion, where it is defined.
fn at_dip_peaks(
    quality: &ModelQuality,
    grasp: &[Frame],
    figure: impl Fn(&Frame) -> Option<f64>,
) -> Vec<f64> {
    quality
        .joints
        .dip
        .cycles
        .iter()
        .filter_map(|c| figure(frame_near(grasp, c.peak_s)?))
        .collect()
}

/// [`fingertip_at_max_flexion`] with the middle receiver's soft-tissue drift taken out:
/// the DIP centre in the middle receiver's frame moves with the DIP angle as the DIP
/// solve measured it (`c₀ + θ d`, [`crate::joint::score_with_drift`]), and the distal
/// bone turns about it. The model is the same; only the sliding receiver's offset is
/// corrected at each frame, so the user-versus-orthogonal comparison measures the axes
/// rather than the middle receiver's slide at full flexion (angle-dependent receiver
/// calibration, after Cappello et al. 2005's double calibration).
pub fn fingertip_at_max_flexion_drift(
    model: &FingerModel,
    quality: &ModelQuality,
    dip_drift: &DriftFit,
    grasp: &[Frame],
) -> Vec<f64> {
    let dip = &model.joints.dip;
    let tip_in_middle = model
        .reference_receivers
        .middle
        .inverse_transform_point(&model.reference.tip);
    let Some(axis) = nalgebra::Unit::try_new(dip.axis_in_parent, 1e-12) else {
        return Vec::new();
    };
    at_dip_peaks(quality, grasp, |f| {
        let pose = |s| f.pose(model.stations.station(s)?).copied();
        let (middle, distal) = (pose(Segment::Middle)?, pose(Segment::Distal)?);
        let theta = joint_angle(model, Joint::Dip, &middle, &distal)?;
        let centre = dip.centre_in_parent_mm + dip_drift.drift_in_parent * theta;
        let bone =
            Rotation3::from_axis_angle(&axis, theta) * (tip_in_middle - dip.centre_in_parent_mm);
        let model_tip = middle.transform_point(&(centre + bone));
        let tip = distal.transform_point(&model.tip_in_distal_mm);
        Some((model_tip - tip).norm())
    })
}

/// Segment lengths per grasp cycle (thesis 4-2-2, Table 4.1), from the fk joint
/// positions (each the mean of its two receivers' placements), over the PIP cycles.
pub fn length_table(model: &FingerModel, quality: &ModelQuality, grasp: &[Frame]) -> LengthTable {
    let per_cycle: Vec<[f64; 3]> = quality
        .joints
        .pip
        .cycles
        .iter()
        .filter_map(|c| {
            let mut sums = [0.0; 3];
            let mut n = 0usize;
            for f in grasp
                .iter()
                .filter(|f| f.t_s >= c.start_s && f.t_s <= c.end_s)
            {
                let k = fk_frame(model, f);
                let (Some(mp), Some(pip), Some(dip), Some(tip)) = (
                    k.position(Joint::Mp),
                    k.position(Joint::Pip),
                    k.position(Joint::Dip),
                    k.position(Joint::Tip),
                ) else {
                    continue;
                };
                sums[0] += (mp - pip).norm();
                sums[1] += (pip - dip).norm();
                sums[2] += (dip - tip).norm();
                n += 1;
            }
            (n > 0).then(|| sums.map(|s| s / n as f64))
        })
        .collect();
    let col = |k: usize| MeanSd::of(&per_cycle.iter().map(|r| r[k]).collect::<Vec<_>>());
    LengthTable {
        proximal: col(0),
        middle: col(1),
        distal: col(2),
        per_cycle,
    }
}

fn angle_deg(a: &Vector3, b: &Vector3) -> f64 {
    a.angle(b).to_degrees()
}

/// The errors of a model against the truth.
pub fn truth_errors(
    model: &FingerModel,
    quality: &ModelQuality,
    truth: &Truth,
    recordings: &[TruthRecording],
    grasp: &[Frame],
) -> ModelTruthErrors {
    let r = &model.reference;
    let t = &truth.reference;
    let grasp_fk_rms_mm = recordings
        .iter()
        .find(|rec| rec.name == "grasp")
        .map(|rec| {
            let mut sums = [0.0f64; 3];
            let mut counts = [0usize; 3];
            let fk: std::collections::HashMap<u64, crate::kinematics::fk::FkFrame> = grasp
                .iter()
                .map(|f| (f.frame, fk_frame(model, f)))
                .collect();
            for s in &rec.joints {
                let k = match s.joint {
                    Joint::Mp => 0,
                    Joint::Pip => 1,
                    Joint::Dip => 2,
                    Joint::Tip => continue,
                };
                if let Some(p) = fk.get(&s.frame).and_then(|f| f.position(s.joint)) {
                    sums[k] += (p - s.position).norm_squared();
                    counts[k] += 1;
                }
            }
            let rms = |k: usize| (counts[k] > 0).then(|| (sums[k] / counts[k] as f64).sqrt());
            PerJoint {
                mp: rms(0),
                pip: rms(1),
                dip: rms(2),
            }
        });
    ModelTruthErrors {
        centre_mm: PerJoint {
            mp: (r.mp - t.mp).norm(),
            pip: (r.pip - t.pip).norm(),
            dip: (r.dip - t.dip).norm(),
        },
        tip_mm: (r.tip - t.tip).norm(),
        axis_deg: PerJoint {
            mp: angle_deg(&model.axes.mp, &truth.axes.mp),
            pip: angle_deg(&model.axes.pip, &truth.axes.pip),
            dip: angle_deg(&model.axes.dip, &truth.axes.dip),
        },
        axis_sign_right: PerJoint {
            mp: model.axes.mp.dot(&truth.axes.mp) > 0.0,
            pip: model.axes.pip.dot(&truth.axes.pip) > 0.0,
            dip: model.axes.dip.dot(&truth.axes.dip) > 0.0,
        },
        length_mm: [
            model.lengths_mm.proximal - truth.lengths_mm.proximal,
            model.lengths_mm.middle - truth.lengths_mm.middle,
            model.lengths_mm.distal - truth.lengths_mm.distal,
        ],
        stylus_tip_mm: (quality.pivot.tip_in_sensor_mm - truth.stylus_tip_in_sensor_mm).norm(),
        grasp_fk_rms_mm,
    }
}

fn centre_to_axis(quality: &ModelQuality, method: AxisMethod) -> PerJoint<MeanSd> {
    let of = |q: &crate::model::JointQuality| {
        let d = match method {
            AxisMethod::Thesis => q.cycle_centre_to_thesis_axis_mm.clone().unwrap_or_default(),
            AxisMethod::Sara => q.cycle_centre_to_sara_axis_mm.clone(),
        };
        MeanSd::of(&d)
    };
    let j = &quality.joints;
    PerJoint {
        mp: of(&j.mp),
        pip: of(&j.pip),
        dip: of(&j.dip),
    }
}

/// Builds the user-axis and orthogonal-axis models (and both axis methods) and
/// computes the thesis's figures; with the truth, the errors of every estimate.
pub fn evaluate(
    capture: &Capture,
    truth: Option<(&Truth, &[TruthRecording])>,
    options: &BuildOptions,
) -> Result<Evaluation, ModelError> {
    let (user, uq, user_drifts) = build_model_with_drifts(
        capture,
        &BuildOptions {
            axes: AxesKind::User,
            ..*options
        },
    )?;
    let (ortho, oq, ortho_drifts) = build_model_with_drifts(
        capture,
        &BuildOptions {
            axes: AxesKind::Orthogonal,
            ..*options
        },
    )?;
    let grasp = &capture.grasp;
    let mut methods = Vec::new();
    for method in [AxisMethod::Sara, AxisMethod::Thesis] {
        let (m, mq) = if method == options.axis_method {
            (user.clone(), uq.clone())
        } else {
            build_model_report(
                capture,
                &BuildOptions {
                    axes: AxesKind::User,
                    axis_method: method,
                    ..*options
                },
            )?
        };
        let j = &mq.joints;
        let defined = [&j.mp, &j.pip, &j.dip]
            .iter()
            .all(|q| q.axis_method_used == method);
        methods.push(MethodFigures {
            method,
            defined,
            centre_to_axis_mm: centre_to_axis(&mq, method),
            fingertip_max_flexion_mm: MeanSd::of(&fingertip_at_max_flexion(&m, &mq, grasp)),
            truth: truth.map(|(t, r)| truth_errors(&m, &mq, t, r, grasp)),
        });
    }
    let mut dis = [Vec::new(), Vec::new(), Vec::new()];
    for f in grasp {
        let k = fk_frame(&user, f);
        for (i, j) in [k.mp, k.pip, k.dip].iter().enumerate() {
            if let Some(d) = j.disagreement_mm() {
                dis[i].push(d);
            }
        }
    }
    let q = &uq;
    let cta = centre_to_axis(q, q.joints.pip.axis_method_used);
    Ok(Evaluation {
        subject: capture.meta.subject.clone(),
        hand: capture.meta.hand,
        axis_method: options.axis_method,
        pivot_error_mm: MeanSd {
            mean: q.pivot.mean_mm,
            sd: q.pivot.sd_mm,
            n: q.pivot.frames_used,
        },
        pivot_rms_mm: q.pivot.rms_mm,
        pivot_sphere_disagreement_mm: q.pivot.sphere_disagreement_mm,
        cycles: PerJoint {
            mp: q.joints.mp.cycles.len(),
            pip: q.joints.pip.cycles.len(),
            dip: q.joints.dip.cycles.len(),
        },
        centre_to_axis_mm: cta,
        axis_tilt_deg: PerJoint {
            mp: q.joints.mp.tilt_from_plane_normal_deg,
            pip: q.joints.pip.tilt_from_plane_normal_deg,
            dip: q.joints.dip.tilt_from_plane_normal_deg,
        },
        sara_thesis_angle_deg: PerJoint {
            mp: q.joints.mp.sara_thesis_angle_deg,
            pip: q.joints.pip.sara_thesis_angle_deg,
            dip: q.joints.dip.sara_thesis_angle_deg,
        },
        model_lengths_mm: [
            user.lengths_mm.proximal,
            user.lengths_mm.middle,
            user.lengths_mm.distal,
        ],
        lengths: length_table(&user, q, grasp),
        fingertip_user_mm: MeanSd::of(&fingertip_at_max_flexion(&user, q, grasp)),
        fingertip_orthogonal_mm: MeanSd::of(&fingertip_at_max_flexion(&ortho, &oq, grasp)),
        fingertip_user_drift_mm: user_drifts
            .dip
            .map(|d| MeanSd::of(&fingertip_at_max_flexion_drift(&user, q, &d, grasp))),
        fingertip_orthogonal_drift_mm: ortho_drifts
            .dip
            .map(|d| MeanSd::of(&fingertip_at_max_flexion_drift(&ortho, &oq, &d, grasp))),
        fk_disagreement_mm: PerJoint {
            mp: MeanSd::of(&dis[0]),
            pip: MeanSd::of(&dis[1]),
            dip: MeanSd::of(&dis[2]),
        },
        methods,
        truth: truth.map(|(t, r)| truth_errors(&user, q, t, r, grasp)),
    })
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "undefined".to_owned(), |v| format!("{v:.digits$}"))
}

impl Evaluation {
    /// The thesis-style tables (Table 4.1 layout for lengths; 4-2-1 and 4-2-3 figures).
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let w = &mut s;
        let _ = writeln!(
            w,
            "Subject {} ({} hand), user-axis model by {}\n",
            self.subject,
            self.hand,
            self.axis_method.name()
        );
        let _ = writeln!(w, "Stylus calibration (3-1-1; thesis 0.5 (0.3) mm)");
        let _ = writeln!(
            w,
            "  pivot error AVE (STD) [mm]   {}   RMS {:.3}   sphere fit disagreement {}",
            self.pivot_error_mm,
            self.pivot_rms_mm,
            opt(self.pivot_sphere_disagreement_mm, 3)
        );
        let _ = writeln!(
            w,
            "\nJoint rotation axes (4-2-1; thesis DIP 0.2 (0.1), PIP 0.3 (0.1) mm)"
        );
        let _ = writeln!(
            w,
            "  joint  cycles  centre-to-axis AVE (STD) [mm]  tilt from orthogonal [deg]  SARA vs line fit [deg]"
        );
        for (name, j) in [("DIP", Joint::Dip), ("PIP", Joint::Pip), ("MP", Joint::Mp)] {
            let _ = writeln!(
                w,
                "  {name:<5}  {:>6}  {:>29}  {:>26.2}  {:>22}",
                self.cycles.get(j).copied().unwrap_or(0),
                self.centre_to_axis_mm
                    .get(j)
                    .map(ToString::to_string)
                    .unwrap_or_default(),
                self.axis_tilt_deg.get(j).copied().unwrap_or(0.0),
                opt(self.sara_thesis_angle_deg.get(j).copied().flatten(), 3)
            );
        }
        let _ = writeln!(
            w,
            "\nTable 4.1  Mean and standard deviation of segment lengths (n={})",
            self.lengths.per_cycle.len()
        );
        let _ = writeln!(w, "  Subject  Intermediate      Proximal          Distal");
        let _ = writeln!(
            w,
            "           AVE (STD) [mm]    AVE (STD) [mm]    AVE (STD) [mm]"
        );
        let _ = writeln!(
            w,
            "  {:<7}  {:<16}  {:<16}  {:<16}",
            self.subject,
            format!(
                "{:.1} ({:.1})",
                self.lengths.middle.mean, self.lengths.middle.sd
            ),
            format!(
                "{:.1} ({:.1})",
                self.lengths.proximal.mean, self.lengths.proximal.sd
            ),
            format!(
                "{:.1} ({:.1})",
                self.lengths.distal.mean, self.lengths.distal.sd
            ),
        );
        let _ = writeln!(
            w,
            "\nFingertip error at maximal flexion (4-2-3; thesis orthogonal 5.4 (3.4) vs user 2.7 (1.3) mm, n={})",
            self.fingertip_user_mm.n
        );
        let _ = writeln!(
            w,
            "  orthogonal axis model  {} mm\n  user axis model        {} mm",
            self.fingertip_orthogonal_mm, self.fingertip_user_mm
        );
        if let (Some(o), Some(u)) = (
            self.fingertip_orthogonal_drift_mm,
            self.fingertip_user_drift_mm,
        ) {
            let _ = writeln!(
                w,
                "  with the middle receiver's soft-tissue drift taken out: orthogonal {o} mm, user {u} mm"
            );
        }
        let _ = writeln!(
            w,
            "\nfk: the two receivers' placements of each joint over the grasp"
        );
        let _ = writeln!(
            w,
            "  disagreement AVE (STD) [mm]  MP {}  PIP {}  DIP {}",
            self.fk_disagreement_mm.mp, self.fk_disagreement_mm.pip, self.fk_disagreement_mm.dip
        );
        let _ = writeln!(w, "\nAxis method comparison");
        let _ = writeln!(
            w,
            "  method  defined  centre-to-axis DIP / PIP / MP [mm]        fingertip [mm]  axis error vs truth DIP / PIP / MP [deg]"
        );
        for m in &self.methods {
            let truth = m.truth.as_ref().map_or_else(
                || "-".to_owned(),
                |t| {
                    format!(
                        "{:.3} / {:.3} / {:.3}",
                        t.axis_deg.dip, t.axis_deg.pip, t.axis_deg.mp
                    )
                },
            );
            let _ = writeln!(
                w,
                "  {:<6}  {:<7}  {} / {} / {}  {}  {}",
                m.method.name(),
                if m.defined { "yes" } else { "no" },
                m.centre_to_axis_mm.dip,
                m.centre_to_axis_mm.pip,
                m.centre_to_axis_mm.mp,
                m.fingertip_max_flexion_mm,
                truth
            );
        }
        if let Some(t) = &self.truth {
            let _ = writeln!(w, "\nAgainst the truth (user-axis model)");
            let _ = writeln!(
                w,
                "  centre error [mm]   MP {:.3}  PIP {:.3}  DIP {:.3}  tip {:.3}",
                t.centre_mm.mp, t.centre_mm.pip, t.centre_mm.dip, t.tip_mm
            );
            let _ = writeln!(
                w,
                "  axis error [deg]    MP {:.3}  PIP {:.3}  DIP {:.3}  (signs right: {} {} {})",
                t.axis_deg.mp,
                t.axis_deg.pip,
                t.axis_deg.dip,
                t.axis_sign_right.mp,
                t.axis_sign_right.pip,
                t.axis_sign_right.dip
            );
            let _ = writeln!(
                w,
                "  length error [mm]   proximal {:+.3}  middle {:+.3}  distal {:+.3}",
                t.length_mm[0], t.length_mm[1], t.length_mm[2]
            );
            let _ = writeln!(w, "  stylus tip [mm]     {:.3}", t.stylus_tip_mm);
            if let Some(g) = &t.grasp_fk_rms_mm {
                let mm = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.3}"));
                let _ = writeln!(
                    w,
                    "  grasp fk RMS [mm]   MP {}  PIP {}  DIP {}",
                    mm(g.mp),
                    mm(g.pip),
                    mm(g.dip)
                );
            }
        }
        s
    }
}
