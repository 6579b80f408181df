//! Int8 max-pool, 2x2 window, stride 2, no padding (PyTorch's `MaxPool2d(2)`, TFLite's
//! `MAX_POOL_2D` with VALID padding). Input and output share scale and zero point (the spec
//! requires it), so the pooled value is the plain int8 maximum; an odd last row or column is
//! dropped (floor), as both frameworks do.

use crate::error::{BufferKind, ConfigError, Error};
use crate::nn::tensor::{Shape, TensorMut, TensorRef};

/// The output shape of pooling `input`: `(H / 2, W / 2, C)`, or `None` when `H` or `W` is
/// below 2.
pub const fn max_pool_2x2_output_shape(input: Shape) -> Option<Shape> {
    if input.height < 2 || input.width < 2 {
        None
    } else {
        Some(Shape::new(
            input.height / 2,
            input.width / 2,
            input.channels,
        ))
    }
}

/// Comparisons of one call: 3 per output element (saturating).
pub fn max_pool_2x2_ops(input: Shape) -> u64 {
    3u64.saturating_mul((input.height / 2) as u64)
        .saturating_mul((input.width / 2) as u64)
        .saturating_mul(input.channels as u64)
}

/// Pools `input` into `output` (`(H / 2, W / 2, C)`, same zero point).
///
/// Either tensor may be a channel window ([`crate::nn::Layout`]). Errors: shapes, layouts,
/// lengths, zero points out of range or different ([`ConfigError::QuantMismatch`]).
pub fn max_pool_2x2(input: TensorRef<'_>, output: TensorMut<'_>) -> Result<(), Error> {
    input.check(BufferKind::NnInput)?;
    output.check(BufferKind::NnOutput)?;
    if max_pool_2x2_output_shape(input.shape()) != Some(output.shape()) {
        return Err(ConfigError::TensorShape.into());
    }
    if input.zero_point != output.zero_point {
        return Err(ConfigError::QuantMismatch {
            input: input.zero_point,
            output: output.zero_point,
        }
        .into());
    }
    let (w, c) = (input.shape().width, input.shape().channels);
    let os = output.shape();
    let (x, il) = (input.data, input.layout);
    let ol = output.layout;
    let out = output.data;
    for oy in 0..os.height {
        for ox in 0..os.width {
            let p = |dy: usize, dx: usize| {
                let b = ((2 * oy + dy) * w + 2 * ox + dx) * il.stride + il.offset;
                &x[b..b + c]
            };
            let (a, b, d, e) = (p(0, 0), p(0, 1), p(1, 0), p(1, 1));
            let ob = (oy * os.width + ox) * ol.stride + ol.offset;
            // Four contiguous channel rows: an elementwise max the compiler vectorises.
            for ((((o, &a), &b), &d), &e) in out[ob..ob + c].iter_mut().zip(a).zip(b).zip(d).zip(e)
            {
                *o = a.max(b).max(d.max(e));
            }
        }
    }
    Ok(())
}
