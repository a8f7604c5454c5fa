//! The guided capture protocol as a state machine (owned by the studio work).
