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
//! [`crate::nn::strip_bytes::MAX_BLOCKS`] channel blocks, more than 512 input channels) run
//! [`crate::nn::conv_tiled`]'s strip tiles (the AVX2 code, `vpdpwssd` over eight chains).
//!
//! Safety: the core stays `forbid(unsafe_code)`. The AVX2 operations are `safe_arch`'s;
//! `vpdpbusd` is [`regolith_arch::vnni::dpbusd`], the `unsafe` entry of this build, in
//! its own tiny crate with its safety argument (a `#[target_feature]` intrinsic is safe to
//! call only from a function carrying the attribute, which a build-wide `-C target-cpu`
//! does not count as).
//!
//! Measured (`bench/flight_workload_wall.py`, README "AVX-512 VNNI"): with
//! `-C target-cpu=native` on this project's AMD EPYC, UNet-8 18.1 -> 14.2 ms and the shipped
//! model 18.6 -> 15.8 ms against the `vpdpwssd` tile ([`crate::nn::conv_tiled`]'s
//! `tile4_chains`). LLVM turns `quad_weights_full`'s permute and shuffle into one
//! `vpermw`; the inner loop is 4 `vpermw`, 16 `vpbroadcastd` and 16 `vpdpbusd` per 512 MACs.
//! Pairs of channel blocks ([`DotTile::four_pair`]) share each broadcast: 4 `vpermw`, 8
//! `vpbroadcastd` and 16 `vpdpbusd` per 512 MACs (perf: a 22-instruction loop per 256),
//! UNet-8 wall about -5 % (`farm-bench`, 12 pairs).
//!
//! Memory: the strip buffer, [`STRIP_BYTES`] bytes (6 KiB, as the AVX2 tile's), and the
//! corrections, [`crate::nn::strip_bytes::MAX_BLOCKS`] x [`NR`] `i32` (2 KiB), on the stack.

use regolith_arch::vnni::dpbusd;
use safe_arch::{
    add_i32_m256i, m256i, set_splat_i32_m256i, shuffle_ai_i64_all_m256i, shuffle_av_i8z_half_m256i,
    sub_i32_m256i, zeroed_m256i,
};

use crate::nn::conv_tiled::{Ctx, MR};
use crate::nn::panel::NR;
use crate::nn::strip_bytes::{self, DotTile, Strip, QUAD_W, STRIP_BYTES};
use crate::nn::tensor::Layout;

/// Computes the layer if this tile takes it ([`crate::nn::strip_bytes::layer`]).
pub(super) fn tiled(c: &Ctx<'_>, out: &mut [i8], ol: Layout, zp_out: i32) -> Option<Option<()>> {
    strip_bytes::layer::<Vnni>(c, out, ol, zp_out)
}

/// A quad's weights (32 bytes, or 16 for a half quad, the rest 0) regrouped per channel
/// as `[t0 t1 t2 t3]`: lane `n` of the result is channel `n`'s four taps.
#[inline(always)]
fn quad_weights(w: &[i8]) -> m256i {
    quad_weights_full(&strip_bytes::quad_bytes(w))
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

/// The `vpdpbusd` tile: bytes `x + 128` (unsigned) times the weights.
struct Vnni;

impl DotTile for Vnni {
    type Acc = m256i;
    const FLIP: u8 = 0x80;

    /// The raw sums `sum u w` of pixels `p..p + MR`, channel block `panel`.
    #[inline(always)]
    fn four(t: &Strip, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<[m256i; MR]> {
        let z = zeroed_m256i();
        let (mut even, mut odd) = ([z; MR], [z; MR]);
        for ky in 0..t.k {
            let w = t.weights(panel, ky)?;
            let x = t.taps4(buf, p, ky)?;
            // Two quads at a time, into the even and odd accumulators.
            let ws = w.chunks_exact(2 * QUAD_W);
            // The pixels' chunks stepped by hand: a zip of the five iterators made LLVM call
            // `Zip::new` out of line in this generic context (17 % of a VNNI frame, perf).
            let mut xs = x.map(|v| v.chunks_exact(8));
            let (wr, xr) = (ws.remainder(), x.map(|v| v.chunks_exact(8).remainder()));
            for wv in ws {
                let [Some(a), Some(b), Some(cc), Some(d)] = xs.each_mut().map(|i| i.next()) else {
                    break;
                };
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

    /// Two blocks: each pixel's quad is broadcast once for both blocks' weights, 8
    /// accumulators (of AVX-512's 32 registers), one quad a step.
    const PAIRS: bool = true;

    #[inline(always)]
    fn four_pair(
        t: &Strip,
        buf: &[u8; STRIP_BYTES],
        p: usize,
        panels: [&[i8]; 2],
    ) -> Option<[[m256i; MR]; 2]> {
        let z = zeroed_m256i();
        let (mut a, mut b) = ([z; MR], [z; MR]);
        for ky in 0..t.k {
            let (wa, wb) = (t.weights(panels[0], ky)?, t.weights(panels[1], ky)?);
            let x = t.taps4(buf, p, ky)?;
            // Whole quads by index (iterators over the six slices kept a vector of their
            // counters in the loop), then a half quad if the row has one.
            let quads = t.half / 2;
            let [Some(x0), Some(x1), Some(x2), Some(x3)] = x.map(|v| v.get(..4 * quads)) else {
                return None;
            };
            let ws = wa.chunks_exact(QUAD_W).zip(wb.chunks_exact(QUAD_W));
            for (j, (u, v)) in ws.enumerate().take(quads) {
                let u = quad_weights_full(u.try_into().ok()?);
                let v = quad_weights_full(v.try_into().ok()?);
                for (q, xq) in [x0, x1, x2, x3].iter().enumerate() {
                    let xb = quad_input_full(xq.get(4 * j..4 * j + 4)?.try_into().ok()?);
                    a[q] = vnni(a[q], xb, u);
                    b[q] = vnni(b[q], xb, v);
                }
            }
            if t.half % 2 == 1 {
                let o = quads * QUAD_W;
                let (u, v) = (quad_weights(wa.get(o..)?), quad_weights(wb.get(o..)?));
                for (q, xq) in x.iter().enumerate() {
                    let xb = quad_input(xq.get(4 * quads..)?);
                    a[q] = vnni(a[q], xb, u);
                    b[q] = vnni(b[q], xb, v);
                }
            }
        }
        Some([a, b])
    }

    /// [`Self::four`] for one pixel (a strip's last `< MR` columns).
    #[inline(always)]
    fn one(t: &Strip, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<m256i> {
        let mut acc = zeroed_m256i();
        for ky in 0..t.k {
            let (w, x) = (t.weights(panel, ky)?, t.taps(buf, p, ky)?);
            for (wv, xv) in w.chunks(QUAD_W).zip(x.chunks(4)) {
                acc = vnni(acc, quad_input(xv), quad_weights(wv));
            }
        }
        Some(acc)
    }

    #[inline(always)]
    fn finish(a: m256i, corr: &[i32; NR]) -> [i32; NR] {
        <[i32; NR]>::from(sub_i32_m256i(a, m256i::from(*corr)))
    }
}
