//! Int8 max-pool, 2x2 window, stride 2, no padding (PyTorch's `MaxPool2d(2)`, TFLite's
//! `MAX_POOL_2D` with VALID padding). Input and output share scale and zero point (the spec
//! requires it), so the pooled value is the plain int8 maximum; an odd last row or column is
//! dropped (floor), as both frameworks do.

use core::num::NonZeroUsize;

use crate::error::{BufferKind, ConfigError, Error};

use crate::nn::tensor::{chunk_len, Shape, TensorMut, TensorRef};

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
    let il = input.layout;
    // Input rows in pairs (a band); each row in pixel pairs; the four runs of a 2x2 block
    // then sit at `offset` and `stride + offset` of the two rows' pairs. Floor division of
    // odd sizes drops the last row and column, as the output shape says.
    let (Some(row), Some(pair)) = (
        chunk_len(&[input.shape().width, il.stride]),
        chunk_len(&[2, il.stride]),
    ) else {
        return Err(ConfigError::TensorShape.into());
    };
    let c = il.shape.channels;
    let first = il.offset..il.offset.saturating_add(c);
    let second = il.stride.saturating_add(il.offset)..il.stride.saturating_add(il.offset + c);
    let mut out = output.layout.pixel_runs_mut(output.data);
    let two_rows = row.saturating_mul(NonZeroUsize::MIN.saturating_add(1));
    for band in input.data.chunks_exact(two_rows.get()) {
        let (top, bottom) = band.split_at(row.get().min(band.len()));
        let mut bottoms = bottom.chunks_exact(pair.get());
        for tp in top.chunks_exact(pair.get()) {
            let (Some(o), Some(bp)) = (out.next(), bottoms.next()) else {
                return Err(ConfigError::TensorShape.into());
            };
            let runs = (
                tp.get(first.clone()),
                tp.get(second.clone()),
                bp.get(first.clone()),
                bp.get(second.clone()),
            );
            let (Some(a), Some(b), Some(d), Some(e)) = runs else {
                return Err(ConfigError::TensorShape.into());
            };
            // Four contiguous channel runs: an elementwise max the compiler vectorises.
            for ((((o, &a), &b), &d), &e) in o.iter_mut().zip(a).zip(b).zip(d).zip(e) {
                *o = a.max(b).max(d.max(e));
            }
        }
    }
    Ok(())
}
