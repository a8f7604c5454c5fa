//! The hand model from a hand capture (METHODS §17): each finger by
//! [`build_model`] on its pass; the thumb by the same steps on its receivers, then its
//! CMC by the two-axis fit ([`fit_cmc`]) over every thumb motion of its pass.

use super::{DigitModel, DigitPass, HandCapture, HandCaptureError, HandModel};
use crate::capture::LandmarkRecording;
use crate::digit::Digit;
use crate::model::{
    BuildOptions, CmcError, CmcHints, CmcModel, CmcOptions, FingerModel, ModelError, build_model,
    fit_cmc,
};
use crate::pose::Pose;
use crate::sample::{Frame, Segment};
use serde::{Deserialize, Serialize};

/// Options of [`HandModel::build`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HandBuildOptions {
    /// Every digit's chain (the finger's build).
    pub finger: BuildOptions,
    /// The thumb's CMC fit.
    pub cmc: CmcOptions,
}

/// Why one digit's model could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DigitBuildError {
    /// The chain's build (the finger's steps).
    #[error(transparent)]
    Chain(#[from] ModelError),
    /// The thumb's CMC fit.
    #[error(transparent)]
    Cmc(#[from] CmcError),
}

/// Why a hand model could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HandModelError {
    /// The passes do not make one hand.
    #[error(transparent)]
    Capture(#[from] HandCaptureError),
    /// One digit's build failed: the pass is named.
    #[error("{digit}/: {error}")]
    Digit {
        /// The pass.
        digit: Digit,
        /// What failed.
        error: DigitBuildError,
    },
}

/// The recordings of a thumb pass whose frames feed the CMC fit, in this order.
pub const CMC_RECORDINGS: [&str; 3] = ["circumduction", "opposition", "grasp"];

impl HandModel {
    /// Builds the model of every digit of a hand capture (METHODS §17): the passes
    /// checked ([`HandCapture::check`]), each finger's pass by [`build_model`], the
    /// thumb's by the same steps on its receivers and then its CMC by [`fit_cmc`].
    /// A one-digit capture of a finger gives exactly [`build_model`]'s model.
    pub fn build(
        capture: &HandCapture,
        options: &HandBuildOptions,
    ) -> Result<Self, HandModelError> {
        capture.check()?;
        let mut digits = std::collections::BTreeMap::new();
        for pass in &capture.passes {
            let model = build_digit(pass, options).map_err(|error| HandModelError::Digit {
                digit: pass.digit,
                error,
            })?;
            digits.insert(pass.digit, model);
        }
        Ok(Self {
            subject: capture.meta.subject.clone(),
            hand: capture.meta.hand,
            stations: capture.meta.stations.clone(),
            digits,
        })
    }
}

/// One digit's model from its pass.
pub fn build_digit(
    pass: &DigitPass,
    options: &HandBuildOptions,
) -> Result<DigitModel, DigitBuildError> {
    if !pass.digit.is_thumb() {
        return Ok(DigitModel {
            chain: build_model(&pass.capture, &options.finger)?,
            cmc: None,
        });
    }
    // The thumb's landmarks into the finger's slots (cmc → mp, mp → pip, ip → dip).
    let mut slotted = pass.capture.clone();
    slotted.landmarks = pass
        .capture
        .landmarks
        .iter()
        .map(|l| LandmarkRecording {
            label: Digit::Thumb
                .joint_slot(&l.label)
                .map_or_else(|| l.label.clone(), |slot| slot.name().to_owned()),
            frames: l.frames.clone(),
        })
        .collect();
    let chain = build_model(&slotted, &options.finger)?;
    let cmc = fit_thumb_cmc(pass, &chain, &options.cmc)?;
    Ok(DigitModel {
        chain: with_cmc(chain, &cmc),
        cmc: Some(cmc),
    })
}

/// The metacarpal receiver relative to the dorsum over the thumb's motions, and the
/// CMC fitted to it.
fn fit_thumb_cmc(
    pass: &DigitPass,
    chain: &FingerModel,
    options: &CmcOptions,
) -> Result<CmcModel, CmcError> {
    let (Some(s_dorsum), Some(s_meta)) = (
        chain.stations.station(Segment::Dorsum),
        chain.stations.station(Segment::Proximal),
    ) else {
        return Err(CmcError::TooFewFrames {
            frames: 0,
            needed: options.min_frames,
        });
    };
    let relative = |f: &Frame| -> Option<Pose> {
        let (d, m) = (f.pose(s_dorsum)?, f.pose(s_meta)?);
        Some(m.relative_to(d))
    };
    let motions: Vec<Pose> = CMC_RECORDINGS
        .iter()
        .filter_map(|name| pass.recording(name))
        .flat_map(|frames| frames.iter().filter_map(relative))
        .collect();
    let refs = &chain.reference_receivers;
    let reference = refs.proximal.relative_to(&refs.dorsum);
    let hints = CmcHints {
        // The grasp's hinge axis of the metacarpal against the dorsum, flexion-positive.
        flexion_in_dorsum: chain.joints.mp.axis_in_parent,
        bone_in_dorsum: refs
            .dorsum
            .inverse_transform_vector(&(chain.reference.pip - chain.reference.mp)),
        hand: chain.hand,
    };
    fit_cmc(&motions, &reference, &hints, options)
}

/// The thumb's chain with its `mp` slot the CMC of the two-axis fit: the centre the
/// midpoint of the common perpendicular, the axis the flexion axis.
fn with_cmc(mut chain: FingerModel, cmc: &CmcModel) -> FingerModel {
    let refs = chain.reference_receivers;
    let centre = refs.dorsum.transform_point(&cmc.centre_in_dorsum_mm);
    let axis = refs
        .dorsum
        .transform_vector(&cmc.flexion_in_dorsum.direction);
    chain.reference.mp = centre;
    chain.axes.mp = axis;
    chain.joints.mp.centre_in_parent_mm = cmc.centre_in_dorsum_mm;
    chain.joints.mp.centre_in_child_mm = refs.proximal.inverse_transform_point(&centre);
    chain.joints.mp.axis_in_parent = cmc.flexion_in_dorsum.direction;
    chain.joints.mp.axis_in_child = refs.proximal.inverse_transform_vector(&axis);
    chain.lengths_mm.proximal = (chain.reference.pip - centre).norm();
    chain
}
