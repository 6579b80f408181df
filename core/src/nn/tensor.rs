//! Shapes, layouts and borrowed views of int8 activation tensors, and a view of per-channel
//! `i32` parameters that reads either native slices or little-endian bytes (a model blob).

use core::num::NonZeroUsize;

use crate::error::{BufferKind, ConfigError, Error};
use crate::quant::check_zero_point;

/// Height, width and channels of one NHWC image (batch 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Shape {
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
    /// Channels.
    pub channels: usize,
}

impl Shape {
    /// A shape.
    pub const fn new(height: usize, width: usize, channels: usize) -> Self {
        Shape {
            height,
            width,
            channels,
        }
    }

    /// `height * width`, or `None` on overflow.
    pub const fn pixels(&self) -> Option<usize> {
        self.height.checked_mul(self.width)
    }

    /// `height * width * channels`, or `None` on overflow.
    pub const fn elements(&self) -> Option<usize> {
        match self.pixels() {
            Some(p) => p.checked_mul(self.channels),
            None => None,
        }
    }
}

/// Where an HWC tensor lies in its buffer: element `(y, x, c)` is at
/// `(y * width + x) * stride + offset + c`.
///
/// A dense tensor has `stride == channels` and `offset == 0`. A channel window
/// (`stride > channels`) is a slice of the channels of a wider tensor: a kernel can write
/// its output straight into its place in a concatenation, and the next kernel can read it
/// from there, so the engine needs no copy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Layout {
    /// The tensor's own shape.
    pub shape: Shape,
    /// Elements from one pixel to the next (the channels of the whole buffer).
    pub stride: usize,
    /// First channel of this tensor within each pixel.
    pub offset: usize,
}

impl Layout {
    /// A dense tensor of `shape`.
    pub const fn dense(shape: Shape) -> Self {
        Layout {
            shape,
            stride: shape.channels,
            offset: 0,
        }
    }

    /// Channels `offset..offset + shape.channels` of a buffer with `stride` channels.
    pub const fn window(shape: Shape, stride: usize, offset: usize) -> Self {
        Layout {
            shape,
            stride,
            offset,
        }
    }

    /// Whether the tensor fills its buffer (no gaps between pixels).
    pub const fn is_dense(&self) -> bool {
        self.stride == self.shape.channels && self.offset == 0
    }

    /// The buffer length this layout needs, `height * width * stride` elements.
    ///
    /// Errors: a zero dimension or overflow ([`ConfigError::TensorShape`]); a window that
    /// does not fit the stride ([`ConfigError::TensorLayout`]).
    pub fn buffer_len(&self) -> Result<usize, Error> {
        let s = self.shape;
        if s.height == 0 || s.width == 0 || s.channels == 0 {
            return Err(ConfigError::TensorShape.into());
        }
        match self.offset.checked_add(s.channels) {
            Some(end) if end <= self.stride => {}
            _ => {
                return Err(ConfigError::TensorLayout {
                    offset: self.offset,
                    channels: s.channels,
                    stride: self.stride,
                }
                .into())
            }
        }
        match s.pixels().and_then(|p| p.checked_mul(self.stride)) {
            Some(n) => Ok(n),
            None => Err(ConfigError::TensorShape.into()),
        }
    }

    /// Each pixel's channel run `[offset, offset + channels)` of `data`, in pixel order (one
    /// `stride`-long chunk per pixel). Kernels call it on layouts and buffers they checked, so
    /// every pixel has its run; on anything else the iteration ends early rather than index
    /// out of bounds (a zero stride gives no pixels).
    pub(crate) fn pixel_runs<'d>(&self, data: &'d [i8]) -> impl Iterator<Item = &'d [i8]> {
        let run = self.offset..self.offset.saturating_add(self.shape.channels);
        data.chunks_exact(chunk_len(&[self.stride]).map_or(usize::MAX, NonZeroUsize::get))
            .map_while(move |px| px.get(run.clone()))
    }

    /// [`Layout::pixel_runs`], mutable.
    pub(crate) fn pixel_runs_mut<'d>(
        &self,
        data: &'d mut [i8],
    ) -> impl Iterator<Item = &'d mut [i8]> {
        let run = self.offset..self.offset.saturating_add(self.shape.channels);
        data.chunks_exact_mut(chunk_len(&[self.stride]).map_or(usize::MAX, NonZeroUsize::get))
            .map_while(move |px| px.get_mut(run.clone()))
    }

    /// Checks the layout and that a buffer of `len` elements matches it exactly.
    pub(crate) fn check(&self, buffer: BufferKind, len: usize) -> Result<(), Error> {
        crate::error::check_len(buffer, self.buffer_len()?, len)
    }
}

/// The product of `factors` as a chunk length its type proves non-zero; `None` for a zero
/// factor or overflow (which the layout checks reject before any kernel loop).
pub(crate) fn chunk_len(factors: &[usize]) -> Option<NonZeroUsize> {
    factors.iter().try_fold(NonZeroUsize::MIN, |acc, &f| {
        acc.checked_mul(NonZeroUsize::new(f)?)
    })
}

/// A borrowed int8 activation tensor: data, layout and zero point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TensorRef<'a> {
    /// The whole buffer the layout indexes.
    pub data: &'a [i8],
    /// Where the tensor lies in `data`.
    pub layout: Layout,
    /// Zero point, `[-128, 127]`.
    pub zero_point: i32,
}

impl<'a> TensorRef<'a> {
    /// A dense tensor.
    pub const fn dense(data: &'a [i8], shape: Shape, zero_point: i32) -> Self {
        TensorRef {
            data,
            layout: Layout::dense(shape),
            zero_point,
        }
    }

    /// Checks layout, buffer length and zero point.
    pub(crate) fn check(&self, buffer: BufferKind) -> Result<(), Error> {
        self.layout.check(buffer, self.data.len())?;
        Ok(check_zero_point(self.zero_point)?)
    }

    /// The shape.
    pub const fn shape(&self) -> Shape {
        self.layout.shape
    }
}

/// A mutably borrowed int8 activation tensor (a kernel's output).
#[derive(Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TensorMut<'a> {
    /// The whole buffer the layout indexes; only the window's elements are written.
    pub data: &'a mut [i8],
    /// Where the tensor lies in `data`.
    pub layout: Layout,
    /// Zero point, `[-128, 127]`.
    pub zero_point: i32,
}

impl<'a> TensorMut<'a> {
    /// A dense tensor.
    pub fn dense(data: &'a mut [i8], shape: Shape, zero_point: i32) -> Self {
        TensorMut {
            data,
            layout: Layout::dense(shape),
            zero_point,
        }
    }

    /// Checks layout, buffer length and zero point.
    pub(crate) fn check(&self, buffer: BufferKind) -> Result<(), Error> {
        self.layout.check(buffer, self.data.len())?;
        Ok(check_zero_point(self.zero_point)?)
    }

    /// The shape.
    pub const fn shape(&self) -> Shape {
        self.layout.shape
    }
}

/// A read-only array of `i32` (bias, multipliers, shifts, exp table): a native slice, or
/// little-endian bytes as stored in a model blob (read without alignment or `unsafe`, the
/// same on big-endian hosts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum I32s<'a> {
    /// Native `i32` values.
    Native(&'a [i32]),
    /// `4 n` bytes, value `i` in bytes `4i..4i+4`, little-endian.
    Le(&'a [u8]),
}

impl<'a> I32s<'a> {
    /// The number of values, or `None` for byte storage whose length is not a multiple of 4.
    pub const fn len(&self) -> Option<usize> {
        match self {
            I32s::Native(s) => Some(s.len()),
            I32s::Le(b) => {
                if b.len() % 4 == 0 {
                    Some(b.len() / 4)
                } else {
                    None
                }
            }
        }
    }

    /// Whether there are no values.
    pub const fn is_empty(&self) -> bool {
        matches!(self.len(), Some(0))
    }

    /// Value `i`; 0 when `i` is out of range (kernels check lengths first, so this never
    /// happens there; it keeps the accessor total).
    #[inline]
    pub fn get(&self, i: usize) -> i32 {
        match self {
            I32s::Native(s) => match s.get(i) {
                Some(&v) => v,
                None => 0,
            },
            I32s::Le(b) => crate::wire::i32_at(b, i).unwrap_or(0),
        }
    }

    /// Values `i..i + Q`, each 0 where out of range ([`Self::get`]); one bounds check
    /// where all are in range (a tile's channel block: `LaneRequant::from_channels`).
    #[inline]
    pub fn array<const Q: usize>(&self, i: usize) -> [i32; Q] {
        let mut out = [0i32; Q];
        let whole = match self {
            I32s::Native(s) => s
                .get(i..)
                .and_then(|s| s.get(..Q))
                .map(|s| out.copy_from_slice(s)),
            I32s::Le(b) => b
                .get(i.saturating_mul(4)..)
                .and_then(|b| b.get(..Q * 4))
                .map(|b| {
                    for (o, v) in out.iter_mut().zip(b.chunks_exact(4)) {
                        *o = i32::from_le_bytes([v[0], v[1], v[2], v[3]]);
                    }
                }),
        };
        if whole.is_none() {
            for (q, o) in out.iter_mut().enumerate() {
                *o = self.get(i.saturating_add(q));
            }
        }
        out
    }

    /// Checks that there are exactly `n` values (for byte storage: exactly `4 n` bytes).
    pub(crate) fn check(&self, buffer: BufferKind, n: usize) -> Result<(), Error> {
        match self {
            I32s::Native(s) => crate::error::check_len(buffer, n, s.len()),
            I32s::Le(b) => match n.checked_mul(4) {
                Some(bytes) => crate::error::check_len(buffer, bytes, b.len()),
                None => Err(ConfigError::TensorShape.into()),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::I32s;

    /// `array` equals `get` value by value, in range, across the end and past it, for
    /// both storages (the bytes little-endian on any host).
    #[test]
    fn array_is_get_per_value() {
        let v: [i32; 11] = core::array::from_fn(|i| (i as i32 - 5) * 0x0102_0304);
        let mut b = [0u8; 44];
        for (c, x) in b.chunks_exact_mut(4).zip(v) {
            c.copy_from_slice(&x.to_le_bytes());
        }
        for s in [I32s::Native(&v), I32s::Le(&b)] {
            for i in [0, 1, 3, 4, 7, 10, 11, 12, usize::MAX - 2] {
                let a: [i32; 4] = s.array(i);
                let want: [i32; 4] = core::array::from_fn(|q| s.get(i.saturating_add(q)));
                assert_eq!(a, want, "{s:?} at {i}");
            }
        }
        let a: [i32; 4] = I32s::Le(&b).array(2);
        assert_eq!(a, [v[2], v[3], v[4], v[5]]);
    }
}
