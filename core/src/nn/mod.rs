//! Int8 kernels of the UNet family, bit-exact with TensorFlow Lite's int8 reference kernels
//! (and so with any conforming implementation).
//!
//! - [`conv`]: `k x k` convolution, stride 1, same padding (3x3 and 1x1 in the UNet).
//! - [`pool`]: 2x2 max-pool, stride 2.
//! - [`upconv`]: 2x2 transposed convolution, stride 2.
//! - [`mod@concat`]: channel concatenation (a copy; or none at all through channel windows).
//! - [`head`]: per-pixel argmax and softmax confidence from an offline exp table.
//! - [`requant`]: per-channel bias, requantization and fused activation (scalar, the
//!   oracle's); [`requant_lanes`]: the same values for a block of channels, branch-free;
//!   [`tensor`]: shapes, layouts, tensor views and `i32` parameter arrays.
//!
//! Conventions. Activations are NHWC int8, batch 1, with a per-tensor zero point
//! (`real = s (q - zp)`); weights are int8 OHWI, symmetric per output channel; bias is
//! int32 at scale `s_in * s_w[c]`; requantization is [`crate::quant`]'s. Every kernel
//! borrows its input and output (one may be a channel window of a wider buffer, so an
//! engine carves all of them from one arena with `split_at_mut`), validates every shape,
//! length and parameter before writing anything, and needs no caller scratch ([`conv`]
//! gathers each pixel's taps into a fixed stack buffer of [`conv::IM2COL_LEN`] `i16`, 1 KiB,
//! whatever the layer size). Arithmetic is integer and exact, so loop order and vector width do
//! not change the bits; inner loops run over contiguous channels for the vectoriser.

pub mod concat;
pub mod conv;
#[cfg(all(regolith_rvv, target_arch = "riscv64"))]
pub mod conv_rvv;
#[cfg(all(target_arch = "aarch64", target_feature = "dotprod"))]
pub mod conv_sdot;
pub mod conv_tiled;
#[cfg(regolith_vnni)]
pub mod conv_vnni;
pub mod head;
pub mod panel;
pub mod pool;
pub mod requant;
pub mod requant_lanes;
#[cfg(any(
    regolith_vnni,
    all(target_arch = "aarch64", target_feature = "dotprod")
))]
pub mod strip_bytes;
pub mod tensor;
pub mod upconv;
pub mod upconv_tiled;

pub use concat::{concat_channels, copy_channels};
pub use conv::{conv2d, conv2d_macs, Conv2d};
pub use conv_tiled::{conv2d_packed, PackedConv2d};
pub use head::{argmax_confidence, EXP_TABLE_LEN};
pub use panel::pack_conv_weights;
pub use pool::max_pool_2x2;
pub use requant::ChannelRequant;
pub use requant_lanes::LaneRequant;
pub use tensor::{I32s, Layout, Shape, TensorMut, TensorRef};
pub use upconv::{transpose_conv_2x2, transpose_conv_2x2_macs, TransposeConv2x2};
