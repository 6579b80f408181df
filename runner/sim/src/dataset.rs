//! The synthetic training set (paper Section 3.2): `regolith dataset --count 670 --seed S --out DIR`.
//!
//! # Frames, scenes and seeds
//!
//! Frame `i` belongs to scene `i / frames_per_scene` (default 5 frames per scene, so world
//! generation is amortised over five rover poses) and is pose `i % frames_per_scene` of it.
//! [`scene_seed`]`(S, scene)` and [`frame_seed`]`(scene_seed, pose)` are `mix64` hashes, so the
//! content of frame `i` depends only on `(S, frames_per_scene, i)` and the options, never on
//! `--count`, the thread count or the completion order. Per scene: a world
//! `WorldParams::varied(scene_seed)` (size [`DatasetOptions::world_size_m`]). Per frame (from the
//! frame seed): the rover pose `World::random_rover_pose(frame_seed)`, the lighting
//! `Lighting::random(frame_seed)`, a mast height and a tilt drawn uniformly from
//! [`DatasetOptions::mast_height_m`] and [`DatasetOptions::tilt_deg`], and the depth-noise seed.
//!
//! # Per frame (see [`render_working`])
//!
//! Rendered at `size x size` (default 1024, as the paper), then reduced by the integer factor
//! `k = size / working` (default 4 -> 256 x 256): RGB with `regolith_core::downscale::downscale_rgb`,
//! depth with `downscale_depth` and [`DepthRule::DEFAULT`], semantic labels with
//! [`downscale_labels_majority`]. The roughness ground truth is computed at render resolution
//! (`sim::roughness::roughness_from_depth` on the full-resolution depth and intrinsics, by the
//! method of [`DatasetOptions::roughness`]: the footprint method by default, the paper's patch
//! method on request) and then majority-downscaled, as the issue asks. Label consistency at working resolution:
//!
//! * where the working depth is 0 (no return, or a block whose depths disagree, see `DepthRule`),
//!   semantic and roughness are 255;
//! * where the working depth is valid but the majority label is 255 (a block that is partly sky
//!   or partly without roughness), the label becomes the majority of the block's *labelled*
//!   samples (ties to the smaller id), or stays 255 if there are none; so semantic is 255
//!   **exactly** where depth is 0, and roughness is 255 at least there.
//!
//! Ground-truth slope at working resolution: the working pixel `(u, v)` with depth `d` is
//! back-projected with the working intrinsics (`((u - cx) d / fx, (v - cy) d / fy, d)`), moved to
//! the world with the camera pose, and the slope of the true heightfield there is
//! `World::true_slope_deg_at(x, y)` (degrees); NaN where the depth is 0.
//!
//! # Output layout (`DIR/`)
//!
//! | file | content |
//! |---|---|
//! | `rgb/NNNN.png` | 8-bit RGB, working resolution |
//! | `depth/NNNN.png` | 16-bit grey, planar depth (REP-118) in mm, 0 = no return |
//! | `semantic/NNNN.png` | 8-bit grey, AI4Mars ids 0 soil, 1 bedrock, 2 sand, 3 big rock, 255 none |
//! | `roughness/NNNN.png` | 8-bit grey, 0..3 = LV0..LV3, 255 none |
//! | `slope/NNNN.npy` | f32 `(h, w)`, true slope in degrees, NaN none |
//! | `meta/NNNN.json` | seeds, split, intrinsics (working and render), camera pose in the world, camera_to_base_link, rover pose, mast, sun, lighting, world and roughness parameters |
//! | `meta/NNNN_camera.json` | the camera file of `regolith run --camera` (working resolution) |
//! | `dataset.json` | the options the folder is rendered with (written before any frame) |
//! | `splits.json` | train / val / test frame ids and scenes (split by scene) |
//! | `stats.json` | pixel shares per class and the Weighted Cross Entropy class weights; written last, it lists `splits.json`, the contact sheets and every frame's meta (length, CRC-32) |
//! | `contact_sheet.png` | up to 12 frames: RGB and semantic overlay |
//! | `contact_sheet_roughness.png` | the same frames with the roughness levels as overlay (LV0 yellow, LV1 blue, LV2 green, LV3 red) |
//! | `timing.json` | wall time, frames/s, render and roughness time, rays |
//! | `shard_K_of_N.json` | only while shards are being joined: shard `K`'s scenes and frames, each with its meta's length and CRC-32 |
//!
//! `NNNN` is the frame index, zero-padded to 4 digits. Every file except `timing.json` is
//! byte-identical for the same options (seed, count, sizes, frames per scene...) whatever the
//! number of workers; `timing.json` holds the only non-deterministic values (times).
//!
//! # Resume
//!
//! Every file is written atomically, and a frame's `meta/NNNN.json` after its other files,
//! listing them (`written`: path, length, CRC-32). A rerun into a folder whose `dataset.json`
//! equals the options keeps each frame whose meta exists and whose listed files all have their
//! listed length and CRC-32, renders the others, and writes the contact sheets, `timing.json`,
//! `splits.json` and `stats.json` again; the result is byte-identical to an uninterrupted run's.
//! Other options (or dataset files without `dataset.json`) are refused unless `force`, which
//! clears the dataset's own files first (`stats.json` and `splits.json` before anything else).
//!
//! # Shards
//!
//! [`Part::Shard`] (`--shard K/N`, `1 <= K <= N <= scenes`) renders the scenes
//! `[(K-1) S / N, K S / N)` of the `S` scenes: contiguous ranges, so each shard generates each
//! of its worlds once, holds one run of frame indices, and the shards' sizes differ by at most
//! one scene (round-robin would balance no better, as scenes cost about the same). A frame's
//! bytes depend only on its scene's world and its own seeds (and the split, computed from the
//! whole `--count`), so they equal the whole run's. A shard writes `dataset.json`, its frames
//! and, last, `shard_K_of_N.json`; no contact sheet, `timing.json`, `splits.json` or
//! `stats.json`, which need the whole set. Shards may share one folder (a batch engine's shared
//! file system): each writes only its own frames, atomically, and leaves the other shards'
//! manifests and temporary files alone; shards starting together each find either no
//! `dataset.json` (and write the same bytes, by atomic rename) or an equal one (and resume).
//! `--force` clears the whole folder, so it is not for a folder other shards are writing.
//!
//! [`merge_dataset`] (`--merge [SHARD_DIR...]`, with the options of the shards) checks that
//! every folder's `dataset.json` equals the options, that the shard manifests found are shards
//! `1..=N` of one `N`, each exactly once and listing the frames of its scenes (so they are
//! disjoint and cover the set), and that each frame's meta has the length and CRC-32 its
//! manifest lists and verifies (as on resume); copies the frames of other folders into `--out`
//! (meta last), then runs [`Part::Finalise`]: the contact sheets, `timing.json`, `splits.json`
//! and `stats.json` from the frames read back, as a resumed whole run writes them, and removes
//! the shard manifests. The merged folder is byte-identical to a whole run's but for
//! `timing.json`.
//!
//! # Splits
//!
//! Scenes (not frames) are shuffled with a seeded Fisher-Yates shuffle and cut 70 / 15 / 15
//! ([`DatasetOptions::split_fractions`]; with 3 scenes or more, val and test get at least one), so
//! no scene appears in two splits.
//!
//! # Class weights
//!
//! `stats.json` counts labelled pixels (not 255) per class, over every split and overall. The
//! Weighted Cross Entropy weights are computed on the **train** split as the paper describes
//! ("proportional to the inverse of the classes' percentages"): `w_c = (1 / p_c) / mean_{c'
//! present}(1 / p_c')` with `p_c` the share of class `c` among the labelled train pixels, so the
//! weights average 1 over the classes present; a class absent from the train split gets weight 0.
//! (If the train split has no labelled pixel at all, the overall shares are used.)

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde_json::{json, Value};

use super::camera::SimCamera;
use super::light::Lighting;
use super::noise::{mix64, SplitMix64};
use super::render::{contact_sheet, downscale_labels_majority, render, RenderOptions, RenderStats};
use super::roughness::{roughness_from_depth, Intrinsics as RoughIntrinsics, RoughnessParams};
use super::terrain::{World, WorldParams, SEM_NONE};
use regolith_core::downscale::{downscale_depth, downscale_rgb, DepthRule};
use regolith_io::camera_file::{write_camera_file, CameraFile};
use regolith_io::npy::write_npy;
use regolith_io::out_dir::{self, OutputSet};
pub use regolith_io::png_io::write_gray8_png;
use regolith_io::png_io::{write_gray16_png, write_rgb_png};
use regolith_io::pose::{HostCamera, RigidTransform};
use regolith_io::FileError;

/// Roughness label for "none" (no return, or no plane fit).
pub const ROUGH_NONE: u8 = 255;

/// Names of the AI4Mars semantic ids 0..3.
pub const SEMANTIC_NAMES: [&str; 4] = ["soil", "bedrock", "sand", "big_rock"];
/// Names of the roughness levels 0..3.
pub const ROUGHNESS_NAMES: [&str; 4] = ["LV0", "LV1", "LV2", "LV3"];
/// Split names, in [`Split`] order.
pub const SPLIT_NAMES: [&str; 3] = ["train", "val", "test"];

/// Most frames in a set: frame files are named with four digits.
pub const MAX_FRAMES: usize = 10_000;
/// Largest render side, pixels (per worker, the renderer holds a few dozen bytes per pixel).
pub const MAX_RENDER_SIZE: usize = 8192;
/// Allowed world side, metres: the terrain grid is `(side / 0.02 + 1)^2` nodes of about 19 bytes
/// each, one world alive per worker.
pub const WORLD_SIZE_RANGE_M: [f64; 2] = [4.0, 100.0];
/// Allowed footprint of the roughness footprint method, metres.
pub const FOOTPRINT_RANGE_M: [f64; 2] = [0.05, 2.0];
/// Largest depth noise: 1 m of standard deviation at 1 m already hides every surface.
pub const MAX_DEPTH_NOISE_PER_M2: f64 = 1.0;

/// Allowed camera tilts below the horizon, degrees: from level to looking down steeply
/// enough to see the ground beside the wheels (a mast camera's near-field look).
pub const TILT_RANGE_DEG: [f64; 2] = [0.0, 80.0];

/// Options of a dataset run. [`DatasetOptions::default`] is the paper's set.
#[derive(Clone, Debug)]
pub struct DatasetOptions {
    /// Number of frames (default 670, the paper's set size).
    pub count: usize,
    /// Dataset seed `S` (default 1).
    pub seed: u64,
    /// Render resolution, square (default 1024).
    pub render_size: usize,
    /// Working (output) resolution, square; must divide `render_size` with a factor 1..=16
    /// (default 256).
    pub working_size: usize,
    /// Frames (rover poses) per generated world (default 5).
    pub frames_per_scene: usize,
    /// Side of each world, metres (default 40, the generator's default).
    pub world_size_m: f64,
    /// Horizontal field of view of the camera, degrees (default 45, a navigation camera).
    pub hfov_deg: f64,
    /// Range of the mast height (optical centre above `base_link`), metres (default 1.5..2.0).
    pub mast_height_m: [f64; 2],
    /// Range of the downward camera tilt, degrees (default 20..35).
    pub tilt_deg: [f64; 2],
    /// Stereo-like depth noise of the renderer (`RenderOptions::depth_noise_per_m2`, default 0:
    /// the paper's simulator depth is exact, and the roughness labels come from it).
    pub depth_noise_per_m2: f64,
    /// Range beyond which there is no return, metres (default 40).
    pub max_range_m: f64,
    /// Roughness ground-truth parameters (default `RoughnessParams::default()`).
    pub roughness: RoughnessParams,
    /// Train / val / test fractions of the scenes (default 0.70 / 0.15 / 0.15).
    pub split_fractions: [f64; 3],
    /// Frames on the contact sheet (default 12, spread evenly over the set).
    pub contact_sheet_frames: usize,
}

impl Default for DatasetOptions {
    fn default() -> Self {
        DatasetOptions {
            count: 670,
            seed: 1,
            render_size: 1024,
            working_size: 256,
            frames_per_scene: 5,
            world_size_m: 40.0,
            hfov_deg: 45.0,
            mast_height_m: [1.5, 2.0],
            tilt_deg: [20.0, 35.0],
            depth_noise_per_m2: 0.0,
            max_range_m: 40.0,
            roughness: RoughnessParams::default(),
            split_fractions: [0.70, 0.15, 0.15],
            contact_sheet_frames: 12,
        }
    }
}

impl DatasetOptions {
    /// The integer downscale factor `render_size / working_size`.
    pub fn factor(&self) -> usize {
        self.render_size / self.working_size.max(1)
    }

    /// Number of scenes (the last one may have fewer frames).
    pub fn scenes(&self) -> usize {
        self.count.div_ceil(self.frames_per_scene.max(1))
    }

    /// Checks the options; the error names the offending one, its value and the allowed range.
    /// Nothing is created before this passes.
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=MAX_FRAMES).contains(&self.count) {
            return Err(format!(
                "--count {}: allowed 1..={MAX_FRAMES} (frame files are named 0000..{})",
                self.count,
                MAX_FRAMES - 1
            ));
        }
        if !(1..=MAX_FRAMES).contains(&self.frames_per_scene) {
            return Err(format!(
                "--frames-per-scene {}: allowed 1..={MAX_FRAMES}",
                self.frames_per_scene
            ));
        }
        if !(1..=MAX_RENDER_SIZE).contains(&self.render_size) {
            return Err(format!(
                "--size {}: allowed 1..={MAX_RENDER_SIZE} pixels",
                self.render_size
            ));
        }
        if self.working_size == 0
            || !self.render_size.is_multiple_of(self.working_size)
            || !(1..=regolith_core::downscale::MAX_FACTOR).contains(&self.factor())
        {
            return Err(format!(
                "--working {} must divide --size {} with a factor 1..={}",
                self.working_size,
                self.render_size,
                regolith_core::downscale::MAX_FACTOR
            ));
        }
        let [lo, hi] = WORLD_SIZE_RANGE_M;
        if !(self.world_size_m.is_finite() && (lo..=hi).contains(&self.world_size_m)) {
            return Err(format!(
                "--world-size-m {:?}: allowed {lo}..={hi} m (a world holds about 19 bytes per 2 cm terrain node per worker: 480 MB at {hi} m)",
                self.world_size_m
            ));
        }
        let d = self.depth_noise_per_m2;
        if !(d.is_finite() && (0.0..=MAX_DEPTH_NOISE_PER_M2).contains(&d)) {
            return Err(format!(
                "--depth-noise-per-m2 {d:?}: allowed 0..={MAX_DEPTH_NOISE_PER_M2} (standard deviation per metre of depth squared)"
            ));
        }
        let fr = self.split_fractions;
        if fr.iter().any(|f| !(f.is_finite() && *f >= 0.0))
            || (fr.iter().sum::<f64>() - 1.0).abs() > 1e-9
        {
            return Err("split fractions must be >= 0 and sum to 1".into());
        }
        let [lo, hi] = FOOTPRINT_RANGE_M;
        let f = self.roughness.footprint_m;
        if !(f.is_finite() && (lo..=hi).contains(&f)) {
            return Err(format!(
                "--roughness-footprint-m {f:?}: allowed {lo}..={hi} m (about a wheel: 0.3-0.5 m)"
            ));
        }
        if !(self.hfov_deg > 1.0 && self.hfov_deg < 170.0) {
            return Err("hfov must be between 1 and 170 deg".into());
        }
        let [lo, hi] = self.tilt_deg;
        let [tmin, tmax] = TILT_RANGE_DEG;
        if !(lo.is_finite() && hi.is_finite() && tmin <= lo && lo <= hi && hi <= tmax) {
            return Err(format!(
                "--tilt {lo:?}:{hi:?}: allowed {tmin} <= LO <= HI <= {tmax} degrees below the horizon"
            ));
        }
        Ok(())
    }
}

/// Seed of scene `scene` of the dataset with seed `seed`.
pub fn scene_seed(seed: u64, scene: usize) -> u64 {
    mix64(mix64(seed ^ 0x0DA7_A5E7_5CE7) ^ (scene as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Seed of pose `pose` in the scene with seed `scene_seed`.
pub fn frame_seed(scene_seed: u64, pose: usize) -> u64 {
    mix64(scene_seed ^ mix64(0xF4A3_E000_0000 + pose as u64))
}

/// The world of a scene: `WorldParams::varied(scene_seed)` with side `world_size_m`.
pub fn scene_world_params(scene_seed: u64, world_size_m: f64) -> WorldParams {
    WorldParams {
        size_m: world_size_m,
        ..WorldParams::varied(scene_seed)
    }
}

/// Which split a scene (and its frames) belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    /// `"train"`, `"val"` or `"test"`.
    pub fn name(self) -> &'static str {
        SPLIT_NAMES[self as usize]
    }
}

/// Identity of one frame of the set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameSpec {
    /// Frame index (the `NNNN` of the file names).
    pub index: usize,
    /// Scene index.
    pub scene: usize,
    /// Pose index within the scene.
    pub pose_in_scene: usize,
    pub scene_seed: u64,
    pub frame_seed: u64,
}

/// The spec of frame `index` for dataset seed `seed` with `frames_per_scene` frames per scene.
pub fn frame_spec(seed: u64, frames_per_scene: usize, index: usize) -> FrameSpec {
    let fps = frames_per_scene.max(1);
    let scene = index / fps;
    let pose = index % fps;
    let ss = scene_seed(seed, scene);
    FrameSpec {
        index,
        scene,
        pose_in_scene: pose,
        scene_seed: ss,
        frame_seed: frame_seed(ss, pose),
    }
}

/// The split of each of `n_scenes` scenes (see the module docs): seeded shuffle, then the first
/// `round(n * train)` train, the next `round(n * val)` val, the rest test; with `n >= 3`, val and
/// test get at least one scene and train keeps at least one.
pub fn split_scenes(n_scenes: usize, seed: u64, fractions: [f64; 3]) -> Vec<Split> {
    let mut order: Vec<usize> = (0..n_scenes).collect();
    let mut r = SplitMix64::new(mix64(seed ^ 0x5B11_7500_0D5E));
    for i in (1..n_scenes).rev() {
        let j = r.below(i as u64 + 1) as usize;
        order.swap(i, j);
    }
    let n = n_scenes as f64;
    let mut n_val = (n * fractions[1]).round() as usize;
    let mut n_test = (n * fractions[2]).round() as usize;
    if n_scenes >= 3 {
        n_val = n_val.max(1);
        n_test = n_test.max(1);
    }
    while n_val + n_test >= n_scenes && n_scenes > 0 && (n_val + n_test) > 0 {
        // Keep at least one train scene.
        if n_test >= n_val && n_test > 0 {
            n_test -= 1;
        } else {
            n_val -= 1;
        }
    }
    let n_train = n_scenes - n_val - n_test;
    let mut out = vec![Split::Train; n_scenes];
    for (rank, &s) in order.iter().enumerate() {
        out[s] = if rank < n_train {
            Split::Train
        } else if rank < n_train + n_val {
            Split::Val
        } else {
            Split::Test
        };
    }
    out
}

/// Camera, lighting and render options of one frame of a scene.
#[derive(Clone, Debug)]
pub struct FrameSetup {
    /// Camera at render resolution, standing on the world.
    pub camera: SimCamera,
    pub lighting: Lighting,
    pub render: RenderOptions,
}

/// Draws the setup of `spec` in `world` (see the module docs).
pub fn frame_setup(world: &World, spec: &FrameSpec, opts: &DatasetOptions) -> FrameSetup {
    let mut r = SplitMix64::new(mix64(spec.frame_seed ^ 0xCA4E_0A57));
    let mast = r.range(opts.mast_height_m[0], opts.mast_height_m[1]);
    let tilt = r.range(opts.tilt_deg[0], opts.tilt_deg[1]);
    let (x, y, yaw) = world.random_rover_pose(spec.frame_seed);
    let n = opts.render_size;
    FrameSetup {
        camera: SimCamera::mast_on(world, n, n, opts.hfov_deg, mast, tilt, x, y, yaw),
        lighting: Lighting::random(spec.frame_seed),
        render: RenderOptions {
            max_range_m: opts.max_range_m,
            shadows: true,
            depth_noise_per_m2: opts.depth_noise_per_m2,
            noise_seed: mix64(spec.frame_seed ^ 0xD0_15E),
            keep_geometry: false,
        },
    }
}

/// Seconds spent in the stages of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameTimes {
    pub render_s: f64,
    pub roughness_s: f64,
    /// Downscale, label fix-ups and slope.
    pub reduce_s: f64,
}

/// One frame at working resolution (all images row-major, top row first).
#[derive(Clone, Debug)]
pub struct WorkingFrame {
    pub width: usize,
    pub height: usize,
    /// Interleaved 8-bit RGB.
    pub rgb: Vec<u8>,
    /// Planar depth, mm, 0 = no return.
    pub depth_mm: Vec<u16>,
    /// AI4Mars ids 0..3, 255 none (exactly where `depth_mm` is 0).
    pub semantic: Vec<u8>,
    /// Roughness levels 0..3, 255 none (at least where `depth_mm` is 0).
    pub roughness: Vec<u8>,
    /// True slope, degrees, NaN where `depth_mm` is 0.
    pub slope_deg: Vec<f32>,
    /// The camera at working resolution (same pose as the render camera).
    pub camera: SimCamera,
    /// Rays of the render.
    pub stats: RenderStats,
    pub times: FrameTimes,
}

/// Majority of the labelled (non-255) samples of block `(ox, oy)` of size `k`, ties to the
/// smaller id; 255 if none.
fn labelled_majority(labels: &[u8], w: usize, ox: usize, oy: usize, k: usize) -> u8 {
    let mut counts = [0u32; 256];
    for y in oy * k..(oy + 1) * k {
        for &l in &labels[y * w + ox * k..y * w + (ox + 1) * k] {
            counts[l as usize] += 1;
        }
    }
    let mut best = 255usize;
    let mut best_n = 0;
    for (id, &n) in counts.iter().enumerate().take(255) {
        if n > best_n {
            best = id;
            best_n = n;
        }
    }
    best as u8
}

/// Renders `camera` (render resolution) in `world` and reduces the frame to `working` x `working`
/// pixels with the roughness ground truth and true slope (see the module docs). Fails if
/// `working` does not divide the camera size with a factor 1..=16.
pub fn render_working(
    world: &World,
    camera: &SimCamera,
    lighting: &Lighting,
    options: &RenderOptions,
    working: usize,
    roughness: &RoughnessParams,
) -> Result<WorkingFrame, String> {
    let (w, h) = (camera.width, camera.height);
    if working == 0 || w % working != 0 {
        return Err(format!(
            "working size {working} does not divide the render width {w}"
        ));
    }
    let k = w / working;
    if h % k != 0 || k > regolith_core::downscale::MAX_FACTOR {
        return Err(format!(
            "factor {k} does not fit {w}x{h} (1..=16 dividing both sides)"
        ));
    }
    let t0 = Instant::now();
    let options = RenderOptions {
        keep_geometry: false,
        ..options.clone()
    };
    let full = render(world, camera, lighting, &options);
    let t1 = Instant::now();
    let ri = RoughIntrinsics {
        fx: camera.fx,
        fy: camera.fy,
        cx: camera.cx,
        cy: camera.cy,
    };
    let rough = roughness_from_depth(&full.depth_mm, w, h, &ri, roughness);
    let t2 = Instant::now();

    let (ow, oh) = (w / k, h / k);
    let mut rgb = vec![0u8; ow * oh * 3];
    let mut depth = vec![0u16; ow * oh];
    let err = |e: regolith_core::Error| format!("downscale {w}x{h} by {k}: {e}");
    downscale_rgb(&full.rgb, w, h, k, &mut rgb).map_err(err)?;
    downscale_depth(&full.depth_mm, w, h, k, &DepthRule::DEFAULT, &mut depth).map_err(err)?;
    let mut semantic = downscale_labels_majority(&full.semantic, w, h, k);
    let mut rlevel = downscale_labels_majority(&rough.level, w, h, k);
    let cam = camera.downscaled(k);
    let to_world = cam.camera_to_world();
    let mut slope = vec![f32::NAN; ow * oh];
    for oy in 0..oh {
        for ox in 0..ow {
            let i = oy * ow + ox;
            let d = depth[i];
            if d == 0 {
                semantic[i] = SEM_NONE;
                rlevel[i] = ROUGH_NONE;
                continue;
            }
            if semantic[i] == SEM_NONE {
                semantic[i] = labelled_majority(&full.semantic, w, ox, oy, k);
            }
            if rlevel[i] == ROUGH_NONE {
                rlevel[i] = labelled_majority(&rough.level, w, ox, oy, k);
            }
            let z = d as f64 / 1000.0;
            let p = to_world.apply([
                (ox as f64 - cam.cx) * z / cam.fx,
                (oy as f64 - cam.cy) * z / cam.fy,
                z,
            ]);
            slope[i] = world.true_slope_deg_at(p[0], p[1]) as f32;
        }
    }
    // A valid block whose samples are all sky cannot exist (sky samples have depth 0 and the
    // depth rule needs more than half valid), but keep the invariant explicit.
    for i in 0..ow * oh {
        if semantic[i] == SEM_NONE {
            depth[i] = 0;
            rlevel[i] = ROUGH_NONE;
            slope[i] = f32::NAN;
        }
    }
    let t3 = Instant::now();
    Ok(WorkingFrame {
        width: ow,
        height: oh,
        rgb,
        depth_mm: depth,
        semantic,
        roughness: rlevel,
        slope_deg: slope,
        camera: cam,
        stats: full.stats,
        times: FrameTimes {
            render_s: (t1 - t0).as_secs_f64(),
            roughness_s: (t2 - t1).as_secs_f64(),
            reduce_s: (t3 - t2).as_secs_f64(),
        },
    })
}

/// The `regolith run --camera` file of a working frame: working intrinsics and
/// `camera_to_base_link`, depth in mm.
pub fn camera_file_of(frame: &WorkingFrame) -> CameraFile {
    CameraFile {
        camera: HostCamera {
            width: frame.width,
            height: frame.height,
            ..frame.camera.camera
        },
        depth_scale_mm: 1.0,
    }
}

/// The file stem of frame `index` (`NNNN`).
pub fn frame_name(index: usize) -> String {
    format!("{index:04}")
}

/// Writes the image layers of `frame` as `DIR/{rgb,depth,semantic,roughness}/NAME.png` and
/// `DIR/slope/NAME.npy` (the folders must exist).
pub fn write_frame_images(dir: &Path, name: &str, frame: &WorkingFrame) -> Result<(), String> {
    let (w, h) = (frame.width, frame.height);
    let s = |e: FileError| e.to_string();
    write_rgb_png(
        &dir.join("rgb").join(format!("{name}.png")),
        w,
        h,
        &frame.rgb,
    )
    .map_err(s)?;
    write_gray16_png(
        &dir.join("depth").join(format!("{name}.png")),
        w,
        h,
        &frame.depth_mm,
    )
    .map_err(s)?;
    write_gray8_png(
        &dir.join("semantic").join(format!("{name}.png")),
        w,
        h,
        &frame.semantic,
    )
    .map_err(s)?;
    write_gray8_png(
        &dir.join("roughness").join(format!("{name}.png")),
        w,
        h,
        &frame.roughness,
    )
    .map_err(s)?;
    write_npy(
        &dir.join("slope").join(format!("{name}.npy")),
        &[h, w],
        &frame.slope_deg,
    )
    .map_err(s)?;
    Ok(())
}

fn transform_json(t: &RigidTransform) -> Value {
    json!({ "rotation": t.rotation, "translation_m": t.translation_m })
}

fn world_params_json(p: &WorldParams) -> Value {
    json!({
        "seed": p.seed, "size_m": p.size_m, "cell_m": p.cell_m, "relief_m": p.relief_m,
        "roughness": p.roughness, "crater_count": p.crater_count,
        "small_crater_count": p.small_crater_count, "crater_max_radius_m": p.crater_max_radius_m,
        "crater_max_wall_slope_deg": p.crater_max_wall_slope_deg, "sand_cover": p.sand_cover,
        "dune_amplitude_m": p.dune_amplitude_m, "dune_wavelength_m": p.dune_wavelength_m,
        "ripple_amplitude_m": p.ripple_amplitude_m, "ripple_wavelength_m": p.ripple_wavelength_m,
        "bedrock_cover": p.bedrock_cover, "bedrock_layer_m": p.bedrock_layer_m,
        "rock_density_per_m2": p.rock_density_per_m2,
        "pebble_density_per_m2": p.pebble_density_per_m2,
        "boulder_density_per_m2": p.boulder_density_per_m2,
        "max_rock_diameter_m": p.max_rock_diameter_m, "rock_size_exponent": p.rock_size_exponent,
        "big_rock_height_m": p.big_rock_height_m,
    })
}

fn roughness_params_json(p: &RoughnessParams) -> Value {
    json!({
        "method": p.method.name(), "footprint_m": p.footprint_m, "rms_scale": p.rms_scale,
        "max_radius_px": p.max_radius_px,
        "patch_m": p.patch_m, "min_patch_px": p.min_patch_px, "max_patch_px": p.max_patch_px,
        "min_points": p.min_points, "lv1_lv2_mm": p.lv1_lv2_mm,
        "inlier_refit_mm": p.inlier_refit_mm,
    })
}

/// The `meta/NNNN.json` document of a frame.
pub fn frame_meta(
    spec: &FrameSpec,
    split: Split,
    setup: &FrameSetup,
    frame: &WorkingFrame,
    world: &WorldParams,
    opts: &DatasetOptions,
) -> Value {
    let c = &frame.camera;
    let rc = &setup.camera;
    let l = &setup.lighting;
    let name = frame_name(spec.index);
    json!({
        "frame": spec.index,
        "name": name,
        "split": split.name(),
        "dataset_seed": opts.seed,
        "scene": spec.scene,
        "pose_in_scene": spec.pose_in_scene,
        "scene_seed": spec.scene_seed,
        "frame_seed": spec.frame_seed,
        "width": frame.width,
        "height": frame.height,
        "intrinsics": { "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy,
            "_note": "working resolution; pixel centres at integer coordinates" },
        "render": { "width": rc.width, "height": rc.height, "downscale": rc.width / frame.width,
            "fx": rc.fx, "fy": rc.fy, "cx": rc.cx, "cy": rc.cy,
            "max_range_m": setup.render.max_range_m,
            "depth_noise_per_m2": setup.render.depth_noise_per_m2,
            "primary_rays": frame.stats.primary_rays, "shadow_rays": frame.stats.shadow_rays },
        "camera_to_world": transform_json(&c.camera_to_world()),
        "camera_to_base_link": transform_json(&c.camera_to_base_link()),
        "base_link_to_world": transform_json(&c.base_link_to_world()),
        "rover_pose": { "x_m": c.rover_pose[0], "y_m": c.rover_pose[1], "z_m": c.rover_pose[2],
            "yaw_deg": c.rover_pose[3] },
        "mast": { "height_m": c.mast_height_m, "tilt_deg": c.tilt_deg, "hfov_deg": opts.hfov_deg },
        "sun": { "azimuth_deg": l.sun_azimuth_deg, "elevation_deg": l.sun_elevation_deg,
            "direction_world": l.sun_direction() },
        "lighting": { "sun_azimuth_deg": l.sun_azimuth_deg, "sun_elevation_deg": l.sun_elevation_deg,
            "sun_intensity": l.sun_intensity, "sky_ambient": l.sky_ambient, "haze": l.haze,
            "exposure": l.exposure },
        "world": world_params_json(world),
        "roughness_params": roughness_params_json(&opts.roughness),
        "files": {
            "rgb": format!("rgb/{name}.png"), "depth": format!("depth/{name}.png"),
            "semantic": format!("semantic/{name}.png"), "roughness": format!("roughness/{name}.png"),
            "slope": format!("slope/{name}.npy"), "camera": format!("meta/{name}_camera.json"),
        },
        "conventions": "world z up; optical x right, y down, z forward; p_to = rotation * p_from + translation_m; depth planar mm, 0 = no return",
    })
}

/// Pixel counts per label: classes 0..3 and none (255 or anything else).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClassCounts {
    pub classes: [u64; 4],
    pub none: u64,
}

impl ClassCounts {
    /// Counts the labels of an image.
    pub fn of(labels: &[u8]) -> ClassCounts {
        let mut c = ClassCounts::default();
        for &l in labels {
            if l < 4 {
                c.classes[l as usize] += 1;
            } else {
                c.none += 1;
            }
        }
        c
    }

    fn add(&mut self, o: &ClassCounts) {
        for k in 0..4 {
            self.classes[k] += o.classes[k];
        }
        self.none += o.none;
    }

    /// Labelled pixels.
    pub fn labelled(&self) -> u64 {
        self.classes.iter().sum()
    }

    /// Share of each class among the labelled pixels (all 0 when there are none).
    pub fn shares(&self) -> [f64; 4] {
        let t = self.labelled();
        if t == 0 {
            return [0.0; 4];
        }
        self.classes.map(|c| c as f64 / t as f64)
    }
}

/// Inverse-frequency class weights from shares (see the module docs): `w_c ~ 1 / p_c`,
/// normalised to average 1 over the classes with `p_c > 0`; 0 for absent classes.
pub fn inverse_frequency_weights(shares: &[f64; 4]) -> [f64; 4] {
    let inv: Vec<f64> = shares
        .iter()
        .map(|&p| if p > 0.0 { 1.0 / p } else { 0.0 })
        .collect();
    let present = inv.iter().filter(|&&v| v > 0.0).count();
    if present == 0 {
        return [0.0; 4];
    }
    let mean = inv.iter().sum::<f64>() / present as f64;
    [inv[0] / mean, inv[1] / mean, inv[2] / mean, inv[3] / mean]
}

fn counts_json(c: &ClassCounts, names: &[&str; 4]) -> Value {
    let shares = c.shares();
    let mut pixels = serde_json::Map::new();
    let mut share = serde_json::Map::new();
    for k in 0..4 {
        pixels.insert(names[k].to_string(), json!(c.classes[k]));
        share.insert(names[k].to_string(), json!(shares[k]));
    }
    let all = c.labelled() + c.none;
    json!({
        "labelled_pixels": c.labelled(),
        "none_pixels": c.none,
        "none_share_of_all_pixels": if all > 0 { c.none as f64 / all as f64 } else { 0.0 },
        "pixels": pixels,
        "share": share,
    })
}

/// What one frame contributes to the run's statistics.
#[derive(Clone, Debug)]
pub struct FrameResult {
    pub index: usize,
    pub semantic: ClassCounts,
    pub roughness: ClassCounts,
    pub stats: RenderStats,
    pub times: FrameTimes,
    /// RGB, semantic and roughness of frames chosen for the contact sheet.
    pub thumb: Option<(Vec<u8>, Vec<u8>, Vec<u8>)>,
}

/// Renders frame `spec` of a scene whose world is `world` and writes all its files into `dir`
/// (whose sub-folders must exist); `thumb` keeps its images for the contact sheet.
pub fn produce_frame(
    dir: &Path,
    world: &World,
    spec: &FrameSpec,
    split: Split,
    opts: &DatasetOptions,
    thumb: bool,
) -> Result<FrameResult, String> {
    let setup = frame_setup(world, spec, opts);
    let frame = render_working(
        world,
        &setup.camera,
        &setup.lighting,
        &setup.render,
        opts.working_size,
        &opts.roughness,
    )?;
    let name = frame_name(spec.index);
    write_frame_images(dir, &name, &frame)?;
    write_camera_file(
        &dir.join("meta").join(format!("{name}_camera.json")),
        &camera_file_of(&frame),
    )
    .map_err(|e| e.to_string())?;
    // The meta last, listing the files above: it marks the frame complete.
    let mut meta = frame_meta(spec, split, &setup, &frame, &world.params, opts);
    let written = frame_files(spec.index)
        .iter()
        .map(|f| out_dir::file_entry(dir, f))
        .collect::<Result<Vec<_>, _>>()?;
    meta["written"] = Value::Array(written);
    regolith_io::json::write_json(&dir.join(frame_meta_path(spec.index)), &meta)
        .map_err(|e| e.to_string())?;
    Ok(FrameResult {
        index: spec.index,
        semantic: ClassCounts::of(&frame.semantic),
        roughness: ClassCounts::of(&frame.roughness),
        stats: frame.stats,
        times: frame.times,
        thumb: thumb.then_some((frame.rgb, frame.semantic, frame.roughness)),
    })
}

/// The options record of a dataset folder.
pub const DATASET_RECORD: &str = "dataset.json";
/// The dataset's manifests in the order they are written (`stats.json` last).
pub const DATASET_MANIFESTS: &[&str] = &["splits.json", "stats.json"];
/// The dataset's other top-level files.
pub const DATASET_TOP_FILES: &[&str] = &[
    "contact_sheet.png",
    "contact_sheet_roughness.png",
    "timing.json",
];
/// Per-frame files: (folder, suffix after `NNNN`); the meta, listed last, is written last.
const FRAME_FILES: [(&str, &str); 7] = [
    ("rgb", ".png"),
    ("depth", ".png"),
    ("semantic", ".png"),
    ("roughness", ".png"),
    ("slope", ".npy"),
    ("meta", "_camera.json"),
    ("meta", ".json"),
];

/// The data files of frame `index` (relative paths), as its meta lists them.
pub fn frame_files(index: usize) -> Vec<String> {
    let name = frame_name(index);
    FRAME_FILES[..6]
        .iter()
        .map(|(d, s)| format!("{d}/{name}{s}"))
        .collect()
}

/// `meta/NNNN.json`.
pub fn frame_meta_path(index: usize) -> String {
    format!("meta/{}.json", frame_name(index))
}

/// The frame index of a per-frame file (`rgb/0012.png` -> 12), if `rel` is one.
pub fn frame_file_index(rel: &str) -> Option<usize> {
    let (dir, file) = rel.split_once('/')?;
    FRAME_FILES.iter().find_map(|(d, suffix)| {
        let digits = file.strip_suffix(suffix).filter(|_| *d == dir)?;
        (digits.len() == 4 && digits.bytes().all(|b| b.is_ascii_digit()))
            .then(|| digits.parse().ok())
            .flatten()
    })
}

fn is_frame_meta(rel: &str) -> bool {
    frame_file_index(rel).is_some_and(|i| rel == frame_meta_path(i))
}

fn dataset_owns(rel: &str) -> bool {
    DATASET_TOP_FILES.contains(&rel)
        || frame_file_index(rel).is_some()
        || shard_manifest_shard(rel).is_some()
}

fn is_temp(rel: &str) -> bool {
    rel.rsplit('/')
        .next()
        .is_some_and(|n| n.starts_with(regolith_io::atomic::TEMP_PREFIX))
}

/// The output set of `regolith dataset` for `regolith_io::out_dir`.
pub const DATASET_OUTPUT_SET: OutputSet<'static> = OutputSet {
    tool: "regolith dataset",
    manifests: DATASET_MANIFESTS,
    item_manifest: &is_frame_meta,
    removed_last: &[DATASET_RECORD],
    owns: &dataset_owns,
};

/// The `dataset.json` document: every option that changes a file's content.
pub fn options_json(opts: &DatasetOptions) -> Value {
    json!({
        "count": opts.count,
        "seed": opts.seed,
        "render_size": opts.render_size,
        "working_size": opts.working_size,
        "frames_per_scene": opts.frames_per_scene,
        "world_size_m": opts.world_size_m,
        "hfov_deg": opts.hfov_deg,
        "mast_height_m": opts.mast_height_m,
        "tilt_deg": opts.tilt_deg,
        "depth_noise_per_m2": opts.depth_noise_per_m2,
        "max_range_m": opts.max_range_m,
        "roughness": roughness_params_json(&opts.roughness),
        "split_fractions": opts.split_fractions,
        "contact_sheet_frames": opts.contact_sheet_frames,
    })
}

/// The first differing option between an options record `prev` and `want`, for messages.
fn options_difference(prev: &Value, want: &Value) -> String {
    want.as_object()
        .and_then(|w| w.iter().find(|(k, v)| prev.get(k.as_str()) != Some(v)))
        .map(|(k, v)| {
            format!(
                "{k} {} there, {v} asked",
                prev.get(k.as_str()).unwrap_or(&Value::Null)
            )
        })
        .unwrap_or_else(|| "unreadable options".into())
}

/// Readies `out` for the dataset `opts`; returns whether complete frames there may be kept
/// (see the module docs, Resume and Shards).
fn prepare_out(out: &Path, opts: &DatasetOptions, force: bool, part: Part) -> Result<bool, String> {
    let set = DATASET_OUTPUT_SET;
    let scan = out_dir::check(out, &set, force)?;
    let want = options_json(opts);
    let record = out.join(DATASET_RECORD);
    let prev = record
        .is_file()
        .then(|| regolith_io::json::read_json(&record, 1 << 20).ok())
        .flatten();
    let resume = prev.as_ref() == Some(&want);
    // A shard sharing the folder with others leaves their temporary files (frames being
    // written) and shard manifests alone; its own manifest goes, as its frames are checked again.
    let shared = |r: &str| match part {
        Part::Shard { k, n } => is_temp(r) || shard_manifest_shard(r).is_some_and(|s| s != (k, n)),
        Part::Finalise => shard_manifest_shard(r).is_some(),
        Part::Whole => false,
    };
    if !resume && !force {
        if let Some(p) = &prev {
            return Err(format!(
                "--out {}: holds a dataset made with other options ({}); pass --force to clear it first, or choose another folder",
                out.display(),
                options_difference(p, &want)
            ));
        }
        if let Some(f) = scan.owned.iter().find(|f| !shared(f)) {
            return Err(format!(
                "--out {}: holds dataset files ({f}) but no {DATASET_RECORD}, so their options are unknown; pass --force to clear them first, or choose another folder",
                out.display()
            ));
        }
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    if resume {
        let count = opts.count;
        out_dir::clear(out, &set, &scan, &|r| {
            r == DATASET_RECORD || frame_file_index(r).is_some_and(|i| i < count) || shared(r)
        })?;
    } else {
        let keep_shared = !force;
        out_dir::clear(out, &set, &scan, &|r| keep_shared && shared(r))?;
        // Shards starting together on one folder all write these same bytes, atomically.
        regolith_io::json::write_json(&record, &want).map_err(|e| e.to_string())?;
    }
    Ok(resume)
}

/// The meta of frame `index` if the frame is complete: the meta parses and lists exactly the
/// frame's files, each with its listed length and CRC-32.
pub fn complete_frame_meta(out: &Path, index: usize) -> Option<Value> {
    let meta = regolith_io::json::read_json(&out.join(frame_meta_path(index)), 1 << 20).ok()?;
    let written = meta.get("written")?.as_array()?;
    let paths: Vec<&str> = written.iter().filter_map(|e| e["path"].as_str()).collect();
    if paths != frame_files(index) {
        return None;
    }
    written
        .iter()
        .all(|e| out_dir::verify_entry(out, e).is_ok())
        .then_some(meta)
}

/// The statistics of a complete frame kept from an earlier run, read back from its files.
fn kept_frame(
    out: &Path,
    index: usize,
    meta: &Value,
    opts: &DatasetOptions,
    thumb: bool,
) -> Result<FrameResult, String> {
    let w = opts.working_size;
    let limits = regolith_io::png_io::ReadLimits::expecting(w, w);
    let name = frame_name(index);
    let read = |dir: &str| {
        regolith_io::png_io::read_rgb_png_limited(
            &out.join(dir).join(format!("{name}.png")),
            &limits,
        )
        .map(|i| i.data)
        .map_err(|e| e.to_string())
    };
    // Grey PNGs are read as RGB with the grey value replicated.
    let grey = |dir: &str| read(dir).map(|d| d.chunks_exact(3).map(|p| p[0]).collect::<Vec<u8>>());
    let semantic = grey("semantic")?;
    let roughness = grey("roughness")?;
    let rays = |k: &str| meta["render"][k].as_u64().unwrap_or(0);
    Ok(FrameResult {
        index,
        semantic: ClassCounts::of(&semantic),
        roughness: ClassCounts::of(&roughness),
        stats: RenderStats {
            primary_rays: rays("primary_rays"),
            shadow_rays: rays("shadow_rays"),
            steps: 0,
        },
        times: FrameTimes::default(),
        thumb: if thumb {
            Some((read("rgb")?, semantic, roughness))
        } else {
            None
        },
    })
}

/// Summary of a dataset run (also written to `timing.json`).
#[derive(Clone, Debug, Default)]
pub struct DatasetReport {
    pub frames: usize,
    /// Frames kept from an earlier, interrupted run with the same options.
    pub kept: usize,
    pub scenes: usize,
    pub workers: usize,
    pub wall_s: f64,
    pub frames_per_s: f64,
    /// Sums over frames / scenes (CPU-overlapping when parallel).
    pub world_gen_s: f64,
    pub render_s: f64,
    pub roughness_s: f64,
    pub primary_rays: u64,
    pub shadow_rays: u64,
}

/// Frame indices on the contact sheet: `m = min(contact_sheet_frames, count)` spread evenly.
pub fn contact_sheet_indices(opts: &DatasetOptions) -> Vec<usize> {
    let m = opts.contact_sheet_frames.min(opts.count);
    (0..m).map(|i| i * opts.count / m.max(1)).collect()
}

/// The `splits.json` document.
pub fn splits_json(opts: &DatasetOptions, splits: &[Split]) -> Value {
    let specs: Vec<FrameSpec> = (0..opts.count)
        .map(|i| frame_spec(opts.seed, opts.frames_per_scene, i))
        .collect();
    let mut frames: [Vec<usize>; 3] = Default::default();
    for s in &specs {
        frames[splits[s.scene] as usize].push(s.index);
    }
    let mut scenes: [Vec<usize>; 3] = Default::default();
    for (i, s) in splits.iter().enumerate() {
        scenes[*s as usize].push(i);
    }
    json!({
        "seed": opts.seed,
        "frames": opts.count,
        "scenes": splits.len(),
        "frames_per_scene": opts.frames_per_scene,
        "fractions": { "train": opts.split_fractions[0], "val": opts.split_fractions[1], "test": opts.split_fractions[2] },
        "split_by": "scene: all frames of a scene are in the same split",
        "train": frames[0], "val": frames[1], "test": frames[2],
        "scenes_per_split": { "train": scenes[0], "val": scenes[1], "test": scenes[2] },
        "frame_scene": specs.iter().map(|s| s.scene).collect::<Vec<_>>(),
        "scene_seeds": (0..splits.len()).map(|s| scene_seed(opts.seed, s)).collect::<Vec<_>>(),
    })
}

/// The `stats.json` document from the per-frame results (in index order).
pub fn stats_json(opts: &DatasetOptions, splits: &[Split], results: &[FrameResult]) -> Value {
    let mut sem = [ClassCounts::default(); 4]; // train, val, test, overall
    let mut rough = [ClassCounts::default(); 4];
    for r in results {
        let s = splits[frame_spec(opts.seed, opts.frames_per_scene, r.index).scene] as usize;
        sem[s].add(&r.semantic);
        sem[3].add(&r.semantic);
        rough[s].add(&r.roughness);
        rough[3].add(&r.roughness);
    }
    let weights = |c: &[ClassCounts; 4]| {
        let (src, from) = if c[0].labelled() > 0 {
            (&c[0], "train")
        } else {
            (&c[3], "overall")
        };
        (inverse_frequency_weights(&src.shares()), from)
    };
    let block = |c: &[ClassCounts; 4], names: &[&str; 4]| {
        let (w, from) = weights(c);
        let mut wm = serde_json::Map::new();
        for k in 0..4 {
            wm.insert(names[k].to_string(), json!(w[k]));
        }
        json!({
            "ids": { "0": names[0], "1": names[1], "2": names[2], "3": names[3], "255": "none" },
            "overall": counts_json(&c[3], names),
            "train": counts_json(&c[0], names),
            "val": counts_json(&c[1], names),
            "test": counts_json(&c[2], names),
            "weights": wm,
            "weights_list": w,
            "weights_from": from,
        })
    };
    json!({
        "frames": results.len(),
        "scenes": splits.len(),
        "frames_per_scene": opts.frames_per_scene,
        "seed": opts.seed,
        "render_size": opts.render_size,
        "working_size": opts.working_size,
        "semantic": block(&sem, &SEMANTIC_NAMES),
        "roughness": block(&rough, &ROUGHNESS_NAMES),
        "weighting": "Weighted Cross Entropy weights (paper 2.1.1: proportional to the inverse of the classes' percentages): w_c = (1/p_c) / mean over present classes of (1/p_c'), p_c = share of class c among labelled (non-255) pixels of the train split; weights average 1 over present classes; absent classes get 0. Shares exclude label 255.",
        "timing": "see timing.json (kept out of this file so that it is byte-identical between runs)",
    })
}

/// Generates the whole set into `out` (see the module docs) on the current rayon pool; `progress`
/// shows an indicatif bar on stderr (drawn only when stderr is a terminal). Resumes an
/// interrupted run with the same options; refuses other contents (see [`generate_dataset_into`]).
pub fn generate_dataset(
    out: &Path,
    opts: &DatasetOptions,
    progress: bool,
) -> Result<DatasetReport, String> {
    generate_dataset_into(out, opts, progress, false)
}

/// [`generate_dataset`]; `force` clears the dataset's own files from `out` first, whatever
/// options made them, and writes beside files the dataset did not write.
pub fn generate_dataset_into(
    out: &Path,
    opts: &DatasetOptions,
    progress: bool,
    force: bool,
) -> Result<DatasetReport, String> {
    generate_dataset_part(out, opts, progress, force, Part::Whole)
}

/// Which frames a run renders and what it writes after them (see the module docs, Shards).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// Every frame, then the contact sheets, `timing.json`, `splits.json` and `stats.json`.
    Whole,
    /// Shard `k` of `n` (`1 <= k <= n`): the frames of [`shard_scenes`], then
    /// [`shard_manifest_name`]`(k, n)`.
    Shard { k: usize, n: usize },
    /// No rendering: every frame must already be complete; then what [`Part::Whole`] writes
    /// after its frames, and the shard manifests are removed.
    Finalise,
}

/// Parses `--shard K/N`: two decimal numbers and a slash, nothing else; checks
/// `1 <= K <= N <= scenes` (a shard renders whole scenes).
pub fn parse_shard(text: &str, opts: &DatasetOptions) -> Result<Part, String> {
    let (k, n) = text
        .split_once('/')
        .and_then(|(k, n)| Some((number(k)?, number(n)?)))
        .ok_or_else(|| {
            format!(
                "--shard {text:?}: expected K/N, two whole numbers with 1 <= K <= N (such as 2/8)"
            )
        })?;
    let scenes = opts.scenes();
    if n == 0 || n > scenes {
        return Err(format!(
            "--shard {text}: N must be 1..={scenes}, the number of scenes (--count {} with --frames-per-scene {}): a shard renders whole scenes",
            opts.count, opts.frames_per_scene
        ));
    }
    if k == 0 || k > n {
        return Err(format!("--shard {text}: K must be 1..={n}"));
    }
    Ok(Part::Shard { k, n })
}

/// The scenes of shard `k` of `n`: the contiguous range `[(k-1) S / n, k S / n)` of the `S`
/// scenes (non-empty when `n <= S`).
pub fn shard_scenes(opts: &DatasetOptions, k: usize, n: usize) -> std::ops::Range<usize> {
    let s = opts.scenes();
    let n = n.max(1);
    (k.saturating_sub(1) * s / n)..(k.min(n) * s / n)
}

/// The frames of shard `k` of `n` (the frames of its scenes).
pub fn shard_frames(opts: &DatasetOptions, k: usize, n: usize) -> std::ops::Range<usize> {
    let sc = shard_scenes(opts, k, n);
    let fps = opts.frames_per_scene.max(1);
    (sc.start * fps).min(opts.count)..(sc.end * fps).min(opts.count)
}

/// `shard_K_of_N.json`.
pub fn shard_manifest_name(k: usize, n: usize) -> String {
    format!("shard_{k}_of_{n}.json")
}

/// `(k, n)` if `rel` is a shard manifest's name.
pub fn shard_manifest_shard(rel: &str) -> Option<(usize, usize)> {
    let (k, n) = rel
        .strip_prefix("shard_")?
        .strip_suffix(".json")?
        .split_once("_of_")?;
    Some((number(k)?, number(n)?))
}

/// A decimal number of at most 6 digits without a leading zero ("0" itself is one).
fn number(t: &str) -> Option<usize> {
    let digits = !t.is_empty() && t.len() <= 6 && t.bytes().all(|b| b.is_ascii_digit());
    (digits && (t == "0" || !t.starts_with('0')))
        .then(|| t.parse().ok())
        .flatten()
}

/// [`generate_dataset_into`] for one [`Part`] of the set.
pub fn generate_dataset_part(
    out: &Path,
    opts: &DatasetOptions,
    progress: bool,
    force: bool,
    part: Part,
) -> Result<DatasetReport, String> {
    opts.validate()?;
    if let Part::Shard { k, n } = part {
        if !(1..=n).contains(&k) || n > opts.scenes() {
            return Err(format!(
                "shard {k}/{n}: allowed 1 <= K <= N <= {} scenes",
                opts.scenes()
            ));
        }
    }
    let start = Instant::now();
    let resume = prepare_out(out, opts, force, part)?;
    let scene_range = match part {
        Part::Shard { k, n } => shard_scenes(opts, k, n),
        Part::Whole | Part::Finalise => 0..opts.scenes(),
    };
    let frame_count = (scene_range.end * opts.frames_per_scene).min(opts.count)
        - scene_range.start * opts.frames_per_scene;
    if progress && part != Part::Finalise {
        // After the folder check, so a refusal is the only line printed.
        eprintln!(
            "regolith: rendering {} frames ({} scenes) at {}x{} -> {}x{} into {}",
            frame_count,
            scene_range.len(),
            opts.render_size,
            opts.render_size,
            opts.working_size,
            opts.working_size,
            out.display()
        );
    }
    for sub in ["rgb", "depth", "semantic", "roughness", "slope", "meta"] {
        let d = out.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
    }
    let n_scenes = opts.scenes();
    let splits = split_scenes(n_scenes, opts.seed, opts.split_fractions);
    // A shard keeps no thumbnails: the merge reads the sheet's frames back.
    let sheet = match part {
        Part::Shard { .. } => Vec::new(),
        Part::Whole | Part::Finalise => contact_sheet_indices(opts),
    };
    let bar = regolith_io::progress::frame_bar(progress, frame_count);
    let workers = rayon::current_num_threads();
    let scenes: Vec<usize> = scene_range.clone().collect();
    let mut results: Vec<FrameResult> = Vec::with_capacity(frame_count);
    let mut kept = 0;
    let mut world_gen_s = 0.0;
    // Scenes in batches of `workers` so that at most that many worlds are alive at once.
    for batch in scenes.chunks(workers.max(1)) {
        type SceneResult = Result<(f64, Vec<(bool, FrameResult)>), String>;
        let out_batch: Vec<SceneResult> = batch
            .par_iter()
            .map(|&scene| {
                let first = scene * opts.frames_per_scene;
                let last = (first + opts.frames_per_scene).min(opts.count);
                let kept: Vec<Option<Value>> = (first..last)
                    .map(|i| resume.then(|| complete_frame_meta(out, i)).flatten())
                    .collect();
                if part == Part::Finalise {
                    if let Some(i) = (first..last).find(|i| kept[i - first].is_none()) {
                        return Err(format!(
                            "{}: frame {} is missing or incomplete (its meta does not verify); render its shard again",
                            out.display(),
                            frame_name(i)
                        ));
                    }
                }
                let t = Instant::now();
                // A scene whose frames are all kept needs no world.
                let world = kept.iter().any(Option::is_none).then(|| {
                    World::generate(&scene_world_params(
                        scene_seed(opts.seed, scene),
                        opts.world_size_m,
                    ))
                });
                let gen_s = t.elapsed().as_secs_f64();
                let frames: Result<Vec<(bool, FrameResult)>, String> = (first..last)
                    .into_par_iter()
                    .map(|i| {
                        let spec = frame_spec(opts.seed, opts.frames_per_scene, i);
                        let thumb = sheet.contains(&i);
                        let r = match (&kept[i - first], &world) {
                            (Some(meta), _) => {
                                kept_frame(out, i, meta, opts, thumb).map(|f| (true, f))
                            }
                            (None, Some(world)) => {
                                produce_frame(out, world, &spec, splits[scene], opts, thumb)
                                    .map(|f| (false, f))
                            }
                            (None, None) => Err("internal: a frame to render has no world".into()),
                        };
                        bar.inc(1);
                        r
                    })
                    .collect();
                frames.map(|f| (gen_s, f))
            })
            .collect();
        for r in out_batch {
            let (g, f) = r?;
            world_gen_s += g;
            kept += f.iter().filter(|(k, _)| *k).count();
            results.extend(f.into_iter().map(|(_, f)| f));
        }
    }
    bar.finish_and_clear();
    results.sort_by_key(|r| r.index);
    let sums = |results: &[FrameResult], wall_s: f64| DatasetReport {
        frames: results.len(),
        kept,
        scenes: scene_range.len(),
        workers,
        wall_s,
        frames_per_s: results.len() as f64 / wall_s,
        world_gen_s,
        render_s: results.iter().map(|r| r.times.render_s).sum(),
        roughness_s: results.iter().map(|r| r.times.roughness_s).sum(),
        primary_rays: results.iter().map(|r| r.stats.primary_rays).sum(),
        shadow_rays: results.iter().map(|r| r.stats.shadow_rays).sum(),
    };
    if let Part::Shard { k, n } = part {
        let frames = results
            .iter()
            .map(|r| {
                Ok(json!({
                    "frame": r.index,
                    "meta": out_dir::file_entry(out, &frame_meta_path(r.index))?,
                }))
            })
            .collect::<Result<Vec<_>, String>>()?;
        let manifest = json!({
            "shard": k,
            "shards": n,
            "scenes": [scene_range.start, scene_range.end],
            "frames": frames,
            "dataset": options_json(opts),
            "_note": "frames of scenes [start, end) of this shard; `regolith dataset --merge` checks and joins the shards",
        });
        regolith_io::json::write_json(&out.join(shard_manifest_name(k, n)), &manifest)
            .map_err(|e| e.to_string())?;
        return Ok(sums(&results, start.elapsed().as_secs_f64()));
    }

    let write_json = |name: &str, v: &Value| -> Result<(), String> {
        regolith_io::json::write_json(&out.join(name), v).map_err(|e| e.to_string())
    };

    let thumbs: Vec<&FrameResult> = results.iter().filter(|r| r.thumb.is_some()).collect();
    let (w, h) = (opts.working_size, opts.working_size);
    let cols = 4;
    let sem_tiles: Vec<(&[u8], &[u8], usize, usize)> = thumbs
        .iter()
        .map(|r| {
            let t = r.thumb.as_ref().expect("filtered");
            (t.0.as_slice(), t.1.as_slice(), w, h)
        })
        .collect();
    contact_sheet(&sem_tiles, cols)
        .save_png(&out.join("contact_sheet.png"))
        .map_err(|e| e.to_string())?;
    let rough_tiles: Vec<(&[u8], &[u8], usize, usize)> = thumbs
        .iter()
        .map(|r| {
            let t = r.thumb.as_ref().expect("filtered");
            (t.0.as_slice(), t.2.as_slice(), w, h)
        })
        .collect();
    contact_sheet(&rough_tiles, cols)
        .save_png(&out.join("contact_sheet_roughness.png"))
        .map_err(|e| e.to_string())?;

    let report = sums(&results, start.elapsed().as_secs_f64());
    write_json(
        "timing.json",
        &json!({
            "frames": report.frames,
            "kept_from_an_earlier_run": report.kept,
            "scenes": report.scenes,
            "workers": report.workers,
            "wall_s": report.wall_s,
            "frames_per_s": report.frames_per_s,
            "world_generation_s_sum": report.world_gen_s,
            "render_s_sum": report.render_s,
            "roughness_s_sum": report.roughness_s,
            "primary_rays": report.primary_rays,
            "shadow_rays": report.shadow_rays,
            "_note": "sums are over frames/scenes that ran in parallel; this is the only file that differs between identical runs",
        }),
    )?;
    // The manifests last, so a folder holding them is complete; stats.json, last of all, lists
    // splits.json, the contact sheets and every frame's meta (which lists the frame's files).
    write_json("splits.json", &splits_json(opts, &splits))?;
    let mut listed: Vec<String> = [
        "splits.json",
        "contact_sheet.png",
        "contact_sheet_roughness.png",
    ]
    .map(String::from)
    .to_vec();
    listed.extend((0..opts.count).map(frame_meta_path));
    let mut stats = stats_json(opts, &splits, &results);
    stats["files"] = Value::Array(
        listed
            .iter()
            .map(|f| out_dir::file_entry(out, f))
            .collect::<Result<Vec<_>, _>>()?,
    );
    write_json("stats.json", &stats)?;
    if part == Part::Finalise {
        // The merged folder holds what a whole run writes; the shard manifests have done their part.
        for (k, n) in shard_manifests_in(out)? {
            out_dir::retire_manifest(&out.join(shard_manifest_name(k, n)))?;
        }
    }
    Ok(report)
}

/// The shard manifests at the top of `dir`, as `(k, n)`, sorted.
fn shard_manifests_in(dir: &Path) -> Result<Vec<(usize, usize)>, String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("{}: cannot list: {e}", dir.display()))?;
    let mut found = Vec::new();
    for e in entries {
        let e = e.map_err(|e| format!("{}: cannot list: {e}", dir.display()))?;
        if let Some(kn) = shard_manifest_shard(&e.file_name().to_string_lossy()) {
            found.push(kn);
        }
        if found.len() > MAX_FRAMES {
            return Err(format!(
                "{}: holds more than {MAX_FRAMES} shard manifests",
                dir.display()
            ));
        }
    }
    found.sort_unstable();
    Ok(found)
}

/// Joins the shards of the set `opts` rendered into the folders `shard_dirs` (or, when it is
/// empty, into `out` itself) into `out`, as a whole run writes it (see the module docs, Shards):
/// checks that every folder was made with `opts` (`dataset.json`), that the shard manifests
/// there are shards 1..=N of one N, each listing the frames of its scenes, and that each frame's
/// meta is the one its manifest lists and verifies; copies the frames into `out` where they are
/// elsewhere; then writes the contact sheets, `timing.json`, `splits.json` and `stats.json`.
pub fn merge_dataset(
    out: &Path,
    shard_dirs: &[std::path::PathBuf],
    opts: &DatasetOptions,
    progress: bool,
    force: bool,
) -> Result<DatasetReport, String> {
    opts.validate()?;
    let want = options_json(opts);
    let dirs: Vec<&Path> = if shard_dirs.is_empty() {
        vec![out]
    } else {
        shard_dirs.iter().map(|d| d.as_path()).collect()
    };
    // shards[k - 1] = the folder holding shard k and its manifest.
    let mut shards: Vec<Option<(&Path, Value)>> = Vec::new();
    let mut total = None;
    for &dir in &dirs {
        let record = dir.join(DATASET_RECORD);
        let prev = regolith_io::json::read_json(&record, 1 << 20)
            .map_err(|e| format!("shard folder {}: {e}", dir.display()))?;
        if prev != want {
            return Err(format!(
                "shard folder {}: made with other options ({})",
                dir.display(),
                options_difference(&prev, &want)
            ));
        }
        let found = shard_manifests_in(dir)?;
        if found.is_empty() {
            return Err(format!(
                "shard folder {}: holds no shard_K_of_N.json (a shard writes it when all its frames are done)",
                dir.display()
            ));
        }
        for (k, n) in found {
            if *total.get_or_insert(n) != n {
                return Err(format!(
                    "shard folder {}: holds {}, but other shards are of {}",
                    dir.display(),
                    shard_manifest_name(k, n),
                    total.unwrap_or(0)
                ));
            }
            if n > opts.scenes() || k > n {
                return Err(format!(
                    "shard folder {}: {} does not fit {} scenes",
                    dir.display(),
                    shard_manifest_name(k, n),
                    opts.scenes()
                ));
            }
            shards.resize_with(n, || None);
            if let Some((other, _)) = &shards[k - 1] {
                return Err(format!(
                    "shard {k}/{n} is in two folders: {} and {}",
                    other.display(),
                    dir.display()
                ));
            }
            let path = dir.join(shard_manifest_name(k, n));
            let manifest = regolith_io::json::read_json(&path, out_dir::MAX_MANIFEST_BYTES)
                .map_err(|e| e.to_string())?;
            shards[k - 1] = Some((dir, manifest));
        }
    }
    let n = total.unwrap_or(0);
    // Which shard holds each frame: disjoint and covering, each frame's meta as listed.
    let mut holder: Vec<Option<&Path>> = vec![None; opts.count];
    for (k0, s) in shards.iter().enumerate() {
        let k = k0 + 1;
        let (dir, manifest) = s.as_ref().ok_or_else(|| {
            format!(
                "shard {k}/{n} is missing: no {} in the folders given",
                shard_manifest_name(k, n)
            )
        })?;
        let bad = |why: &str| format!("{}: {why}", dir.join(shard_manifest_name(k, n)).display());
        if manifest.get("dataset") != Some(&want) {
            return Err(bad("made with other options"));
        }
        let frames = manifest["frames"]
            .as_array()
            .ok_or_else(|| bad("no frames list"))?;
        let listed: Vec<Option<usize>> = frames
            .iter()
            .map(|f| f["frame"].as_u64().map(|i| i as usize))
            .collect();
        let expected: Vec<Option<usize>> = shard_frames(opts, k, n).map(Some).collect();
        if listed != expected {
            return Err(bad("does not list the frames of its scenes"));
        }
        for (f, i) in frames.iter().zip(shard_frames(opts, k, n)) {
            if holder[i].is_some() {
                return Err(bad(&format!("frame {} is in two shards", frame_name(i))));
            }
            let entry = &f["meta"];
            if entry["path"].as_str() != Some(frame_meta_path(i).as_str())
                || out_dir::verify_entry(dir, entry).is_err()
                || complete_frame_meta(dir, i).is_none()
            {
                return Err(bad(&format!(
                    "frame {} is incomplete or changed since the shard finished; render the shard again",
                    frame_name(i)
                )));
            }
            holder[i] = Some(*dir);
        }
    }
    if let Some(i) = holder.iter().position(Option::is_none) {
        return Err(format!("frame {} is in no shard", frame_name(i)));
    }
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let copies: Vec<(usize, &Path)> = holder
        .iter()
        .enumerate()
        .filter_map(|(i, d)| d.filter(|d| !same(d, out)).map(|d| (i, d)))
        .collect();
    if !copies.is_empty() {
        prepare_out(out, opts, force, Part::Finalise)?;
        for sub in ["rgb", "depth", "semantic", "roughness", "slope", "meta"] {
            let d = out.join(sub);
            std::fs::create_dir_all(&d)
                .map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
        }
        // The meta last, as a render writes it, so a kill leaves no meta beside missing files.
        copies.par_iter().try_for_each(|&(i, dir)| {
            frame_files(i)
                .iter()
                .chain([frame_meta_path(i)].iter())
                .try_for_each(|rel| {
                    let from = dir.join(rel);
                    let bytes = std::fs::read(&from)
                        .map_err(|e| format!("{}: cannot read: {e}", from.display()))?;
                    regolith_io::atomic::write_bytes_atomic(&out.join(rel), &bytes)
                        .map_err(|e| e.to_string())
                })
        })?;
    }
    generate_dataset_part(out, opts, progress, false, Part::Finalise)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_files_are_recognised_by_name_and_nothing_else_is() {
        for i in [0, 7, 9999] {
            for f in frame_files(i).iter().chain([frame_meta_path(i)].iter()) {
                assert_eq!(frame_file_index(f), Some(i), "{f}");
                assert!(dataset_owns(f), "{f}");
            }
            assert!(is_frame_meta(&frame_meta_path(i)));
            assert!(!is_frame_meta(&format!(
                "meta/{}_camera.json",
                frame_name(i)
            )));
        }
        for f in [
            "rgb/0001.jpg",
            "rgb/001.png",
            "rgb/00001.png",
            "rgb/00a1.png",
            "depth/0001.npy",
            "slope/0001.png",
            "0001.png",
            "meta/0001_camera.json.bak",
            "x/rgb/0001.png",
            "notes.txt",
        ] {
            assert_eq!(frame_file_index(f), None, "{f}");
            assert!(!dataset_owns(f), "{f}");
        }
        assert!(dataset_owns("contact_sheet.png") && dataset_owns("timing.json"));
    }

    #[test]
    fn shards_partition_the_scenes_into_near_equal_runs() {
        for count in [1, 2, 5, 7, 12, 670] {
            for fps in [1, 2, 5] {
                let opts = DatasetOptions {
                    count,
                    frames_per_scene: fps,
                    ..DatasetOptions::default()
                };
                let s = opts.scenes();
                for n in [1, 2, 3, 7, 16].into_iter().filter(|&n| n <= s) {
                    let mut next = 0;
                    let mut next_frame = 0;
                    for k in 1..=n {
                        let r = shard_scenes(&opts, k, n);
                        assert_eq!(r.start, next, "{count} {fps} {k}/{n}");
                        assert!(r.len() == s / n || r.len() == s / n + 1);
                        next = r.end;
                        let f = shard_frames(&opts, k, n);
                        assert_eq!(f.start, next_frame);
                        assert!(!f.is_empty());
                        next_frame = f.end;
                    }
                    assert_eq!((next, next_frame), (s, count));
                }
            }
        }
    }

    #[test]
    fn shard_values_parse_strictly() {
        let opts = DatasetOptions::default(); // 134 scenes
        assert_eq!(parse_shard("3/16", &opts), Ok(Part::Shard { k: 3, n: 16 }));
        assert_eq!(
            parse_shard("134/134", &opts),
            Ok(Part::Shard { k: 134, n: 134 })
        );
        for bad in [
            "0/3", "4/3", "1/0", "1/135", "a/b", "+1/3", "1/ 3", "01/3", "1/3/", "/", "",
        ] {
            assert!(parse_shard(bad, &opts).is_err(), "{bad:?}");
        }
        for (k, n) in [(1, 1), (3, 16), (10, 10)] {
            assert_eq!(
                shard_manifest_shard(&shard_manifest_name(k, n)),
                Some((k, n))
            );
            assert!(dataset_owns(&shard_manifest_name(k, n)));
        }
        for f in [
            "shard_01_of_3.json",
            "shard_1_of_3.json.bak",
            "rgb/shard_1_of_3.json",
        ] {
            assert_eq!(shard_manifest_shard(f), None, "{f}");
        }
    }

    #[test]
    fn options_record_changes_with_every_content_option() {
        let base = DatasetOptions::default();
        let changed = [
            DatasetOptions {
                count: 3,
                ..base.clone()
            },
            DatasetOptions {
                seed: 2,
                ..base.clone()
            },
            DatasetOptions {
                working_size: 128,
                ..base.clone()
            },
            DatasetOptions {
                frames_per_scene: 4,
                ..base.clone()
            },
            DatasetOptions {
                world_size_m: 20.0,
                ..base.clone()
            },
            DatasetOptions {
                depth_noise_per_m2: 0.01,
                ..base.clone()
            },
            DatasetOptions {
                contact_sheet_frames: 4,
                ..base.clone()
            },
            DatasetOptions {
                roughness: RoughnessParams::patch(),
                ..base.clone()
            },
            DatasetOptions {
                roughness: RoughnessParams {
                    footprint_m: 0.3,
                    ..RoughnessParams::default()
                },
                ..base.clone()
            },
        ];
        for c in &changed {
            assert_ne!(options_json(c), options_json(&base));
        }
    }
}
