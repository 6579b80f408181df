//! The `offered_qos_profiles` channel metadata rosbag2 writes: a YAML list of QoS profiles.
//!
//! Written in the integer-enum form of bag metadata version 8 (Humble, Iron), which rosbag2
//! also assumes when reading an MCAP file without a `rosbag2` metadata record, as ours is
//! (rosbag2_storage_mcap `read_metadata`): history 1 = keep last, reliability 1 = reliable,
//! durability 1 = transient local, 2 = volatile, liveliness 1 = automatic; durations of
//! `sec: 9223372036, nsec: 854775807` are "infinite", the rmw default.

/// The durability a topic is recorded with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Late joiners get nothing old (sensor data, grids).
    Volatile,
    /// Late joiners get the last messages (`/tf_static`).
    TransientLocal,
}

/// The YAML of one reliable, keep-last profile of `depth` with the given durability.
pub fn offered_qos_profiles(depth: u32, durability: Durability) -> String {
    let durability = match durability {
        Durability::TransientLocal => 1,
        Durability::Volatile => 2,
    };
    format!(
        "- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  \
         deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    \
         nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    \
         nsec: 854775807\n  avoid_ros_namespace_conventions: false"
    )
}
