//! JSON files: bounded reading, atomic pretty writing.

use crate::atomic::write_bytes_atomic;
use crate::bounded::read_capped;
use crate::error::{FileError, FileErrorKind};
use serde_json::Value;
use std::path::Path;

/// Largest JSON file read by default (camera files and manifests are a few kB).
pub const DEFAULT_JSON_LIMIT_BYTES: u64 = 16 << 20;

/// Reads `path` (at most `limit` bytes) as UTF-8 text; `what` names the content in errors.
pub fn read_text_capped(path: &Path, limit: u64, what: &str) -> Result<String, FileError> {
    let bytes = read_capped(path, limit, what)?;
    String::from_utf8(bytes).map_err(|_| {
        FileError::new(
            path,
            format!("not a text file (not valid UTF-8), expected {what}"),
        )
    })
}

/// Reads and parses a JSON file of at most `limit` bytes.
pub fn read_json(path: &Path, limit: u64) -> Result<Value, FileError> {
    let text = read_text_capped(path, limit, "JSON file")?;
    serde_json::from_str(&text).map_err(|e| FileError::new(path, format!("not valid JSON: {e}")))
}

/// Pretty JSON text of `v`, ending with a newline.
pub fn pretty(v: &Value) -> String {
    // A `Value` holds only finite numbers and string keys, which always serialise.
    let mut s = serde_json::to_string_pretty(v).unwrap_or_else(|_| "null".to_string());
    s.push('\n');
    s
}

/// Writes `v` as pretty JSON to `path` through the atomic writer.
pub fn write_json(path: &Path, v: &Value) -> Result<(), FileError> {
    if !v.is_object() && !v.is_array() {
        return Err(FileError::with_kind(
            FileErrorKind::Invalid,
            path,
            "refusing to write a JSON file that is not an object or array",
        ));
    }
    write_bytes_atomic(path, pretty(v).as_bytes())
}
