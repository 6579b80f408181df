//! The `ros2msg` schema text of each message type, composed as rosbag2 composes it
//! (rosbag2_cpp `LocalMessageDefinitionSource::get_full_text`): the root type's `.msg` file as
//! installed, then for each dependency not yet written, depth first, `"\n"`, a line of 80 `=`,
//! `MSG: pkg/Type`, and that type's `.msg` text. A type's dependencies are the non-primitive
//! field types of its `.msg` in `std::set` (byte-wise sorted) order, a bare `Type` meaning the
//! same package.
//!
//! The `.msg` files under `runner/bag/msg/` are the Jazzy releases of common_interfaces,
//! rcl_interfaces (builtin_interfaces) and geometry2 (tf2_msgs), byte for byte.

use std::collections::{BTreeSet, HashSet};

/// Each known message as (`pkg/Type`, its `.msg` file).
const DEFINITIONS: &[(&str, &str)] = &[
    (
        "builtin_interfaces/Time",
        include_str!("../msg/builtin_interfaces/Time.msg"),
    ),
    (
        "std_msgs/Header",
        include_str!("../msg/std_msgs/Header.msg"),
    ),
    (
        "sensor_msgs/Image",
        include_str!("../msg/sensor_msgs/Image.msg"),
    ),
    (
        "sensor_msgs/CameraInfo",
        include_str!("../msg/sensor_msgs/CameraInfo.msg"),
    ),
    (
        "sensor_msgs/RegionOfInterest",
        include_str!("../msg/sensor_msgs/RegionOfInterest.msg"),
    ),
    (
        "geometry_msgs/Vector3",
        include_str!("../msg/geometry_msgs/Vector3.msg"),
    ),
    (
        "geometry_msgs/Quaternion",
        include_str!("../msg/geometry_msgs/Quaternion.msg"),
    ),
    (
        "geometry_msgs/Transform",
        include_str!("../msg/geometry_msgs/Transform.msg"),
    ),
    (
        "geometry_msgs/TransformStamped",
        include_str!("../msg/geometry_msgs/TransformStamped.msg"),
    ),
    (
        "geometry_msgs/Point",
        include_str!("../msg/geometry_msgs/Point.msg"),
    ),
    (
        "geometry_msgs/Pose",
        include_str!("../msg/geometry_msgs/Pose.msg"),
    ),
    (
        "geometry_msgs/PoseStamped",
        include_str!("../msg/geometry_msgs/PoseStamped.msg"),
    ),
    (
        "tf2_msgs/TFMessage",
        include_str!("../msg/tf2_msgs/TFMessage.msg"),
    ),
    (
        "nav_msgs/OccupancyGrid",
        include_str!("../msg/nav_msgs/OccupancyGrid.msg"),
    ),
    ("nav_msgs/Path", include_str!("../msg/nav_msgs/Path.msg")),
    (
        "nav_msgs/MapMetaData",
        include_str!("../msg/nav_msgs/MapMetaData.msg"),
    ),
];

/// The MCAP schema encoding of these texts.
pub const SCHEMA_ENCODING: &str = "ros2msg";

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string",
];

/// Deepest dependency chain followed (rosbag2 stops at 50 as well).
const MAX_DEPTH: usize = 50;

/// The `(pkg/Type, .msg text)` entry of `pkg/msg/Type` or `pkg/Type`.
fn lookup(name: &str) -> Option<(&'static str, &'static str)> {
    let wanted = match name.split_once("/msg/") {
        Some((pkg, ty)) => format!("{pkg}/{ty}"),
        None => name.to_string(),
    };
    DEFINITIONS.iter().copied().find(|(n, _)| *n == wanted)
}

/// The non-primitive field types of a `.msg` text, as `pkg/Type`: on each line, after leading
/// white space, a type token (`[A-Za-z0-9_/]+`, then an optional `[...]` array suffix) followed
/// by white space. Comment lines start with `#` and so hold no token.
fn dependencies(text: &str, package: &str) -> BTreeSet<String> {
    let mut deps = BTreeSet::new();
    for line in text.split('\n') {
        let line = line.trim_start();
        let end = line
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
            .unwrap_or(line.len());
        if end == 0 {
            continue;
        }
        let (token, rest) = line.split_at(end);
        let rest = match rest.strip_prefix('[') {
            Some(r) => match r.find(']') {
                Some(close) => &r[close + 1..],
                None => continue,
            },
            None => rest,
        };
        if !rest.starts_with(|c: char| c.is_whitespace()) || PRIMITIVES.contains(&token) {
            continue;
        }
        if token.contains('/') {
            deps.insert(token.to_string());
        } else {
            deps.insert(format!("{package}/{token}"));
        }
    }
    deps
}

/// The full `ros2msg` text rosbag2 writes as the schema of `name` (`pkg/msg/Type` or
/// `pkg/Type`), or `None` for a type this crate does not know (or one whose dependencies it
/// does not know).
pub fn full_text(name: &str) -> Option<String> {
    let (root, root_text) = lookup(name)?;
    let mut seen: HashSet<String> = HashSet::new();
    let mut out = String::new();
    // Depth-first with an explicit stack of (text, its package, its remaining dependencies).
    let mut stack: Vec<(&str, std::collections::btree_set::IntoIter<String>)> = Vec::new();
    out.push_str(root_text);
    let root_pkg = root.split('/').next()?;
    stack.push((root, dependencies(root_text, root_pkg).into_iter()));
    while let Some((_, deps)) = stack.last_mut() {
        let Some(dep) = deps.next() else {
            stack.pop();
            continue;
        };
        if !seen.insert(dep.clone()) {
            continue;
        }
        if stack.len() >= MAX_DEPTH {
            return None;
        }
        let (dep_name, dep_text) = lookup(&dep)?;
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push('\n');
        out.push_str("MSG: ");
        out.push_str(&dep);
        out.push('\n');
        out.push_str(dep_text);
        let pkg = dep_name.split('/').next()?;
        stack.push((dep_name, dependencies(dep_text, pkg).into_iter()));
    }
    Some(out)
}
