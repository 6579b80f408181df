//! The 2x2 stride-2 transposed convolution on the register-blocked tile of
//! [`crate::nn::conv_tiled`]: the path of x86-64 and AArch64 (`pmaddwd`, NEON), same bits
//! as the gather of [`crate::nn::upconv`].
//!
//! Method. Output pixel `(2 iy + ky, 2 ix + kx)` takes only input pixel `(iy, ix)` and tap
//! `(ky, kx)`, so each tap is a 1x1 convolution of the input whose outputs land on every
//! other row and column. Per block of [`NR`] output channels and per kernel row `ky`, the
//! block's weights of taps `(ky, 0)` and `(ky, 1)` are rearranged from the blob's OHWI order
//! into two 1x1 panels ([`crate::nn::panel`]: input-channel pairs, `NR x KR` bytes each) in
//! a stack buffer ([`STAGE_PAIRS`] pairs each, 4 KiB for both). Each input row is widened
//! once into the strip buffer for both taps and run through the `MR x NR` tile as a 1x1
//! convolution, the two taps as the two blocks of `StripTiles::run_pair` where the tile
//! takes pairs (AVX2), one after the other elsewhere; the sums are requantized by
//! [`LaneRequant`] and stored at their output pixels. UNet-8, x86-64-v3 build (QEMU plugin):
//! this function 24.0 M -> 20.6 M instructions per frame against one panel and one
//! widening per tap.
//!
//! Cost of the rearrangement: `4 x NR x padded C_in` bytes per block, once per call, against
//! `4 x NR x C_in` multiply-accumulates per input pixel; the widening of the input is
//! repeated per block and kernel row (`C_in` values per pixel against `2 x NR x C_in`
//! MACs). No per-frame arena; the blob's weights are read in place.
//!
//! Layers with more than `2 x STAGE_PAIRS` input channels are left to the caller (`None`
//! from [`fits`]); the engine then runs the gather.

use crate::nn::conv_tiled::{fill, Ctx, PairMac, Rows, StripTiles, MR, ROW_PAIRS};
use crate::nn::panel::{padded_channels, KR, NR};
use crate::nn::requant::ChannelRequant;
use crate::nn::requant_lanes::LaneRequant;
use crate::nn::tensor::Layout;

/// Input-channel pairs of one staged 1x1 panel: 128, i.e. up to 256 input channels (two
/// panels, 4 KiB of stack).
pub const STAGE_PAIRS: usize = 128;

/// Whether a layer of `in_channels` fits the staged panel.
pub(super) const fn fits(in_channels: usize) -> bool {
    in_channels <= STAGE_PAIRS * KR
}

/// The checked operands of one call (checked by [`crate::nn::upconv`]).
pub(super) struct UpCall<'a> {
    pub(super) x: &'a [i8],
    pub(super) il: Layout,
    pub(super) zp: i16,
    /// OHWI weights, `out_channels * 4 * in_channels`.
    pub(super) weights: &'a [i8],
    pub(super) rq: &'a ChannelRequant<'a>,
    pub(super) cout: usize,
    pub(super) ol: Layout,
    pub(super) zp_out: i32,
}

/// Rearranges tap `tap` of channel block `b` into the 1x1 panel layout:
/// `stage[(j * NR + n) * KR + r] = w[NR b + n][tap][2 j + r]`, 0 for a padding channel
/// (input or output).
fn stage(u: &UpCall<'_>, cin: usize, cp2: usize, b: usize, tap: usize, dst: &mut [i8]) {
    let per_out = 4 * cin;
    for (i, d) in dst.iter_mut().take(cp2 * NR * KR).enumerate() {
        let (r, n, j) = (i % KR, (i / KR) % NR, i / (KR * NR));
        let (oc, ci) = (b * NR + n, j * KR + r);
        *d = if oc < u.cout && ci < cin {
            u.weights
                .get(oc * per_out + tap * cin + ci)
                .copied()
                .unwrap_or(0)
        } else {
            0
        };
    }
}

/// Runs the call (see the module doc) on a layer that [`fits`] (the caller checks); `None`
/// when an index misses, which the caller's checks rule out (a layer too wide for the panel
/// misses there too).
pub(super) fn run<M: PairMac>(u: &UpCall<'_>, out: &mut [i8]) -> Option<()> {
    let is = u.il.shape;
    let (h, w, cin) = (is.height, is.width, is.channels);
    let cp2 = padded_channels(cin)? / KR;
    // The two taps `(ky, 0)` and `(ky, 1)`, which read the same input rows.
    let mut panels = [[0i8; STAGE_PAIRS * NR * KR]; 2];
    let c = Ctx {
        x: u.x,
        il: u.il,
        zp: u.zp,
        w: &[],
        rq: u.rq,
        k: 1,
        pad: 0,
        h,
        wd: w,
        cin,
        cout: u.cout,
        cp2,
        half: cp2,
    };
    let mut buf = [[0i16; 2]; ROW_PAIRS];
    // A 1x1 strip: `cols` pixels of `cp2` pairs, whole tiles where it can.
    let cols = (ROW_PAIRS / cp2.max(1)).min(w.max(1));
    let strip = if cols >= MR { cols - cols % MR } else { cols };
    let rp = strip * cp2;
    let ow = 2 * w;
    for b in 0..u.cout.div_ceil(NR) {
        let oc0 = b * NR;
        let nq = NR.min(u.cout - oc0);
        let params = LaneRequant::<NR>::from_channels(u.rq, oc0, u.zp_out);
        for ky in 0..2 {
            for (kx, p) in panels.iter_mut().enumerate() {
                stage(u, cin, cp2, b, 2 * ky + kx, p);
            }
            let [p0, p1] = &panels;
            let (p0, p1) = (p0.get(..cp2 * NR * KR)?, p1.get(..cp2 * NR * KR)?);
            for iy in 0..h {
                let row = (2 * iy + ky) * ow;
                let mut sx = 0;
                while sx < w {
                    let s = strip.min(w - sx);
                    // One fill for both taps.
                    fill(&c, iy, sx, strip, rp, &mut buf)?;
                    let at = |kx: usize| {
                        move |p: usize| (row + 2 * (sx + p) + kx) * u.ol.stride + u.ol.offset + oc0
                    };
                    let t = |panel| StripTiles {
                        buf: &buf,
                        rows: Rows::new(rp, None),
                        c: &c,
                        s,
                        panel,
                    };
                    if M::PAIRS {
                        t(p0).run_pair::<M>(p1, [&params; 2], [nq; 2], out, at(0), at(1))?;
                    } else {
                        t(p0).run::<M>(&params, nq, out, at(0))?;
                        t(p1).run::<M>(&params, nq, out, at(1))?;
                    }
                    sx += s;
                }
            }
        }
    }
    Some(())
}

/// [`run`] for RISC-V 64 with the vector extension: the same staged 1x1 panels, each input
/// row one call of [`regolith_arch::rvv::conv_block`] (a `1 x W` image, `k = 1`) whose outputs
/// land on every other pixel of output row `2 iy + ky` (stride `2 x` the output's).
#[cfg(all(regolith_rvv, target_arch = "riscv64"))]
pub(super) fn run_rvv(u: &UpCall<'_>, out: &mut [i8]) -> Option<()> {
    let is = u.il.shape;
    let (h, w, cin) = (is.height, is.width, is.channels);
    let cp2 = padded_channels(cin)? / KR;
    let zero_point = i8::try_from(u.zp).ok()?;
    let mut panel = [0i8; STAGE_PAIRS * NR * KR];
    let (ow, os) = (2 * w, u.ol.stride);
    let row_in = w.checked_mul(u.il.stride)?;
    for b in 0..u.cout.div_ceil(NR) {
        let oc0 = b * NR;
        let rq = LaneRequant::<NR>::from_channels(u.rq, oc0, u.zp_out).rvv();
        for tap in 0..4 {
            let (ky, kx) = (tap / 2, tap % 2);
            stage(u, cin, cp2, b, tap, &mut panel);
            for iy in 0..h {
                let conv = regolith_arch::rvv::Conv {
                    input: u.x.get(iy * row_in..)?,
                    stride: u.il.stride,
                    offset: u.il.offset,
                    height: 1,
                    width: w,
                    channels: cin,
                    zero_point,
                    kernel_size: 1,
                    panel: panel.get(..cp2 * NR * KR)?,
                };
                let first = ((2 * iy + ky) * ow + kx) * os + u.ol.offset + oc0;
                let dst = regolith_arch::rvv::Output {
                    data: out.get_mut(first..)?,
                    stride: 2 * os,
                    offset: 0,
                    channels: NR.min(u.cout - oc0),
                };
                regolith_arch::rvv::conv_block(&conv, &rq, dst)?;
            }
        }
    }
    Some(())
}
