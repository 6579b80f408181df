//! Host (std) file I/O around `regolith-core`, shared by the `regolith` command, the simulator and
//! `regolith-quant`.
//!
//! * [`error`] holds [`FileError`], one error type naming the file, what is wrong, and its kind;
//! * [`bounded`] holds whole-file reads capped at a byte limit (a device such as `/dev/zero` is refused,
//!   not read until memory runs out);
//! * [`atomic`] holds the atomic writer every output file goes through (temporary file in the same
//!   folder, fsync, rename, fsync the folder), so a killed writer never leaves a truncated file
//!   under the final name;
//! * [`png_io`] holds bounded 8-bit RGB and 16-bit depth PNG readers, RGB and 16-bit grey writers;
//! * [`npy`] holds `.npy` writer and bounded header reader;
//! * [`json`] holds bounded JSON reading and atomic pretty JSON writing;
//! * [`out_dir`] holds the output-folder policy: which files a tool owns, refusal of others
//!   unless `--force`, clearing manifests first, and manifest entries (length, CRC-32);
//! * [`pose`] holds the one host camera type (intrinsics + camera-to-`base_link` transform) and its
//!   conversion to the core's camera;
//! * [`camera_file`] holds the `--camera FILE.json` format.

pub mod atomic;
pub mod bounded;
pub mod camera_file;
pub mod error;
pub mod json;
pub mod npy;
pub mod out_dir;
pub mod png_io;
pub mod pose;
pub mod progress;
pub mod text;

pub use error::{FileError, FileErrorKind};
