//! Int8 2-D convolution, stride 1, "same" zero padding: `k x k` kernels with odd `k` in
//! `1..=7` (the UNet's 3x3 with padding 1 and its 1x1 head), per-output-channel int8
//! weights, int32 bias, per-channel requantization and fused clamp, as TFLite's reference
//! `ConvPerChannel`.
//!
//! Padding taps are skipped, which is the same as padding with the input zero point
//! (real 0). Weights are OHWI, `[out][ky][kx][in]` (TFLite's layout).

use crate::error::{check_len, BufferKind, ConfigError, Error};
use crate::nn::requant::{dot_offset, ChannelRequant};
use crate::nn::tensor::{Shape, TensorMut, TensorRef};

/// Largest supported kernel side.
pub const MAX_KERNEL_SIZE: usize = 7;

/// Scratch needed by [`conv2d`]: none.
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
    let offset = -input.zero_point;
    let (x, il) = (input.data, input.layout);
    let ol = output.layout;
    let out = output.data;
    let dense = il.is_dense();
    for oy in 0..h {
        // Rows of the kernel that land inside the image: iy = oy + ky - pad in [0, h).
        let ky_lo = pad.saturating_sub(oy);
        let ky_hi = k.min(h + pad - oy);
        for ox in 0..w {
            let kx_lo = pad.saturating_sub(ox);
            let kx_hi = k.min(w + pad - ox);
            let taps = kx_hi - kx_lo;
            let ix0 = ox + kx_lo - pad;
            let ob = (oy * w + ox) * ol.stride + ol.offset;
            for (oc, o) in out[ob..ob + cout].iter_mut().enumerate() {
                let wk = &conv.weights[oc * per_out..(oc + 1) * per_out];
                let mut acc = 0i32;
                for ky in ky_lo..ky_hi {
                    let iy = oy + ky - pad;
                    let ib = (iy * w + ix0) * il.stride + il.offset;
                    let wb = (ky * k + kx_lo) * cin;
                    if dense {
                        // The row's taps are contiguous in both input and weights.
                        let n = taps * cin;
                        acc = acc.wrapping_add(dot_offset(&x[ib..ib + n], &wk[wb..wb + n], offset));
                    } else {
                        for t in 0..taps {
                            let xi = ib + t * il.stride;
                            let wi = wb + t * cin;
                            acc = acc.wrapping_add(dot_offset(
                                &x[xi..xi + cin],
                                &wk[wi..wi + cin],
                                offset,
                            ));
                        }
                    }
                }
                *o = conv.requant.output(oc, acc, output.zero_point);
            }
        }
    }
    Ok(())
}
