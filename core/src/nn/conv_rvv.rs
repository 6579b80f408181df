//! The convolution of RISC-V 64 builds with the vector extension (`cfg(regolith_rvv)`,
//! set by `build.rs` for `-C target-feature=+v` or `-C target-cpu=sifive-x280`): each
//! block of [`NR`] output channels is one call of [`regolith_arch::rvv::conv_block`], RVV 1.0
//! assembly that vectorises over output pixels (up to `VLEN / 16` of them per vector, 32
//! on a 512-bit X280), on the same packed weights as [`crate::nn::conv_tiled`] and with its
//! bits.
//!
//! Method (details in the doc of `regolith_arch::rvv`): per chunk of consecutive output
//! pixels, each tap's input bytes are one strided vector load read straight from the input
//! tensor (no strip buffer), masked to the lanes whose input pixel is inside the image (the
//! others are the oracle's zero-point padding and add nothing), widened less the zero
//! point, and multiplied into the 8 channel sums by one `vwmacc.vx` per channel with the
//! weight as a scalar; the sums are requantized in vectors with
//! [`crate::nn::requant_lanes`]'s operations and stored per channel with a strided store.
//!
//! The auto-vectorised tile it replaces ([`crate::nn::conv_tiled`]'s `Lanes`, still
//! [`crate::nn::conv_tiled::conv2d_packed_lanes`] on every target) vectorised only over the
//! 8 channels of a block.
//!
//! Safety: the core stays `forbid(unsafe_code)`; the assembly is `regolith_arch::rvv`'s, with
//! its safety argument (stable Rust has no RVV intrinsics). It checks its arguments itself.
//!
//! Memory: no buffer; the 8 sums of a chunk live in vector registers.

use crate::nn::conv_tiled::Ctx;
use crate::nn::panel::NR;
use crate::nn::requant_lanes::LaneRequant;
use crate::nn::tensor::Layout;

const _: () = assert!(NR == regolith_arch::rvv::CHANNELS);

/// The layer, block by block: `None` if the kernel does not take it (a zero point outside
/// int8), else whether every block passed the kernel's checks.
pub(super) fn layer(c: &Ctx<'_>, out: &mut [i8], ol: Layout, zp_out: i32) -> Option<Option<()>> {
    let zero_point = i8::try_from(c.zp).ok()?;
    let bb = c.block_bytes();
    let run = |out: &mut [i8]| -> Option<()> {
        for b in 0..c.cout.div_ceil(NR) {
            let oc0 = b * NR;
            let conv = regolith_arch::rvv::Conv {
                input: c.x,
                stride: c.il.stride,
                offset: c.il.offset,
                height: c.h,
                width: c.wd,
                channels: c.cin,
                zero_point,
                kernel_size: c.k,
                panel: c.w.get(b * bb..(b + 1) * bb)?,
            };
            let rq = LaneRequant::<NR>::from_channels(c.rq, oc0, zp_out).rvv();
            let dst = regolith_arch::rvv::Output {
                data: &mut *out,
                stride: ol.stride,
                offset: ol.offset.checked_add(oc0)?,
                channels: NR.min(c.cout - oc0),
            };
            regolith_arch::rvv::conv_block(&conv, &rq, dst)?;
        }
        Some(())
    };
    Some(run(out))
}
