//! A source's own verdict after fusion: where one source's cost reaches a threshold, the
//! fused cell costs at least a floor; a floor of 1.0 is a lethal veto.
//!
//! The weighted sum `c_H = w_A c_A + w_G c_G` (Equation 2) averages a hazard that only one
//! source sees: a rock geometry prices at 1.0 and appearance at 0.2 fuses to 0.6, under a
//! planner's lethal threshold, although geometry alone would forbid it; sand, which only
//! appearance sees, ends up barely dearer than soil. A [`Veto`] is the planning-side answer:
//! after fusion, every cell where the source's own cost reaches `threshold` becomes
//! `max(fused, floor)`. The fused map itself (the paper's) is unchanged; whoever plans on it
//! applies the vetoes, source by source.
//!
//! A known source cost at or above the threshold sets the floor even where the fused cell is
//! unknown (a rock seen by one source is known to be there). Unknown source cells change
//! nothing. Integer compares only; bits are the same on every CPU.

use crate::cost::Cost;
use crate::error::{check_len, BufferKind, Error};

/// One source's rule: a source cost at or above `threshold` lifts the cell to `floor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Veto {
    threshold: Cost,
    floor: Cost,
}

const fn in_range(c: Cost) -> bool {
    c.0 != 0 && c.0 <= Cost::ONE.0
}

impl Veto {
    /// A rule with `threshold` and `floor` in `(0, 1.0]` (Q15 `1..=32768`); `None` otherwise:
    /// a threshold of 0 would lift every known cell, and a value above 1.0 is no cost (a typo
    /// would silently turn the rule off).
    pub const fn new(threshold: Cost, floor: Cost) -> Option<Self> {
        if in_range(threshold) && in_range(floor) {
            Some(Veto { threshold, floor })
        } else {
            None
        }
    }

    /// A lethal veto: the floor is [`Cost::ONE`].
    pub const fn lethal(threshold: Cost) -> Option<Self> {
        Veto::new(threshold, Cost::ONE)
    }

    /// The threshold.
    pub const fn threshold(self) -> Cost {
        self.threshold
    }

    /// The floor.
    pub const fn floor(self) -> Cost {
        self.floor
    }

    /// The fused cell `fused` after this rule, given the source's cost of the cell.
    #[inline]
    pub fn apply(self, fused: Cost, source: Cost) -> Cost {
        if source.is_known() && source.0 >= self.threshold.0 {
            // An unknown fused cell (0xFFFF) takes the floor; a known one the larger.
            if fused.is_known() && fused.0 > self.floor.0 {
                fused
            } else {
                self.floor
            }
        } else {
            fused
        }
    }
}

/// Applies `veto` to every cell of `fused` with the source's costs `source`. Returns the
/// number of cells it changed. Both slices have the grid's length; nothing is written when
/// they differ.
pub fn apply_veto(fused: &mut [Cost], source: &[Cost], veto: Veto) -> Result<usize, Error> {
    check_len(BufferKind::Fusion, fused.len(), source.len())?;
    let mut changed = 0;
    for (f, &s) in fused.iter_mut().zip(source) {
        let v = veto.apply(*f, s);
        changed += usize::from(v != *f);
        *f = v;
    }
    Ok(changed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_outside_the_cost_range_are_refused() {
        for bad in [Cost(0), Cost(32769), Cost::UNKNOWN] {
            assert!(Veto::new(bad, Cost::ONE).is_none());
            assert!(Veto::new(Cost::ONE, bad).is_none());
            assert!(Veto::lethal(bad).is_none());
        }
        assert!(Veto::new(Cost(1), Cost(1)).is_some());
        assert_eq!(Veto::lethal(Cost::ONE).map(Veto::floor), Some(Cost::ONE));
    }

    #[test]
    fn a_lone_lethal_source_survives_the_weighted_sum() {
        // The module's example: c_G 1.0 and c_A 0.2 fuse (0.5, 0.5) to 0.6.
        let mut fused = [
            Cost(19661),
            Cost(19661),
            Cost::UNKNOWN,
            Cost::UNKNOWN,
            Cost(3000),
        ];
        let geometry = [
            Cost::ONE,
            Cost(29490),
            Cost::ONE,
            Cost::UNKNOWN,
            Cost::UNKNOWN,
        ];
        let v = Veto::lethal(Cost(29491)).unwrap(); // 0.9
        assert_eq!(apply_veto(&mut fused, &geometry, v), Ok(2));
        // At the threshold: vetoed; one below: kept; unknown fused but lethal source:
        // vetoed; unknown source: nothing.
        assert_eq!(
            fused,
            [Cost::ONE, Cost(19661), Cost::ONE, Cost::UNKNOWN, Cost(3000)]
        );
        // A second pass changes nothing.
        assert_eq!(apply_veto(&mut fused, &geometry, v), Ok(0));
    }

    #[test]
    fn a_floor_lifts_but_never_lowers() {
        let floor = Veto::new(Cost(16384), Cost(27853)).unwrap(); // c_sem >= 0.5 -> >= 0.85
        assert_eq!(floor.apply(Cost(5000), Cost(16384)), Cost(27853));
        assert_eq!(floor.apply(Cost::ONE, Cost(20000)), Cost::ONE);
        assert_eq!(floor.apply(Cost(5000), Cost(16383)), Cost(5000));
        assert_eq!(floor.apply(Cost::UNKNOWN, Cost(16384)), Cost(27853));
        assert_eq!(floor.apply(Cost::UNKNOWN, Cost::UNKNOWN), Cost::UNKNOWN);
    }

    #[test]
    fn lengths_must_match_and_nothing_is_written_otherwise() {
        let mut fused = [Cost(5); 3];
        let v = Veto::lethal(Cost(1)).unwrap();
        assert!(apply_veto(&mut fused, &[Cost::ONE; 2], v).is_err());
        assert_eq!(fused, [Cost(5); 3]);
    }
}
