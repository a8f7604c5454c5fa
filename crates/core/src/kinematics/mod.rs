//! Forward kinematics from every receiver, inverse kinematics from two.
//!
//! - [`fk`]: every joint placed from the receivers that carry it (thesis 4-2-2).
//! - [`ik`]: the joints from the dorsum and fingertip receivers alone (thesis chapter 5):
//!   the trait [`ik::InverseKinematics`] and its two implementations,
//!   [`ik::ThesisTriangulation`] (algorithm 5.1) and [`ik::UserAxisChain`] (the
//!   estimated axes, METHODS §9).
//! - [`tracker`]: a stateful [`tracker::Tracker`] for live use, frame by frame.
//! - [`evaluation`]: the figures of the thesis's Tables 5.1 and 5.2, and errors against truth.
//! - [`segments`]: each segment's anatomical frame in the world, from fk or ik.
//! - [`angles`]: joint angles by the ISB joint coordinate system for the hand.

pub mod angles;
pub mod evaluation;
pub mod fk;
pub mod ik;
pub mod segments;
pub mod tracker;
