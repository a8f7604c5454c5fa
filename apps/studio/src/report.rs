//! The model report: the thesis-style tables (lengths, centre-to-axis
//! distances, pivot) and, in a simulated session, the errors against the truth.

use phalanx_core::capture::Truth;
use phalanx_core::math::Vector3;
use phalanx_core::metrics::tolerances::WITH_ARTEFACT;
use phalanx_core::model::FingerModel;
use phalanx_core::sample::Joint;

/// One row of the per-joint table.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRow {
    /// `mp`, `pip`, `dip`.
    pub joint: Joint,
    /// Grasp cycles found for this joint.
    pub cycles: usize,
    /// Range of motion in the grasp, degrees.
    pub range_deg: f64,
    /// Mean distance of the cycles' centres to the axis used, mm (thesis 4-1-2).
    pub centre_to_axis_mm: Option<f64>,
    /// Error of the joint centre against the truth, mm.
    pub centre_error_mm: Option<f64>,
    /// Angle of the axis from the true axis, degrees.
    pub axis_error_deg: Option<f64>,
}

/// The model's report.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelReport {
    /// Stylus pivot RMS, mm.
    pub pivot_rms_mm: f64,
    /// Stylus tip offset error against the truth, mm.
    pub stylus_tip_error_mm: Option<f64>,
    /// Bone lengths (proximal, middle, distal), mm.
    pub lengths_mm: [f64; 3],
    /// Their errors against the truth, mm.
    pub length_errors_mm: Option<[f64; 3]>,
    /// Fingertip error against the truth at the reference posture, mm.
    pub tip_error_mm: Option<f64>,
    /// MP, PIP, DIP.
    pub joints: Vec<JointRow>,
    /// Largest rotation of a receiver during the reference posture, degrees.
    pub reference_sway_deg: f64,
}

fn angle_deg(a: &Vector3, b: &Vector3) -> f64 {
    a.angle(b).to_degrees()
}

fn mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        None
    } else {
        Some(values.iter().sum::<f64>() / values.len() as f64)
    }
}

impl ModelReport {
    /// The report of a model, with errors when the truth is known; `None` when
    /// the model carries no quality figures (a model file from elsewhere).
    pub fn new(model: &FingerModel, truth: Option<&Truth>) -> Option<Self> {
        let q = &model.quality_report()?;
        let joints = [Joint::Mp, Joint::Pip, Joint::Dip]
            .into_iter()
            .map(|joint| {
                let jq = match joint {
                    Joint::Mp => &q.joints.mp,
                    Joint::Pip => &q.joints.pip,
                    _ => &q.joints.dip,
                };
                let centre_to_axis = jq
                    .cycle_centre_to_thesis_axis_mm
                    .as_deref()
                    .filter(|_| jq.axis_method_used == phalanx_core::model::AxisMethod::Thesis)
                    .unwrap_or(&jq.cycle_centre_to_sara_axis_mm);
                let axis = match joint {
                    Joint::Mp => model.axes.mp,
                    Joint::Pip => model.axes.pip,
                    _ => model.axes.dip,
                };
                JointRow {
                    joint,
                    cycles: jq.cycles.len(),
                    range_deg: jq.range_deg,
                    centre_to_axis_mm: mean(centre_to_axis),
                    centre_error_mm: truth
                        .map(|t| (model.reference.get(joint) - t.reference.get(joint)).norm()),
                    axis_error_deg: truth.map(|t| {
                        let true_axis = match joint {
                            Joint::Mp => t.axes.mp,
                            Joint::Pip => t.axes.pip,
                            _ => t.axes.dip,
                        };
                        angle_deg(&axis, &true_axis)
                    }),
                }
            })
            .collect();
        let l = &model.lengths_mm;
        Some(Self {
            pivot_rms_mm: q.pivot.rms_mm,
            stylus_tip_error_mm: truth
                .map(|t| (q.pivot.tip_in_sensor_mm - t.stylus_tip_in_sensor_mm).norm()),
            lengths_mm: [l.proximal, l.middle, l.distal],
            length_errors_mm: truth.map(|t| {
                [
                    l.proximal - t.lengths_mm.proximal,
                    l.middle - t.lengths_mm.middle,
                    l.distal - t.lengths_mm.distal,
                ]
            }),
            tip_error_mm: truth.map(|t| (model.reference.tip - t.reference.tip).norm()),
            joints,
            reference_sway_deg: q.reference_sway_deg,
        })
    }

    /// Whether every error is within the model's tolerances against a simulated
    /// session's truth, the PIP and DIP axes within the identifiability bound of the
    /// simulated skin turn (`phalanx_core::metrics::tolerances::WITH_ARTEFACT`,
    /// `docs/METHODS.md` §16). `None` without truth.
    pub fn within_tolerances(&self) -> Option<bool> {
        let t = &WITH_ARTEFACT;
        let lengths = self
            .length_errors_mm?
            .iter()
            .all(|e| e.abs() <= t.length_mm);
        let tip = self.stylus_tip_error_mm? <= t.stylus_tip_mm;
        let joints = self.joints.iter().all(|j| {
            j.centre_error_mm.is_some_and(|e| e <= t.centre_of(j.joint))
                && j.axis_error_deg.is_some_and(|e| e <= t.axis_of(j.joint))
        });
        Some(lengths && tip && joints)
    }
}
