//! Plain `f64` references of every core stage.
//!
//! Each function here restates what a core module documents, in real arithmetic, without
//! sharing any code with the core. The fixed-point configuration values are read back as
//! exact reals (`fx = fx_q16 / 2^16`, `R = rotation_q30 / 2^30`, costs `c / 32768`, angles
//! `a * 2 pi / 2^32`), so the only difference between a reference and the core is the
//! core's integer rounding. The `equivalence_*` suites in `tests/` compare the two.
//!
//! Linear algebra (the normal's eigen-decomposition) uses `nalgebra::SymmetricEigen`.

use core::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use regolith_core::backproject::Point;
use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::downscale::DepthRule;
use regolith_core::fusion::UnknownPolicy;
use regolith_core::grid::{Aggregation, GridConfig};

/// `2^16`.
const Q16: f64 = 65_536.0;
/// `2^30`.
const Q30: f64 = 1_073_741_824.0;
/// `2^32`: binary-angle units per turn.
const TURN: f64 = 4_294_967_296.0;
/// One cost unit: `1.0 = 32768`.
pub const COST_ONE: f64 = 32_768.0;

// ---------------------------------------------------------------------------------------
// Camera and back-projection
// ---------------------------------------------------------------------------------------

/// `(fx, fy, cx, cy)` in pixels, the Q16 values read as exact reals.
pub fn intrinsics_f64(i: &Intrinsics) -> (f64, f64, f64, f64) {
    (
        i.fx_q16 as f64 / Q16,
        i.fy_q16 as f64 / Q16,
        i.cx_q16 as f64 / Q16,
        i.cy_q16 as f64 / Q16,
    )
}

/// The rotation, each Q30 entry read as an exact real.
pub fn rotation_f64(e: &Extrinsics) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for (ro, ri) in r.iter_mut().zip(e.rotation_q30.iter()) {
        for (o, &x) in ro.iter_mut().zip(ri.iter()) {
            *o = x as f64 / Q30;
        }
    }
    r
}

/// `d * R * [(u - cx)/fx, (v - cy)/fy, 1] + t`, millimetres, in `base_link`
/// (`d` planar depth in mm, `(u, v)` the pixel centre).
pub fn backproject_f64(camera: &Camera, u: f64, v: f64, d: f64) -> [f64; 3] {
    let (fx, fy, cx, cy) = intrinsics_f64(&camera.intrinsics);
    let r = rotation_f64(&camera.extrinsics);
    let t = camera.extrinsics.translation_mm;
    let ray = [(u - cx) / fx, (v - cy) / fy, 1.0];
    let mut p = [0.0; 3];
    for i in 0..3 {
        p[i] = d * (r[i][0] * ray[0] + r[i][1] * ray[1] + r[i][2] * ray[2]) + t[i] as f64;
    }
    p
}

/// Round to nearest, ties away from zero (the core's convention).
pub fn round_half_away(x: f64) -> f64 {
    x.round()
}

/// Distance of `x` from the nearest rounding tie (`k + 0.5`).
pub fn distance_to_tie(x: f64) -> f64 {
    (x - (x.floor() + 0.5)).abs()
}

// ---------------------------------------------------------------------------------------
// Normals
// ---------------------------------------------------------------------------------------

/// The valid points of the `(2r+1) x (2r+1)` window centred on `(u, v)` of a row-major
/// `width x height` organised cloud, clipped at the image border (the core's neighbourhood).
pub fn window_points(
    points: &[Point],
    width: usize,
    height: usize,
    u: usize,
    v: usize,
    radius: usize,
) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity((2 * radius + 1) * (2 * radius + 1));
    let (v0, v1) = (v.saturating_sub(radius), (v + radius).min(height - 1));
    let (u0, u1) = (u.saturating_sub(radius), (u + radius).min(width - 1));
    for y in v0..=v1 {
        for x in u0..=u1 {
            let p = &points[y * width + x];
            if p.is_valid() {
                out.push([p.x as f64, p.y as f64, p.z as f64]);
            }
        }
    }
    out
}

/// The reference normal of a neighbourhood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalRef {
    /// Unit eigenvector of the smallest covariance eigenvalue, oriented so that `z >= 0`.
    pub normal: [f64; 3],
    /// Covariance eigenvalues (mm^2, covariance divided by `n`), ascending.
    pub eigenvalues: [f64; 3],
    /// Number of points.
    pub n: usize,
}

/// Eigen-decomposition of a symmetric matrix: `(ascending eigenvalues, unit eigenvector of
/// the smallest)`, via `nalgebra::SymmetricEigen`.
///
/// `SymmetricEigen::new` (nalgebra 0.33) occasionally returns eigenvectors that are not
/// eigenvectors at all: e.g. for the covariance
/// `[[0.2469, 0.0864, 0.0617], [0.0864, 19930.469, -0.0617], [0.0617, -0.0617, 19930.321]]`
/// two of its columns have residuals `|C v - l v|` of about 5199, and for
/// `[[7596623.63, 5987409.44, 2186801.12], [.., 4719079.76, 1723564.88], [.., .., 629503.31]]`
/// the two small eigenvalues are listed against each other's vectors (compare
/// dimforge/nalgebra issue 1109). The reference therefore pairs each vector with its own
/// Rayleigh quotient, checks the residual of the eigenpair it uses and,
/// when it is not at rounding level, retries with `SymmetricEigen::try_new` at a much tighter
/// tolerance, then falls back to the cross product of two rows of `C - l1 I` (exact for an
/// isolated `l1`). It panics rather than return an unverified vector.
pub fn smallest_eigen_f64(m: &Matrix3<f64>) -> ([f64; 3], [f64; 3]) {
    let scale = m.abs().max().max(f64::MIN_POSITIVE);
    let tol = 1e-11 * scale;
    let residual = |v: &Vector3<f64>, l: f64| (m * v - v * l).norm();
    // Pair each column with its own Rayleigh quotient, not with the listed eigenvalue:
    // nalgebra can also list the eigenvalues in a different order than the vectors.
    // Pair each column with its own Rayleigh quotient, not with the listed eigenvalue
    // (nalgebra can also list the eigenvalues against the wrong vectors), and accept the
    // decomposition only when all three pairs are eigenpairs at rounding level.
    let verified = |e: &SymmetricEigen<f64, nalgebra::U3>| -> Option<([f64; 3], Vector3<f64>)> {
        let cols: [Vector3<f64>; 3] = core::array::from_fn(|i| {
            let v: Vector3<f64> = e.eigenvectors.column(i).into_owned();
            v / v.norm()
        });
        let rq: [f64; 3] = core::array::from_fn(|i| cols[i].dot(&(m * cols[i])));
        // A NaN residual fails too.
        let fits = |i: usize| residual(&cols[i], rq[i]) <= tol;
        if !(0..3).all(fits) {
            return None;
        }
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| rq[a].total_cmp(&rq[b]));
        Some(([rq[idx[0]], rq[idx[1]], rq[idx[2]]], cols[idx[0]]))
    };
    let first = SymmetricEigen::new(*m);
    if let Some((l, v)) = verified(&first) {
        return (l, [v[0], v[1], v[2]]);
    }
    if let Some((l, v)) = SymmetricEigen::try_new(*m, 1e-30, 100_000).and_then(|e| verified(&e)) {
        return (l, [v[0], v[1], v[2]]);
    }
    let v: Vector3<f64> = first.eigenvectors.column(0).into_owned();
    FALLBACKS.fetch_add(1, Ordering::Relaxed);
    // The listed eigenvalues (not the Rayleigh quotients of suspect vectors), ascending.
    let mut listed = [
        first.eigenvalues[0],
        first.eigenvalues[1],
        first.eigenvalues[2],
    ];
    listed.sort_by(f64::total_cmp);
    // Not isolated: no direction is better defined than another; callers treat such
    // matrices as badly conditioned and never look at the vector.
    if listed[1] - listed[0] <= 1e-9 * scale {
        return (listed, [v[0], v[1], v[2]]);
    }
    // Rows of C - l1 I span the plane orthogonal to the l1 eigenvector; two passes, the
    // second with l1 refined to the first vector's Rayleigh quotient.
    let mut l1 = listed[0];
    let mut v = Vector3::zeros();
    for _ in 0..2 {
        let a = m - Matrix3::identity() * l1;
        let rows = [
            a.row(0).transpose(),
            a.row(1).transpose(),
            a.row(2).transpose(),
        ];
        let mut best = Vector3::zeros();
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let c = rows[i].cross(&rows[j]);
            if c.norm() > best.norm() {
                best = c;
            }
        }
        v = best / best.norm();
        l1 = v.dot(&(m * v));
    }
    assert!(
        residual(&v, l1) <= 1e3 * tol,
        "reference eigen-solver failed on {m}: eigenvalues {listed:?}"
    );
    ([l1, listed[1], listed[2]], [v[0], v[1], v[2]])
}

static FALLBACKS: AtomicUsize = AtomicUsize::new(0);

/// How many times [`smallest_eigen_f64`] had to replace `SymmetricEigen::new`'s and
/// `try_new`'s eigenvector by the cross-product construction (for test reports).
pub fn eigen_fallbacks() -> usize {
    FALLBACKS.load(Ordering::Relaxed)
}

/// `[c00, c01, c02, c11, c12, c22]` (the core's `Sym3` layout) as an `f64` matrix.
pub fn sym3_to_matrix(c: &[i64; 6]) -> Matrix3<f64> {
    let f = |i: usize| c[i] as f64;
    Matrix3::new(f(0), f(1), f(2), f(1), f(3), f(4), f(2), f(4), f(5))
}

/// Open3D-style normal of a point set: the covariance's smallest eigenvector oriented to +Z
/// (flipped when its z is negative). `None` for an empty set.
pub fn normal_f64(points: &[[f64; 3]]) -> Option<NormalRef> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let mut mean = [0.0; 3];
    for p in points {
        for i in 0..3 {
            mean[i] += p[i];
        }
    }
    for m in mean.iter_mut() {
        *m /= n;
    }
    // Two-pass (centred) covariance: accurate far from the origin.
    let mut c = Matrix3::<f64>::zeros();
    for p in points {
        let d = Vector3::new(p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]);
        c += d * d.transpose();
    }
    c /= n;
    let (l, mut v) = smallest_eigen_f64(&c);
    if v[2] < 0.0 {
        v = [-v[0], -v[1], -v[2]];
    }
    Some(NormalRef {
        normal: v,
        eigenvalues: l,
        n: points.len(),
    })
}

/// Angle in degrees between two directions (any length).
pub fn angle_between_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    // atan2(|a x b|, a.b): accurate for small angles too.
    let cx = a[1] * b[2] - a[2] * b[1];
    let cy = a[2] * b[0] - a[0] * b[2];
    let cz = a[0] * b[1] - a[1] * b[0];
    let cross = (cx * cx + cy * cy + cz * cz).sqrt();
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    cross.atan2(dot).to_degrees()
}

// ---------------------------------------------------------------------------------------
// Slope and Equation 1
// ---------------------------------------------------------------------------------------

/// Slope of a direction in radians: `atan2(hypot(nx, ny), nz)`.
pub fn slope_f64(n: [f64; 3]) -> f64 {
    n[0].hypot(n[1]).atan2(n[2])
}

/// Slope of a direction in degrees.
pub fn slope_deg_f64(n: [f64; 3]) -> f64 {
    slope_f64(n).to_degrees()
}

/// A binary angle (`2^32` per turn) in radians, `a * 2 pi / 2^32`.
///
/// Angles past a half turn are written as `2 pi - (2^32 - a) * 2 pi / 2^32`: the same real
/// number, rounded so that `angle_to_radians(2^32 - t) == 2 pi - angle_to_radians(t)` holds
/// in `f64` too. Equation 1's mirrored boundaries `2 pi - t` and `2 pi - t_soft` then compare
/// exactly as they do in exact arithmetic (with a plain product a 1-ulp difference could put
/// `2^32 - t_soft` on the wrong side of the jump).
pub fn angle_to_radians(a: u32) -> f64 {
    let unit = 2.0 * PI / TURN;
    if a <= 1 << 31 {
        a as f64 * unit
    } else {
        2.0 * PI - (TURN - a as f64) * unit
    }
}

/// The paper's Equation 1, literally, with its five branches (not folded):
///
/// ```text
/// cost(th) = (2/pi) th                      th < t_soft
///          = th / t                         t_soft <= th <= t
///          = 1                              t < th < 2pi - t
///          = 1 - (th - (2pi - t)) / t       2pi - t <= th <= 2pi - t_soft
///          = 1 - (th - 3pi/2) / (pi/2)      2pi - t_soft < th <= 2pi
/// ```
pub fn slope_cost_f64(theta: f64, t_soft: f64, t: f64) -> f64 {
    let two_pi = 2.0 * PI;
    if theta < t_soft {
        (2.0 / PI) * theta
    } else if theta <= t {
        theta / t
    } else if theta < two_pi - t {
        1.0
    } else if theta <= two_pi - t_soft {
        1.0 - (theta - (two_pi - t)) / t
    } else {
        1.0 - (theta - 3.0 * PI / 2.0) / (PI / 2.0)
    }
}

// ---------------------------------------------------------------------------------------
// Grid and fusion
// ---------------------------------------------------------------------------------------

/// The cell of `(x, y)` by the documented real formula `floor((x - x0) / res)`, with the
/// grid's lower-left corner `x0 = -cells_x * res / 2`, `y0 = -cells_y * res / 2`.
pub fn cell_of_f64(config: &GridConfig, p: &Point) -> Option<usize> {
    if !p.is_valid() {
        return None;
    }
    let res = config.resolution_mm as f64;
    let x0 = -(config.cells_x as f64) * res / 2.0;
    let y0 = -(config.cells_y as f64) * res / 2.0;
    let col = ((p.x as f64 - x0) / res).floor();
    let row = ((p.y as f64 - y0) / res).floor();
    if col < 0.0 || row < 0.0 || col >= config.cells_x as f64 || row >= config.cells_y as f64 {
        return None;
    }
    Some(row as usize * config.cells_x as usize + col as usize)
}

/// Reference grid: per cell, over the known costs (`<= 32768`) of the points in it, the mean
/// rounded half up to Q15 ([`Aggregation::Mean`]) or the maximum ([`Aggregation::Max`]), in
/// Q15 units (`32768.0` = 1.0); `None` where no known cost lands.
pub fn grid_reference(config: &GridConfig, points: &[Point], costs: &[u16]) -> Vec<Option<f64>> {
    let n = config.cells_x as usize * config.cells_y as usize;
    let mut sum = vec![0.0f64; n];
    let mut max = vec![f64::NEG_INFINITY; n];
    let mut count = vec![0usize; n];
    for (p, &c) in points.iter().zip(costs.iter()) {
        if c as f64 > COST_ONE {
            continue;
        }
        if let Some(i) = cell_of_f64(config, p) {
            sum[i] += c as f64;
            max[i] = max[i].max(c as f64);
            count[i] += 1;
        }
    }
    (0..n)
        .map(|i| {
            if count[i] == 0 {
                None
            } else {
                Some(match config.aggregation {
                    Aggregation::Mean => (sum[i] / count[i] as f64 + 0.5).floor(),
                    Aggregation::Max => max[i],
                })
            }
        })
        .collect()
}

/// Equation 2 for one cell: `w1 a + w2 b` with costs and weights as reals in `[0, 1]`;
/// `None` is unknown. [`UnknownPolicy::UseKnown`] passes a lone known input through.
pub fn fuse_f64(
    a: Option<f64>,
    b: Option<f64>,
    w1: f64,
    w2: f64,
    policy: UnknownPolicy,
) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(w1 * a + w2 * b),
        (Some(a), None) if policy == UnknownPolicy::UseKnown => Some(a),
        (None, Some(b)) if policy == UnknownPolicy::UseKnown => Some(b),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------
// Downscaling
// ---------------------------------------------------------------------------------------

/// RGB area mean of each `k x k` block per channel, rounded half up.
pub fn downscale_rgb_f64(src: &[u8], width: usize, height: usize, k: usize) -> Vec<u8> {
    let (ow, oh) = (width / k, height / k);
    let mut out = vec![0u8; ow * oh * 3];
    for oy in 0..oh {
        for ox in 0..ow {
            for c in 0..3 {
                let mut s = 0.0;
                for y in oy * k..(oy + 1) * k {
                    for x in ox * k..(ox + 1) * k {
                        s += src[(y * width + x) * 3 + c] as f64;
                    }
                }
                let mean = s / (k * k) as f64;
                out[(oy * ow + ox) * 3 + c] = (mean + 0.5).floor() as u8;
            }
        }
    }
    out
}

/// Depth downscaling by the documented rule: a block is valid when at least `min_valid`
/// (0: more than half, `k^2/2 + 1`) samples are non-zero and their spread satisfies
/// `(max - min) * 1000 <= max_spread_permille * min`; its value is then the mean of the
/// valid samples rounded half up, otherwise 0.
pub fn downscale_depth_f64(
    src: &[u16],
    width: usize,
    height: usize,
    k: usize,
    rule: &DepthRule,
) -> Vec<u16> {
    let (ow, oh) = (width / k, height / k);
    let need = if rule.min_valid == 0 {
        (k * k) / 2 + 1
    } else {
        rule.min_valid as usize
    };
    let mut out = vec![0u16; ow * oh];
    for oy in 0..oh {
        for ox in 0..ow {
            let mut valid = Vec::new();
            for y in oy * k..(oy + 1) * k {
                for x in ox * k..(ox + 1) * k {
                    let d = src[y * width + x];
                    if d != 0 {
                        valid.push(d as f64);
                    }
                }
            }
            if valid.is_empty() || valid.len() < need {
                continue;
            }
            let lo = valid.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = valid.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            if (hi - lo) * 1000.0 > rule.max_spread_permille as f64 * lo {
                continue;
            }
            let mean = valid.iter().sum::<f64>() / valid.len() as f64;
            out[oy * ow + ox] = (mean + 0.5).floor() as u16;
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Appearance cost
// ---------------------------------------------------------------------------------------

/// The paper's appearance cost of one pixel, `1 - r c`, with the reduction `r` and the
/// confidence `c` as reals in `[0, 1]`.
pub fn appearance_cost_f64(r: f64, c: f64) -> f64 {
    1.0 - r * c
}
