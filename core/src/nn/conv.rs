//! Int8 2-D convolution, stride 1, "same" zero padding: `k x k` kernels with odd `k` in
//! `1..=7` (the UNet's 3x3 with padding 1 and its 1x1 head), per-output-channel int8
//! weights, int32 bias, per-channel requantization and fused clamp, as TFLite's reference
//! `ConvPerChannel`.
//!
//! Padding taps are skipped, which is the same as padding with the input zero point
//! (real 0). Weights are OHWI, `[out][ky][kx][in]` (TFLite's layout).

use crate::error::{check_len, BufferKind, ConfigError, Error};
use crate::nn::requant::{
    dot_tile, dot_tile16, widen, BlockRequant, ChannelRequant, STRIP_LEN, TILE_CHANNELS,
    TILE_PIXELS,
};
use crate::nn::tensor::{Layout, Shape, TensorMut, TensorRef};

/// Largest supported kernel side.
pub const MAX_KERNEL_SIZE: usize = 7;

/// Scratch needed by [`conv2d`] from the caller: none. (It converts input strips into a
/// fixed stack buffer of `STRIP_LEN = 4096` `i16`, 8 KiB, whatever the layer size; a layer
/// with `k * k * in_channels > 4096` runs a slower path straight from the int8 input.)
pub const CONV2D_SCRATCH_LEN: usize = 0;

/// A convolution layer's constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Conv2d<'a> {
    /// Kernel side `k`: odd, `1..=MAX_KERNEL_SIZE`; padding is `(k - 1) / 2`.
    pub kernel_size: usize,
    /// `out_channels * k * k * in_channels` weights, OHWI; symmetric (zero point 0). The
    /// spec's range is `[-127, 127]`; -128 is accepted and computed exactly.
    pub weights: &'a [i8],
    /// Bias, requantization and activation per output channel.
    pub requant: ChannelRequant<'a>,
}

/// Multiply-accumulates of one call, counting padding taps as the usual convention does:
/// `H * W * out_channels * k * k * in_channels` (saturating).
pub fn conv2d_macs(input: Shape, out_channels: usize, kernel_size: usize) -> u64 {
    (input.height as u64)
        .saturating_mul(input.width as u64)
        .saturating_mul(out_channels as u64)
        .saturating_mul(kernel_size as u64)
        .saturating_mul(kernel_size as u64)
        .saturating_mul(input.channels as u64)
}

/// Convolves `input` into `output` (same height and width; any channel counts).
///
/// Either tensor may be a channel window of a wider buffer ([`crate::nn::Layout`]); only the
/// output window's elements are written.
///
/// Errors: unsupported kernel size, mismatched shapes, bad layouts, buffer lengths, zero
/// points, multipliers, shifts or activation range. Nothing is written on error.
pub fn conv2d(conv: &Conv2d<'_>, input: TensorRef<'_>, output: TensorMut<'_>) -> Result<(), Error> {
    let k = conv.kernel_size;
    if k == 0 || k % 2 == 0 || k > MAX_KERNEL_SIZE {
        return Err(ConfigError::KernelSize.into());
    }
    input.check(BufferKind::NnInput)?;
    output.check(BufferKind::NnOutput)?;
    let (is, os) = (input.shape(), output.shape());
    if is.height != os.height || is.width != os.width {
        return Err(ConfigError::TensorShape.into());
    }
    let (h, w, cin, cout) = (is.height, is.width, is.channels, os.channels);
    let per_out = (k * k).checked_mul(cin).ok_or(ConfigError::TensorShape)?;
    let n_weights = per_out.checked_mul(cout).ok_or(ConfigError::TensorShape)?;
    check_len(BufferKind::Weights, n_weights, conv.weights.len())?;
    conv.requant.check(cout)?;

    let pad = k / 2;
    let zp = input.zero_point as i16;
    let ctx = ConvCtx {
        x: input.data,
        il: input.layout,
        w: conv.weights,
        k,
        pad,
        h,
        wd: w,
        cin,
        per_out,
        zp,
        dense: input.layout.is_dense(),
    };
    let ol = output.layout;
    let out = output.data;
    // Output columns per strip: the strip holds k rows of (columns + 2 pad) pixels.
    let strip_cols = STRIP_LEN / (k * cin).max(1);
    if strip_cols > 2 * pad {
        conv_strips(
            &ctx,
            &conv.requant,
            strip_cols - 2 * pad,
            cout,
            out,
            ol,
            output.zero_point,
        );
        return Ok(());
    }
    // Inputs too deep for the strip buffer: the same sums straight from the int8 input.
    let mut oc = 0;
    while oc + TILE_CHANNELS <= cout {
        conv_channels::<TILE_CHANNELS>(&ctx, &conv.requant, oc, out, ol, output.zero_point);
        oc += TILE_CHANNELS;
    }
    while oc < cout {
        conv_channels::<1>(&ctx, &conv.requant, oc, out, ol, output.zero_point);
        oc += 1;
    }
    Ok(())
}

/// The main path: each output row is done in strips of `tw` output columns. A strip's
/// input rows, `x - zp` in `i16` with the padding columns set to 0 (real zero, the same as
/// skipping them), are converted once into a stack buffer of [`STRIP_LEN`] elements and
/// used by every output channel; each kernel row of a pixel is then one contiguous run of
/// `k * cin` in both the strip and the OHWI weights, and every pixel takes the same tiled
/// path (no border cases but the rows above and below the image, which are skipped).
fn conv_strips(
    c: &ConvCtx<'_>,
    rq: &ChannelRequant<'_>,
    tw: usize,
    cout: usize,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) {
    let (k, pad, w, cin) = (c.k, c.pad, c.wd, c.cin);
    let mut strip = [0i16; STRIP_LEN];
    for oy in 0..c.h {
        let ky_lo = pad.saturating_sub(oy);
        let ky_hi = k.min(c.h + pad - oy);
        let mut x0 = 0;
        while x0 < w {
            let x1 = w.min(x0 + tw);
            let cols = x1 - x0 + 2 * pad;
            let row = cols * cin;
            for ky in ky_lo..ky_hi {
                let iy = oy + ky - pad;
                let dst = &mut strip[ky * row..(ky + 1) * row];
                for col in 0..cols {
                    let d = &mut dst[col * cin..(col + 1) * cin];
                    // Input column x0 + col - pad, when inside the image.
                    match (x0 + col).checked_sub(pad) {
                        Some(ix) if ix < w => {
                            let s = (iy * w + ix) * c.il.stride + c.il.offset;
                            widen(&c.x[s..s + cin], c.zp, d);
                        }
                        _ => d.fill(0),
                    }
                }
            }
            let strip: &[i16] = &strip;
            let mut oc = 0;
            while oc + TILE_CHANNELS <= cout {
                strip_channels::<TILE_CHANNELS>(c, rq, strip, oc, oy, x0, x1, out, ol, zp_out);
                oc += TILE_CHANNELS;
            }
            while oc < cout {
                strip_channels::<1>(c, rq, strip, oc, oy, x0, x1, out, ol, zp_out);
                oc += 1;
            }
            x0 = x1;
        }
    }
}

/// Output channels `oc0..oc0 + Q` of pixels `(oy, x0..x1)` from a converted strip.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn strip_channels<const Q: usize>(
    c: &ConvCtx<'_>,
    rq: &ChannelRequant<'_>,
    strip: &[i16],
    oc0: usize,
    oy: usize,
    x0: usize,
    x1: usize,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) {
    let params = BlockRequant::<Q>::new(rq, oc0, zp_out);
    let (k, pad, cin) = (c.k, c.pad, c.cin);
    let ky_lo = pad.saturating_sub(oy);
    let ky_hi = k.min(c.h + pad - oy);
    let row = (x1 - x0 + 2 * pad) * cin;
    let n = k * cin;
    let mut ox = x0;
    while ox < x1 {
        let ob0 = (oy * c.wd + ox) * ol.stride + ol.offset + oc0;
        if ox + TILE_PIXELS <= x1 {
            let mut acc = [[0i32; Q]; TILE_PIXELS];
            for ky in ky_lo..ky_hi {
                let xo = core::array::from_fn(|p| ky * row + (ox - x0 + p) * cin);
                let wo = core::array::from_fn(|q| (oc0 + q) * c.per_out + ky * n);
                dot_tile16::<TILE_PIXELS, Q>(strip, xo, c.w, wo, n, &mut acc);
            }
            for (p, a) in acc.iter().enumerate() {
                let ob = ob0 + p * ol.stride;
                params.store(a, &mut out[ob..ob + Q]);
            }
            ox += TILE_PIXELS;
        } else {
            let mut acc = [[0i32; Q]; 1];
            for ky in ky_lo..ky_hi {
                let xo = [ky * row + (ox - x0) * cin];
                let wo = core::array::from_fn(|q| (oc0 + q) * c.per_out + ky * n);
                dot_tile16::<1, Q>(strip, xo, c.w, wo, n, &mut acc);
            }
            params.store(&acc[0], &mut out[ob0..ob0 + Q]);
            ox += 1;
        }
    }
}

/// The checked constants of one [`conv2d`] call.
struct ConvCtx<'a> {
    x: &'a [i8],
    il: Layout,
    w: &'a [i8],
    k: usize,
    pad: usize,
    h: usize,
    wd: usize,
    cin: usize,
    per_out: usize,
    zp: i16,
    dense: bool,
}

/// Output channels `oc0..oc0 + Q` of every pixel: tiles of [`TILE_PIXELS`] pixels where
/// the whole kernel row lies inside the image, single pixels elsewhere (borders and the
/// rest of a row).
fn conv_channels<const Q: usize>(
    c: &ConvCtx<'_>,
    rq: &ChannelRequant<'_>,
    oc0: usize,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) {
    let params = BlockRequant::<Q>::new(rq, oc0, zp_out);
    let (k, pad, w) = (c.k, c.pad, c.wd);
    // Columns whose kernel row is whole: ox in [pad, w - pad).
    let full_hi = w.saturating_sub(pad);
    for oy in 0..c.h {
        let mut ox = 0;
        while ox < w {
            if ox >= pad && ox + TILE_PIXELS <= full_hi {
                let acc = conv_tile::<TILE_PIXELS, Q>(c, oc0, oy, ox, 0, k);
                for (p, a) in acc.iter().enumerate() {
                    let ob = (oy * w + ox + p) * ol.stride + ol.offset + oc0;
                    params.store(a, &mut out[ob..ob + Q]);
                }
                ox += TILE_PIXELS;
            } else {
                let kx_lo = pad.saturating_sub(ox);
                let kx_hi = k.min(w + pad - ox);
                let acc = conv_tile::<1, Q>(c, oc0, oy, ox, kx_lo, kx_hi);
                let ob = (oy * w + ox) * ol.stride + ol.offset + oc0;
                params.store(&acc[0], &mut out[ob..ob + Q]);
                ox += 1;
            }
        }
    }
}

/// Accumulators of output channels `oc0..oc0 + Q` at pixels `(oy, ox + p)`, `p < P`, over
/// kernel columns `kx_lo..kx_hi` (inside the image for all `P` pixels) and the kernel
/// rows inside the image. Padding taps are skipped (real zero).
#[inline(always)]
fn conv_tile<const P: usize, const Q: usize>(
    c: &ConvCtx<'_>,
    oc0: usize,
    oy: usize,
    ox: usize,
    kx_lo: usize,
    kx_hi: usize,
) -> [[i32; Q]; P] {
    let (k, pad, cin, stride) = (c.k, c.pad, c.cin, c.il.stride);
    let ky_lo = pad.saturating_sub(oy);
    let ky_hi = k.min(c.h + pad - oy);
    let taps = kx_hi - kx_lo;
    let ix0 = ox + kx_lo - pad;
    let mut acc = [[0i32; Q]; P];
    for ky in ky_lo..ky_hi {
        let iy = oy + ky - pad;
        let ib = (iy * c.wd + ix0) * stride + c.il.offset;
        let wb = (ky * k + kx_lo) * cin;
        let wo: [usize; Q] = core::array::from_fn(|q| (oc0 + q) * c.per_out + wb);
        if c.dense {
            // The row's taps are contiguous in both input and weights.
            let xo: [usize; P] = core::array::from_fn(|p| ib + p * stride);
            dot_tile::<P, Q>(c.x, xo, c.w, wo, taps * cin, c.zp, &mut acc);
        } else {
            for t in 0..taps {
                let xo: [usize; P] = core::array::from_fn(|p| ib + (p + t) * stride);
                let wt: [usize; Q] = core::array::from_fn(|q| wo[q] + t * cin);
                dot_tile::<P, Q>(c.x, xo, c.w, wt, cin, c.zp, &mut acc);
            }
        }
    }
    acc
}
