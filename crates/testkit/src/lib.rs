//! `phalanx-testkit`: what the workspace's tests would otherwise write more than
//! once. A dev-dependency only (`publish = false`); no product crate links it.
//!
//! - [`pty`]: a simulated Liberty on one end of a pseudo-terminal, the other end
//!   for a driver;
//! - [`pose`]: a hinge, the pose of a rotation about an axis through a point;
//! - [`frames`]: frames compared sample by sample within stated tolerances;
//! - [`hemisphere`]: two receivers of a knee across a Liberty's hemisphere boundary,
//!   and what the device reports for them;
//! - [`noise`]: seeded noise from `rand_chacha`, the same on every platform;
//! - [`fixtures`]: the repository's `data/` folders, copies of them, and
//!   simulated session folders written into a temporary folder;
//! - [`python`]: the Python readers' environment (ezc3d, OpenSim, pyigtl).
//!
//! Its helpers panic on failure (they run inside tests, where a panic is the
//! test's failure with its message).
#![allow(clippy::missing_panics_doc)]

pub mod fixtures;
pub mod frames;
pub mod hemisphere;
pub mod noise;
pub mod pose;
pub mod pty;
pub mod python;

pub use fixtures::{copy_dir, data, data_root, simulated_folder, simulated_folder_edited};
pub use frames::{Tolerance, assert_frames_close, build_reads, frame_difference, only_segments};
pub use noise::Noise;
pub use pose::about;
pub use pty::{sim_on_pty, sim_on_pty_shared};
pub use python::python;
