#![doc = include_str!("../README.md")]
//!
//! ## Where an embedder starts
//!
//! The crate's root holds what a program that uses the method starts from: a
//! [`Capture`] in, [`build_model`] to a [`FingerModel`] (written and read as
//! `model.json` with [`FingerModel::to_json`] and [`FingerModel::from_json`]), then
//! either every receiver's forward kinematics ([`fk_frame`]) or the live two-receiver
//! IK behind a [`Tracker`] (one [`solver`] per [`IkMethod`]). Each step's error is here
//! too ([`ModelError`], [`ModelFileError`], [`IkError`], [`TrackerError`]); everything
//! else is in the modules below.
//!
//! ```
//! use phalanx_core::{BuildOptions, FingerModel, FrameOutcome, IkMethod, Joint, Tracker};
//! use phalanx_core::{build_model, fk_frame};
//! use phalanx_synth::{SimConfig, Subject, TWO_RECEIVER_TRIAL, simulate_session};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A capture: here simulated; `phalanx_session::read_capture` reads one from a folder.
//! let config = SimConfig { rate_hz: 60.0, two_receiver_s: 1.0, ..SimConfig::default() };
//! let session = simulate_session(&Subject::preset("A").ok_or("no preset A")?, &config);
//! let model = build_model(&session.capture, &BuildOptions::default())?;
//! let model = FingerModel::from_json(&model.to_json()?)?; // model.json, round trip
//!
//! // Forward kinematics: each joint placed from the receivers on either side of it.
//! let pip = fk_frame(&model, &session.capture.grasp[0]).position(Joint::Pip);
//! assert!(pip.is_some());
//!
//! // Two receivers live (dorsum and fingertip): the tracker solves every frame.
//! let mut tracker = Tracker::new(&model, IkMethod::UserAxis)?;
//! let trial = session.capture.trial(TWO_RECEIVER_TRIAL).ok_or("no trial")?;
//! for frame in &trial.frames {
//!     match tracker.feed(frame) {
//!         FrameOutcome::Tracked(t) => assert!(t.solution.residual_mm.is_finite()),
//!         other => panic!("{other:?}"),
//!     }
//! }
//! # Ok(())
//! # }
//! ```

pub use capture::Capture;
pub use kinematics::fk::{FkFrame, fk_frame, fk_recording};
pub use kinematics::ik::{IkError, IkMethod, IkSolution, InverseKinematics, solver};
pub use kinematics::tracker::{FrameOutcome, TrackedFrame, Tracker, TrackerError};
pub use model::{
    BuildOptions, FingerModel, ModelError, ModelFileError, build_model, build_model_report,
};
pub use pose::Pose;
pub use sample::{Frame, Joint, Segment};

pub mod anthropometry;
pub mod capture;
pub mod cycles;
pub mod digit;
pub mod functional_joint;
pub mod hand_capture;
pub mod hemisphere;
pub mod joint;
pub mod kinematics;
pub mod math;
pub mod metrics;
pub mod model;
pub mod pivot;
pub mod plausibility;
pub mod pose;
pub mod sample;
pub mod stats;
