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
    /// Window radius `r` in pixels (window `(2r+1)^2`), `1..=MAX_RADIUS`.
    pub radius_px: u8,
    /// Fewest valid points in the window for a normal, `3..=(2r+1)^2`.
    pub min_neighbours: u16,
}

impl NormalConfig {
    /// `r = 2` (5x5) and at least 13 of the 25 points (more than half).
    pub const DEFAULT: NormalConfig = NormalConfig {
        radius_px: 2,
        min_neighbours: 13,
    };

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
        let side = 2 * self.radius_px as u16 + 1;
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
#[inline]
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

/// Scratch for [`estimate_normals`]: one [`WindowMoments`] per image column.
pub fn normals_scratch_len(width: usize) -> usize {
    width
}

/// Estimates one oriented normal per pixel of a `width` x `height` organised cloud.
///
/// Returns the number of known normals.
pub fn estimate_normals(
    points: &[Point],
    width: usize,
    height: usize,
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    normals: &mut [Normal],
) -> Result<usize, Error> {
    let out_len = normals.len();
    walk(
        points,
        width,
        height,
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
    width: usize,
    height: usize,
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    sink: F,
) -> Result<usize, Error> {
    walk(points, width, height, config, scratch, None, sink)
}

/// The window walk behind both; `out_len` is checked against the pixel count with the
/// other shapes, before any output.
fn walk<F: FnMut(usize, Normal)>(
    points: &[Point],
    width: usize,
    height: usize,
    config: &NormalConfig,
    scratch: &mut [WindowMoments],
    out_len: Option<usize>,
    mut sink: F,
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
    if let Some(n) = out_len {
        check_len(BufferKind::Normals, width * height, n)?;
    }
    check_scratch(width, scratch.len())?;
    let cols = scratch.get_mut(..width).ok_or(Error::BufferLength {
        buffer: BufferKind::Scratch,
        expected: width,
        actual: 0,
    })?;
    let r = config.radius_px as usize;
    let Some(w) = core::num::NonZeroUsize::new(width) else {
        return Err(
            ConfigError::ImageSize(Bound::new("image width (px)", 0.0, 1.0, max as f64)).into(),
        );
    };
    let row_at = |v: usize| points.get(v * width..(v + 1) * width);
    cols.fill(WindowMoments::ZERO);
    // Rows 0..r enter before the first output row.
    for row in points.chunks_exact(w.get()).take(r) {
        add_row(cols, row);
    }
    let mut known = 0usize;
    for (v, prow) in points.chunks_exact(w.get()).enumerate() {
        // The row r below enters (none past the bottom); the row r + 1 above leaves.
        if let Some(entering) = row_at(v + r) {
            add_row(cols, entering);
        }
        if let Some(leaving) = v.checked_sub(r + 1).and_then(row_at) {
            sub_row(cols, leaving);
        }
        let mut win = WindowMoments::ZERO;
        for c in cols.iter().take(r) {
            win.add(c);
        }
        for (u, p) in prow.iter().enumerate() {
            if let Some(c) = cols.get(u + r) {
                win.add(c);
            }
            if let Some(c) = u.checked_sub(r + 1).and_then(|k| cols.get(k)) {
                win.sub(c);
            }
            let n = if p.is_valid() {
                normal_from_moments(&win, config.min_neighbours)
            } else {
                Normal::UNKNOWN
            };
            known += n.is_known() as usize;
            sink(v * width + u, n);
        }
    }
    Ok(known)
}

#[inline]
fn add_row(cols: &mut [WindowMoments], row: &[Point]) {
    for (c, p) in cols.iter_mut().zip(row.iter()) {
        c.add(&WindowMoments::of_point(p));
    }
}

#[inline]
fn sub_row(cols: &mut [WindowMoments], row: &[Point]) {
    for (c, p) in cols.iter_mut().zip(row.iter()) {
        c.sub(&WindowMoments::of_point(p));
    }
}
