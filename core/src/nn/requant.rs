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

    /// Output value of channel `c` for the accumulated `sum` (bias not yet added).
    #[inline]
    pub(crate) fn output(&self, c: usize, sum: i32, zero_point: i32) -> i8 {
        requantize(
            sum.wrapping_add(self.bias.get(c)),
            self.multipliers.get(c),
            self.shifts.get(c),
            zero_point,
            self.act_min,
            self.act_max,
        )
    }
}

/// `sum_i (x[i] + offset) * w[i]` over the common length, wrapping as int32 (exact unless
/// the model is malformed; see [`crate::quant`]). Written as a plain zip so that it
/// vectorises: integer addition is associative, so any lane order gives the same bits.
#[inline]
pub(crate) fn dot_offset(x: &[i8], w: &[i8], offset: i32) -> i32 {
    let mut acc = 0i32;
    for (&a, &b) in x.iter().zip(w.iter()) {
        // |a + offset| <= 255 and |b| <= 128: the product fits easily.
        acc = acc.wrapping_add((a as i32 + offset) * b as i32);
    }
    acc
}
