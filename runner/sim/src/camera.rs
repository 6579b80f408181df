//! The simulated mast camera: a pinhole camera with a pose in the world.
//!
//! Conventions (as in `crate::scene`):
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
use regolith_io::pose::{mast_tilt_rotation, matmul3, HostCamera, RigidTransform};

/// Forward offset of the mast camera from the rover centre, metres (as the analytic navcam).
pub const MAST_FORWARD_M: f64 = 0.5;

/// A pinhole camera on a rover with a world pose. The intrinsics and the optical ->
/// `base_link` transform are the host camera ([`HostCamera`], reached through `Deref`:
/// `cam.width`, `cam.fx`, ...); the rest places the rover in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct SimCamera {
    pub camera: HostCamera,
    /// Optical -> world (rotation columns are the optical axes in the world; translation is the
    /// optical centre in the world, metres).
    pub optical_to_world: RigidTransform,
    /// Rover pose `(x, y, z, yaw_deg)` of the `base_link` origin in the world (see module docs).
    pub rover_pose: [f64; 4],
    /// Mast height (optical centre above `base_link` origin), metres.
    pub mast_height_m: f64,
    /// Downward pitch of the optical axis, degrees.
    pub tilt_deg: f64,
}

impl std::ops::Deref for SimCamera {
    type Target = HostCamera;
    fn deref(&self) -> &HostCamera {
        &self.camera
    }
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
        Self::mounted_at_z(
            width,
            height,
            hfov_deg,
            MAST_FORWARD_M,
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
        Self::mounted_on(
            world,
            width,
            height,
            hfov_deg,
            MAST_FORWARD_M,
            mast_height_m,
            tilt_deg,
            x,
            y,
            yaw_deg,
        )
    }

    /// A camera mounted `forward_m` ahead of the rover centre and `height_m` above the
    /// ground on the centre line, pitched down `tilt_deg` (e.g. a body-mounted hazard
    /// camera), the rover standing on `world`. Otherwise as [`SimCamera::mast`].
    #[allow(clippy::too_many_arguments)]
    pub fn mounted_on(
        world: &World,
        width: usize,
        height: usize,
        hfov_deg: f64,
        forward_m: f64,
        height_m: f64,
        tilt_deg: f64,
        x: f64,
        y: f64,
        yaw_deg: f64,
    ) -> SimCamera {
        let z = world.height_at(x, y);
        Self::mounted_at_z(
            width, height, hfov_deg, forward_m, height_m, tilt_deg, x, y, z, yaw_deg,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn mounted_at_z(
        width: usize,
        height: usize,
        hfov_deg: f64,
        forward_m: f64,
        mast_height_m: f64,
        tilt_deg: f64,
        x: f64,
        y: f64,
        z: f64,
        yaw_deg: f64,
    ) -> SimCamera {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        // Camera at `(forward_m, 0, mast_height_m)` in the level `base_link`, pitched down.
        let cb = RigidTransform {
            rotation: mast_tilt_rotation(tilt_deg),
            translation_m: [forward_m, 0.0, mast_height_m],
        };
        let yaw = yaw_deg.to_radians();
        let (s, c) = yaw.sin_cos();
        let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let t = cb.translation_m;
        SimCamera {
            camera: HostCamera {
                width,
                height,
                fx: f,
                fy: f,
                cx: (width as f64 - 1.0) / 2.0,
                cy: (height as f64 - 1.0) / 2.0,
                camera_to_base_link: cb,
            },
            optical_to_world: RigidTransform {
                rotation: matmul3(&rz, &cb.rotation),
                translation_m: [x + c * t[0] - s * t[1], y + s * t[0] + c * t[1], z + t[2]],
            },
            rover_pose: [x, y, z, yaw_deg],
            mast_height_m,
            tilt_deg,
        }
    }

    /// The fixed optical -> `base_link` transform of this camera (see the module docs for the
    /// level-`base_link` rover model): camera at `(MAST_FORWARD_M, 0, mast_height_m)`, optical
    /// axis pitched down by `tilt_deg`.
    pub fn camera_to_base_link(&self) -> RigidTransform {
        self.camera.camera_to_base_link
    }

    /// The optical -> world transform.
    pub fn camera_to_world(&self) -> RigidTransform {
        self.optical_to_world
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
        let r = &self.optical_to_world.rotation;
        [
            r[0][0] * o[0] + r[0][1] * o[1] + r[0][2] * o[2],
            r[1][0] * o[0] + r[1][1] * o[1] + r[1][2] * o[2],
            r[2][0] * o[0] + r[2][1] * o[1] + r[2][2] * o[2],
        ]
    }

    /// Planar depth (optical z) of a world point, metres.
    pub fn planar_depth(&self, p: [f64; 3]) -> f64 {
        let (r, o) = (
            &self.optical_to_world.rotation,
            &self.optical_to_world.translation_m,
        );
        let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2]
    }

    /// The same camera at a resolution reduced by the integer factor `k` (block averaging):
    /// [`HostCamera::downscaled`].
    pub fn downscaled(&self, k: usize) -> SimCamera {
        SimCamera {
            camera: self.camera.downscaled(k),
            ..self.clone()
        }
    }
}
