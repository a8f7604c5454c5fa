//! phalanx-liberty: the Polhemus Liberty host protocol, transports and a simulated Liberty.
