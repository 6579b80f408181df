//! Surface normals from an organised point cloud, as Open3D's `estimate_normals`: the
//! eigenvector of the smallest eigenvalue of the neighbourhood's covariance, oriented to +Z.
//!
//! Neighbourhood: the `(2r+1) x (2r+1)` window of the image grid centred on the pixel,
//! clipped at the image border, counting valid points only. Default `r = 2`: the authors
//! use `KDTreeSearchParamHybrid(radius = 0.1 m, max_nn = 30)`. In an organised cloud the 30
//! nearest points of a surface seen at near-uniform density are the ~30 pixels nearest in
//! the image, a disc of radius `sqrt(30 / pi) = 3.1` px, i.e. between a 5x5 (25) and a 7x7
//! (49) window; the 0.1 m radius only binds where three pixels span more than 0.1 m
//! (beyond about 7 m for the default 256x256 navigation camera, fx = 222 px). `r = 2` is
//! the nearer of the two and keeps thin obstacles sharp; `r = 3` is closer at long range.
//!
//! Exact integer moments: the window sums of `1, x, y, z, xx, xy, xz, yy, yz, zz` (points in
//! mm) are kept per column over the window's rows and updated row by row (add the entering
//! row, subtract the leaving one), then slid along the row the same way. Working memory is
//! one [`WindowMoments`] per column: O(width). The covariance scaled by `n^2`,
//! `C = n * S_xy - S_x * S_y`, is exact in `i64` because points are bounded by
//! [`crate::backproject::MAX_COORD_MM`] (`2^20`) and `n <= 225`.
//!
//! Depth-adaptive window (`unit_depth_mm = Z1 > 0`): each pixel's window radius follows its
//! depth, `r = clamp(round(sqrt((z / Z1) (fx / 1000))), min_radius_px, radius_px)`
//! ([`window_radius`]): stereo-like depth noise grows like `z^2`, and this radius keeps the
//! fitted plane's tilt error from that noise about constant over range. (A metric footprint,
//! `r = R fx / z` as Open3D's 0.1 m radius, does the opposite: widest near the rover where
//! noise is smallest and rocks need sharp normals, narrowest far away where noise is worst;
//! bench/noisy_normals.sh measured it, README "Normal neighbourhood".) Variable windows cannot slide, so the window sums
//! come from integral images of the same ten moments, kept for the `2 r + 2` rows the
//! windows of the current row can touch (memory: [`normals_scratch_len`]); every sum is
//! the same exact integer as the fixed walk's.
//!
//! Unknown normals ([`Normal::UNKNOWN`]): the pixel's own point is invalid, fewer than
//! `min_neighbours` valid points are in the window, or the solver finds the neighbourhood
//! degenerate or not separated (see [`crate::eigen`]).
//!
//! Depth discontinuities (rock edges): a window straddling an edge mixes the near and far
//! surfaces; the fitted plane then runs between them and is steep, so pixels within `r` of
//! an edge get a high slope and a high cost. This is the conservative outcome for a rover
//! (an edge is a hazard); it is documented rather than hidden, and reports measure slope
//! error away from edges separately.

use crate::backproject::Point;
use crate::eigen::smallest_eigenvector;
use crate::error::{check_len, check_scratch, Bound, BufferKind, ConfigError, Error};

/// Largest accepted window radius (15x15 window).
pub const MAX_RADIUS: u8 = 7;

/// An oriented surface normal: a direction in `base_link` with `z >= 0`, its largest
/// component in `[2^29, 2^30)` in magnitude (scale-free; not unit length), or
/// [`Normal::UNKNOWN`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Normal {
    /// Direction components x, y, z.
    pub v: [i32; 3],
}

impl Normal {
    /// No normal.
    pub const UNKNOWN: Normal = Normal { v: [0; 3] };

    /// Whether this is a real normal.
    #[inline]
    pub fn is_known(&self) -> bool {
        self.v != [0; 3]
    }
}

/// Normal-estimation parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NormalConfig {
    /// Window radius `r` in pixels (window `(2r+1)^2`), `1..=MAX_RADIUS`: the fixed radius
    /// when `unit_depth_mm` is 0, else the largest radius of the adaptive window.
    pub radius_px: u8,
    /// Fewest valid points in the window for a normal, `3..=(2r+1)^2` for the smallest
    /// radius the rule can pick (`radius_px` fixed, `min_radius_px` adaptive).
    pub min_neighbours: u16,
    /// Depth-adaptive window: the depth `Z1` in mm at which a 1000 px focal length gives a
    /// radius of 1 (0: the fixed window of `radius_px`). Each pixel's radius is then
    /// `clamp(round(sqrt((z / Z1) (fx / 1000))), min_radius_px, radius_px)` for its depth
    /// `z` (see [`window_radius`]).
    pub unit_depth_mm: u16,
    /// Smallest radius of the adaptive window, `1..=radius_px` (unused when fixed).
    pub min_radius_px: u8,
}

impl NormalConfig {
    /// The fixed `r = 2` (5x5) window and at least 13 of the 25 points (more than half):
    /// the window before the depth-adaptive one.
    pub const FIXED_5X5: NormalConfig = NormalConfig {
        radius_px: 2,
        min_neighbours: 13,
        unit_depth_mm: 0,
        min_radius_px: 2,
    };

    /// The default: the fixed 5x5 window (see [`NormalConfig::FIXED_5X5`]).
    pub const DEFAULT: NormalConfig = NormalConfig::FIXED_5X5;

    /// Whether the window radius follows the depth.
    #[inline]
    pub fn is_adaptive(&self) -> bool {
        self.unit_depth_mm != 0
    }

    /// Smallest radius the rule can pick.
    #[inline]
    pub fn smallest_radius(&self) -> u8 {
        if self.is_adaptive() {
            self.min_radius_px
        } else {
            self.radius_px
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.radius_px == 0 || self.radius_px > MAX_RADIUS {
            return Err(ConfigError::NormalWindow(Bound::new(
                "normal window radius (px)",
                self.radius_px as f64,
                1.0,
                MAX_RADIUS as f64,
            )));
        }
        if self.is_adaptive() && (self.min_radius_px == 0 || self.min_radius_px > self.radius_px) {
            return Err(ConfigError::NormalWindow(Bound::new(
                "normal footprint min radius (px)",
                self.min_radius_px as f64,
                1.0,
                self.radius_px as f64,
            )));
        }
        let side = 2 * self.smallest_radius() as u16 + 1;
        if self.min_neighbours < 3 || self.min_neighbours > side * side {
            return Err(ConfigError::NormalWindow(Bound::new(
                "min neighbours",
                self.min_neighbours as f64,
                3.0,
                (side * side) as f64,
            )));
        }
        Ok(())
    }
}

/// Window radius of a pixel at depth `z_mm` under the depth-adaptive rule of `config`:
/// `clamp(round(sqrt((z / Z1) * (fx / 1000))), min_radius_px, radius_px)` with
/// `Z1 = unit_depth_mm` and `fx` the focal length (`fx_q16 / 2^16` px): at `fx = 1000` px
/// a point at depth `Z1` gets `r = 1`, at `4 Z1` `r = 2`, at `9 Z1` `r = 3`. Why `r^2 ~ z fx`:
/// stereo depth noise grows like `z^2`; a plane fitted to `(2r+1)^2` points spread over
/// `2 r z / fx` has a tilt error of about `sigma fx / (z r^2) ~ z fx / r^2`, so this keeps
/// the error about constant over range and resolution (5x5 near the rover, where rocks are
/// many pixels wide and noise is small; wider windows far away). The fixed radius when the
/// rule is off, and the largest radius for `z = 0` (no depth: such a point gets no normal).
/// Exact: rounding is `r` with `(2r-1)^2 <= 4 x < (2r+1)^2`, `x` the radicand, compared as
/// `4 z fx_q16 < 2^50` against `(2r+1)^2 Z1 1000 2^16 < 2^57` in `u64`; at most
/// `MAX_RADIUS` steps.
#[inline]
pub fn window_radius(config: &NormalConfig, fx_q16: i32, z_mm: u16) -> u8 {
    if !config.is_adaptive() || z_mm == 0 {
        return config.radius_px;
    }
    let lhs = 4 * z_mm as u64 * fx_q16.unsigned_abs() as u64;
    let unit = (config.unit_depth_mm as u64 * 1000) << 16;
    let mut r = config.min_radius_px;
    // Grow while the rounded square root is larger than r: 4x >= (2r+1)^2.
    while r < config.radius_px {
        let side = 2 * r as u64 + 1;
        if lhs < side * side * unit {
            break;
        }
        r += 1;
    }
    r
}

impl Default for NormalConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Exact sums over a set of points, `[n, Sx, Sy, Sz, Sxx, Sxy, Sxz, Syy, Syz, Szz]` (mm,
/// mm^2). Kept as one flat array so that adding and removing vectorise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WindowMoments {
    /// The ten sums, in the order above.
    pub m: [i64; 10],
}

impl WindowMoments {
    /// All zero.
    pub const ZERO: WindowMoments = WindowMoments { m: [0; 10] };

    /// The moments of one point (all zero for an invalid point).
    #[inline]
    pub fn of_point(p: &Point) -> WindowMoments {
        if !p.is_valid() {
            return WindowMoments::ZERO;
        }
        let (x, y, z) = (p.x as i64, p.y as i64, p.z as i64);
        WindowMoments {
            m: [1, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z],
        }
    }

    /// `self += other`.
    #[inline]
    pub fn add(&mut self, other: &WindowMoments) {
        for (a, b) in self.m.iter_mut().zip(other.m.iter()) {
            *a += *b;
        }
    }

    /// `self -= other`.
    #[inline]
    pub fn sub(&mut self, other: &WindowMoments) {
        for (a, b) in self.m.iter_mut().zip(other.m.iter()) {
            *a -= *b;
        }
    }

    /// `self += other` modulo `2^64` per sum (integral images: a difference of wrapped
    /// sums is exact whenever the true window sum fits in `i64`).
    #[inline]
    pub fn add_wrapping(&mut self, other: &WindowMoments) {
        for (a, b) in self.m.iter_mut().zip(other.m.iter()) {
            *a = a.wrapping_add(*b);
        }
    }

    /// `self -= other` modulo `2^64` per sum.
    #[inline]
    pub fn sub_wrapping(&mut self, other: &WindowMoments) {
        for (a, b) in self.m.iter_mut().zip(other.m.iter()) {
            *a = a.wrapping_sub(*b);
        }
    }

    /// Number of points.
    #[inline]
    pub fn count(&self) -> i64 {
        self.m[0]
    }

    /// Covariance scaled by `n^2` (`n * S_ij - S_i * S_j`), as `[xx, xy, xz, yy, yz, zz]`.
    #[inline]
    pub fn scaled_covariance(&self) -> [i64; 6] {
        let [n, sx, sy, sz, sxx, sxy, sxz, syy, syz, szz] = self.m;
        [
            n * sxx - sx * sx,
            n * sxy - sx * sy,
            n * sxz - sx * sz,
            n * syy - sy * sy,
            n * syz - sy * sz,
            n * szz - sz * sz,
        ]
    }
}

/// The oriented normal of a point set given its moments, or unknown when there are fewer
/// than `min_neighbours` points or the solver rejects it.
// Not inlined: inlined into the walks, the covariance gets vectorised with emulated
// 64-bit SSE2 multiplies and the solver stays a call (callgrind: +5 % per frame).
#[inline(never)]
pub fn normal_from_moments(m: &WindowMoments, min_neighbours: u16) -> Normal {
    if m.count() < min_neighbours as i64 {
        return Normal::UNKNOWN;
    }
    match smallest_eigenvector(&m.scaled_covariance()) {
        // Orient to +Z as Open3D's orient_normals_to_align_with_direction([0, 0, 1]):
        // flip when the dot product with +Z is negative.
        Some(v) if v[2] < 0 => Normal {
            v: [-v[0], -v[1], -v[2]],
        },
        Some(v) => Normal { v },
        None => Normal::UNKNOWN,
    }
}

/// Mean squared distance of a point set's points to the plane through their centroid with
/// normal `n`, in mm^2 Q16 (`v^T C v / (|v|^2 count^2)` for the scaled covariance `C`):
/// `None` for an unknown normal or no points. `v^T C v` is below `2^125` in `i128`
/// (entries of `C` below `2^61`, of `v` below `2^30`).
pub fn plane_thickness_q16(m: &WindowMoments, n: &Normal) -> Option<i128> {
    if !n.is_known() || m.count() <= 0 {
        return None;
    }
    let [xx, xy, xz, yy, yz, zz] = m.scaled_covariance().map(|c| c as i128);
    let [a, b, c] = n.v.map(|x| x as i128);
    let q = xx * a * a + yy * b * b + zz * c * c + 2 * (xy * a * b + xz * a * c + yz * b * c);
    let len2 = a * a + b * b + c * c;
    let count = m.count() as i128;
    // |v|^2 >= 2^58 (largest component >= 2^29): dropping its low 16 bits keeps 42, and
    // the quotient (n^2 x thickness in Q16) stays below 2^83.
    let t = q.checked_div(len2 >> 16)?;
    t.max(0).checked_div(count * count)
}

/// Largest ratio of the wide window's plane thickness to the smallest window's for the
/// wide one to be used ([`choose_window`]).
pub const THICKNESS_RATIO: i128 = 4;
/// Thickness floor, mm^2 (Q16 in the comparison): millimetre rounding of the points alone
/// gives about 1/12 mm^2, so thinner fits are all "flat".
pub const THICKNESS_FLOOR_MM2: i128 = 1;

/// Edge test of the adaptive window over its candidate windows, widest first (the rule's
/// radius, then the radius halfway to the smallest, see [`walk_adaptive`]): the normal of
/// the first whose plane fit is at most [`THICKNESS_RATIO`] times as thick as the smallest
/// window's (plus [`THICKNESS_FLOOR_MM2`]), else the smallest window's. Noise alone does not
/// thicken a wider fit (every window sees the same noise); a depth edge, a rock or a curved
/// surface inside it does. A candidate with an unknown normal is passed over; so is the
/// test when the smallest window has none (then the widest known candidate's normal).
pub fn choose_window(
    candidates: &[WindowMoments],
    small: &WindowMoments,
    min_neighbours: u16,
) -> Normal {
    let ns = normal_from_moments(small, min_neighbours);
    let limit = plane_thickness_q16(small, &ns)
        .map(|ts| THICKNESS_RATIO * ts + (THICKNESS_FLOOR_MM2 << 16));
    for m in candidates {
        let n = normal_from_moments(m, min_neighbours);
        match (plane_thickness_q16(m, &n), limit) {
            (Some(t), Some(l)) if t <= l => return n,
            (Some(_), None) => return n,
            _ => {}
        }
    }
    ns
}

/// What the adaptive window reads besides the points: the depth image they came from
/// (mm along the optical axis, 0 = none, one per pixel) and the horizontal focal length
/// (Q16 px). The fixed window checks the depth's length and reads nothing else.
#[derive(Debug, Clone, Copy)]
pub struct DepthView<'a> {
    /// Depth per pixel, mm.
    pub depth_mm: &'a [u16],
    /// Horizontal focal length, Q16 pixels (the camera's `fx_q16`).
    pub fx_q16: i32,
}

/// Rows of integral moments the adaptive walk keeps: every row a window of radius up to `r`
/// around the current row can start or end at.
#[inline]
fn ring_rows(config: &NormalConfig) -> usize {
    2 * config.radius_px as usize + 2
}

/// Scratch for [`estimate_normals`] (in [`WindowMoments`]): one per image column for the
/// fixed window; for the adaptive window one per column plus `2 r + 2` rows of `width + 1`
/// integral moments (`r = radius_px`; 256 px wide, `r = 7`: 4,368 x 80 bytes = 349 KB).
pub fn normals_scratch_len(width: usize, config: &NormalConfig) -> usize {
    if config.is_adaptive() {
        width.saturating_add(ring_rows(config).saturating_mul(width.saturating_add(1)))
    } else {
        width
    }
}

/// Estimates one oriented normal per pixel of a `width` x `height` organised cloud.
///
/// Returns the number of known normals.
pub fn estimate_normals(
    points: &[Point],
    depth: DepthView<'_>,
    width: usize,
    height: usize,
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    normals: &mut [Normal],
) -> Result<usize, Error> {
    let out_len = normals.len();
    walk(
        points,
        depth,
        (width, height),
        config,
        scratch,
        Some(out_len),
        |i, n| {
            if let Some(o) = normals.get_mut(i) {
                *o = n;
            }
        },
    )
}

/// [`estimate_normals`] handing each pixel's normal to `sink(pixel index, normal)` in
/// row-major order instead of storing it, so a caller that only needs something derived
/// from the normal (the hybrid pipeline keeps the slope cost) needs no normal layer.
///
/// Returns the number of known normals.
pub fn for_each_normal<F: FnMut(usize, Normal)>(
    points: &[Point],
    depth: DepthView<'_>,
    width: usize,
    height: usize,
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    sink: F,
) -> Result<usize, Error> {
    walk(points, depth, (width, height), config, scratch, None, sink)
}

/// Checks behind both walks; `out_len` is checked against the pixel count with the other
/// shapes, before any output.
fn walk<F: FnMut(usize, Normal)>(
    points: &[Point],
    depth: DepthView<'_>,
    (width, height): (usize, usize),
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    out_len: Option<usize>,
    sink: F,
) -> Result<usize, Error> {
    config.validate()?;
    let max = crate::camera::MAX_DIMENSION as usize;
    for (field, v) in [("image width (px)", width), ("image height (px)", height)] {
        if v == 0 || v > max {
            return Err(
                ConfigError::ImageSize(Bound::new(field, v as f64, 1.0, max as f64)).into(),
            );
        }
    }
    check_len(BufferKind::Points, width * height, points.len())?;
    check_len(BufferKind::Depth, width * height, depth.depth_mm.len())?;
    if let Some(n) = out_len {
        check_len(BufferKind::Normals, width * height, n)?;
    }
    let need = normals_scratch_len(width, config);
    check_scratch(need, scratch.len())?;
    let scratch = scratch.get_mut(..need).ok_or(Error::BufferLength {
        buffer: BufferKind::Scratch,
        expected: need,
        actual: 0,
    })?;
    let Some(w) = core::num::NonZeroUsize::new(width) else {
        return Err(
            ConfigError::ImageSize(Bound::new("image width (px)", 0.0, 1.0, max as f64)).into(),
        );
    };
    if config.is_adaptive() {
        Ok(walk_adaptive(
            points, depth, w, height, config, scratch, sink,
        ))
    } else {
        Ok(walk_fixed(points, w, config, scratch, sink))
    }
}

/// The fixed window: column moments over the window's rows, updated row by row, slid
/// along each row.
fn walk_fixed<F: FnMut(usize, Normal)>(
    points: &[Point],
    w: core::num::NonZeroUsize,
    config: &NormalConfig,
    cols: &mut [WindowMoments],
    mut sink: F,
) -> usize {
    let width = w.get();
    let r = config.radius_px as usize;
    let row_at = |v: usize| points.get(v * width..(v + 1) * width);
    cols.fill(WindowMoments::ZERO);
    // Rows 0..r enter before the first output row.
    for row in points.chunks_exact(width).take(r) {
        add_row(cols, row);
    }
    let mut known = 0usize;
    for (v, prow) in points.chunks_exact(width).enumerate() {
        // The row r below enters (none past the bottom); the row r + 1 above leaves.
        match (row_at(v + r), v.checked_sub(r + 1).and_then(row_at)) {
            (Some(entering), Some(leaving)) => swap_row(cols, entering, leaving),
            (Some(entering), None) => add_row(cols, entering),
            (None, Some(leaving)) => sub_row(cols, leaving),
            (None, None) => {}
        }
        let mut win = WindowMoments::ZERO;
        for c in cols.iter().take(r) {
            win.add(c);
        }
        for (u, p) in prow.iter().enumerate() {
            // Zero moments past the borders: both updates are unconditional, so the window
            // sums stay in registers instead of being stored after each one.
            let zero = &WindowMoments::ZERO;
            let entering = cols.get(u + r).unwrap_or(zero);
            let leaving = u
                .checked_sub(r + 1)
                .and_then(|k| cols.get(k))
                .unwrap_or(zero);
            win.add(entering);
            win.sub(leaving);
            let n = if p.is_valid() {
                normal_from_moments(&win, config.min_neighbours)
            } else {
                Normal::UNKNOWN
            };
            known += n.is_known() as usize;
            sink(v * width + u, n);
        }
    }
    known
}

/// The adaptive window: each pixel's own square window, summed from integral images of
/// the moments. `scratch` holds the column sums of the rows entered so far (`width`), then
/// a ring of `2 r + 2` integral rows: ring row `k mod (2r + 2)`, entry `u`, is the sum over
/// image rows `< k` and columns `< u` (`width + 1` entries). A window of radius `<= r`
/// around row `v` needs integral rows `v - r ..= v + r + 1`, all in the ring. The sums wrap
/// modulo `2^64` (a whole image's `z^2` sum can exceed `i64`); a window's sum, from four
/// of them, is exact because its true value fits (`n <= (2 MAX_RADIUS + 1)^2`).
fn walk_adaptive<F: FnMut(usize, Normal)>(
    points: &[Point],
    depth: DepthView<'_>,
    w: core::num::NonZeroUsize,
    height: usize,
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    mut sink: F,
) -> usize {
    let width = w.get();
    let stride = width + 1;
    let rows = ring_rows(config);
    let rmax = config.radius_px as usize;
    scratch.fill(WindowMoments::ZERO);
    let Some((cols, ring)) = scratch.split_at_mut_checked(width) else {
        return 0;
    };
    // Integral rows 0..=built are in the ring (row 0 is the zero row).
    let mut built = 0usize;
    let mut known = 0usize;
    for (v, prow) in points.chunks_exact(width).enumerate() {
        let last = (v + rmax + 1).min(height);
        while built < last {
            // Integral row built + 1 = column sums through image row `built`, prefixed.
            if let Some(row) = points.get(built * width..(built + 1) * width) {
                for (c, p) in cols.iter_mut().zip(row.iter()) {
                    c.add_wrapping(&WindowMoments::of_point(p));
                }
            }
            built += 1;
            let at = (built % rows) * stride;
            if let Some(dst) = ring.get_mut(at..at + stride) {
                let mut run = WindowMoments::ZERO;
                if let Some(first) = dst.first_mut() {
                    *first = run;
                }
                for (d, c) in dst.iter_mut().skip(1).zip(cols.iter()) {
                    run.add_wrapping(c);
                    *d = run;
                }
            }
        }
        let drow = depth
            .depth_mm
            .get(v * width..(v + 1) * width)
            .unwrap_or(&[]);
        for (u, (p, &z)) in prow.iter().zip(drow.iter()).enumerate() {
            let n = if p.is_valid() {
                let window = |r: usize| {
                    let (top, bottom) = (v.saturating_sub(r), (v + r + 1).min(height));
                    let (left, right) = (u.saturating_sub(r), (u + r + 1).min(width));
                    let at = |k: usize, c: usize| {
                        ring.get((k % rows) * stride + c)
                            .copied()
                            .unwrap_or(WindowMoments::ZERO)
                    };
                    let mut win = at(bottom, right);
                    win.sub_wrapping(&at(top, right));
                    win.sub_wrapping(&at(bottom, left));
                    win.add_wrapping(&at(top, left));
                    win
                };
                let r = window_radius(config, depth.fx_q16, z) as usize;
                let wide = window(r);
                let rmin = config.min_radius_px as usize;
                if r > rmin {
                    // The rule's window, then one halfway to the smallest (when distinct).
                    let mid = (r + rmin) / 2;
                    let tried = [wide, window(mid)];
                    let n = if mid > rmin { 2 } else { 1 };
                    let candidates = tried.get(..n).unwrap_or(&[]);
                    choose_window(candidates, &window(rmin), config.min_neighbours)
                } else {
                    normal_from_moments(&wide, config.min_neighbours)
                }
            } else {
                Normal::UNKNOWN
            };
            known += n.is_known() as usize;
            sink(v * width + u, n);
        }
    }
    known
}

#[inline]
fn add_row(cols: &mut [WindowMoments], row: &[Point]) {
    for (c, p) in cols.iter_mut().zip(row.iter()) {
        c.add(&WindowMoments::of_point(p));
    }
}

/// `add_row(entering)` then `sub_row(leaving)` in one pass over the columns (each
/// column's sums are loaded and stored once; the integer result is the same).
#[inline]
fn swap_row(cols: &mut [WindowMoments], entering: &[Point], leaving: &[Point]) {
    for ((c, p), q) in cols.iter_mut().zip(entering.iter()).zip(leaving.iter()) {
        let mut d = WindowMoments::of_point(p);
        d.sub(&WindowMoments::of_point(q));
        c.add(&d);
    }
}

#[inline]
fn sub_row(cols: &mut [WindowMoments], row: &[Point]) {
    for (c, p) in cols.iter_mut().zip(row.iter()) {
        c.sub(&WindowMoments::of_point(p));
    }
}
