//! Register-blocked int8 convolution on pre-packed weights ([`crate::nn::panel`]): the
//! engine's convolution. Same contract and same bits as the reference
//! [`crate::nn::conv::conv2d`] (TFLite's `ConvPerChannel`), which stays as the oracle.
//!
//! Method. The output is done row by row in strips of at most [`ROW_PAIRS`]-limited width.
//! For a strip, the `k` input rows it reads are widened once into a stack buffer as
//! `x - zp` in `i16` (padding columns and rows 0, i.e. the input zero point), channels padded
//! to an even count, so a pixel's taps of one kernel row are one contiguous run of tap
//! pairs, whatever the border. Then for each block of [`NR`] output channels, tiles of
//! [`MR`] output pixels x [`NR`] channels keep their `MR x NR` `i32` sums in registers while
//! the loop runs over the `k x k x C_in` taps: each weight pair is loaded once per tile and
//! each input pair once per channel block. A pair of taps times a pair of weights, summed,
//! is exactly one `pmaddwd` lane on x86 (and `smlal` pairs on NEON).
//!
//! Exactness: `|x - zp| <= 255` and `|w| <= 128`, so every product and pair sum is exact in
//! `i32`; integer addition is associative, so the tap order does not change the bits.
//!
//! A layer whose `k` input rows of even one output pixel do not fit the buffer
//! (`k * k * padded C_in > ROW_PAIRS * 2`) is computed by a plain per-pixel loop on the same
//! packed weights (exact, slower).
//!
//! Paths, chosen at compile time (no run-time feature detection in the core): with
//! `cfg(regolith_vnni)` (set by `build.rs` for x86-64 with `avx512vnni` and `avx512vl`,
//! e.g. `-C target-cpu=native` on an AVX-512 VNNI CPU) `Wide256` with two overrides: [`crate::nn::conv_vnni`]
//! (`vpdpbusd`, four taps a lane) for every layer it takes, and for the rest the AVX2
//! tile's code, which LLVM then compiles to `vpdpwssd` ymm with the input pair as an
//! embedded broadcast, over two accumulators per pixel ([`tile4_chains`]) so that the fused
//! instruction's latency is covered; with `cfg(target_feature = "avx2")` (e.g. `-C
//! target-cpu=x86-64-v3`) the tile is
//! `Wide256`, `wide::i16x16::dot` = one `vpmaddwd` ymm for all 8 channels of a tap pair,
//! in tiles of two channel blocks (`tile4_pair`: each input broadcast serves 16 channels);
//! on AArch64 with `cfg(target_feature = "dotprod")` [`crate::nn::conv_sdot`] (`sdot` by
//! element, four taps a lane) for every layer it takes, `Wide` for the rest;
//! otherwise on x86-64 and AArch64 `Wide`, two `wide::i16x8::dot` (`pmaddwd` in the SSE2
//! baseline, `smull` + `addp` on NEON); on RISC-V 64 with the vector extension
//! (`cfg(regolith_rvv)`, set by `build.rs` for `+v`) [`crate::nn::conv_rvv`], RVV
//! assembly vectorised over output pixels, for every layer; on other RISC-V vector builds `Lanes`, plain
//! `i32` code in one pass of 8 channels that LLVM auto-vectorises ([`conv2d_packed_lanes`]
//! on any target); elsewhere (PowerPC, RISC-V without vectors, Cortex-M;
//! [`conv2d_packed_portable`] on any target) `Scalar`, plain `i32` code in passes of 2
//! channels sized for 32 integer registers. All give the oracle's bits (property tests).
//!
//! Requantization of the tile's `MR x NR` sums: [`crate::nn::requant_lanes`] (branch-free,
//! one `i64` multiply, add and shift per value), the same values as the scalar
//! [`crate::quant::requantize`].
//!
//! Strip fill: the buffer's `k` rows are a ring (`Rows`), so each output row widens one
//! new input row (all `k` at a strip's top); per row, columns outside the image zeroed,
//! the inside ones widened (`x - zp`) over contiguous runs, the whole run at once for a
//! dense input with an even channel count (then the buffer has the input's layout), else
//! `C_in` values per pixel.
//!
//! Memory: the strip buffer, [`ROW_PAIRS`] `[i16; 2]` = 6 KiB of stack, replaces the oracle's
//! 1 KiB im2col buffer; weights are read in place (no caller scratch, no staging copy).
//!
//! Measured (callgrind, one UNet-8 `engine::run`, 767 M MACs, default SSE2 build, 2-core
//! shared x86-64 Xeon): 1.335 instructions/MAC with the scalar requantization and the
//! per-pair strip fill; 1.144 with [`crate::nn::requant_lanes`]; 1.014 with the run-wise
//! fill (778 M instructions: the tiles' SSE2 operations 220 M, i.e. 0.29 per MAC, loop and
//! address code around them about 235 M, requantization about 120 M, the transposed
//! convolutions, then the plain kernel of [`crate::nn::upconv`], 143 M, the fill 29 M).
//! With the transposed convolutions on this tile ([`crate::nn::upconv_tiled`]): 0.902
//! (692 M; the transposed convolutions 59 M). The 0.5 target is not reached in the SSE2
//! build: the inner loop is 37 instructions per 64 MACs (16 `pmaddwd` + `paddd`, 8 for the
//! four input broadcasts, 6 to sign-extend the weights, 4 register copies, 3 loop), and
//! requantization is about 15 instructions a value. With the strip ring (`Rows`), whole
//! block stores (`LaneRequant::put`) and the input-stationary 3x3 tile (`tile4_k3`): 0.81 per MAC
//! (SSE2), 0.30 (`x86-64-v3`, with `tile4_pair`), `bench/flight_cpu.sh`.

use crate::error::{check_len, BufferKind, ConfigError, Error};
use crate::nn::conv::MAX_KERNEL_SIZE;
use crate::nn::panel::{packed_len, padded_channels, row_taps, KR, NR};
use crate::nn::requant::{widen, ChannelRequant};
use crate::nn::requant_lanes::LaneRequant;
use crate::nn::tensor::{Layout, TensorMut, TensorRef};

/// Output pixels of one tile (along a row).
pub const MR: usize = 4;

/// The tile [`conv2d_packed`] runs in this build (for reports, and for tests that check
/// the build picked it): `"avx512-vnni"`, `"avx2"`, `"sse2"`, `"neon-sdot"` (AArch64 with
/// `dotprod`: [`crate::nn::conv_sdot`]), `"neon"`, `"rvv-asm"` (RISC-V
/// 64 with vectors: [`crate::nn::conv_rvv`]'s assembly), `"rvv"` (other RISC-V vector
/// builds: the auto-vectorised shape) or `"scalar"`.
pub const TILE: &str = if cfg!(regolith_vnni) {
    "avx512-vnni"
} else if cfg!(all(target_arch = "x86_64", target_feature = "avx2")) {
    "avx2"
} else if cfg!(target_arch = "x86_64") {
    "sse2"
} else if cfg!(all(target_arch = "aarch64", target_feature = "dotprod")) {
    "neon-sdot"
} else if cfg!(target_arch = "aarch64") {
    "neon"
} else if cfg!(all(regolith_rvv, target_arch = "riscv64")) {
    "rvv-asm"
} else if cfg!(regolith_rvv) {
    "rvv"
} else {
    "scalar"
};

/// Tap pairs (`[i16; 2]`) of the strip buffer: 6 KiB of stack.
pub const ROW_PAIRS: usize = 1536;

/// A convolution layer with packed weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PackedConv2d<'a> {
    /// Kernel side `k`: odd, `1..=MAX_KERNEL_SIZE`; padding is `(k - 1) / 2`.
    pub kernel_size: usize,
    /// [`crate::nn::panel::packed_len`] bytes in the [`crate::nn::panel`] layout.
    pub weights: &'a [i8],
    /// Bias, requantization and activation per output channel.
    pub requant: ChannelRequant<'a>,
}

/// Convolves `input` into `output` (same height and width; any channel counts; either may
/// be a channel window). Errors as [`crate::nn::conv::conv2d`], the weights' length being
/// [`packed_len`]. Nothing is written on error.
pub fn conv2d_packed(
    conv: &PackedConv2d<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    #[cfg(regolith_vnni)]
    return run::<Wide256>(conv, input, output, Some(crate::nn::conv_vnni::tiled));
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", not(regolith_vnni)))]
    return run::<Wide256>(conv, input, output, None);
    #[cfg(all(target_arch = "aarch64", target_feature = "dotprod"))]
    return run::<Wide>(conv, input, output, Some(crate::nn::conv_sdot::tiled));
    #[cfg(all(
        any(target_arch = "x86_64", target_arch = "aarch64"),
        not(all(target_arch = "x86_64", target_feature = "avx2")),
        not(all(target_arch = "aarch64", target_feature = "dotprod"))
    ))]
    return run::<Wide>(conv, input, output, None);
    #[cfg(all(regolith_rvv, target_arch = "riscv64"))]
    return run::<Lanes>(conv, input, output, Some(crate::nn::conv_rvv::layer));
    #[cfg(all(
        not(any(
            target_arch = "x86_64",
            target_arch = "aarch64",
            target_arch = "riscv64"
        )),
        regolith_rvv
    ))]
    return run::<Lanes>(conv, input, output, None);
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64", regolith_rvv)))]
    return run::<Scalar>(conv, input, output, None);
}

/// A whole-layer kernel tried before the strip tiles ([`run`]): `None` if it does not
/// take the layer, else its result (`Some(None)` for a slice that does not match, which
/// the caller's checks exclude). The VNNI, AArch64 dot-product and RISC-V 64 vector builds
/// have one.
type LayerKernel = fn(&Ctx<'_>, &mut [i8], Layout, i32) -> Option<Option<()>>;

/// [`conv2d_packed`] with the portable integer tile on every target (what targets without
/// a vector unit run): the same bits, for tests across paths.
pub fn conv2d_packed_portable(
    conv: &PackedConv2d<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    run::<Scalar>(conv, input, output, None)
}

/// [`conv2d_packed`] with the integer tile written for auto-vectorisers (what RISC-V with
/// the vector extension runs) on every target: the same bits, for tests across paths.
pub fn conv2d_packed_lanes(
    conv: &PackedConv2d<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
) -> Result<(), Error> {
    run::<Lanes>(conv, input, output, None)
}

fn run<M: PairMac>(
    conv: &PackedConv2d<'_>,
    input: TensorRef<'_>,
    output: TensorMut<'_>,
    layer: Option<LayerKernel>,
) -> Result<(), Error> {
    let k = conv.kernel_size;
    if k == 0 || k % 2 == 0 || k > MAX_KERNEL_SIZE {
        return Err(ConfigError::KernelSize(k).into());
    }
    input.check(BufferKind::NnInput)?;
    output.check(BufferKind::NnOutput)?;
    let (is, os) = (input.shape(), output.shape());
    if is.height != os.height || is.width != os.width {
        return Err(ConfigError::TensorShape.into());
    }
    let (cin, cout) = (is.channels, os.channels);
    let n = packed_len(k, cin, cout).ok_or(ConfigError::TensorShape)?;
    check_len(BufferKind::Weights, n, conv.weights.len())?;
    conv.requant.check(cout)?;
    let cp = padded_channels(cin).ok_or(ConfigError::TensorShape)?;
    let rt = row_taps(k, cin).ok_or(ConfigError::TensorShape)?;
    let c = Ctx {
        x: input.data,
        il: input.layout,
        zp: input.zero_point as i16,
        w: conv.weights,
        rq: &conv.requant,
        k,
        pad: k / 2,
        h: is.height,
        wd: is.width,
        cin,
        cout,
        cp2: cp / KR,
        half: rt / KR,
    };
    let miss = || Error::from(ConfigError::TensorShape);
    let (ol, zp_out) = (output.layout, output.zero_point);
    if let Some(done) = layer.and_then(|l| l(&c, &mut *output.data, ol, zp_out)) {
        return done.ok_or_else(miss);
    }
    // Buffer columns per kernel row: a strip of `s` pixels needs `s + k - 1`.
    let cols = (ROW_PAIRS / k) / c.cp2.max(1);
    if cols < k {
        return direct(&c, output.data, ol, zp_out).ok_or_else(miss);
    }
    let mut strip = (cols - (k - 1)).min(c.wd);
    if strip >= MR {
        strip -= strip % MR;
    }
    tiled::<M>(&c, strip, output.data, ol, zp_out).ok_or_else(miss)
}

/// The checked constants of one call.
pub(super) struct Ctx<'a> {
    pub(super) x: &'a [i8],
    pub(super) il: Layout,
    pub(super) zp: i16,
    pub(super) w: &'a [i8],
    pub(super) rq: &'a ChannelRequant<'a>,
    pub(super) k: usize,
    pub(super) pad: usize,
    pub(super) h: usize,
    pub(super) wd: usize,
    pub(super) cin: usize,
    pub(super) cout: usize,
    /// Tap pairs per pixel (padded channels / 2).
    pub(super) cp2: usize,
    /// Tap pairs per kernel row.
    pub(super) half: usize,
}

impl Ctx<'_> {
    /// Bytes of one channel block's panel.
    pub(super) fn block_bytes(&self) -> usize {
        self.k * self.half * NR * KR
    }

    /// Input value `(iy, ix, ci)` less the zero point, 0 outside the image or for a
    /// padding channel.
    #[inline(always)]
    fn tap(&self, iy: Option<usize>, ix: Option<usize>, ci: usize) -> i16 {
        match (iy, ix) {
            (Some(iy), Some(ix)) if iy < self.h && ix < self.wd && ci < self.cin => {
                let at = (iy * self.wd + ix) * self.il.stride + self.il.offset + ci;
                match self.x.get(at) {
                    Some(&v) => (v as i16).wrapping_sub(self.zp),
                    None => 0,
                }
            }
            _ => 0,
        }
    }
}

/// The strip path: see the module doc.
fn tiled<M: PairMac>(
    c: &Ctx<'_>,
    strip: usize,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) -> Option<()> {
    let mut buf = [[0i16; 2]; ROW_PAIRS];
    let cols = strip + c.k - 1;
    // Pairs per buffered kernel row.
    let rp = cols * c.cp2;
    let blocks = c.cout.div_ceil(NR);
    let bb = c.block_bytes();
    // Blocks one at a time, or two at a time where the tile takes pairs.
    let step = if M::PAIRS { 2 } else { 1 };
    let mut sx = 0;
    while sx < c.wd {
        let s = strip.min(c.wd - sx);
        let mut ring = Ring::new(c.k);
        for oy in 0..c.h {
            if oy == 0 || !M::RING {
                fill(c, oy, sx, cols, rp, &mut buf)?;
            } else {
                let slot = ring.advance();
                let flat: &mut [i16] = bytemuck::cast_slice_mut(&mut buf[..]);
                let r = flat.get_mut(slot * rp * KR..(slot + 1) * rp * KR)?;
                fill_row(c, oy + c.k - 1, sx, cols, r, 0, &|x, d| widen(x, c.zp, d))?;
            }
            let rows = Rows::new(rp, M::RING.then_some(ring));
            let mut b = 0;
            while b < blocks {
                let oc0 = b * NR;
                let at = |p: usize| (oy * c.wd + sx + p) * ol.stride + ol.offset + oc0;
                let params = LaneRequant::<NR>::from_channels(c.rq, oc0, zp_out);
                let t = StripTiles {
                    buf: &buf,
                    rows,
                    c,
                    s,
                    panel: c.w.get(b * bb..(b + 1) * bb)?,
                };
                if step == 2 && b + 2 <= blocks {
                    let p1 = LaneRequant::<NR>::from_channels(c.rq, oc0 + NR, zp_out);
                    let nq = [NR, NR.min(c.cout - oc0 - NR)];
                    let panel1 = c.w.get((b + 1) * bb..(b + 2) * bb)?;
                    t.run_pair::<M>(panel1, [&params, &p1], nq, out, at, |p| at(p) + NR)?;
                    b += 2;
                } else {
                    t.run::<M>(&params, NR.min(c.cout - oc0), out, at)?;
                    b += 1;
                }
            }
        }
        sx += s;
    }
    Some(())
}

/// Where each kernel row starts in the strip buffer: `k` rows of `pairs` pairs used as a
/// ring, kernel row `ky` in slot `(first + ky) mod k`, so that moving down one output row
/// widens one new input row instead of `k` ([`tiled`] walks a strip's rows top to bottom;
/// where [`PairMac::RING`]). UNet-8 (QEMU plugin, with set-up): x86-64-v3 276.7 M ->
/// 263.7 M instructions, SSE2 677.1 M -> 658.1 M, PowerPC 750 3,143.5 M -> 3,061.7 M.
#[derive(Clone, Copy)]
pub(super) struct Rows {
    pairs: usize,
    /// `None`: kernel row `ky` in slot `ky`. Else the first pair of each kernel row,
    /// computed here, not per tile: an index computed in the tile cost the NEON tile its
    /// post-incremented pointers (UNet-8 AArch64 +58 M instructions).
    ring: Option<[usize; MAX_KERNEL_SIZE]>,
}

impl Rows {
    /// `k` slots of `pairs` pairs, kernel row `ky` in the ring's slot where there is a
    /// ring, else in slot `ky`.
    #[inline(always)]
    pub(super) fn new(pairs: usize, ring: Option<Ring>) -> Self {
        Rows {
            pairs,
            ring: ring.map(|r| r.offsets(pairs)),
        }
    }

    /// The first pair of kernel row `ky < k`.
    #[inline(always)]
    fn at(self, ky: usize) -> usize {
        match self.ring {
            Some(off) => off.get(ky).copied().unwrap_or(0),
            None => ky * self.pairs,
        }
    }
}

/// The `k` rows of a strip buffer used as a ring (this module's `i16` strip and
/// [`crate::nn::strip_bytes`]' byte strip): kernel row `ky` is in slot `(first + ky) mod k`.
#[derive(Clone, Copy)]
pub(super) struct Ring {
    /// Slot of kernel row 0, `< k`.
    first: usize,
    k: usize,
}

impl Ring {
    /// A strip's top row: kernel row `ky` in slot `ky`.
    pub(super) fn new(k: usize) -> Self {
        Ring { first: 0, k }
    }

    /// Moves down one output row; returns the slot the new last kernel row is to be
    /// written into (the old first's).
    pub(super) fn advance(&mut self) -> usize {
        let slot = self.first;
        self.first = if slot + 1 >= self.k { 0 } else { slot + 1 };
        slot
    }

    /// The first element of each kernel row, `row` elements a slot.
    #[inline(always)]
    pub(super) fn offsets(self, row: usize) -> [usize; MAX_KERNEL_SIZE] {
        core::array::from_fn(|ky| ((self.first + ky) % self.k.max(1)) * row)
    }
}

/// One strip's tiles for one channel block: its buffer, `s` pixels, the block's panel.
pub(super) struct StripTiles<'a> {
    pub(super) buf: &'a [[i16; 2]; ROW_PAIRS],
    /// Where the buffer's kernel rows start.
    pub(super) rows: Rows,
    pub(super) c: &'a Ctx<'a>,
    /// Output pixels of the strip.
    pub(super) s: usize,
    pub(super) panel: &'a [i8],
}

impl StripTiles<'_> {
    /// Computes the strip's pixels (tiles of [`MR`], then single pixels) and stores pixel `p`'s `nq` channels at `out[at(p)..]`.
    #[inline(always)]
    pub(super) fn run<M: PairMac>(
        &self,
        params: &LaneRequant<NR>,
        nq: usize,
        out: &mut [i8],
        at: impl Fn(usize) -> usize,
    ) -> Option<()> {
        let (buf, rows, c, panel) = (self.buf, self.rows, self.c, self.panel);
        let mut p = 0;
        while p + MR <= self.s {
            let acc = M::tile(buf, rows, c, p, panel)?;
            for (q, a) in acc.iter().enumerate() {
                let ob = at(p + q);
                params.put(a, out, ob, nq)?;
            }
            p += MR;
        }
        while p < self.s {
            let acc = tile1::<M>(buf, rows, c, p, panel)?;
            let ob = at(p);
            params.put(&acc, out, ob, nq)?;
            p += 1;
        }
        Some(())
    }

    /// [`Self::run`] for two weight panels at once ([`tile4_pair`]; `self.panel` is the
    /// first): panel `i`'s `nq[i]` channels of pixel `p` by `params[i]` at `at_i(p)`.
    #[inline(always)]
    pub(super) fn run_pair<M: PairMac>(
        &self,
        panel1: &[i8],
        params: [&LaneRequant<NR>; 2],
        nq: [usize; 2],
        out: &mut [i8],
        at0: impl Fn(usize) -> usize,
        at1: impl Fn(usize) -> usize,
    ) -> Option<()> {
        let (buf, rows, c) = (self.buf, self.rows, self.c);
        let panels = [self.panel, panel1];
        let mut p = 0;
        while p + MR <= self.s {
            let [a0, a1] = tile4_pair::<M>(buf, rows, c, p, panels)?;
            for (q, (x, y)) in a0.iter().zip(&a1).enumerate() {
                let (o0, o1) = (at0(p + q), at1(p + q));
                params[0].put(x, out, o0, nq[0])?;
                params[1].put(y, out, o1, nq[1])?;
            }
            p += MR;
        }
        while p < self.s {
            let (o0, o1) = (at0(p), at1(p));
            let x = tile1::<M>(buf, rows, c, p, panels[0])?;
            params[0].put(&x, out, o0, nq[0])?;
            let y = tile1::<M>(buf, rows, c, p, panels[1])?;
            params[1].put(&y, out, o1, nq[1])?;
            p += 1;
        }
        Some(())
    }
}

/// Widens the `k` input rows of output row `oy`, columns `sx - pad ..`, into `buf`
/// (`rp` pairs per row): `x - zp` ([`widen`]), 0 outside the image and in the padding
/// channel ([`fill_rows`]).
pub(super) fn fill(
    c: &Ctx<'_>,
    oy: usize,
    sx: usize,
    cols: usize,
    rp: usize,
    buf: &mut [[i16; 2]; ROW_PAIRS],
) -> Option<()> {
    let flat: &mut [i16] = bytemuck::cast_slice_mut(&mut buf[..]);
    fill_rows(c, oy, sx, cols, rp * KR, flat, 0, |x, d| widen(x, c.zp, d))
}

/// The strip fill of every tile ([`fill`]; [`crate::nn::strip_bytes`]'s in bytes): the
/// `k` input rows of output row `oy`, columns `sx - pad ..`, into `buf` (`row` elements
/// per kernel row, `cols` pixels of padded `C_in`), each inside value by `copy` (a run of
/// input bytes into as many elements), `pad` outside the image and in the padding channel.
///
/// Per kernel row: the columns outside the image are `pad`, the inside ones copied over
/// contiguous runs: the whole run of pixels at once when the input is dense with an even
/// channel count (then buffer and input have the same layout), else pixel by pixel (`C_in`
/// values, then the padding channel).
#[allow(clippy::too_many_arguments)] // the strip's geometry and its element conversion
#[inline(always)]
pub(super) fn fill_rows<T: Copy>(
    c: &Ctx<'_>,
    oy: usize,
    sx: usize,
    cols: usize,
    row: usize,
    buf: &mut [T],
    pad: T,
    copy: impl Fn(&[i8], &mut [T]),
) -> Option<()> {
    for ky in 0..c.k {
        let r = buf.get_mut(ky * row..(ky + 1) * row)?;
        fill_row(c, oy + ky, sx, cols, r, pad, &copy)?;
    }
    Some(())
}

/// One row of [`fill_rows`]: padded input row `py` (input row `py - pad`; padding above
/// and below the image), columns `sx - pad ..`, into `r`.
#[allow(clippy::too_many_arguments)] // as fill_rows
#[inline(always)]
pub(super) fn fill_row<T: Copy>(
    c: &Ctx<'_>,
    py: usize,
    sx: usize,
    cols: usize,
    r: &mut [T],
    pad: T,
    copy: &impl Fn(&[i8], &mut [T]),
) -> Option<()> {
    let cp = c.cp2 * KR;
    // Buffer columns `lo..hi` are inside the image: `0 <= sx + col - pad < wd`.
    let lo = c.pad.saturating_sub(sx).min(cols);
    let hi = (c.wd + c.pad).saturating_sub(sx).min(cols).max(lo);
    let dense = c.il.stride == c.cin && c.cin == cp;
    let iy = match py.checked_sub(c.pad) {
        Some(iy) if iy < c.h => iy,
        _ => {
            r.fill(pad);
            return Some(());
        }
    };
    // Only where there is a border (each call is a `memset`).
    if lo > 0 {
        r.get_mut(..lo * cp)?.fill(pad);
    }
    if hi < cols {
        r.get_mut(hi * cp..)?.fill(pad);
    }
    if hi == lo {
        return Some(());
    }
    // Input pixel of buffer column `lo`.
    let at = (iy * c.wd + sx + lo - c.pad) * c.il.stride + c.il.offset;
    if dense {
        let n = (hi - lo) * cp;
        copy(c.x.get(at..at + n)?, r.get_mut(lo * cp..lo * cp + n)?);
    } else {
        let px = r.get_mut(lo * cp..hi * cp)?.chunks_exact_mut(cp.max(1));
        for (i, d) in px.enumerate() {
            let a = at + i * c.il.stride;
            let (v, p) = d.split_at_mut(c.cin.min(cp));
            copy(c.x.get(a..a + v.len())?, v);
            p.fill(pad);
        }
    }
    Some(())
}

/// The multiply-accumulate of one tap pair into one pixel's [`NR`] channel sums: the
/// only part that differs between the portable and the vector path.
pub(super) trait PairMac {
    /// One tap pair's [`NR`] x [`KR`] weights, ready to multiply.
    type W: Copy;
    /// One pixel's [`NR`] sums.
    type A: Copy;
    fn weights(w: &[i8]) -> Self::W;
    fn zero() -> Self::A;
    /// `a[n] += x[0] * w[n][0] + x[1] * w[n][1]`, exact.
    fn mac(a: &mut Self::A, x: [i16; 2], w: &Self::W);
    fn finish(a: Self::A) -> [i32; NR];
    /// Whether tiles take two channel blocks at once ([`tile4_pair`]): where the
    /// registers hold both blocks' sums, each input broadcast then serves twice the MACs.
    const PAIRS: bool = false;
    /// Whether single-block tiles of 3x3 layers broadcast each input pixel once for the
    /// taps that read it ([`tile4_k3`]).
    const ROW_REUSE: bool = false;
    /// Whether the strip buffer's rows are a ring ([`Rows`]; else each output row widens
    /// its `k` input rows anew).
    const RING: bool = true;
    /// The sums of one [`MR`] x [`NR`] tile ([`tile4`] unless a path has its own).
    #[inline(always)]
    fn tile(
        buf: &[[i16; 2]; ROW_PAIRS],
        rows: Rows,
        c: &Ctx<'_>,
        p0: usize,
        panel: &[i8],
    ) -> Option<[[i32; NR]; MR]>
    where
        Self: Sized,
    {
        if Self::ROW_REUSE && c.k == 3 {
            return tile4_k3::<Self>(buf, rows, c, p0, panel);
        }
        tile4::<Self>(buf, rows, c, p0, panel)
    }
}

/// Plain integer code, one pass of [`NR`] lanes per tile: the shape LLVM's vectoriser
/// turns into vector code (RISC-V with the vector extension, `cfg(regolith_rvv)`, see `build.rs`).
/// Without a vector unit its 32 sums spill (6.5 instructions per MAC on PowerPC 750).
pub(super) struct Lanes;

impl PairMac for Lanes {
    type W = [i32; NR * KR];
    type A = [i32; NR];
    #[inline(always)]
    fn weights(w: &[i8]) -> Self::W {
        Scalar::weights(w)
    }
    #[inline(always)]
    fn zero() -> Self::A {
        [0; NR]
    }
    #[inline(always)]
    fn mac(a: &mut Self::A, x: [i16; 2], w: &Self::W) {
        Scalar::mac(a, x, w)
    }
    #[inline(always)]
    fn finish(a: Self::A) -> [i32; NR] {
        a
    }
}

/// Plain integer code for CPUs without a vector unit (PowerPC, RISC-V without `v`,
/// Cortex-M): [`tile4_passes`], sized for 32 integer registers.
struct Scalar;

impl PairMac for Scalar {
    type W = [i32; NR * KR];
    type A = [i32; NR];
    #[inline(always)]
    fn weights(w: &[i8]) -> Self::W {
        core::array::from_fn(|l| w.get(l).copied().unwrap_or(0) as i32)
    }
    #[inline(always)]
    fn zero() -> Self::A {
        [0; NR]
    }
    #[inline(always)]
    fn mac(a: &mut Self::A, x: [i16; 2], w: &Self::W) {
        let (x0, x1) = (x[0] as i32, x[1] as i32);
        for (n, s) in a.iter_mut().enumerate() {
            *s = s.wrapping_add(x0 * w[KR * n] + x1 * w[KR * n + 1]);
        }
    }
    #[inline(always)]
    fn finish(a: Self::A) -> [i32; NR] {
        a
    }
    #[inline(always)]
    fn tile(
        buf: &[[i16; 2]; ROW_PAIRS],
        rows: Rows,
        c: &Ctx<'_>,
        p0: usize,
        panel: &[i8],
    ) -> Option<[[i32; NR]; MR]> {
        tile4_passes(buf, rows, c, p0, panel)
    }
}

/// `wide`'s 128-bit vectors (a safe API over `core::arch`, chosen at compile time): a tap
/// pair broadcast to 4 lanes times 4 channels' weight pairs is one `i16x8::dot`, i.e.
/// `pmaddwd` on x86-64 (SSE2, the baseline) and `smull` + `addp` on AArch64 NEON.
#[cfg(all(
    any(target_arch = "x86_64", target_arch = "aarch64"),
    not(all(target_arch = "x86_64", target_feature = "avx2"))
))]
pub(super) struct Wide;

#[cfg(all(
    any(target_arch = "x86_64", target_arch = "aarch64"),
    not(all(target_arch = "x86_64", target_feature = "avx2"))
))]
impl PairMac for Wide {
    type W = [wide::i16x8; 2];
    type A = [wide::i32x4; 2];
    #[inline(always)]
    fn weights(w: &[i8]) -> Self::W {
        let h = |o: usize| -> wide::i16x8 {
            let a: [i16; 8] = core::array::from_fn(|l| w.get(o + l).copied().unwrap_or(0) as i16);
            wide::i16x8::from(a)
        };
        [h(0), h(8)]
    }
    #[inline(always)]
    fn zero() -> Self::A {
        [wide::i32x4::splat(0); 2]
    }
    #[inline(always)]
    fn mac(a: &mut Self::A, x: [i16; 2], w: &Self::W) {
        // The pair as one native 32-bit lane, broadcast (`movd` + `pshufd`), seen as 8 i16
        // lanes `x0, x1, x0, x1, ..` (native order both ways, so on any endianness).
        let pair: i32 = bytemuck::cast(x);
        let xb: wide::i16x8 = bytemuck::cast(wide::i32x4::splat(pair));
        a[0] += xb.dot(w[0]);
        a[1] += xb.dot(w[1]);
    }
    #[inline(always)]
    fn finish(a: Self::A) -> [i32; NR] {
        let (lo, hi) = (a[0].to_array(), a[1].to_array());
        core::array::from_fn(|n| if n < 4 { lo[n] } else { hi[n - 4] })
    }
    /// Not on NEON: with the ring's row offsets LLVM gives the tile's inner loop indexed
    /// addresses instead of post-incremented pointers (5 more instructions per 128 MACs;
    /// UNet-8, QEMU plugin: 921.6 M -> 957.7 M). SSE2: 677.1 M -> 655.0 M.
    const RING: bool = cfg!(not(target_arch = "aarch64"));
    /// SSE2: UNet-8 649.0 M -> 638.6 M instructions. Not on NEON, where the 12 products'
    /// temporaries spill (903.8 M -> 1,354.2 M).
    const ROW_REUSE: bool = cfg!(target_arch = "x86_64");
}

/// The AVX2 build's tile (`cfg(target_feature = "avx2")`, e.g. `-C target-cpu=x86-64-v3`):
/// `wide`'s 256-bit vectors, so a tap pair times all [`NR`] = 8 channels' weight pairs is
/// one `i16x16::dot` (`vpmaddwd` ymm), half the instructions of `Wide`; the weights are
/// sign-extended by `vpmovsxbw`.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub(super) struct Wide256;

#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
impl PairMac for Wide256 {
    type W = wide::i16x16;
    type A = wide::i32x8;
    #[inline(always)]
    fn weights(w: &[i8]) -> Self::W {
        let a: [i8; NR * KR] = core::array::from_fn(|l| w.get(l).copied().unwrap_or(0));
        wide::i16x16::from_i8x16(wide::i8x16::from(a))
    }
    #[inline(always)]
    fn zero() -> Self::A {
        wide::i32x8::splat(0)
    }
    #[inline(always)]
    fn mac(a: &mut Self::A, x: [i16; 2], w: &Self::W) {
        // As in `Wide`: the pair broadcast as one native 32-bit lane.
        let pair: i32 = bytemuck::cast(x);
        let xb: wide::i16x16 = bytemuck::cast(wide::i32x8::splat(pair));
        *a += xb.dot(*w);
    }
    #[inline(always)]
    fn finish(a: Self::A) -> [i32; NR] {
        a.to_array()
    }
    /// In the AVX2 build its 16 registers hold both blocks' 8 sums, 2 weight vectors and
    /// a broadcast: UNet-8 (QEMU plugin, `bench/flight_cpu.sh`) 334.8 M -> 305.0 M
    /// instructions. In VNNI builds (there only the transposed convolutions run this
    /// tile) the pair's 8 sums are 8 `vpdpwssd` chains, as in [`tile4_chains`]: the
    /// transposed convolutions' share of a UNet-8 frame 8.0 % -> 5.8 % (perf). Not for
    /// `Wide` (SSE2 689.8 -> 787.0 M, NEON 922.0 -> 1,024.6 M: the 16 sums spill there).
    const PAIRS: bool = true;
    /// UNet-8 251.0 M -> 239.8 M instructions (its 8-channel layers). The pair tile does
    /// not take it: its 8 sums and 6 weight vectors spill (+33 M).
    const ROW_REUSE: bool = true;
    /// AVX-512 VNNI builds: [`tile4_chains`], where LLVM fuses the tile's `vpmaddwd` +
    /// `vpaddd` into `vpdpwssd`.
    #[cfg(regolith_vnni)]
    #[inline(always)]
    fn tile(
        buf: &[[i16; 2]; ROW_PAIRS],
        rows: Rows,
        c: &Ctx<'_>,
        p0: usize,
        panel: &[i8],
    ) -> Option<[[i32; NR]; MR]> {
        tile4_chains(buf, rows, c, p0, panel)
    }
}

/// [`tile4`] with two accumulators per pixel (even and odd tap pairs, added at the end),
/// for builds where LLVM fuses `vpmaddwd` + `vpaddd` into AVX-512 VNNI's `vpdpwssd`
/// (`Wide256` in VNNI builds): that instruction's accumulator is an input, so one chain per pixel waits on
/// its latency every tap pair; eight chains cover it. LLVM's inner loop (objdump of a
/// `-C target-cpu=native` build on the AMD EPYC here): 4 `vpmovsxbw` and 16 `vpdpwssd`
/// with embedded broadcasts, plus 4 loop instructions, per 4 tap pairs of 4 pixels x 8
/// channels (256 MACs). Exact for the same reason as [`tile4`] (integer addition is
/// associative, and each chain's sum is exact in `i32`).
#[cfg(regolith_vnni)]
#[inline(always)]
fn tile4_chains(
    buf: &[[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panel: &[i8],
) -> Option<[[i32; NR]; MR]> {
    let z = Wide256::zero();
    let (mut even, mut odd) = ([z; MR], [z; MR]);
    const TWO: usize = 2 * NR * KR;
    for ky in 0..c.k {
        let (wrow, x) = kernel_row(buf, rows, c, p0, panel, ky)?;
        let ws = wrow.chunks_exact(TWO);
        let wr = ws.remainder();
        let xs = |q: usize| x[q].chunks_exact(2);
        let pixels = xs(0).zip(xs(1)).zip(xs(2)).zip(xs(3));
        for (wv, (((a, b), cc), d)) in ws.zip(pixels) {
            let (w0, w1) = wv.split_at_checked(NR * KR)?;
            let (w0, w1) = (Wide256::weights(w0), Wide256::weights(w1));
            for (q, xq) in [a, b, cc, d].into_iter().enumerate() {
                if let ([x0, x1], Some(e), Some(o)) = (xq, even.get_mut(q), odd.get_mut(q)) {
                    Wide256::mac(e, *x0, &w0);
                    Wide256::mac(o, *x1, &w1);
                }
            }
        }
        // An odd pair count leaves one pair.
        if !wr.is_empty() {
            let w = Wide256::weights(wr);
            for (q, e) in even.iter_mut().enumerate() {
                if let Some(xl) = x[q].chunks_exact(2).remainder().first() {
                    Wide256::mac(e, *xl, &w);
                }
            }
        }
    }
    let mut out = [[0i32; NR]; MR];
    for (o, (e, d)) in out.iter_mut().zip(even.into_iter().zip(odd)) {
        *o = Wide256::finish(e + d);
    }
    Some(out)
}

/// One kernel row of a tile: its weight pairs, and each of the [`MR`] pixels' tap pairs.
type KernelRow<'b> = (&'b [i8], [&'b [[i16; 2]]; MR]);

/// Kernel row `ky` of a tile at strip column `p0`: its weight pairs in `panel` and, for
/// each of the [`MR`] pixels, its tap pairs in the strip buffer (pixels `cp2` pairs apart).
#[inline(always)]
fn kernel_row<'b>(
    buf: &'b [[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panel: &'b [i8],
    ky: usize,
) -> Option<KernelRow<'b>> {
    let (half, st) = (c.half, c.cp2);
    let row_bytes = half * NR * KR;
    let wrow = panel.get(ky * row_bytes..(ky + 1) * row_bytes)?;
    let o = rows.at(ky) + p0 * st;
    let r = buf.get(o..o + (MR - 1) * st + half)?;
    let x = |q: usize| r.get(q * st..q * st + half);
    Some((wrow, [x(0)?, x(1)?, x(2)?, x(3)?]))
}

/// The sums of [`MR`] output pixels (strip columns `p0..p0 + MR`) x [`NR`] channels over
/// all taps, from the strip buffer and one channel block's panel. Written out for
/// `MR = 4` so that one zipped loop (one bound) walks the weights and the four pixels.
#[inline(always)]
fn tile4<M: PairMac>(
    buf: &[[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panel: &[i8],
) -> Option<[[i32; NR]; MR]> {
    let mut acc = [M::zero(); MR];
    for ky in 0..c.k {
        let (wrow, [x0, x1, x2, x3]) = kernel_row(buf, rows, c, p0, panel, ky)?;
        let pixels = x0.iter().zip(x1).zip(x2).zip(x3);
        for (wv, (((a, b), c), d)) in wrow.chunks_exact(NR * KR).zip(pixels) {
            let w = M::weights(wv);
            M::mac(&mut acc[0], *a, &w);
            M::mac(&mut acc[1], *b, &w);
            M::mac(&mut acc[2], *c, &w);
            M::mac(&mut acc[3], *d, &w);
        }
    }
    Some(acc.map(M::finish))
}

/// [`tile4`] for two channel blocks (`panels`) at once: each pixel's tap pair is
/// broadcast once for both blocks' weights, `2 x MR` sums in registers.
#[inline(always)]
fn tile4_pair<M: PairMac>(
    buf: &[[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panels: [&[i8]; 2],
) -> Option<[[[i32; NR]; MR]; 2]> {
    let mut a0 = [M::zero(); MR];
    let mut a1 = [M::zero(); MR];
    let row_bytes = c.half * NR * KR;
    for ky in 0..c.k {
        let (w0, [x0, x1, x2, x3]) = kernel_row(buf, rows, c, p0, panels[0], ky)?;
        let w1 = panels[1].get(ky * row_bytes..(ky + 1) * row_bytes)?;
        let pixels = x0.iter().zip(x1).zip(x2).zip(x3);
        let ws = w0.chunks_exact(NR * KR).zip(w1.chunks_exact(NR * KR));
        for ((wa, wb), (((a, b), cc), d)) in ws.zip(pixels) {
            let (wa, wb) = (M::weights(wa), M::weights(wb));
            for (q, x) in [a, b, cc, d].into_iter().enumerate() {
                if let (Some(s0), Some(s1)) = (a0.get_mut(q), a1.get_mut(q)) {
                    M::mac(s0, *x, &wa);
                    M::mac(s1, *x, &wb);
                }
            }
        }
    }
    Some([a0.map(M::finish), a1.map(M::finish)])
}

/// The `MR + K - 1` input pixels one kernel row of a `K`-wide tile reads: for each, the
/// input channel pair `ci`, from the strip buffer (pixels `cp2` pairs apart).
#[inline(always)]
fn tile_inputs<'b, const K: usize>(
    buf: &'b [[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    ky: usize,
) -> Option<&'b [[i16; 2]]> {
    let o = rows.at(ky) + p0 * c.cp2;
    buf.get(o..o + (MR + K - 1) * c.cp2)
}

/// Kernel row `ky`'s weights of tap `kx` (its `cp2` channel pairs) in a panel.
#[inline(always)]
fn tap_weights<'b>(panel: &'b [i8], c: &Ctx<'_>, ky: usize, kx: usize) -> Option<&'b [i8]> {
    let pair = NR * KR;
    let at = (ky * c.half + kx * c.cp2) * pair;
    panel.get(at..at + c.cp2 * pair)
}

/// [`tile4`] for `k = 3`, input-stationary along the row: per kernel row and input
/// channel pair, the three taps' weights are loaded once and each of the tile's 6 input
/// pixels is broadcast once for the (up to 3) output pixels that read it, instead of once
/// per output pixel and tap (12). Same sums (integer addition is associative).
#[inline(always)]
fn tile4_k3<M: PairMac>(
    buf: &[[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panel: &[i8],
) -> Option<[[i32; NR]; MR]> {
    const K: usize = 3;
    let mut acc = [M::zero(); MR];
    let st = c.cp2;
    for ky in 0..K {
        let x = tile_inputs::<K>(buf, rows, c, p0, ky)?;
        let w = [0, 1, 2].map(|kx| tap_weights(panel, c, ky, kx));
        let [Some(w0), Some(w1), Some(w2)] = w else {
            return None;
        };
        let taps = w0
            .chunks_exact(NR * KR)
            .zip(w1.chunks_exact(NR * KR))
            .zip(w2.chunks_exact(NR * KR));
        for (ci, ((a, b), d)) in taps.enumerate() {
            let w = [M::weights(a), M::weights(b), M::weights(d)];
            for j in 0..MR + K - 1 {
                let xj = x.get(j * st + ci)?;
                for (kx, w) in w.iter().enumerate() {
                    if let Some(s) = j.checked_sub(kx).and_then(|p| acc.get_mut(p)) {
                        M::mac(s, *xj, w);
                    }
                }
            }
        }
    }
    Some(acc.map(M::finish))
}

/// Channels of one pass of [`tile4_passes`].
const PASS: usize = 2;

/// [`tile4`] for plain integer code: the [`NR`] channels in passes of [`PASS`], each over
/// all taps, one tap of the pair at a time, so that a pass's `MR x PASS` = 8 sums, its 2
/// weights and 4 inputs and the pointers stay in the integer registers of PowerPC and
/// RISC-V. Measured under QEMU (UNet-8, `bench/flight_cpu.sh` and the plugin's block
/// profile; instructions per MAC of the whole network, transposed convolutions still on
/// the vectoriser's path): one pass of 8 channels spilled its 32 sums (6.52 on PowerPC 750,
/// 6.39 on RV64GC); passes of 4 channels still spilled (5.89 and 5.57: LLVM's scheduler
/// hoists the 16 multiplies above their adds); both taps of a pair in one loop body, 2
/// channels, spilled on PowerPC (4.91, RV64GC 4.94); passes of 2, one tap at a time, give
/// PowerPC a 26-instruction loop for 8 MACs (4.50, RV64GC 5.24). Each weight is loaded
/// once per 4 pixels and each input once per 2 channels, from the strip buffer in L1.
#[inline(always)]
fn tile4_passes(
    buf: &[[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panel: &[i8],
) -> Option<[[i32; NR]; MR]> {
    let mut out = [[0i32; NR]; MR];
    for h in 0..NR / PASS {
        let mut acc = [[0i32; PASS]; MR];
        for ky in 0..c.k {
            let (wrow, [x0, x1, x2, x3]) = kernel_row(buf, rows, c, p0, panel, ky)?;
            for r in 0..KR {
                let pixels = x0.iter().zip(x1).zip(x2).zip(x3);
                for (wv, (((a, b), cc), d)) in wrow.chunks_exact(NR * KR).zip(pixels) {
                    let w: [i32; PASS] = core::array::from_fn(|n| {
                        wv.get(KR * (h * PASS + n) + r).copied().unwrap_or(0) as i32
                    });
                    for (s, x) in acc.iter_mut().zip([a[r], b[r], cc[r], d[r]]) {
                        let x = x as i32;
                        for (s, w) in s.iter_mut().zip(w) {
                            *s = s.wrapping_add(x * w);
                        }
                    }
                }
            }
        }
        for (o, a) in out.iter_mut().zip(acc) {
            if let Some(o) = o.get_mut(h * PASS..(h + 1) * PASS) {
                o.copy_from_slice(&a);
            }
        }
    }
    Some(out)
}

/// [`tile4`] for one pixel (a strip's last `< MR` columns).
#[inline(always)]
pub(super) fn tile1<M: PairMac>(
    buf: &[[i16; 2]; ROW_PAIRS],
    rows: Rows,
    c: &Ctx<'_>,
    p0: usize,
    panel: &[i8],
) -> Option<[i32; NR]> {
    let mut acc = M::zero();
    let half = c.half;
    let row_bytes = half * NR * KR;
    for ky in 0..c.k {
        let wrow = panel.get(ky * row_bytes..(ky + 1) * row_bytes)?;
        let o = rows.at(ky) + p0 * c.cp2;
        let x = buf.get(o..o + half)?;
        for (wv, a) in wrow.chunks_exact(NR * KR).zip(x) {
            M::mac(&mut acc, *a, &M::weights(wv));
        }
    }
    Some(M::finish(acc))
}

/// Per-pixel path for layers too wide for the strip buffer: the same sums tap by tap.
fn direct(c: &Ctx<'_>, out: &mut [i8], ol: Layout, zp_out: i32) -> Option<()> {
    let blocks = c.cout.div_ceil(NR);
    let bb = c.block_bytes();
    let cp = c.cp2 * KR;
    for b in 0..blocks {
        let oc0 = b * NR;
        let nq = NR.min(c.cout - oc0);
        let params = LaneRequant::<NR>::from_channels(c.rq, oc0, zp_out);
        let panel = c.w.get(b * bb..(b + 1) * bb)?;
        for oy in 0..c.h {
            for ox in 0..c.wd {
                let mut acc = [0i32; NR];
                for (t, wv) in panel.chunks_exact(NR * KR).enumerate() {
                    let (ky, j) = (t / c.half.max(1), t % c.half.max(1));
                    let iy = (oy + ky).checked_sub(c.pad);
                    for r in 0..KR {
                        let (kx, ci) = ((j * KR + r) / cp.max(1), (j * KR + r) % cp.max(1));
                        let ix = (ox + kx).checked_sub(c.pad);
                        let v = c.tap(iy, ix, ci) as i32;
                        for (n, s) in acc.iter_mut().enumerate() {
                            let w = wv.get(KR * n + r).copied().unwrap_or(0) as i32;
                            *s = s.wrapping_add(v * w);
                        }
                    }
                }
                let ob = (oy * c.wd + ox) * ol.stride + ol.offset + oc0;
                params.store(&acc, out.get_mut(ob..ob + nq)?);
            }
        }
    }
    Some(())
}
