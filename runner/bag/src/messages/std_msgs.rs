//! std_msgs: Header.

use super::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// std_msgs/msg/Header: acquisition time and coordinate frame of the data.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

super::ros_message!(Header, "std_msgs/msg/Header");
