//! Library side of the `regolith` command, so that integration tests and benches can reach it.

pub mod frame_input;
pub mod geometry_run;
pub mod options;
pub mod picture;
pub mod report;
