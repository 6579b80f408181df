//! Traversability cost: `u16` in Q15, so 0 = free, 1.0 = 32768 exactly (untraversable).
//!
//! `0xFFFF` marks "unknown" (no valid data). Values 32769..=65534 never occur.

/// A traversability cost in Q15 (`32768` = 1.0), or [`Cost::UNKNOWN`]. Laid out as its
/// `u16` (C callers pass `uint16_t` arrays).
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Cost(pub u16);

impl Cost {
    /// Cost 0.0 (free).
    pub const ZERO: Cost = Cost(0);
    /// Cost 1.0 (untraversable), exact.
    pub const ONE: Cost = Cost(32768);
    /// No data.
    pub const UNKNOWN: Cost = Cost(0xFFFF);

    /// Whether this is a real cost rather than [`Cost::UNKNOWN`].
    #[inline]
    pub fn is_known(self) -> bool {
        self.0 <= Cost::ONE.0
    }

    /// The cost as a real number in `[0, 1]`, `None` when unknown. For display only.
    pub fn to_f32(self) -> Option<f32> {
        if self.is_known() {
            Some(self.0 as f32 / 32768.0)
        } else {
            None
        }
    }
}
