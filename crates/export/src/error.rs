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
    /// A reader of this crate's own: reading `joints.csv`.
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

/// `NAME.partial` beside `path`: where a file is written before it is complete.
pub(crate) fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Writes `bytes` under the partial name, syncs, then renames it into place: a reader
/// never sees a half-written file under the final name.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    use std::io::Write as _;
    let partial = partial_path(path);
    let mut file = std::fs::File::create(&partial)
        .map_err(|e| ExportError::io(&partial, "cannot create", e))?;
    file.write_all(bytes)
        .and_then(|()| file.sync_all())
        .map_err(|e| ExportError::io(&partial, "cannot write", e))?;
    drop(file);
    std::fs::rename(&partial, path)
        .map_err(|e| ExportError::io(path, "cannot rename into place", e))
}
