//! geometry_msgs: Vector3, Quaternion, Transform, TransformStamped, Point, Pose.

use super::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// geometry_msgs/msg/Vector3.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/msg/Quaternion, scalar last; the `.msg` default is the identity (w = 1).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion::IDENTITY
    }
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// geometry_msgs/msg/Transform: `p_parent = rotation * p_child + translation`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/msg/TransformStamped: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// geometry_msgs/msg/Point.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/msg/Pose.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/msg/PoseStamped.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

super::ros_message!(Vector3, "geometry_msgs/msg/Vector3");
super::ros_message!(Quaternion, "geometry_msgs/msg/Quaternion");
super::ros_message!(Transform, "geometry_msgs/msg/Transform");
super::ros_message!(TransformStamped, "geometry_msgs/msg/TransformStamped");
super::ros_message!(Point, "geometry_msgs/msg/Point");
super::ros_message!(Pose, "geometry_msgs/msg/Pose");
super::ros_message!(PoseStamped, "geometry_msgs/msg/PoseStamped");
