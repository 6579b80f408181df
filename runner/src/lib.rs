//! Library side of the `regolith` command, so that integration tests and benches can reach it.

pub mod camera_file;
pub mod frame_input;
pub mod geometry_run;
pub mod image_io;
pub mod npy;
pub mod options;
pub mod picture;
pub mod report;
pub mod sim;
