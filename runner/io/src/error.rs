//! The one error type of host file I/O.

use std::fmt;
use std::path::{Path, PathBuf};

/// What kind of problem a [`FileError`] reports, for callers that react differently to each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileErrorKind {
    /// The file could not be opened or read.
    Read,
    /// The file (or its temporary sibling) could not be created, written, synced or renamed.
    Write,
    /// The file, or the size its header declares, is over a limit.
    TooLarge,
    /// The content is not a well-formed file of the expected format.
    Malformed,
    /// Well-formed, but not what the caller expected (image size, pixel layout, ...).
    Mismatch,
    /// Values given to a writer (or read from a file) are out of range.
    Invalid,
}

/// An error about one file: which file, what kind of problem, and what is wrong in plain words.
///
/// Displayed as `"<path>: <what>"`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileError {
    pub path: PathBuf,
    pub kind: FileErrorKind,
    pub what: String,
}

impl FileError {
    /// A [`FileErrorKind::Malformed`] error.
    pub fn new(path: &Path, what: impl Into<String>) -> FileError {
        FileError::with_kind(FileErrorKind::Malformed, path, what)
    }

    pub fn with_kind(kind: FileErrorKind, path: &Path, what: impl Into<String>) -> FileError {
        FileError {
            path: path.to_path_buf(),
            kind,
            what: what.into(),
        }
    }

    /// An error from opening/reading a file, phrased for a person ("file not found", ...).
    pub fn from_read_io(path: &Path, e: &std::io::Error) -> FileError {
        FileError::with_kind(
            FileErrorKind::Read,
            path,
            describe_io_error(e, "cannot read the file"),
        )
    }

    /// An error from creating/writing a file.
    pub fn from_write_io(path: &Path, e: &std::io::Error) -> FileError {
        FileError::with_kind(
            FileErrorKind::Write,
            path,
            describe_io_error(e, "cannot write the file"),
        )
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.what)
    }
}

impl std::error::Error for FileError {}

fn describe_io_error(e: &std::io::Error, fallback: &str) -> String {
    use std::io::ErrorKind;
    match e.kind() {
        ErrorKind::NotFound => "file not found (or its folder does not exist)".to_string(),
        ErrorKind::PermissionDenied => "permission denied".to_string(),
        ErrorKind::IsADirectory => "is a folder, not a file".to_string(),
        _ => format!("{fallback}: {e}"),
    }
}
