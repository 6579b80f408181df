//! sensor_msgs: Image, CameraInfo, RegionOfInterest.

use super::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// sensor_msgs/msg/Image: `height` rows of `step` bytes each.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    /// `rgb8`, `bgr8`, `16UC1`, `32FC1`, ... (sensor_msgs/image_encodings.hpp).
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    /// A CDR byte sequence, copied in one piece rather than element by element.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// sensor_msgs/msg/RegionOfInterest.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}

/// sensor_msgs/msg/CameraInfo.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3x3: `[fx 0 cx; 0 fy cy; 0 0 1]`.
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}

super::ros_message!(Image, "sensor_msgs/msg/Image");
super::ros_message!(RegionOfInterest, "sensor_msgs/msg/RegionOfInterest");
super::ros_message!(CameraInfo, "sensor_msgs/msg/CameraInfo");
