//! The footprint method of the roughness ground truth: a property of the terrain at the wheel's
//! scale, not of a patch grid or of where a point sits on a ripple.
//!
//! For every point with depth, the total-least-squares plane of the points in a window centred on
//! it is fitted, and the point is labelled by [`RoughnessParams::rms_scale`] (default 2) times
//! the RMS of the Equation 3 distances of the window's points to that plane, clamped to 1 mm
//! (classes as the patch method, [`level_of`](super::roughness::level_of)). For the TLS plane
//! that RMS is `sqrt` of the smallest eigenvalue of the window's covariance, so the label needs
//! only the window's moments: no second pass over the points.
//!
//! *Why twice the RMS and not a percentile.* The moments of a rectangle come from summed-area
//! tables in O(1); a percentile needs every distance of the window (O(window area) per pixel,
//! about 10^4 points near the rover). The RMS is also smooth under a one-pixel shift of the
//! window, which keeps the labels of a uniform texture uniform. But the classes are bounds on a
//! point's distance, and the RMS sits well below the distances a wheel meets (a sinusoid of
//! amplitude `A` has RMS `A / sqrt 2`; 10 mm bumps on a 0.3 m grid have an RMS of 2.9 mm, LV0).
//! Twice the RMS is the 95th percentile of normally distributed distances: with it 10 mm bumps
//! are LV1 and 50 mm bumps LV2, as the patch method labels their tops, and a plane stays LV0
//! (its RMS is the depth's quantisation, about 0.3 mm).
//!
//! *Window.* The footprint is a square of side [`RoughnessParams::footprint_m`] on the surface.
//! A first window is the footprint perpendicular to the line of sight: half-sides
//! `round(footprint_m / 2 * f / z)` pixels (`fx` across, `fy` down; `z` the centre's depth),
//! clamped to `1..=max_radius_px`. Ground seen at a grazing angle is foreshortened, so that window
//! spans up to several metres along the track on far ground (a gentle dune's curvature would then
//! count as roughness). The plane of the first window therefore sets a second one: the half-sides
//! are the footprint's half divided by the length on that plane of a one-pixel step (the
//! derivative of the ray-plane intersection), clamped to 1 and to the first window. The label
//! comes from the second window (from the first if the second has too few points or is
//! degenerate). Near the image border a window is shifted inside the image, keeping its size,
//! so border points get a whole footprint (clipped, a footprint of ripples would lose periods
//! and its label a level).
//!
//! *Exact moments.* Points are back-projected as the patch method does and rounded to integer
//! quarter-millimetres (`i64`; rounding error at most 0.125 mm per axis, below the depth's own
//! 1 mm quantisation). The summed-area tables hold the count and the sums of `x, y, z, xx, xy,
//! xz, yy, yz, zz` with wrapping `i64` arithmetic: a window sum is exact whenever it fits in
//! `i64` (wrapping is exact modulo 2^64), which the bounds below guarantee: a window holds at
//! most `511^2 < 2^18` points and a coordinate at most `2^22` units in magnitude, so a product
//! sum is below `2^62`. The centred covariance `n S_ab - S_a S_b` is formed exactly in `i128`
//! before the one conversion to `f64`, so there is no cancellation however far the window is from
//! the camera. Points whose `x` or `y` exceeds `2^22` units (1 km; only fields of view beyond
//! about 172 deg reach it at u16 depths) are treated as no return.
//!
//! *Depth discontinuities are not excluded.* A window straddling a rock's edge and the ground
//! far behind it fits one plane through both, so its centre is LV3 whichever surface it lies on.
//! Excluding points by their depth relative to the centre would make the window's point set
//! depend on the centre, which summed-area tables cannot express (it would cost O(window area)
//! per pixel). The consequence is a halo of at most half a footprint (in pixels at the centre's
//! depth) around rocks, on the near side (where a wheel centred there would touch the rock: the
//! intended hazard) and on the far ground just above a rock's silhouette (not a hazard of that
//! ground, but at its depth the halo is a few pixels). The tests measure it.
//!
//! *Cost and determinism.* One table of `(width + 1) x (height + 1) x 80` bytes (84 MB at
//! 1024x1024) is built once; rows are then labelled in parallel bands of [`BAND_ROWS`] rows,
//! two window queries and two 3x3 eigen-solves per pixel ([`sym3_smallest`]). Every pixel is
//! computed from integer sums and one fixed sequence of `f64` operations, so the result does not
//! depend on the thread count.

use rayon::prelude::*;

use super::roughness::{Intrinsics, RoughnessParams, MIN_ROUGHNESS_MM};

/// Rows per parallel band.
pub const BAND_ROWS: usize = 64;
/// Upper bound of [`RoughnessParams::max_radius_px`] (keeps window sums inside `i64`).
pub const MAX_RADIUS_PX: usize = 255;
/// Coordinate units per millimetre.
const UNITS_PER_MM: f64 = 4.0;
/// Largest coordinate magnitude in units; points beyond are treated as no return.
const MAX_COORD: f64 = (1u64 << 22) as f64;

/// Moments of one point or a sum of points: n, x, y, z, xx, xy, xz, yy, yz, zz.
type Moments = [i64; 10];

fn point_moments(q: [i64; 3]) -> Moments {
    let [x, y, z] = q;
    [1, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z]
}

fn add(a: &Moments, b: &Moments) -> Moments {
    let mut o = [0i64; 10];
    for i in 0..10 {
        o[i] = a[i].wrapping_add(b[i]);
    }
    o
}

fn sub(a: &Moments, b: &Moments) -> Moments {
    let mut o = [0i64; 10];
    for i in 0..10 {
        o[i] = a[i].wrapping_sub(b[i]);
    }
    o
}

/// Summed-area table: entry `(i, j)` sums rows `[0, i)`, columns `[0, j)`.
struct Table {
    stride: usize,
    sums: Vec<Moments>,
}

impl Table {
    fn build(points: &[Option<[i64; 3]>], width: usize, height: usize) -> Table {
        let stride = width + 1;
        let mut sums = vec![[0i64; 10]; (height + 1) * stride];
        for v in 0..height {
            let mut run = [0i64; 10];
            for u in 0..width {
                if let Some(q) = points[v * width + u] {
                    run = add(&run, &point_moments(q));
                }
                let above = sums[v * stride + u + 1];
                sums[(v + 1) * stride + u + 1] = add(&above, &run);
            }
        }
        Table { stride, sums }
    }

    /// Sums over columns `[u0, u1]` and rows `[v0, v1]` (inclusive).
    fn window(&self, u0: usize, u1: usize, v0: usize, v1: usize) -> Moments {
        let (i0, i1) = (v0, v1 + 1);
        let s = |i: usize, j: usize| &self.sums[i * self.stride + j];
        sub(
            &add(s(i1, u1 + 1), s(i0, u0)),
            &add(s(i0, u1 + 1), s(i1, u0)),
        )
    }
}

/// Smallest eigenpair of a symmetric positive semi-definite 3x3 matrix (upper triangle read):
/// `(unit eigenvector of the smallest eigenvalue, [l1, l2, l3] ascending)`.
///
/// The smallest root of the characteristic polynomial by Newton's method from 0: the monic
/// cubic is increasing and concave below its smallest root (which is at most trace / 3), so the
/// iterates rise monotonically to it. The other two roots follow from the trace and the sum of
/// the principal minors; the eigenvector is the largest cross product of two rows of
/// `A - l1 I`. Only `+ - * / sqrt`, so the bits are the same on every IEEE machine. The cyclic
/// Jacobi solver gives the same labels but took two thirds of the frame's time (1.15 s against
/// 0.34 s for a 1024x1024 frame on 2 threads).
pub fn sym3_smallest(m: [[f64; 3]; 3]) -> ([f64; 3], [f64; 3]) {
    let (a, b, c) = (m[0][0], m[1][1], m[2][2]);
    let (d, e, f) = (m[0][1], m[1][2], m[0][2]);
    let tr = a + b + c;
    let c1 = a * b + b * c + a * c - d * d - e * e - f * f;
    let det = a * (b * c - e * e) - d * (d * c - e * f) + f * (d * e - b * f);
    // f(l) = l^3 - tr l^2 + c1 l - det.
    let mut l = 0.0f64;
    if -det < 0.0 {
        for _ in 0..100 {
            let fl = ((l - tr) * l + c1) * l - det;
            let dfl = (3.0 * l - 2.0 * tr) * l + c1;
            if fl >= 0.0 || dfl <= 0.0 {
                break;
            }
            let next = l - fl / dfl;
            if next <= l || next.is_nan() {
                break;
            }
            l = next;
        }
    }
    let s = tr - l;
    let q = c1 - l * s;
    let disc = (s * s - 4.0 * q).max(0.0);
    let l3 = 0.5 * (s + disc.sqrt());
    let l2 = if l3 > 0.0 { (q / l3).max(l) } else { l };
    let r = [[a - l, d, f], [d, b - l, e], [f, e, c - l]];
    let cross = |p: [f64; 3], q: [f64; 3]| {
        [
            p[1] * q[2] - p[2] * q[1],
            p[2] * q[0] - p[0] * q[2],
            p[0] * q[1] - p[1] * q[0],
        ]
    };
    let norm2 = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let mut best = [0.0, 0.0, 1.0];
    let mut best_n = 0.0;
    for v in [cross(r[0], r[1]), cross(r[0], r[2]), cross(r[1], r[2])] {
        let n = norm2(v);
        if n > best_n {
            best_n = n;
            best = v;
        }
    }
    if best_n > 0.0 {
        let n = best_n.sqrt();
        best = [best[0] / n, best[1] / n, best[2] / n];
    }
    (best, [l, l2, l3])
}

/// The TLS plane of a window's moments: `(unit normal, RMS distance in mm)`, `None` when fewer
/// than `min_points` points or degenerate (as the patch method's fit).
fn plane_of(m: &Moments, min_points: usize) -> Option<([f64; 3], f64)> {
    let n = m[0];
    if n < min_points.max(3) as i64 {
        return None;
    }
    let n128 = n as i128;
    let c = |ab: usize, a: usize, b: usize| {
        (n128 * m[ab] as i128 - m[a] as i128 * m[b] as i128) as f64 / (n as f64 * n as f64)
    };
    let cov = [
        [c(4, 1, 1), c(5, 1, 2), c(6, 1, 3)],
        [0.0, c(7, 2, 2), c(8, 2, 3)],
        [0.0, 0.0, c(9, 3, 3)],
    ];
    let (normal, vals) = sym3_smallest(cov);
    if vals[2].is_nan() || vals[2] <= 0.0 || vals[1] <= 1e-6 * vals[2] {
        return None;
    }
    Some((normal, vals[0].max(0.0).sqrt() / UNITS_PER_MM))
}

/// Half-side in pixels of `half_mm` at depth `z_mm` for focal length `f`, clamped to `1..=max`.
fn radius_px(half_mm: f64, f: f64, z_mm: f64, max: usize) -> usize {
    let r = (half_mm * f / z_mm).round();
    if r.is_nan() || r < 1.0 {
        1
    } else if r >= max as f64 {
        max
    } else {
        r as usize
    }
}

/// Length (mm) on the plane of normal `n` of a one-pixel step along image axis `axis` (0 = u,
/// 1 = v) at the pixel whose ray is `ray` (optical z component 1) and depth `z_mm`.
fn step_on_plane_mm(n: [f64; 3], ray: [f64; 3], z_mm: f64, f: f64, axis: usize) -> f64 {
    let nr = n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2];
    if nr.abs() < 1e-9 {
        return f64::INFINITY;
    }
    let s = n[axis] / nr;
    let mut d = [-ray[0] * s, -ray[1] * s, -ray[2] * s];
    d[axis] += 1.0;
    (z_mm / f) * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// The window `[c - r, c + r]` moved inside `[0, len)` keeping its size (clipped where it is
/// larger than the image): a point near the border gets a whole footprint, not half of one.
fn shifted_inside(c: usize, r: usize, len: usize) -> (usize, usize) {
    let side = 2 * r + 1;
    if side >= len {
        return (0, len - 1);
    }
    let lo = c.saturating_sub(r).min(len - side);
    (lo, lo + side - 1)
}

/// Per-pixel roughness (mm, >= 1; NaN = none) of a planar depth map by the footprint method.
/// Panics if `depth_mm.len() != width * height`.
pub fn footprint_roughness_mm(
    depth_mm: &[u16],
    width: usize,
    height: usize,
    k: &Intrinsics,
    p: &RoughnessParams,
) -> Vec<f32> {
    assert_eq!(
        depth_mm.len(),
        width * height,
        "depth size != width * height"
    );
    if width == 0 || height == 0 {
        return Vec::new();
    }
    let max_r = p.max_radius_px.clamp(1, MAX_RADIUS_PX);
    let half_mm = p.footprint_m * 500.0;
    let points: Vec<Option<[i64; 3]>> = depth_mm
        .par_chunks(width)
        .enumerate()
        .flat_map_iter(|(v, row)| {
            row.iter().enumerate().map(move |(u, &z)| {
                if z == 0 {
                    return None;
                }
                let zf = z as f64;
                let x = ((u as f64 - k.cx) * zf / k.fx * UNITS_PER_MM).round();
                let y = ((v as f64 - k.cy) * zf / k.fy * UNITS_PER_MM).round();
                (x.abs() <= MAX_COORD && y.abs() <= MAX_COORD)
                    .then(|| [x as i64, y as i64, z as i64 * UNITS_PER_MM as i64])
            })
        })
        .collect();
    let table = Table::build(&points, width, height);
    let bands: Vec<Vec<f32>> = (0..height.div_ceil(BAND_ROWS))
        .into_par_iter()
        .map(|b| {
            let v0 = b * BAND_ROWS;
            let v1 = (v0 + BAND_ROWS).min(height);
            let radius = |u: usize, v: usize| {
                points[v * width + u].map(|q| {
                    let z = q[2] as f64 / UNITS_PER_MM;
                    (
                        radius_px(half_mm, k.fx, z, max_r),
                        radius_px(half_mm, k.fy, z, max_r),
                    )
                })
            };
            let window = |u: usize, v: usize, rx: usize, ry: usize| {
                let (u0, u1) = shifted_inside(u, rx, width);
                let (w0, w1) = shifted_inside(v, ry, height);
                table.window(u0, u1, w0, w1)
            };
            let mut out = vec![f32::NAN; (v1 - v0) * width];
            for v in v0..v1 {
                for u in 0..width {
                    let Some((rx, ry)) = radius(u, v) else {
                        continue;
                    };
                    let Some((n, rms1)) = plane_of(&window(u, v, rx, ry), p.min_points) else {
                        continue;
                    };
                    let z = depth_mm[v * width + u] as f64;
                    let ray = [(u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0];
                    let rx2 = radius_px(half_mm, 1.0, step_on_plane_mm(n, ray, z, k.fx, 0), rx);
                    let ry2 = radius_px(half_mm, 1.0, step_on_plane_mm(n, ray, z, k.fy, 1), ry);
                    let rms =
                        plane_of(&window(u, v, rx2, ry2), p.min_points).map_or(rms1, |(_, r)| r);
                    out[(v - v0) * width + u] = (p.rms_scale * rms).max(MIN_ROUGHNESS_MM) as f32;
                }
            }
            out
        })
        .collect();
    bands.concat()
}
