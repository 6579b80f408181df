//! The class veto: cells where at least a share of the pixels are one semantic class, seen
//! with at least a confidence, are forbidden (cost 1.0) in the appearance and hybrid maps.
//!
//! Why a class and not a cost: Table 1 makes sand a cost (0.5), while on the ground sand is
//! a hazard, and a cost threshold cannot tell sand from uncertain soil (`1 - 0.8 x 0.6 =
//! 0.52`, README "Closed loop (measured)"); the head's class and its confidence can.
//!
//! Per pixel the rule is a hit ([`ClassVeto::hit`], 1.0 or 0); the pipeline averages the
//! hits per cell with the core's mean aggregation (the cell's share) and lifts every cell
//! whose share reaches [`ClassVeto::share`] with [`crate::source_veto::Veto::lethal`].
//! Integer compares only; bits are the same on every CPU.

use crate::cost::Cost;
use crate::source_veto::Veto;

/// One class veto: `class` at confidence `>= confidence` in at least `share` of a cell's
/// pixels forbids the cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ClassVeto {
    class: u8,
    confidence: u16,
    share: Veto,
}

const fn in_range(q15: u16) -> bool {
    q15 != 0 && q15 <= Cost::ONE.0
}

impl ClassVeto {
    /// A veto of semantic `class` with `confidence` and `share` in `(0, 1.0]` (Q15
    /// `1..=32768`); `None` otherwise (a share of 0 would forbid every seen cell, a value
    /// above 1.0 would silently never fire). Whether `class` exists in the semantic table is
    /// checked by [`crate::pipeline::Pipeline::new`].
    pub const fn new(class: u8, confidence: u16, share: Cost) -> Option<Self> {
        if !in_range(confidence) {
            return None;
        }
        match Veto::lethal(share) {
            Some(share) => Some(ClassVeto {
                class,
                confidence,
                share,
            }),
            None => None,
        }
    }

    /// The semantic class.
    pub const fn class(self) -> u8 {
        self.class
    }

    /// The least head confidence of a hit, Q15.
    pub const fn confidence(self) -> u16 {
        self.confidence
    }

    /// The least share of hits in a cell that forbids it, Q15.
    pub const fn share(self) -> Cost {
        self.share.threshold()
    }

    /// The cell rule: a lethal veto at [`ClassVeto::share`].
    pub const fn veto(self) -> Veto {
        self.share
    }

    /// One pixel's hit: [`Cost::ONE`] where the head says `class` with at least the
    /// confidence, [`Cost::ZERO`] otherwise.
    #[inline]
    pub fn hit(self, label: u8, confidence: u16) -> Cost {
        if label == self.class && confidence >= self.confidence {
            Cost::ONE
        } else {
            Cost::ZERO
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_the_cost_range_are_refused() {
        for bad in [0u16, 32769, 0xFFFF] {
            assert!(ClassVeto::new(2, bad, Cost(16384)).is_none());
            assert!(ClassVeto::new(2, 26214, Cost(bad)).is_none());
        }
        let v = ClassVeto::new(2, 1, Cost::ONE).unwrap();
        assert_eq!((v.class(), v.confidence(), v.share()), (2, 1, Cost::ONE));
        assert_eq!(v.veto().floor(), Cost::ONE);
    }

    #[test]
    fn a_hit_needs_the_class_and_the_confidence() {
        let v = ClassVeto::new(2, 26214, Cost(16384)).unwrap(); // sand, 0.8, 0.5
        assert_eq!(v.hit(2, 26214), Cost::ONE);
        assert_eq!(v.hit(2, 32768), Cost::ONE);
        assert_eq!(v.hit(2, 26213), Cost::ZERO);
        assert_eq!(v.hit(0, 32768), Cost::ZERO);
        assert_eq!(v.hit(3, 32768), Cost::ZERO);
    }

    #[test]
    fn the_cell_rule_is_a_lethal_veto_at_the_share() {
        let v = ClassVeto::new(2, 26214, Cost(16384)).unwrap();
        // Share 0.5 exactly forbids; one step below keeps the fused cost; an unknown fused
        // cell with a lethal share becomes known.
        assert_eq!(v.veto().apply(Cost(9000), Cost(16384)), Cost::ONE);
        assert_eq!(v.veto().apply(Cost(9000), Cost(16383)), Cost(9000));
        assert_eq!(v.veto().apply(Cost::UNKNOWN, Cost(20000)), Cost::ONE);
        assert_eq!(v.veto().apply(Cost::UNKNOWN, Cost::UNKNOWN), Cost::UNKNOWN);
    }
}
