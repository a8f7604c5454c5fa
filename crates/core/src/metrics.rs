//! `metrics`: see the issue that builds it.
