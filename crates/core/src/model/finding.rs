//! What a model build found and decided, typed where the build makes it and written to
//! `model.json` as its sentence (FORMATS.md, `quality.selection.reasons`,
//! `quality.length_warnings`, `quality.joints.*.thesis_axis_error`).
//!
//! The build decides on the types ([`SelectionReason::concerns_mp_axis`]), never on
//! the wording; rewording a sentence changes what a reader sees, not what is kept.

use super::chain_fit::{CHI2_2DOF_99_OF_3, CHI2_4DOF_99, CHI2_6DOF_99};
use super::choose::{
    IMMATERIAL_RESIDUAL_MM, MAX_DRIFT_PER_90DEG_MM, MAX_REFERENCE_AXIS_FROM_HINGE_DEG,
};
use crate::sample::Joint;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// A finding as the build made it, with its figures ([`Finding::Made`]), or as a model
/// file recorded it ([`Finding::Recorded`]: `model.json` keeps the sentence alone).
/// Either way its `Display` is the sentence, and it is serialised as that sentence;
/// two findings are equal when they say the same (a model read back equals the one
/// written).
#[derive(Debug, Clone)]
pub enum Finding<T> {
    /// Made by the build: the typed value.
    Made(T),
    /// Read from a model file: the sentence the build wrote.
    Recorded(String),
}

impl<T> Finding<T> {
    /// The typed value, when the build made it (not read from a file).
    pub fn made(&self) -> Option<&T> {
        match self {
            Finding::Made(t) => Some(t),
            Finding::Recorded(_) => None,
        }
    }
}

impl<T> From<T> for Finding<T> {
    fn from(t: T) -> Self {
        Finding::Made(t)
    }
}

impl<T: fmt::Display> fmt::Display for Finding<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Finding::Made(t) => t.fmt(f),
            Finding::Recorded(s) => f.write_str(s),
        }
    }
}

impl<T: fmt::Display> PartialEq for Finding<T> {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl<T: fmt::Display> Serialize for Finding<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de, T> Deserialize<'de> for Finding<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        String::deserialize(deserializer).map(Finding::Recorded)
    }
}

/// One decision of the estimator choice ([`super::choose_estimators`], and the
/// build's fallbacks), with the figures it rests on. Its `Display` is the sentence of
/// `quality.selection.reasons`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum SelectionReason {
    /// The stylus pivot shows systematic tracker error: plain SCoRE at every joint.
    TrackerError {
        /// The pivot's residual, mm RMS.
        pivot_rms_mm: f64,
        /// Its systematic part beyond the noise floor, mm.
        systematic_mm: f64,
        /// The pivot's noise floor, mm.
        noise_floor_mm: f64,
    },
    /// The joint has no drifting-offset solve: plain SCoRE.
    NoDriftSolve {
        /// The joint.
        joint: Joint,
    },
    /// The drifting-offset solve slides a receiver more than skin can: plain SCoRE.
    SlideBeyondSkin {
        /// The joint.
        joint: Joint,
        /// The larger receiver slide, mm per 90° of flexion.
        slide_mm: f64,
    },
    /// With the slide model the residual is at the noise floor: the drifting-offset centre.
    DriftAtNoiseFloor {
        /// The joint.
        joint: Joint,
        /// The residual with the drift, mm RMS.
        residual_mm: f64,
        /// The residual's noise floor, mm.
        noise_floor_mm: f64,
        /// The residual beyond the noise, mm.
        beyond_mm: f64,
    },
    /// With the slide model part of the residual is systematic: plain SCoRE.
    DriftSystematic {
        /// The joint.
        joint: Joint,
        /// The residual with the drift, mm RMS.
        residual_mm: f64,
        /// The residual's noise floor, mm.
        noise_floor_mm: f64,
        /// The residual beyond the noise, mm.
        beyond_mm: f64,
    },
    /// The PIP's drifting-offset solve needs the DIP's, which is not used: plain SCoRE.
    PipWithoutDip,
    /// The MP takes the flexion axis at the reference posture.
    MpReferenceAxis {
        /// Its angle from the grasp's hinge axis, degrees.
        from_hinge_deg: f64,
    },
    /// The reference-posture axis is too far from the hinge axis: the hinge axis.
    MpReferenceAxisTooFar {
        /// Its angle from the grasp's hinge axis, degrees.
        from_hinge_deg: f64,
    },
    /// The expansion at the reference posture is undefined: the hinge axis.
    MpReferenceAxisUndefined,
    /// Nothing was chosen from the data.
    AsAsked,
    /// The centres were not chosen from the data.
    CentresAsAsked,
    /// The MP axis was not chosen from the data.
    MpAxisAsAsked,
    /// The drifting-offset centres give implausible bone lengths, plain SCoRE's are
    /// plausible: plain SCoRE everywhere.
    DriftLengthsImplausible {
        /// The drifting-offset model's lengths, mm, proximal, middle, distal.
        lengths_mm: [f64; 3],
    },
    /// Plain SCoRE's lengths are implausible too: the choice is kept.
    PlainLengthsImplausibleToo,
    /// The whole-chain fit (METHODS §6b): the landmark priors agree with the SCoRE
    /// centres, the two fused.
    ChainFused {
        /// χ² of the SCoRE centres against the priors, 6 degrees of freedom.
        chi2: f64,
        /// Each joint's fused SD along the bone and dorsally, mm, proximal to distal.
        sd_mm: [[f64; 2]; 3],
    },
    /// The whole-chain fit: the landmark priors disagree with the SCoRE centres as a
    /// whole, but agree with one prior left out (a landmark digitised elsewhere): the
    /// other two fused, that joint SCoRE's.
    ChainFusedLeftOut {
        /// χ² of the SCoRE centres against the three priors, 6 degrees of freedom.
        chi2: f64,
        /// The joint whose prior is left out.
        joint: Joint,
        /// χ² against the other two, 4 degrees of freedom.
        chi2_left: f64,
        /// Each joint's fused SD along the bone and dorsally, mm, proximal to distal.
        sd_mm: [[f64; 2]; 3],
    },
    /// The whole-chain fit: the landmark priors disagree with the SCoRE centres, the
    /// textbook SCoRE centres (every grasp frame) alone.
    ChainTextbook {
        /// χ² of the SCoRE centres against the priors, 6 degrees of freedom.
        chi2: f64,
    },
    /// The whole-chain fit could not be made: plain SCoRE.
    ChainNotMade,
    /// No joint took plain SCoRE: no chain fit.
    ChainNotNeeded,
    /// The thumb: its `mp` slot is the CMC of the two-axis fit (METHODS §17), its MP
    /// and IP plain SCoRE with SARA (no drifting offsets, no chain fit).
    ThumbCmc {
        /// Frames the fit used.
        frames: usize,
        /// The common perpendicular's length, mm.
        separation_mm: f64,
        /// The angle between the axes, degrees.
        angle_deg: f64,
        /// The metacarpal receiver's position misfit, mm RMS.
        position_rms_mm: f64,
    },
}

impl SelectionReason {
    /// Whether the decision is about the MP axis (rather than the centres).
    pub fn concerns_mp_axis(&self) -> bool {
        matches!(
            self,
            SelectionReason::MpReferenceAxis { .. }
                | SelectionReason::MpReferenceAxisTooFar { .. }
                | SelectionReason::MpReferenceAxisUndefined
                | SelectionReason::MpAxisAsAsked
        )
    }
}

impl fmt::Display for SelectionReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            SelectionReason::TrackerError {
                pivot_rms_mm,
                systematic_mm,
                noise_floor_mm,
            } => write!(
                f,
                "the stylus pivot's residual ({pivot_rms_mm:.3} mm RMS) holds {systematic_mm:.3} mm of systematic tracker error beyond its noise floor ({noise_floor_mm:.3} mm): the receivers carry it too, a smooth function of their pose that a drifting offset would fit; plain SCoRE at every joint"
            ),
            SelectionReason::NoDriftSolve { joint } => {
                write!(f, "{joint}: no drifting-offset solve: plain SCoRE")
            }
            SelectionReason::SlideBeyondSkin { joint, slide_mm } => write!(
                f,
                "{joint}: the drifting-offset solve slides a receiver {slide_mm:.1} mm per 90° of flexion, more than skin can ({MAX_DRIFT_PER_90DEG_MM:.0} mm): plain SCoRE"
            ),
            SelectionReason::DriftAtNoiseFloor {
                joint,
                residual_mm,
                noise_floor_mm,
                beyond_mm,
            } => write!(
                f,
                "{joint}: with the slide model the residual ({residual_mm:.3} mm) is at the noise floor ({noise_floor_mm:.3} mm; {beyond_mm:.3} mm beyond it): the drifting-offset centre"
            ),
            SelectionReason::DriftSystematic {
                joint,
                residual_mm,
                noise_floor_mm,
                beyond_mm,
            } => write!(
                f,
                "{joint}: with the slide model {beyond_mm:.3} mm of the residual ({residual_mm:.3} mm) is systematic, {:.1}× the noise floor ({noise_floor_mm:.3} mm): the slide model does not describe these data and its extrapolation would fit the rest; plain SCoRE",
                beyond_mm / noise_floor_mm.max(IMMATERIAL_RESIDUAL_MM)
            ),
            SelectionReason::PipWithoutDip => f.write_str(
                "pip: its drifting-offset solve takes the middle receiver's drift from the DIP's, which is not used: plain SCoRE",
            ),
            SelectionReason::MpReferenceAxis { from_hinge_deg } => write!(
                f,
                "mp axis: the flexion axis at the reference posture is {from_hinge_deg:.1}° from the grasp's hinge axis (a coupled abduction): the reference-posture axis"
            ),
            SelectionReason::MpReferenceAxisTooFar { from_hinge_deg } => write!(
                f,
                "mp axis: the flexion axis at the reference posture is {from_hinge_deg:.1}° from the grasp's hinge axis, more than a coupled abduction turns it ({MAX_REFERENCE_AXIS_FROM_HINGE_DEG:.0}°): the hinge axis"
            ),
            SelectionReason::MpReferenceAxisUndefined => f.write_str(
                "mp axis: the expansion at the reference posture is undefined: the hinge axis",
            ),
            SelectionReason::AsAsked => f.write_str("as asked (the data did not choose)"),
            SelectionReason::CentresAsAsked => f.write_str("centres as asked"),
            SelectionReason::MpAxisAsAsked => f.write_str("mp axis as asked"),
            SelectionReason::DriftLengthsImplausible { lengths_mm: [p, m, d] } => write!(
                f,
                "the drifting-offset centres give bone lengths {p:.1} / {m:.1} / {d:.1} mm, outside the human range, plain SCoRE's are plausible: plain SCoRE everywhere"
            ),
            SelectionReason::PlainLengthsImplausibleToo => f.write_str(
                "plain SCoRE's bone lengths are outside the human range too: kept the choice above",
            ),
            SelectionReason::ChainFused { chi2, sd_mm } => write!(
                f,
                "chain fit: the landmark priors agree with the SCoRE centres (χ² {chi2:.1} ≤ {CHI2_6DOF_99} on 6 degrees of freedom): fused, SD along the bone / dorsal {:.1}/{:.1}, {:.1}/{:.1}, {:.1}/{:.1} mm",
                sd_mm[0][0], sd_mm[0][1], sd_mm[1][0], sd_mm[1][1], sd_mm[2][0], sd_mm[2][1]
            ),
            SelectionReason::ChainFusedLeftOut {
                chi2,
                joint,
                chi2_left,
                sd_mm,
            } => write!(
                f,
                "chain fit: the landmark priors disagree with the SCoRE centres (χ² {chi2:.1} on 6 degrees of freedom, gate {CHI2_6DOF_99}; a joint's {CHI2_2DOF_99_OF_3} on 2), but not without the {joint}'s (χ² {chi2_left:.1} ≤ {CHI2_4DOF_99} on 4): the other two fused, the {joint} SCoRE's over every grasp frame; SD along the bone / dorsal {:.1}/{:.1}, {:.1}/{:.1}, {:.1}/{:.1} mm",
                sd_mm[0][0], sd_mm[0][1], sd_mm[1][0], sd_mm[1][1], sd_mm[2][0], sd_mm[2][1]
            ),
            SelectionReason::ChainTextbook { chi2 } => write!(
                f,
                "chain fit: the landmark priors disagree with the SCoRE centres (χ² {chi2:.1} on 6 degrees of freedom, gate {CHI2_6DOF_99}; a joint's {CHI2_2DOF_99_OF_3} on 2), with any one of them left out too: SCoRE over every grasp frame alone"
            ),
            SelectionReason::ChainNotMade => {
                f.write_str("chain fit: not made (a joint solve failed): plain SCoRE")
            }
            SelectionReason::ChainNotNeeded => {
                f.write_str("chain fit: no joint takes plain SCoRE")
            }
            SelectionReason::ThumbCmc {
                frames,
                separation_mm,
                angle_deg,
                position_rms_mm,
            } => write!(
                f,
                "thumb cmc: the two-axis fit over {frames} frames of the thumb's motions (axes {separation_mm:.1} mm apart at {angle_deg:.1}°, metacarpal receiver misfit {position_rms_mm:.2} mm RMS): the midpoint of their common perpendicular; the thumb's mp and ip plain SCoRE with SARA"
            ),
        }
    }
}
