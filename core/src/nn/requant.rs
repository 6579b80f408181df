//! Per-output-channel parameters of the convolutions: int32 bias, Q31 multiplier and shift,
//! and the fused activation clamp.

use crate::error::{BufferKind, Error};
use crate::nn::tensor::I32s;
use crate::quant::{check_activation, check_multiplier, requantize};

/// Bias and requantization of each output channel, and the fused activation.
///
/// Channel `c` of an output is
/// `clamp(MultiplyByQuantizedMultiplier(acc + bias[c], multipliers[c], shifts[c]) + zp_out,
/// act_min, act_max)` ([`crate::quant::requantize`]); the bias is at scale `s_in * s_w[c]`
/// and `multipliers[c] * 2^(shifts[c] - 31) = s_in * s_w[c] / s_out`. ReLU is
/// `act_min = zp_out`, `act_max = 127`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ChannelRequant<'a> {
    /// Bias per output channel.
    pub bias: I32s<'a>,
    /// Q31 multiplier per output channel: 0 or in `[2^30, 2^31)`.
    pub multipliers: I32s<'a>,
    /// Shift per output channel, `[-31, 30]` (positive = left).
    pub shifts: I32s<'a>,
    /// Lower clamp, `>= -128`.
    pub act_min: i32,
    /// Upper clamp, `<= 127`, `>= act_min`.
    pub act_max: i32,
}

impl ChannelRequant<'_> {
    /// Checks lengths (`channels` each) and every channel's multiplier and shift, and the
    /// activation range. O(channels): cheap next to the kernel, so each call re-checks.
    pub(crate) fn check(&self, channels: usize) -> Result<(), Error> {
        self.bias.check(BufferKind::Bias, channels)?;
        self.multipliers.check(BufferKind::Multipliers, channels)?;
        self.shifts.check(BufferKind::Shifts, channels)?;
        check_activation(self.act_min, self.act_max)?;
        for c in 0..channels {
            check_multiplier(self.multipliers.get(c), self.shifts.get(c))?;
        }
        Ok(())
    }
}

/// The requantization constants of `Q` consecutive output channels, read once per block
/// of channels (not per pixel).
pub(crate) struct BlockRequant<const Q: usize> {
    bias: [i32; Q],
    multipliers: [i32; Q],
    shifts: [i32; Q],
    zero_point: i32,
    act_min: i32,
    act_max: i32,
}

impl<const Q: usize> BlockRequant<Q> {
    /// Channels `c0..c0 + Q` of `rq` (checked by the caller).
    #[inline]
    pub(crate) fn new(rq: &ChannelRequant<'_>, c0: usize, zero_point: i32) -> Self {
        BlockRequant {
            bias: core::array::from_fn(|q| rq.bias.get(c0 + q)),
            multipliers: core::array::from_fn(|q| rq.multipliers.get(c0 + q)),
            shifts: core::array::from_fn(|q| rq.shifts.get(c0 + q)),
            zero_point,
            act_min: rq.act_min,
            act_max: rq.act_max,
        }
    }

    /// Writes the outputs of the `Q` channels for their accumulated sums (bias not yet
    /// added): the same value as [`ChannelRequant::output`] channel by channel.
    #[inline(always)]
    pub(crate) fn store(&self, acc: &[i32; Q], out: &mut [i8]) {
        for (q, o) in out.iter_mut().enumerate().take(Q) {
            *o = requantize(
                acc[q].wrapping_add(self.bias[q]),
                self.multipliers[q],
                self.shifts[q],
                self.zero_point,
                self.act_min,
                self.act_max,
            );
        }
    }
}

/// Output channels computed together by [`dot_tile`] and [`dot_tile16`] (each input
/// element loaded once for all of them). Eight single-pixel dot products are what the
/// x86_64 (SSE2) auto-vectoriser turns into `pmaddwd` loops; 4 x 4 pixel-channel tiles
/// fell back to scalar code there.
pub(crate) const TILE_CHANNELS: usize = 8;
/// Output pixels computed together by [`dot_tile`] (each weight loaded once for all of
/// them).
pub(crate) const TILE_PIXELS: usize = 1;

/// `acc[p][q] += sum_i (x[xo[p] + i] - zp) * w[wo[q] + i]` for `i < n`: `P x Q` dot
/// products over contiguous runs, exact in int32 (wrapping only for a malformed model).
/// Each is [`dot_i8`]. `None` (nothing more added) if an offset is out of range, which the
/// callers rule out.
#[inline(always)]
pub(crate) fn dot_tile<const P: usize, const Q: usize>(
    x: &[i8],
    xo: [usize; P],
    w: &[i8],
    wo: [usize; Q],
    n: usize,
    zp: i16,
    acc: &mut [[i32; Q]; P],
) -> Option<()> {
    for (&xp, accp) in xo.iter().zip(acc.iter_mut()) {
        let xs = x.get(xp..xp + n)?;
        for (&wq, a) in wo.iter().zip(accp.iter_mut()) {
            let d = dot_i8(xs, zp, w.get(wq..wq + n)?);
            *a = a.wrapping_add(d);
        }
    }
    Some(())
}

/// Lanes of one step of [`dot_i16`] and [`dot_i8`].
const LANES: usize = 16;

/// `sum_i x[i] * w[i]` over the shorter of the two (the callers pass equal lengths),
/// exact in int32 (`|x| <= 255`, `|w| <= 128`; wrapping only for a malformed model).
///
/// Written for the vectoriser: a loop over fixed 16-element chunks into 16 independent
/// lane sums, reduced once at the end, then one 8-element block (its own reduction), then
/// single elements. That shape (an add reduction of `i16 x i16 -> i32` products, in one
/// loop) is what LLVM's x86 partial-reduction pass turns into full-width `pmaddwd` (8
/// multiply-accumulates per 128-bit instruction; `vpmaddwd` with AVX2). A plain
/// `sum += x[i] * w[i]` loop, several channels' accumulators interleaved in one loop, or
/// lane sums carried across several runs (measured: 3.2 instructions/MAC) get a half-used
/// `pmaddwd` (zeroed odd lanes) instead. Integer addition is associative, so the lane
/// order gives the same bits.
#[inline(always)]
pub(crate) fn dot_i16(x: &[i16], w: &[i8]) -> i32 {
    let xc = x.chunks_exact(LANES);
    let wc = w.chunks_exact(LANES);
    let (xr, wr) = (xc.remainder(), wc.remainder());
    let mut s = [0i32; LANES];
    for (xv, wv) in xc.zip(wc) {
        for j in 0..LANES {
            s[j] = s[j].wrapping_add(xv[j] as i32 * wv[j] as i32);
        }
    }
    let mut t = s.iter().fold(0i32, |a, &b| a.wrapping_add(b));
    let (xr, wr) = if xr.len() >= LANES / 2 && wr.len() >= LANES / 2 {
        let mut u = 0i32;
        for j in 0..LANES / 2 {
            u = u.wrapping_add(xr[j] as i32 * wr[j] as i32);
        }
        t = t.wrapping_add(u);
        (&xr[LANES / 2..], &wr[LANES / 2..])
    } else {
        (xr, wr)
    };
    for (&a, &b) in xr.iter().zip(wr) {
        t = t.wrapping_add(a as i32 * b as i32);
    }
    t
}

/// [`dot_i16`] on int8 input: `sum_i (x[i] - zp) * w[i]`, each `x - zp` an exact `i16`
/// (same shape, same vector code).
#[inline(always)]
pub(crate) fn dot_i8(x: &[i8], zp: i16, w: &[i8]) -> i32 {
    let v = |a: i8| (a as i16).wrapping_sub(zp) as i32;
    let xc = x.chunks_exact(LANES);
    let wc = w.chunks_exact(LANES);
    let (xr, wr) = (xc.remainder(), wc.remainder());
    let mut s = [0i32; LANES];
    for (xv, wv) in xc.zip(wc) {
        for j in 0..LANES {
            s[j] = s[j].wrapping_add(v(xv[j]) * wv[j] as i32);
        }
    }
    let mut t = s.iter().fold(0i32, |a, &b| a.wrapping_add(b));
    let (xr, wr) = if xr.len() >= LANES / 2 && wr.len() >= LANES / 2 {
        let mut u = 0i32;
        for j in 0..LANES / 2 {
            u = u.wrapping_add(v(xr[j]) * wr[j] as i32);
        }
        t = t.wrapping_add(u);
        (&xr[LANES / 2..], &wr[LANES / 2..])
    } else {
        (xr, wr)
    };
    for (&a, &b) in xr.iter().zip(wr) {
        t = t.wrapping_add(v(a) * b as i32);
    }
    t
}

/// Writes `x[i] - zp` of `src` into `dst` (same length), exact in `i16`.
#[inline(always)]
pub(crate) fn widen(src: &[i8], zp: i16, dst: &mut [i16]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = (s as i16).wrapping_sub(zp);
    }
}
