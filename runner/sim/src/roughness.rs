//! Roughness ground truth from a planar depth map (paper Section 3.2.1, Equation 3).
//!
//! Two methods share the point cloud, Equation 3 and the classes ([`level_of`]):
//! [`Method::Footprint`] (the default, in [`super::roughness_footprint`]) labels each point by
//! the spread of a wheel-sized footprint around it about its plane; [`Method::Patch`], below,
//! is the paper's, which labels each point by its own distance to its image patch's plane.
//!
//! The paper derives per-pixel roughness labels for its synthetic set from the rendered depth in
//! four steps; this module implements each of them, std only (plus `rayon` for the per-patch
//! loop), deterministic and independent of the thread count:
//!
//! 1. **Point cloud.** Every pixel `(u, v)` with depth `z > 0` (u16 millimetres, planar depth
//!    along the optical axis as in REP-118; `0` = no return) is back-projected with the pinhole
//!    model, pixel centres at integer coordinates, optical frame x right, y down, z forward:
//!    `x = (u - cx) z / fx`, `y = (v - cy) z / fy`. Points are kept in millimetres, `f64`, so that
//!    Equation 3 directly yields millimetres. (The paper also feeds the RGB into Open3D's RGBD
//!    cloud; colour plays no part in the geometry, so it is not needed here.)
//!
//! 2. **Patches whose size grows for closer areas.** A patch spans roughly a fixed metric
//!    footprint [`RoughnessParams::patch_m`] at its depth: the side in pixels is
//!    `clamp(round(patch_m * f / z), min_patch_px, max_patch_px)` with `z` the patch's depth in
//!    metres and `f = fy` for the height, `fx` for the width (so the footprint is metric in both
//!    directions also for non-square pixels). The footprint is measured perpendicular to the line
//!    of sight; on ground seen at a grazing angle the along-track extent on the ground is longer by
//!    `1 / sin(grazing)`, as for any image-space patch.
//!
//!    *Default footprint 1.0 m (two 0.5 m wheel diameters).* Roughness is the deviation from the
//!    patch's plane, so the footprint decides what counts as roughness: a patch lying entirely on a
//!    rock's face fits the face and sees only its curvature. Measured on the test scenes
//!    (512 x 512, 90 deg, mast 1.8 m, tilt 30 deg; share of LV3 among rock pixels at least 0.2 m
//!    high), 300 mm hemispherical rocks (0.6 m wide) are 12 % LV3 at 0.5 m, 48 % at 0.75 m, 61 %
//!    at 1.0 m, 85 % at 1.25 m, 89 % at 1.5 m; 0.4 m wide 300 mm rocks 35 / 62 / 77 / 94 / 94 %.
//!    Small relief is insensitive (10 mm bumps: tops LV1, 50 mm: tops LV2 at every footprint from
//!    0.5 to 2 m). Larger footprints, however, turn gentle terrain curvature into roughness (a
//!    plane cannot follow it; the sagitta over a chord `c` is `kappa c^2 / 8`) and lift the ground
//!    next to rocks, so 1.0 m is the compromise: big rocks (the simulator's 0.3 m) mostly LV3,
//!    undulating ground of curvature below ~0.02 /m still LV0 (sagitta 2.5 mm).
//!
//!    *Tiling: row-wise greedy bands, see [`tile_patches`].* The image is cut from the top into
//!    horizontal bands; a band's height is the side for the median valid depth inside the band
//!    (a fixed-point iteration, because the band's depth depends on its height); each band is then
//!    cut from the left into patches whose width is the side for the median valid depth inside the
//!    patch. Bands fit a mast camera well: for level ground and no roll the planar depth is
//!    constant along image rows, so a band's patches share a depth and the per-patch width handles
//!    lateral changes (a crater wall, a rock). A remainder at the right or bottom border narrower
//!    than `max(min_patch_px, side / 2)` is merged into the last patch/band, so border patches are
//!    between about 1/2 and 3/2 of their side (and may exceed `max_patch_px` by that much). A band or patch without any valid depth uses `min_patch_px` (sky rows
//!    stay thin, so ground just below the horizon is not swallowed by a sky-sized band). The
//!    median is taken over a regular sub-sample of the rectangle (32 to 63 samples per axis);
//!    it is robust to a rock covering part of a patch. The tiling is sequential arithmetic on the
//!    depth (medians of integers, one f64 division and rounding), so it is deterministic.
//!
//!    *Plane fit.* Each patch's plane is the total-least-squares plane of its valid points (PCA):
//!    the normal is the eigenvector of the smallest eigenvalue of the points' covariance about
//!    their centroid (two-pass, centred, `f64`), found by the cyclic Jacobi solver [`sym3_eigen`];
//!    `d = -n . centroid`. A patch gets no plane (all its pixels `LEVEL_NONE` = 255, roughness
//!    NaN) when it has fewer than [`RoughnessParams::min_points`] valid points or when its points
//!    are degenerate (collinear: second eigenvalue below `1e-6` of the largest, i.e. the point
//!    set's second extent is below 1/1000 of its first, as for a patch holding a single row of
//!    ground under the horizon).
//!
//!    *Depth discontinuities* are not treated specially, as in the paper: a patch holding ground
//!    and a rock fits one plane through both; the rock's points then lie far from it (LV3, the
//!    intended outcome for a hazard) and the ground next to the rock is also lifted by the tilted
//!    plane (often LV1/LV2 around big rocks). The optional [`RoughnessParams::inlier_refit_mm`]
//!    refits each plane once on the points closer than the given distance to the first plane
//!    (e.g. 100 mm: the ground only), which keeps the rock at LV3 and gives the ground around it
//!    its own roughness; it is off by default to stay with the paper's plain fit.
//!
//! 3. **Per-point roughness, Equation 3:** `r_i = |-d - a x_i - b y_i - c z_i| / sqrt(a^2 + b^2 +
//!    c^2)`, the point-to-plane distance, in mm; values below 1 mm are clamped to 1 mm (the paper's
//!    "imposing every lower roughness value to be equal to 1 mm"). Values above 1 mm are kept
//!    continuous (not rounded to whole mm); classes use the value as stored in
//!    [`RoughnessMap::roughness_mm`] (`f32`), so the map and the labels always agree.
//!
//! 4. **Classes** ([`level_of`]): LV0 = [1, 4) mm, LV1 = [4, `lv1_lv2_mm`) mm, LV2 =
//!    [`lv1_lv2_mm`, 100) mm, LV3 >= 100 mm, 255 = no return / no plane. The paper fixes LV0
//!    (1-4 mm) and LV3 (10 cm and above, "most likely belonging to an obstacle") but not the
//!    LV1/LV2 bound; the default 20 mm is near the geometric middle of 4 and 100 mm (20 = sqrt(400)
//!    against sqrt(4 * 100) = 20) and about the grain/pebble size at which wheel bumps and sinkage
//!    start to matter for a Curiosity-class rover with 0.5 m wheels (4 % of the wheel diameter).
//!
//! The paper computes the labels at render resolution and the dataset downscales them by
//! majority; that downscale is not here (the renderer's `downscale_labels_majority` does it).

use rayon::prelude::*;

/// Label for "no return / too few points / no plane".
pub const LEVEL_NONE: u8 = 255;
/// Lower bound of LV1 in mm (LV0 = [1, 4) mm).
pub const LV0_LV1_MM: f64 = 4.0;
/// Lower bound of LV3 in mm (LV3 >= 100 mm).
pub const LV2_LV3_MM: f64 = 100.0;
/// Roughness values below this are clamped to it (mm).
pub const MIN_ROUGHNESS_MM: f64 = 1.0;

/// Pinhole intrinsics in pixels; pixel centres at integer coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// How the per-point roughness is derived (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// A total-least-squares plane over a metric footprint centred on each point; the point is
    /// labelled by twice the RMS distance of the footprint's points to that plane (the default).
    Footprint,
    /// The paper's method: one plane per image patch, each point labelled by its own distance.
    Patch,
}

impl Method {
    /// The name used on the command line and in the dataset records.
    pub fn name(self) -> &'static str {
        match self {
            Method::Footprint => "footprint",
            Method::Patch => "patch",
        }
    }

    /// The method of a name given by [`Method::name`].
    pub fn from_name(s: &str) -> Option<Method> {
        match s {
            "footprint" => Some(Method::Footprint),
            "patch" => Some(Method::Patch),
            _ => None,
        }
    }
}

/// Parameters of the roughness ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughnessParams {
    /// Which method labels the points (default [`Method::Footprint`]).
    pub method: Method,
    /// Footprint method: side of the square footprint on the surface, metres (default 0.4 m,
    /// about a wheel; 0.3-0.5 m are sensible).
    pub footprint_m: f64,
    /// Footprint method: the label is this multiple of the RMS distance to the footprint's plane
    /// (default 2: the 95th percentile of normally distributed distances; see
    /// `roughness_footprint` for why).
    pub rms_scale: f64,
    /// Footprint method: largest window half-side in pixels (default 192, at most 255).
    pub max_radius_px: usize,
    /// Patch method: metric footprint of a patch at its depth, metres (default 1.0 m, two wheel
    /// diameters; see the module docs for why not 0.5 m).
    pub patch_m: f64,
    /// Patch method: smallest patch side in pixels (default 8).
    pub min_patch_px: usize,
    /// Patch method: largest patch side in pixels (default 256).
    pub max_patch_px: usize,
    /// Fewest valid points for a plane (default 16); below, the patch or window is `LEVEL_NONE`.
    pub min_points: usize,
    /// LV1/LV2 bound in mm (default 20 mm).
    pub lv1_lv2_mm: f64,
    /// Patch method: optional one-step robust refit: refit the plane on the points closer than
    /// this (mm) to the first plane, if at least `min_points` remain (default `None`: the
    /// paper's plain fit).
    pub inlier_refit_mm: Option<f64>,
}

impl Default for RoughnessParams {
    fn default() -> Self {
        RoughnessParams {
            method: Method::Footprint,
            footprint_m: 0.4,
            rms_scale: 2.0,
            max_radius_px: 192,
            patch_m: 1.0,
            min_patch_px: 8,
            max_patch_px: 256,
            min_points: 16,
            lv1_lv2_mm: 20.0,
            inlier_refit_mm: None,
        }
    }
}

impl RoughnessParams {
    /// The paper's patch method with its defaults.
    pub fn patch() -> Self {
        RoughnessParams {
            method: Method::Patch,
            ..RoughnessParams::default()
        }
    }
}

/// A patch: pixel rectangle `[x0, x0 + w) x [y0, y0 + h)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Patch {
    pub x0: usize,
    pub y0: usize,
    pub w: usize,
    pub h: usize,
}

/// A fitted plane `a x + b y + c z + d = 0` in the optical frame, millimetres; `normal` = (a, b,
/// c) is unit length and oriented towards the camera (`d >= 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: [f64; 3],
    pub d_mm: f64,
    /// Root-mean-square point-to-plane distance of the fitted points, mm (before clamping).
    pub rms_mm: f64,
}

/// One patch's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchFit {
    pub patch: Patch,
    /// Valid (depth > 0) points in the patch.
    pub n_points: usize,
    /// `None`: fewer than `min_points` points or degenerate (collinear) points.
    pub plane: Option<Plane>,
}

/// The roughness ground truth of one depth map.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughnessMap {
    pub width: usize,
    pub height: usize,
    /// Row-major roughness in mm (>= 1), NaN where there is no value.
    pub roughness_mm: Vec<f32>,
    /// Row-major class: 0..=3 = LV0..LV3, [`LEVEL_NONE`] = none.
    pub level: Vec<u8>,
    /// The patches in tiling order (bands top to bottom, patches left to right).
    pub patches: Vec<PatchFit>,
}

impl RoughnessMap {
    /// Pixel counts per class: `[LV0, LV1, LV2, LV3, none]`.
    pub fn histogram(&self) -> [usize; 5] {
        level_histogram(&self.level)
    }
}

/// Pixel counts per class of a label map: `[LV0, LV1, LV2, LV3, none]` (any other value counts
/// as none).
pub fn level_histogram(levels: &[u8]) -> [usize; 5] {
    let mut h = [0usize; 5];
    for &l in levels {
        h[if l <= 3 { l as usize } else { 4 }] += 1;
    }
    h
}

/// Class of a roughness value in mm (values below 1 mm are clamped to 1 mm first; NaN gives
/// [`LEVEL_NONE`]): LV0 = [1, 4), LV1 = [4, `lv1_lv2_mm`), LV2 = [`lv1_lv2_mm`, 100), LV3 >= 100.
pub fn level_of(r_mm: f64, p: &RoughnessParams) -> u8 {
    if r_mm.is_nan() {
        return LEVEL_NONE;
    }
    let r = r_mm.max(MIN_ROUGHNESS_MM);
    if r < LV0_LV1_MM {
        0
    } else if r < p.lv1_lv2_mm {
        1
    } else if r < LV2_LV3_MM {
        2
    } else {
        3
    }
}

/// Patch side in pixels for depth `z_m` (metres) and focal length `f` (pixels):
/// `clamp(round(patch_m * f / z), min_patch_px, max_patch_px)`; `None` depth gives `min_patch_px`.
pub fn patch_side_px(z_m: Option<f64>, f: f64, p: &RoughnessParams) -> usize {
    let lo = p.min_patch_px.max(1);
    let hi = p.max_patch_px.max(lo);
    match z_m {
        Some(z) if z > 0.0 => {
            let s = (p.patch_m * f / z).round();
            if s.is_nan() || s < lo as f64 {
                lo
            } else if s >= hi as f64 {
                hi
            } else {
                s as usize
            }
        }
        _ => lo,
    }
}

/// Median valid depth (mm) of the rectangle `[x0, x1) x [y0, y1)`, over a regular sub-sample (a
/// stride of `len / 32`, so 32 to 63 samples per axis); `None` when no sampled pixel is valid.
/// Lower median for even counts.
fn median_depth(
    depth: &[u16],
    width: usize,
    (x0, x1, y0, y1): (usize, usize, usize, usize),
    buf: &mut Vec<u16>,
) -> Option<u16> {
    buf.clear();
    let sx = ((x1 - x0) / 32).max(1);
    let sy = ((y1 - y0) / 32).max(1);
    let mut y = y0 + (y1 - y0 - 1) % sy / 2;
    while y < y1 {
        let row = &depth[y * width..(y + 1) * width];
        let mut x = x0 + (x1 - x0 - 1) % sx / 2;
        while x < x1 {
            let z = row[x];
            if z > 0 {
                buf.push(z);
            }
            x += sx;
        }
        y += sy;
    }
    if buf.is_empty() {
        return None;
    }
    let mid = (buf.len() - 1) / 2;
    let (_, m, _) = buf.select_nth_unstable(mid);
    Some(*m)
}

/// Deterministic row-wise greedy tiling of the image into patches (see the module docs).
///
/// Bands from the top: the band height `s` starts as the side for the median depth of the
/// `min_patch_px` rows at the band's top, then `s <- side(median depth of rows [v0, v0 + s))` is
/// iterated (at most 8 times, stopping when it repeats). Within the band, from the left: a
/// patch's width starts as the band height scaled by `fx / fy`, then `w <- side_x(median depth of
/// the patch)` twice. Border remainders narrower (shorter) than `max(min_patch_px, side / 2)` are
/// merged into the last patch (band).
pub fn tile_patches(
    depth_mm: &[u16],
    width: usize,
    height: usize,
    k: &Intrinsics,
    p: &RoughnessParams,
) -> Vec<Patch> {
    assert_eq!(
        depth_mm.len(),
        width * height,
        "depth size != width * height"
    );
    let min_px = p.min_patch_px.max(1);
    let to_m = |z: Option<u16>| z.map(|z| z as f64 / 1000.0);
    let mut buf = Vec::with_capacity(1100);
    let mut out = Vec::new();
    let mut v0 = 0;
    while v0 < height {
        let rem_v = height - v0;
        let rect_v = |s: usize| (0, width, v0, v0 + s.min(rem_v));
        let mut s = patch_side_px(
            to_m(median_depth(depth_mm, width, rect_v(min_px), &mut buf)),
            k.fy,
            p,
        );
        for _ in 0..8 {
            let z = median_depth(depth_mm, width, rect_v(s), &mut buf);
            let next = patch_side_px(to_m(z), k.fy, p);
            if next == s {
                break;
            }
            s = next;
        }
        let mut hb = s.min(rem_v);
        if rem_v - hb < min_px.max(hb / 2) {
            hb = rem_v;
        }
        let mut u0 = 0;
        while u0 < width {
            let rem_u = width - u0;
            let w0 = ((hb as f64) * k.fx / k.fy).round() as usize;
            let mut w = w0.clamp(min_px, p.max_patch_px.max(min_px));
            for _ in 0..2 {
                let z = median_depth(
                    depth_mm,
                    width,
                    (u0, u0 + w.min(rem_u), v0, v0 + hb),
                    &mut buf,
                );
                w = patch_side_px(to_m(z), k.fx, p);
            }
            let mut wt = w.min(rem_u);
            if rem_u - wt < min_px.max(wt / 2) {
                wt = rem_u;
            }
            out.push(Patch {
                x0: u0,
                y0: v0,
                w: wt,
                h: hb,
            });
            u0 += wt;
        }
        v0 += hb;
    }
    out
}

/// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations (f64).
///
/// Returns the eigenvalues in ascending order and the matching unit eigenvectors
/// (`vectors[i]` belongs to `values[i]`). Only the upper triangle is read. At most 50 sweeps;
/// stops when the off-diagonal mass is below `1e-30` of the squared Frobenius norm (or exactly 0).
pub fn sym3_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut a = [
        [m[0][0], m[0][1], m[0][2]],
        [m[0][1], m[1][1], m[1][2]],
        [m[0][2], m[1][2], m[2][2]],
    ];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let norm2: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _sweep in 0..50 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off == 0.0 || off <= 1e-30 * norm2 {
            break;
        }
        for &(p, q) in &[(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let akp = row[p];
                let akq = row[q];
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            for row in v.iter_mut() {
                let vkp = row[p];
                let vkq = row[q];
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    // Stable sort by value: ties keep index order, so the result is deterministic.
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let values = [a[idx[0]][idx[0]], a[idx[1]][idx[1]], a[idx[2]][idx[2]]];
    let mut vectors = [[0.0; 3]; 3];
    for (o, &i) in idx.iter().enumerate() {
        let col = [v[0][i], v[1][i], v[2][i]];
        let n = (col[0] * col[0] + col[1] * col[1] + col[2] * col[2]).sqrt();
        vectors[o] = [col[0] / n, col[1] / n, col[2] / n];
    }
    (values, vectors)
}

/// Total-least-squares plane of `pts` restricted to `mask` (all when `None`); `None` when fewer
/// than `min_points` points or degenerate.
fn fit_plane(pts: &[[f64; 3]], mask: Option<&[bool]>, min_points: usize) -> Option<Plane> {
    let use_pt = |i: usize| mask.is_none_or(|m| m[i]);
    let mut n = 0usize;
    let mut c = [0.0f64; 3];
    for (i, q) in pts.iter().enumerate() {
        if use_pt(i) {
            n += 1;
            c[0] += q[0];
            c[1] += q[1];
            c[2] += q[2];
        }
    }
    if n < min_points.max(3) {
        return None;
    }
    let inv = 1.0 / n as f64;
    c = [c[0] * inv, c[1] * inv, c[2] * inv];
    let mut cov = [[0.0f64; 3]; 3];
    for (i, q) in pts.iter().enumerate() {
        if use_pt(i) {
            let d = [q[0] - c[0], q[1] - c[1], q[2] - c[2]];
            cov[0][0] += d[0] * d[0];
            cov[0][1] += d[0] * d[1];
            cov[0][2] += d[0] * d[2];
            cov[1][1] += d[1] * d[1];
            cov[1][2] += d[1] * d[2];
            cov[2][2] += d[2] * d[2];
        }
    }
    for row in cov.iter_mut() {
        for x in row.iter_mut() {
            *x *= inv;
        }
    }
    let (vals, vecs) = sym3_eigen(cov);
    if vals[2].is_nan() || vals[2] <= 0.0 || vals[1] <= 1e-6 * vals[2] {
        return None;
    }
    let mut normal = vecs[0];
    let mut d = -(normal[0] * c[0] + normal[1] * c[1] + normal[2] * c[2]);
    if d < 0.0 {
        normal = [-normal[0], -normal[1], -normal[2]];
        d = -d;
    }
    Some(Plane {
        normal,
        d_mm: d,
        rms_mm: vals[0].max(0.0).sqrt(),
    })
}

/// Equation 3: `|-d - a x - b y - c z| / sqrt(a^2 + b^2 + c^2)` (mm, not clamped).
#[inline]
pub fn point_plane_distance_mm(plane: &Plane, q: [f64; 3]) -> f64 {
    let [a, b, c] = plane.normal;
    (-plane.d_mm - a * q[0] - b * q[1] - c * q[2]).abs() / (a * a + b * b + c * c).sqrt()
}

/// Back-projects pixel `(u, v)` with planar depth `z_mm` (> 0) into the optical frame, mm.
#[inline]
pub fn back_project_mm(u: usize, v: usize, z_mm: f64, k: &Intrinsics) -> [f64; 3] {
    [
        (u as f64 - k.cx) * z_mm / k.fx,
        (v as f64 - k.cy) * z_mm / k.fy,
        z_mm,
    ]
}

/// The point cloud of a depth map in the optical frame, mm, row-major; `None` for no return.
pub fn point_cloud_mm(
    depth_mm: &[u16],
    width: usize,
    height: usize,
    k: &Intrinsics,
) -> Vec<Option<[f64; 3]>> {
    assert_eq!(
        depth_mm.len(),
        width * height,
        "depth size != width * height"
    );
    (0..width * height)
        .map(|i| {
            let z = depth_mm[i];
            (z > 0).then(|| back_project_mm(i % width, i / width, z as f64, k))
        })
        .collect()
}

/// Roughness of one patch: values in patch order (row-major within the patch, NaN = none).
fn patch_roughness(
    depth_mm: &[u16],
    width: usize,
    patch: Patch,
    k: &Intrinsics,
    p: &RoughnessParams,
) -> (PatchFit, Vec<f32>) {
    let mut pts = Vec::with_capacity(patch.w * patch.h);
    let mut where_ = Vec::with_capacity(patch.w * patch.h);
    for y in patch.y0..patch.y0 + patch.h {
        for x in patch.x0..patch.x0 + patch.w {
            let z = depth_mm[y * width + x];
            if z > 0 {
                pts.push(back_project_mm(x, y, z as f64, k));
                where_.push((y - patch.y0) * patch.w + (x - patch.x0));
            }
        }
    }
    let mut vals = vec![f32::NAN; patch.w * patch.h];
    let mut plane = fit_plane(&pts, None, p.min_points);
    if let (Some(pl), Some(thr)) = (plane, p.inlier_refit_mm) {
        let mask: Vec<bool> = pts
            .iter()
            .map(|&q| point_plane_distance_mm(&pl, q) < thr)
            .collect();
        if let Some(refit) = fit_plane(&pts, Some(&mask), p.min_points) {
            plane = Some(refit);
        }
    }
    if let Some(pl) = plane {
        for (q, &j) in pts.iter().zip(&where_) {
            vals[j] = point_plane_distance_mm(&pl, *q).max(MIN_ROUGHNESS_MM) as f32;
        }
    }
    (
        PatchFit {
            patch,
            n_points: pts.len(),
            plane,
        },
        vals,
    )
}

/// The roughness ground truth of a planar depth map (u16 mm, 0 = no return), row-major
/// `width x height`, by the method `p.method`. Panics if `depth_mm.len() != width * height`.
///
/// The output does not depend on the thread count (see each method).
pub fn roughness_from_depth(
    depth_mm: &[u16],
    width: usize,
    height: usize,
    k: &Intrinsics,
    p: &RoughnessParams,
) -> RoughnessMap {
    match p.method {
        Method::Patch => patch_roughness_from_depth(depth_mm, width, height, k, p),
        Method::Footprint => {
            let roughness_mm =
                super::roughness_footprint::footprint_roughness_mm(depth_mm, width, height, k, p);
            let level = roughness_mm
                .iter()
                .map(|&r| level_of(r as f64, p))
                .collect();
            RoughnessMap {
                width,
                height,
                roughness_mm,
                level,
                patches: Vec::new(),
            }
        }
    }
}

/// The patch method: patches are processed in parallel (rayon) but each patch is computed
/// sequentially and independently, and results are assembled in tiling order, so the output
/// does not depend on the thread count.
fn patch_roughness_from_depth(
    depth_mm: &[u16],
    width: usize,
    height: usize,
    k: &Intrinsics,
    p: &RoughnessParams,
) -> RoughnessMap {
    let patches = tile_patches(depth_mm, width, height, k, p);
    let results: Vec<(PatchFit, Vec<f32>)> = patches
        .par_iter()
        .map(|&patch| patch_roughness(depth_mm, width, patch, k, p))
        .collect();
    let mut roughness_mm = vec![f32::NAN; width * height];
    let mut level = vec![LEVEL_NONE; width * height];
    let mut fits = Vec::with_capacity(results.len());
    for (fit, vals) in results {
        let pt = fit.patch;
        for (row, chunk) in vals.chunks_exact(pt.w).enumerate() {
            let base = (pt.y0 + row) * width + pt.x0;
            roughness_mm[base..base + pt.w].copy_from_slice(chunk);
            for (l, &r) in level[base..base + pt.w].iter_mut().zip(chunk) {
                *l = level_of(r as f64, p);
            }
        }
        fits.push(fit);
    }
    RoughnessMap {
        width,
        height,
        roughness_mm,
        level,
        patches: fits,
    }
}
