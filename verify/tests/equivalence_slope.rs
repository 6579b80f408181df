//! Slope and Equation 1 against the `f64` references.
//!
//! - `slope_of` within 0.05 deg of `atan2(hypot(nx, ny), nz)` on the same integer vector, for
//!   random directions (whole sphere, axis-aligned, near-vertical, near-horizontal) at every
//!   scale of the normal estimator's output (largest component in `[2^29, 2^30)`) and at any
//!   scale down to a largest component of 2^12 (`slope_small_vectors` covers shorter ones).
//! - `slope_cost` within 1 LSB (1/32768) of the literal five-branch Equation 1 at the same
//!   angle, over the whole `u32` domain including every branch boundary and its neighbours,
//!   for random valid thresholds and the defaults.
//! - Symmetry `cost(th) == cost(2^32 - th)`, monotonicity on `[0, pi]`, the published jump at
//!   `t_soft` (1/3 -> 3/7 with 30/70 deg), threshold validation, UNKNOWN propagation.

use std::cell::RefCell;

use proptest::prelude::*;
mod common;
use common::{direction, run, try_run};
use proptest::test_runner::TestCaseResult;
use regolith_core::angle::Angle;
use regolith_core::cost::Cost;
use regolith_core::error::ConfigError;
use regolith_core::normals::Normal;
use regolith_core::slope::{slope_of, slopes};
use regolith_core::slope_cost::{slope_cost, slope_costs, SlopeCostParams};
use regolith_verify::reference::{angle_to_radians, slope_cost_f64, slope_deg_f64, COST_ONE};

const SLOPE_TOL_DEG: f64 = 0.05;

/// Integer vector with the given direction and largest component `2^e`.
fn scaled(dir: [f64; 3], e: f64) -> [i32; 3] {
    let m = dir.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let s = e.exp2().min((1u64 << 30) as f64 - 1.0) / m;
    [
        (dir[0] * s).round() as i32,
        (dir[1] * s).round() as i32,
        (dir[2] * s).round() as i32,
    ]
}

fn check_slope(v: [i32; 3], max_err: &mut f64) -> TestCaseResult {
    if v == [0; 3] {
        return Ok(());
    }
    let core = slope_of(&Normal { v });
    prop_assert!(core.0 <= Angle::HALF.0, "{:?} -> {:?}", v, core);
    let r = slope_deg_f64([v[0] as f64, v[1] as f64, v[2] as f64]);
    let err = (core.to_degrees() - r).abs();
    *max_err = max_err.max(err);
    prop_assert!(
        err <= SLOPE_TOL_DEG,
        "slope of {:?}: core {} deg, f64 {} deg",
        v,
        core.to_degrees(),
        r
    );
    if v[2] >= 0 {
        prop_assert!(
            core.0 <= Angle::QUARTER.0,
            "oriented normal {:?} -> {:?}",
            v,
            core
        );
    }
    Ok(())
}

#[test]
fn slope_matches_f64() {
    let max_err = RefCell::new(0.0f64);
    let max_err_any = RefCell::new(0.0f64);
    // The estimator's output range: largest component in [2^29, 2^30).
    let r1 = try_run(
        "slope_matches_f64 (normal range)",
        6000,
        (direction(1e-3), 29.0f64..30.0),
        |(d, e)| check_slope(scaled(d, e), &mut max_err.borrow_mut()),
    );
    // Any scale from 2^12 to 2^30.
    let r2 = try_run(
        "slope_matches_f64 (any scale >= 2^12)",
        6000,
        (direction(1e-3), 12.0f64..30.0),
        |(d, e)| check_slope(scaled(d, e), &mut max_err_any.borrow_mut()),
    );
    eprintln!(
        "slope: max error {:.3e} deg for normals in [2^29, 2^30), {:.3e} deg for largest components 2^12..2^30",
        max_err.into_inner(),
        max_err_any.into_inner()
    );
    r1.unwrap();
    r2.unwrap();
}

/// Short vectors (largest component below 2^12): `slope_of` documents "the direction need
/// not be unit length", but the integer `sqrt(nx^2 + ny^2)` is rounded down to an integer,
/// an error of up to 1 unit in the horizontal component: about `1 / |v|` rad.
#[test]
fn slope_small_vectors() {
    let max_err = RefCell::new(0.0f64);
    let r = try_run(
        "slope_small_vectors",
        4000,
        (direction(1e-3), 0.0f64..12.0),
        |(d, e)| check_slope(scaled(d, e), &mut max_err.borrow_mut()),
    );
    eprintln!(
        "slope (largest component 1..2^12): max error {:.3} deg",
        max_err.into_inner()
    );
    r.unwrap();
}

#[test]
fn slope_unknown_and_lengths() {
    assert_eq!(slope_of(&Normal::UNKNOWN), Angle::UNKNOWN);
    let ns = [Normal::UNKNOWN, Normal { v: [0, 0, 1 << 29] }];
    let mut out = [Angle(7); 2];
    slopes(&ns, &mut out).unwrap();
    assert_eq!(out, [Angle::UNKNOWN, Angle(0)]);
    assert!(slopes(&ns, &mut [Angle(0); 3]).is_err());
}

/// Valid thresholds `0 < t_soft < t <= 2^30`, the defaults among them.
fn params() -> impl Strategy<Value = SlopeCostParams> {
    prop_oneof![
        1 => Just(SlopeCostParams::DEFAULT),
        1 => Just(SlopeCostParams::new(Angle(1), Angle(2)).unwrap()),
        1 => Just(SlopeCostParams::new(Angle((1 << 30) - 1), Angle::QUARTER).unwrap()),
        6 => (1u32..1 << 30)
            .prop_flat_map(|ts| (Just(ts), ts + 1..=1 << 30))
            .prop_map(|(ts, t)| SlopeCostParams::new(Angle(ts), Angle(t)).unwrap()),
    ]
}

fn boundary_angles(p: &SlopeCostParams) -> Vec<u32> {
    let ts = p.t_soft().0;
    let t = p.t().0;
    let mut v = vec![
        0u32,
        1,
        1 << 30,
        (1 << 31) - 1,
        1 << 31,
        (1 << 31) + 1,
        3 << 30,
        u32::MAX,
    ];
    for b in [ts, t, ts.wrapping_neg(), t.wrapping_neg()] {
        for d in [-2i64, -1, 0, 1, 2] {
            v.push((b as i64 + d).rem_euclid(1 << 32) as u32);
        }
    }
    v
}

fn check_cost(theta: u32, p: &SlopeCostParams, max_err: &mut f64) -> TestCaseResult {
    let core = slope_cost(Angle(theta), p);
    prop_assert!(core.is_known(), "{:?}", core);
    let r = slope_cost_f64(
        angle_to_radians(theta),
        angle_to_radians(p.t_soft().0),
        angle_to_radians(p.t().0),
    );
    let err = (core.0 as f64 - r * COST_ONE).abs();
    *max_err = max_err.max(err);
    prop_assert!(
        err <= 1.0,
        "cost({}) with t_soft {}, t {}: core {}, Equation 1 {} (x 32768 = {})",
        theta,
        p.t_soft().0,
        p.t().0,
        core.0,
        r,
        r * COST_ONE
    );
    Ok(())
}

#[test]
fn slope_cost_matches_equation_1() {
    let max_err = RefCell::new(0.0f64);
    let theta = prop_oneof![
        4 => any::<u32>(),
        2 => 0u32..=1 << 30,
        1 => (3u32 << 30)..=u32::MAX,
    ];
    let r = try_run(
        "slope_cost_matches_equation_1",
        4000,
        (params(), prop::collection::vec(theta, 16)),
        |(p, thetas)| {
            let mut m = max_err.borrow_mut();
            for th in thetas.into_iter().chain(boundary_angles(&p)) {
                check_cost(th, &p, &mut m)?;
            }
            Ok(())
        },
    );
    eprintln!(
        "slope_cost: max |core - 32768 * Equation 1| = {:.4} LSB",
        max_err.into_inner()
    );
    r.unwrap();
}

#[test]
fn slope_cost_symmetric() {
    run(
        "slope_cost_symmetric",
        4000,
        (params(), prop::collection::vec(1u32..=u32::MAX, 16)),
        |(p, thetas)| {
            for th in thetas
                .into_iter()
                .chain(boundary_angles(&p))
                .filter(|&t| t != 0)
            {
                prop_assert_eq!(
                    slope_cost(Angle(th), &p),
                    slope_cost(Angle(th.wrapping_neg()), &p),
                    "theta {}",
                    th
                );
            }
            Ok(())
        },
    );
}

#[test]
fn slope_cost_monotone_on_half_turn() {
    run(
        "slope_cost_monotone_on_half_turn",
        4000,
        (
            params(),
            prop::collection::vec((0u32..=1 << 31, 0u32..=1 << 31), 16),
        ),
        |(p, pairs)| {
            let mut pairs = pairs;
            let ts = p.t_soft().0;
            let t = p.t().0;
            pairs.extend([
                (ts - 1, ts),
                (ts, ts + 1),
                (t - 1, t),
                (t, t + 1),
                (0, 1 << 31),
            ]);
            for (a, b) in pairs {
                let (a, b) = (a.min(b), a.max(b));
                let (ca, cb) = (slope_cost(Angle(a), &p), slope_cost(Angle(b), &p));
                prop_assert!(ca <= cb, "cost({}) = {} > cost({}) = {}", a, ca.0, b, cb.0);
            }
            Ok(())
        },
    );
}

#[test]
fn slope_cost_published_jump() {
    let p = SlopeCostParams::DEFAULT;
    assert_eq!(SlopeCostParams::from_degrees(30.0, 70.0).unwrap(), p);
    let below = slope_cost(Angle(p.t_soft().0 - 1), &p).0 as f64;
    let at = slope_cost(p.t_soft(), &p).0 as f64;
    assert!(
        (below - COST_ONE / 3.0).abs() <= 1.0,
        "just below 30 deg: {}",
        below
    );
    assert!(
        (at - COST_ONE * 3.0 / 7.0).abs() <= 1.0,
        "at 30 deg: {}",
        at
    );
    assert_eq!(slope_cost(p.t(), &p), Cost::ONE);
    assert_eq!(slope_cost(Angle(0), &p), Cost::ZERO);
    assert_eq!(slope_cost(Angle::QUARTER, &p), Cost::ONE);
    assert_eq!(slope_cost(Angle::HALF, &p), Cost::ONE);
    eprintln!(
        "published jump: cost just below 30 deg = {} ({:.6}), at 30 deg = {} ({:.6})",
        below,
        below / COST_ONE,
        at,
        at / COST_ONE
    );
}

#[test]
fn slope_cost_thresholds_validated() {
    run(
        "slope_cost_thresholds_validated",
        4000,
        (any::<u32>(), any::<u32>()),
        |(ts, t)| {
            let valid = ts > 0 && ts < t && t <= 1 << 30;
            match SlopeCostParams::new(Angle(ts), Angle(t)) {
                Ok(p) => {
                    prop_assert!(valid, "accepted t_soft {} t {}", ts, t);
                    prop_assert_eq!((p.t_soft().0, p.t().0), (ts, t));
                }
                Err(e) => {
                    prop_assert!(!valid, "rejected t_soft {} t {}", ts, t);
                    let deg = |a: u32| a as f64 * 360.0 / 4_294_967_296.0;
                    match e {
                        ConfigError::SlopeThresholds { t_soft_deg, t_deg } => {
                            prop_assert_eq!((t_soft_deg.get(), t_deg.get()), (deg(ts), deg(t)));
                        }
                        other => prop_assert!(false, "wrong error {:?}", other),
                    }
                    // The message names both values and the rule.
                    let msg = e.to_string();
                    prop_assert!(msg.contains("0 < t_soft < t <= 90 deg"), "{}", msg);
                }
            }
            Ok(())
        },
    );
    for (a, b) in [
        (0.0, 70.0),
        (70.0, 30.0),
        (30.0, 30.0),
        (30.0, 90.5),
        (f64::NAN, 70.0),
    ] {
        assert!(SlopeCostParams::from_degrees(a, b).is_err(), "{a} {b}");
    }
    assert!(SlopeCostParams::from_degrees(30.0, 90.0).is_ok());
}

#[test]
fn slope_costs_unknown_and_lengths() {
    let p = SlopeCostParams::DEFAULT;
    let mut out = [Cost(1); 3];
    slope_costs(&[Angle::UNKNOWN, Angle(0), Angle::HALF], &p, &mut out).unwrap();
    assert_eq!(out, [Cost::UNKNOWN, Cost::ZERO, Cost::ONE]);
    assert!(slope_costs(&[Angle(0)], &p, &mut out).is_err());
}
