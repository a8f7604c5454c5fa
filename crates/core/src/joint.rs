//! `joint`: see the issue that builds it.
