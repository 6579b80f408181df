//! Deterministic integer solver for the eigenvector of the smallest eigenvalue of a
//! symmetric positive semi-definite 3x3 matrix (the normal of a point neighbourhood).
//!
//! Method: the adjugate `adj(C)` has the same eigenvectors as `C` with eigenvalues
//! `l2*l3 >= l1*l3 >= l1*l2` (for `l1 <= l2 <= l3`), so the wanted vector is its dominant
//! one. For an exact plane (`l1 = 0`) `adj(C)` has rank one and any of its columns *is* the
//! normal. Otherwise the column with the largest diagonal is refined by power iteration on
//! `adj(C)`, squaring the matrix after every step (round `k` applies `adj(C)^(2^k)`), so
//! the error shrinks like `(l1/l2)^(2^k)`. Every matrix and vector is renormalised by a
//! shift after each product so that entries stay below `2^30` and products below `2^62`.
//! Iteration stops when two successive vectors agree within `2^-10` rad (the returned one
//! is a full step better than that).
//!
//! Conditioning: the normal is reported only when `l1 <= (15/16) * l2`
//! ([`MAX_RATIO_NUM`]/[`MAX_RATIO_DEN`]); otherwise the smallest eigenvalue is not separated
//! and any direction in a plane would fit the data equally well. The test needs no square
//! root: with `l1` from the Rayleigh quotient, `S = l2 + l3 = tr C - l1` and
//! `P = l2 * l3 = tr adj(C) - l1 * S`, and `l2 >= t` exactly when `t <= S/2` and
//! `t^2 - S t + P >= 0`. Degenerate input (all points equal or collinear: `adj(C) = 0`) is
//! reported as `None` too.
//!
//! Cost: 12 multiplies for the adjugate, 9 per step, 18 per squaring and about 30 for the
//! conditioning test; planar patches converge in one to three rounds.

use crate::fixed::bit_length;

/// Most power-iteration rounds (power `2^MAX_ROUNDS`); enough for `l1/l2 = 15/16`.
pub const MAX_ROUNDS: u32 = 10;
/// Numerator of the largest accepted `l1 / l2`.
pub const MAX_RATIO_NUM: i64 = 15;
/// Denominator of the largest accepted `l1 / l2`.
pub const MAX_RATIO_DEN: i64 = 16;

/// Symmetric 3x3 matrix stored as `[c00, c01, c02, c11, c12, c22]`.
pub type Sym3 = [i64; 6];

/// Bits kept by normalisation: entries below `2^LIMB`.
const LIMB: u32 = 30;

/// Shift amount that brings `max_abs` below `2^limb` (0 if it already is).
#[inline]
fn shift_for(max_abs: u64, limb: u32) -> u32 {
    bit_length(max_abs).saturating_sub(limb)
}

#[inline]
fn max_abs6(m: &Sym3) -> u64 {
    let mut a = 0u64;
    for &x in m {
        a = a.max(x.unsigned_abs());
    }
    a
}

/// Shifts every entry right so the largest magnitude is below `2^limb`.
#[inline]
fn normalise6(m: &mut Sym3, limb: u32) {
    let s = shift_for(max_abs6(m), limb);
    if s > 0 {
        for x in m.iter_mut() {
            *x >>= s;
        }
    }
}

/// Adjugate (matrix of cofactors) of a symmetric matrix with entries below `2^30`.
#[inline]
fn adjugate(c: &Sym3) -> Sym3 {
    let [a, b, cc, d, e, f] = *c;
    [
        d * f - e * e,
        cc * e - b * f,
        b * e - cc * d,
        a * f - cc * cc,
        b * cc - a * e,
        a * d - b * b,
    ]
}

/// `m * m` for symmetric `m` with entries below `2^30` (result below `3 * 2^60`).
#[inline]
fn square(m: &Sym3) -> Sym3 {
    let [a, b, c, d, e, f] = *m;
    [
        a * a + b * b + c * c,
        a * b + b * d + c * e,
        a * c + b * e + c * f,
        b * b + d * d + e * e,
        b * c + d * e + e * f,
        c * c + e * e + f * f,
    ]
}

#[inline]
fn mul_vec(m: &Sym3, v: &[i64; 3]) -> [i64; 3] {
    let [a, b, c, d, e, f] = *m;
    [
        a * v[0] + b * v[1] + c * v[2],
        b * v[0] + d * v[1] + e * v[2],
        c * v[0] + e * v[1] + f * v[2],
    ]
}

/// Scales `v` by a power of two so its largest magnitude lies in `[2^29, 2^30)`.
/// Returns false for the zero vector.
#[inline]
fn normalise_vec(v: &mut [i64; 3]) -> bool {
    let m = v[0]
        .unsigned_abs()
        .max(v[1].unsigned_abs())
        .max(v[2].unsigned_abs());
    if m == 0 {
        return false;
    }
    let bl = bit_length(m);
    if bl > LIMB {
        let s = bl - LIMB;
        for x in v.iter_mut() {
            *x >>= s;
        }
    } else if bl < LIMB {
        let s = LIMB - bl;
        for x in v.iter_mut() {
            *x <<= s;
        }
    }
    true
}

/// Whether the angle between `a` and `b` (both normalised) is below `2^-10` rad (0.056 deg).
#[inline]
fn same_direction(a: &[i64; 3], b: &[i64; 3]) -> bool {
    // 14-bit copies keep the cross product's square sum below 2^60.
    let p = [a[0] >> 16, a[1] >> 16, a[2] >> 16];
    let q = [b[0] >> 16, b[1] >> 16, b[2] >> 16];
    let dot = p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
    if dot <= 0 {
        return false;
    }
    let cx = p[1] * q[2] - p[2] * q[1];
    let cy = p[2] * q[0] - p[0] * q[2];
    let cz = p[0] * q[1] - p[1] * q[0];
    let cross2 = (cx * cx + cy * cy + cz * cz) as u64;
    let pp = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) as u64;
    let qq = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) as u64;
    // sin^2 <= 2^-20  <=>  |p x q|^2 <= |p|^2 |q|^2 / 2^20.
    cross2 <= (pp >> 10) * (qq >> 10)
}

/// Whether `l1 <= (15/16) l2` for the matrix `m` (entries below `2^30`) given the
/// converged eigenvector `v` (normalised) and `tr_adj`, the trace of `adj(m)`. See the
/// module docs for the algebra.
#[inline]
fn well_separated(m: &Sym3, tr_adj: i64, v: &[i64; 3]) -> bool {
    // Work on c = m * 2^k with entries just below 2^28, so that t^2 below fits in i64 and
    // the integer division for l1 keeps about 28 bits.
    let k = 28 - bit_length(max_abs6(m)) as i32;
    let mut c = *m;
    for x in c.iter_mut() {
        *x = if k >= 0 { *x << k } else { *x >> -k };
    }
    // adj scales with the square of the matrix.
    let tr_adj = if k >= 0 {
        tr_adj << (2 * k)
    } else {
        tr_adj >> (-2 * k)
    };
    let w = [v[0] >> 15, v[1] >> 15, v[2] >> 15];
    let cw = mul_vec(&c, &w);
    let num = w[0] * cw[0] + w[1] * cw[1] + w[2] * cw[2];
    let den = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    let tr = c[0] + c[3] + c[5];
    if den <= 0 || tr <= 0 {
        return false;
    }
    // Rounded up, like t below: borderline cases are rejected, not accepted.
    let l1 = (num.max(0) + den - 1) / den;
    // For PSD input 0 <= l1 <= tr < 3 * 2^28; anything else is not a covariance.
    if l1 > tr {
        return false;
    }
    let s = tr - l1;
    let p = tr_adj - l1 * s;
    let t = (l1 * MAX_RATIO_DEN + MAX_RATIO_NUM - 1) / MAX_RATIO_NUM;
    2 * t <= s && t * t - s * t + p >= 0
}

/// Eigenvector of the smallest eigenvalue of the symmetric PSD matrix `c`, as a direction
/// with its largest component in `[2^29, 2^30)` in magnitude (not unit length, sign not
/// oriented). `None` when the matrix is degenerate or its smallest eigenvalue is not
/// separated from the middle one (see the module docs). Any `i64` input is accepted.
pub fn smallest_eigenvector(c: &Sym3) -> Option<[i32; 3]> {
    let mut m = *c;
    normalise6(&mut m, LIMB);
    let mut a = adjugate(&m);
    // Entries of adj(m) are below 2^61, so the trace fits.
    let tr_adj = a[0] + a[3] + a[5];
    normalise6(&mut a, LIMB);
    // Start from the adjugate's column with the largest diagonal (first one on ties).
    let mut k = 0;
    if a[3] > a[0] {
        k = 1;
    }
    if a[5] > [a[0], a[3]][k] {
        k = 2;
    }
    if [a[0], a[3], a[5]][k] <= 0 {
        return None;
    }
    let mut v = match k {
        0 => [a[0], a[1], a[2]],
        1 => [a[1], a[3], a[4]],
        _ => [a[2], a[4], a[5]],
    };
    if !normalise_vec(&mut v) {
        return None;
    }
    let mut round = 0;
    while round < MAX_ROUNDS {
        let mut next = mul_vec(&a, &v);
        if !normalise_vec(&mut next) {
            return None;
        }
        if same_direction(&next, &v) {
            if !well_separated(&m, tr_adj, &next) {
                return None;
            }
            return Some([next[0] as i32, next[1] as i32, next[2] as i32]);
        }
        v = next;
        a = square(&a);
        normalise6(&mut a, LIMB);
        round += 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_z_gives_z_axis() {
        // Points spread in x and y only: covariance diag(a, b, 0).
        let v = smallest_eigenvector(&[1000, 0, 0, 800, 0, 0]).unwrap();
        assert_eq!(v[0], 0);
        assert_eq!(v[1], 0);
        assert!(v[2].unsigned_abs() >= 1 << 29);
    }

    #[test]
    fn degenerate_inputs_are_none() {
        assert_eq!(smallest_eigenvector(&[0; 6]), None);
        // Collinear: rank one.
        assert_eq!(smallest_eigenvector(&[100, 100, 0, 100, 0, 0]), None);
        // Isotropic: every direction fits equally, so no normal.
        assert_eq!(smallest_eigenvector(&[5, 0, 0, 5, 0, 5]), None);
        // Two equal small eigenvalues (a line with noise): no normal.
        assert_eq!(smallest_eigenvector(&[1000, 0, 0, 5, 0, 5]), None);
    }

    #[test]
    fn extreme_entries_do_not_overflow() {
        let big = i64::MAX / 4;
        let _ = smallest_eigenvector(&[big, big, big, big, big, big]);
        let _ = smallest_eigenvector(&[i64::MIN, 0, i64::MAX, -1, 7, i64::MIN]);
    }
}
