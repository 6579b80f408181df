//! The camera optical frame -> `base_link` transform from `/tf_static` and `/tf`.
//!
//! Supported: a chain of parent links from the image's `frame_id` up to `base_link` (each
//! TransformStamped gives `child_frame_id` in `header.frame_id`), any length up to
//! [`MAX_CHAIN`]. Each link comes from `/tf_static` (the last one recorded for that child),
//! else from `/tf` (the last one stamped at or before the frame, else the first one): a
//! rover's camera mount is static, so no interpolation between `/tf` samples is done. Not
//! supported: `base_link` below the camera in the tree (the chain must lead up to it).

use crate::messages::geometry_msgs::TransformStamped;
use regolith_io::pose::{matmul3, quaternion_to_matrix, RigidTransform};

/// Longest parent chain followed (a loop in the tree ends here too).
pub const MAX_CHAIN: usize = 64;

/// The frame grids are written in and the camera is looked up in.
pub const BASE_LINK: &str = "base_link";

/// The transforms recorded in a bag, by child frame.
#[derive(Default, Debug)]
pub struct TfBuffer {
    /// `/tf_static` links, the later one winning.
    statics: Vec<TransformStamped>,
    /// `/tf` links with their stamps in nanoseconds.
    dynamic: Vec<(u64, TransformStamped)>,
}

impl TfBuffer {
    pub fn add_static(&mut self, t: TransformStamped) {
        self.statics.retain(|s| s.child_frame_id != t.child_frame_id);
        self.statics.push(t);
    }

    pub fn add_dynamic(&mut self, t: TransformStamped) {
        let stamp = t.header.stamp.to_nanos().unwrap_or(0);
        self.dynamic.push((stamp, t));
    }

    fn link(&self, child: &str, at_ns: u64) -> Option<&TransformStamped> {
        if let Some(s) = self.statics.iter().find(|s| s.child_frame_id == child) {
            return Some(s);
        }
        let mut best: Option<&(u64, TransformStamped)> = None;
        let mut first: Option<&(u64, TransformStamped)> = None;
        for entry in self.dynamic.iter().filter(|(_, t)| t.child_frame_id == child) {
            if first.is_none_or(|f| entry.0 < f.0) {
                first = Some(entry);
            }
            if entry.0 <= at_ns && best.is_none_or(|b| entry.0 >= b.0) {
                best = Some(entry);
            }
        }
        best.or(first).map(|(_, t)| t)
    }

    /// `frame` -> `base_link` at `at_ns`, or a sentence saying which link is missing.
    pub fn lookup(&self, frame: &str, at_ns: u64) -> Result<RigidTransform, String> {
        let mut total = RigidTransform {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [0.0; 3],
        };
        let mut current = frame.trim_start_matches('/').to_string();
        let mut chain = vec![current.clone()];
        for _ in 0..MAX_CHAIN {
            if current == BASE_LINK {
                return Ok(total);
            }
            let Some(link) = self.link(&current, at_ns) else {
                return Err(format!(
                    "no transform from '{current}' towards {BASE_LINK} in /tf_static or /tf \
                     (chain so far: {})",
                    chain.join(" -> ")
                ));
            };
            let t = &link.transform;
            let q = [t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w];
            let r = quaternion_to_matrix(q).ok_or_else(|| {
                format!(
                    "transform '{}' -> '{}' has a zero or non-finite quaternion",
                    current, link.header.frame_id
                )
            })?;
            let tr = [t.translation.x, t.translation.y, t.translation.z];
            if tr.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "transform '{}' -> '{}' has a non-finite translation",
                    current, link.header.frame_id
                ));
            }
            let step = RigidTransform {
                rotation: r,
                translation_m: tr,
            };
            total = RigidTransform {
                rotation: matmul3(&r, &total.rotation),
                translation_m: step.apply(total.translation_m),
            };
            current = link.header.frame_id.trim_start_matches('/').to_string();
            chain.push(current.clone());
        }
        Err(format!(
            "transform chain from '{frame}' longer than {MAX_CHAIN} links (a loop?): {}",
            chain.join(" -> ")
        ))
    }
}
