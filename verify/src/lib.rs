//! Plain `f64` references of every Regolith core stage (the analytic scene with known truth is
//! `regolith_sim::scene`).
//!
//! The proptest suites in `tests/` hold `regolith-core` to these references.

pub mod eigen_oracle;
pub mod nn_reference;
pub mod reference;
