//! Int8 transposed convolution, kernel 2x2, stride 2, no padding (PyTorch's
//! `ConvTranspose2d(kernel_size=2, stride=2)`): each input pixel scatters into its own 2x2
//! output block, per-channel requantization as [`crate::nn::conv`].
//!
//! The blocks do not overlap, so each output pixel `(oy, ox)` takes exactly one input pixel
//! `(oy / 2, ox / 2)` and one kernel tap `(oy % 2, ox % 2)`: computed here as that gather,
//! which needs no int32 scratch (TFLite's reference scatters into one) and gives the same
//! integers. Weights are OHWI, `[out][ky][kx][in]`.

use crate::error::{check_len, BufferKind, ConfigError, Error};
use crate::nn::conv_tiled::Lanes;
#[cfg(all(
    any(target_arch = "x86_64", target_arch = "aarch64"),
    not(all(target_arch = "x86_64", target_feature = "avx2"))
))]
use crate::nn::conv_tiled::Wide;
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
use crate::nn::conv_tiled::Wide256;
use crate::nn::requant::{dot_tile, ChannelRequant, TILE_CHANNELS, TILE_PIXELS};
use crate::nn::requant_lanes::LaneRequant;
use crate::nn::tensor::{Layout, Shape, TensorMut, TensorRef};
use crate::nn::upconv_tiled::{self, UpCall};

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
///
/// Paths, chosen at compile time: on x86-64 and AArch64 the register-blocked tile of
/// [`crate::nn::conv_tiled`], each tap a 1x1 convolution ([`crate::nn::upconv_tiled`];
/// `pmaddwd`, or `vpmaddwd` ymm with AVX2, `vpdpwssd` with AVX-512 VNNI, and NEON), falling back to the gather of dot
/// products over contiguous input channels for more than 256 input channels; on RISC-V 64
/// with the vector extension each tap and input row through the RVV assembly of
/// [`crate::nn::conv_rvv`] (`upconv_tiled::run_rvv`: UNet-8's network 560.3 M -> 88.6 M
/// instructions together with the convolutions); elsewhere (PowerPC, RISC-V without
/// vectors, Cortex-M) [`passes`]. Before the assembly, on RV64GCV (vlen 512,
/// UNet-8) the passes took the network from 588.5 M to 560.7 M instructions and its vector
/// instructions from 175.3 M to 159.0 M; the tiled path with the auto-vectorised tile gave
/// 570.2 M there, so RISC-V keeps the passes. x86-64 (UNet-8, callgrind and QEMU): 778 M ->
/// 692 M instructions in the SSE2 build, 410 M -> 335 M with AVX2; AArch64 985 M -> 922 M.
/// Same bits on every path (property tests run each
/// of them on any target: [`transpose_conv_2x2_portable`], [`transpose_conv_2x2_lanes`],
/// [`transpose_conv_2x2_gather`]).
pub fn transpose_conv_2x2(
    up: &TransposeConv2x2<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    return checked(up, input, output, Path::Tiled(upconv_tiled::run::<Wide256>));
    #[cfg(all(
        any(target_arch = "x86_64", target_arch = "aarch64"),
        not(all(target_arch = "x86_64", target_feature = "avx2"))
    ))]
    return checked(up, input, output, Path::Tiled(upconv_tiled::run::<Wide>));
    #[cfg(all(regolith_rvv, target_arch = "riscv64"))]
    return checked(up, input, output, Path::Tiled(upconv_tiled::run_rvv));
    #[cfg(not(any(
        target_arch = "x86_64",
        target_arch = "aarch64",
        all(regolith_rvv, target_arch = "riscv64")
    )))]
    return checked(up, input, output, Path::Passes);
}

/// [`transpose_conv_2x2`] through [`passes`] (the path of PowerPC, RISC-V and Cortex-M) on
/// every target: the same bits, for tests across paths.
pub fn transpose_conv_2x2_portable(
    up: &TransposeConv2x2<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    checked(up, input, output, Path::Passes)
}

/// [`transpose_conv_2x2`] through the tiled path ([`crate::nn::upconv_tiled`]) with the
/// plain-integer tile written for auto-vectorisers, on every target: the same bits, for
/// tests across paths.
pub fn transpose_conv_2x2_lanes(
    up: &TransposeConv2x2<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    checked(up, input, output, Path::Tiled(upconv_tiled::run::<Lanes>))
}

/// [`transpose_conv_2x2`] through the gather of dot products alone (the fallback of the
/// tiled path), on every target: the same bits, for tests across paths.
pub fn transpose_conv_2x2_gather(
    up: &TransposeConv2x2<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    checked(up, input, output, Path::Gather)
}

/// How [`checked`] computes the output channels.
#[derive(Clone, Copy)]
enum Path {
    /// [`passes`], then the gather for an odd last channel.
    Passes,
    /// The gather, [`up_channels`], alone.
    Gather,
    /// The tile, or the gather where the layer does not [`upconv_tiled::fits`].
    Tiled(fn(&UpCall<'_>, &mut [i8]) -> Option<()>),
}

fn checked(
    up: &TransposeConv2x2<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
    path: Path,
) -> Result<(), Error> {
    input.check(BufferKind::NnInput)?;
    output.check(BufferKind::NnOutput)?;
    let (is, os) = (input.shape(), output.shape());
    if Some(os.height) != is.height.checked_mul(2) || Some(os.width) != is.width.checked_mul(2) {
        return Err(ConfigError::TensorShape.into());
    }
    let (cin, cout) = (is.channels, os.channels);
    let per_out = cin.checked_mul(4).ok_or(ConfigError::TensorShape)?;
    let n_weights = per_out.checked_mul(cout).ok_or(ConfigError::TensorShape)?;
    check_len(BufferKind::Weights, n_weights, up.weights.len())?;
    up.requant.check(cout)?;

    // Every slice below is taken with `get`: the checks above make each one fit, and a miss
    // (which they rule out) ends the call with a typed error instead of a panic.
    let miss = || Error::from(ConfigError::TensorShape);
    if let Path::Tiled(tiles) = path {
        if upconv_tiled::fits(cin) {
            let u = UpCall {
                x: input.data,
                il: input.layout,
                zp: input.zero_point as i16,
                weights: up.weights,
                rq: &up.requant,
                cout,
                ol: output.layout,
                zp_out: output.zero_point,
            };
            return tiles(&u, output.data).ok_or_else(miss);
        }
    }
    let mut c = Call {
        up,
        x: input.data,
        il: input.layout,
        out: output.data,
        ol: output.layout,
        zp_out: output.zero_point,
        zp: input.zero_point as i16,
    };
    let mut oc = 0;
    if let Path::Passes = path {
        while oc + PASS <= cout {
            passes(&mut c, oc).ok_or_else(miss)?;
            oc += PASS;
        }
    }
    while oc + TILE_CHANNELS <= cout {
        up_channels::<TILE_CHANNELS>(&mut c, oc).ok_or_else(miss)?;
        oc += TILE_CHANNELS;
    }
    while oc < cout {
        up_channels::<1>(&mut c, oc).ok_or_else(miss)?;
        oc += 1;
    }
    Ok(())
}

/// The checked operands of one call, shared by the gather and the passes.
struct Call<'a> {
    up: &'a TransposeConv2x2<'a>,
    x: &'a [i8],
    il: Layout,
    out: &'a mut [i8],
    ol: Layout,
    zp_out: i32,
    zp: i16,
}

/// Output channels `oc0..oc0 + Q` of every output pixel, [`TILE_PIXELS`] input pixels of a
/// row at a time (then single ones): output `(oy, 2 ix + kx)` takes input `(oy / 2, ix)`
/// and tap `(oy % 2, kx)`.
fn up_channels<const Q: usize>(c: &mut Call<'_>, oc0: usize) -> Option<()> {
    let (up, x, il, ol) = (c.up, c.x, c.il, c.ol);
    let (zp_out, zp) = (c.zp_out, c.zp);
    let out: &mut [i8] = c.out;
    let params = LaneRequant::<Q>::from_channels(&up.requant, oc0, zp_out);
    let is = il.shape;
    let (w, cin) = (is.width, is.channels);
    let per_out = 4 * cin;
    let ow = 2 * w;
    for oy in 0..2 * is.height {
        let (iy, ky) = (oy / 2, oy % 2);
        for kx in 0..2 {
            let wo: [usize; Q] =
                core::array::from_fn(|q| (oc0 + q) * per_out + (ky * 2 + kx) * cin);
            let mut ix = 0;
            while ix < w {
                if ix + TILE_PIXELS <= w {
                    let xo: [usize; TILE_PIXELS] =
                        core::array::from_fn(|p| (iy * w + ix + p) * il.stride + il.offset);
                    let mut acc = [[0i32; Q]; TILE_PIXELS];
                    dot_tile::<TILE_PIXELS, Q>(x, xo, up.weights, wo, cin, zp, &mut acc)?;
                    for (p, a) in acc.iter().enumerate() {
                        let ob = (oy * ow + 2 * (ix + p) + kx) * ol.stride + ol.offset + oc0;
                        params.store(a, out.get_mut(ob..ob + Q)?);
                    }
                    ix += TILE_PIXELS;
                } else {
                    let xo = [(iy * w + ix) * il.stride + il.offset];
                    let mut acc = [[0i32; Q]; 1];
                    dot_tile::<1, Q>(x, xo, up.weights, wo, cin, zp, &mut acc)?;
                    let ob = (oy * ow + 2 * ix + kx) * ol.stride + ol.offset + oc0;
                    params.store(&acc[0], out.get_mut(ob..ob + Q)?);
                    ix += 1;
                }
            }
        }
    }
    Some(())
}

/// Output channels of one call of [`passes`].
const PASS: usize = 2;
/// Input pixels of one [`passes`] tile.
const PASS_PIXELS: usize = 4;

/// Output channels `oc0..oc0 + PASS` of every output pixel, for CPUs without `pmaddwd`-like
/// dot products (PowerPC, RISC-V with or without vectors, Cortex-M):
/// per kernel tap, tiles of [`PASS_PIXELS`] input pixels x [`PASS`] channels keep their 8
/// sums in registers over the input channels, each weight loaded once per 4 pixels and
/// each input once per 2 channels (the vectoriser's 8-channel single-pixel dot products
/// spill on PowerPC: about 16 instructions per MAC there).
///
/// The input is read raw: `sum (x - zp) w = sum x w - zp sum w`, exact in wrapping `i32`
/// (an identity of integers modulo 2^32), with `sum w` per channel and tap computed once.
fn passes(c: &mut Call<'_>, oc0: usize) -> Option<()> {
    let (up, x, il, ol) = (c.up, c.x, c.il, c.ol);
    let (zp_out, zp) = (c.zp_out, c.zp);
    let out: &mut [i8] = c.out;
    let params = LaneRequant::<PASS>::from_channels(&up.requant, oc0, zp_out);
    let is = il.shape;
    let (w, cin) = (is.width, is.channels);
    let per_out = 4 * cin;
    let ow = 2 * w;
    let wt = up.weights;
    for tap in 0..4 {
        let (ky, kx) = (tap / 2, tap % 2);
        let w0 = wt.get(oc0 * per_out + tap * cin..oc0 * per_out + (tap + 1) * cin)?;
        let w1 = wt.get((oc0 + 1) * per_out + tap * cin..(oc0 + 1) * per_out + (tap + 1) * cin)?;
        let sum = |ws: &[i8]| ws.iter().fold(0i32, |a, &v| a.wrapping_add(v as i32));
        let base = [
            (zp as i32).wrapping_mul(sum(w0)).wrapping_neg(),
            (zp as i32).wrapping_mul(sum(w1)).wrapping_neg(),
        ];
        for iy in 0..is.height {
            let oy = 2 * iy + ky;
            let px = |ix: usize| -> Option<&[i8]> {
                let at = (iy * w + ix) * il.stride + il.offset;
                x.get(at..at + cin)
            };
            let mut ix = 0;
            while ix + PASS_PIXELS <= w {
                let (x0, x1, x2, x3) = (px(ix)?, px(ix + 1)?, px(ix + 2)?, px(ix + 3)?);
                let mut acc = [base; PASS_PIXELS];
                let pixels = x0.iter().zip(x1).zip(x2).zip(x3);
                for ((&a, &b), (((&p, &q), &r), &t)) in w0.iter().zip(w1).zip(pixels) {
                    let (a, b) = (a as i32, b as i32);
                    for (s, v) in acc.iter_mut().zip([p, q, r, t]) {
                        let v = v as i32;
                        s[0] = s[0].wrapping_add(v * a);
                        s[1] = s[1].wrapping_add(v * b);
                    }
                }
                for (p, a) in acc.iter().enumerate() {
                    let ob = (oy * ow + 2 * (ix + p) + kx) * ol.stride + ol.offset + oc0;
                    params.store(a, out.get_mut(ob..ob + PASS)?);
                }
                ix += PASS_PIXELS;
            }
            while ix < w {
                let mut a = base;
                for ((&u, &v), &p) in w0.iter().zip(w1).zip(px(ix)?) {
                    a[0] = a[0].wrapping_add(p as i32 * u as i32);
                    a[1] = a[1].wrapping_add(p as i32 * v as i32);
                }
                let ob = (oy * ow + 2 * ix + kx) * ol.stride + ol.offset + oc0;
                params.store(&a, out.get_mut(ob..ob + PASS)?);
                ix += 1;
            }
        }
    }
    Some(())
}
