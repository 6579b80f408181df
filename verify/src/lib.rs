//! Plain `f64` references of every Regolith core stage, and an analytic scene with known truth.
//!
//! The proptest suites in `tests/` hold `regolith-core` to these references.

pub mod nn_reference;
pub mod reference;
pub mod scene;
