//! Channel concatenation of int8 tensors that share the output's scale and zero point (the
//! spec requires it for concatenation inputs), so concatenating is copying.
//!
//! Three ways for an engine, cheapest first:
//! - no call at all: the producers write their outputs straight into channel windows of the
//!   concatenated buffer ([`crate::nn::Layout::window`]);
//! - [`copy_channels`]: copy one tensor into its window of a preallocated output;
//! - [`concat_channels`]: copy two tensors into `[a | b]`.

use crate::error::{BufferKind, ConfigError, Error};
use crate::nn::tensor::{Layout, Shape, TensorMut, TensorRef};

/// Copies `src` into `dst`'s window. Shapes and zero points must be equal.
///
/// Either may be a channel window; `dst`'s other channels are left untouched.
pub fn copy_channels(src: TensorRef<'_>, dst: TensorMut<'_>) -> Result<(), Error> {
    src.check(BufferKind::NnInput)?;
    dst.check(BufferKind::NnOutput)?;
    if src.shape() != dst.shape() {
        return Err(ConfigError::TensorShape.into());
    }
    if src.zero_point != dst.zero_point {
        return Err(ConfigError::QuantMismatch {
            input: src.zero_point,
            output: dst.zero_point,
        }
        .into());
    }
    copy_checked(src.data, src.layout, dst.data, dst.layout);
    Ok(())
}

/// Writes `[a | b]` (channels of `a`, then of `b`) into `output`: same height and width,
/// `output` channels = `a` channels + `b` channels, all zero points equal.
///
/// Any of the three may be a channel window.
pub fn concat_channels(
    a: TensorRef<'_>,
    b: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    a.check(BufferKind::NnInput)?;
    b.check(BufferKind::NnInput2)?;
    output.check(BufferKind::NnOutput)?;
    let (sa, sb, so) = (a.shape(), b.shape(), output.shape());
    if sa.height != so.height
        || sa.width != so.width
        || sb.height != so.height
        || sb.width != so.width
        || sa.channels.checked_add(sb.channels) != Some(so.channels)
    {
        return Err(ConfigError::TensorShape.into());
    }
    for input in [a.zero_point, b.zero_point] {
        if input != output.zero_point {
            return Err(ConfigError::QuantMismatch {
                input,
                output: output.zero_point,
            }
            .into());
        }
    }
    let ol = output.layout;
    // The two halves as windows of the output buffer (they fit: the output's layout was
    // checked and sa.channels + sb.channels = so.channels).
    let wa = Layout::window(
        Shape::new(so.height, so.width, sa.channels),
        ol.stride,
        ol.offset,
    );
    let wb = Layout::window(
        Shape::new(so.height, so.width, sb.channels),
        ol.stride,
        ol.offset + sa.channels,
    );
    copy_checked(a.data, a.layout, output.data, wa);
    copy_checked(b.data, b.layout, output.data, wb);
    Ok(())
}

/// Per-pixel copy between two checked layouts of the same shape.
fn copy_checked(src: &[i8], sl: Layout, dst: &mut [i8], dl: Layout) {
    if sl.is_dense() && dl.is_dense() {
        // Checked to the same length: one contiguous copy.
        for (d, &s) in dst.iter_mut().zip(src) {
            *d = s;
        }
        return;
    }
    for (d, s) in dl.pixel_runs_mut(dst).zip(sl.pixel_runs(src)) {
        for (d, &s) in d.iter_mut().zip(s) {
            *d = s;
        }
    }
}
