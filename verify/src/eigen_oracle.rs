//! The eigen-solver of `regolith_core::eigen` as it was before its instruction-count pass
//! (branch `geomspeed`, 2026-12-20), kept verbatim as the oracle: the core's solver must
//! give the same bits on every input (tests/eigen_oracle.rs). Integer code, not an `f64`
//! reference; the float reference is `nalgebra`'s symmetric eigen in the equivalence suites.

use regolith_core::fixed::bit_length;

/// Most power-iteration rounds (power `2^MAX_ROUNDS`); enough for `l1/l2 = 15/16`.
const MAX_ROUNDS: u32 = 10;
/// Numerator of the largest accepted `l1 / l2`.
const MAX_RATIO_NUM: i64 = 15;
/// Denominator of the largest accepted `l1 / l2`.
const MAX_RATIO_DEN: i64 = 16;

/// Symmetric 3x3 matrix stored as `[c00, c01, c02, c11, c12, c22]`.
type Sym3 = [i64; 6];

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
        // Shift magnitudes (rounding towards zero) so that a negative component cannot
        // round down to -2^30.
        let s = bl - LIMB;
        for x in v.iter_mut() {
            let q = (x.unsigned_abs() >> s) as i64;
            *x = if *x < 0 { -q } else { q };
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

/// Whether `m2 <= (ratio_num/ratio_den) m1` for the adjugate `a` (entries below `2^30`) given its
/// converged dominant eigenvector `v` (normalised). See the module docs for the algebra.
#[inline]
fn separated_by(a: &Sym3, v: &[i64; 3], ratio_num: i64, ratio_den: i64) -> bool {
    // Work on b = a * 2^k with entries just below 2^28, so that t^2 below fits in i64 and
    // the integer division for m1 keeps about 28 bits.
    let k = 28 - bit_length(max_abs6(a)) as i32;
    let b = a.map(|x| if k >= 0 { x << k } else { x >> -k });
    let w = [v[0] >> 15, v[1] >> 15, v[2] >> 15];
    let bw = mul_vec(&b, &w);
    let num = w[0] * bw[0] + w[1] * bw[1] + w[2] * bw[2];
    let den = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    let tr = b[0] + b[3] + b[5];
    if den <= 0 || tr <= 0 {
        return false;
    }
    // Rounded down, like t below: borderline cases are rejected, not accepted.
    let m1 = num.max(0) / den;
    // For PSD input 0 <= m1 <= tr < 3 * 2^28 (up to the rounding of b and w, which can
    // put a rank-one m1 a unit above tr); far above it is not an adjugate of a covariance.
    if m1 > tr + (tr >> 10) + 2 {
        return false;
    }
    let m1 = m1.min(tr);
    let s = tr - m1;
    // tr adj(b): the sum of the principal 2x2 minors (each below 2^57).
    let tr_adj = b[0] * b[3] - b[1] * b[1] + b[0] * b[5] - b[2] * b[2] + b[3] * b[5] - b[4] * b[4];
    let p = tr_adj - m1 * s;
    let t = m1 * ratio_num / ratio_den;
    2 * t >= s && t * t - s * t + p >= 0
}

/// Whether one power step `raw = A v0` from the dominant column `v0` is already final:
/// true when the Rayleigh quotient `r = v0.A.v0 / v0.v0` satisfies `129 r >= 128 tr A`.
/// As `r <= m1`, that gives `m2 + m3 = tr A - m1 <= m1 / 128`, so `l1/l2 <= 1/128`; then
/// the dominant column's error is `tan(t0) <= 2 (l1/l2)` and one step leaves
/// `tan(t1) <= 2 (l1/l2)^2 <= 2^-13` rad (0.007 deg). No convergence test is needed.
#[inline]
fn clearly_planar(a: &Sym3, v0: &[i64; 3], raw: &[i64; 3]) -> bool {
    // v0 < 2^30 and raw < 3 * 2^60: 15- and 30-bit copies keep the dots in i64.
    let w = [v0[0] >> 15, v0[1] >> 15, v0[2] >> 15];
    let u = [raw[0] >> 30, raw[1] >> 30, raw[2] >> 30];
    let num = w[0] * u[0] + w[1] * u[1] + w[2] * u[2]; // ~ v0.A.v0 / 2^45
    let den = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]; // ~ v0.v0 / 2^30
    let tr = a[0] + a[3] + a[5];
    if num <= 0 || den <= 0 || tr <= 0 {
        return false;
    }
    // r = num * 2^15 / den;  129 r >= 128 tr.
    129 * ((num as i128) << 15) >= 128 * tr as i128 * den as i128
}

/// Adjugate in `i128` of a symmetric matrix with entries below `2^62` (exact).
#[inline]
fn adjugate_wide(c: &Sym3) -> [i128; 6] {
    let [a, b, cc, d, e, f] = c.map(|x| x as i128);
    [
        d * f - e * e,
        cc * e - b * f,
        b * e - cc * d,
        a * f - cc * cc,
        b * cc - a * e,
        a * d - b * b,
    ]
}

/// Shifts a wide matrix right so its largest magnitude is below `2^LIMB`.
#[inline]
fn narrow(m: &[i128; 6]) -> Sym3 {
    let mut top = 0u128;
    for &x in m {
        top = top.max(x.unsigned_abs());
    }
    let bits = 128 - top.leading_zeros();
    let s = bits.saturating_sub(LIMB);
    m.map(|x| (x >> s) as i64)
}

/// The column with the largest diagonal (first on ties), normalised; `None` when no
/// diagonal entry is positive.
#[inline]
fn dominant_column(a: &Sym3) -> Option<[i64; 3]> {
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
    if normalise_vec(&mut v) {
        Some(v)
    } else {
        None
    }
}

/// Eigenvector of the smallest eigenvalue of the symmetric PSD matrix `c`, as a direction
/// with its largest component in `[2^29, 2^30)` in magnitude (not unit length, sign not
/// oriented). `None` when the matrix is degenerate or its smallest eigenvalue is not
/// separated from the middle one (see the module docs). Any `i64` input is accepted.
pub fn smallest_eigenvector_oracle(c: &Sym3) -> Option<[i32; 3]> {
    let mut m = *c;
    // Real covariances stay below 2^58; the guard keeps arbitrary input from overflowing.
    normalise6(&mut m, 62);
    let a0 = if max_abs6(&m) < 1 << LIMB {
        // Small entries: the i64 adjugate is exact (products below 2^60).
        let mut a = adjugate(&m);
        normalise6(&mut a, LIMB);
        a
    } else {
        narrow(&adjugate_wide(&m))
    };
    let v0 = dominant_column(&a0)?;
    let raw = mul_vec(&a0, &v0);
    let mut v1 = raw;
    if !normalise_vec(&mut v1) {
        return None;
    }
    if clearly_planar(&a0, &v0, &raw) {
        return Some([v1[0] as i32, v1[1] as i32, v1[2] as i32]);
    }
    // One power step that moved less than the tolerance. A step shrinks the error by
    // l1/l2 only, so a small move proves a small error only when l1/l2 is well below 1:
    // require l1/l2 <= 1/2 here (error <= the move). The test also rejects a v0 that sits
    // on another eigenvector (its Rayleigh quotient is then not the largest eigenvalue).
    if same_direction(&v1, &v0) && separated_by(&a0, &v1, 1, 2) {
        return Some([v1[0] as i32, v1[1] as i32, v1[2] as i32]);
    }
    // Robust path: columns of A^(2^k), which cannot stay orthogonal to the answer.
    let mut a = a0;
    let mut v = v0;
    let mut round = 0;
    while round < MAX_ROUNDS {
        a = square(&a);
        normalise6(&mut a, LIMB);
        let next = dominant_column(&a)?;
        // Two columns can agree on the middle eigenvector while (m2/m1)^(2^k) is still
        // above 1/3 (the largest diagonal then belongs to it); the separation test tells,
        // and further squaring moves the largest diagonal to the normal's column.
        if same_direction(&next, &v) && separated_by(&a0, &next, MAX_RATIO_NUM, MAX_RATIO_DEN) {
            return Some([next[0] as i32, next[1] as i32, next[2] as i32]);
        }
        v = next;
        round += 1;
    }
    None
}
