//! Requantization of `Q` output channels at once, branch-free: the same int8 values as
//! [`crate::quant::requantize`] channel by channel (TFLite's double rounding), for a tile's
//! accumulators.
//!
//! Method. Per channel the constants are folded once ([`LaneRequant::new`]), so each value
//! is one wrapping `i32` multiply (the left shift `x * 2^left`), one `i64` product with the
//! Q31 multiplier, one add, one arithmetic shift, the zero point and the clamp; no branch,
//! the same operations in every lane, so LLVM can vectorise the lane loop where the target
//! has 64-bit lane multiplies and shifts (AVX2 / AVX-512, RVV) and keeps it short scalar
//! code elsewhere. The scalar function costs about 50 instructions a value (branches, two
//! divisions by powers of two); this about 15 in the SSE2 build.
//!
//! Why one shift gives both roundings. With `T = (x 2^left) m + 2^30`, gemmlowp's
//! `SaturatingRoundingDoublingHighMul` is `v = floor(T / 2^31)` (its nudge then truncation
//! toward zero is round half up, i.e. this floor, in both signs), and
//! `RoundingDivideByPOT(v, r)` for `r >= 1` is `floor((v + 2^(r-1) - [v < 0]) / 2^r)`
//! (ties away from zero). Floors of floors by positive integers nest, and `v < 0` exactly
//! when `T < 0`, so the result is `floor((T + (2^(r-1) - [T < 0]) 2^31) / 2^(31 + r))`:
//! one `i64` add and shift. Ranges: `|T| <= 2^62 + 2^30` and the added term is below
//! `2^61`, so nothing overflows `i64`; the result fits `i32` as `v` does.
//!
//! Preconditions, as checked at model load ([`crate::quant::check_multiplier`]): multiplier
//! 0 or in `[2^30, 2^31)` (never `INT32_MIN`, so the high multiply's one saturating case
//! cannot occur) and shift in `[-31, 30]`. Outside them the result is some int8 value,
//! never a panic.

use crate::error::ConfigError;
use crate::nn::requant::ChannelRequant;
use crate::quant::{check_activation, check_multiplier};

/// Folded requantization constants of `Q` consecutive output channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneRequant<const Q: usize> {
    bias: [i32; Q],
    /// `2^max(shift, 0)` as a wrapping `i32` factor (the left shift).
    pow: [i32; Q],
    /// `i32`, so that the product is visibly one of sign-extended 32-bit values (`vpmuldq`
    /// on AVX2, not an emulated 64-bit multiply).
    multiplier: [i32; Q],
    /// `2^(r - 1) 2^31` for `r = max(-shift, 0) >= 1`, else 0.
    half: [i64; Q],
    /// `-2^31` where `r >= 1` (the `[T < 0]` correction), else 0.
    neg: [i64; Q],
    /// `31 + r`.
    shift: [u32; Q],
    zero_point: i32,
    act_min: i32,
    act_max: i32,
}

impl<const Q: usize> LaneRequant<Q> {
    /// Checked constants: every multiplier and shift as [`check_multiplier`], the
    /// activation range as [`check_activation`]; the zero point is added wrapping, as the
    /// scalar function does.
    pub fn new(
        bias: [i32; Q],
        multipliers: [i32; Q],
        shifts: [i32; Q],
        zero_point: i32,
        act_min: i32,
        act_max: i32,
    ) -> Result<Self, ConfigError> {
        check_activation(act_min, act_max)?;
        for (&m, &s) in multipliers.iter().zip(&shifts) {
            check_multiplier(m, s)?;
        }
        Ok(Self::fold(
            bias,
            multipliers,
            shifts,
            zero_point,
            act_min,
            act_max,
        ))
    }

    /// Channels `c0..c0 + Q` of `rq` (already checked by the caller; channels past the
    /// end read as 0 and are never stored).
    #[inline]
    pub(crate) fn from_channels(rq: &ChannelRequant<'_>, c0: usize, zero_point: i32) -> Self {
        Self::fold(
            rq.bias.array(c0),
            rq.multipliers.array(c0),
            rq.shifts.array(c0),
            zero_point,
            rq.act_min,
            rq.act_max,
        )
    }

    #[inline]
    fn fold(
        bias: [i32; Q],
        multipliers: [i32; Q],
        shifts: [i32; Q],
        zero_point: i32,
        act_min: i32,
        act_max: i32,
    ) -> Self {
        // Clamped so that any input folds without overflow (valid shifts are untouched).
        let left = |q: usize| shifts[q].clamp(0, 30) as u32;
        let right = |q: usize| shifts[q].clamp(-31, 0).unsigned_abs();
        LaneRequant {
            bias,
            pow: core::array::from_fn(|q| 1i32 << left(q)),
            multiplier: multipliers,
            half: core::array::from_fn(|q| match right(q) {
                0 => 0,
                r => 1i64 << (r + 30),
            }),
            neg: core::array::from_fn(|q| if right(q) == 0 { 0 } else { -(1i64 << 31) }),
            shift: core::array::from_fn(|q| 31 + right(q)),
            zero_point,
            act_min,
            act_max,
        }
    }

    /// The int8 outputs of the `Q` channels for their accumulated sums (bias not yet
    /// added): `requantize(acc[q] + bias[q], multiplier[q], shift[q], ..)` for each `q`.
    #[inline(always)]
    pub fn apply(&self, acc: &[i32; Q]) -> [i8; Q] {
        let mut r = [0i8; Q];
        self.apply_into(acc, &mut r);
        r
    }

    /// [`Self::apply`] into a whole block: the clamp loop writes the bytes itself, which
    /// LLVM keeps as one vector truncation and store (returning the `[i8; Q]` made it
    /// assemble a `u64` byte by byte: about 12 more instructions per pixel, VNNI build).
    #[inline(always)]
    pub(crate) fn apply_into(&self, acc: &[i32; Q], out: &mut [i8; Q]) {
        let mut v = [0i32; Q];
        for q in 0..Q {
            let x = acc[q].wrapping_add(self.bias[q]).wrapping_mul(self.pow[q]);
            let t = (x as i64)
                .wrapping_mul(self.multiplier[q] as i64)
                .wrapping_add(1 << 30);
            // `t >> 63` is all ones exactly when T < 0.
            let u = t
                .wrapping_add(self.half[q])
                .wrapping_add((t >> 63) & self.neg[q]);
            v[q] = (u.wrapping_shr(self.shift[q]) as i32).wrapping_add(self.zero_point);
        }
        // max then min (not `clamp`, which asserts its bounds): the scalar function's order.
        for (o, v) in out.iter_mut().zip(v) {
            *o = v.max(self.act_min).min(self.act_max) as i8;
        }
    }

    /// One pixel's `nq` channels at `out[o..]`: a whole block as one fixed-size store
    /// ([`Self::apply_into`]), a partial one by [`Self::store`] (whose variable length is a
    /// `memcpy` call on x86-64). UNet-8 (QEMU plugin, with set-up): x86-64-v3 290.7 M ->
    /// 276.7 M instructions, SSE2 688.4 M -> 677.1 M; the VNNI build's wall clock -17 %.
    /// `None` if the range misses `out` (callers' checks rule it out).
    #[inline(always)]
    pub(crate) fn put(&self, acc: &[i32; Q], out: &mut [i8], o: usize, nq: usize) -> Option<()> {
        if nq == Q {
            let d: &mut [i8; Q] = out.get_mut(o..o + Q)?.try_into().ok()?;
            self.apply_into(acc, d);
        } else {
            self.store(acc, out.get_mut(o..o + nq)?);
        }
        Some(())
    }

    /// [`Self::apply`] written into `out` (its first `min(Q, out.len())` bytes).
    #[inline(always)]
    pub(crate) fn store(&self, acc: &[i32; Q], out: &mut [i8]) {
        let r = self.apply(acc);
        // Whole blocks in the tiles are stored by `Self::put` as one `[i8; Q]`
        // (measured faster there in every build); this serves partial blocks and the
        // other kernels. The copy's form is per build, by measurement. In AVX-512 VNNI builds a fixed trip
        // count for a whole block: the plain copy there became a `memcpy` call per pixel (8 %
        // of a frame, perf), and writing the block as one `[i8; Q]` (or `copy_from_slice`, or
        // a loop over `out[..Q]`) made LLVM scalarise `apply` (1.6-1.9x slower). Elsewhere the
        // plain copy: the fixed count cost instructions there (UNet-8, QEMU plugin: x86-64-v3
        // 335.2 M -> 354.6 M, SSE2 691.7 M -> 700.7 M).
        #[cfg(regolith_vnni)]
        let dst = {
            let n = if out.len() >= Q { Q } else { out.len() };
            out.iter_mut().take(n)
        };
        #[cfg(not(regolith_vnni))]
        let dst = out.iter_mut();
        for (o, &v) in dst.zip(&r) {
            *o = v;
        }
    }
}

/// The constants in the form of the RISC-V vector convolution ([`crate::nn::conv_rvv`]),
/// which applies the same operations in assembly.
#[cfg(all(regolith_rvv, target_arch = "riscv64"))]
impl LaneRequant<{ regolith_arch::rvv::CHANNELS }> {
    pub(crate) fn rvv(&self) -> regolith_arch::rvv::Requant {
        regolith_arch::rvv::Requant {
            bias: self.bias,
            pow: self.pow,
            multiplier: self.multiplier,
            half: self.half,
            neg: self.neg,
            shift: self.shift,
            zero_point: self.zero_point,
            act_min: self.act_min,
            act_max: self.act_max,
        }
    }
}
