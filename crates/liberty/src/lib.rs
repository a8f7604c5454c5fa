#![doc = include_str!("../README.md")]
//!
//! phalanx-liberty: the Polhemus Liberty host protocol, transports and a simulated Liberty.
//!
//! - [`protocol`]: the host commands and their bytes.
//! - [`record`]: binary and ASCII records, the resynchronising decoder, `WhoAmI` and station maps.
//! - [`frames`]: records grouped into checked frames (frame counter, station order, plausibility).
//! - [`transport`]: byte streams: a serial port (RS-232 or USB), an in-memory pipe.
//! - [`usb`]: a Liberty on USB without a tty: bulk transfers through `nusb`, reassembled into a byte stream.
//! - [`port`]: the port a user names (`usb`, `usb:BUS:ADDR`, a path), and the one way to open it.
//! - [`source`]: where a simulated Liberty's frames come from (a recording, a live subject).
//! - [`sim`]: [`sim::SimulatedLiberty`], a Liberty a driver cannot tell from hardware.
//! - [`driver`]: [`driver::Driver`], from power-on to a channel of [`phalanx_core::sample::Sample`]s.

pub mod driver;
pub mod frames;
pub mod port;
pub mod protocol;
pub mod record;
pub mod sim;
pub mod source;
pub mod transport;
pub mod usb;
