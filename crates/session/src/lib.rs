//! phalanx-session: the capture protocol and the session folder on disk (FORMATS.md).

pub mod protocol;
