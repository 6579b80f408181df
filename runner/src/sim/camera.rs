//! The simulated mast camera: a pinhole camera with a pose in the world.
//!
//! Conventions (as in `regolith_verify::scene`):
//!
//! * world and `base_link`: z up (REP-103); `base_link` x forward, y left;
//! * camera optical frame: x right, y down, z forward along the optical axis;
//! * pixel `(u, v)` has its centre at integer coordinates; its ray in the optical frame is
//!   `((u - cx) / fx, (v - cy) / fy, 1)`, so the ray parameter of a hit is its planar depth;
//! * `p_world = rotation * p_optical + position_m`.
//!
//! # Rover model for `base_link`
//!
//! The rover stands at `(x, y)` with heading `yaw` (counter-clockwise from world +x). Its
//! `base_link` origin is on the terrain surface under the rover centre (`World::height_at(x, y)`),
//! and `base_link` is **level**: the rover's roll and pitch on uneven ground are ignored, so
//! `base_link` differs from the world frame only by the yaw rotation and a translation. The
//! camera sits [`MAST_FORWARD_M`] ahead of the rover centre at the mast height, on the centre
//! line, pitched down by the tilt (no roll, no pan), like the analytic navcam scene.

use super::terrain::World;

/// Forward offset of the mast camera from the rover centre, metres (as the analytic navcam).
pub const MAST_FORWARD_M: f64 = 0.5;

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

/// A pinhole camera with a world pose.
#[derive(Clone, Debug, PartialEq)]
pub struct SimCamera {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Optical -> world rotation (row-major; columns are the optical axes in the world).
    pub rotation: [[f64; 3]; 3],
    /// Optical centre in the world, metres.
    pub position_m: [f64; 3],
    /// Rover pose `(x, y, z, yaw_deg)` of the `base_link` origin in the world (see module docs).
    pub rover_pose: [f64; 4],
    /// Mast height (optical centre above `base_link` origin), metres.
    pub mast_height_m: f64,
    /// Downward pitch of the optical axis, degrees.
    pub tilt_deg: f64,
}

fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

impl SimCamera {
    /// A navigation-style mast camera on a rover whose `base_link` is at ground height 0:
    /// square pixels, principal point at the image centre (`(w - 1) / 2`), horizontal field of
    /// view `hfov_deg`, optical centre `mast_height_m` above the ground and [`MAST_FORWARD_M`]
    /// forward, pitched down `tilt_deg`, rover at `(x, y)` heading `yaw_deg`.
    /// Typical navcam: `mast(1024, 1024, 45.0, 1.8, 25.0, x, y, yaw)`. Use
    /// [`SimCamera::mast_on`] to put the rover on a world's terrain. (libm `tan`, `sin`, `cos`.)
    #[allow(clippy::too_many_arguments)]
    pub fn mast(
        width: usize,
        height: usize,
        hfov_deg: f64,
        mast_height_m: f64,
        tilt_deg: f64,
        x: f64,
        y: f64,
        yaw_deg: f64,
    ) -> SimCamera {
        Self::mast_at_z(
            width,
            height,
            hfov_deg,
            mast_height_m,
            tilt_deg,
            x,
            y,
            0.0,
            yaw_deg,
        )
    }

    /// As [`SimCamera::mast`], with the rover standing on `world` (`base_link` z =
    /// `world.height_at(x, y)`).
    #[allow(clippy::too_many_arguments)]
    pub fn mast_on(
        world: &World,
        width: usize,
        height: usize,
        hfov_deg: f64,
        mast_height_m: f64,
        tilt_deg: f64,
        x: f64,
        y: f64,
        yaw_deg: f64,
    ) -> SimCamera {
        let z = world.height_at(x, y);
        Self::mast_at_z(
            width,
            height,
            hfov_deg,
            mast_height_m,
            tilt_deg,
            x,
            y,
            z,
            yaw_deg,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn mast_at_z(
        width: usize,
        height: usize,
        hfov_deg: f64,
        mast_height_m: f64,
        tilt_deg: f64,
        x: f64,
        y: f64,
        z: f64,
        yaw_deg: f64,
    ) -> SimCamera {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        let mut cam = SimCamera {
            width,
            height,
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            rotation: [[0.0; 3]; 3],
            position_m: [0.0; 3],
            rover_pose: [x, y, z, yaw_deg],
            mast_height_m,
            tilt_deg,
        };
        let cb = cam.camera_to_base_link();
        let yaw = yaw_deg.to_radians();
        let (s, c) = yaw.sin_cos();
        let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        cam.rotation = matmul(&rz, &cb.rotation);
        let t = cb.translation_m;
        cam.position_m = [x + c * t[0] - s * t[1], y + s * t[0] + c * t[1], z + t[2]];
        cam
    }

    /// The fixed optical -> `base_link` transform of this camera (see the module docs for the
    /// level-`base_link` rover model): camera at `(MAST_FORWARD_M, 0, mast_height_m)`, optical
    /// axis pitched down by `tilt_deg`.
    pub fn camera_to_base_link(&self) -> RigidTransform {
        let th = self.tilt_deg.to_radians();
        let (s, c) = th.sin_cos();
        // Columns: x_opt = (0, -1, 0), y_opt = (-s, 0, -c), z_opt = (c, 0, -s).
        RigidTransform {
            rotation: [[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]],
            translation_m: [MAST_FORWARD_M, 0.0, self.mast_height_m],
        }
    }

    /// The optical -> world transform.
    pub fn camera_to_world(&self) -> RigidTransform {
        RigidTransform {
            rotation: self.rotation,
            translation_m: self.position_m,
        }
    }

    /// The `base_link` -> world transform (yaw and translation only; level rover).
    pub fn base_link_to_world(&self) -> RigidTransform {
        let yaw = self.rover_pose[3].to_radians();
        let (s, c) = yaw.sin_cos();
        RigidTransform {
            rotation: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [self.rover_pose[0], self.rover_pose[1], self.rover_pose[2]],
        }
    }

    /// World direction of the (unnormalised, optical z = 1) ray through pixel `(u, v)`.
    #[inline]
    pub fn ray_dir(&self, u: f64, v: f64) -> [f64; 3] {
        let o = [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0];
        let r = &self.rotation;
        [
            r[0][0] * o[0] + r[0][1] * o[1] + r[0][2] * o[2],
            r[1][0] * o[0] + r[1][1] * o[1] + r[1][2] * o[2],
            r[2][0] * o[0] + r[2][1] * o[1] + r[2][2] * o[2],
        ]
    }

    /// Planar depth (optical z) of a world point, metres.
    pub fn planar_depth(&self, p: [f64; 3]) -> f64 {
        let d = [
            p[0] - self.position_m[0],
            p[1] - self.position_m[1],
            p[2] - self.position_m[2],
        ];
        self.rotation[0][2] * d[0] + self.rotation[1][2] * d[1] + self.rotation[2][2] * d[2]
    }

    /// The same camera at a resolution reduced by the integer factor `k` (block averaging), as
    /// `SceneCamera::downscaled`: `f / k`, `c' = (c - (k - 1) / 2) / k`.
    pub fn downscaled(&self, k: usize) -> SimCamera {
        let kf = k as f64;
        let half = (kf - 1.0) / 2.0;
        SimCamera {
            width: self.width / k,
            height: self.height / k,
            fx: self.fx / kf,
            fy: self.fy / kf,
            cx: (self.cx - half) / kf,
            cy: (self.cy - half) / kf,
            ..self.clone()
        }
    }
}
