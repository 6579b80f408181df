//! The one host camera type: pinhole intrinsics for a `width` x `height` image and the
//! camera-optical -> `base_link` transform, in `f64`, with its conversion to the core's
//! fixed-point [`regolith_core::camera::Camera`].
//!
//! Frames (REP-103): `base_link` x forward, y left, z up; camera optical frame x right, y down,
//! z forward. Pixel centres are at integer coordinates; pixel `(u, v)` at planar depth `d` is the
//! optical point `((u - cx) d / fx, (v - cy) d / fy, d)`, and `p_base = R p_optical + t`.

use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use std::fmt;

/// A rigid transform `p_to = rotation * p_from + translation_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidTransform {
    /// Row-major 3x3 rotation.
    pub rotation: [[f64; 3]; 3],
    pub translation_m: [f64; 3],
}

impl RigidTransform {
    /// Applies the transform to a point.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        let t = &self.translation_m;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }
}

/// A pinhole camera and where it sits on the rover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HostCamera {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Optical frame -> `base_link`.
    pub camera_to_base_link: RigidTransform,
}

/// Why a [`HostCamera`] cannot become a core camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseError {
    /// Width or height does not fit the core's `u16` image size.
    ImageSize { width: usize, height: usize },
    /// The core refused the intrinsics.
    Intrinsics(regolith_core::ConfigError),
    /// The core refused the camera-to-`base_link` transform.
    Extrinsics(regolith_core::ConfigError),
}

impl fmt::Display for PoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoseError::ImageSize { width, height } => write!(
                f,
                "image size {width}x{height} is too large: at most {} pixels a side",
                u16::MAX
            ),
            PoseError::Intrinsics(e) => write!(f, "intrinsics rejected by the core: {e}"),
            PoseError::Extrinsics(e) => {
                write!(f, "camera_to_base_link rejected by the core: {e}")
            }
        }
    }
}

impl std::error::Error for PoseError {}

impl HostCamera {
    /// The same camera at a resolution reduced by the integer factor `k >= 1` (block averaging):
    /// `f / k`, `c' = (c - (k - 1) / 2) / k`, `width / k`, `height / k`.
    pub fn downscaled(&self, k: usize) -> HostCamera {
        let k = k.max(1);
        let kf = k as f64;
        let half = (kf - 1.0) / 2.0;
        HostCamera {
            width: self.width / k,
            height: self.height / k,
            fx: self.fx / kf,
            fy: self.fy / kf,
            cx: (self.cx - half) / kf,
            cy: (self.cy - half) / kf,
            camera_to_base_link: self.camera_to_base_link,
        }
    }

    /// The core's fixed-point camera (Q16 intrinsics, Q30 rotation, millimetre translation).
    pub fn to_core(&self) -> Result<Camera, PoseError> {
        let size = PoseError::ImageSize {
            width: self.width,
            height: self.height,
        };
        let w = u16::try_from(self.width).map_err(|_| size)?;
        let h = u16::try_from(self.height).map_err(|_| size)?;
        let intrinsics = Intrinsics::from_f64(w, h, self.fx, self.fy, self.cx, self.cy)
            .map_err(PoseError::Intrinsics)?;
        let t = &self.camera_to_base_link;
        let extrinsics =
            Extrinsics::from_f64(t.rotation, t.translation_m).map_err(PoseError::Extrinsics)?;
        Ok(Camera {
            intrinsics,
            extrinsics,
        })
    }
}

/// The rotation of a camera looking along +x, pitched down by `tilt_deg` degrees: optical z maps
/// to `(cos t, 0, -sin t)`, optical x to `(0, -1, 0)`, optical y to `(-sin t, 0, -cos t)`.
pub fn mast_tilt_rotation(tilt_deg: f64) -> [[f64; 3]; 3] {
    let t = tilt_deg.to_radians();
    let (s, c) = t.sin_cos();
    // Columns are the images of optical x, y, z.
    [[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]]
}

/// The rotation matrix (row-major) of the quaternion `[x, y, z, w]` (scalar last, as ROS),
/// normalised here; `None` if its norm is zero or not finite.
pub fn quaternion_to_matrix(q: [f64; 4]) -> Option<[[f64; 3]; 3]> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !n.is_finite() || n == 0.0 {
        return None;
    }
    let (x, y, z, w) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    Some([
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ])
}

/// `a * b` for row-major 3x3 matrices.
pub fn matmul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}
