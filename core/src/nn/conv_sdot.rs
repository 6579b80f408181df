//! The convolution tile of AArch64 builds with the dot-product extension
//! (`cfg(target_feature = "dotprod")`, e.g. `-C target-feature=+dotprod`, or a `-C
//! target-cpu` such as `neoverse-n1` or `cortex-a76`): `sdot` by element, four taps times
//! four channels (16 multiply-accumulates) in one instruction, on the same packed weights
//! as [`crate::nn::conv_tiled`] and with its bits.
//!
//! Method. The strip buffer ([`crate::nn::strip_bytes`], `flip = 0`) holds the input bytes
//! themselves, the zero point wherever the oracle pads, so each channel's sum over all taps
//! is corrected once by `zp sum w`: `sum (x - zp) w = sum x w - zp sum w`. `sdot` multiplies
//! signed bytes: `|sum x w| <= 128 * 128 * k^2 C_in`, inside `i32` for every layer taken
//! (`C_in <= 512`, `k <= 7`).
//!
//! Registers: a pixel's 8 consecutive taps of a kernel row (2 quads) fill the low half of
//! one vector `x`; a quad's weights (two tap pairs of the panel, 32 bytes) become two
//! vectors, channels 0-3 and 4-7, each lane a channel's four taps (a 16-bit interleave,
//! `zip1` / `zip2`), shared by the tile's [`MR`] pixels. Then `acc_lo += w_lo(q) . x[q]` and
//! `acc_hi += w_hi(q) . x[q]` for the quads `q` of `x`: two `sdot` per quad and pixel, 16 per
//! 8 taps of a 4-pixel tile (256 multiply-accumulates), against 4 vector loads and 4
//! interleaves. A row whose tap count is not a multiple of 8 ends in a quad and / or a half
//! quad whose missing weights are 0 (then the extra input bytes, read as 0, add nothing).
//!
//! Safety: the core stays `forbid(unsafe_code)`; `sdot` and the interleave are
//! [`regolith_arch::sdot`]'s, with its safety argument (the intrinsic is unstable in rustc
//! 1.95).
//!
//! Memory: the strip buffer, [`STRIP_BYTES`] bytes (6 KiB), and the corrections,
//! [`crate::nn::strip_bytes::MAX_BLOCKS`] x [`NR`] `i32` (2 KiB), on the stack.

use regolith_arch::sdot::{sdot_lane, zip_pairs};

use crate::nn::conv_tiled::{Ctx, MR};
use crate::nn::panel::NR;
use crate::nn::strip_bytes::{self, DotTile, Strip, QUAD_W, STRIP_BYTES};
use crate::nn::tensor::Layout;

/// Quads per step of the tile's loop.
const GROUP: usize = 2;

/// Taps per step: a pixel's 8 taps fill the low half of one input vector. (Steps of 16
/// taps, the whole vector, cost 5 % fewer instructions per step's MACs but leave the last
/// 8 taps of every row of a layer with 8 input channels to the slower remainder path.)
const TAPS: usize = 4 * GROUP;

/// Computes the layer if this tile takes it ([`crate::nn::strip_bytes::layer`]).
pub(super) fn tiled(c: &Ctx<'_>, out: &mut [i8], ol: Layout, zp_out: i32) -> Option<Option<()>> {
    strip_bytes::layer::<Sdot>(c, out, ol, zp_out)
}

/// One pixel's 8 channel sums: channels 0-3 and 4-7.
type Acc = [[i32; 4]; 2];

/// A quad's weights (32 bytes of two panel pairs; a half quad's missing pair is 0) as
/// channels 0-3 and 4-7, lane `n` channel `n`'s four taps: `[p0[2n], p0[2n+1], p1[2n],
/// p1[2n+1]]`.
#[inline(always)]
fn quad_weights_full(w: &[i8; QUAD_W]) -> [[i8; 16]; 2] {
    let [p0, p1]: [[i8; 16]; 2] = bytemuck::cast(*w);
    zip_pairs(p0, p1)
}

/// [`quad_weights_full`] of a quad or a half quad (16 bytes).
#[inline(always)]
fn quad_weights(w: &[i8]) -> [[i8; 16]; 2] {
    quad_weights_full(&strip_bytes::quad_bytes(w))
}

/// `acc += w(q) . x[q]` for quad `q` of `x`.
#[inline(always)]
fn dot<const Q: i32>(acc: &mut Acc, w: &[[i8; 16]; 2], x: [i8; 16]) {
    acc[0] = sdot_lane::<Q>(acc[0], w[0], x);
    acc[1] = sdot_lane::<Q>(acc[1], w[1], x);
}

/// `acc += w(q) . x[q]` for the first `w.len()` (at most [`GROUP`]) quads of `x`.
#[inline(always)]
fn dots(acc: &mut Acc, w: &[[[i8; 16]; 2]], x: [i8; 16]) {
    for (q, w) in w.iter().enumerate() {
        match q {
            0 => dot::<0>(acc, w, x),
            _ => dot::<1>(acc, w, x),
        }
    }
}

/// The weights of up to [`GROUP`] quads (the last one may be a half quad) and their count.
#[inline(always)]
fn rest_weights(w: &[i8]) -> ([[[i8; 16]; 2]; GROUP], usize) {
    let mut ws = [[[0i8; 16]; 2]; GROUP];
    let mut n = 0;
    for (d, wq) in ws.iter_mut().zip(w.chunks(QUAD_W)) {
        *d = quad_weights(wq);
        n += 1;
    }
    (ws, n)
}

/// Up to [`TAPS`] taps of a pixel as signed bytes (the strip holds them with `flip = 0`),
/// zero-padded to one vector; a whole step's taps fill its low half.
#[inline(always)]
fn taps(x: &[u8]) -> [i8; 16] {
    let mut v = [0i8; 16];
    for (d, &s) in v.iter_mut().zip(x) {
        *d = s as i8;
    }
    v
}

/// The `sdot` tile: signed input bytes times the weights.
struct Sdot;

impl DotTile for Sdot {
    type Acc = Acc;
    const FLIP: u8 = 0;

    /// The raw sums `sum x w` of pixels `p..p + MR`, channel block `panel`.
    #[inline(always)]
    fn four(t: &Strip, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<[Acc; MR]> {
        let mut acc = [[[0i32; 4]; 2]; MR];
        for ky in 0..t.k {
            let w = t.weights(panel, ky)?;
            let x = t.taps4(buf, p, ky)?;
            let ws = w.chunks_exact(GROUP * QUAD_W);
            let wr = ws.remainder();
            // A zip here (unlike the VNNI tile, where LLVM then called `Zip::new` out of line):
            // stepping the pixels' chunks by hand cost 7 % more instructions on AArch64.
            let xs = |q: usize| x[q].chunks_exact(TAPS);
            for (wv, (((a, b), cc), d)) in ws.zip(xs(0).zip(xs(1)).zip(xs(2)).zip(xs(3))) {
                let (w0, w1) = wv.split_at_checked(QUAD_W)?;
                let wq = [
                    quad_weights_full(w0.try_into().ok()?),
                    quad_weights_full(w1.try_into().ok()?),
                ];
                for (acc, xv) in acc.iter_mut().zip([a, b, cc, d]) {
                    let xv = taps(<&[u8; TAPS]>::try_from(xv).ok()?);
                    dot::<0>(acc, &wq[0], xv);
                    dot::<1>(acc, &wq[1], xv);
                }
            }
            // A row's last quad and / or half quad, when its taps are not a multiple of 8.
            if !wr.is_empty() {
                // NR weight bytes per tap.
                let from = (w.len() - wr.len()) / NR;
                let (ws, n) = rest_weights(wr);
                for (acc, xq) in acc.iter_mut().zip(x) {
                    dots(acc, ws.get(..n)?, taps(xq.get(from..)?));
                }
            }
        }
        Some(acc)
    }

    /// [`Self::four`] for one pixel (a strip's last `< MR` columns).
    #[inline(always)]
    fn one(t: &Strip, buf: &[u8; STRIP_BYTES], p: usize, panel: &[i8]) -> Option<Acc> {
        let mut acc = [[0i32; 4]; 2];
        for ky in 0..t.k {
            let (w, x) = (t.weights(panel, ky)?, t.taps(buf, p, ky)?);
            for (wv, xv) in w.chunks(GROUP * QUAD_W).zip(x.chunks(TAPS)) {
                let (ws, n) = rest_weights(wv);
                dots(&mut acc, ws.get(..n)?, taps(xv));
            }
        }
        Some(acc)
    }

    #[inline(always)]
    fn finish(a: Acc, corr: &[i32; NR]) -> [i32; NR] {
        core::array::from_fn(|n| a[n / 4][n % 4].wrapping_sub(corr[n]))
    }
}
