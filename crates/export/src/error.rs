//! What can go wrong reading our files or writing the lab's.

use std::path::{Path, PathBuf};

/// An error of an export or of reading `angles.csv`; each names the file, and a data
/// error the line and field, in one line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The operating system refused a read, write or rename.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A value of an input file is not acceptable.
    #[error("{}:{line}: field {field}: {problem}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: u64,
        /// The column.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// An input file as a whole cannot be exported (no rows, one frame and no rate, ...).
    #[error("{}: {problem}", path.display())]
    Unusable {
        /// The file.
        path: PathBuf,
        /// Why, and what to do.
        problem: String,
    },
    /// The session crate's readers: `joints.csv`, and the CSV rows of `angles.csv`.
    #[error(transparent)]
    Session(#[from] phalanx_session::SessionError),
    /// The C3D writer (`c3dio`) failed, or its output did not pass the C3D checks.
    #[error("{}: C3D: {problem}", path.display())]
    C3d {
        /// The file being written.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
}

impl ExportError {
    pub(crate) fn io(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_owned(),
            action,
            source,
        }
    }

    pub(crate) fn unusable(path: &Path, problem: impl Into<String>) -> Self {
        Self::Unusable {
            path: path.to_owned(),
            problem: problem.into(),
        }
    }
}

/// Writes `bytes` through the one atomic write of the workspace
/// ([`phalanx_session::atomic::write_atomic`]: `NAME.partial`, synced, renamed, the
/// folder synced): a reader never sees a half-written file under the final name.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    Ok(phalanx_session::atomic::write_atomic(path, bytes)?)
}
