//! tf2_msgs: TFMessage (the `/tf` and `/tf_static` topics).

use super::geometry_msgs::TransformStamped;
use serde::{Deserialize, Serialize};

/// tf2_msgs/msg/TFMessage.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}

super::ros_message!(TFMessage, "tf2_msgs/msg/TFMessage");
