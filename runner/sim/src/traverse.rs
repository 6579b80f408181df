//! Traverse sequences for closed-loop work: one world, many rover poses.
//!
//! [`render_traverse`] generates the world of a scene seed once (the same world as the dataset
//! scene with that seed: `WorldParams::varied(scene_seed)`, see
//! [`super::dataset::scene_world_params`]) and renders one frame per rover pose `(x, y,
//! yaw_deg)` with [`super::dataset::render_working`]: RGB, depth, semantic and roughness labels
//! and true slope at working resolution, plus the pose and the camera transforms. The rover
//! stands on the terrain at `(x, y)` (`base_link` z = `World::height_at(x, y)`, level, see
//! [`super::camera`]); the camera is the fixed mast of [`TraverseOptions`], so
//! `camera_to_base_link` is the same in every frame and the motion is all in
//! `base_link_to_world`.
//!
//! A closed loop that chooses the next pose from the last frame uses [`traverse_world`] once and
//! then [`render_pose`] per step (world generation takes seconds; a frame well under that).
//! Everything is deterministic: the same seed, poses and options give the same frames.

use super::camera::SimCamera;
use super::dataset::{render_working, scene_world_params, WorkingFrame};
use super::light::Lighting;
use super::render::RenderOptions;
use super::roughness::RoughnessParams;
use super::terrain::World;
use regolith_io::pose::RigidTransform;

/// Camera, light and resolution of a traverse.
#[derive(Clone, Debug)]
pub struct TraverseOptions {
    /// Render resolution, square (default 1024).
    pub render_size: usize,
    /// Working resolution, square, dividing `render_size` (default 256).
    pub working_size: usize,
    /// Horizontal field of view, degrees (default 45).
    pub hfov_deg: f64,
    /// Mast height above `base_link`, metres (default 1.8).
    pub mast_height_m: f64,
    /// Downward tilt, degrees (default 25).
    pub tilt_deg: f64,
    /// Lighting of every frame (default `Lighting::default()`; a traverse keeps the sun fixed).
    pub lighting: Lighting,
    /// Render options (`keep_geometry` is ignored; default `RenderOptions::default()`).
    pub render: RenderOptions,
    /// Roughness ground-truth parameters.
    pub roughness: RoughnessParams,
    /// Side of the world, metres (default 40).
    pub world_size_m: f64,
}

impl Default for TraverseOptions {
    fn default() -> Self {
        TraverseOptions {
            render_size: 1024,
            working_size: 256,
            hfov_deg: 45.0,
            mast_height_m: 1.8,
            tilt_deg: 25.0,
            lighting: Lighting::default(),
            render: RenderOptions::default(),
            roughness: RoughnessParams::default(),
            world_size_m: 40.0,
        }
    }
}

/// One frame of a traverse.
#[derive(Clone, Debug)]
pub struct TraverseFrame {
    /// Position in the pose list.
    pub index: usize,
    /// The requested pose `(x, y, yaw_deg)`.
    pub pose: (f64, f64, f64),
    /// `base_link` in the world `[x, y, z, yaw_deg]` (z on the terrain).
    pub rover_pose: [f64; 4],
    /// Optical frame -> `base_link` (what `regolith run --camera` needs).
    pub camera_to_base_link: RigidTransform,
    /// `base_link` -> world.
    pub base_link_to_world: RigidTransform,
    /// Optical frame -> world.
    pub camera_to_world: RigidTransform,
    /// The images at working resolution (its `camera` has the working intrinsics).
    pub frame: WorkingFrame,
}

/// The world of `scene_seed` (as the dataset scene with that seed).
pub fn traverse_world(scene_seed: u64, options: &TraverseOptions) -> World {
    World::generate(&scene_world_params(scene_seed, options.world_size_m))
}

/// Renders one pose in `world`.
///
/// # Panics
/// If `options.working_size` does not divide `options.render_size` with a factor 1..=16.
pub fn render_pose(
    world: &World,
    index: usize,
    pose: (f64, f64, f64),
    options: &TraverseOptions,
) -> TraverseFrame {
    let n = options.render_size;
    let cam = SimCamera::mast_on(
        world,
        n,
        n,
        options.hfov_deg,
        options.mast_height_m,
        options.tilt_deg,
        pose.0,
        pose.1,
        pose.2,
    );
    render_camera(world, index, pose, &cam, options, options.working_size)
}

/// A body-mounted hazard camera: it sees the ground just ahead of the rover that the mast
/// camera's image starts beyond (1.15 m past the mast at tilt 35), and beside it, where a
/// turn drives. Stereo hazard cameras have a short baseline, so their depth is used only to
/// [`HazcamOptions::max_range_m`].
#[derive(Clone, Debug, PartialEq)]
pub struct HazcamOptions {
    /// Render resolution, square (default 512).
    pub render_size: usize,
    /// Working resolution, square, dividing `render_size` (default 256).
    pub working_size: usize,
    /// Horizontal (= vertical) field of view, degrees (default 90).
    pub hfov_deg: f64,
    /// Mounting ahead of the rover centre, metres (default 0.6: the front of the body).
    pub forward_m: f64,
    /// Height above the ground, metres (default 0.8).
    pub height_m: f64,
    /// Downward tilt, degrees (default 45: the image's lower edge looks straight down, so
    /// the ground is seen from the camera's foot on).
    pub tilt_deg: f64,
    /// Depth beyond this planar range is dropped (no return), metres (default 3).
    pub max_range_m: f64,
}

impl Default for HazcamOptions {
    fn default() -> Self {
        HazcamOptions {
            render_size: 512,
            working_size: 256,
            hfov_deg: 90.0,
            forward_m: 0.6,
            height_m: 0.8,
            tilt_deg: 45.0,
            max_range_m: 3.0,
        }
    }
}

/// Renders the hazard camera `hazcam` at one pose in `world` (light, render and roughness
/// options from `options`). Pixels beyond `hazcam.max_range_m` have depth 0 and no labels.
///
/// # Panics
/// If `hazcam.working_size` does not divide `hazcam.render_size` with a factor 1..=16.
pub fn render_hazcam(
    world: &World,
    index: usize,
    pose: (f64, f64, f64),
    options: &TraverseOptions,
    hazcam: &HazcamOptions,
) -> TraverseFrame {
    let n = hazcam.render_size;
    let cam = SimCamera::mounted_on(
        world,
        n,
        n,
        hazcam.hfov_deg,
        hazcam.forward_m,
        hazcam.height_m,
        hazcam.tilt_deg,
        pose.0,
        pose.1,
        pose.2,
    );
    let mut f = render_camera(world, index, pose, &cam, options, hazcam.working_size);
    let max_mm = (hazcam.max_range_m * 1000.0).round();
    let w = &mut f.frame;
    for i in 0..w.depth_mm.len() {
        if w.depth_mm[i] as f64 > max_mm {
            w.depth_mm[i] = 0;
            w.semantic[i] = 255;
            w.roughness[i] = 255;
            w.slope_deg[i] = f32::NAN;
        }
    }
    f
}

fn render_camera(
    world: &World,
    index: usize,
    pose: (f64, f64, f64),
    cam: &SimCamera,
    options: &TraverseOptions,
    working_size: usize,
) -> TraverseFrame {
    let frame = render_working(
        world,
        cam,
        &options.lighting,
        &options.render,
        working_size,
        &options.roughness,
    )
    .unwrap_or_else(|e| panic!("traverse options: {e}"));
    TraverseFrame {
        index,
        pose,
        rover_pose: cam.rover_pose,
        camera_to_base_link: cam.camera_to_base_link(),
        base_link_to_world: cam.base_link_to_world(),
        camera_to_world: cam.camera_to_world(),
        frame,
    }
}

/// Renders every pose of `poses` in the world of `scene_seed` (generated once), in order.
///
/// # Panics
/// As [`render_pose`].
pub fn render_traverse(
    scene_seed: u64,
    poses: &[(f64, f64, f64)],
    options: &TraverseOptions,
) -> Vec<TraverseFrame> {
    let world = traverse_world(scene_seed, options);
    render_traverse_in(&world, poses, options)
}

/// As [`render_traverse`] in an existing world.
pub fn render_traverse_in(
    world: &World,
    poses: &[(f64, f64, f64)],
    options: &TraverseOptions,
) -> Vec<TraverseFrame> {
    poses
        .iter()
        .enumerate()
        .map(|(i, &p)| render_pose(world, i, p, options))
        .collect()
}
