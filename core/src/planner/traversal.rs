//! Map costs -> per-cell step weights for the search, with hazards inflated by the rover's
//! half-width (a disc of `inflation_cells` around every known hazard is blocked, so the
//! planner can treat the rover as a point) and, optionally, a priced margin beyond it.

use super::{PlanError, PlannerConfig, BLOCKED};
use crate::cost::Cost;
use crate::error::{check_len, BufferKind};
use core::num::NonZeroUsize;

/// What the field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FieldStats {
    /// Cells blocked (hazards, their inflation, and unknown cells if unknown is lethal).
    pub blocked: u32,
    /// Known hazards (cost at or above `lethal`).
    pub hazards: u32,
}

/// Writes the step weight of every cell of a `cells_x x cells_y` map into `field`:
/// [`BLOCKED`], or the cell's cost (unknown: `unknown_cost`), Q15, raised to the margin's
/// price where a hazard is near ([`PlannerConfig::margin_cells`]). Unknown cells are not
/// inflated: only what was seen as a hazard pushes the rover away.
///
/// Work: one pass over the map plus `(2 (inflation + margin) + 1)^2` cells per hazard.
pub fn build_field(
    cfg: &PlannerConfig,
    cells_x: u16,
    cells_y: u16,
    costs: &[Cost],
    field: &mut [u16],
) -> Result<FieldStats, PlanError> {
    cfg.validate()?;
    let (w, h) = (cells_x as usize, cells_y as usize);
    check_len(BufferKind::Cells, w * h, costs.len())?;
    check_len(BufferKind::Scratch, w * h, field.len())?;
    let mut stats = FieldStats::default();
    let unknown = if cfg.unknown_cost.0 >= cfg.lethal.0 {
        BLOCKED
    } else {
        cfg.unknown_cost.0
    };
    for (f, c) in field.iter_mut().zip(costs) {
        *f = if !c.is_known() {
            unknown
        } else if c.0 >= cfg.lethal.0 {
            stats.hazards += 1;
            BLOCKED
        } else {
            c.0
        };
    }
    let r = cfg.inflation_cells as i64;
    let m = cfg.margin_cells as i64;
    let reach = r + m;
    if reach > 0 {
        let w1 = NonZeroUsize::new(w).unwrap_or(NonZeroUsize::MIN);
        for (i, c) in costs.iter().enumerate() {
            if !(c.is_known() && c.0 >= cfg.lethal.0) {
                continue;
            }
            let (cx, cy) = ((i % w1) as i64, (i / w1) as i64);
            for dy in -reach..=reach {
                let y = cy + dy;
                if y < 0 || y >= h as i64 {
                    continue;
                }
                for dx in -reach..=reach {
                    let x = cx + dx;
                    let d2 = dx * dx + dy * dy;
                    if x < 0 || x >= w as i64 || d2 > reach * reach {
                        continue;
                    }
                    let Some(f) = field.get_mut(y as usize * w + x as usize) else {
                        continue;
                    };
                    // BLOCKED is u16::MAX: a max never unblocks a cell.
                    *f = if d2 <= r * r {
                        BLOCKED
                    } else {
                        (*f).max(margin_weight(cfg, d2))
                    };
                }
            }
        }
    }
    stats.blocked = field.iter().filter(|&&f| f == BLOCKED).count() as u32;
    Ok(stats)
}

/// The margin's price at squared distance `d2` (cells^2) from a hazard, beyond the blocked
/// disc and within the margin: ring `j = ceil(sqrt d2) - inflation_cells`.
fn margin_weight(cfg: &PlannerConfig, d2: i64) -> u16 {
    let m = cfg.margin_cells as i64;
    // ceil(sqrt(d2)) for 0 < d2 <= 128^2, by the integer square root.
    let s = (d2 as u64).isqrt() as i64;
    let d = if s * s < d2 { s + 1 } else { s };
    let j = d - cfg.inflation_cells as i64;
    if m == 0 || !(1..=m).contains(&j) {
        return 0;
    }
    (cfg.margin_cost.0 as i64 * (m + 1 - j) / m) as u16
}
