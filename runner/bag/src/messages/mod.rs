//! The ROS 2 message types the bag path reads and writes, one module per package, as serde
//! structs whose field order is the `.msg` field order (CDR has no field names: order is the
//! format). The live DDS nodes reuse these types.
//!
//! [`RosMessage::TYPE_NAME`] is the name rosbag2 gives the MCAP schema (`pkg/msg/Type`);
//! [`crate::schema::full_text`] gives its `ros2msg` definition text.

pub mod builtin_interfaces;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;

use serde::de::DeserializeOwned;
use serde::Serialize;

/// A ROS 2 message type: its `pkg/msg/Type` name and its CDR form (through serde).
pub trait RosMessage: Serialize + DeserializeOwned {
    /// The schema name rosbag2 writes, e.g. `sensor_msgs/msg/Image`.
    const TYPE_NAME: &'static str;
}

macro_rules! ros_message {
    ($ty:ty, $name:literal) => {
        impl $crate::messages::RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;
        }
    };
}
pub(crate) use ros_message;
