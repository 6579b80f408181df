//! The atomic file writer: every output file of the host tools is written through it.
//!
//! The content goes to a temporary file in the target's folder (same file system, so the rename
//! is atomic), is flushed and fsynced, then renamed over the target, and the folder is fsynced so
//! the rename itself is durable. A writer killed at any point leaves either the old file or the new
//! one under the target name, never a truncated one; at worst a `.<name>.tmp-*` file remains.

use crate::error::FileError;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

// `AtomicUsize`: 32-bit PowerPC has no 64-bit atomics.
static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Prefix of temporary files, so that a tool can recognise leftovers of a killed run.
pub const TEMP_PREFIX: &str = ".regolith-tmp-";

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = format!("{TEMP_PREFIX}{}-{n}-{name}", std::process::id());
    match path.parent() {
        Some(dir) => dir.join(tmp),
        None => PathBuf::from(tmp),
    }
}

fn sync_dir(path: &Path) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)?.sync_all()
}

/// Writes `path` atomically with the bytes `fill` produces. `fill` gets a buffered writer on the
/// temporary file; any error (from `fill` or the file system) removes the temporary file, leaves
/// the target untouched and is returned.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<(), FileError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), FileError>,
{
    let tmp = temp_path(path);
    let result = (|| {
        let file = File::create(&tmp).map_err(|e| FileError::from_write_io(path, &e))?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        fill(&mut out)?;
        let file = out
            .into_inner()
            .map_err(|e| FileError::from_write_io(path, e.error()))?;
        file.sync_all()
            .map_err(|e| FileError::from_write_io(path, &e))?;
        drop(file);
        std::fs::rename(&tmp, path).map_err(|e| FileError::from_write_io(path, &e))?;
        sync_dir(path).map_err(|e| FileError::from_write_io(path, &e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic(path, |out| {
        out.write_all(bytes)
            .map_err(|e| FileError::from_write_io(path, &e))
    })
}
