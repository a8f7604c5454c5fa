//! A simulated Liberty on a pseudo-terminal, as the driver tests, the command
//! line's tests and the end-to-end tests start one.
//!
//! Unlike [`phalanx_liberty::sim::serve_on_pty`] (the product's, whose writes
//! give up after 50 ms on a full link, as a unit's output to nobody is lost), the
//! simulator here waits the transport's default write-stall limit, so that a test
//! that counts frames sees every one the unit produced.

use phalanx_liberty::sim::{SimConfig, SimHandle, SimulatedLiberty};
use phalanx_liberty::source::{self, FrameSource, SharedSource};
use phalanx_liberty::transport::SerialTransport;

/// A simulated Liberty serving `src` on one end of a new pseudo-terminal; the
/// other end, for a driver (or its [`phalanx_liberty::transport::Transport::name`]
/// for another program).
pub fn sim_on_pty(
    config: SimConfig,
    src: impl FrameSource + 'static,
) -> (SimHandle, SerialTransport) {
    sim_on_pty_shared(config, source::shared(src))
}

/// [`sim_on_pty`] on a source the test keeps a handle to (to steer a live
/// subject, or to see what was pulled).
pub fn sim_on_pty_shared(config: SimConfig, src: SharedSource) -> (SimHandle, SerialTransport) {
    let (controller, device) = SerialTransport::pty_pair().expect("a pseudo-terminal");
    let sim = SimulatedLiberty::new(config, src);
    (
        sim.spawn(controller).expect("the simulator thread starts"),
        device,
    )
}
