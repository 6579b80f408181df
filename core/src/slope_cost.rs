//! The paper's geometry cost (Equation 1): a piecewise-linear function of the slope angle.
//!
//! ```text
//! cost(th) = (2/pi) th                      th < t_soft
//!          = th / t                         t_soft <= th <= t
//!          = 1                              t < th < 2pi - t
//!          = 1 - (th - (2pi - t)) / t       2pi - t <= th <= 2pi - t_soft
//!          = 1 - (th - 3pi/2) / (pi/2)      2pi - t_soft < th <= 2pi
//! ```
//!
//! The last two branches ("opposite inclinations") are the first two mirrored:
//! `1 - (th - (2pi - t))/t = (2pi - th)/t` and `1 - (th - 3pi/2)/(pi/2) = (2/pi)(2pi - th)`.
//! So `cost(th) = cost(min(th, 2pi - th))` exactly, with the same closed/open ends, and
//! the implementation folds the angle first. In binary angles (`2^32` per turn) the fold is
//! a wrapping negation and `(2/pi) th` is exactly `th / 2^30`.
//!
//! The function is implemented as published: it jumps from `(2/pi) t_soft = 1/3` to
//! `t_soft / t = 3/7` at `t_soft` (defaults 30 and 70 deg). It is non-decreasing on
//! `[0, pi]` only when `t <= 90 deg`, which the parameters enforce.
//!
//! Output: [`Cost`] in Q15, rounded to nearest (ties up): branch 1 is
//! `(th + 2^14) >> 15`, branch 2 is `(th * 2^15 + t/2) / t`; the error against the real
//! function at the same angle is at most half an LSB.

use core::num::{NonZeroU32, NonZeroU64};

use crate::angle::Angle;
use crate::cost::Cost;
use crate::error::{check_len, BufferKind, ConfigError, Error};

/// The two thresholds of Equation 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SlopeCostParams {
    t_soft: Angle,
    /// `t` as a divisor its type proves non-zero (`new` guarantees `t > t_soft >= 1`).
    t: NonZeroU32,
}

impl SlopeCostParams {
    /// The paper's values: `t_soft` = 30 deg, `t` = 70 deg (nearest binary angles).
    pub const DEFAULT: SlopeCostParams = SlopeCostParams {
        t_soft: Angle(357_913_941),
        t: match NonZeroU32::new(835_132_530) {
            Some(t) => t,
            None => panic!("70 deg is not zero"), // evaluated at compile time only
        },
    };

    /// Thresholds as binary angles; requires `0 < t_soft < t <= 90 deg`.
    pub fn new(t_soft: Angle, t: Angle) -> Result<Self, ConfigError> {
        let ordered = t_soft.0 != 0 && t_soft.0 < t.0 && t.0 <= Angle::QUARTER.0;
        match NonZeroU32::new(t.0) {
            Some(tz) if ordered => Ok(SlopeCostParams { t_soft, t: tz }),
            _ => {
                let deg =
                    |a: Angle| crate::error::Real::new(a.0 as f64 * (360.0 / 4_294_967_296.0));
                Err(ConfigError::SlopeThresholds {
                    t_soft_deg: deg(t_soft),
                    t_deg: deg(t),
                })
            }
        }
    }

    /// Thresholds in degrees. Configuration time only.
    pub fn from_degrees(t_soft_deg: f64, t_deg: f64) -> Result<Self, ConfigError> {
        Self::new(
            Angle::from_degrees(t_soft_deg)?,
            Angle::from_degrees(t_deg)?,
        )
    }

    /// The soft threshold.
    pub fn t_soft(&self) -> Angle {
        self.t_soft
    }

    /// The hard threshold.
    pub fn t(&self) -> Angle {
        Angle(self.t.get())
    }
}

impl Default for SlopeCostParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Equation 1 at any angle of `[0, 2pi)` (every `u32`).
#[inline]
pub fn slope_cost(theta: Angle, p: &SlopeCostParams) -> Cost {
    let folded = theta.0.min(theta.0.wrapping_neg()) as u64;
    if folded < p.t_soft.0 as u64 {
        Cost(((folded + (1 << 14)) >> 15) as u16)
    } else if folded <= p.t.get() as u64 {
        let t = NonZeroU64::from(p.t);
        Cost((((folded << 15) + t.get() / 2) / t) as u16)
    } else {
        Cost::ONE
    }
}

/// Equation 1 for every slope of a slope map. Slope maps hold angles in `[0, 180 deg]`,
/// so [`Angle::UNKNOWN`] there means "no slope" and gives [`Cost::UNKNOWN`].
pub fn slope_costs(slopes: &[Angle], p: &SlopeCostParams, out: &mut [Cost]) -> Result<(), Error> {
    check_len(BufferKind::PixelCosts, slopes.len(), out.len())?;
    for (o, &s) in out.iter_mut().zip(slopes.iter()) {
        *o = if s.is_known() {
            slope_cost(s, p)
        } else {
            Cost::UNKNOWN
        };
    }
    Ok(())
}
