//! The simulated world: a deterministic Martian heightfield with per-sample materials.
//!
//! # Grid and coordinates
//!
//! The world is a square of side [`WorldParams::size_m`] centred on the world origin, sampled on
//! a regular grid of `n x n` *nodes* (`n = round(size / cell) + 1`) with spacing
//! [`WorldParams::cell_m`]. Node `(i, j)` sits at `x = origin + i * cell`, `y = origin + j * cell`
//! with `origin = -size / 2`. The world frame is z up (REP-103), heights in metres. The surface is
//! the bilinear interpolation of the node heights ([`World::height_at`]); there are no overhangs.
//! Every per-node quantity (height, material, slope) is indexed `j * n + i`.
//!
//! # Features (all deterministic functions of [`WorldParams::seed`])
//!
//! * multi-scale relief: fBm hills (wavelength 25 m), mid-scale undulation (2.5 m down to 0.3 m)
//!   and micro-relief (12 cm down to 3 cm);
//! * craters: bowl + raised rim + power-law ejecta apron; the wall exponent is chosen so that the
//!   wall slope at the rim is drawn up to [`WorldParams::crater_max_wall_slope_deg`] (default 75 deg,
//!   so fresh crater walls exceed 70 deg); sand collects on large crater floors;
//! * sand: patches and dune fields (transverse dunes, asymmetric profile) with wind ripples
//!   (asymmetric, sinuous crests), smoother than soil;
//! * bedrock: raised plates with ledge edges, layered (terraced) tops and polygonal fractures
//!   (Worley cells); steep soil (crater walls, > 40 deg) is turned into exposed bedrock;
//! * rocks from pebbles (1.5 cm) to boulders ([`WorldParams::max_rock_diameter_m`]), power-law
//!   size-frequency, clustered, more abundant around crater rims, rare on sand; baked into the
//!   heightfield as superellipsoid bumps (partly buried, irregular outline, faceted top).
//!
//! # Materials and labels
//!
//! Each node has a [`Material`]: its semantic class (AI4Mars ids, [`SEM_SOIL`] .. [`SEM_BIG_ROCK`])
//! plus a `small_rock` flag for appearance. A rock is **big** (semantic 3) when its top stands more
//! than [`BIG_ROCK_HEIGHT_M`] above the local ground (the terrain without rocks at its centre); all
//! its nodes that protrude at least [`ROCK_LABEL_MIN_PROTRUSION_M`] above the ground get label 3.
//! Smaller rocks and pebbles keep the label of the material they lie on (as AI4Mars annotators
//! label gravel-strewn soil "soil") and only set `small_rock` so the renderer gives them rock
//! colour: they are roughness, not hazards.
//!
//! # Determinism
//!
//! Per-node fields are computed independently per node (rows in parallel with rayon; results do
//! not depend on the thread count); craters and rocks are placed sequentially from a
//! [`SplitMix64`] stream and stamped in a fixed order with `max`. libm functions (`powf`, `exp`,
//! `atan`, `sqrt` is exact) are used for crater profiles, rock shapes and slopes, so worlds are
//! byte-identical on one machine/toolchain but not guaranteed across CPUs/libms.

use rayon::prelude::*;

use super::noise::{
    fbm, gradient_noise, hash2, ifloor, lerp, mix64, smoothstep, unit, worley, SplitMix64,
};

/// AI4Mars semantic id: soil.
pub const SEM_SOIL: u8 = 0;
/// AI4Mars semantic id: bedrock.
pub const SEM_BEDROCK: u8 = 1;
/// AI4Mars semantic id: sand.
pub const SEM_SAND: u8 = 2;
/// AI4Mars semantic id: big rock.
pub const SEM_BIG_ROCK: u8 = 3;
/// AI4Mars id for "no label": sky, no return, beyond the label range.
pub const SEM_NONE: u8 = 255;

/// Height above the local ground that makes a rock a *big rock* (a hazard), metres.
///
/// Sized for a Curiosity-class rover (0.5 m wheels, rocker-bogie, ~0.6 m belly clearance): the
/// suspension can in principle climb obstacles about one wheel diameter high, but MSL operations
/// avoid driving over rocks much above half a wheel diameter (wheel damage from embedded pointed
/// rocks, high suspension loads, tilt). 0.3 m = 0.6 wheel diameters is therefore where a rock
/// stops being "roughness" and becomes something the planner must go around. It is also close
/// to the AI4Mars guideline of labelling rocks "big" when they would be avoided by the rover.
pub const BIG_ROCK_HEIGHT_M: f64 = 0.3;

/// Rock nodes protruding less than this above the ground keep the underlying material label.
pub const ROCK_LABEL_MIN_PROTRUSION_M: f64 = 0.01;

/// Flag bit in the per-node material byte: a small rock or pebble covers this node.
const SMALL_ROCK_BIT: u8 = 0x80;

/// The material of one node: its AI4Mars class and whether a small rock covers it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Material {
    /// AI4Mars id: [`SEM_SOIL`], [`SEM_BEDROCK`], [`SEM_SAND`] or [`SEM_BIG_ROCK`].
    pub semantic: u8,
    /// A rock below [`BIG_ROCK_HEIGHT_M`] (or a pebble) lies here: rock appearance, label of the
    /// material underneath.
    pub small_rock: bool,
}

impl Material {
    fn from_byte(b: u8) -> Material {
        Material {
            semantic: b & 0x03,
            small_rock: b & SMALL_ROCK_BIT != 0,
        }
    }
}

/// Knobs of the world generator. [`WorldParams::new`] gives the defaults documented per field;
/// [`WorldParams::varied`] draws a different mix per scene for a dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldParams {
    /// Seed of everything in the world.
    pub seed: u64,
    /// Side of the square world, metres (default 40).
    pub size_m: f64,
    /// Grid spacing, metres (default 0.02).
    pub cell_m: f64,
    /// Amplitude of the large-scale hills, metres (default 0.8).
    pub relief_m: f64,
    /// Multiplier of the mid-scale and micro relief (default 1.0).
    pub roughness: f64,
    /// Number of craters with radius 1.5 m .. `crater_max_radius_m` (default 5).
    pub crater_count: u32,
    /// Number of small craters, radius 0.2 .. 1.5 m (default 25).
    pub small_crater_count: u32,
    /// Largest crater radius, metres (default 8).
    pub crater_max_radius_m: f64,
    /// Upper bound of the wall slope at the crater rim, degrees; each crater draws its wall slope
    /// uniformly in `[25, this]` (default 75: fresh craters have walls beyond 70 deg).
    pub crater_max_wall_slope_deg: f64,
    /// Target fraction of the area covered by sand, 0..1 (default 0.25).
    pub sand_cover: f64,
    /// Dune amplitude (crest to trough / 2) in dune fields, metres (default 0.35).
    pub dune_amplitude_m: f64,
    /// Dune wavelength, metres (default 9).
    pub dune_wavelength_m: f64,
    /// Ripple amplitude (half height), metres (default 0.015).
    pub ripple_amplitude_m: f64,
    /// Ripple wavelength, metres (default 0.3).
    pub ripple_wavelength_m: f64,
    /// Target fraction of the area covered by bedrock plates, 0..1 (default 0.2).
    pub bedrock_cover: f64,
    /// Thickness of one bedrock layer (terrace step), metres (default 0.05).
    pub bedrock_layer_m: f64,
    /// Mean density of rocks of diameter >= 6 cm, per square metre; the local
    /// density is clustered and boosted near crater rims (default 1.5).
    pub rock_density_per_m2: f64,
    /// Density of pebbles (1.5 .. 6 cm), per square metre (default 10).
    pub pebble_density_per_m2: f64,
    /// Extra boulders (diameter 0.6 m .. `max_rock_diameter_m`, log-uniform) per square metre, on
    /// top of the power-law population: the abundance of hazards (default 0.012).
    pub boulder_density_per_m2: f64,
    /// Largest rock diameter, metres (default 2.2).
    pub max_rock_diameter_m: f64,
    /// Exponent `a` of the cumulative size-frequency law `N(>D) ~ D^-a` (default 2.0).
    pub rock_size_exponent: f64,
    /// Rock height above ground that makes it "big" (label 3), metres (default
    /// [`BIG_ROCK_HEIGHT_M`]).
    pub big_rock_height_m: f64,
}

impl WorldParams {
    /// The default world for `seed`.
    pub fn new(seed: u64) -> WorldParams {
        WorldParams {
            seed,
            size_m: 40.0,
            cell_m: 0.02,
            relief_m: 0.8,
            roughness: 1.0,
            crater_count: 5,
            small_crater_count: 25,
            crater_max_radius_m: 8.0,
            crater_max_wall_slope_deg: 75.0,
            sand_cover: 0.25,
            dune_amplitude_m: 0.35,
            dune_wavelength_m: 9.0,
            ripple_amplitude_m: 0.015,
            ripple_wavelength_m: 0.3,
            bedrock_cover: 0.2,
            bedrock_layer_m: 0.05,
            rock_density_per_m2: 1.5,
            pebble_density_per_m2: 10.0,
            boulder_density_per_m2: 0.012,
            max_rock_diameter_m: 2.2,
            rock_size_exponent: 2.0,
            big_rock_height_m: BIG_ROCK_HEIGHT_M,
        }
    }

    /// A scene-to-scene varied world for `seed` (sandy plains, rocky fields, bedrock exposures,
    /// cratered terrain), for datasets. Same size and cell as [`WorldParams::new`].
    pub fn varied(seed: u64) -> WorldParams {
        let mut r = SplitMix64::new(mix64(seed ^ 0x5EED_0FAA));
        let mut p = WorldParams::new(seed);
        p.relief_m = r.range(0.3, 1.6);
        p.roughness = r.range(0.6, 1.5);
        p.crater_count = r.below(9) as u32;
        p.small_crater_count = r.below(40) as u32;
        p.crater_max_wall_slope_deg = r.range(45.0, 80.0);
        p.sand_cover = r.range(0.05, 0.6);
        p.dune_amplitude_m = r.range(0.0, 0.7);
        p.dune_wavelength_m = r.range(6.0, 14.0);
        p.ripple_amplitude_m = r.range(0.006, 0.025);
        p.ripple_wavelength_m = r.range(0.18, 0.5);
        p.bedrock_cover = r.range(0.0, 0.45);
        p.bedrock_layer_m = r.range(0.03, 0.1);
        p.rock_density_per_m2 = r.range(0.4, 3.0);
        p.pebble_density_per_m2 = r.range(2.0, 25.0);
        p.boulder_density_per_m2 = r.range(0.0, 0.03);
        p.max_rock_diameter_m = r.range(1.2, 2.8);
        p.rock_size_exponent = r.range(1.7, 2.6);
        p
    }

    /// Nodes per side.
    pub fn nodes_per_side(&self) -> usize {
        (self.size_m / self.cell_m).round() as usize + 1
    }
}

/// A crater: bowl of depth `depth_m`, rim `rim_m` high at radius `radius_m`, wall exponent `p`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crater {
    pub centre: [f64; 2],
    pub radius_m: f64,
    pub depth_m: f64,
    pub rim_m: f64,
    /// Profile exponent inside the rim: `h = rim - (depth + rim) * (1 - r'^p)`; the wall slope at
    /// the rim is `atan((depth + rim) * p / radius)`.
    pub wall_exponent: f64,
}

impl Crater {
    /// Height offset of the crater at distance `r` from its centre.
    #[inline]
    fn profile(&self, r: f64) -> f64 {
        let q = r / self.radius_m;
        if q < 1.0 {
            self.rim_m - (self.depth_m + self.rim_m) * (1.0 - q.powf(self.wall_exponent))
        // libm powf
        } else if q < 3.0 {
            // Ejecta apron ~ r'^-3, tapered to zero at 3 radii.
            let fall = 1.0 / (q * q * q);
            self.rim_m * fall * (1.0 - smoothstep(2.0, 3.0, q))
        } else {
            0.0
        }
    }

    /// Wall slope at the rim, degrees (libm `atan`).
    pub fn wall_slope_deg(&self) -> f64 {
        ((self.depth_m + self.rim_m) * self.wall_exponent / self.radius_m)
            .atan()
            .to_degrees()
    }
}

/// A rock of diameter >= 6 cm baked into the heightfield (pebbles are not listed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rock {
    pub centre: [f64; 2],
    /// Longest horizontal extent, metres.
    pub diameter_m: f64,
    /// Highest protrusion of the rock above the local ground (the terrain without rocks), metres.
    pub height_m: f64,
    /// `height_m > big_rock_height_m`: labelled [`SEM_BIG_ROCK`].
    pub big: bool,
}

/// Max-height pyramid over the grid cells for empty-space skipping: level 0 has one value per
/// cell (the max of its 4 corner nodes), level `k` the max over `2^k x 2^k` cells.
#[derive(Clone, Debug)]
pub struct MaxPyramid {
    /// `(width, height, values)` per level, level 0 first.
    pub levels: Vec<(usize, usize, Vec<f32>)>,
}

/// A generated world. See the module documentation.
#[derive(Clone, Debug)]
pub struct World {
    pub params: WorldParams,
    n: usize,
    origin: f64,
    cell: f64,
    inv_cell: f64,
    height: Vec<f32>,
    ground: Vec<f32>,
    slope_deg: Vec<f32>,
    material: Vec<u8>,
    tone: Vec<u8>,
    craters: Vec<Crater>,
    rocks: Vec<Rock>,
    pyramid: MaxPyramid,
    max_height: f32,
    min_height: f32,
}

/// Per-world sub-seeds, derived once.
#[derive(Clone, Copy)]
struct Seeds {
    hills: u64,
    mid: u64,
    micro: u64,
    sand: u64,
    bedrock: u64,
    fracture: u64,
    layer: u64,
    dune_warp: u64,
    ripple_warp: u64,
    cluster: u64,
    tone: u64,
}

impl Seeds {
    fn new(seed: u64) -> Seeds {
        let mut r = SplitMix64::new(mix64(seed ^ 0x0057_0A11_D0DE));
        Seeds {
            hills: r.next_u64(),
            mid: r.next_u64(),
            micro: r.next_u64(),
            sand: r.next_u64(),
            bedrock: r.next_u64(),
            fracture: r.next_u64(),
            layer: r.next_u64(),
            dune_warp: r.next_u64(),
            ripple_warp: r.next_u64(),
            cluster: r.next_u64(),
            tone: r.next_u64(),
        }
    }
}

/// Asymmetric bedform profile in `[-0.5, 0.5]` from a phase (gentle stoss side over `stoss` of
/// the period, steep lee side over the rest), smoothed with a Hermite step.
#[inline]
fn bedform(phase: f64, stoss: f64) -> f64 {
    let p = phase - ifloor(phase) as f64;
    let t = if p < stoss {
        p / stoss
    } else {
        (1.0 - p) / (1.0 - stoss)
    };
    t * t * (3.0 - 2.0 * t) - 0.5
}

struct NodeFields {
    height: f32,
    material: u8,
    tone: u8,
}

struct Gen<'a> {
    p: &'a WorldParams,
    s: Seeds,
    craters: &'a [Crater],
    wind: [f64; 2],
    sand_thr: f64,
    bed_thr: f64,
}

impl Gen<'_> {
    fn node(&self, x: f64, y: f64, row_craters: &[usize]) -> NodeFields {
        let p = self.p;
        let s = &self.s;
        let hills = p.relief_m * fbm(s.hills, x, y, 25.0, 3, 0.45);
        let mid = 0.05 * p.roughness * fbm(s.mid, x, y, 2.5, 4, 0.5);
        let micro = 0.003 * p.roughness * fbm(s.micro, x, y, 0.12, 3, 0.6);
        let mut crater = 0.0;
        let mut floor = 0.0f64;
        let mut wall = 0.0f64;
        for &k in row_craters {
            let c = &self.craters[k];
            let dx = x - c.centre[0];
            let dy = y - c.centre[1];
            let r2 = dx * dx + dy * dy;
            let reach = 3.0 * c.radius_m;
            if r2 < reach * reach {
                let r = r2.sqrt();
                crater += c.profile(r);
                let q = r / c.radius_m;
                if c.radius_m > 1.2 {
                    floor = floor.max(1.0 - smoothstep(0.35, 0.75, q));
                }
                if c.wall_exponent > 5.0 && q > 0.7 && q < 1.0 {
                    wall = wall.max(smoothstep(0.8, 0.9, q));
                }
            }
        }
        let smooth_ground = hills + crater + 0.3 * mid;
        let soil_h = hills + crater + mid + micro;

        // Sand weight: low-frequency field + crater floors.
        let sand_field = fbm(s.sand, x, y, 14.0, 3, 0.5) + 0.45 * floor;
        let ws = smoothstep(self.sand_thr - 0.06, self.sand_thr + 0.06, sand_field);
        // Bedrock weight: sharp edges (ledges), suppressed under sand.
        let bed_field = fbm(s.bedrock, x, y, 9.0, 4, 0.5) + 0.5 * wall;
        let wb = smoothstep(self.bed_thr - 0.015, self.bed_thr + 0.015, bed_field) * (1.0 - ws);

        let mut h = soil_h;
        let mut tone = 128.0 + 60.0 * fbm(s.tone, x, y, 0.7, 2, 0.5);
        if wb > 0.0 {
            // Plate: raised, smoother, layered top, fractured.
            let thick = 0.06 + 0.14 * (0.5 + 0.5 * gradient_noise(s.layer, x * 0.2, y * 0.2));
            let raw =
                smooth_ground + thick + 0.004 * p.roughness * fbm(s.micro, x, y, 0.25, 2, 0.5);
            let l = p.bedrock_layer_m;
            let q = raw / l + 0.5 * gradient_noise(s.layer ^ 1, x * 0.5, y * 0.5);
            let qf = ifloor(q) as f64;
            let terr = (qf + smoothstep(0.8, 1.0, q - qf)) * l;
            let top = terr - 0.5 * l * gradient_noise(s.layer ^ 1, x * 0.5, y * 0.5);
            // Polygonal fractures: domain-warped Worley cells of varying size, plus finer
            // secondary cracks in places.
            let wx = 0.3 * gradient_noise(s.fracture ^ 11, x * 0.9, y * 0.9);
            let wy = 0.3 * gradient_noise(s.fracture ^ 12, x * 0.9, y * 0.9);
            let sc = 0.7 + 1.1 * (0.5 + 0.5 * gradient_noise(s.fracture ^ 13, x * 0.06, y * 0.06));
            let (f1, f2, id) = worley(s.fracture, (x + wx) / sc, (y + wy) / sc);
            let edge = (f2 - f1) * sc;
            let width =
                0.012 + 0.03 * (0.5 + 0.5 * gradient_noise(s.fracture ^ 14, x * 1.5, y * 1.5));
            let mut crack = 0.05 * (1.0 - smoothstep(0.0, width, edge));
            let sec = gradient_noise(s.fracture ^ 15, x * 0.3, y * 0.3);
            if sec > 0.0 {
                let (g1, g2, _) = worley(
                    s.fracture ^ 16,
                    (x - wy) / (0.3 * sc),
                    (y + wx) / (0.3 * sc),
                );
                let e2 = (g2 - g1) * 0.3 * sc;
                crack = crack
                    .max(0.018 * smoothstep(0.0, 0.2, sec) * (1.0 - smoothstep(0.0, 0.01, e2)));
            }
            let top = top + 0.0025 * p.roughness * fbm(s.micro ^ 3, x, y, 0.06, 2, 0.5);
            let plate = top - crack;
            h = lerp(soil_h, plate, wb);
            if wb > 0.5 {
                tone = 128.0
                    + 50.0 * (unit(id) - 0.5)
                    + 40.0 * (qf * 0.5 - ifloor(qf * 0.5) as f64 - 0.25);
                if crack > 0.02 {
                    tone -= 60.0;
                }
            }
        }
        if ws > 0.0 {
            let wd = self.wind;
            let along = x * wd[0] + y * wd[1];
            let dune_core = smoothstep(0.15, 0.6, sand_field - self.sand_thr);
            let dphase = along / p.dune_wavelength_m + 0.8 * fbm(s.dune_warp, x, y, 12.0, 2, 0.5);
            let dune = p.dune_amplitude_m * dune_core * 2.0 * (bedform(dphase, 0.7) + 0.5);
            let rphase =
                along / p.ripple_wavelength_m + 2.5 * fbm(s.ripple_warp, x, y, 2.0, 2, 0.5);
            let rip_amp = p.ripple_amplitude_m
                * (0.6 + 0.4 * gradient_noise(s.ripple_warp ^ 7, x * 0.3, y * 0.3));
            let rip = bedform(rphase, 0.72);
            let sand_h =
                smooth_ground + dune + rip_amp * rip + 0.0005 * fbm(s.micro, x, y, 0.05, 1, 0.5);
            // Sand fills: never far below the ground it covers.
            h = lerp(h, sand_h.max(soil_h - 0.03), ws);
            if ws > 0.5 {
                tone = 128.0 + 80.0 * rip + 30.0 * fbm(s.tone, x, y, 3.0, 2, 0.5);
            }
        }
        let mat = if ws > 0.5 {
            SEM_SAND
        } else if wb > 0.5 {
            SEM_BEDROCK
        } else {
            SEM_SOIL
        };
        NodeFields {
            height: h as f32,
            material: mat,
            tone: tone.clamp(0.0, 255.0) as u8,
        }
    }
}

/// Threshold on an fBm field that leaves roughly `cover` of the area above it (the fBm fields
/// used here are roughly Gaussian with the standard deviation `sigma`).
fn cover_threshold(cover: f64, sigma: f64) -> f64 {
    // Inverse normal CDF approximation (Abramowitz-Stegun 26.2.23), no table needed.
    let c = cover.clamp(0.001, 0.999);
    let (pp, sign) = if c < 0.5 { (c, 1.0) } else { (1.0 - c, -1.0) };
    let t = (-2.0 * pp.ln()).sqrt(); // libm ln
    let z = t
        - (2.515517 + 0.802853 * t + 0.010328 * t * t)
            / (1.0 + 1.432788 * t + 0.189269 * t * t + 0.001308 * t * t * t);
    sign * z * sigma
}

impl World {
    /// Generates the world for `params` (deterministic; uses the current rayon pool).
    pub fn generate(params: &WorldParams) -> World {
        assert!(params.size_m > 1.0 && params.cell_m > 0.0 && params.cell_m <= params.size_m);
        let n = params.nodes_per_side();
        let cell = params.cell_m;
        let origin = -params.size_m / 2.0;
        let s = Seeds::new(params.seed);
        let mut rng = SplitMix64::new(mix64(params.seed ^ 0xC4A7_E125));

        // Wind direction (unit vector without trig).
        let wind = loop {
            let a = rng.range(-1.0, 1.0);
            let b = rng.range(-1.0, 1.0);
            let l = (a * a + b * b).sqrt();
            if l > 0.2 && l <= 1.0 {
                break [a / l, b / l];
            }
        };

        // Craters.
        let mut craters = Vec::new();
        let half = params.size_m / 2.0;
        let max_r = params.crater_max_radius_m.max(1.6);
        let tan_lo = 25f64.to_radians().tan();
        let tan_hi = params
            .crater_max_wall_slope_deg
            .max(26.0)
            .to_radians()
            .tan();
        for k in 0..(params.crater_count + params.small_crater_count) {
            let big = k < params.crater_count;
            let (lo, hi) = if big { (1.5, max_r) } else { (0.2, 1.5) };
            let radius = lo * (hi / lo).powf(rng.next_f64()); // log-uniform
            let depth = radius * rng.range(0.1, 0.22);
            let rim = radius * rng.range(0.02, 0.06);
            let slope = lerp(tan_lo, tan_hi, rng.next_f64());
            let wall_exponent = (slope * radius / (depth + rim)).max(2.0);
            let centre = [rng.range(-half, half), rng.range(-half, half)];
            craters.push(Crater {
                centre,
                radius_m: radius,
                depth_m: depth,
                rim_m: rim,
                wall_exponent,
            });
        }

        let gen = Gen {
            p: params,
            s,
            craters: &craters,
            wind,
            sand_thr: cover_threshold(params.sand_cover, 0.36),
            bed_thr: cover_threshold(params.bedrock_cover.max(1e-4), 0.38),
        };

        let mut height = vec![0f32; n * n];
        let mut material = vec![0u8; n * n];
        let mut tone = vec![0u8; n * n];
        height
            .par_chunks_mut(n)
            .zip(material.par_chunks_mut(n))
            .zip(tone.par_chunks_mut(n))
            .enumerate()
            .for_each(|(j, ((hrow, mrow), trow))| {
                let y = origin + j as f64 * cell;
                let row_craters: Vec<usize> = (0..craters.len())
                    .filter(|&k| (y - craters[k].centre[1]).abs() < 3.0 * craters[k].radius_m)
                    .collect();
                for i in 0..n {
                    let x = origin + i as f64 * cell;
                    let f = gen.node(x, y, &row_craters);
                    hrow[i] = f.height;
                    mrow[i] = f.material;
                    trow[i] = f.tone;
                }
            });

        // Steep soil (crater walls) is exposed bedrock.
        {
            let slope = slope_grid(&height, n, cell);
            let strata = params.bedrock_layer_m * 2.5;
            material
                .par_iter_mut()
                .zip(tone.par_iter_mut())
                .zip(slope.par_iter().zip(height.par_iter()))
                .for_each(|((m, t), (&sl, &h))| {
                    if *m == SEM_SOIL && sl > 40.0 {
                        *m = SEM_BEDROCK;
                        // Strata: bands by height.
                        *t = (128.0 + 150.0 * bedform(h as f64 / strata, 0.5)).clamp(0.0, 255.0)
                            as u8;
                    }
                });
        }
        let ground = height.clone();

        let mut world = World {
            params: params.clone(),
            n,
            origin,
            cell,
            inv_cell: 1.0 / cell,
            height,
            ground,
            slope_deg: Vec::new(),
            material,
            tone,
            craters,
            rocks: Vec::new(),
            pyramid: MaxPyramid { levels: Vec::new() },
            max_height: 0.0,
            min_height: 0.0,
        };
        world.place_rocks(&mut rng.fork(), &s);
        world.slope_deg = slope_grid(&world.height, n, cell);
        world.pyramid = build_pyramid(&world.height, n);
        world.max_height = world
            .height
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        world.min_height = world.height.iter().fold(f32::INFINITY, |a, &b| a.min(b));
        world
    }

    fn place_rocks(&mut self, rng: &mut SplitMix64, s: &Seeds) {
        let p = self.params.clone();
        let half = p.size_m / 2.0 - 0.05;
        let area = p.size_m * p.size_m;
        let big_craters: Vec<Crater> = self
            .craters
            .iter()
            .copied()
            .filter(|c| c.radius_m > 1.0)
            .collect();
        // Rocks >= 6 cm: power law between 0.06 and max.
        let dmin = 0.06f64;
        let dmax = p.max_rock_diameter_m.max(0.1);
        let a = p.rock_size_exponent;
        let tail = (dmin / dmax).powf(a);
        // Candidates are thinned by the cluster field (mean acceptance ~0.5), so draw twice as many.
        let candidates = (2.0 * p.rock_density_per_m2 * area) as usize;
        let boulders = (2.0 * p.boulder_density_per_m2 * area) as usize;
        let bmin = 0.6f64.min(dmax);
        for k in 0..candidates + boulders {
            let cx = rng.range(-half, half);
            let cy = rng.range(-half, half);
            let u = rng.next_f64();
            let d = if k < candidates {
                dmin * (1.0 - u * (1.0 - tail)).powf(-1.0 / a) // libm powf
            } else {
                bmin * (dmax / bmin).powf(u)
            };
            let accept = rng.next_f64();
            let mut dens = 0.5 + 0.9 * fbm(s.cluster, cx, cy, 10.0, 2, 0.5);
            for c in &big_craters {
                let r =
                    ((cx - c.centre[0]).powi(2) + (cy - c.centre[1]).powi(2)).sqrt() / c.radius_m;
                if r > 0.8 && r < 2.2 {
                    dens += 0.8 * (1.0 - smoothstep(1.0, 2.2, r));
                }
            }
            let m = self.material_at(cx, cy).semantic;
            if m == SEM_SAND {
                dens *= 0.08;
            }
            if accept >= dens.clamp(0.03, 1.0) {
                // Keep the stream aligned: always draw the shape parameters.
                let _ = self.rock_shape(rng, d);
                continue;
            }
            let shape = self.rock_shape(rng, d);
            let rock = self.stamp_rock(cx, cy, &shape);
            self.rocks.push(rock);
        }
        // Pebbles.
        let pebbles = (p.pebble_density_per_m2 * area) as usize;
        for _ in 0..pebbles {
            let cx = rng.range(-half, half);
            let cy = rng.range(-half, half);
            let d = rng.range(0.015, 0.06);
            let hr = rng.range(0.35, 0.7);
            let keep = rng.next_f64();
            let m = self.material_at(cx, cy).semantic;
            let pk = match m {
                SEM_SAND => 0.06,
                SEM_BEDROCK => 0.35,
                _ => 1.0,
            };
            if keep < pk {
                let shape = RockShape {
                    a: d / 2.0,
                    b: d / 2.0 * hr.max(0.6) * 1.2,
                    c: 1.0,
                    s: 0.0,
                    height: d * hr,
                    burial: d * hr * 0.2,
                    k: 2.0,
                    harm: [0.0; 4],
                    facet: 0.0,
                    planes: [[0.0, 0.0, f64::INFINITY]; 4],
                    seed: 0,
                    tone: (rng.next_u64() >> 56) as u8,
                };
                self.stamp_rock(cx, cy, &shape);
            } else {
                rng.next_u64();
            }
        }
    }

    fn rock_shape(&self, rng: &mut SplitMix64, d: f64) -> RockShape {
        let a = d / 2.0;
        let b = a * rng.range(0.55, 1.0);
        let (c, s) = loop {
            let u = rng.range(-1.0, 1.0);
            let v = rng.range(-1.0, 1.0);
            let l = (u * u + v * v).sqrt();
            if l > 0.1 && l <= 1.0 {
                break (u / l, v / l);
            }
        };
        let height = d * rng.range(0.35, 0.85);
        let burial = height * rng.range(0.0, 0.3);
        RockShape {
            a,
            b,
            c,
            s,
            height,
            burial,
            k: rng.range(1.6, 3.2),
            harm: [
                rng.range(-0.12, 0.12),
                rng.range(-0.12, 0.12),
                rng.range(-0.07, 0.07),
                rng.range(-0.07, 0.07),
            ],
            facet: rng.range(0.03, 0.12),
            planes: {
                let mut pl = [[0.0, 0.0, f64::INFINITY]; 4];
                for q in pl.iter_mut() {
                    let (nx, ny) = loop {
                        let u = rng.range(-1.0, 1.0);
                        let v = rng.range(-1.0, 1.0);
                        let l = (u * u + v * v).sqrt();
                        if l > 0.1 && l <= 1.0 {
                            break (u / l, v / l);
                        }
                    };
                    let m = rng.range(0.3, 1.6);
                    *q = [nx * m, ny * m, rng.range(0.7, 1.1)];
                }
                pl
            },
            seed: rng.next_u64(),
            tone: (rng.next_u64() >> 56) as u8,
        }
    }

    /// Bakes one rock into the heightfield with `max`; returns its description.
    fn stamp_rock(&mut self, cx: f64, cy: f64, r: &RockShape) -> Rock {
        let g0 = self.ground_height_at(cx, cy);
        let base = g0 - r.burial;
        let reach = r.a * 1.25;
        let i0 = (((cx - reach - self.origin) * self.inv_cell)
            .floor()
            .max(0.0)) as usize;
        let i1 = (((cx + reach - self.origin) * self.inv_cell).ceil() as usize).min(self.n - 1);
        let j0 = (((cy - reach - self.origin) * self.inv_cell)
            .floor()
            .max(0.0)) as usize;
        let j1 = (((cy + reach - self.origin) * self.inv_cell).ceil() as usize).min(self.n - 1);
        let inv_k = 1.0 / r.k;
        // Pass 1: the rock's top per node (NaN outside its outline) and its highest point.
        let bw = i1 + 1 - i0;
        let mut tops = vec![f64::NAN; bw * (j1 + 1 - j0)];
        let mut peak = f64::NEG_INFINITY;
        for j in j0..=j1 {
            let y = self.origin + j as f64 * self.cell;
            for i in i0..=i1 {
                let x = self.origin + i as f64 * self.cell;
                let dx = x - cx;
                let dy = y - cy;
                let u = dx * r.c + dy * r.s;
                let v = -dx * r.s + dy * r.c;
                let mut q = ((u / r.a).powi(2) + (v / r.b).powi(2)).sqrt();
                let l = (u * u + v * v).sqrt();
                if l > 1e-9 {
                    // Irregular outline from 2nd/3rd harmonics of the direction (no atan needed).
                    let (co, si) = (u / l, v / l);
                    let c2 = co * co - si * si;
                    let s2 = 2.0 * co * si;
                    let c3 = co * (4.0 * co * co - 3.0);
                    let s3 = si * (3.0 - 4.0 * si * si);
                    q /= 1.0 + r.harm[0] * c2 + r.harm[1] * s2 + r.harm[2] * c3 + r.harm[3] * s3;
                }
                if q >= 1.0 {
                    continue;
                }
                let prof = (1.0 - q.powf(r.k)).powf(inv_k); // libm powf
                let mut top = base + r.height * prof;
                if r.facet > 0.0 {
                    top += r.facet
                        * r.height
                        * prof
                        * gradient_noise(r.seed, u * 3.0 / r.a, v * 3.0 / r.a);
                    for pl in &r.planes {
                        top = top.min(base + r.height * (pl[2] - (pl[0] * u + pl[1] * v) / r.a));
                    }
                }
                let ground = self.ground[j * self.n + i] as f64;
                peak = peak.max(top - ground);
                tops[(j - j0) * bw + (i - i0)] = top;
            }
        }
        // Height above the local ground: the highest protrusion over the terrain without rocks.
        let peak_above = peak.max(0.0);
        let big = peak_above > self.params.big_rock_height_m;
        // Pass 2: bake with max, label the nodes it covers.
        for j in j0..=j1 {
            for i in i0..=i1 {
                let top = tops[(j - j0) * bw + (i - i0)];
                if top.is_nan() {
                    continue;
                }
                let idx = j * self.n + i;
                let ground = self.ground[idx] as f64;
                if top > ground + ROCK_LABEL_MIN_PROTRUSION_M && top > self.height[idx] as f64 {
                    self.height[idx] = top as f32;
                    let under = self.material[idx] & 0x03;
                    self.material[idx] = if big || under == SEM_BIG_ROCK {
                        SEM_BIG_ROCK
                    } else {
                        under | SMALL_ROCK_BIT
                    };
                    self.tone[idx] = r.tone;
                } else if top > self.height[idx] as f64 {
                    self.height[idx] = top as f32;
                }
            }
        }
        Rock {
            centre: [cx, cy],
            diameter_m: 2.0 * r.a,
            height_m: peak_above,
            big,
        }
    }

    /// Nodes per side.
    pub fn nodes_per_side(&self) -> usize {
        self.n
    }

    /// Grid spacing, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell
    }

    /// World coordinate of node 0 (both axes), metres.
    pub fn origin_m(&self) -> f64 {
        self.origin
    }

    /// `(x_min, x_max, y_min, y_max)` of the grid, metres.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let e = self.origin + (self.n - 1) as f64 * self.cell;
        (self.origin, e, self.origin, e)
    }

    /// Node heights (with rocks), row-major `j * n + i`, metres.
    pub fn heights(&self) -> &[f32] {
        &self.height
    }

    /// Per-node true slope in degrees (angle between the surface normal from central differences
    /// of the node heights and the vertical), row-major.
    pub fn slope_deg_grid(&self) -> &[f32] {
        &self.slope_deg
    }

    /// Per-node appearance detail (0..255) used by the renderer (ripple crest, layer, rock tint).
    pub fn tone_grid(&self) -> &[u8] {
        &self.tone
    }

    /// Raw per-node material byte: bits 0-1 the semantic id, bit 7 the small-rock flag.
    pub fn material_bytes(&self) -> &[u8] {
        &self.material
    }

    /// Craters of this world.
    pub fn craters(&self) -> &[Crater] {
        &self.craters
    }

    /// Rocks of diameter >= 6 cm (pebbles are not listed), in placement order.
    pub fn rocks(&self) -> &[Rock] {
        &self.rocks
    }

    /// The max-height pyramid used by the ray marcher.
    pub fn pyramid(&self) -> &MaxPyramid {
        &self.pyramid
    }

    /// Highest and lowest node height, metres.
    pub fn height_range(&self) -> (f32, f32) {
        (self.min_height, self.max_height)
    }

    /// Grid coordinates of a world point, clamped to the grid.
    #[inline]
    fn grid_coords(&self, x: f64, y: f64) -> (usize, usize, f64, f64) {
        let last = (self.n - 1) as f64;
        let gx = ((x - self.origin) * self.inv_cell).clamp(0.0, last);
        let gy = ((y - self.origin) * self.inv_cell).clamp(0.0, last);
        let i = (gx as usize).min(self.n - 2); // gx >= 0: truncation is floor
        let j = (gy as usize).min(self.n - 2);
        (i, j, gx - i as f64, gy - j as f64)
    }

    #[inline]
    fn bilinear(&self, grid: &[f32], x: f64, y: f64) -> f64 {
        let (i, j, s, t) = self.grid_coords(x, y);
        let k = j * self.n + i;
        let h00 = grid[k] as f64;
        let h10 = grid[k + 1] as f64;
        let h01 = grid[k + self.n] as f64;
        let h11 = grid[k + self.n + 1] as f64;
        let a = h00 + s * (h10 - h00);
        let b = h01 + s * (h11 - h01);
        a + t * (b - a)
    }

    /// Terrain height (with rocks) at a world point: bilinear interpolation of the nodes
    /// (clamped to the grid outside it), metres.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        self.bilinear(&self.height, x, y)
    }

    /// Height of the terrain *without* rocks and pebbles (the local ground rocks stand on).
    pub fn ground_height_at(&self, x: f64, y: f64) -> f64 {
        self.bilinear(&self.ground, x, y)
    }

    /// Central-difference gradient `(dh/dx, dh/dy)` at node `(i, j)` (one-sided at the border).
    #[inline]
    pub fn node_gradient(&self, i: usize, j: usize) -> [f64; 2] {
        node_gradient(&self.height, self.n, self.cell, i, j)
    }

    /// Surface gradient `(dh/dx, dh/dy)` at a world point: bilinear interpolation of the node
    /// central-difference gradients (the smooth normal the renderer shades with).
    pub fn gradient_at(&self, x: f64, y: f64) -> [f64; 2] {
        let (i, j, s, t) = self.grid_coords(x, y);
        let g00 = self.node_gradient(i, j);
        let g10 = self.node_gradient(i + 1, j);
        let g01 = self.node_gradient(i, j + 1);
        let g11 = self.node_gradient(i + 1, j + 1);
        let mut g = [0.0; 2];
        for c in 0..2 {
            let a = g00[c] + s * (g10[c] - g00[c]);
            let b = g01[c] + s * (g11[c] - g01[c]);
            g[c] = a + t * (b - a);
        }
        g
    }

    /// Unit upward surface normal at a world point, from [`World::gradient_at`].
    pub fn normal_at(&self, x: f64, y: f64) -> [f64; 3] {
        let g = self.gradient_at(x, y);
        let l = (g[0] * g[0] + g[1] * g[1] + 1.0).sqrt();
        [-g[0] / l, -g[1] / l, 1.0 / l]
    }

    /// True slope at a world point, degrees: `atan(|gradient_at|)` (libm `atan`).
    pub fn true_slope_deg_at(&self, x: f64, y: f64) -> f64 {
        let g = self.gradient_at(x, y);
        (g[0] * g[0] + g[1] * g[1]).sqrt().atan().to_degrees()
    }

    /// Index of the node nearest to a world point (clamped to the grid).
    #[inline]
    pub fn nearest_node(&self, x: f64, y: f64) -> usize {
        let last = (self.n - 1) as f64;
        let gx = ((x - self.origin) * self.inv_cell).clamp(0.0, last).round() as usize;
        let gy = ((y - self.origin) * self.inv_cell).clamp(0.0, last).round() as usize;
        gy * self.n + gx
    }

    /// Material of the node nearest to a world point.
    pub fn material_at(&self, x: f64, y: f64) -> Material {
        Material::from_byte(self.material[self.nearest_node(x, y)])
    }

    /// AI4Mars semantic id at a world point (nearest node).
    pub fn semantic_at(&self, x: f64, y: f64) -> u8 {
        self.material[self.nearest_node(x, y)] & 0x03
    }

    /// Fraction of nodes per semantic class `[soil, bedrock, sand, big rock]`.
    pub fn class_fractions(&self) -> [f64; 4] {
        let mut c = [0usize; 4];
        for &m in &self.material {
            c[(m & 3) as usize] += 1;
        }
        let t = self.material.len() as f64;
        [
            c[0] as f64 / t,
            c[1] as f64 / t,
            c[2] as f64 / t,
            c[3] as f64 / t,
        ]
    }

    /// A rover pose `(x, y, yaw_deg)` for a dataset frame: near a random edge of the world,
    /// facing inwards (+-35 deg), on ground that is not a rock and not steeper than 15 deg, so that
    /// a navigation camera sees about 35 m of terrain before the world edge. Deterministic.
    pub fn random_rover_pose(&self, seed: u64) -> (f64, f64, f64) {
        let mut r = SplitMix64::new(mix64(seed ^ 0x0A0E_D05E));
        let half = self.params.size_m / 2.0;
        let inset = 3.0f64.min(half * 0.5);
        let mut best = (0.0, 0.0, 0.0);
        for attempt in 0..64 {
            let edge = r.below(4);
            let along = r.range(-0.5 * half, 0.5 * half);
            let (x, y, yaw0) = match edge {
                0 => (-half + inset, along, 0.0),
                1 => (half - inset, along, 180.0),
                2 => (along, -half + inset, 90.0),
                _ => (along, half - inset, -90.0),
            };
            let yaw = yaw0 + r.range(-35.0, 35.0);
            best = (x, y, yaw);
            let m = self.material_at(x, y);
            let flat = (self.height_at(x, y) - self.ground_height_at(x, y)).abs() < 0.01;
            if attempt == 63
                || (!m.small_rock
                    && m.semantic != SEM_BIG_ROCK
                    && flat
                    && self.true_slope_deg_at(x, y) < 15.0)
            {
                break;
            }
        }
        best
    }

    /// Per-node access used by the renderer: corner heights of cell `(i, j)`.
    #[inline]
    pub(crate) fn cell_corners(&self, i: usize, j: usize) -> [f64; 4] {
        let k = j * self.n + i;
        [
            self.height[k] as f64,
            self.height[k + 1] as f64,
            self.height[k + self.n] as f64,
            self.height[k + self.n + 1] as f64,
        ]
    }

    /// `(material byte, tone)` of the four nodes of the cell containing `(x, y)` and the bilinear
    /// weights, for texture blending.
    #[inline]
    pub(crate) fn cell_materials(&self, x: f64, y: f64) -> ([u8; 4], [u8; 4], [f64; 4]) {
        let (i, j, s, t) = self.grid_coords(x, y);
        let k = j * self.n + i;
        let ks = [k, k + 1, k + self.n, k + self.n + 1];
        let w = [(1.0 - s) * (1.0 - t), s * (1.0 - t), (1.0 - s) * t, s * t];
        (ks.map(|k| self.material[k]), ks.map(|k| self.tone[k]), w)
    }
}

struct RockShape {
    a: f64,
    b: f64,
    c: f64,
    s: f64,
    height: f64,
    burial: f64,
    k: f64,
    harm: [f64; 4],
    facet: f64,
    /// Cutting planes `(nx, ny, c)`: the top is clipped to `base + height * (c - (nx u + ny v) / a)`,
    /// which gives flat facets and edges. Unused planes have `c = inf`.
    planes: [[f64; 3]; 4],
    seed: u64,
    tone: u8,
}

#[inline]
fn node_gradient(h: &[f32], n: usize, cell: f64, i: usize, j: usize) -> [f64; 2] {
    let at = |i: usize, j: usize| h[j * n + i] as f64;
    let (il, ir) = (i.saturating_sub(1), (i + 1).min(n - 1));
    let (jl, jr) = (j.saturating_sub(1), (j + 1).min(n - 1));
    let gx = (at(ir, j) - at(il, j)) / ((ir - il) as f64 * cell);
    let gy = (at(i, jr) - at(i, jl)) / ((jr - jl) as f64 * cell);
    [gx, gy]
}

fn slope_grid(h: &[f32], n: usize, cell: f64) -> Vec<f32> {
    let mut out = vec![0f32; n * n];
    out.par_chunks_mut(n).enumerate().for_each(|(j, row)| {
        for (i, o) in row.iter_mut().enumerate() {
            let g = node_gradient(h, n, cell, i, j);
            *o = (g[0] * g[0] + g[1] * g[1]).sqrt().atan().to_degrees() as f32; // libm atan
        }
    });
    out
}

fn build_pyramid(h: &[f32], n: usize) -> MaxPyramid {
    let cw = n - 1;
    let mut l0 = vec![0f32; cw * cw];
    l0.par_chunks_mut(cw).enumerate().for_each(|(j, row)| {
        for (i, o) in row.iter_mut().enumerate() {
            let k = j * n + i;
            *o = h[k].max(h[k + 1]).max(h[k + n]).max(h[k + n + 1]);
        }
    });
    let mut levels = vec![(cw, cw, l0)];
    while {
        let (w, hh, _) = &levels[levels.len() - 1];
        *w > 1 || *hh > 1
    } {
        let (w, hh, prev) = &levels[levels.len() - 1];
        let (w, hh) = (*w, *hh);
        let nw = w.div_ceil(2);
        let nh = hh.div_ceil(2);
        let mut next = vec![f32::NEG_INFINITY; nw * nh];
        for j in 0..hh {
            for i in 0..w {
                let o = &mut next[(j / 2) * nw + i / 2];
                *o = o.max(prev[j * w + i]);
            }
        }
        levels.push((nw, nh, next));
    }
    MaxPyramid { levels }
}

/// Stateless per-point hash in `[0, 1)` for render-time texture grain (exposed for the renderer).
#[inline]
pub(crate) fn grain(seed: u64, x: f64, y: f64, scale: f64) -> f64 {
    unit(hash2(seed, ifloor(x * scale), ifloor(y * scale)))
}
