//! Analytic RGB-D scene with a known true slope per pixel.
//!
//! This is the built-in sample frame of `regolith run` and the input of the golden-vector tests,
//! which must give bit-identical results on x86_64, powerpc (big-endian) and aarch64.
//!
//! # Determinism contract
//!
//! Everything that ends up in [`SceneFrame::depth_mm`], [`SceneFrame::rgb`],
//! [`SceneFrame::feature`] and [`SceneFrame::edge_distance_px`] (and the camera itself) is computed
//! with IEEE-754 correctly-rounded operations only: `+ - * /`, `sqrt`, comparisons,
//! `f64::round`/`floor`/`abs`, `min`/`max` and `as` casts, plus integer arithmetic. No `sin`, `cos`,
//! `tan`, `atan`, `exp`, `powf`, `ln`, `hypot` or `mul_add` appears on that path (those come from
//! the platform libm or may be fused differently), and every expression is written out with an
//! explicit evaluation order (Rust never contracts `a * b + c` into an FMA on its own). Angles are
//! never used as inputs: slopes are given as rational gradients (rise per run), azimuth sectors as
//! rational lateral/forward ratios, the camera pitch through `sqrt(3)/2` and `1/2`.
//!
//! Transcendental functions (`atan2`) are used only for the *truth* outputs
//! [`SceneFrame::true_slope_deg`] and [`feature_true_slope_deg`], which are for reporting and must not
//! be hashed. [`SceneFrame::true_normal`] is computed with `sqrt` and division only, so it is
//! deterministic as well, but it is truth, not sensor data.
//!
//! # Frames and camera model
//!
//! * `base_link` (REP-103): x forward, y left, z up, origin on the ground under the rover.
//! * Camera optical frame: x right, y down, z forward along the optical axis.
//! * `p_base = R * p_optical + t`, with `R` = [`SceneCamera::rotation_f64`] (the Q30-quantized
//!   rotation, so the fixed-point core and this scene agree exactly on the camera) and `t` =
//!   `translation_mm / 1000`.
//! * Pinhole: pixel `(u, v)` has its centre at integer coordinates; its ray in the optical frame is
//!   `((u - cx) / fx, (v - cy) / fy, 1)`.
//! * Depth is REP-118 planar depth: the optical-frame z of the hit point in millimetres, rounded to
//!   nearest (`f64::round`), `0` = no return. Because the ray has optical z = 1, the ray parameter of
//!   the hit *is* the planar depth in metres.
//! * No return: no hit, Euclidean range from the camera centre beyond [`MAX_RANGE_M`], or rounded
//!   depth outside `1..=65535` mm.
//!
//! # Scene (base_link, metres)
//!
//! A union of convex solids, rendered by taking the nearest ray entry over all of them (the camera
//! is outside every solid, so the nearest entry is always on the boundary of the union):
//!
//! * flat ground: the half-space `z <= 0` ([`FEATURE_GROUND`]);
//! * four tilted planar faces ([`SLOPES`]), each the top of a wedge solid rising from the ground,
//!   `0 <= z <= gradient * (x - x_start)`, `x <= x_end`, so the terrain stays a heightfield (no
//!   floating plates): gentle 0.18, moderate 0.47, steep 1.0 and a ramp of gradient 4 (75.96 deg);
//! * a spherical boulder ([`BOULDER`], r = 0.6 m, centre 0.1 m below ground: no overhang, the
//!   outward normal `(p - c) / r` always points up, slope from 0 at the top to 80.4 deg at the rim);
//! * a step ([`STEP`]): a 0.3 m high flat-topped plateau with a vertical front face.
//!
//! The wedges and the plateau are bounded laterally by *vertical planes through the navcam centre*
//! (azimuth sectors with apex [`SECTOR_APEX_M`] = the navcam position), so the navcam sees every side
//! face exactly edge-on: there are no spurious vertical side walls in the image, and each slope
//! feature shows one plane only. Side and back faces carry [`FEATURE_WALL`]; they are invisible from
//! the default navcam (back faces face away from it). From any other camera position they may show.

use crate::rng::{splitmix64, unit_f64};
use regolith_io::pose::{HostCamera, RigidTransform};

/// Q30 fixed point: `2^30` = 1.0.
pub const Q30_ONE: i32 = 1 << 30;

/// Flat ground, `z = 0` (0 deg).
pub const FEATURE_GROUND: u8 = 0;
/// Gentle tilted plane, gradient 0.18 (10.20 deg).
pub const FEATURE_GENTLE_SLOPE: u8 = 1;
/// Moderate tilted plane, gradient 0.47 (25.17 deg).
pub const FEATURE_MODERATE_SLOPE: u8 = 2;
/// Steep tilted plane, gradient 1.0 (45 deg).
pub const FEATURE_STEEP_SLOPE: u8 = 3;
/// Untraversable ramp face rising from the ground, gradient 4.0 (75.96 deg).
pub const FEATURE_RAMP: u8 = 4;
/// Spherical boulder (slope varies over the surface).
pub const FEATURE_BOULDER: u8 = 5;
/// Vertical front face of the step (90 deg).
pub const FEATURE_STEP_FACE: u8 = 6;
/// Flat top of the step (0 deg).
pub const FEATURE_STEP_TOP: u8 = 7;
/// Auxiliary vertical side/back faces of the solids (90 deg); not visible from the navcam.
pub const FEATURE_WALL: u8 = 8;
/// No return.
pub const FEATURE_NONE: u8 = 255;

/// Pixels whose Euclidean range from the camera centre exceeds this give no return.
pub const MAX_RANGE_M: f64 = 40.0;

/// Camera optical-frame origin of [`SceneCamera::navcam`] in base_link, millimetres: 0.5 m forward of
/// the base origin, on the centre line, mast height 1.8 m.
pub const NAVCAM_TRANSLATION_MM: [i32; 3] = [500, 0, 1800];

/// Apex `(x, y)` of the azimuth sectors bounding the solids: the navcam centre (exactly
/// `NAVCAM_TRANSLATION_MM / 1000` in x and y).
pub const SECTOR_APEX_M: [f64; 2] = [0.5, 0.0];

/// A tilted planar face: the top of the wedge solid
/// `0 <= z <= gradient * (x - x_start_m)`, `x <= x_end_m`,
/// `lateral_min * (x - apex_x) <= y - apex_y <= lateral_max * (x - apex_x)`.
/// The face rises along +x (away from the rover) and its outward normal is `(-gradient, 0, 1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlopeWedge {
    pub feature: u8,
    /// Rise per run (dz/dx).
    pub gradient: f64,
    /// Where the face leaves the ground.
    pub x_start_m: f64,
    /// Vertical back face (faces away from the rover).
    pub x_end_m: f64,
    /// Azimuth sector, as lateral/forward ratios (tangents of the azimuth, left positive).
    pub lateral_min: f64,
    pub lateral_max: f64,
}

/// A sphere whose centre lies below the ground; the visible part is the cap above `z = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Boulder {
    pub centre_m: [f64; 3],
    pub radius_m: f64,
}

/// A flat-topped plateau: `0 <= z <= height_m`, `x_front_m <= x <= x_back_m`, within an azimuth sector.
/// Front face `x = x_front_m` is vertical (facing the rover), top `z = height_m` is flat.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plateau {
    pub x_front_m: f64,
    pub x_back_m: f64,
    pub height_m: f64,
    pub lateral_min: f64,
    pub lateral_max: f64,
}

/// The four tilted planar faces, right (negative y) to left.
pub const SLOPES: [SlopeWedge; 4] = [
    SlopeWedge {
        feature: FEATURE_STEEP_SLOPE,
        gradient: 1.0,
        x_start_m: 6.5,
        x_end_m: 8.5,
        lateral_min: -0.62,
        lateral_max: -0.14,
    },
    SlopeWedge {
        feature: FEATURE_RAMP,
        gradient: 4.0,
        x_start_m: 6.0,
        x_end_m: 6.6,
        lateral_min: -0.14,
        lateral_max: 0.1,
    },
    SlopeWedge {
        feature: FEATURE_MODERATE_SLOPE,
        gradient: 0.47,
        x_start_m: 6.5,
        x_end_m: 10.5,
        lateral_min: 0.1,
        lateral_max: 0.36,
    },
    SlopeWedge {
        feature: FEATURE_GENTLE_SLOPE,
        gradient: 0.18,
        x_start_m: 3.5,
        x_end_m: 16.0,
        lateral_min: 0.36,
        lateral_max: 0.9,
    },
];

/// The boulder: radius 0.6 m, centre 0.1 m below ground, 2.3 m ahead and 1.1 m right of the navcam.
pub const BOULDER: Boulder = Boulder {
    centre_m: [2.8, -1.1, -0.1],
    radius_m: 0.6,
};

/// The step: 0.3 m high, front face 2.5 m ahead of the navcam.
pub const STEP: Plateau = Plateau {
    x_front_m: 3.0,
    x_back_m: 5.0,
    height_m: 0.3,
    lateral_min: 0.02,
    lateral_max: 0.42,
};

/// Pinhole camera with its pose in base_link: the host camera ([`HostCamera`], reached through
/// `Deref`: `cam.width`, `cam.fx`, ...) whose `camera_to_base_link` is exactly the quantized pose
/// below, which the scene renders with and hands to the core.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneCamera {
    pub camera: HostCamera,
    /// Rotation of the camera optical frame into base_link, Q30 fixed point (2^30 = 1.0), row-major:
    /// p_base = R * p_optical + t.
    pub rotation_q30: [[i32; 3]; 3],
    /// Camera optical-frame origin in base_link, millimetres.
    pub translation_mm: [i32; 3],
}

impl std::ops::Deref for SceneCamera {
    type Target = HostCamera;
    fn deref(&self) -> &HostCamera {
        &self.camera
    }
}

fn q30_to_f64(q: &[[i32; 3]; 3]) -> [[f64; 3]; 3] {
    let inv = 1.0 / Q30_ONE as f64;
    let mut r = [[0.0; 3]; 3];
    for (ri, qi) in r.iter_mut().zip(q.iter()) {
        for (rij, &qij) in ri.iter_mut().zip(qi.iter()) {
            *rij = qij as f64 * inv;
        }
    }
    r
}

fn mm_to_m(t: &[i32; 3]) -> [f64; 3] {
    [
        t[0] as f64 / 1000.0,
        t[1] as f64 / 1000.0,
        t[2] as f64 / 1000.0,
    ]
}

impl SceneCamera {
    /// The default navigation camera: optical centre at [`NAVCAM_TRANSLATION_MM`] (0.5 m forward,
    /// 1.8 m above the ground), looking forward and pitched down 30 deg (cos = sqrt(3)/2, sin = 1/2,
    /// rounded to Q30), 60 deg horizontal field of view: `fx = fy = (width / 2) * sqrt(3)` (exactly
    /// `(width/2) / tan(30 deg)` without calling `tan`), `cx = (width - 1) / 2`, `cy = (height - 1) / 2`.
    /// With a square image the vertical field of view is 60 deg too, so the top row looks (just
    /// below) the horizon and the bottom row 60 deg down.
    pub fn navcam(width: usize, height: usize) -> SceneCamera {
        let one = Q30_ONE as f64;
        let c = (3.0f64.sqrt() / 2.0 * one).round() as i32; // cos 30 deg
        let s = Q30_ONE / 2; // sin 30 deg, exact
        let q = Q30_ONE;
        // Columns are the optical axes expressed in base_link:
        // x_opt (right) = (0, -1, 0); y_opt (down) = (-s, 0, -c); z_opt (forward) = (c, 0, -s).
        let rotation_q30 = [[0, -s, c], [-q, 0, 0], [0, -c, -s]];
        let f = (width as f64 / 2.0) * 3.0f64.sqrt();
        SceneCamera {
            camera: HostCamera {
                width,
                height,
                fx: f,
                fy: f,
                cx: (width as f64 - 1.0) / 2.0,
                cy: (height as f64 - 1.0) / 2.0,
                camera_to_base_link: RigidTransform {
                    rotation: q30_to_f64(&rotation_q30),
                    translation_m: mm_to_m(&NAVCAM_TRANSLATION_MM),
                },
            },
            rotation_q30,
            translation_mm: NAVCAM_TRANSLATION_MM,
        }
    }

    /// The same camera at a resolution reduced by the integer factor `k` (block averaging):
    /// `fx / k`, `fy / k`, `cx' = (cx - (k - 1) / 2) / k` (same for `cy`), `width / k`, `height / k`.
    /// `navcam(1024, 1024).downscaled(4) == navcam(256, 256)` exactly.
    pub fn downscaled(&self, k: usize) -> SceneCamera {
        assert!(k >= 1, "downscale factor must be >= 1");
        SceneCamera {
            camera: self.camera.downscaled(k),
            rotation_q30: self.rotation_q30,
            translation_mm: self.translation_mm,
        }
    }

    /// Rotation as f64 (entries = q30 / 2^30, exact) — the renderer uses this quantized rotation.
    pub fn rotation_f64(&self) -> [[f64; 3]; 3] {
        q30_to_f64(&self.rotation_q30)
    }

    /// Camera centre in base_link, metres (`translation_mm / 1000`).
    pub fn translation_m(&self) -> [f64; 3] {
        mm_to_m(&self.translation_mm)
    }

    /// Direction (not normalised; optical z = 1) of the ray through pixel centre `(u, v)`, in the
    /// optical frame.
    pub fn ray_optical(&self, u: usize, v: usize) -> [f64; 3] {
        [
            (u as f64 - self.cx) / self.fx,
            (v as f64 - self.cy) / self.fy,
            1.0,
        ]
    }

    /// Back-projects pixel `(u, v)` with planar depth `depth_m` into base_link.
    pub fn back_project(&self, u: usize, v: usize, depth_m: f64) -> [f64; 3] {
        let d = self.ray_optical(u, v);
        let p = [d[0] * depth_m, d[1] * depth_m, depth_m];
        let r = self.rotation_f64();
        let t = self.translation_m();
        let mut out = [0.0; 3];
        for i in 0..3 {
            out[i] = r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i];
        }
        out
    }
}

/// Rendering options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneOptions {
    /// Standard deviation of the depth noise at 1 m planar depth, in millimetres; it grows with
    /// depth^2 (stereo-like): sigma(z) = noise_mm_at_1m * z_m^2. The noise is triangular (difference of
    /// two uniforms) on `[-sqrt(6) sigma, sqrt(6) sigma]`, so its std-dev is exactly sigma. It never
    /// turns a return into a no-return (clamped to 1..=65535 mm). 0 = none.
    pub noise_mm_at_1m: f64,
    /// Seed of the deterministic noise.
    pub seed: u64,
}

impl Default for SceneOptions {
    fn default() -> Self {
        SceneOptions {
            noise_mm_at_1m: 0.0,
            seed: 1,
        }
    }
}

/// One rendered frame with its truth.
#[derive(Clone, Debug)]
pub struct SceneFrame {
    pub camera: SceneCamera,
    /// Planar depth in mm, row-major `width * height`; 0 = no return.
    pub depth_mm: Vec<u16>,
    /// Row-major interleaved RGB, `width * height * 3`.
    pub rgb: Vec<u8>,
    /// Angle in degrees between the true surface normal (oriented up, +z) and +z; NaN where no return.
    /// Truth only (computed with `atan2`): do not hash.
    pub true_slope_deg: Vec<f64>,
    /// Unit true normal in base_link, oriented to +z; `[NaN; 3]` where no return.
    pub true_normal: Vec<[f64; 3]>,
    /// Which scene feature the pixel hit (`FEATURE_*`), [`FEATURE_NONE`] where no return.
    pub feature: Vec<u8>,
    /// Chebyshev distance in pixels to the nearest pixel whose feature differs (no return counts as
    /// a feature of its own), capped at 255. Pixels outside the image do not count.
    pub edge_distance_px: Vec<u16>,
}

/// Human-readable list of features with their true slope.
pub fn feature_names() -> &'static [(u8, &'static str)] {
    &[
        (FEATURE_GROUND, "flat ground (0.00 deg)"),
        (
            FEATURE_GENTLE_SLOPE,
            "gentle plane, gradient 0.18 (10.20 deg)",
        ),
        (
            FEATURE_MODERATE_SLOPE,
            "moderate plane, gradient 0.47 (25.17 deg)",
        ),
        (FEATURE_STEEP_SLOPE, "steep plane, gradient 1.0 (45.00 deg)"),
        (FEATURE_RAMP, "ramp face, gradient 4.0 (75.96 deg)"),
        (
            FEATURE_BOULDER,
            "boulder, sphere r 0.6 m, centre 0.1 m below ground (0 to 80.41 deg)",
        ),
        (
            FEATURE_STEP_FACE,
            "step front face, vertical, 0.3 m high (90.00 deg)",
        ),
        (FEATURE_STEP_TOP, "step top, flat (0.00 deg)"),
        (
            FEATURE_WALL,
            "side/back face, vertical, not visible from the navcam (90.00 deg)",
        ),
        (FEATURE_NONE, "no return"),
    ]
}

/// True slope in degrees of a planar feature (truth only, uses `atan2`); `None` for the boulder
/// (slope varies), [`FEATURE_NONE`] and unknown ids.
pub fn feature_true_slope_deg(feature: u8) -> Option<f64> {
    match feature {
        FEATURE_GROUND | FEATURE_STEP_TOP => Some(0.0),
        FEATURE_STEP_FACE | FEATURE_WALL => Some(90.0),
        f => SLOPES
            .iter()
            .find(|s| s.feature == f)
            .map(|s| s.gradient.atan2(1.0).to_degrees()),
    }
}

/// FNV-1a (64-bit) over the little-endian bytes of a depth image: the content hash of golden tests.
pub fn fnv1a64_depth(depth_mm: &[u16]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &d in depth_mm {
        for b in d.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

// ---------------------------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------------------------

/// Half-space `n . p <= d`.
#[derive(Clone, Copy, Debug)]
struct Face {
    n: [f64; 3],
    d: f64,
    feature: u8,
}

#[derive(Clone, Debug)]
enum Solid {
    /// Intersection of half-spaces.
    Convex(Vec<Face>),
    Sphere {
        c: [f64; 3],
        r2: f64,
        feature: u8,
    },
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn face(n: [f64; 3], point: [f64; 3], feature: u8) -> Face {
    Face {
        n,
        d: dot(n, point),
        feature,
    }
}

/// The two vertical half-spaces bounding `lmin * (x - ax) <= y - ay <= lmax * (x - ax)`. Both planes
/// contain the apex line, so for a camera on it the numerator `d - n . o` is exactly 0.
fn sector_faces(lmin: f64, lmax: f64) -> [Face; 2] {
    let apex = [SECTOR_APEX_M[0], SECTOR_APEX_M[1], 0.0];
    [
        // y - lmax * x <= ... (left boundary)
        face([-lmax, 1.0, 0.0], apex, FEATURE_WALL),
        // lmin * x - y <= ... (right boundary)
        face([lmin, -1.0, 0.0], apex, FEATURE_WALL),
    ]
}

fn build_scene() -> Vec<Solid> {
    let mut solids = Vec::with_capacity(8);
    solids.push(Solid::Convex(vec![face(
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0],
        FEATURE_GROUND,
    )]));
    for s in SLOPES.iter() {
        let [left, right] = sector_faces(s.lateral_min, s.lateral_max);
        // Sector faces first: rays outside the sector leave after two faces.
        solids.push(Solid::Convex(vec![
            left,
            right,
            face([-s.gradient, 0.0, 1.0], [s.x_start_m, 0.0, 0.0], s.feature),
            face([0.0, 0.0, -1.0], [0.0, 0.0, 0.0], FEATURE_WALL),
            face([1.0, 0.0, 0.0], [s.x_end_m, 0.0, 0.0], FEATURE_WALL),
        ]));
    }
    let p = STEP;
    let [left, right] = sector_faces(p.lateral_min, p.lateral_max);
    solids.push(Solid::Convex(vec![
        left,
        right,
        face([-1.0, 0.0, 0.0], [p.x_front_m, 0.0, 0.0], FEATURE_STEP_FACE),
        face([0.0, 0.0, 1.0], [0.0, 0.0, p.height_m], FEATURE_STEP_TOP),
        face([1.0, 0.0, 0.0], [p.x_back_m, 0.0, 0.0], FEATURE_WALL),
        face([0.0, 0.0, -1.0], [0.0, 0.0, 0.0], FEATURE_WALL),
    ]));
    solids.push(Solid::Sphere {
        c: BOULDER.centre_m,
        r2: BOULDER.radius_m * BOULDER.radius_m,
        feature: FEATURE_BOULDER,
    });
    solids
}

#[derive(Clone, Copy)]
struct Hit {
    t: f64,
    solid: usize,
    face: usize,
}

/// Ray entry parameter into a convex solid (`None` if the ray misses it or starts inside it).
/// `nums[i] = faces[i].d - faces[i].n . o` (constant over the frame).
#[inline]
fn enter_convex(faces: &[Face], nums: &[f64], dir: [f64; 3]) -> Option<(f64, usize)> {
    let mut t_enter = f64::NEG_INFINITY;
    let mut t_exit = f64::INFINITY;
    let mut entry = usize::MAX;
    for (i, (f, &num)) in faces.iter().zip(nums.iter()).enumerate() {
        let den = dot(f.n, dir);
        if den < 0.0 {
            let t = num / den;
            if t > t_enter {
                t_enter = t;
                entry = i;
            }
        } else if den > 0.0 {
            let t = num / den;
            if t < t_exit {
                t_exit = t;
            }
        } else if num < 0.0 {
            return None; // parallel and outside
        }
        // t_enter only grows and t_exit only shrinks: an empty interval stays empty.
        if t_exit <= 0.0 || t_enter > t_exit {
            return None;
        }
    }
    if entry == usize::MAX || t_enter <= 0.0 || t_enter > t_exit {
        None
    } else {
        Some((t_enter, entry))
    }
}

/// Ray entry parameter into a sphere.
#[inline]
fn enter_sphere(c: [f64; 3], r2: f64, o: [f64; 3], dir: [f64; 3]) -> Option<f64> {
    let oc = [o[0] - c[0], o[1] - c[1], o[2] - c[2]];
    let a = dot(dir, dir);
    let b = dot(dir, oc);
    let cc = dot(oc, oc) - r2;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t > 0.0 {
        Some(t)
    } else {
        None
    }
}

/// Per-face numerators `d - n . o` for a camera centre `o`, one list per solid (empty for spheres).
fn face_numerators(solids: &[Solid], o: [f64; 3]) -> Vec<Vec<f64>> {
    solids
        .iter()
        .map(|s| match s {
            Solid::Convex(faces) => faces.iter().map(|f| f.d - dot(f.n, o)).collect(),
            Solid::Sphere { .. } => Vec::new(),
        })
        .collect()
}

fn nearest_hit(solids: &[Solid], nums: &[Vec<f64>], o: [f64; 3], dir: [f64; 3]) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    for (si, (s, n)) in solids.iter().zip(nums.iter()).enumerate() {
        let cand = match s {
            Solid::Convex(faces) => enter_convex(faces, n, dir),
            Solid::Sphere { c, r2, .. } => enter_sphere(*c, *r2, o, dir).map(|t| (t, 0)),
        };
        if let Some((t, fi)) = cand {
            let nearer = match best {
                None => true,
                Some(b) => t < b.t,
            };
            if nearer {
                best = Some(Hit {
                    t,
                    solid: si,
                    face: fi,
                });
            }
        }
    }
    best
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let l = dot(v, v).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

// ---------------------------------------------------------------------------------------------
// Hashing, noise, shading
// ---------------------------------------------------------------------------------------------

/// Triangular on (-1, 1): difference of two independent uniforms.
#[inline]
fn triangular(seed: u64, u: usize, v: usize) -> f64 {
    let key = splitmix64(seed) ^ ((v as u64) << 32 | u as u64);
    let h1 = splitmix64(key);
    let h2 = splitmix64(h1);
    unit_f64(h1) - unit_f64(h2)
}

/// Hash of a world position quantized to cells of `1 / cells_per_m` metres, in [0, 1).
#[inline]
fn cell_hash(p: [f64; 3], cells_per_m: f64, salt: u64) -> f64 {
    let mut h = salt;
    for &c in p.iter() {
        let q = (c * cells_per_m).floor() as i64;
        h = splitmix64(h ^ q as u64);
    }
    unit_f64(h)
}

fn albedo(feature: u8) -> [f64; 3] {
    match feature {
        FEATURE_GROUND => [0.76, 0.55, 0.38],
        FEATURE_GENTLE_SLOPE => [0.72, 0.51, 0.35],
        FEATURE_MODERATE_SLOPE => [0.67, 0.46, 0.31],
        FEATURE_STEEP_SLOPE => [0.60, 0.40, 0.27],
        FEATURE_RAMP => [0.47, 0.33, 0.24],
        FEATURE_BOULDER => [0.36, 0.27, 0.22],
        FEATURE_STEP_FACE => [0.52, 0.37, 0.27],
        FEATURE_STEP_TOP => [0.70, 0.53, 0.38],
        _ => [0.50, 0.37, 0.28],
    }
}

/// Butterscotch Martian sky for no-return pixels.
const SKY_RGB: [u8; 3] = [204, 170, 132];
const AMBIENT: f64 = 0.25;
/// sqrt(6), correctly rounded (`6f64.sqrt()` gives the same bits; a literal keeps it const).
const SQRT_6: f64 = 2.449_489_742_783_178;

#[inline]
fn to_u8(x: f64) -> u8 {
    let r = x.round();
    if r <= 0.0 {
        0
    } else if r >= 255.0 {
        255
    } else {
        r as u8
    }
}

// ---------------------------------------------------------------------------------------------
// Rendering
// ---------------------------------------------------------------------------------------------

/// Renders the analytic scene with `camera`.
pub fn render(camera: &SceneCamera, options: &SceneOptions) -> SceneFrame {
    let (w, h) = (camera.width, camera.height);
    let n = w * h;
    let solids = build_scene();
    let r = camera.rotation_f64();
    let o = camera.translation_m();
    let nums = face_numerators(&solids, o);
    // Sun direction (towards the sun): behind-left of the rover and high, (-1, 1, 2) / sqrt(6).
    let inv6 = 1.0 / 6.0f64.sqrt();
    let sun = [-inv6, inv6, 2.0 * inv6];
    let max_range2 = MAX_RANGE_M * MAX_RANGE_M;

    let mut depth_mm = vec![0u16; n];
    let mut rgb = vec![0u8; n * 3];
    let mut true_slope_deg = vec![f64::NAN; n];
    let mut true_normal = vec![[f64::NAN; 3]; n];
    let mut feature = vec![FEATURE_NONE; n];

    for v in 0..h {
        let y = (v as f64 - camera.cy) / camera.fy;
        for u in 0..w {
            let i = v * w + u;
            let x = (u as f64 - camera.cx) / camera.fx;
            let dir = [
                r[0][0] * x + r[0][1] * y + r[0][2],
                r[1][0] * x + r[1][1] * y + r[1][2],
                r[2][0] * x + r[2][1] * y + r[2][2],
            ];
            let hit = nearest_hit(&solids, &nums, o, dir);
            let hit = match hit {
                // t is the planar depth (optical z of the ray is 1); range^2 = t^2 |ray_opt|^2.
                Some(hit) if hit.t * hit.t * (x * x + y * y + 1.0) <= max_range2 => hit,
                _ => {
                    rgb[3 * i..3 * i + 3].copy_from_slice(&SKY_RGB);
                    continue;
                }
            };
            let z_mm = hit.t * 1000.0;
            let clean = z_mm.round();
            if !(1.0..=65535.0).contains(&clean) {
                rgb[3 * i..3 * i + 3].copy_from_slice(&SKY_RGB);
                continue;
            }
            let d = if options.noise_mm_at_1m > 0.0 {
                // Triangular half-width sqrt(6) sigma has std-dev sigma.
                let amp = (options.noise_mm_at_1m * SQRT_6) * (hit.t * hit.t);
                let noisy = (z_mm + amp * triangular(options.seed, u, v)).round();
                // Noise never changes which pixels have a return.
                noisy.clamp(1.0, 65535.0)
            } else {
                clean
            };
            depth_mm[i] = d as u16;

            let p = [
                o[0] + hit.t * dir[0],
                o[1] + hit.t * dir[1],
                o[2] + hit.t * dir[2],
            ];
            let (nrm, feat) = match &solids[hit.solid] {
                Solid::Convex(faces) => {
                    let f = faces[hit.face];
                    (normalize(f.n), f.feature)
                }
                Solid::Sphere { c, feature, .. } => {
                    (normalize([p[0] - c[0], p[1] - c[1], p[2] - c[2]]), *feature)
                }
            };
            // Orient up (all visible normals already point up in this scene; kept for safety).
            let nrm = if nrm[2] < 0.0 {
                [-nrm[0], -nrm[1], -nrm[2]]
            } else {
                nrm
            };
            feature[i] = feat;
            true_normal[i] = nrm;
            // Truth only (libm atan2): not part of the deterministic outputs.
            true_slope_deg[i] = (nrm[0] * nrm[0] + nrm[1] * nrm[1])
                .sqrt()
                .atan2(nrm[2])
                .to_degrees();

            let lambert = dot(nrm, sun).max(0.0);
            let shade = AMBIENT + (1.0 - AMBIENT) * lambert;
            let tex = 0.82
                + 0.12 * cell_hash(p, 50.0, 0x5eed_0001)
                + 0.12 * cell_hash(p, 4.0, 0x5eed_0002);
            let a = albedo(feat);
            let k = shade * tex * 255.0;
            rgb[3 * i] = to_u8(a[0] * k);
            rgb[3 * i + 1] = to_u8(a[1] * k);
            rgb[3 * i + 2] = to_u8(a[2] * k);
        }
    }

    let edge_distance_px = edge_distance(&feature, w, h);
    SceneFrame {
        camera: camera.clone(),
        depth_mm,
        rgb,
        true_slope_deg,
        true_normal,
        feature,
        edge_distance_px,
    }
}

/// Chebyshev distance to the nearest pixel with a different label, capped at 255.
///
/// The nearest boundary pixel (one with an 8-neighbour of a different label) always carries the
/// pixel's own label, so the answer is 1 + the chessboard distance to the boundary set, which the
/// two-pass 3x3 chamfer with unit weights computes exactly.
fn edge_distance(label: &[u8], w: usize, h: usize) -> Vec<u16> {
    const INF: u32 = u32::MAX / 2;
    let mut d = vec![INF; w * h];
    for v in 0..h {
        for u in 0..w {
            let l = label[v * w + u];
            let mut boundary = false;
            'n: for dv in -1i64..=1 {
                for du in -1i64..=1 {
                    let (nv, nu) = (v as i64 + dv, u as i64 + du);
                    if nv < 0 || nu < 0 || nv >= h as i64 || nu >= w as i64 {
                        continue;
                    }
                    if label[nv as usize * w + nu as usize] != l {
                        boundary = true;
                        break 'n;
                    }
                }
            }
            if boundary {
                d[v * w + u] = 0;
            }
        }
    }
    // Forward pass.
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let mut m = d[i];
            if u > 0 {
                m = m.min(d[i - 1] + 1);
            }
            if v > 0 {
                let j = i - w;
                m = m.min(d[j] + 1);
                if u > 0 {
                    m = m.min(d[j - 1] + 1);
                }
                if u + 1 < w {
                    m = m.min(d[j + 1] + 1);
                }
            }
            d[i] = m;
        }
    }
    // Backward pass.
    for v in (0..h).rev() {
        for u in (0..w).rev() {
            let i = v * w + u;
            let mut m = d[i];
            if u + 1 < w {
                m = m.min(d[i + 1] + 1);
            }
            if v + 1 < h {
                let j = i + w;
                m = m.min(d[j] + 1);
                if u + 1 < w {
                    m = m.min(d[j + 1] + 1);
                }
                if u > 0 {
                    m = m.min(d[j - 1] + 1);
                }
            }
            d[i] = m;
        }
    }
    d.into_iter()
        .map(|x| x.saturating_add(1).min(255) as u16)
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn sqrt6_literal_is_correctly_rounded() {
        assert_eq!(super::SQRT_6.to_bits(), 6f64.sqrt().to_bits());
    }
}
