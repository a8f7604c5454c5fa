//! How close a model built from a simulated session comes to the simulator's truth:
//! the tolerances the tests and the studio's report hold a model to, each defined
//! here once.
//!
//! - Centres: PIP and DIP 1.0 mm, MP 1.5 mm (the MP is not a hinge: the simulator
//!   couples abduction to its flexion); bone lengths 0.8 mm; the stylus tip 0.2 mm;
//!   the MP axis 3°.
//! - Hinge axes, noise alone: 1.0°.
//! - Hinge axes with the simulator's soft-tissue artefact (a receiver turning on the
//!   skin, up to 1° at full flexion): the identifiability bound (METHODS §16,
//!   IDENTIFIABILITY.md). The turn tilts the fitted hinge by `turn / range` per skin
//!   receiver and no estimator on these data can undo it; over a whole grasp the least
//!   squares gives at most 0.705° + 0.791° = 1.5° at the PIP (a skin receiver on each
//!   side, 84° of flexion) and 1.24° at the DIP (one, the middle, over 49°), so
//!   [`PIP_AXIS_BOUND_DEG`] and [`DIP_AXIS_BOUND_DEG`]. A stricter figure would call a
//!   right model wrong.

// `!(x <= limit)` on purpose: a NaN error must fail, not pass.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::ModelTruthErrors;
use crate::model::PerJoint;
use crate::sample::Joint;

/// The identifiability bound on the PIP's hinge axis under a 1° skin turn, degrees
/// (module docs).
pub const PIP_AXIS_BOUND_DEG: f64 = 1.5;

/// The identifiability bound on the DIP's hinge axis under a 1° skin turn, degrees
/// (module docs: 1.24° over the grasp).
pub const DIP_AXIS_BOUND_DEG: f64 = 1.25;

/// The largest errors of a model against the simulator's truth that still pass.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthTolerances {
    /// Joint centres at the reference posture, mm.
    pub centre_mm: PerJoint<f64>,
    /// Axes, degrees.
    pub axis_deg: PerJoint<f64>,
    /// Each bone length, mm.
    pub length_mm: f64,
    /// The stylus tip, mm.
    pub stylus_tip_mm: f64,
}

const CENTRE_MM: PerJoint<f64> = PerJoint {
    mp: 1.5,
    pip: 1.0,
    dip: 1.0,
};

/// The MP axis, degrees (module docs).
const MP_AXIS_DEG: f64 = 3.0;

/// A session with the tracker's white noise alone (no soft-tissue artefact).
pub const NOISE_ONLY: TruthTolerances = TruthTolerances {
    centre_mm: CENTRE_MM,
    axis_deg: PerJoint {
        mp: MP_AXIS_DEG,
        pip: 1.0,
        dip: 1.0,
    },
    length_mm: 0.8,
    stylus_tip_mm: 0.2,
};

/// A session with noise and the soft-tissue artefact: the hinge axes within the
/// identifiability bound ([`PIP_AXIS_BOUND_DEG`], [`DIP_AXIS_BOUND_DEG`]).
pub const WITH_ARTEFACT: TruthTolerances = TruthTolerances {
    axis_deg: PerJoint {
        mp: MP_AXIS_DEG,
        pip: PIP_AXIS_BOUND_DEG,
        dip: DIP_AXIS_BOUND_DEG,
    },
    ..NOISE_ONLY
};

impl TruthTolerances {
    /// The centre tolerance of a joint, mm (`tip`: the DIP's).
    pub fn centre_of(&self, joint: Joint) -> f64 {
        self.centre_mm
            .get(joint)
            .copied()
            .unwrap_or(self.centre_mm.dip)
    }

    /// The axis tolerance of a joint, degrees (`tip`: the DIP's).
    pub fn axis_of(&self, joint: Joint) -> f64 {
        self.axis_deg
            .get(joint)
            .copied()
            .unwrap_or(self.axis_deg.dip)
    }

    /// The errors of `e` beyond these tolerances, in words; empty when all pass.
    pub fn exceeded(&self, e: &ModelTruthErrors) -> Vec<String> {
        let mut out = Vec::new();
        for joint in [Joint::Mp, Joint::Pip, Joint::Dip] {
            let (Some(&c), Some(&a)) = (e.centre_mm.get(joint), e.axis_deg.get(joint)) else {
                continue;
            };
            if !(c <= self.centre_of(joint)) {
                out.push(format!(
                    "{joint} centre {c:.3} mm > {:.2} mm",
                    self.centre_of(joint)
                ));
            }
            if !(a <= self.axis_of(joint)) {
                out.push(format!(
                    "{joint} axis {a:.3}° > {:.2}°",
                    self.axis_of(joint)
                ));
            }
        }
        for (bone, l) in ["proximal", "middle", "distal"].iter().zip(e.length_mm) {
            if !(l.abs() <= self.length_mm) {
                out.push(format!(
                    "{bone} length {l:+.3} mm beyond ±{:.2} mm",
                    self.length_mm
                ));
            }
        }
        if !(e.stylus_tip_mm <= self.stylus_tip_mm) {
            out.push(format!(
                "stylus tip {:.3} mm > {:.2} mm",
                e.stylus_tip_mm, self.stylus_tip_mm
            ));
        }
        out
    }
}
