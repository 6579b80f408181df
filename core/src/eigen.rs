//! Deterministic integer solver for the eigenvector of the smallest eigenvalue of a
//! symmetric positive semi-definite 3x3 matrix (the normal of a point neighbourhood).
//!
//! Method: the adjugate `A = adj(C)` has the same eigenvectors as `C` with eigenvalues
//! `m1 = l2*l3 >= m2 = l1*l3 >= m3 = l1*l2` (for `l1 <= l2 <= l3`), so the wanted vector is
//! its dominant one, and its eigenvalue gap `m2/m1 = l1/l2` is the one that matters. `A` is
//! computed exactly (in `i64` when the covariance's entries are below `2^30`, else in
//! `i128`), so elongated windows (`l3 >> l2`) lose nothing: only `A` is then rounded to
//! 30 bits, relative to `m1`.
//! For an exact plane (`l1 = 0`) `A` has rank one and its columns *are* the normal.
//! Most neighbourhoods are settled by one power step from `A`'s column with the largest
//! diagonal: when the Rayleigh quotient already shows `l1/l2 <= 1/128` the step is final
//! (error below 0.007 deg, see `clearly_planar`); otherwise a step that moved less than
//! the tolerance is accepted when the conditioning test below shows `l1/l2 <= 1/2` (a
//! single step shrinks the error by `l1/l2` only, so a small move proves a small error
//! only then; the test also rejects a step that landed on another eigenvector). Otherwise `A` is squared repeatedly (`A^(2^k)`, shift-normalised so entries stay below
//! `2^30` and products below `2^62`) and the column with the largest diagonal is taken
//! each round: that column's component along the normal is at least `1/sqrt(3)` of it, so
//! no start can be orthogonal to the answer, and its error shrinks like
//! `sqrt(3) (l1/l2)^(2^k)`. Iteration stops when two successive columns agree within
//! `2^-10` rad (the later one is far better than that).
//!
//! Conditioning: the normal is reported only when `l1 <= (15/16) * l2`
//! ([`MAX_RATIO_NUM`]/[`MAX_RATIO_DEN`]), i.e. `m2 <= (15/16) m1`; otherwise the smallest
//! eigenvalue is not separated and any direction in a plane would fit the data about as
//! well. The test needs no square root: with `m1` from the Rayleigh quotient of `A`,
//! `S = m2 + m3 = tr A - m1` and `P = m2 * m3 = tr adj(A) - m1 * S`, and `m2 <= t` exactly
//! when `t >= S/2` and `t^2 - S t + P >= 0`. If `v` is not the dominant eigenvector its
//! Rayleigh quotient is a smaller eigenvalue, the larger remaining root is `m1 > t`, and the
//! test fails. Degenerate input (all points equal or
//! collinear: `A = 0`) is reported as `None` too.
//!
//! Cost: 12 wide multiplies for the adjugate, 18 per squaring and about 30 for the
//! conditioning test; planar patches converge in one or two rounds.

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

/// OR of the entries' magnitudes: it has the bit length of their largest magnitude (the
/// only thing the callers use), at one instruction per entry instead of a compare and a
/// select.
#[inline]
fn or_abs6(m: &Sym3) -> u64 {
    let [a, b, c, d, e, f] = m.map(|x| x.unsigned_abs());
    (a | b) | (c | d) | (e | f)
}

/// Shifts every entry right so the largest magnitude is below `2^limb`.
#[inline]
fn normalise6(m: &mut Sym3, limb: u32) {
    let s = shift_for(or_abs6(m), limb);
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
    // The OR has the bit length of the largest magnitude.
    let m = v[0].unsigned_abs() | v[1].unsigned_abs() | v[2].unsigned_abs();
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
    let k = 28 - bit_length(or_abs6(a)) as i32;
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
    // r = num * 2^15 / den;  129 r >= 128 tr, i.e. 129 num 2^8 >= tr den (both sides over
    // 2^7), in u64 rather than i128 (a library call on 32-bit CPUs): |w| <= 2^15 and
    // |u| <= 3 * 2^30 give num < 9 * 2^45, so 129 num < 2^57; tr, den < 3 * 2^30 give
    // tr den < 9 * 2^60 < 2^64. When 129 num >= 2^56 the left side is at least 2^64 and
    // the test holds.
    let lhs = 129 * num as u64;
    lhs >= 1 << 56 || lhs << 8 >= tr as u64 * den as u64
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
    let [a00, a01, a02, a11, a12, a22] = *a;
    // Selects in registers (an indexed array went through the stack).
    let (mut d, mut v) = (a00, [a00, a01, a02]);
    if a11 > d {
        (d, v) = (a11, [a01, a11, a12]);
    }
    if a22 > d {
        (d, v) = (a22, [a02, a12, a22]);
    }
    if d <= 0 {
        return None;
    }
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
#[inline]
pub fn smallest_eigenvector(c: &Sym3) -> Option<[i32; 3]> {
    let mut m = *c;
    // Real covariances stay below 2^58; the guard keeps arbitrary input from overflowing.
    let mut top = or_abs6(&m);
    let s = shift_for(top, 62);
    if s > 0 {
        for x in m.iter_mut() {
            *x >>= s;
        }
        top = or_abs6(&m);
    }
    let a0 = if top < 1 << LIMB {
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
    refine(&a0, v0, v1)
}

/// The rest of [`smallest_eigenvector`] when one power step is not clearly final (about
/// 6 % of the pixels of a frame). Out of line so that the common path keeps its values in
/// registers instead of spilling them for this one.
#[cold]
#[inline(never)]
fn refine(a0: &Sym3, v0: [i64; 3], v1: [i64; 3]) -> Option<[i32; 3]> {
    let a0 = *a0;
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
    fn start_column_orthogonal_to_the_normal_still_converges() {
        // Eigenvalues 30 / 42.95 / 105.05; normal (1, 0, 1)/sqrt(2) has no y component,
        // yet the adjugate's largest diagonal is the y one.
        let v = smallest_eigenvector(&[65, 12, -35, 48, -12, 65]).expect("well separated");
        let n = [v[0] as f64, v[1] as f64, v[2] as f64];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let cos = (n[0] + n[2]).abs() / (len * 2f64.sqrt());
        assert!(cos > 0.99999, "{v:?}");
    }

    #[test]
    fn early_agreement_on_the_middle_eigenvector_is_not_final() {
        // l = 516 / 647 / 127004 (l1/l2 = 0.80), normal nearly horizontal: the first
        // columns agree on the middle eigenvector; squaring further must find the normal.
        let c = [
            76_863_076,
            -76_548_276,
            11_868_074,
            77_499_576,
            -11_917_899,
            2_642_456,
        ];
        let v = smallest_eigenvector(&c).expect("l1/l2 = 0.8 is separated");
        let n = [v[0] as f64, v[1] as f64, v[2] as f64];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let want = [0.708_445_8, 0.705_763_3, 0.001_655_6];
        let cos = (n[0] * want[0] + n[1] * want[1] + n[2] * want[2]).abs() / len;
        assert!(cos > 0.9999, "{v:?}");
    }

    #[test]
    fn extreme_entries_do_not_overflow() {
        // The output contract: largest component in [2^29, 2^30).
        let scaled = |v: [i32; 3]| {
            let m = v.iter().map(|x| x.unsigned_abs()).max().unwrap_or(0);
            (1 << 29..1 << 30).contains(&m)
        };
        // Rank one (eigenvalues 3b, 0, 0): the smallest is not separated.
        let big = i64::MAX / 4;
        assert_eq!(smallest_eigenvector(&[big, big, big, big, big, big]), None);
        // Diagonal at the top of the range: the normal is the z axis.
        let v = smallest_eigenvector(&[i64::MAX, 0, 0, i64::MAX, 0, 1 << 40]).unwrap();
        assert_eq!((v[0], v[1]), (0, 0));
        assert!(scaled(v), "{v:?}");
        // Scale invariance: a general covariance and the same one times 2^48 (entries
        // near 2^60) give the same direction.
        let c: Sym3 = [5000, 1000, 200, 4000, 300, 100];
        let small = smallest_eigenvector(&c).unwrap();
        let large = smallest_eigenvector(&c.map(|x| x << 48)).unwrap();
        assert!(scaled(small) && scaled(large));
        let dot: f64 = (0..3).map(|i| small[i] as f64 * large[i] as f64).sum();
        let norm = |v: [i32; 3]| v.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
        let cos = dot.abs() / (norm(small) * norm(large));
        assert!(cos > 0.999_999, "{small:?} vs {large:?}");
        // Not a covariance at all, with i64::MIN entries: an answer, if any, keeps the
        // contract.
        if let Some(v) = smallest_eigenvector(&[i64::MIN, 0, i64::MAX, -1, 7, i64::MIN]) {
            assert!(scaled(v), "{v:?}");
        }
    }
}
