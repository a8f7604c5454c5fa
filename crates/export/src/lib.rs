#![doc = include_str!("../README.md")]

pub mod angles_csv;
pub mod c3d;
mod error;
pub mod grid;
pub mod markers;
pub mod mot;
pub mod trc;

pub use error::ExportError;
