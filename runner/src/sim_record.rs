//! `regolith sim --record`: one traverse as a rosbag2 (MCAP) bag.
//!
//! Per view (steps stamped 1 s apart, from the recording start of `regolith sim-bag`; a
//! near-field look 0.5 s after its step's travel frame, a further look of the same step 0.1 s
//! after the one before):
//! - the camera topics of `regolith sim-bag` (RGB, depth, camera_info, `odom -> base_link` on
//!   `/tf`), so `regolith bag` can replay the rover's own frames. The camera mounting
//!   `base_link -> camera` goes once on `/tf_static` when the mast never moves, and on `/tf`
//!   with every frame when the traverse takes near-field looks (the mast tilts down for
//!   them). A look is recorded as the simulator computes it: seen from the rover's position
//!   with the mast's pan as the heading, so its `odom -> base_link` carries the pan (the
//!   travel heading returns with the next frame), and `regolith bag` replays it to the same
//!   grid and map;
//! - `/regolith/<mode>_grid`: the robot-centric grid the rover folded in (after any veto),
//!   OccupancyGrid in `base_link`;
//! - `/regolith/map`: the world map after the update, OccupancyGrid in `odom` (the
//!   simulator's world frame), and `/regolith/plan`: the plan made then, nav_msgs/Path in
//!   `odom` (empty when there was none).

use crate::sim_bag::{time, CameraChannels, Mount, ODOM, START_NS};
use crate::world_map_fold::world_grid;
use regolith_bag::messages::geometry_msgs::{Point, Pose, PoseStamped, Quaternion};
use regolith_bag::messages::nav_msgs::{OccupancyGrid, Path};
use regolith_bag::messages::std_msgs::Header;
use regolith_bag::qos::Durability;
use regolith_bag::run::world_occupancy_grid;
use regolith_bag::tf::BASE_LINK;
use regolith_bag::write::{BagWriter, Channel};
use regolith_bag::{occupancy_grid, BagError, BagErrorKind, GridShape};
use regolith_closed_loop::drive::{Look, StepRecord};
use regolith_core::global_map::GlobalMapConfig;
use regolith_core::grid::GridConfig;
use regolith_sim::traverse::TraverseFrame;
use std::io::{Seek, Write};

/// Time between steps in a recording, ns (1 m steps at 1 m/s).
const STEP_NS: u64 = 1_000_000_000;
/// A near-field look's frame after its step's travel frame, ns.
const LOOK_NS: u64 = 500_000_000;
/// A further look of the same step after the one before it, ns.
const NEXT_LOOK_NS: u64 = 100_000_000;

/// Which view of its step each record is: counts the near-field looks of the current step,
/// so a step with several looks stamps each apart (the 1st 0.5 s after the travel frame, the
/// next 0.1 s later each).
#[derive(Debug, Default, Clone, Copy)]
struct ViewCount {
    step: usize,
    looks: u64,
}

impl ViewCount {
    /// The stamp of the next view of `step` (views come in order: travel frame, then looks).
    fn stamp(&mut self, step: usize, look: Look) -> u64 {
        if step != self.step {
            *self = ViewCount { step, looks: 0 };
        }
        let view = match look {
            Look::Mast => 0,
            Look::Near => {
                self.looks += 1;
                LOOK_NS + (self.looks - 1) * NEXT_LOOK_NS
            }
        };
        START_NS + step.saturating_sub(1) as u64 * STEP_NS + view
    }
}

/// An open recording of one traverse.
pub struct SimRecording<'w, W: Write + Seek> {
    w: &'w mut BagWriter<W>,
    camera: CameraChannels,
    local: Channel<OccupancyGrid>,
    map: Channel<OccupancyGrid>,
    plan: Channel<Path>,
    grid: GridConfig,
    world: GlobalMapConfig,
    /// The traverse takes near-field looks: the camera mounting goes with every frame.
    mast_moves: bool,
    /// Stamps of the camera frames and of the step records (each in view order).
    frames: ViewCount,
    records: ViewCount,
}

fn bag_err(e: BagError) -> String {
    e.to_string()
}

/// Where a traverse's frames and steps go.
pub trait Recorder {
    /// The camera frame of one view of `step`.
    fn frame(&mut self, step: usize, look: Look, f: &TraverseFrame) -> Result<(), String>;
    /// The grid, map and plan of one view.
    fn step(&mut self, r: &StepRecord<'_>) -> Result<(), String>;
}

impl<W: Write + Seek> Recorder for SimRecording<'_, W> {
    fn frame(&mut self, step: usize, look: Look, f: &TraverseFrame) -> Result<(), String> {
        let mount = if self.mast_moves {
            Mount::PerFrame
        } else {
            Mount::Static { first: step == 1 }
        };
        self.camera
            .write_frame(self.w, self.frames.stamp(step, look), mount, f)
            .map_err(bag_err)
    }

    fn step(&mut self, r: &StepRecord<'_>) -> Result<(), String> {
        self.write_step(r)
    }
}

impl<'w, W: Write + Seek> SimRecording<'w, W> {
    /// Adds the topics; `layer` names the grid topic (`hybrid`, `geometry`, `appearance`);
    /// `mast_moves`: the traverse takes near-field looks.
    pub fn new(
        w: &'w mut BagWriter<W>,
        layer: &str,
        grid: GridConfig,
        world: GlobalMapConfig,
        mast_moves: bool,
    ) -> Result<Self, BagError> {
        let camera = CameraChannels::add(w)?;
        let local = w.add_topic(&format!("/regolith/{layer}_grid"), Durability::Volatile)?;
        let map = w.add_topic("/regolith/map", Durability::Volatile)?;
        let plan = w.add_topic("/regolith/plan", Durability::Volatile)?;
        Ok(SimRecording {
            w,
            camera,
            local,
            map,
            plan,
            grid,
            world,
            mast_moves,
            frames: ViewCount::default(),
            records: ViewCount::default(),
        })
    }

    fn write_step(&mut self, r: &StepRecord<'_>) -> Result<(), String> {
        let ns = self.records.stamp(r.step, r.look);
        let stamp = time(ns)?;
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.to_string(),
        };
        let shape = GridShape {
            cells_x: self.grid.cells_x as u32,
            cells_y: self.grid.cells_y as u32,
            resolution_m: self.grid.resolution_mm as f64 / 1000.0,
        };
        let raw: Vec<u16> = r.local.iter().map(|c| c.0).collect();
        let local = occupancy_grid(header(BASE_LINK), &shape, &raw);
        let m = &self.world;
        let map = world_occupancy_grid(header(ODOM), &world_grid(m, r.map));
        let poses = r
            .plan
            .iter()
            .map(|&cell| {
                let (x, y) = m.cell_centre(cell);
                PoseStamped {
                    header: header(ODOM),
                    pose: Pose {
                        position: Point {
                            x: x as f64 / 1000.0,
                            y: y as f64 / 1000.0,
                            z: 0.0,
                        },
                        orientation: Quaternion::IDENTITY,
                    },
                }
            })
            .collect();
        let log = ns + 10_000_000;
        self.w.write(self.local, log, &local).map_err(bag_err)?;
        self.w.write(self.map, log, &map).map_err(bag_err)?;
        self.w
            .write(
                self.plan,
                log,
                &Path {
                    header: header(ODOM),
                    poses,
                },
            )
            .map_err(bag_err)
    }
}

/// A traverse failure as a bag error (so the bag is not kept).
pub fn as_bag_error(e: String) -> BagError {
    BagError::new(BagErrorKind::Process, e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_of_a_step_are_stamped_in_order_and_apart() {
        let mut v = ViewCount::default();
        let s = 1_000_000_000;
        let got: Vec<u64> = [
            (1, Look::Mast),
            (1, Look::Near),
            (1, Look::Near),
            (1, Look::Near),
            (2, Look::Mast),
            (3, Look::Mast),
            (3, Look::Near),
        ]
        .into_iter()
        .map(|(step, look)| v.stamp(step, look) - START_NS)
        .collect();
        assert_eq!(
            got,
            [
                0,
                s / 2,
                s / 2 + s / 10,
                s / 2 + s / 5,
                s,
                2 * s,
                2 * s + s / 2
            ]
        );
    }
}
