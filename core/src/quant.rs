//! Requantization primitives of the TensorFlow Lite int8 specification, bit for bit as
//! gemmlowp's `fixedpoint.h` and TFLite's reference `MultiplyByQuantizedMultiplier`
//! (the default double-rounding build, as TFLite Micro and CMSIS-NN ship it).
//!
//! Formats:
//! - A real multiplier `M` (e.g. `s_in * s_w / s_out`) is stored as a Q31 `multiplier` and
//!   a `shift`: `M = multiplier / 2^31 * 2^shift`, with `multiplier` in `[2^30, 2^31)`
//!   (i.e. `[0.5, 1)` in Q31) or 0 (`M = 0`), and `shift` in `[-31, 30]` (positive = left).
//!   [`check_multiplier`] enforces this; models are checked when loaded.
//! - Activations are int8 with a per-tensor zero point in `[-128, 127]`; `real = s (q - zp)`.
//!
//! Rounding:
//! - [`saturating_rounding_doubling_high_mul`]: `round(a b / 2^31)`, ties toward +infinity;
//!   the one unrepresentable case, `INT32_MIN * INT32_MIN`, saturates to `INT32_MAX`.
//! - [`rounding_divide_by_pot`]: `round(x / 2^e)`, ties away from zero.
//!
//! Overflow, which C++ leaves undefined in TFLite's reference: every `int32` operation that
//! TFLite performs in `int32` (accumulation, bias addition, the left shift `x * 2^shift`, the
//! output zero-point addition) wraps modulo 2^32 here, as two's-complement hardware does for
//! every shipped TFLite, CMSIS-NN and ruy build. So results equal TFLite's wherever TFLite
//! is defined and equal what its builds compute where it is not. A well-formed model never
//! wraps (model-quant bounds each layer's accumulator).

use crate::error::ConfigError;

/// `2^30`: the smallest non-zero normalised multiplier (0.5 in Q31).
pub const MULTIPLIER_MIN: i32 = 1 << 30;
/// Smallest shift of a valid requantization (`2^-31`).
pub const SHIFT_MIN: i32 = -31;
/// Largest shift of a valid requantization (`2^30`).
pub const SHIFT_MAX: i32 = 30;

/// `round(a * b / 2^31)` with ties toward +infinity, saturating `INT32_MIN * INT32_MIN`
/// (the only product whose result does not fit) to `INT32_MAX`.
///
/// gemmlowp's `SaturatingRoundingDoublingHighMul`: the product is nudged by `2^30` when
/// non-negative and by `1 - 2^30` when negative, then divided by `2^31` truncating toward
/// zero, which together round half toward +infinity.
#[inline]
pub const fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    // |a b| <= 2^62 and the nudge is below 2^30, so i64 holds the sum exactly.
    let ab = a as i64 * b as i64;
    let nudge: i64 = if ab >= 0 { 1 << 30 } else { 1 - (1 << 30) };
    // Fits i32: |ab| <= 2^31 (2^31 - 1) outside the saturated case.
    ((ab + nudge) / (1i64 << 31)) as i32
}

/// `round(x / 2^exponent)` with ties away from zero (gemmlowp's `RoundingDivideByPOT`).
///
/// TFLite asserts `0 <= exponent <= 31`; valid models never leave that range (see
/// [`check_multiplier`]). Outside it this function stays total and exact rather than
/// panicking: a negative exponent is treated as 0 (no division) and exponents of 32 and
/// above give the exact rounded quotient (0, or -1 for `INT32_MIN / 2^32`).
#[inline]
pub const fn rounding_divide_by_pot(x: i32, exponent: i32) -> i32 {
    if exponent <= 0 {
        return x;
    }
    if exponent >= 32 {
        // |x / 2^32| <= 1/2, a tie only at INT32_MIN / 2^32.
        return if exponent == 32 && x == i32::MIN {
            -1
        } else {
            0
        };
    }
    // gemmlowp's formulation: arithmetic shift (floor), then +1 when the remainder is past
    // half (exactly half counts for negative x, so ties go away from zero).
    let mask = ((1i64 << exponent) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + (x < 0) as i32;
    (x >> exponent) + (remainder > threshold) as i32
}

/// `x * M` for `M = multiplier * 2^(shift - 31)`: TFLite's reference
/// `MultiplyByQuantizedMultiplier`,
/// `RoundingDivideByPOT(SaturatingRoundingDoublingHighMul(x * 2^left, multiplier), right)`
/// with `left = max(shift, 0)` and `right = max(-shift, 0)`.
///
/// `x * 2^left` wraps modulo 2^32 (two's complement; 0 for `left >= 32`), see the module
/// notes. Total for every input: shifts outside `[-31, 30]` follow the rules of
/// [`rounding_divide_by_pot`] and of the wrapping left shift.
#[inline]
pub const fn multiply_by_quantized_multiplier(x: i32, multiplier: i32, shift: i32) -> i32 {
    let shifted = if shift <= 0 {
        x
    } else if shift >= 32 {
        0
    } else {
        ((x as u32) << shift) as i32
    };
    let right = if shift >= 0 {
        0
    } else {
        shift.saturating_neg()
    };
    rounding_divide_by_pot(
        saturating_rounding_doubling_high_mul(shifted, multiplier),
        right,
    )
}

/// TFLite's output stage: `clamp(MultiplyByQuantizedMultiplier(acc) + zero_point, min, max)`
/// as int8 (the zero-point addition wraps as `int32`, see the module notes).
///
/// `act_min <= act_max` within `[-128, 127]` is a precondition checked by the kernels
/// ([`check_activation`]); with other values the result is still defined (clamped to
/// `act_max` last, then truncated to 8 bits) and nothing panics.
#[inline]
pub const fn requantize(
    acc: i32,
    multiplier: i32,
    shift: i32,
    zero_point: i32,
    act_min: i32,
    act_max: i32,
) -> i8 {
    let mut v = multiply_by_quantized_multiplier(acc, multiplier, shift).wrapping_add(zero_point);
    if v < act_min {
        v = act_min;
    }
    if v > act_max {
        v = act_max;
    }
    v as i8
}

/// Checks one channel's requantization: `multiplier` 0 or in `[2^30, 2^31)`, `shift` in
/// `[-31, 30]`.
#[inline]
pub const fn check_multiplier(multiplier: i32, shift: i32) -> Result<(), ConfigError> {
    let m_ok = multiplier == 0 || multiplier >= MULTIPLIER_MIN;
    if m_ok && shift >= SHIFT_MIN && shift <= SHIFT_MAX {
        Ok(())
    } else {
        Err(ConfigError::Requant { multiplier, shift })
    }
}

/// Checks an int8 zero point (`[-128, 127]`).
#[inline]
pub const fn check_zero_point(zero_point: i32) -> Result<(), ConfigError> {
    if zero_point >= -128 && zero_point <= 127 {
        Ok(())
    } else {
        Err(ConfigError::ZeroPoint(zero_point))
    }
}

/// Checks a fused activation range: `-128 <= act_min <= act_max <= 127`. ReLU is
/// `[output zero point, 127]`, no activation `[-128, 127]`.
#[inline]
pub const fn check_activation(act_min: i32, act_max: i32) -> Result<(), ConfigError> {
    if act_min >= -128 && act_min <= act_max && act_max <= 127 {
        Ok(())
    } else {
        Err(ConfigError::Activation {
            min: act_min,
            max: act_max,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn high_mul_edges() {
        assert_eq!(
            saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN),
            i32::MAX
        );
        assert_eq!(
            saturating_rounding_doubling_high_mul(i32::MIN, i32::MAX),
            -i32::MAX
        );
        assert_eq!(
            saturating_rounding_doubling_high_mul(i32::MAX, i32::MAX),
            i32::MAX - 1
        );
        // 1 * 2^30 / 2^31 = 0.5 rounds up; -0.5 rounds up to 0.
        assert_eq!(saturating_rounding_doubling_high_mul(1, 1 << 30), 1);
        assert_eq!(saturating_rounding_doubling_high_mul(-1, 1 << 30), 0);
        assert_eq!(saturating_rounding_doubling_high_mul(-3, 1 << 30), -1);
    }

    #[test]
    fn divide_ties_away_from_zero() {
        assert_eq!(rounding_divide_by_pot(5, 1), 3);
        assert_eq!(rounding_divide_by_pot(-5, 1), -3);
        assert_eq!(rounding_divide_by_pot(-6, 2), -2);
        assert_eq!(rounding_divide_by_pot(i32::MIN, 31), -1);
        assert_eq!(rounding_divide_by_pot(i32::MIN, 32), -1);
        assert_eq!(rounding_divide_by_pot(i32::MAX, 31), 1);
        assert_eq!(rounding_divide_by_pot(i32::MAX, 32), 0);
        assert_eq!(rounding_divide_by_pot(7, -4), 7);
    }

    #[test]
    fn multiplier_total() {
        assert_eq!(multiply_by_quantized_multiplier(3, 1 << 30, 1), 3);
        assert_eq!(
            multiply_by_quantized_multiplier(i32::MIN, i32::MAX, i32::MIN),
            0
        );
        assert_eq!(multiply_by_quantized_multiplier(-1, i32::MAX, i32::MAX), 0);
        assert_eq!(requantize(1000, 1 << 30, -3, -5, -128, 127), 58);
    }
}
