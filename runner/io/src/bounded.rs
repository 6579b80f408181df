//! Whole-file reads with a byte cap.
//!
//! The cap is checked against the file's length first (a regular file over the cap is refused
//! without reading it), then enforced while reading (`Read::take`), so a device or pipe that never
//! ends (`/dev/zero`) costs at most `limit + 1` bytes before it is refused.

use crate::error::{FileError, FileErrorKind};
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// `n` bytes in words: "1234 bytes", "3.0 MiB".
pub fn bytes_in_words(n: u64) -> String {
    if n < 1 << 20 {
        format!("{n} bytes")
    } else {
        format!("{:.1} MiB", n as f64 / (1u64 << 20) as f64)
    }
}

/// The error for a file longer than `limit` bytes.
pub fn too_long(path: &Path, what: &str, len: Option<u64>, limit: u64) -> FileError {
    let limit = bytes_in_words(limit);
    let message = match len {
        Some(n) => format!(
            "the {what} is {}, more than the limit of {limit}",
            bytes_in_words(n)
        ),
        None => format!("the {what} does not end within the limit of {limit}"),
    };
    FileError::with_kind(FileErrorKind::TooLarge, path, message)
}

/// Opens `path` for reading, refusing folders and regular files longer than `limit` bytes.
pub fn open_capped(path: &Path, limit: u64, what: &str) -> Result<File, FileError> {
    let file = File::open(path).map_err(|e| FileError::from_read_io(path, &e))?;
    let meta = file
        .metadata()
        .map_err(|e| FileError::from_read_io(path, &e))?;
    if meta.is_dir() {
        return Err(FileError::with_kind(
            FileErrorKind::Read,
            path,
            "is a folder, not a file",
        ));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(too_long(path, what, Some(meta.len()), limit));
    }
    Ok(file)
}

/// Reads all of `path`, at most `limit` bytes; a longer file (or an endless device) is refused.
/// `what` names the expected content in the error ("camera file", "PNG file").
pub fn read_capped(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>, FileError> {
    let file = open_capped(path, limit, what)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| FileError::from_read_io(path, &e))?;
    if bytes.len() as u64 > limit {
        return Err(too_long(path, what, None, limit));
    }
    Ok(bytes)
}
