//! Integer downscaling by a factor `k` (the paper runs at 256x256 after 1024x1024 input).
//!
//! RGB: area mean of each `k x k` block per channel, rounded to nearest (ties up).
//!
//! Depth: averaging across a depth discontinuity would invent a surface between a rock and
//! the ground behind it, so a block is valid only when at least `min_valid` of its samples
//! are valid (non-zero) *and* the valid samples agree: `(max - min) * 1000 <=
//! max_spread_permille * min`. Its value is then the rounded mean of the valid samples;
//! otherwise it is 0 (invalid). Loops are bounded by the image size.

use crate::error::{check_len, Bound, BufferKind, ConfigError, Error};

/// Largest accepted factor.
pub const MAX_FACTOR: usize = 16;

/// Depth downscaling rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DepthRule {
    /// Fewest valid samples for a valid block; 0 means "more than half" (`k*k/2 + 1`).
    pub min_valid: u16,
    /// Largest spread of the valid samples, per mille of the nearest one.
    pub max_spread_permille: u16,
}

impl DepthRule {
    /// More than half the samples valid, spread at most 10 % of the range.
    pub const DEFAULT: DepthRule = DepthRule {
        min_valid: 0,
        max_spread_permille: 100,
    };
}

impl Default for DepthRule {
    fn default() -> Self {
        Self::DEFAULT
    }
}

fn check_shape(width: usize, height: usize, k: usize) -> Result<(usize, usize), Error> {
    if k == 0 || k > MAX_FACTOR {
        let b = Bound::new("downscale factor", k as f64, 1.0, MAX_FACTOR as f64);
        return Err(ConfigError::Downscale(b).into());
    }
    // Every size product below must fit in usize, also on 32-bit targets.
    let max = usize::MAX / 3 / width.max(1);
    if width == 0 || height == 0 || height > max {
        let field = if width == 0 {
            "input width (px)"
        } else {
            "input height (px)"
        };
        let v = if width == 0 { 0 } else { height };
        return Err(ConfigError::ImageSize(Bound::new(field, v as f64, 1.0, max as f64)).into());
    }
    if width % k != 0 || height % k != 0 {
        return Err(ConfigError::DownscaleDivides {
            k: k as u32,
            width: width as u32,
            height: height as u32,
        }
        .into());
    }
    Ok((width / k, height / k))
}

/// Downscales interleaved RGB8 (`width * height * 3` bytes) by `k`.
pub fn downscale_rgb(
    src: &[u8],
    width: usize,
    height: usize,
    k: usize,
    dst: &mut [u8],
) -> Result<(), Error> {
    let (ow, oh) = check_shape(width, height, k)?;
    check_len(BufferKind::Rgb, width * height * 3, src.len())?;
    check_len(BufferKind::Downscaled, ow * oh * 3, dst.len())?;
    let n = (k * k) as u32;
    for oy in 0..oh {
        for ox in 0..ow {
            let mut sum = [0u32; 3];
            for y in oy * k..(oy + 1) * k {
                let row = &src[(y * width + ox * k) * 3..(y * width + (ox + 1) * k) * 3];
                for px in row.chunks_exact(3) {
                    sum[0] += px[0] as u32;
                    sum[1] += px[1] as u32;
                    sum[2] += px[2] as u32;
                }
            }
            let o = (oy * ow + ox) * 3;
            for c in 0..3 {
                dst[o + c] = ((sum[c] + n / 2) / n) as u8;
            }
        }
    }
    Ok(())
}

/// Downscales u16 millimetre depth (0 = invalid) by `k` with `rule`.
pub fn downscale_depth(
    src: &[u16],
    width: usize,
    height: usize,
    k: usize,
    rule: &DepthRule,
    dst: &mut [u16],
) -> Result<(), Error> {
    let (ow, oh) = check_shape(width, height, k)?;
    check_len(BufferKind::Depth, width * height, src.len())?;
    check_len(BufferKind::Downscaled, ow * oh, dst.len())?;
    let need = if rule.min_valid == 0 {
        (k * k / 2 + 1) as u32
    } else {
        rule.min_valid as u32
    };
    for oy in 0..oh {
        for ox in 0..ow {
            let (mut sum, mut m, mut lo, mut hi) = (0u32, 0u32, u16::MAX, 0u16);
            for y in oy * k..(oy + 1) * k {
                for &d in &src[y * width + ox * k..y * width + (ox + 1) * k] {
                    if d != 0 {
                        sum += d as u32;
                        m += 1;
                        lo = lo.min(d);
                        hi = hi.max(d);
                    }
                }
            }
            let agree =
                m > 0 && (hi - lo) as u64 * 1000 <= rule.max_spread_permille as u64 * lo as u64;
            dst[oy * ow + ox] = if m >= need && agree {
                ((sum + m / 2) / m) as u16
            } else {
                0
            };
        }
    }
    Ok(())
}
