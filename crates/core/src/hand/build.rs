//! The hand model from a hand capture (METHODS §17): each finger by
//! [`build_model`] on its pass; the thumb by the same steps on its receivers, then its
//! CMC by the two-axis fit ([`fit_cmc`]) over every thumb motion of its pass.

use super::{DigitModel, DigitPass, HandCapture, HandCaptureError, HandModel};
use crate::capture::{LandmarkRecording, Receivers};
use crate::digit::Digit;
use crate::hand_capture::HandRequest;
use crate::model::{BUILD_READS, BuildOptions, CmcError, CmcOptions, ModelError, build_model};
use crate::sample::Segment;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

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

/// The recordings of a thumb pass that flex the CMC from the reference posture: their
/// mean turn signs the flexion axis (circumduction circles both ways).
pub const CMC_FLEXING: [&str; 2] = ["opposition", "grasp"];

/// What [`HandModel::build`] reads of a hand capture: of every pass what
/// [`BUILD_READS`] names (a thumb's metacarpal and proximal-phalanx receivers are in
/// the finger's proximal and middle slots), of the thumb's circumduction and
/// opposition the dorsum and metacarpal receivers (the CMC fit's), and no trials. A
/// reader may leave the rest out: the model is the same (`crates/core/tests/hand.rs`),
/// and `phalanx_session::hand::read_hand_for` does.
pub const HAND_BUILD_READS: HandRequest = HandRequest {
    pass: BUILD_READS,
    motions: Receivers::Only(&[Segment::Dorsum, Segment::Proximal]),
    trials: false,
};

impl HandModel {
    /// Builds the model of every digit of a hand capture (METHODS §17): the passes
    /// checked ([`HandCapture::check`]), each finger's pass by [`build_model`], the
    /// thumb's by the same steps on its receivers and then its CMC by [`fit_cmc`].
    /// A one-digit capture of a finger gives exactly [`build_model`]'s model.
    pub fn build(
        capture: &HandCapture,
        options: &HandBuildOptions,
    ) -> Result<Self, HandModelError> {
        let (model, mut failed) = Self::build_digits_that_build(capture, options)?;
        // In pass order: the first pass that failed.
        if failed.is_empty() {
            Ok(model)
        } else {
            Err(failed.remove(0))
        }
    }

    /// [`HandModel::build`], but a digit whose build fails is left out of the model
    /// instead of failing the hand: the model of every digit that builds, and each
    /// failure (a [`HandModelError::Digit`]) in pass order. An error only when the
    /// capture's passes do not make one hand ([`HandCapture::check`]) or no digit
    /// builds (then the first pass's error). For an analysis that wants the fingers of
    /// a hand whose thumb's circumduction was too small, say; a guided session, which
    /// can still record the pass again, wants [`HandModel::build`].
    pub fn build_digits_that_build(
        capture: &HandCapture,
        options: &HandBuildOptions,
    ) -> Result<(Self, Vec<HandModelError>), HandModelError> {
        let mut digits = std::collections::BTreeMap::new();
        let mut failed = Vec::new();
        for (digit, model) in Self::build_passes(capture, options)? {
            match model {
                Ok(model) => {
                    digits.insert(digit, model);
                }
                Err(error) => failed.push(HandModelError::Digit { digit, error }),
            }
        }
        if digits.is_empty() && !failed.is_empty() {
            return Err(failed.remove(0));
        }
        Ok((
            Self {
                subject: capture.meta.subject.clone(),
                hand: capture.meta.hand,
                stations: capture.meta.stations.clone(),
                digits,
            },
            failed,
        ))
    }
}

/// One pass's digit model, or why it has none ([`HandModel::build_passes`]).
pub type DigitBuilt = Result<DigitModel, DigitBuildError>;

impl HandModel {
    /// Each pass's digit model or why it has none, in pass order, after the passes are
    /// checked to make one hand ([`HandCapture::check`]): what
    /// [`HandModel::build_digits_that_build`] gathers, for a caller that reports each
    /// digit itself (`phalanx batch`'s summary rows). The digits are built side by side
    /// on the machine's cores.
    pub fn build_passes(
        capture: &HandCapture,
        options: &HandBuildOptions,
    ) -> Result<Vec<(Digit, DigitBuilt)>, HandCaptureError> {
        capture.check()?;
        Ok(capture
            .passes
            .iter()
            .map(|p| p.digit)
            .zip(build_each(&capture.passes, options))
            .collect())
    }
}

fn build_each(
    passes: &[DigitPass],
    options: &HandBuildOptions,
) -> Vec<Result<DigitModel, DigitBuildError>> {
    let threads = std::thread::available_parallelism()
        .map_or(1, usize::from)
        .min(passes.len());
    if threads < 2 {
        return passes.iter().map(|p| build_digit(p, options)).collect();
    }
    let next = AtomicUsize::new(0);
    let mut built: Vec<(usize, Result<DigitModel, DigitBuildError>)> =
        std::thread::scope(|scope| {
            let workers: Vec<_> = (0..threads)
                .map(|_| {
                    scope.spawn(|| {
                        let mut mine = Vec::new();
                        loop {
                            let k = next.fetch_add(1, Ordering::Relaxed);
                            let Some(pass) = passes.get(k) else {
                                return mine;
                            };
                            mine.push((k, build_digit(pass, options)));
                        }
                    })
                })
                .collect();
            workers
                .into_iter()
                .flat_map(|w| {
                    w.join()
                        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
                })
                .collect()
        });
    built.sort_by_key(|(k, _)| *k);
    built.into_iter().map(|(_, m)| m).collect()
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
    let recording = |name: &&str| pass.recording(name);
    let thumb = crate::model::ThumbCmc {
        recordings: CMC_RECORDINGS.iter().filter_map(recording).collect(),
        flexing: CMC_FLEXING.iter().filter_map(recording).collect(),
        options: options.cmc,
    };
    let (chain, _, cmc) = crate::model::build_thumb_chain(&slotted, &options.finger, &thumb)
        .map_err(|e| match e {
            ModelError::Cmc(e) => DigitBuildError::Cmc(e),
            e => DigitBuildError::Chain(e),
        })?;
    Ok(DigitModel {
        chain,
        cmc: Some(cmc),
    })
}
