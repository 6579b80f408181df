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
        self.statics
            .retain(|s| s.child_frame_id != t.child_frame_id);
        self.statics.push(t);
    }

    pub fn add_dynamic(&mut self, t: TransformStamped) {
        let stamp = t.header.stamp.to_nanos().unwrap_or(0);
        self.dynamic.push((stamp, t));
    }

    /// A `/tf` link kept with at most `keep` (at least 1) links of its child, the older
    /// stamps dropped first: a live node's buffer stays bounded by `keep` times the frames
    /// in the tree, and a frame's pose is still looked up at its own stamp (the last link
    /// at or before it) while the rover moves.
    pub fn push_dynamic(&mut self, t: TransformStamped, keep: usize) {
        let child = t.child_frame_id.clone();
        self.add_dynamic(t);
        let keep = keep.max(1);
        let mut held = self
            .dynamic
            .iter()
            .filter(|(_, d)| d.child_frame_id == child)
            .count();
        while held > keep {
            let oldest = self
                .dynamic
                .iter()
                .enumerate()
                .filter(|(_, (_, d))| d.child_frame_id == child)
                .min_by_key(|(_, (stamp, _))| *stamp)
                .map(|(i, _)| i);
            match oldest {
                Some(i) => {
                    self.dynamic.remove(i);
                    held -= 1;
                }
                None => break,
            }
        }
    }

    /// Number of links held (static and dynamic).
    pub fn len(&self) -> usize {
        self.statics.len() + self.dynamic.len()
    }

    /// Whether no link is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn link(&self, child: &str, at_ns: u64) -> Option<&TransformStamped> {
        if let Some(s) = self.statics.iter().find(|s| s.child_frame_id == child) {
            return Some(s);
        }
        let mut best: Option<&(u64, TransformStamped)> = None;
        let mut first: Option<&(u64, TransformStamped)> = None;
        for entry in self
            .dynamic
            .iter()
            .filter(|(_, t)| t.child_frame_id == child)
        {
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
        self.lookup_to(frame, BASE_LINK, at_ns)
    }

    /// `frame` -> `target` at `at_ns` (points of `frame` in `target`), walking from `frame`
    /// up its parents until `target`; or a sentence saying which link is missing.
    pub fn lookup_to(
        &self,
        frame: &str,
        target: &str,
        at_ns: u64,
    ) -> Result<RigidTransform, String> {
        let mut total = RigidTransform {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [0.0; 3],
        };
        let mut current = frame.trim_start_matches('/').to_string();
        let mut chain = vec![current.clone()];
        for _ in 0..MAX_CHAIN {
            if current == target {
                return Ok(total);
            }
            let Some(link) = self.link(&current, at_ns) else {
                return Err(format!(
                    "no transform from '{current}' towards {target} in /tf_static or /tf \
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

/// The unit quaternion `[x, y, z, w]` (w >= 0) of a rotation matrix (row-major), by the
/// largest-diagonal branch (Shepperd), so that no branch divides by a small number.
pub fn matrix_to_quaternion(m: &[[f64; 3]; 3]) -> [f64; 4] {
    let trace = m[0][0] + m[1][1] + m[2][2];
    let q = if trace > m[0][0] && trace > m[1][1] && trace > m[2][2] {
        let s = (1.0 + trace).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            s / 4.0,
        ]
    } else if m[0][0] >= m[1][1] && m[0][0] >= m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            s / 4.0,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] >= m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][1] + m[1][0]) / s,
            s / 4.0,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            s / 4.0,
            (m[1][0] - m[0][1]) / s,
        ]
    };
    if q[3] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        q
    }
}

/// A TransformStamped of `child` in `parent` from a rigid transform (child -> parent).
pub fn transform_stamped(
    parent: &str,
    child: &str,
    stamp: crate::messages::builtin_interfaces::Time,
    t: &RigidTransform,
) -> TransformStamped {
    use crate::messages::geometry_msgs::{Quaternion, Transform, Vector3};
    let q = matrix_to_quaternion(&t.rotation);
    TransformStamped {
        header: crate::messages::std_msgs::Header {
            stamp,
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 {
                x: t.translation_m[0],
                y: t.translation_m[1],
                z: t.translation_m[2],
            },
            rotation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    }
}
