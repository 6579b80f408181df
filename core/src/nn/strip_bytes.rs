//! The byte strip buffer shared by the dot-product tiles ([`crate::nn::conv_vnni`]'s
//! `vpdpbusd`, [`crate::nn::conv_sdot`]'s `sdot`): the `k` input rows of a strip of output
//! pixels as bytes, each pixel's taps of one kernel row contiguous (`k x padded C_in`, the
//! panel's tap order), with the zero point wherever the oracle pads; and the per-channel
//! corrections that turn the sums over those bytes into `sum (x - zp) w`.
//!
//! The bytes are `x ^ flip`: `flip = 0x80` stores `x + 128` (unsigned, for `vpdpbusd`),
//! `flip = 0` the signed input itself (for `sdot`). Padding, outside the image and in the
//! padding channel (whose weights are 0), is `zp ^ flip`, so that the sum over every tap is
//! `sum (x ^ flip) w = sum (x - zp) w + z sum w` with `z = zp + 128` or `zp`; the kernels
//! subtract [`corrections`], `z sum w` per channel, computed once per layer.
//!
//! The buffer's `k` rows are a ring ([`Strip`]'s row offsets, set per output row): a strip
//! is walked top to bottom and each output row copies one new input row (all `k` at the
//! strip's top). UNet-8 (QEMU plugin, AArch64 `+dotprod`): 337.1 M -> 243.8 M instructions.

use crate::nn::conv::MAX_KERNEL_SIZE;
use crate::nn::conv_tiled::{fill_row, fill_rows, Ctx, Ring, MR};
use crate::nn::panel::{KR, NR};
use crate::nn::requant_lanes::LaneRequant;
use crate::nn::tensor::Layout;

/// Bytes of the strip buffer (6 KiB of stack, as the `i16` strip of the other tiles).
pub const STRIP_BYTES: usize = 6144;

/// Channel blocks of a layer these tiles take (512 output channels).
pub const MAX_BLOCKS: usize = 64;

/// Input channels of a layer these tiles take: keeps `sum (x ^ flip) w` inside `i32`
/// (`255 * 128 * 7^2 * 512 < 2^31`).
pub const MAX_IN: usize = 512;

/// Bytes of a quad's weights: two tap pairs of [`NR`] channels.
pub const QUAD_W: usize = 2 * NR * KR;

/// A quad's weights as 32 bytes: a whole quad, or a half quad (16 bytes) with the rest 0.
/// Fixed-length copies only (a variable-length one became a `memcpy` call, 8 % of a VNNI
/// frame).
#[inline(always)]
pub(super) fn quad_bytes(w: &[i8]) -> [i8; QUAD_W] {
    let mut b = [0i8; QUAD_W];
    match (
        w.get(..QUAD_W),
        w.get(..QUAD_W / 2),
        b.get_mut(..QUAD_W / 2),
    ) {
        (Some(full), _, _) => b.copy_from_slice(full),
        (None, Some(half), Some(d)) => d.copy_from_slice(half),
        _ => {}
    }
    b
}

/// Per block and channel, `z * sum w` over the channel's whole kernel (`z` as in the
/// module doc).
pub(super) fn corrections(
    c: &Ctx<'_>,
    blocks: usize,
    bb: usize,
    z: i32,
) -> Option<[[i32; NR]; MAX_BLOCKS]> {
    let mut corr = [[0i32; NR]; MAX_BLOCKS];
    for (b, corr) in corr.iter_mut().enumerate().take(blocks) {
        let panel = c.w.get(b * bb..(b + 1) * bb)?;
        let mut sum = [0i32; NR];
        for pair in panel.chunks_exact(NR * KR) {
            for (s, w) in sum.iter_mut().zip(pair.chunks_exact(KR)) {
                *s = w.iter().fold(*s, |s, &v| s.wrapping_add(v as i32));
            }
        }
        *corr = sum.map(|s| s.wrapping_mul(z));
    }
    Some(corr)
}

/// Copies (`x ^ flip`) the `k` input rows of output row `oy`, columns `sx - pad ..`, into
/// `buf` (`rb` bytes per row): `zp ^ flip` outside the image and in the padding channel.
/// [`crate::nn::conv_tiled::fill_rows`] in bytes.
pub(super) fn fill(
    c: &Ctx<'_>,
    oy: usize,
    sx: usize,
    cols: usize,
    rb: usize,
    buf: &mut [u8; STRIP_BYTES],
    flip: u8,
) -> Option<()> {
    let zu = (c.zp as u8) ^ flip;
    fill_rows(c, oy, sx, cols, rb, &mut buf[..], zu, |x, d| {
        flipped(x, d, flip)
    })
}

/// `dst = src ^ flip` as bytes.
#[inline(always)]
fn flipped(src: &[i8], dst: &mut [u8], flip: u8) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = (s as u8) ^ flip;
    }
}

/// The strip geometry of one layer: where a kernel row's weights and a pixel's taps are.
#[derive(Clone, Copy)]
pub(super) struct Strip {
    /// Bytes per buffered kernel row.
    pub(super) rb: usize,
    /// First byte of each kernel row: the buffer's `k` rows are a ring, as the `i16`
    /// strip's ([`crate::nn::conv_tiled`]'s `Rows`), set per output row by [`run`].
    off: [usize; MAX_KERNEL_SIZE],
    /// Padded input channels (bytes per pixel).
    pub(super) cp: usize,
    pub(super) k: usize,
    /// Tap pairs per kernel row.
    pub(super) half: usize,
}

impl Strip {
    /// The layer's strip (buffer columns and output pixels per strip) if these tiles take
    /// it: at least [`MR`] output pixels per strip, `C_in <= MAX_IN`, at most `MAX_BLOCKS`
    /// channel blocks; a strip is a multiple of [`MR`] unless the row is shorter.
    fn plan(c: &Ctx<'_>) -> Option<(Strip, usize, usize)> {
        let cp = c.cp2 * KR;
        if cp == 0 || c.cin > MAX_IN || c.cout.div_ceil(NR) > MAX_BLOCKS {
            return None;
        }
        // Buffer columns per kernel row: a strip of `s` pixels needs `s + k - 1`.
        let cols = STRIP_BYTES / (c.k * cp);
        if cols < c.k - 1 + MR {
            return None;
        }
        let strip = (cols - (c.k - 1)).min(c.wd);
        let strip = if strip >= MR {
            strip - strip % MR
        } else {
            strip
        };
        let s = Strip {
            rb: cols * cp,
            off: Ring::new(c.k).offsets(cols * cp),
            cp,
            k: c.k,
            half: c.half,
        };
        Some((s, cols, strip))
    }

    /// Kernel row `ky`'s weights in `panel`.
    #[inline(always)]
    pub(super) fn weights<'b>(&self, panel: &'b [i8], ky: usize) -> Option<&'b [i8]> {
        let wb = self.half * NR * KR;
        panel.get(ky * wb..(ky + 1) * wb)
    }

    /// The taps of kernel row `ky` of the [`MR`] pixels `p..p + MR`.
    #[inline(always)]
    pub(super) fn taps4<'b>(
        &self,
        buf: &'b [u8; STRIP_BYTES],
        p: usize,
        ky: usize,
    ) -> Option<[&'b [u8]; MR]> {
        Some([
            self.taps(buf, p, ky)?,
            self.taps(buf, p + 1, ky)?,
            self.taps(buf, p + 2, ky)?,
            self.taps(buf, p + 3, ky)?,
        ])
    }

    /// Pixel `p`'s taps of kernel row `ky` in the buffer.
    #[inline(always)]
    pub(super) fn taps<'b>(
        &self,
        buf: &'b [u8; STRIP_BYTES],
        p: usize,
        ky: usize,
    ) -> Option<&'b [u8]> {
        let o = self.off.get(ky).copied().unwrap_or(0) + p * self.cp;
        buf.get(o..o + self.half * KR)
    }
}

/// A dot-product tile over the byte strip: the raw sums `sum (x ^ flip) w` of [`MR`]
/// pixels, or one, for one channel block.
pub(super) trait DotTile {
    /// One pixel's [`NR`] sums in the tile's registers.
    type Acc: Copy;
    /// The byte transform of the strip (module doc): `0x80` (bytes read unsigned) or 0
    /// (bytes read signed).
    const FLIP: u8;
    fn four(s: &Strip, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<[Self::Acc; MR]>;
    fn one(s: &Strip, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<Self::Acc>;
    /// `sums - corr` as plain lanes.
    fn finish(a: Self::Acc, corr: &[i32; NR]) -> [i32; NR];
    /// Whether [`Self::four_pair`] is the tile's own (two blocks per input broadcast).
    const PAIRS: bool = false;
    /// [`Self::four`] for two channel blocks.
    #[inline(always)]
    fn four_pair(
        s: &Strip,
        buf: &[u8; STRIP_BYTES],
        p: usize,
        panels: [&[i8]; 2],
    ) -> Option<[[Self::Acc; MR]; 2]> {
        Some([
            Self::four(s, buf, p, panels[0])?,
            Self::four(s, buf, p, panels[1])?,
        ])
    }
}

/// Computes the layer if tile `T` takes it ([`Strip::plan`]): `None` if it does not (the
/// caller runs the strip tiles of [`crate::nn::conv_tiled`]), else the result (`Some(None)`
/// for a slice that does not match, which the caller's checks exclude).
pub(super) fn layer<T: DotTile>(
    c: &Ctx<'_>,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) -> Option<Option<()>> {
    let (t, cols, strip) = Strip::plan(c)?;
    Some(run::<T>(c, &t, cols, strip, out, ol, zp_out))
}

fn run<T: DotTile>(
    c: &Ctx<'_>,
    t: &Strip,
    cols: usize,
    strip: usize,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) -> Option<()> {
    let mut buf = [0u8; STRIP_BYTES];
    let blocks = c.cout.div_ceil(NR);
    let bb = c.k * c.half * NR * KR;
    // The padding byte's value as the tile reads it: `zp + 128` unsigned, or `zp`.
    let z = c.zp as i32 + if T::FLIP == 0 { 0 } else { 128 };
    let corr = corrections(c, blocks, bb, z)?;
    let zu = (c.zp as u8) ^ T::FLIP;
    let mut sx = 0;
    while sx < c.wd {
        let s = strip.min(c.wd - sx);
        let mut ring = Ring::new(c.k);
        for oy in 0..c.h {
            if oy == 0 {
                fill(c, oy, sx, cols, t.rb, &mut buf, T::FLIP)?;
            } else {
                let slot = ring.advance();
                let r = buf.get_mut(slot * t.rb..(slot + 1) * t.rb)?;
                fill_row(c, oy + c.k - 1, sx, cols, r, zu, &|x, d| {
                    flipped(x, d, T::FLIP)
                })?;
            }
            let t = &Strip {
                off: ring.offsets(t.rb),
                ..*t
            };
            let mut b = 0;
            while b < blocks {
                let oc0 = b * NR;
                let params = LaneRequant::<NR>::from_channels(c.rq, oc0, zp_out);
                let panel = c.w.get(b * bb..(b + 1) * bb)?;
                let at = |p: usize| (oy * c.wd + sx + p) * ol.stride + ol.offset + oc0;
                if T::PAIRS && b + 2 <= blocks {
                    let (c0, c1) = (corr.get(b)?, corr.get(b + 1)?);
                    let p1 = LaneRequant::<NR>::from_channels(c.rq, oc0 + NR, zp_out);
                    let nq = NR.min(c.cout - oc0 - NR);
                    let panel1 = c.w.get((b + 1) * bb..(b + 2) * bb)?;
                    let mut p = 0;
                    while p + MR <= s {
                        let [a0, a1] = T::four_pair(t, &buf, p, [panel, panel1])?;
                        for (q, (x, y)) in a0.into_iter().zip(a1).enumerate() {
                            let ob = at(p + q);
                            params.put(&T::finish(x, c0), out, ob, NR)?;
                            p1.put(&T::finish(y, c1), out, ob + NR, nq)?;
                        }
                        p += MR;
                    }
                    while p < s {
                        let ob = at(p);
                        let x = T::finish(T::one(t, &buf, p, panel)?, c0);
                        params.put(&x, out, ob, NR)?;
                        let y = T::finish(T::one(t, &buf, p, panel1)?, c1);
                        p1.put(&y, out, ob + NR, nq)?;
                        p += 1;
                    }
                    b += 2;
                    continue;
                }
                let corr = corr.get(b)?;
                let nq = NR.min(c.cout - oc0);
                // The store written out twice: one closure over `out` for both loops made
                // the shipped model 8 % slower (VNNI build).
                let mut p = 0;
                while p + MR <= s {
                    for (q, a) in T::four(t, &buf, p, panel)?.into_iter().enumerate() {
                        let a = T::finish(a, corr);
                        let ob = at(p + q);
                        params.put(&a, out, ob, nq)?;
                    }
                    p += MR;
                }
                while p < s {
                    let a = T::finish(T::one(t, &buf, p, panel)?, corr);
                    let ob = at(p);
                    params.put(&a, out, ob, nq)?;
                    p += 1;
                }
                b += 1;
            }
        }
        sx += s;
    }
    Some(())
}
