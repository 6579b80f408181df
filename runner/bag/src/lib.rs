//! rosbag2 (MCAP) interop without a ROS install.
//!
//! * [`messages`]: the ROS 2 message types (one module per package), CDR through serde;
//! * [`schema`]: their `ros2msg` schema text as rosbag2 writes it;
//! * [`cdr`]: payloads with the CDR encapsulation header;
//! * [`qos`]: the `offered_qos_profiles` channel metadata;
//! * [`read`]: an MCAP bag read under a size limit, topics, decoded messages;
//! * [`image`]: Image -> RGB bytes and depth millimetres;
//! * [`tf`]: the camera -> `base_link` transform from `/tf_static` and `/tf`;
//! * [`sync`]: RGB-depth pairing by approximate time;
//! * [`write`]: a rosbag2-compatible MCAP writer, written atomically;
//! * [`run`]: [`run_bag`], the bag-in, grids-out loop around a caller's frame function;
//! * [`error`]: [`BagError`], one line naming the bag, topic or frame.

#![forbid(unsafe_code)]

pub mod cdr;
pub mod error;
pub mod image;
pub mod messages;
pub mod qos;
pub mod read;
pub mod run;
pub mod schema;
pub mod sync;
pub mod tf;
pub mod write;

pub use error::{BagError, BagErrorKind};
pub use run::{
    frame_camera, occupancy_grid, planar_pose, run_bag, stamp_ns, world_occupancy_grid, BagOptions,
    BagReport, FrameLayers, GridShape, Layer, Overlay, PairedFrame, WorldGrid, WORLD_MAP_TOPIC,
};
