//! phalanx-studio: the guided capture session and the live 3D finger.
//!
//! Threads: `device` (frames at the device's rate), `session` (the protocol,
//! live figures), `recorder` (the session folder), `model` (one per build);
//! the UI thread only draws what the session thread shares and sends it the
//! user's commands.

pub mod app;
pub mod autopilot;
pub mod device;
pub mod live;
pub mod panels;
pub mod recorder;
pub mod report;
pub mod session;
pub mod view3d;

pub use app::{Studio, StudioConfig};
