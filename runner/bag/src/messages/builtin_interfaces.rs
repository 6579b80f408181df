//! builtin_interfaces: Time.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch (ROS time).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

super::ros_message!(Time, "builtin_interfaces/msg/Time");

const NANOS_PER_SEC: u64 = 1_000_000_000;

impl Time {
    /// The time `ns` nanoseconds after the epoch; `None` past 2038 (where `sec` overflows `i32`).
    pub fn from_nanos(ns: u64) -> Option<Time> {
        let sec = i32::try_from(ns / NANOS_PER_SEC).ok()?;
        Some(Time {
            sec,
            nanosec: (ns % NANOS_PER_SEC) as u32,
        })
    }

    /// Nanoseconds since the epoch; `None` before the epoch or for `nanosec` >= 1e9 (a
    /// malformed stamp).
    pub fn to_nanos(self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        if u64::from(self.nanosec) >= NANOS_PER_SEC {
            return None;
        }
        Some(sec * NANOS_PER_SEC + u64::from(self.nanosec))
    }
}
