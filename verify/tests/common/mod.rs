//! Shared harness of the equivalence suites: case counts and a proptest runner without
//! failure persistence (each run draws fresh cases; failures print the minimal input).

#![allow(dead_code)]

use proptest::prelude::*;
use proptest::test_runner::{TestCaseResult, TestRunner};

/// Release: the full count; debug builds (the overflow-checking pass): a tenth, at least 50.
pub fn cases(n: u32) -> u32 {
    if cfg!(debug_assertions) {
        (n / 10).max(50)
    } else {
        n
    }
}

/// Runs a property over `n` cases; returns the failure (with proptest's minimal input) so
/// that the caller can print statistics before panicking.
pub fn try_run<S: Strategy>(
    name: &str,
    n: u32,
    s: S,
    f: impl Fn(S::Value) -> TestCaseResult,
) -> Result<(), String> {
    let config = ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(cases(n))
    };
    TestRunner::new(config)
        .run(&s, f)
        .map_err(|e| format!("{name}: {e}"))
}

/// [`try_run`], panicking on failure.
pub fn run<S: Strategy>(name: &str, n: u32, s: S, f: impl Fn(S::Value) -> TestCaseResult) {
    if let Err(e) = try_run(name, n, s, f) {
        panic!("{e}");
    }
}
