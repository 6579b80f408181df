//! World-fixed cost map accumulated from the robot-centric grids and the rover pose.
//!
//! Layout as [`crate::grid`] (row-major, `cells_x` columns along world +x, rows along +y),
//! with the lower-left corner at `(origin_x_mm, origin_y_mm)` in the world frame. Costs are
//! the core's Q15 [`Cost`] with [`Cost::UNKNOWN`] for never-seen cells; a second byte per
//! cell counts down how long a hazard is held.
//!
//! Sampling: every world cell whose centre lies inside the rotated footprint of the local
//! grid takes the local cell its centre falls in (nearest neighbour, inverse mapping, so a
//! rotated grid leaves no holes). The transform is integer: pose in mm, heading as a
//! binary angle turned into Q30 `cos`/`sin` by [`Angle::cos_sin_q30`], products rounded
//! to nearest.
//!
//! Update rule, per world cell and observation `o` (the rationale in brackets):
//! - `o` unknown: the cell keeps what it had (not seeing a cell says nothing about it).
//! - `o >= lethal`: the cell takes `o` and holds it for `hold_frames` later observations
//!   (a rock seen once stays a rock: appearance flickers between frames and far views are
//!   coarse, and entering a rock costs the mission).
//! - `o < lethal` on a held cell: the hold counts down by one and the cell keeps its
//!   lethal cost until the count reaches 0, when it takes `o`. With `hold_frames = 0` the
//!   newest observation always wins.
//! - otherwise the newest observation replaces the old (the rover approaches what it
//!   plans through, so newer views are nearer and finer).
//!
//! No time decay: the terrain does not move, and a cell changes only when seen again.
//!
//! A secondary view ([`GlobalMap::fill_unknown`], e.g. a body-mounted hazard camera whose
//! images are outside the appearance models' training views) is folded by the same rule
//! into never-seen cells only: it fills the primary camera's blind spots and never
//! overrides what the primary camera saw. A second opinion ([`GlobalMap::raise`]) only
//! raises cells: it can add a hazard the map lacks, never lower a cost.

use crate::angle::Angle;
use crate::cost::Cost;
use crate::error::{check_len, BufferKind, Error};
use crate::fixed::shr_round;
use crate::grid::GridConfig;

/// Most cells a world map may have (`2^24`, e.g. 4096 x 4096: 400 m square at 0.1 m).
pub const MAX_MAP_CELLS: usize = 1 << 24;

/// Largest world coordinate a pose or map corner may have, mm (+-1000 km): keeps every
/// intermediate of the transform well inside `i64`.
pub const MAX_WORLD_MM: i64 = 1_000_000_000;

/// Which cells a fold writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fold {
    /// The update rule (the module doc).
    Update,
    /// Never-seen cells only.
    FillUnknown,
    /// Never-seen cells, and seen ones where the observation is dearer.
    Raise,
}

/// Rover pose in the world frame, planar: position and heading of `base_link`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pose2 {
    /// World x, mm.
    pub x_mm: i64,
    /// World y, mm.
    pub y_mm: i64,
    /// Heading: `base_link` +x from world +x, counter-clockwise.
    pub yaw: Angle,
}

/// Map geometry and update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GlobalMapConfig {
    /// Cells along world x.
    pub cells_x: u16,
    /// Cells along world y.
    pub cells_y: u16,
    /// Cell side, mm.
    pub resolution_mm: u16,
    /// World x of the map's lower-left corner, mm.
    pub origin_x_mm: i64,
    /// World y of the map's lower-left corner, mm.
    pub origin_y_mm: i64,
    /// Costs at or above this are hazards and are held.
    pub lethal: Cost,
    /// Observations below `lethal` needed to clear a held hazard.
    pub hold_frames: u8,
}

/// Why a map configuration or update was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapError {
    /// A size is zero or the map has more than [`MAX_MAP_CELLS`] cells.
    Size {
        /// Cells along x.
        cells_x: u16,
        /// Cells along y.
        cells_y: u16,
        /// Cell side, mm.
        resolution_mm: u16,
    },
    /// A corner or pose coordinate beyond [`MAX_WORLD_MM`].
    Coordinate(i64),
    /// `lethal` is not a known cost in `(0, 1]`.
    Lethal(u16),
    /// A stored cell (given to [`GlobalMap::resume`]) holds no valid cost.
    StoredCost {
        /// The first such cell.
        cell: u32,
    },
    /// A buffer or the local grid's configuration is wrong.
    Core(Error),
}

impl From<Error> for MapError {
    fn from(e: Error) -> Self {
        MapError::Core(e)
    }
}

impl GlobalMapConfig {
    /// Checks sizes, coordinates and the lethal threshold.
    pub fn validate(&self) -> Result<(), MapError> {
        if self.cells_x == 0
            || self.cells_y == 0
            || self.resolution_mm == 0
            || self.cells() > MAX_MAP_CELLS
        {
            return Err(MapError::Size {
                cells_x: self.cells_x,
                cells_y: self.cells_y,
                resolution_mm: self.resolution_mm,
            });
        }
        for c in [self.origin_x_mm, self.origin_y_mm] {
            if c.unsigned_abs() > MAX_WORLD_MM as u64 {
                return Err(MapError::Coordinate(c));
            }
        }
        if self.lethal.0 == 0 || self.lethal.0 > Cost::ONE.0 {
            return Err(MapError::Lethal(self.lethal.0));
        }
        Ok(())
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.cells_x as usize * self.cells_y as usize
    }

    /// The cell holding world point `(x, y)` mm, if inside the map.
    pub fn cell_at(&self, x_mm: i64, y_mm: i64) -> Option<u32> {
        let res = self.resolution_mm as i64;
        let col = (x_mm - self.origin_x_mm).checked_div_euclid(res)?;
        let row = (y_mm - self.origin_y_mm).checked_div_euclid(res)?;
        if col < 0 || row < 0 || col >= self.cells_x as i64 || row >= self.cells_y as i64 {
            return None;
        }
        Some((row * self.cells_x as i64 + col) as u32)
    }

    /// World centre of a cell, mm (rounded down where the resolution is odd).
    pub fn cell_centre(&self, cell: u32) -> (i64, i64) {
        let res = self.resolution_mm as i64;
        let (col, row) = (
            cell as i64 % self.cells_x.max(1) as i64,
            cell as i64 / self.cells_x.max(1) as i64,
        );
        (
            self.origin_x_mm + col * res + res / 2,
            self.origin_y_mm + row * res + res / 2,
        )
    }
}

/// What one update changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UpdateStats {
    /// World cells inside the local grid's footprint.
    pub cells_covered: u32,
    /// Of those, cells given a known observation.
    pub cells_observed: u32,
    /// Observations below `lethal` that a held hazard outlasted.
    pub hazards_held: u32,
}

/// The map over caller-provided storage: one [`Cost`] and one hold counter per cell.
#[derive(Debug)]
pub struct GlobalMap<'a> {
    config: GlobalMapConfig,
    costs: &'a mut [Cost],
    hold: &'a mut [u8],
}

/// The configuration is valid and both buffers have one element per cell.
fn check_storage(config: &GlobalMapConfig, costs: &[Cost], hold: &[u8]) -> Result<(), MapError> {
    config.validate()?;
    check_len(BufferKind::Cells, config.cells(), costs.len())?;
    check_len(BufferKind::Scratch, config.cells(), hold.len())?;
    Ok(())
}

impl<'a> GlobalMap<'a> {
    /// A map of unknown cells over `costs` and `hold` (each [`GlobalMapConfig::cells`] long).
    pub fn new(
        config: GlobalMapConfig,
        costs: &'a mut [Cost],
        hold: &'a mut [u8],
    ) -> Result<Self, MapError> {
        check_storage(&config, costs, hold)?;
        costs.fill(Cost::UNKNOWN);
        hold.fill(0);
        Ok(GlobalMap {
            config,
            costs,
            hold,
        })
    }

    /// A map over storage that already holds one (kept from earlier frames, or persisted
    /// across a restart): nothing is cleared. Costs above 1.0 other than [`Cost::UNKNOWN`]
    /// are refused ([`MapError::StoredCost`], with the first such cell), and hold counts are
    /// capped at `hold_frames`.
    pub fn resume(
        config: GlobalMapConfig,
        costs: &'a mut [Cost],
        hold: &'a mut [u8],
    ) -> Result<Self, MapError> {
        check_storage(&config, costs, hold)?;
        if let Some(i) = costs
            .iter()
            .position(|c| !c.is_known() && *c != Cost::UNKNOWN)
        {
            return Err(MapError::StoredCost { cell: i as u32 });
        }
        for h in hold.iter_mut() {
            *h = (*h).min(config.hold_frames);
        }
        Ok(GlobalMap {
            config,
            costs,
            hold,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GlobalMapConfig {
        &self.config
    }

    /// The accumulated costs, row-major.
    pub fn costs(&self) -> &[Cost] {
        self.costs
    }

    /// Folds one robot-centric grid (`local`, laid out by `grid`) seen at `pose` into the
    /// map by the module's update rule. Nothing is written on an error.
    pub fn update(
        &mut self,
        grid: &GridConfig,
        local: &[Cost],
        pose: &Pose2,
    ) -> Result<UpdateStats, MapError> {
        self.fold(grid, local, pose, Fold::Update)
    }

    /// As [`GlobalMap::update`], writing only cells that are still [`Cost::UNKNOWN`] (a
    /// secondary view: see the module docs). `cells_observed` counts the cells it filled.
    pub fn fill_unknown(
        &mut self,
        grid: &GridConfig,
        local: &[Cost],
        pose: &Pose2,
    ) -> Result<UpdateStats, MapError> {
        self.fold(grid, local, pose, Fold::FillUnknown)
    }

    /// As [`GlobalMap::update`], but an observation only raises a cell: a never-seen cell
    /// takes it as `update` would, a seen one takes it only where it is dearer (a lethal one
    /// then held for `hold_frames`), and a cheaper one changes nothing, neither the cost nor
    /// a hold's count (a second opinion from the same place, e.g. a near-field look whose
    /// views price terrain differently from the travel view: it can add a hazard, never
    /// clear one). `cells_observed` counts the cells it wrote.
    pub fn raise(
        &mut self,
        grid: &GridConfig,
        local: &[Cost],
        pose: &Pose2,
    ) -> Result<UpdateStats, MapError> {
        self.fold(grid, local, pose, Fold::Raise)
    }

    fn fold(
        &mut self,
        grid: &GridConfig,
        local: &[Cost],
        pose: &Pose2,
        rule: Fold,
    ) -> Result<UpdateStats, MapError> {
        grid.validate().map_err(Error::Config)?;
        check_len(BufferKind::Cells, grid.cells(), local.len())?;
        for c in [pose.x_mm, pose.y_mm] {
            if c.unsigned_abs() > MAX_WORLD_MM as u64 {
                return Err(MapError::Coordinate(c));
            }
        }
        let cfg = self.config;
        let (cos, sin) = pose.yaw.cos_sin_q30();
        let (cos, sin) = (cos as i64, sin as i64);
        // Half extents of the local grid; its rotated footprint's bounding box is
        // |cos| hx + |sin| hy by |sin| hx + |cos| hy (plus a cell for rounding).
        let hx = grid.cells_x as i64 * grid.resolution_mm as i64 / 2;
        let hy = grid.cells_y as i64 * grid.resolution_mm as i64 / 2;
        let ext_x = shr_round(cos.abs() * hx + sin.abs() * hy, 30) + grid.resolution_mm as i64;
        let ext_y = shr_round(sin.abs() * hx + cos.abs() * hy, 30) + grid.resolution_mm as i64;
        // Validated at construction; checked again so that no division here can trap.
        if cfg.resolution_mm == 0 || cfg.cells_x == 0 {
            return Err(MapError::Size {
                cells_x: cfg.cells_x,
                cells_y: cfg.cells_y,
                resolution_mm: cfg.resolution_mm,
            });
        }
        let res = cfg.resolution_mm as i64;
        let col_of = |x: i64| (x - cfg.origin_x_mm).div_euclid(res);
        let row_of = |y: i64| (y - cfg.origin_y_mm).div_euclid(res);
        let c0 = col_of(pose.x_mm - ext_x).max(0);
        let c1 = col_of(pose.x_mm + ext_x).min(cfg.cells_x as i64 - 1);
        let r0 = row_of(pose.y_mm - ext_y).max(0);
        let r1 = row_of(pose.y_mm + ext_y).min(cfg.cells_y as i64 - 1);
        let mut stats = UpdateStats::default();
        let lethal = cfg.lethal.0;
        for row in r0..=r1 {
            for col in c0..=c1 {
                let cell = (row * cfg.cells_x as i64 + col) as u32;
                let (wx, wy) = cfg.cell_centre(cell);
                // base_link coordinates of the world cell centre: R(yaw)^T (w - t).
                let (dx, dy) = (wx - pose.x_mm, wy - pose.y_mm);
                let lx = shr_round(cos * dx + sin * dy, 30);
                let ly = shr_round(cos * dy - sin * dx, 30);
                let Some(local_cell) = grid.cell_at(lx, ly) else {
                    continue;
                };
                stats.cells_covered += 1;
                let Some(&o) = local.get(local_cell as usize) else {
                    continue;
                };
                if !o.is_known() {
                    continue;
                }
                let i = cell as usize;
                let (Some(cost), Some(held)) = (self.costs.get_mut(i), self.hold.get_mut(i)) else {
                    continue;
                };
                match rule {
                    Fold::FillUnknown if cost.is_known() => continue,
                    Fold::Raise if cost.is_known() && o.0 <= cost.0 => continue,
                    _ => {}
                }
                stats.cells_observed += 1;
                if rule == Fold::Raise {
                    // Dearer (or the first view): taken, a lethal one held afresh.
                    *cost = o;
                    *held = if o.0 >= lethal { cfg.hold_frames } else { 0 };
                    continue;
                }
                if o.0 >= lethal {
                    *cost = o;
                    *held = cfg.hold_frames;
                } else if *held > 0 {
                    *held -= 1;
                    if *held > 0 {
                        stats.hazards_held += 1;
                    } else {
                        *cost = o;
                    }
                } else {
                    *cost = o;
                }
            }
        }
        Ok(stats)
    }
}
