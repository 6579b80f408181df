//! nav_msgs: OccupancyGrid, MapMetaData, Path.

use super::builtin_interfaces::Time;
use super::geometry_msgs::{Pose, PoseStamped};
use super::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// nav_msgs/msg/MapMetaData: cell size and the pose of cell (0, 0)'s corner.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct MapMetaData {
    pub map_load_time: Time,
    /// Metres per cell.
    pub resolution: f32,
    /// Cells along x (columns).
    pub width: u32,
    /// Cells along y (rows).
    pub height: u32,
    pub origin: Pose,
}

/// nav_msgs/msg/OccupancyGrid: row-major, row along +y, column along +x; 0..100 or -1 unknown.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct OccupancyGrid {
    pub header: Header,
    pub info: MapMetaData,
    pub data: Vec<i8>,
}

/// nav_msgs/msg/Path: the poses a robot is to follow, in order.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}

super::ros_message!(Path, "nav_msgs/msg/Path");
super::ros_message!(MapMetaData, "nav_msgs/msg/MapMetaData");
super::ros_message!(OccupancyGrid, "nav_msgs/msg/OccupancyGrid");
