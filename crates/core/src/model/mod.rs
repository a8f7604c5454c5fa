//! `FingerModel`: the skeletal finger model of one subject (thesis 4-1-4, METHODS §7),
//! serialised as `model.json` (FORMATS.md). The file alone drives `fk` and `ik`.
//!
//! One concern per file, every item re-exported here (`phalanx_core::model::…`):
//!
//! - `types`: the data contract between model building and kinematics (the model, its
//!   options and quality figures);
//! - `file`: `model.json`, written with its `format` tag and read with it checked;
//! - `build`: the builder, step by step (thesis 4-1), using
//!   - `sagittal`: the sagittal plane and the centres on it (4-1-3),
//!   - `joint_fit`: one joint from the grasp (4-1-2),
//!   - `segment_frames`: the segment frames of the advanced calibration (2-2-3-2),
//!   - `choose`: which estimators the data support,
//!   - `chain_fit`: every joint of a digit at once, with the landmarks as priors;
//! - `finding`: the build's decisions and warnings, typed, written as sentences;
//! - `cmc`: the thumb's CMC, two skew axes (METHODS §17);
//! - `thumb`: the thumb's CMC in its chain's build (the `mp` slot).

mod build;
mod chain_fit;
mod choose;
mod cmc;
mod file;
mod finding;
mod joint_fit;
mod sagittal;
mod segment_frames;
mod thumb;
mod types;

pub(crate) use build::build_thumb_chain;
pub use build::{
    BUILD_READS, ModelError, build_model, build_model_report, build_model_with_drifts,
    joint_segments, landmark_carrier,
};
pub use chain_fit::{
    CHI2_2DOF_99_OF_3, CHI2_4DOF_99, CHI2_6DOF_99, ChainFit, ChainInput, ChainJoint,
    ChainJointInput, ChainOptions, LandmarkPrior, chain_fit, chain_fit_without, fit_chain,
    fit_chain_without, landmark_priors,
};
pub use choose::{
    EstimatorChoice, MAX_DRIFT_PER_90DEG_MM, MAX_REFERENCE_AXIS_FROM_HINGE_DEG, choose_estimators,
};
pub use cmc::{AxisInFrame, CmcError, CmcHints, CmcModel, CmcOptions, CmcQuality, fit_cmc};
pub use file::{MODEL_FORMAT, ModelFileError};
pub use finding::{Finding, SelectionReason};
pub use joint_fit::{drifting_receivers, residual_noise_floor_mm};
pub(crate) use thumb::ThumbCmc;
pub use types::*;
