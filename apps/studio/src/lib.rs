//! phalanx-studio: the guided capture session and the live 3D finger.
//!
//! Threads: `device` (frames at the device's rate), `session` (owns the
//! protocol and the tracker, computes the live figures and publishes a
//! snapshot of them), `recorder` (the session folder), `model` (one per
//! build); the UI thread only draws the latest snapshot and sends the session
//! thread the user's commands.

pub mod app;
pub mod autopilot;
pub mod device;
pub mod digits;
pub mod hand;
pub mod hand_session;
pub mod live;
pub mod panels;
pub mod paths;
pub mod recorder;
pub mod report;
pub mod session;
pub mod snapshot;
pub mod view3d;

pub use app::{Studio, StudioConfig};
