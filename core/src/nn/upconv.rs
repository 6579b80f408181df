//! Int8 transposed convolution, kernel 2x2, stride 2, no padding (PyTorch's
//! `ConvTranspose2d(kernel_size=2, stride=2)`): each input pixel scatters into its own 2x2
//! output block, per-channel requantization as [`crate::nn::conv`].
//!
//! The blocks do not overlap, so each output pixel `(oy, ox)` takes exactly one input pixel
//! `(oy / 2, ox / 2)` and one kernel tap `(oy % 2, ox % 2)`: computed here as that gather,
//! which needs no int32 scratch (TFLite's reference scatters into one) and gives the same
//! integers. Weights are OHWI, `[out][ky][kx][in]`.

use crate::error::{check_len, BufferKind, ConfigError, Error};
use crate::nn::requant::{dot_offset, ChannelRequant};
use crate::nn::tensor::{Shape, TensorMut, TensorRef};

/// Scratch needed by [`transpose_conv_2x2`]: none.
pub const TRANSPOSE_CONV_2X2_SCRATCH_LEN: usize = 0;

/// A transposed-convolution layer's constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TransposeConv2x2<'a> {
    /// `out_channels * 2 * 2 * in_channels` weights, OHWI, symmetric.
    pub weights: &'a [i8],
    /// Bias, requantization and activation per output channel.
    pub requant: ChannelRequant<'a>,
}

/// Multiply-accumulates of one call: `4 * H * W * out_channels * in_channels` (saturating).
pub fn transpose_conv_2x2_macs(input: Shape, out_channels: usize) -> u64 {
    4u64.saturating_mul(input.height as u64)
        .saturating_mul(input.width as u64)
        .saturating_mul(out_channels as u64)
        .saturating_mul(input.channels as u64)
}

/// Up-samples `input` (`H x W x Cin`) into `output` (`2H x 2W x Cout`).
///
/// Either tensor may be a channel window ([`crate::nn::Layout`]). Errors as
/// [`crate::nn::conv2d`]; nothing is written on error.
pub fn transpose_conv_2x2(
    up: &TransposeConv2x2<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    input.check(BufferKind::NnInput)?;
    output.check(BufferKind::NnOutput)?;
    let (is, os) = (input.shape(), output.shape());
    if Some(os.height) != is.height.checked_mul(2) || Some(os.width) != is.width.checked_mul(2) {
        return Err(ConfigError::TensorShape.into());
    }
    let (w, cin, cout) = (is.width, is.channels, os.channels);
    let per_out = cin.checked_mul(4).ok_or(ConfigError::TensorShape)?;
    let n_weights = per_out.checked_mul(cout).ok_or(ConfigError::TensorShape)?;
    check_len(BufferKind::Weights, n_weights, up.weights.len())?;
    up.requant.check(cout)?;

    let offset = -input.zero_point;
    let (x, il) = (input.data, input.layout);
    let ol = output.layout;
    let out = output.data;
    for oy in 0..os.height {
        let (iy, ky) = (oy / 2, oy % 2);
        for ox in 0..os.width {
            let (ix, kx) = (ox / 2, ox % 2);
            let ib = (iy * w + ix) * il.stride + il.offset;
            let xs = &x[ib..ib + cin];
            let ob = (oy * os.width + ox) * ol.stride + ol.offset;
            let tap = (ky * 2 + kx) * cin;
            for (oc, o) in out[ob..ob + cout].iter_mut().enumerate() {
                let wi = oc * per_out + tap;
                let acc = dot_offset(xs, &up.weights[wi..wi + cin], offset);
                *o = up.requant.output(oc, acc, output.zero_point);
            }
        }
    }
    Ok(())
}
