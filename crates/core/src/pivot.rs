//! `pivot`: see the issue that builds it.
