//! Weighted sums of cost maps: `c_A = w_S c_sem + w_R c_rough` and `c_H = w_A c_A + w_G c_G`
//! (paper Equation 2).
//!
//! Weights are Q15 (`u16`) and must sum to exactly 32768 (1.0), so the result stays in
//! `[0, 1]`. `c = (w1 c1 + w2 c2 + 2^14) >> 15`: rounded to nearest, ties up, at most half
//! an LSB from the real weighted sum of the same Q15 inputs.

use crate::cost::Cost;
use crate::error::{check_len, BufferKind, ConfigError, Error, Real};

/// Two Q15 weights summing to 1.0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Weights {
    first: u16,
    second: u16,
}

impl Weights {
    /// Equal weights (0.5, 0.5), the authors' code for both sums.
    pub const EQUAL: Weights = Weights {
        first: 16384,
        second: 16384,
    };

    /// `(first, 32768 - first)` in Q15, usable in constants; `first` above 32768 is taken
    /// as 32768 (1.0).
    pub const fn from_q15(first: u16) -> Self {
        let first = if first > 32768 { 32768 } else { first };
        Weights {
            first,
            second: 32768 - first,
        }
    }

    /// Validated Q15 weights: `first + second` must be 32768.
    pub fn new(first: u16, second: u16) -> Result<Self, ConfigError> {
        if first as u32 + second as u32 != 32768 {
            return Err(ConfigError::Weights {
                first: Real::new(first as f64),
                second: Real::new(second as f64),
            });
        }
        Ok(Weights { first, second })
    }

    /// The first weight as a real in `[0, 1]`, rounded to Q15; the second is the rest.
    pub fn from_first(w: f64) -> Result<Self, ConfigError> {
        if !w.is_finite() || !(0.0..=1.0).contains(&w) {
            return Err(ConfigError::Weights {
                first: Real::new(w * 32768.0),
                second: Real::new(32768.0 - w * 32768.0),
            });
        }
        let first = (w * 32768.0 + 0.5) as u16;
        Self::new(first, 32768 - first)
    }

    /// The first weight, Q15.
    pub fn first(&self) -> u16 {
        self.first
    }

    /// The second weight, Q15.
    pub fn second(&self) -> u16 {
        self.second
    }
}

/// What a fused cell is when an input is unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum UnknownPolicy {
    /// Unknown if either input is unknown.
    Strict,
    /// The known input alone if only one is known; unknown if both are.
    UseKnown,
}

/// Fuses two costs.
#[inline]
pub fn fuse(a: Cost, b: Cost, w: &Weights, policy: UnknownPolicy) -> Cost {
    match (a.is_known(), b.is_known()) {
        (true, true) => {
            let s = w.first as u32 * a.0 as u32 + w.second as u32 * b.0 as u32;
            Cost(((s + (1 << 14)) >> 15) as u16)
        }
        (true, false) if policy == UnknownPolicy::UseKnown => a,
        (false, true) if policy == UnknownPolicy::UseKnown => b,
        _ => Cost::UNKNOWN,
    }
}

/// Fuses two cost maps element by element.
pub fn fuse_maps(
    a: &[Cost],
    b: &[Cost],
    w: &Weights,
    policy: UnknownPolicy,
    out: &mut [Cost],
) -> Result<(), Error> {
    check_len(BufferKind::Fusion, a.len(), b.len())?;
    check_len(BufferKind::Fusion, a.len(), out.len())?;
    for ((o, &x), &y) in out.iter_mut().zip(a.iter()).zip(b.iter()) {
        *o = fuse(x, y, w, policy);
    }
    Ok(())
}
