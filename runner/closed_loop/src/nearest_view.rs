//! How close each world cell has been seen from: the rover's distance, when a view was
//! taken, to the cell (the smallest over every view that observed it).
//!
//! The appearance heads are coarse far away: a cell seen only from several metres can
//! carry a soil price on the edge of a sand body. The closed loop uses this to say how far
//! off each hazard entry was seen ([`crate::drive::Entry::nearest_view_m`]) and, with
//! [`crate::drive::LoopConfig::near_look_recheck_m`], to look down again at the step's
//! cells that were only ever seen from far.
//!
//! It rides on the core's own sampling: each view's known cells are replaced by their
//! range, encoded so that nearer is dearer, and folded with [`GlobalMap::raise`], which
//! keeps the dearest; a view notes exactly the world cells the map's fold samples with a
//! known cost (whether or not the map's rule then changes them). The primary camera's
//! views only: a hazard camera's fill is not noted.

use regolith_core::cost::Cost;
use regolith_core::global_map::{GlobalMap, GlobalMapConfig, Pose2};
use regolith_core::grid::GridConfig;

/// Farthest range the encoding holds, mm; farther views read as this.
const RANGE_CAP_MM: i64 = 32_767;

/// Per world cell, the nearest range it was seen from.
#[derive(Debug, Clone)]
pub struct NearestView {
    map: GlobalMapConfig,
    /// `Cost(ONE - range_mm)` (1 mm a step, capped at [`RANGE_CAP_MM`]); unknown: never seen.
    code: Vec<Cost>,
    hold: Vec<u8>,
    /// Each local cell's range code for the grid last noted: a grid's geometry fixes it, so
    /// it is made once, not per view.
    ranges: Option<(GridConfig, Vec<Cost>)>,
}

impl NearestView {
    /// Nothing seen yet, over the world map's cells.
    pub fn new(map: GlobalMapConfig) -> NearestView {
        NearestView {
            map,
            code: vec![Cost::UNKNOWN; map.cells()],
            hold: vec![0; map.cells()],
            ranges: None,
        }
    }

    /// Notes one view: every cell `local` knows, seen from `pose`.
    pub fn note(&mut self, grid: &GridConfig, local: &[Cost], pose: &Pose2) -> Result<(), String> {
        if self.ranges.as_ref().is_none_or(|(g, _)| g != grid) {
            self.ranges = Some((*grid, range_codes(grid)));
        }
        let codes = self.ranges.as_ref().map_or(&[][..], |(_, r)| r.as_slice());
        let seen: Vec<Cost> = local
            .iter()
            .zip(codes)
            .map(|(c, &r)| if c.is_known() { r } else { Cost::UNKNOWN })
            .collect();
        let mut m = GlobalMap::resume(self.map, &mut self.code, &mut self.hold)
            .map_err(|e| format!("nearest-view map rejected: {e:?}"))?;
        m.raise(grid, &seen, pose)
            .map_err(|e| format!("nearest-view fold rejected: {e:?}"))?;
        Ok(())
    }

    /// The nearest range `cell` was seen from, metres; `None` if never seen or off the map.
    pub fn range_m(&self, cell: u32) -> Option<f64> {
        let c = *self.code.get(cell as usize)?;
        c.is_known()
            .then(|| (Cost::ONE.0 - c.0.min(Cost::ONE.0)) as f64 / 1000.0)
    }
}

/// Every local cell's range from the rover (the grid is centred on it), encoded as
/// [`NearestView`] stores it.
fn range_codes(grid: &GridConfig) -> Vec<Cost> {
    let res = grid.resolution_mm as i64;
    let (nx, ny) = (grid.cells_x as i64, grid.cells_y as i64);
    (0..grid.cells() as i64)
        .map(|i| {
            // The local cell's centre in base_link, mm.
            let (col, row) = (i % nx.max(1), i / nx.max(1));
            let x = (2 * col + 1 - nx) * res / 2;
            let y = (2 * row + 1 - ny) * res / 2;
            let r = ((x * x + y * y) as f64).sqrt().round() as i64;
            Cost(Cost::ONE.0 - r.min(RANGE_CAP_MM) as u16)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use regolith_core::angle::Angle;

    fn world() -> GlobalMapConfig {
        GlobalMapConfig {
            cells_x: 200,
            cells_y: 200,
            resolution_mm: 100,
            origin_x_mm: -10_000,
            origin_y_mm: -10_000,
            lethal: Cost(29_491),
            hold_frames: 3,
        }
    }

    fn pose(x_mm: i64, y_mm: i64) -> Pose2 {
        Pose2 {
            x_mm,
            y_mm,
            yaw: Angle(0),
        }
    }

    /// A local grid that knows one cell, the one holding base_link point (x, y) mm.
    fn one_cell(grid: &GridConfig, x: i64, y: i64) -> Vec<Cost> {
        let mut local = vec![Cost::UNKNOWN; grid.cells()];
        local[grid.cell_at(x, y).unwrap() as usize] = Cost(1000);
        local
    }

    #[test]
    fn keeps_the_nearest_of_the_views_and_nothing_unseen() {
        let grid = GridConfig::DEFAULT;
        let world = world();
        let mut nv = NearestView::new(world);
        let target = world.cell_at(3_050, 50).unwrap();
        // Seen from 3 m (cell centre 3.05 m ahead, 0.05 m left of the rover at the origin).
        nv.note(&grid, &one_cell(&grid, 3_050, 50), &pose(0, 0))
            .unwrap();
        let far = nv.range_m(target).unwrap();
        assert!((far - 3.050_41).abs() < 0.002, "{far}");
        // Then from 1 m: the nearer view wins.
        nv.note(&grid, &one_cell(&grid, 1_050, 50), &pose(2_000, 0))
            .unwrap();
        let near = nv.range_m(target).unwrap();
        assert!((near - 1.051).abs() < 0.002, "{near}");
        // A farther view later does not undo it.
        nv.note(&grid, &one_cell(&grid, 4_050, 50), &pose(-1_000, 0))
            .unwrap();
        assert_eq!(nv.range_m(target), Some(near));
        // Cells no view knew stay unseen; off the map is None too.
        assert_eq!(nv.range_m(world.cell_at(-3_050, 50).unwrap()), None);
        assert_eq!(nv.range_m(world.cells() as u32), None);
    }
}
