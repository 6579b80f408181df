//! Integer downscaling by a factor `k` (the paper runs at 256x256 after 1024x1024 input).
//!
//! RGB: area mean of each `k x k` block per channel, rounded to nearest (ties up).
//!
//! Depth: averaging across a depth discontinuity would invent a surface between a rock and
//! the ground behind it, so a block is valid only when at least `min_valid` of its samples
//! are valid (non-zero) *and* the valid samples agree: `(max - min) * 1000 <=
//! max_spread_permille * min`. Its value is then the rounded mean of the valid samples;
//! otherwise it is 0 (invalid). Loops are bounded by the image size.

use core::num::{NonZeroU32, NonZeroUsize};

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

/// The checked sizes of one downscaling: input row and factor as chunk lengths their type
/// proves non-zero, and the output width and height.
struct Blocks {
    width: NonZeroUsize,
    k: NonZeroUsize,
    out_width: NonZeroUsize,
    out_height: usize,
}

fn check_shape(width: usize, height: usize, k: usize) -> Result<Blocks, Error> {
    let Some(kz) = NonZeroUsize::new(k).filter(|_| k <= MAX_FACTOR) else {
        let b = Bound::new("downscale factor", k as f64, 1.0, MAX_FACTOR as f64);
        return Err(ConfigError::Downscale(b).into());
    };
    // Every size product below must fit in usize, also on 32-bit targets.
    let max = usize::MAX / 3 / width.max(1);
    let (Some(wz), true) = (NonZeroUsize::new(width), height != 0 && height <= max) else {
        let field = if width == 0 {
            "input width (px)"
        } else {
            "input height (px)"
        };
        let v = if width == 0 { 0 } else { height };
        return Err(ConfigError::ImageSize(Bound::new(field, v as f64, 1.0, max as f64)).into());
    };
    // Whole blocks only, and at least one: then the output sizes are non-zero too.
    let (Some(ow), Some(oh), 0, 0) = (
        NonZeroUsize::new(width / kz),
        NonZeroUsize::new(height / kz),
        width % kz,
        height % kz,
    ) else {
        return Err(ConfigError::DownscaleDivides {
            k: k as u32,
            width: width as u32,
            height: height as u32,
        }
        .into());
    };
    Ok(Blocks {
        width: wz,
        k: kz,
        out_width: ow,
        out_height: oh.get(),
    })
}

/// `n` elements of `c` channels as a chunk length (`n`, `c` non-zero; the product was
/// bounded by [`check_shape`], so it does not wrap to zero).
fn times(n: NonZeroUsize, c: NonZeroUsize) -> NonZeroUsize {
    n.saturating_mul(c)
}

/// Downscales interleaved RGB8 (`width * height * 3` bytes) by `k`.
pub fn downscale_rgb(
    src: &[u8],
    width: usize,
    height: usize,
    k: usize,
    dst: &mut [u8],
) -> Result<(), Error> {
    let b = check_shape(width, height, k)?;
    check_len(BufferKind::Rgb, width * height * 3, src.len())?;
    check_len(
        BufferKind::Downscaled,
        b.out_width.get() * b.out_height * 3,
        dst.len(),
    )?;
    let n = (k * k) as u32;
    let rgb = NonZeroUsize::MIN.saturating_add(2);
    let row = times(b.width, rgb).get();
    let block = times(b.k, rgb).get();
    // A band is the k input rows of one output row; each of its rows holds one k-pixel block
    // per output pixel, so output pixel `ox` sums block `ox` of every row of its band.
    for (band, out_row) in src
        .chunks_exact(times(b.k, times(b.width, rgb)).get())
        .zip(dst.chunks_exact_mut(times(b.out_width, rgb).get()))
    {
        for (ox, out) in out_row.chunks_exact_mut(3).enumerate() {
            let mut sum = [0u32; 3];
            for blk in band
                .chunks_exact(row)
                .filter_map(|r| r.chunks_exact(block).nth(ox))
            {
                for px in blk.chunks_exact(3) {
                    for (s, &v) in sum.iter_mut().zip(px) {
                        *s += v as u32;
                    }
                }
            }
            for (o, s) in out.iter_mut().zip(sum) {
                *o = ((s + n / 2) / n) as u8;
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
    let b = check_shape(width, height, k)?;
    check_len(BufferKind::Depth, width * height, src.len())?;
    check_len(
        BufferKind::Downscaled,
        b.out_width.get() * b.out_height,
        dst.len(),
    )?;
    let need = if rule.min_valid == 0 {
        (k * k / 2 + 1) as u32
    } else {
        rule.min_valid as u32
    };
    for (band, out_row) in src
        .chunks_exact(times(b.k, b.width).get())
        .zip(dst.chunks_exact_mut(b.out_width.get()))
    {
        for (ox, out) in out_row.iter_mut().enumerate() {
            let (mut sum, mut m, mut lo, mut hi) = (0u32, 0u32, u16::MAX, 0u16);
            let blocks = band
                .chunks_exact(b.width.get())
                .filter_map(|r| r.chunks_exact(b.k.get()).nth(ox));
            for &d in blocks.flatten() {
                if d != 0 {
                    sum += d as u32;
                    m += 1;
                    lo = lo.min(d);
                    hi = hi.max(d);
                }
            }
            let agree =
                m > 0 && (hi - lo) as u64 * 1000 <= rule.max_spread_permille as u64 * lo as u64;
            *out = match NonZeroU32::new(m) {
                Some(mz) if m >= need && agree => ((sum + m / 2) / mz) as u16,
                _ => 0,
            };
        }
    }
    Ok(())
}
