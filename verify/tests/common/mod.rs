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

/// A buffer length: the right one, off by a little, or random small (robustness suites).
#[derive(Debug, Clone, Copy)]
pub enum Len {
    Right,
    Plus(usize),
    Minus(usize),
    Small(usize),
}

/// Mostly right (`right_weight` to 1 each), off by `1..max_delta`, or small in `0..small_max`.
pub fn len_strategy(
    right_weight: u32,
    max_delta: usize,
    small_max: usize,
) -> impl Strategy<Value = Len> {
    prop_oneof![
        right_weight => Just(Len::Right),
        1 => (1usize..max_delta).prop_map(Len::Plus),
        1 => (1usize..max_delta).prop_map(Len::Minus),
        1 => (0usize..small_max).prop_map(Len::Small),
    ]
}

/// The length to allocate for a buffer whose right length is `right` (`None`: not
/// representable) and which may hold at most `cap` elements: the right one or a deliberate
/// error; when too large, `wrapped` (what wrapping arithmetic gives) if given and small,
/// else a small wrong one.
pub fn pick_len(l: Len, right: Option<usize>, wrapped: Option<usize>, cap: usize) -> usize {
    let small_wrong = |s: usize| if Some(s) == right { s + 1 } else { s };
    match (l, right) {
        (Len::Right, Some(r)) if r <= cap => r,
        (Len::Plus(d), Some(r)) if r <= cap => r + d,
        (Len::Minus(d), Some(r)) if r <= cap && r >= d => r - d,
        (Len::Small(s), _) => small_wrong(s),
        _ => match wrapped {
            Some(w) if w <= cap => w,
            _ => small_wrong(3),
        },
    }
}
