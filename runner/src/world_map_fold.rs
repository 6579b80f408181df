//! The world map of `regolith bag --world-map` and `regolith ros --world-map`: each frame's
//! hybrid grid folded into the core's world map (`regolith_core::global_map`, its update
//! rule) at the frame's `base_link` pose in a fixed tf frame, the pose input for recorded and
//! live data. The map is set up at the first frame with a pose (centred on it unless
//! `--world-origin` is given) and written after each frame as a [`WorldGrid`].

use regolith_bag::{FrameLayers, Layer, PairedFrame, WorldGrid};
use regolith_closed_loop::drive::pose2;
use regolith_core::cost::Cost;
use regolith_core::global_map::{GlobalMap, GlobalMapConfig};
use regolith_core::grid::GridConfig;
use regolith_core::planner::PlannerConfig;
use regolith_runner::params_file::{
    pick, world_size, NodeParams, DEFAULT_WORLD_HOLD_FRAMES, DEFAULT_WORLD_SIZE_M,
};

/// The `--world-*` flags (the same on `bag` and `ros`).
#[derive(clap::Args, Clone, Debug)]
pub struct WorldMapArgs {
    /// Fixed tf frame (e.g. odom) to accumulate a world map in from each frame's pose; written
    /// on /regolith/map.
    #[arg(long, value_name = "FRAME")]
    pub world_map: Option<String>,
    /// World map: lower-left corner `X,Y` in the frame, metres (default: the map centred on the
    /// first frame's pose).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true, value_parser = parse_xy)]
    pub world_origin: Option<(f64, f64)>,
    /// World map side, metres (square, at the grid's resolution).
    #[arg(long, default_value_t = DEFAULT_WORLD_SIZE_M)]
    pub world_size_m: f64,
    /// World map: clear views before a seen hazard (cost >= 0.9) is forgotten.
    #[arg(long, default_value_t = DEFAULT_WORLD_HOLD_FRAMES)]
    pub world_hold_frames: u8,
}

impl WorldMapArgs {
    /// Refuses a map side outside (0, 409.6] m, before the first frame.
    pub fn check(&self) -> Result<(), String> {
        world_size(&self.world_size_m.to_string())
            .map(|_| ())
            .map_err(|e| format!("--world-size-m {e}"))
    }

    /// Each flag given on the command line (`given(flag id)`), else the params file's
    /// `world_map.*` value, else the flag's default ([`pick`]).
    pub fn with_file(self, given: &dyn Fn(&str) -> bool, file: Option<&NodeParams>) -> Self {
        WorldMapArgs {
            world_map: pick(
                given("world_map"),
                self.world_map,
                file.map(|n| n.world_frame.clone()),
            ),
            world_origin: pick(
                given("world_origin"),
                self.world_origin,
                file.map(|n| n.world_origin),
            ),
            world_size_m: pick(
                given("world_size_m"),
                self.world_size_m,
                file.map(|n| n.world_size_m),
            ),
            world_hold_frames: pick(
                given("world_hold_frames"),
                self.world_hold_frames,
                file.map(|n| n.world_hold_frames),
            ),
        }
    }
}

fn parse_xy(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("{s}: expected X,Y in metres");
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    let (x, y): (f64, f64) = (
        x.trim().parse().map_err(|_| bad())?,
        y.trim().parse().map_err(|_| bad())?,
    );
    if x.is_finite() && y.is_finite() && x.abs() <= 1e6 && y.abs() <= 1e6 {
        Ok((x, y))
    } else {
        Err(bad())
    }
}

/// The core map over owned storage.
pub struct WorldMap {
    config: GlobalMapConfig,
    costs: Vec<Cost>,
    hold: Vec<u8>,
}

impl WorldMap {
    fn new(args: &WorldMapArgs, grid: &GridConfig, first: (f64, f64)) -> Result<WorldMap, String> {
        let res = grid.resolution_mm;
        args.check()?;
        let cells = (args.world_size_m * 1000.0 / res as f64).ceil() as u16;
        let (ox, oy) = args.world_origin.unwrap_or((
            first.0 - args.world_size_m / 2.0,
            first.1 - args.world_size_m / 2.0,
        ));
        let config = GlobalMapConfig {
            cells_x: cells,
            cells_y: cells,
            resolution_mm: res,
            origin_x_mm: (ox * 1000.0).round() as i64,
            origin_y_mm: (oy * 1000.0).round() as i64,
            lethal: PlannerConfig::DEFAULT.lethal,
            hold_frames: args.world_hold_frames,
        };
        config.validate().map_err(|e| format!("world map: {e:?}"))?;
        let n = config.cells();
        Ok(WorldMap {
            config,
            costs: vec![Cost::UNKNOWN; n],
            hold: vec![0; n],
        })
    }

    /// Folds `local` seen at `pose` and returns the map after it.
    fn fold(
        &mut self,
        grid: &GridConfig,
        local: &[u16],
        pose: (f64, f64, f64),
    ) -> Result<WorldGrid, String> {
        let local: Vec<Cost> = local.iter().map(|&c| Cost(c)).collect();
        GlobalMap::resume(self.config, &mut self.costs, &mut self.hold)
            .and_then(|mut map| map.update(grid, &local, &pose2(pose)))
            .map_err(|e| format!("world map update: {e:?}"))?;
        Ok(world_grid(&self.config, &self.costs))
    }
}

/// Folds `out`'s hybrid grid into `world` (set up here at the first frame with a pose) at
/// `f`'s world pose and sets `out.world` to the map after it. A frame without a pose (no
/// `--world-map`, or no transform to the frame yet) leaves the map and `out.world` alone.
pub fn fold_world(
    world: &mut Option<WorldMap>,
    args: &WorldMapArgs,
    grid: &GridConfig,
    f: &PairedFrame,
    out: &mut FrameLayers,
) -> Result<(), String> {
    let Some(pose) = f.world_pose else {
        return Ok(());
    };
    let hybrid = out
        .layers
        .iter()
        .find(|(l, _)| *l == Layer::Hybrid)
        .map(|(_, v)| v)
        .ok_or("no hybrid layer")?;
    let map = match world {
        Some(m) => m,
        None => world.insert(WorldMap::new(args, grid, (pose.0, pose.1))?),
    };
    out.world = Some(map.fold(grid, hybrid, pose)?);
    Ok(())
}

/// The bag form of a core world map.
pub fn world_grid(c: &GlobalMapConfig, costs: &[Cost]) -> WorldGrid {
    WorldGrid {
        cells_x: c.cells_x as u32,
        cells_y: c.cells_y as u32,
        resolution_m: c.resolution_mm as f64 / 1000.0,
        origin_m: [c.origin_x_mm as f64 / 1000.0, c.origin_y_mm as f64 / 1000.0],
        costs: costs.iter().map(|c| c.0).collect(),
    }
}
