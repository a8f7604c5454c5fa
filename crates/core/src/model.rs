//! `model`: see the issue that builds it.
