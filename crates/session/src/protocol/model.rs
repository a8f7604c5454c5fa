//! The model step (thesis 4-1): the recordings so far as a [`Capture`], handed
//! to the builder elsewhere (a worker thread, the CLI), and its outcome kept
//! for the gate.

use super::{Blocked, Protocol, Step};
use phalanx_core::capture::Capture;
use phalanx_core::model::{FingerModel, ModelError};

/// Why the model step has no model: the builder refused the recordings (its
/// error names what to record again), or the worker that ran it failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelFailure {
    /// The builder's refusal.
    #[error(transparent)]
    Build(#[from] ModelError),
    /// The worker running the builder failed (it could not start, or stopped
    /// before returning).
    #[error("the model builder failed: {0}")]
    Worker(String),
}

impl Protocol {
    /// The model step's input: every recording so far, as a [`Capture`].
    pub fn capture(&self) -> Capture {
        Capture {
            meta: self.meta.clone(),
            stylus_pivot: self.pivot_frames.clone(),
            reference: self.reference_frames.clone(),
            landmarks: self
                .landmarks
                .iter()
                .map(|c| c.to_recording(self.digit()))
                .collect(),
            grasp: self.grasp_frames.clone(),
            trials: Vec::new(),
        }
    }

    /// The outcome of building the model (built elsewhere, e.g. on a worker thread).
    pub fn set_model(&mut self, model: Result<FingerModel, ModelFailure>) -> Result<(), Blocked> {
        self.require_current("Build model", Step::Model)?;
        self.model = Some(model);
        Ok(())
    }

    /// The model, once built (or its failure).
    pub fn model(&self) -> Option<&Result<FingerModel, ModelFailure>> {
        self.model.as_ref()
    }

    /// The model gate: built, without failure.
    pub(super) fn check_model(&self) -> Result<(), Blocked> {
        match &self.model {
            None => Err(Blocked::NoModel),
            Some(Err(reason)) => Err(Blocked::ModelFailed {
                reason: reason.to_string(),
            }),
            Some(Ok(_)) => Ok(()),
        }
    }
}
