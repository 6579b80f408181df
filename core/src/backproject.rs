//! Back-projection: REP-118 depth (u16 millimetres, 0 = invalid) to points in `base_link`.
//!
//! For pixel `(u, v)` with depth `d` mm, the exact point is
//! `p = d * R * [(u - cx)/fx, (v - cy)/fy, 1] + t`, with the Q16/Q30 configuration values
//! read as exact reals. The core computes the ray `R * [...]` in Q30 (`i64`) as a per-column
//! term plus a per-row term, each rounded to nearest, so the ray is within `2^-30` of
//! exact; then `d * ray` is rounded to the nearest millimetre (ties away from zero) and `t`
//! is added. The result is therefore the correctly rounded millimetre except within
//! `65535 * 2^-30 < 7e-5` mm of a rounding tie.
//!
//! A point is invalid ([`Point::INVALID`]) when its depth is 0 or any coordinate would
//! exceed [`MAX_COORD_MM`] in magnitude (the bound that keeps the normal estimator's exact
//! integer moments inside `i64`).

use core::num::NonZeroU64;

use crate::camera::Camera;
use crate::error::{check_len, check_scratch, BufferKind, Error};
use crate::fixed::{div_round, shr_round};

/// Largest accepted coordinate magnitude, millimetres (about 1 km).
pub const MAX_COORD_MM: i32 = 1 << 20;

/// A point in `base_link`, integer millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Point {
    /// Forward, mm.
    pub x: i32,
    /// Left, mm.
    pub y: i32,
    /// Up, mm.
    pub z: i32,
}

impl Point {
    /// No point (invalid depth or out of range).
    pub const INVALID: Point = Point {
        x: i32::MIN,
        y: i32::MIN,
        z: i32::MIN,
    };

    /// Whether the point holds a real position.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.x != i32::MIN
    }
}

/// The element of [`backproject`]'s scratch: a column's Q30 ray terms.
pub type RayTerm = [i64; 3];

/// Scratch for [`backproject`], in [`RayTerm`]s: one per image column.
pub fn backproject_scratch_len(camera: &Camera) -> usize {
    camera.intrinsics.width as usize
}

/// `R * e * (x_q16 - c_q16) / f_q16` in Q30 for axis column `col` of `R`.
#[inline]
fn axis_term(camera: &Camera, col: usize, offset_q16: i64, f_q16: NonZeroU64) -> [i64; 3] {
    let r = &camera.extrinsics.rotation_q30;
    let mut out = [0i64; 3];
    for (i, o) in out.iter_mut().enumerate() {
        // |r| <= 2^30, |offset| < 2^30 (3 image sizes in Q16): product < 2^60.
        *o = div_round(r[i][col] as i64 * offset_q16, f_q16);
    }
    out
}

/// Back-projects a whole depth image into `points` (row-major, one per pixel).
///
/// Returns the number of valid points. `scratch` needs [`backproject_scratch_len`]
/// entries or more.
pub fn backproject(
    camera: &Camera,
    depth: &[u16],
    scratch: &mut [[i64; 3]],
    points: &mut [Point],
) -> Result<usize, Error> {
    let proven = camera.intrinsics.validated()?;
    camera.extrinsics.validate()?;
    let intr = &camera.intrinsics;
    let (w, h) = (proven.width.get(), intr.height as usize);
    check_len(BufferKind::Depth, w * h, depth.len())?;
    check_len(BufferKind::Points, w * h, points.len())?;
    check_scratch(w, scratch.len())?;
    let cols = &mut scratch[..w];
    for (u, c) in cols.iter_mut().enumerate() {
        *c = axis_term(
            camera,
            0,
            ((u as i64) << 16) - intr.cx_q16 as i64,
            proven.fx_q16,
        );
    }
    let r = &camera.extrinsics.rotation_q30;
    let t = &camera.extrinsics.translation_mm;
    let mut valid = 0usize;
    for (v, (drow, prow)) in depth
        .chunks_exact(w)
        .zip(points.chunks_exact_mut(w))
        .enumerate()
    {
        let yterm = axis_term(
            camera,
            1,
            ((v as i64) << 16) - intr.cy_q16 as i64,
            proven.fy_q16,
        );
        let row = [
            yterm[0] + r[0][2] as i64,
            yterm[1] + r[1][2] as i64,
            yterm[2] + r[2][2] as i64,
        ];
        for ((&d, p), c) in drow.iter().zip(prow.iter_mut()).zip(cols.iter()) {
            *p = point_from_ray(d, [c[0] + row[0], c[1] + row[1], c[2] + row[2]], t);
            valid += p.is_valid() as usize;
        }
    }
    Ok(valid)
}

/// `round(d * ray / 2^30) + t`, or invalid.
#[inline]
fn point_from_ray(d: u16, ray: [i64; 3], t: &[i32; 3]) -> Point {
    if d == 0 {
        return Point::INVALID;
    }
    let d = d as i64;
    let mut c = [0i64; 3];
    for i in 0..3 {
        // |ray| < 2^44 (see axis_term), d < 2^16: product < 2^60.
        c[i] = shr_round(d * ray[i], 30) + t[i] as i64;
        if c[i].abs() > MAX_COORD_MM as i64 {
            return Point::INVALID;
        }
    }
    Point {
        x: c[0] as i32,
        y: c[1] as i32,
        z: c[2] as i32,
    }
}

/// Back-projects one pixel (same arithmetic as [`backproject`]); for tests and tools.
/// A focal length below 1 px (a camera that fails validation) gives [`Point::INVALID`]:
/// there is no ray to follow.
pub fn backproject_pixel(camera: &Camera, u: u16, v: u16, d: u16) -> Point {
    let intr = &camera.intrinsics;
    let focal = |q: i32| u64::try_from(q).ok().and_then(NonZeroU64::new);
    let (Some(fx), Some(fy)) = (focal(intr.fx_q16), focal(intr.fy_q16)) else {
        return Point::INVALID;
    };
    let c = axis_term(camera, 0, ((u as i64) << 16) - intr.cx_q16 as i64, fx);
    let y = axis_term(camera, 1, ((v as i64) << 16) - intr.cy_q16 as i64, fy);
    let r = &camera.extrinsics.rotation_q30;
    let ray = [
        c[0] + y[0] + r[0][2] as i64,
        c[1] + y[1] + r[1][2] as i64,
        c[2] + y[2] + r[2][2] as i64,
    ];
    point_from_ray(d, ray, &camera.extrinsics.translation_mm)
}
