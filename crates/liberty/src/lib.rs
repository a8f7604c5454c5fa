#![doc = include_str!("../README.md")]
//!
//! phalanx-liberty: the Polhemus Liberty host protocol, transports and a simulated Liberty.
//!
//! - [`protocol`]: the host commands and their bytes, error codes, output items.
//! - [`record`]: the resynchronising decoder of binary frames and ASCII output.
//! - [`ascii`]: ASCII records and numbers.
//! - [`reply`]: query replies read into values (station maps, WhoAmI, lists).
//! - [`frames`]: records grouped into checked frames (frame counter, station order, plausibility).
//! - [`settings`]: what a lab chooses of the unit, and what was read back.
//! - [`bringup`]: from power-on to a unit set up and confirmed, with progress.
//! - [`transport`]: byte streams: a serial port (RS-232 or USB), a pseudo-terminal, an in-memory pipe.
//! - [`usb`]: a Liberty on USB without a tty: bulk transfers through `nusb`, reassembled into a byte stream.
//! - [`port`]: the port a user names (`usb`, `usb:BUS:ADDR`, a path), and the one way to open it.
//! - [`driver`]: [`driver::Driver`], from power-on to a channel of [`phalanx_core::sample::Sample`]s.
//!
//! Behind cargo features, off by default (a lab's program that embeds the driver
//! does not carry them; the CLI, the studio and the tests turn them on):
//!
//! - `sim`: `source`, where a simulated Liberty's frames come from (a recording, a
//!   closure of the frame index), and `sim`, `sim::SimulatedLiberty`, a Liberty as
//!   its manual describes it;
//! - `fuzz`: `fuzz`, structure-aware fuzzing of the decoder and the sample pipeline.

pub mod ascii;
pub mod bringup;
pub mod driver;
pub mod frames;
#[cfg(feature = "fuzz")]
pub mod fuzz;
pub mod port;
pub mod protocol;
pub mod record;
pub mod reply;
pub mod settings;
#[cfg(feature = "sim")]
pub mod sim;
#[cfg(feature = "sim")]
pub mod source;
pub mod transport;
pub mod usb;
