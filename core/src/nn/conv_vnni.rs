//! The convolution tile of x86-64 builds with AVX-512 VNNI (`cfg(regolith_vnni)`, set by
//! `build.rs` for `avx512vnni` + `avx512vl`, e.g. `-C target-cpu=native` on such a CPU or
//! `x86-64-v4` plus `+avx512vnni`): `vpdpbusd` ymm,
//! four taps times eight channels (32 multiply-accumulates) in one instruction, on the
//! same packed weights as [`crate::nn::conv_tiled`] and with its bits.
//!
//! Method. `vpdpbusd` multiplies unsigned by signed bytes, so the strip buffer holds the
//! input as `u = x + 128` (`x ^ 0x80`), with `zp + 128` wherever the oracle pads by the
//! zero point (outside the image), and the sums are corrected per channel:
//! `sum (x - zp) w = sum u w - (zp + 128) sum w`, the weights' sum over the whole kernel
//! of the channel computed once per layer. Both sides are exact in `i32`: a product is at
//! most `255 * 128` in magnitude, four of them fit the instruction's 16-bit-exact
//! intermediate and its non-saturating 32-bit add, and `|sum u w| <= 255 * 128 * k^2 C_in`
//! stays below `2^31` for every layer the panel layout admits here (`C_in <= 512`).
//!
//! The panel's tap pairs (`NR x KR` bytes channel-major) are regrouped in registers into
//! quads: two consecutive pairs, 32 bytes, become per channel `[t0 t1 t2 t3]` by one
//! `vpermq` and one `vpshufb`, shared by the tile's four pixels; a row with an odd pair
//! count ends in a half quad whose missing weights are 0. Each pixel's sum is kept in two
//! accumulators (even and odd quads), eight chains per tile, so the instruction's latency
//! is covered (an 8-pixel tile, 16 accumulators, was slower: LLVM rebuilt the pixel
//! addresses with `lea` chains). Requantization is [`crate::nn::requant_lanes`], as in the
//! AVX2 tile.
//!
//! Layers this tile does not take (a buffer row too short for [`MR`] pixels, more than
//! [`MAX_BLOCKS`] channel blocks, more than 512 input channels) run
//! [`crate::nn::conv_tiled`]'s strip tiles (the AVX2 code, `vpdpwssd` over eight chains).
//!
//! Safety: the core stays `forbid(unsafe_code)`. The AVX2 operations are `safe_arch`'s;
//! `vpdpbusd` is [`regolith_vnni::dpbusd`], the one `unsafe` entry of the flight code, in
//! its own tiny crate with its safety argument (a `#[target_feature]` intrinsic is safe to
//! call only from a function carrying the attribute, which a build-wide `-C target-cpu`
//! does not count as).
//!
//! Measured (`bench/flight_workload_wall.py`, README "AVX-512 VNNI"): with
//! `-C target-cpu=native` on this project's AMD EPYC, UNet-8 18.1 -> 14.2 ms and the shipped
//! model 18.6 -> 15.8 ms against the `vpdpwssd` tile ([`crate::nn::conv_tiled`]'s
//! `tile4_chains`). LLVM turns `quad_weights_full`'s permute and shuffle into one
//! `vpermw`; the inner loop is 4 `vpermw`, 16 `vpbroadcastd` and 16 `vpdpbusd` per 512 MACs.
//!
//! Memory: the strip buffer, [`STRIP_BYTES`] bytes (6 KiB, as the AVX2 tile's), and the
//! corrections, [`MAX_BLOCKS`] x [`NR`] `i32` (2 KiB), on the stack.

use regolith_vnni::dpbusd;
use safe_arch::{
    add_i32_m256i, m256i, set_splat_i32_m256i, shuffle_ai_i64_all_m256i, shuffle_av_i8z_half_m256i,
    sub_i32_m256i, zeroed_m256i,
};

use crate::nn::conv_tiled::{Ctx, MR};
use crate::nn::panel::{KR, NR};
use crate::nn::requant_lanes::LaneRequant;
use crate::nn::tensor::Layout;

/// Bytes of the strip buffer.
pub const STRIP_BYTES: usize = 6144;

/// Channel blocks of a layer this tile takes (512 output channels).
pub const MAX_BLOCKS: usize = 64;

/// Input channels of a layer this tile takes (keeps `sum u w` inside `i32`).
const MAX_IN: usize = 512;

/// Bytes of a quad's weights: two tap pairs of [`NR`] channels.
const QUAD_W: usize = 2 * NR * KR;

/// Computes the layer if this tile takes it: `None` if it does not (the caller runs the
/// strip tiles), else the result (`Some(None)` for a slice that does not match, which the
/// caller's checks exclude).
pub(super) fn tiled(c: &Ctx<'_>, out: &mut [i8], ol: Layout, zp_out: i32) -> Option<Option<()>> {
    let cp = c.cp2 * KR;
    let blocks = c.cout.div_ceil(NR);
    if cp == 0 || c.cin > MAX_IN || blocks > MAX_BLOCKS {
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
    Some(run(c, strip, cols, out, ol, zp_out))
}

fn run(
    c: &Ctx<'_>,
    strip: usize,
    cols: usize,
    out: &mut [i8],
    ol: Layout,
    zp_out: i32,
) -> Option<()> {
    let mut buf = [0u8; STRIP_BYTES];
    let cp = c.cp2 * KR;
    let rb = cols * cp;
    let blocks = c.cout.div_ceil(NR);
    let bb = c.k * c.half * NR * KR;
    let corr = corrections(c, blocks, bb)?;
    let t = Tile {
        rb,
        cp,
        k: c.k,
        half: c.half,
    };
    for oy in 0..c.h {
        let mut sx = 0;
        while sx < c.wd {
            let s = strip.min(c.wd - sx);
            fill(c, oy, sx, cols, rb, &mut buf)?;
            for (b, corr) in corr.iter().enumerate().take(blocks) {
                let oc0 = b * NR;
                let nq = NR.min(c.cout - oc0);
                let params = LaneRequant::<NR>::from_channels(c.rq, oc0, zp_out);
                let panel = c.w.get(b * bb..(b + 1) * bb)?;
                let at = |p: usize| (oy * c.wd + sx + p) * ol.stride + ol.offset + oc0;
                let corr = m256i::from(*corr);
                // The store written out twice: one closure over `out` for both loops made
                // the shipped model 8 % slower.
                let mut p = 0;
                while p + MR <= s {
                    for (q, a) in t.four(&buf, p, panel)?.into_iter().enumerate() {
                        let a = <[i32; NR]>::from(sub_i32_m256i(a, corr));
                        let ob = at(p + q);
                        params.store(&a, out.get_mut(ob..ob + nq)?);
                    }
                    p += MR;
                }
                while p < s {
                    let a = <[i32; NR]>::from(sub_i32_m256i(t.one(&buf, p, panel)?, corr));
                    let ob = at(p);
                    params.store(&a, out.get_mut(ob..ob + nq)?);
                    p += 1;
                }
            }
            sx += s;
        }
    }
    Some(())
}

/// Per block and channel, `(zp + 128) * sum w` over the channel's whole kernel.
fn corrections(c: &Ctx<'_>, blocks: usize, bb: usize) -> Option<[[i32; NR]; MAX_BLOCKS]> {
    let mut corr = [[0i32; NR]; MAX_BLOCKS];
    let zu = c.zp as i32 + 128;
    for (b, corr) in corr.iter_mut().enumerate().take(blocks) {
        let panel = c.w.get(b * bb..(b + 1) * bb)?;
        let mut sum = [0i32; NR];
        for pair in panel.chunks_exact(NR * KR) {
            for (s, w) in sum.iter_mut().zip(pair.chunks_exact(KR)) {
                *s = w.iter().fold(*s, |s, &v| s.wrapping_add(v as i32));
            }
        }
        *corr = sum.map(|s| s.wrapping_mul(zu));
    }
    Some(corr)
}

/// Widens (`u = x + 128`) the `k` input rows of output row `oy`, columns `sx - pad ..`,
/// into `buf` (`rb` bytes per row): `zp + 128` outside the image, and in the padding
/// channel (whose weights are 0). As [`crate::nn::conv_tiled`]'s fill, in bytes.
fn fill(
    c: &Ctx<'_>,
    oy: usize,
    sx: usize,
    cols: usize,
    rb: usize,
    buf: &mut [u8; STRIP_BYTES],
) -> Option<()> {
    let cp = c.cp2 * KR;
    let zu = (c.zp as i32 + 128) as u8;
    let lo = c.pad.saturating_sub(sx).min(cols);
    let hi = (c.wd + c.pad).saturating_sub(sx).min(cols).max(lo);
    let dense = c.il.stride == c.cin && c.cin == cp;
    for ky in 0..c.k {
        let row = buf.get_mut(ky * rb..(ky + 1) * rb)?;
        let iy = match (oy + ky).checked_sub(c.pad) {
            Some(iy) if iy < c.h => iy,
            _ => {
                row.fill(zu);
                continue;
            }
        };
        // Only where there is a border (each call is a `memset`).
        if lo > 0 {
            row.get_mut(..lo * cp)?.fill(zu);
        }
        if hi < cols {
            row.get_mut(hi * cp..)?.fill(zu);
        }
        if hi == lo {
            continue;
        }
        let at = (iy * c.wd + sx + lo - c.pad) * c.il.stride + c.il.offset;
        if dense {
            let n = (hi - lo) * cp;
            offset(c.x.get(at..at + n)?, row.get_mut(lo * cp..lo * cp + n)?);
        } else {
            let px = row.get_mut(lo * cp..hi * cp)?.chunks_exact_mut(cp);
            for (i, d) in px.enumerate() {
                let a = at + i * c.il.stride;
                let (v, pad) = d.split_at_mut(c.cin.min(cp));
                offset(c.x.get(a..a + v.len())?, v);
                pad.fill(zu);
            }
        }
    }
    Some(())
}

/// `dst = src + 128` as bytes.
#[inline(always)]
fn offset(src: &[i8], dst: &mut [u8]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = (s as u8) ^ 0x80;
    }
}

/// A quad's weights (32 bytes, or 16 for a half quad, the rest 0) regrouped per channel
/// as `[t0 t1 t2 t3]`: lane `n` of the result is channel `n`'s four taps. Fixed-length
/// copies only (a variable-length one became a `memcpy` call, 8 % of a frame).
#[inline(always)]
fn quad_weights(w: &[i8]) -> m256i {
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
    quad_weights_full(&b)
}

/// [`quad_weights`] of a whole quad.
#[inline(always)]
fn quad_weights_full(w: &[i8; QUAD_W]) -> m256i {
    // 64-bit units [p0 lo, p0 hi, p1 lo, p1 hi] -> [p0 lo, p1 lo | p0 hi, p1 hi]: each
    // 128-bit lane then holds four channels' pairs of both halves.
    let v = shuffle_ai_i64_all_m256i::<0b11_01_10_00>(m256i::from(*w));
    // Within a lane: channel n's pair of p0 (bytes 2n, 2n+1), then of p1 (8 + 2n, 9 + 2n).
    const GROUP: [u8; 32] = {
        let mut g = [0u8; 32];
        let mut i = 0;
        while i < 32 {
            let (n, t) = ((i % 16) / 4, i % 4);
            g[i] = (2 * n + (t % 2) + 8 * (t / 2)) as u8;
            i += 1;
        }
        g
    };
    shuffle_av_i8z_half_m256i(v, m256i::from(GROUP))
}

/// A quad of one pixel's inputs (4 bytes, or 2 for a half quad), broadcast.
#[inline(always)]
fn quad_input(x: &[u8]) -> m256i {
    let b = match (x.get(..4), x.get(..2)) {
        (Some(&[a, b, c, d]), _) => [a, b, c, d],
        (None, Some(&[a, b])) => [a, b, 0, 0],
        _ => [0; 4],
    };
    set_splat_i32_m256i(i32::from_ne_bytes(b))
}

/// [`quad_input`] of a whole quad.
#[inline(always)]
fn quad_input_full(x: &[u8; 4]) -> m256i {
    set_splat_i32_m256i(i32::from_ne_bytes(*x))
}

/// `vpdpbusd`: `acc + sum u s` per lane, four unsigned x signed byte products.
#[inline(always)]
fn vnni(acc: m256i, u: m256i, s: m256i) -> m256i {
    m256i(dpbusd(acc.0, u.0, s.0))
}

/// The geometry of one layer's strip buffer.
struct Tile {
    /// Bytes per buffered kernel row.
    rb: usize,
    /// Padded input channels (bytes per pixel).
    cp: usize,
    k: usize,
    /// Tap pairs per kernel row.
    half: usize,
}

impl Tile {
    /// Kernel row `ky`'s weights in `panel`.
    #[inline(always)]
    fn weights<'b>(&self, panel: &'b [i8], ky: usize) -> Option<&'b [i8]> {
        let wb = self.half * NR * KR;
        panel.get(ky * wb..(ky + 1) * wb)
    }

    /// Pixel `p`'s taps of kernel row `ky` in the buffer.
    #[inline(always)]
    fn taps<'b>(&self, buf: &'b [u8; STRIP_BYTES], p: usize, ky: usize) -> Option<&'b [u8]> {
        let o = ky * self.rb + p * self.cp;
        buf.get(o..o + self.half * KR)
    }

    /// The raw sums `sum u w` of pixels `p..p + MR`, channel block `panel`.
    #[inline(always)]
    fn four(&self, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<[m256i; MR]> {
        let z = zeroed_m256i();
        let (mut even, mut odd) = ([z; MR], [z; MR]);
        for ky in 0..self.k {
            let w = self.weights(panel, ky)?;
            let x = [
                self.taps(buf, p, ky)?,
                self.taps(buf, p + 1, ky)?,
                self.taps(buf, p + 2, ky)?,
                self.taps(buf, p + 3, ky)?,
            ];
            // Two quads at a time, into the even and odd accumulators.
            let ws = w.chunks_exact(2 * QUAD_W);
            let xs = |q: usize| x[q].chunks_exact(8);
            let (wr, xr) = (ws.remainder(), x.map(|v| v.chunks_exact(8).remainder()));
            for (wv, (((a, b), cc), d)) in ws.zip(xs(0).zip(xs(1)).zip(xs(2)).zip(xs(3))) {
                let (w0, w1) = wv.split_at_checked(QUAD_W)?;
                let w0 = quad_weights_full(w0.try_into().ok()?);
                let w1 = quad_weights_full(w1.try_into().ok()?);
                for (q, xq) in [a, b, cc, d].into_iter().enumerate() {
                    let (x0, x1) = xq.split_at_checked(4)?;
                    even[q] = vnni(even[q], quad_input_full(x0.try_into().ok()?), w0);
                    odd[q] = vnni(odd[q], quad_input_full(x1.try_into().ok()?), w1);
                }
            }
            // The rest: a quad, a half quad, or both.
            for (i, wv) in wr.chunks(QUAD_W).enumerate() {
                let wq = quad_weights(wv);
                for (q, xr) in xr.iter().enumerate() {
                    let xv = xr.get(4 * i..).map_or(&[][..], |r| r.get(..4).unwrap_or(r));
                    odd[q] = vnni(odd[q], quad_input(xv), wq);
                }
            }
        }
        let mut s = [z; MR];
        for (s, (e, o)) in s.iter_mut().zip(even.into_iter().zip(odd)) {
            *s = add_i32_m256i(e, o);
        }
        Some(s)
    }

    /// [`Self::four`] for one pixel (a strip's last `< MR` columns).
    #[inline(always)]
    fn one(&self, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<m256i> {
        let mut acc = zeroed_m256i();
        for ky in 0..self.k {
            let (w, x) = (self.weights(panel, ky)?, self.taps(buf, p, ky)?);
            for (wv, xv) in w.chunks(QUAD_W).zip(x.chunks(4)) {
                acc = vnni(acc, quad_input(xv), quad_weights(wv));
            }
        }
        Some(acc)
    }
}
