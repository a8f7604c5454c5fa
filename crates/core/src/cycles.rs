//! `cycles`: see the issue that builds it.
