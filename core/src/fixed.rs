//! Fixed-point helpers shared by the stages: rounding shifts and divisions, integer square
//! root and a first-quadrant arctangent.
//!
//! Formats used across the core:
//! - `Qn`: a signed or unsigned integer `x` standing for `x / 2^n`.
//! - Points: `i32` millimetres in `base_link` ([`crate::backproject`]).
//! - Rotations: `i32` Q30 (`2^30` = 1.0) ([`crate::camera`]).
//! - Intrinsics: `i32` Q16 pixels ([`crate::camera`]).
//! - Angles: `u32` binary angle, `2^32` units per turn ([`crate::angle`]).
//! - Costs: `u16` Q15, 1.0 = 32768 exactly ([`crate::cost`]).
//!
//! Rounding: unless a function says otherwise, results are rounded to nearest with ties
//! away from zero, so that negative and positive values round symmetrically.

use core::num::NonZeroU64;

use crate::angle::Angle;

/// `x / 2^s` rounded to nearest, ties away from zero. `s` must be in `1..=62`.
#[inline]
pub fn shr_round(x: i64, s: u32) -> i64 {
    let half = 1i64 << (s - 1);
    if x >= 0 {
        (x + half) >> s
    } else {
        -((half - x) >> s)
    }
}

/// `x / 2^s` rounded to nearest, ties towards +infinity (branch-free; for intermediate
/// values where the tie direction does not matter). `s` must be in `1..=62`.
#[inline]
pub fn shr_round_up(x: i64, s: u32) -> i64 {
    (x + (1i64 << (s - 1))) >> s
}

/// `n / d` rounded to nearest, ties away from zero. `|n| + d/2` must not overflow `u64`
/// and the quotient must fit `i64`; callers keep `|n| < 2^62`. The divisor's type proves it
/// positive, so the division can neither fault nor overflow.
#[inline]
pub fn div_round(n: i64, d: NonZeroU64) -> i64 {
    let d = d.get();
    let q = ((n.unsigned_abs() + d / 2) / d) as i64;
    if n >= 0 {
        q
    } else {
        -q
    }
}

/// Floor of the square root of `x` (exact for every `u64`).
///
/// Digit-by-digit method, two bits per step; at most 32 steps, no division.
#[inline]
pub fn isqrt_u64(x: u64) -> u32 {
    if x == 0 {
        return 0;
    }
    // Highest power of four not above x.
    let mut bit = 1u64 << ((63 - x.leading_zeros()) & !1);
    let mut rem = x;
    let mut root = 0u64;
    while bit != 0 {
        if rem >= root + bit {
            rem -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    root as u32
}

/// Seed of `1/sqrt(X)` on `X` in `[1, 4)`, Q30: `c0 + c1 X + c2 X^2` (relative error 5 %,
/// a least-squares fit; three Newton steps take it below 1e-9).
const RSQRT_SEED_Q30: [i64; 3] = [1_373_213_773, -397_309_420, 47_924_531];

/// `sqrt(x)` rounded to a nearby integer: within `0.5 + 2^-28 sqrt(x)` of the real root
/// (not always the nearest integer: use [`isqrt_u64`] where exactness matters).
///
/// Branch-free and division-free: `x` is scaled by an even power of two into
/// `[2^60, 2^62)`, `1/sqrt` is refined by three Newton steps `y <- y (3 - X y^2) / 2` in Q30,
/// and `sqrt(X) = X * y`. About 40 instructions against about 200 for the bit-by-bit root.
#[inline]
pub fn sqrt_approx_u64(x: u64) -> u64 {
    if x == 0 {
        return 0;
    }
    // Even shift s (left when positive) putting the bit length at 61 or 62.
    let mut s = 61 - bit_length(x) as i32;
    s += s & 1;
    let xm = if s >= 0 { x << s } else { x >> -s };
    let big_x = (xm >> 30) as i64; // Q30 in [2^30, 2^32): X in [1, 4)
    let mut y = RSQRT_SEED_Q30[0]
        + ((RSQRT_SEED_Q30[1] * big_x) >> 30)
        + ((((RSQRT_SEED_Q30[2] * big_x) >> 30) * big_x) >> 30);
    let mut i = 0;
    while i < 3 {
        let y2 = (y * y) >> 30;
        let xy2 = (big_x * y2) >> 30;
        y = (y * ((3i64 << 30) - xy2)) >> 31;
        i += 1;
    }
    // xm = X * 2^60, so sqrt(xm) = sqrt(X) * 2^30: the Q30 value of sqrt(X) = X * y.
    let r = ((big_x * y) >> 30) as u64;
    let shift = -(s / 2);
    if shift >= 0 {
        r << shift
    } else {
        // Round rather than truncate: Newton from below leaves r a hair under the root.
        let sh = (-shift) as u32;
        (r + (1 << (sh - 1))) >> sh
    }
}

/// Coefficients of `atan(x) / x = 1 + a2 x^2 + ... + a16 x^16` on `[0, 1]`, Q30, from the
/// classic minimax fit (Abramowitz & Stegun 4.4.49, |error| <= 2e-8 rad).
const ATAN_Q30: [i64; 8] = [
    -357_911_922,
    214_679_118,
    -152_566_896,
    114_420_763,
    -80_841_635,
    46_073_847,
    -17_357_828,
    3_077_586,
];

/// `2 / pi` in Q32: converts Q30 radians to a binary angle (`2^32` per turn).
const TWO_OVER_PI_Q32: i64 = 2_734_261_102;

/// `atan(t)` for `t` in Q30 within `[0, 2^30]`, as a binary angle in `[0, 2^29]`.
#[inline]
fn atan_unit_bam(t: i64) -> u32 {
    let t2 = shr_round_up(t * t, 30);
    let mut p = ATAN_Q30[7];
    let mut i = 7;
    while i > 0 {
        i -= 1;
        p = shr_round_up(p * t2, 30) + ATAN_Q30[i];
    }
    let poly = shr_round_up(p * t2, 30) + (1 << 30); // atan(t)/t in Q30
    let rad_q30 = shr_round_up(poly * t, 30);
    shr_round_up(rad_q30 * TWO_OVER_PI_Q32, 32) as u32
}

/// `atan2(y, x)` for `y, x >= 0` (first quadrant), as an [`Angle`] in `[0, 2^30]`
/// (`2^30` = 90 deg). Inputs must be below `2^32`. `(0, 0)` gives 0.
///
/// Error below 1e-7 rad: one division, octant reduction and an 8-term polynomial.
#[inline]
pub fn atan2_first_quadrant(y: u64, x: u64) -> Angle {
    if y == 0 {
        return Angle(0);
    }
    if x == 0 {
        return Angle::QUARTER;
    }
    // Keep both below 2^32 (ratio_q30's domain).
    let (mut y, mut x) = (y, x);
    while y > (1 << 32) - 1 || x > (1 << 32) - 1 {
        y >>= 1;
        x >>= 1;
    }
    if y <= x {
        Angle(atan_unit_bam(ratio_q30(y, x) as i64))
    } else {
        Angle(Angle::QUARTER.0 - atan_unit_bam(ratio_q30(x, y) as i64))
    }
}

/// `n / d` in Q30 for `0 <= n <= d < 2^32`, `d > 0`, within 8 units (Q30) of the exact
/// quotient, without a division instruction (a 64-bit divide costs tens of cycles and does
/// not pipeline): `d` is scaled into `[2^31, 2^32)`, its reciprocal is refined by three
/// Newton steps `r <- r (2 - X r)` from the linear seed `48/17 - 32/17 X` (relative error
/// 1/17, then 3.5e-3, 1.2e-5, 1.5e-10), and `n` is multiplied by it. A zero `d` gives 0.
#[inline]
pub fn ratio_q30(n: u64, d: u64) -> u64 {
    if d == 0 || d > u32::MAX as u64 {
        return 0;
    }
    if n >= d {
        return 1 << 30;
    }
    let s = d.leading_zeros() - 32;
    let x = d << s; // X = x / 2^32 in [0.5, 1)
    let mut r = 3_031_741_620u64 - x * 8 / 17; // Q30 seed of 1/X
    let mut i = 0;
    while i < 3 {
        let e = (x * r) >> 32; // X r in Q30, near 2^30
        r = (r * ((2u64 << 30).saturating_sub(e))) >> 30;
        i += 1;
    }
    // n / d = (n 2^s / 2^32) / X, so in Q30: (n << s) * r / 2^32.
    ((n << s) * r) >> 32
}

/// Index of the most significant set bit plus one (0 for 0): the bit length of `|x|`.
#[inline]
pub fn bit_length(x: u64) -> u32 {
    64 - x.leading_zeros()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isqrt_exact_on_squares_and_neighbours() {
        for r in [0u64, 1, 2, 3, 255, 65535, 1 << 20, 4_294_967_295] {
            let s = r * r;
            assert_eq!(isqrt_u64(s) as u64, r);
            if s > 0 {
                assert_eq!(isqrt_u64(s - 1) as u64, r - 1);
            }
            if r < 4_294_967_295 {
                assert_eq!(isqrt_u64(s + 2 * r) as u64, r);
            }
        }
        assert_eq!(isqrt_u64(u64::MAX), 4_294_967_295);
    }

    #[test]
    fn sqrt_approx_within_2_pow_minus_28() {
        let mut x = 1u64;
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..20000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            x = state >> (state % 64);
            let exact = isqrt_u64(x) as f64;
            let approx = sqrt_approx_u64(x) as f64;
            let tol = exact * (1.0 / 268_435_456.0) + 1.0;
            assert!(approx * approx <= x as f64 * (1.0 + 1e-7) + 2.0 * approx + 1.0);
            assert!(
                (approx - exact).abs() <= tol,
                "x={x} exact={exact} approx={approx}"
            );
        }
        assert_eq!(sqrt_approx_u64(0), 0);
        for (x, r) in [
            (1u64, 1u64),
            (2, 1),
            (4, 2),
            (16, 4),
            (25, 5),
            (100, 10),
            (99, 10),
        ] {
            assert_eq!(sqrt_approx_u64(x), r, "sqrt({x})");
        }
        assert!(sqrt_approx_u64(x.max(1)) > 0);
        let top = sqrt_approx_u64(u64::MAX) as f64;
        assert!((top - 4_294_967_296.0).abs() < 20.0);
    }

    #[test]
    fn ratio_q30_close_to_exact_division() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        for i in 0..200_000u64 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let d = match i % 3 {
                0 => (state >> 32).max(1),
                1 => (state >> (32 + state % 32)).max(1),
                _ => 1 + i,
            };
            let n = (state & 0xFFFF_FFFF) % (d + 1);
            let exact = (n << 30) / d;
            let got = ratio_q30(n, d);
            assert!(
                got.abs_diff(exact) <= 8,
                "n={n} d={d} exact={exact} got={got}"
            );
        }
        assert_eq!(ratio_q30(5, 5), 1 << 30);
        assert_eq!(ratio_q30(0, 7), 0);
        assert_eq!(ratio_q30(3, 0), 0);
    }

    #[test]
    fn shr_round_ties_away_from_zero() {
        assert_eq!(shr_round(3, 1), 2);
        assert_eq!(shr_round(-3, 1), -2);
        assert_eq!(shr_round(5, 2), 1);
        assert_eq!(shr_round(-5, 2), -1);
    }

    #[test]
    fn div_round_ties_away_from_zero_and_extremes() {
        let d = |x: u64| NonZeroU64::new(x).unwrap();
        assert_eq!(div_round(7, d(2)), 4);
        assert_eq!(div_round(-7, d(2)), -4);
        assert_eq!(div_round(-5, d(3)), -2);
        assert_eq!(div_round(-4, d(3)), -1);
        assert_eq!(div_round(4, d(3)), 1);
        // The most negative input divides without the signed-overflow fault.
        assert_eq!(div_round(i64::MIN, d(2)), -(1i64 << 62));
        assert_eq!(div_round(i64::MIN + 1, d(1)), i64::MIN + 1);
    }

    #[test]
    fn atan2_axes_and_diagonal() {
        assert_eq!(atan2_first_quadrant(0, 5).0, 0);
        assert_eq!(atan2_first_quadrant(5, 0).0, 1 << 30);
        // 45 deg is 2^29 binary units; allow the polynomial's 2e-8 rad.
        let a = atan2_first_quadrant(1000, 1000).0 as i64;
        assert!((a - (1 << 29)).abs() < 20, "{}", a);
    }
}
