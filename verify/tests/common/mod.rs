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

/// `v / |v|`.
pub fn normalise(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Unit directions: the whole sphere, the six axes, diagonals (45 deg slopes and
/// (1, 1, 1)-type directions), near-vertical ones (flat ground) and near-horizontal ones
/// (walls), the last two within `near` of the axis or the plane.
pub fn direction(near: f64) -> impl Strategy<Value = [f64; 3]> {
    prop_oneof![
        5 => prop::array::uniform3(-1.0f64..1.0)
            .prop_filter("not too short", |v| v.iter().map(|x| x * x).sum::<f64>() > 1e-2)
            .prop_map(normalise),
        2 => (0usize..6).prop_map(|i| {
            let mut v = [0.0; 3];
            v[i % 3] = if i < 3 { 1.0 } else { -1.0 };
            v
        }),
        1 => (0usize..12).prop_map(|i| {
            let s = |b: usize| if i >> b & 1 == 1 { -1.0 } else { 1.0 };
            if i < 8 { normalise([s(0), s(1), s(2)]) } else { normalise([s(0), 0.0, s(1)]) }
        }),
        1 => (-near..near, -near..near, prop::bool::ANY)
            .prop_map(|(x, y, up)| normalise([x, y, if up { 1.0 } else { -1.0 }])),
        1 => (0.0f64..std::f64::consts::TAU, -near..near)
            .prop_map(|(a, z)| normalise([a.cos(), a.sin(), z])),
    ]
}
