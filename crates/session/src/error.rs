//! What can go wrong reading or writing a session folder, and what a reader
//! tolerates but reports.
//!
//! Every data error names the file, the line and the field, in one line:
//! `grasp.csv:1234: field elevation_deg: "abc" is not a number`.

use phalanx_core::sample::{Segment, Station};
use std::fmt;
use std::path::{Path, PathBuf};

/// An error reading or writing a session file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The operating system refused a read, write, rename or directory listing.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done (`cannot read`, `cannot rename into place`, ...).
        action: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file the session folder must hold is absent.
    #[error("{}: required file is missing{}", path.display(), partial_note(partial.as_deref()))]
    MissingFile {
        /// The missing file.
        path: PathBuf,
        /// An unfinished recording of that file left by an interrupted writer, if any
        /// (see [`crate::recover_recording`]).
        partial: Option<PathBuf>,
    },
    /// A value in a file is not acceptable: the file, line (1-based) and field say where.
    #[error("{}:{line}: field {}: {problem}", path.display(), printable(field))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The 1-based line the offending row or value starts on.
        line: u64,
        /// The column (CSV) or key path (JSON, e.g. `stations.dorsum`).
        field: String,
        /// What is wrong with it.
        problem: Problem,
    },
    /// A hand session (its `session.json` lists `digits`) given where one digit's
    /// session is read: each of its passes is such a session.
    #[error(
        "{}: a hand session (digits: {digits}); this reads one digit's session: give one of its passes, e.g. {}",
        path.display(),
        example.display()
    )]
    HandSession {
        /// The hand's `session.json`.
        path: PathBuf,
        /// Its digits, comma-separated.
        digits: String,
        /// One of its pass folders.
        example: PathBuf,
    },
    /// A trial name that cannot be a file stem under `trials/`.
    #[error("trial name {name:?} is not a plain file name (non-empty, no `/`, `\\`, `.` prefix)")]
    BadTrialName {
        /// The offending name.
        name: String,
    },
}

/// A field's name as the one-line message shows it: as written, unless it holds a
/// line break or another control character (a header read from a damaged file),
/// then quoted with those escaped.
fn printable(field: &str) -> std::borrow::Cow<'_, str> {
    if field.chars().any(char::is_control) {
        format!("{field:?}").into()
    } else {
        field.into()
    }
}

fn partial_note(partial: Option<&Path>) -> String {
    match partial {
        Some(p) => format!(
            " ({} holds an unfinished recording; recover it with phalanx_session::recover_recording)",
            p.display()
        ),
        None => String::new(),
    }
}

impl SessionError {
    /// The file the error is about, if it is about one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            SessionError::Io { path, .. }
            | SessionError::MissingFile { path, .. }
            | SessionError::Invalid { path, .. }
            | SessionError::HandSession { path, .. } => Some(path),
            SessionError::BadTrialName { .. } => None,
        }
    }

    /// The 1-based line, for a data error.
    pub fn line(&self) -> Option<u64> {
        match self {
            SessionError::Invalid { line, .. } => Some(*line),
            _ => None,
        }
    }

    /// The field (CSV column or JSON key path), for a data error.
    pub fn field(&self) -> Option<&str> {
        match self {
            SessionError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }

    /// The problem, for a data error.
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            SessionError::Invalid { problem, .. } => Some(problem),
            _ => None,
        }
    }

    pub(crate) fn io(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        SessionError::Io {
            path: path.to_owned(),
            action,
            source,
        }
    }

    pub(crate) fn invalid(
        path: &Path,
        line: u64,
        field: impl Into<String>,
        problem: Problem,
    ) -> Self {
        SessionError::Invalid {
            path: path.to_owned(),
            line,
            field: field.into(),
            problem,
        }
    }
}

/// What is wrong with one field of one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Problem {
    /// The file is not UTF-8 text.
    #[error("the file is not valid UTF-8")]
    NotUtf8,
    /// The file has no header row.
    #[error("the file is empty (no header row)")]
    Empty,
    /// A column the format requires is absent from the header.
    #[error("required column is missing from the header")]
    MissingColumn,
    /// A column name appears twice in the header.
    #[error("column appears twice in the header (first as column {first})")]
    DuplicateColumn {
        /// The 1-based position of its first appearance.
        first: usize,
    },
    /// A row ends before this column.
    #[error("missing: the row has {fields} fields, the header {expected}")]
    MissingField {
        /// Fields the row has.
        fields: usize,
        /// Fields the header has.
        expected: usize,
    },
    /// The last line has no newline and ends before this column: the file was cut.
    #[error(
        "the last line is cut short (no newline at the end of the file; {fields} of {expected} fields)"
    )]
    TruncatedRow {
        /// Fields the cut row has.
        fields: usize,
        /// Fields the header has.
        expected: usize,
    },
    /// The last line has no newline and its final number has fewer decimals than
    /// the format guarantees: the file was cut inside the number.
    #[error(
        "the last line is cut short (no newline at the end of the file; {text:?} has fewer than {min_decimals} decimals)"
    )]
    TruncatedNumber {
        /// The cut number.
        text: String,
        /// The decimals FORMATS.md guarantees for this column.
        min_decimals: usize,
    },
    /// A `"` opened in this row is never closed: the rest of the file, line ends
    /// and all, would be one field. Damage, not a line cut by a crash.
    #[error("a `\"` opened in this row is never closed (the rest of the file would be one field)")]
    UnclosedQuote,
    /// Text where a number belongs.
    #[error("{text:?} is not a number")]
    NotANumber {
        /// The text found.
        text: String,
    },
    /// NaN or an infinity where a finite number belongs.
    #[error("{text:?} is not a finite number")]
    NotFinite {
        /// The text found.
        text: String,
    },
    /// Text where a non-negative integer belongs.
    #[error("{text:?} is not a non-negative integer")]
    NotAnInteger {
        /// The text found.
        text: String,
    },
    /// A station number outside 1-16.
    #[error("station {text} is outside 1-16")]
    StationOutOfRange {
        /// The number as written.
        text: String,
    },
    /// An angle outside (−180°, 180°] (beyond a rounding tolerance).
    #[error("{value_deg} is outside (-180, 180] degrees")]
    AngleOutOfRange {
        /// The angle, degrees.
        value_deg: f64,
    },
    /// A number that must be positive is not.
    #[error("{value} is not positive")]
    NotPositive {
        /// The value.
        value: f64,
    },
    /// A frame number lower than one before it: frames go backwards, or a frame
    /// reappears after other frames.
    #[error(
        "frame {frame} comes after frame {previous} (line {previous_line}): frames must increase"
    )]
    FrameBackwards {
        /// This row's frame.
        frame: u64,
        /// The frame of the row before.
        previous: u64,
        /// The line of the row before.
        previous_line: u64,
    },
    /// Device time that decreases from one frame to the next.
    #[error("t_s {t_s} of frame {frame} is before t_s {previous} of the frame before")]
    TimeBackwards {
        /// This frame.
        frame: u64,
        /// This frame's time.
        t_s: f64,
        /// The previous frame's time.
        previous: f64,
    },
    /// Rows of one frame that disagree on its time.
    #[error("t_s {t_s} differs from t_s {frame_t_s} of the other rows of frame {frame}")]
    TimeMismatch {
        /// The frame.
        frame: u64,
        /// This row's time.
        t_s: f64,
        /// The time of the frame's first row.
        frame_t_s: f64,
    },
    /// A station that appears twice in one frame.
    #[error("station {station} appears twice in frame {frame}")]
    DuplicateStation {
        /// The station.
        station: Station,
        /// The frame.
        frame: u64,
    },
    /// A `flags` entry holding something that is not a mark.
    #[error(
        "{text:?} holds {letter:?}: flags are letters, one per mark (the device's a-g, A-G, I, u, phalanx's m)"
    )]
    BadFlag {
        /// The text found.
        text: String,
        /// The first character that is not a mark.
        letter: char,
    },
    /// A landmark row without a label.
    #[error("the label is empty")]
    EmptyLabel,
    /// A label a CSV cannot hold unquoted (a comma, quote, line break or edge blank).
    #[error("label {text:?} holds a comma, quote, line break or leading/trailing blank")]
    BadLabel {
        /// The label.
        text: String,
    },
    /// A landmark label whose rows are not contiguous.
    #[error(
        "label {label:?} appears again after other labels (its rows began on line {first_line})"
    )]
    LabelRepeated {
        /// The label.
        label: String,
        /// Where its first rows began.
        first_line: u64,
    },
    /// One frame whose rows carry two labels.
    #[error("frame {frame} carries two labels, {first:?} and {second:?}")]
    LabelSplitsFrame {
        /// The frame.
        frame: u64,
        /// The label of its first rows.
        first: String,
        /// The label of this row.
        second: String,
    },
    /// A name that is not a joint.
    #[error("{text:?} is not a joint (expected mp, pip, dip or tip)")]
    UnknownJoint {
        /// The text found.
        text: String,
    },
    /// A joint that appears twice in one frame.
    #[error("joint {joint} appears twice in frame {frame}")]
    DuplicateJoint {
        /// The joint name.
        joint: String,
        /// The frame.
        frame: u64,
    },
    /// A JSON syntax error.
    #[error("{message}")]
    Syntax {
        /// What the parser expected.
        message: String,
    },
    /// A key given twice in one JSON object (JSON parsers differ on which one wins).
    #[error("key {key:?} appears twice (first on line {first_line})")]
    DuplicateKey {
        /// The key.
        key: String,
        /// Where it first appeared.
        first_line: u64,
    },
    /// A required JSON key is absent.
    #[error("required key is missing")]
    MissingKey,
    /// A JSON value of the wrong kind.
    #[error("expected {expected}, found {found}")]
    WrongType {
        /// What belongs here.
        expected: &'static str,
        /// What is there.
        found: &'static str,
    },
    /// A `format` tag this version does not read.
    #[error("unknown format {found:?} (this reader reads {expected:?})")]
    UnknownFormat {
        /// The tag found.
        found: String,
        /// The tag this reader reads.
        expected: &'static str,
    },
    /// A segment role that does not exist.
    #[error("{text:?} is not a segment (expected dorsum, proximal, middle, distal or stylus)")]
    UnknownSegment {
        /// The text found.
        text: String,
    },
    /// One station mapped to two segment roles.
    #[error("station {station} is already mapped to {other}")]
    SharedStation {
        /// The station.
        station: Station,
        /// The role it carries already.
        other: Segment,
    },
    /// A hand that is not `right` or `left`.
    #[error("{text:?} is not a hand (expected right or left)")]
    UnknownHand {
        /// The text found.
        text: String,
    },
    /// A vector that must be a unit vector is not.
    #[error("axis has length {norm}, not 1")]
    NotUnit {
        /// Its length.
        norm: f64,
    },
    /// An array of the wrong length.
    #[error("expected {expected} numbers, found {found}")]
    WrongLength {
        /// Elements needed.
        expected: usize,
        /// Elements found.
        found: usize,
    },
    /// A layout or import setting that cannot be used as given.
    #[error("{message}")]
    Layout {
        /// What is wrong and what to write instead.
        message: String,
    },
    /// A quaternion whose length is far from 1: not a rotation (or the wrong columns).
    #[error("the quaternion has length {norm:.6}, not 1 (are these the right columns?)")]
    NotAQuaternion {
        /// Its length.
        norm: f64,
    },
    /// Nine numbers that are not a rotation matrix.
    #[error(
        "the matrix is not a rotation (|RᵀR − I| = {orthogonality:.2e}, det {determinant:.4}): are these the right columns, row major?"
    )]
    NotARotation {
        /// Frobenius norm of `RᵀR − I`.
        orthogonality: f64,
        /// Its determinant.
        determinant: f64,
    },
}

/// Something a reader tolerated but the caller should know about.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// Rows of a station that `session.json` does not map were ignored (FORMATS.md).
    UnmappedStation {
        /// The file.
        path: PathBuf,
        /// The station.
        station: Station,
        /// The first line it appeared on.
        first_line: u64,
        /// How many rows were ignored.
        rows: u64,
    },
    /// An unfinished recording (`*.partial`, left by a writer that never finished)
    /// lies in the session folder; readers do not read it as part of the session.
    UnfinishedRecording {
        /// The partial file.
        path: PathBuf,
    },
    /// Recovering a partial file dropped its last line, cut short by the crash.
    DroppedCutLine {
        /// The partial file.
        path: PathBuf,
        /// The dropped line.
        line: u64,
    },
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::UnmappedStation {
                path,
                station,
                first_line,
                rows,
            } => write!(
                f,
                "{}:{first_line}: field station: station {station} is not mapped in session.json; its {rows} rows are ignored",
                path.display()
            ),
            Warning::UnfinishedRecording { path } => write!(
                f,
                "{}: unfinished recording (the writer never finished); not read as part of the session",
                path.display()
            ),
            Warning::DroppedCutLine { path, line } => write!(
                f,
                "{}:{line}: the last line was cut short by the interruption and is dropped",
                path.display()
            ),
        }
    }
}
