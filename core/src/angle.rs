//! Angles as binary angle measurement (BAM): a `u32` with `2^32` units per full turn.
//!
//! One unit is 360 / 2^32 deg (about 8.4e-8 deg). Wrap-around is free (`wrapping_*`), a
//! half turn is exactly `2^31` and a right angle exactly `2^30`, which makes the `2/pi`
//! slope of Equation 1 an exact shift (see [`crate::slope_cost`]).

use crate::error::ConfigError;

/// A binary angle: `2^32` units per turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Angle(pub u32);

impl Angle {
    /// 90 degrees.
    pub const QUARTER: Angle = Angle(1 << 30);
    /// 180 degrees.
    pub const HALF: Angle = Angle(1 << 31);
    /// Marks an unknown slope in per-pixel slope maps. Oriented slopes lie in
    /// `[0, 90 deg]` and unoriented ones in `[0, 180 deg]`, so this value never collides.
    pub const UNKNOWN: Angle = Angle(u32::MAX);

    /// Converts degrees in `[0, 360)` to the nearest binary angle. Configuration time only.
    pub fn from_degrees(deg: f64) -> Result<Angle, ConfigError> {
        if !deg.is_finite() || !(0.0..360.0).contains(&deg) {
            return Err(ConfigError::NotFinite(crate::error::Bound::new(
                "angle (deg)",
                deg,
                0.0,
                360.0,
            )));
        }
        let units = deg / 360.0 * 4_294_967_296.0 + 0.5;
        // 359.99999999 deg rounds up to a full turn, which is 0.
        Ok(Angle(if units >= 4_294_967_296.0 {
            0
        } else {
            units as u32
        }))
    }

    /// The angle in degrees, for display and references (not used on the per-frame path).
    pub fn to_degrees(self) -> f64 {
        self.0 as f64 * (360.0 / 4_294_967_296.0)
    }

    /// The angle in radians, for display and references.
    pub fn to_radians(self) -> f64 {
        self.0 as f64 * (core::f64::consts::PI * 2.0 / 4_294_967_296.0)
    }

    /// Whether this is a real angle rather than [`Angle::UNKNOWN`].
    pub fn is_known(self) -> bool {
        self != Angle::UNKNOWN
    }
}
