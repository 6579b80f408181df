//! `regolith-quant` library: the std-side tools that produce Regolith flight models.
//!
//! - [`blob_writer`]: graph description, greedy arena planner and blob serialiser.

pub mod blob_writer;
