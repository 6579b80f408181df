//! Slope: the angle between a surface normal and +Z, as a binary [`Angle`].
//!
//! `slope = atan2(sqrt(nx^2 + ny^2), nz)`, in `[0, 90 deg]` for oriented normals (`nz >= 0`)
//! and `[0, 180 deg]` for any direction. Integer only: one square root
//! ([`crate::fixed::sqrt_approx_u64`], relative error below `2^-28`) and one first-quadrant arctangent
//! ([`crate::fixed::atan2_first_quadrant`], error below 1e-7 rad). The direction need not
//! be unit length. Unknown normals give [`Angle::UNKNOWN`].

use crate::angle::Angle;
use crate::error::{check_len, BufferKind, Error};
use crate::fixed::{atan2_first_quadrant, sqrt_approx_u64};
use crate::normals::Normal;

/// Slope of one normal.
#[inline]
pub fn slope_of(n: &Normal) -> Angle {
    if !n.is_known() {
        return Angle::UNKNOWN;
    }
    let [x, y, z] = n.v;
    // Scale short directions up (exactly, by a power of two) so the square root keeps
    // about 30 significant bits whatever the input's length.
    let top = x.unsigned_abs().max(y.unsigned_abs()).max(z.unsigned_abs()) as u64;
    let up = 30u32.saturating_sub(crate::fixed::bit_length(top));
    let (x, y, zz) = (
        (x as i64) << up,
        (y as i64) << up,
        (z.unsigned_abs() as u64) << up,
    );
    // |x|, |y| <= 2^31: the sum of squares is below 2^63.
    let h = sqrt_approx_u64((x * x + y * y) as u64);
    let a = atan2_first_quadrant(h, zz);
    if z >= 0 {
        a
    } else {
        Angle(Angle::HALF.0 - a.0)
    }
}

/// Slope of every normal.
pub fn slopes(normals: &[Normal], out: &mut [Angle]) -> Result<(), Error> {
    check_len(BufferKind::Slopes, normals.len(), out.len())?;
    for (o, n) in out.iter_mut().zip(normals.iter()) {
        *o = slope_of(n);
    }
    Ok(())
}
