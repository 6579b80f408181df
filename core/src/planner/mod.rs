//! Global path planning over the world cost map ([`crate::global_map`]): A* on an
//! 8-connected grid, heap-free, with a fixed-capacity open list.
//!
//! Two steps, both over caller memory:
//! 1. [`traversal::build_field`] turns map costs into per-cell step weights: cells at or
//!    above `lethal` and every cell within the rover's half-width of one are blocked,
//!    unknown cells take `unknown_cost` (blocked too if that reaches `lethal`); optionally a
//!    margin of rings beyond that disc is priced up (the costmap's inflation gradient), so
//!    the plan keeps off a hazard's mapped edge, where the extent seen is least sure.
//! 2. [`astar::plan`] finds the cheapest path on that field.
//!
//! Edge cost, integers (units: 1000 per cell side): a step of length `L` (1000 straight,
//! 1414 diagonal) into a cell of cost `c` (Q15) costs `floor(L x (2^23 + k_q8 x c) / 2^23)`,
//! i.e. `L x (1 + k c)` with `k = k_q8 / 256`, rounded down; never less than `L`, so the
//! octile distance `1000 max(dx, dy) + 414 min(dx, dy)` is an admissible and consistent
//! heuristic and the path returned is optimal for these integer costs. A diagonal step is
//! allowed only when both cells it cuts past are open (no squeezing between two rocks).

pub mod astar;
pub mod traversal;

use crate::cost::Cost;
use crate::error::Error;

/// Straight step length, per cell side.
pub const STEP_STRAIGHT: u64 = 1000;
/// Diagonal step length (`1000 x sqrt 2`, rounded down).
pub const STEP_DIAGONAL: u64 = 1414;
/// Largest hazard inflation plus margin, cells (a 129 x 129 disc around each hazard).
pub const MAX_INFLATION_CELLS: u16 = 64;
/// A blocked cell in the traversal field.
pub const BLOCKED: u16 = u16::MAX;

/// Planner parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannerConfig {
    /// `k` of the edge cost, Q8 (256 = 1.0).
    pub cost_weight_q8: u16,
    /// Cells at or above this cost are forbidden.
    pub lethal: Cost,
    /// Cost given to unknown cells (at or above `lethal`: unknown is forbidden).
    pub unknown_cost: Cost,
    /// Rover half-width, in cells: every cell within this distance of a hazard is blocked.
    pub inflation_cells: u16,
    /// Hazard margin, in cells beyond `inflation_cells` (0: none). A cell in ring `j` of it
    /// (`j = ceil(d) - inflation_cells` for its Euclidean distance `d` to the nearest
    /// hazard, in cells; `1..=margin_cells`) costs at least
    /// `floor(margin_cost x (margin_cells + 1 - j) / margin_cells)`: a price falling to the
    /// margin's edge, never a wall.
    pub margin_cells: u16,
    /// Cost of the margin's first ring (below `lethal`).
    pub margin_cost: Cost,
}

impl PlannerConfig {
    /// k = 10, lethal 0.9, unknown 0.5, no inflation, no margin.
    pub const DEFAULT: PlannerConfig = PlannerConfig {
        cost_weight_q8: 10 * 256,
        lethal: Cost(29_491),
        unknown_cost: Cost(16_384),
        inflation_cells: 0,
        margin_cells: 0,
        margin_cost: Cost(0),
    };

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.lethal.0 == 0 || self.lethal.0 > Cost::ONE.0 {
            return Err(PlanError::Config("lethal must be a cost in (0, 1]"));
        }
        if self.unknown_cost.0 > Cost::ONE.0 {
            return Err(PlanError::Config("unknown cost must be a cost in [0, 1]"));
        }
        if self.inflation_cells as u32 + self.margin_cells as u32 > MAX_INFLATION_CELLS as u32 {
            return Err(PlanError::Config(
                "inflation plus margin beyond MAX_INFLATION_CELLS",
            ));
        }
        if self.margin_cost.0 >= self.lethal.0 {
            return Err(PlanError::Config("margin cost must be below lethal"));
        }
        Ok(())
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Why no path was returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanError {
    /// A parameter is out of range.
    Config(&'static str),
    /// A buffer has the wrong length.
    Core(Error),
    /// The start cell is outside the map.
    StartOutside,
    /// The goal cell is outside the map.
    GoalOutside,
    /// The start cell is blocked.
    StartBlocked,
    /// The goal cell is blocked.
    GoalBlocked,
    /// The open list reached its capacity: the search stopped, no partial path is given.
    OpenListFull {
        /// The open list's capacity.
        capacity: usize,
    },
    /// The path has more cells than the output buffer holds.
    PathTooLong {
        /// Cells on the path.
        cells: usize,
        /// The buffer's length.
        capacity: usize,
    },
    /// Every route to the goal is blocked.
    NoPath,
}

impl From<Error> for PlanError {
    fn from(e: Error) -> Self {
        PlanError::Core(e)
    }
}

/// Cost of a step of length `len` ([`STEP_STRAIGHT`] or [`STEP_DIAGONAL`]) into a cell of
/// step weight `c` (Q15, not [`BLOCKED`]).
#[inline]
pub fn edge_cost(len: u64, c: u16, cost_weight_q8: u16) -> u64 {
    (len * ((1u64 << 23) + cost_weight_q8 as u64 * c as u64)) >> 23
}

/// Octile distance between two cells, in step units: the cheapest path on an open field.
#[inline]
pub fn octile(dx: u64, dy: u64) -> u64 {
    let (hi, lo) = if dx > dy { (dx, dy) } else { (dy, dx) };
    STEP_STRAIGHT * hi + (STEP_DIAGONAL - STEP_STRAIGHT) * lo
}
