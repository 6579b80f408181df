//! Ray-marching renderer of a [`World`]: RGB, planar depth, semantic labels, true slope.
//!
//! # Per pixel
//!
//! 1. The primary ray of pixel `(u, v)` (centre at integer coordinates) is traced through the
//!    bilinear heightfield with a max-height pyramid ([`World::pyramid`]) for empty-space skipping;
//!    inside a grid cell the ray/bilinear-patch intersection is solved exactly (the patch height
//!    along a ray is quadratic in the ray parameter), so no bisection is needed and thin peaks are
//!    not stepped over.
//! 2. Shading: `albedo * (sun * max(0, n.l) * visibility + sky_ambient * sky(n_z))`, where
//!    `visibility` is 0 or 1 from a shadow ray towards the sun over the same pyramid (hard
//!    shadows), then dust haze `exp(-haze * range)` towards the sky colour, exposure, a soft
//!    shoulder tone curve and sRGB-like gamma `1/2.2`, quantised to u8.
//! 3. Albedo: per-world [`Palette`] colours per material, blended bilinearly over the four nodes of
//!    the cell, modulated by the node tone (ripple crests, bedrock layers, rock tint) and by
//!    world-space noise at several scales (shared by all materials); rock tops and bedrock carry
//!    dust that pulls them towards the soil colour.
//!
//! # Outputs and "no return"
//!
//! A pixel has **no return** when its ray goes to the sky, leaves the world without hitting it,
//! or hits beyond [`RenderOptions::max_range_m`] (Euclidean range from the optical centre), or its
//! (noisy) depth rounds outside `1..=65535` mm. No-return pixels have `depth_mm = 0`,
//! `semantic = 255`, `true_slope_deg = NaN` and NaN geometry. Terrain beyond the range is still
//! drawn in the RGB image (as AI4Mars leaves far terrain unlabelled), sky pixels get the sky
//! colour, rays leaving the world edge below the horizon get a hazy far-ground colour.
//!
//! Depth is planar (optical z) in millimetres, rounded to nearest. Optional stereo-like noise:
//! `z + depth_noise_per_m2 * z^2 * g` with `g` an approximately standard-normal value hashed from
//! `(noise_seed, u, v)`.
//!
//! # Determinism
//!
//! Every pixel is computed independently from the world, the camera, the lighting and the
//! options; rows are rendered in parallel with rayon and gathered in order, so the frame is
//! byte-identical for any thread count. libm functions used: `powf` (gamma, palette), `exp`
//! (haze, tone curve), `atan` (slope), `sin`/`cos` (sun direction, camera).

use rayon::prelude::*;

use super::camera::SimCamera;
use super::light::Lighting;
use super::noise::{fbm, gauss, gradient_noise, hash3, lerp, mix64, smoothstep, SplitMix64};
use super::terrain::{grain, World, SEM_BEDROCK, SEM_BIG_ROCK, SEM_NONE, SEM_SAND, SEM_SOIL};

/// Rendering options.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Hits farther than this (Euclidean range from the optical centre) are "no return"
    /// (default 40 m, as the analytic scene).
    pub max_range_m: f64,
    /// Cast shadow rays (default true).
    pub shadows: bool,
    /// Stereo-like depth noise: standard deviation `depth_noise_per_m2 * z^2` metres at planar depth
    /// `z` (default 0 = exact depth; ~4e-4 /m resembles a 42 cm-baseline navcam pair).
    pub depth_noise_per_m2: f64,
    /// Seed of the depth noise.
    pub noise_seed: u64,
    /// Fill [`RenderedFrame::hit_m`] and [`RenderedFrame::normal`] (default true).
    pub keep_geometry: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            max_range_m: 40.0,
            shadows: true,
            depth_noise_per_m2: 0.0,
            noise_seed: 0,
            keep_geometry: true,
        }
    }
}

/// Counters of one render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Primary rays (one per pixel).
    pub primary_rays: u64,
    /// Shadow rays cast (lit-facing hits only, when shadows are on).
    pub shadow_rays: u64,
    /// Traversal steps of all rays (pyramid nodes visited).
    pub steps: u64,
}

/// One rendered frame; all images row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderedFrame {
    pub width: usize,
    pub height: usize,
    /// 8-bit RGB, interleaved, `width * height * 3`.
    pub rgb: Vec<u8>,
    /// Planar depth in millimetres, 0 = no return.
    pub depth_mm: Vec<u16>,
    /// AI4Mars semantic ids (0 soil, 1 bedrock, 2 sand, 3 big rock, 255 none).
    pub semantic: Vec<u8>,
    /// True slope of the terrain at the hit (degrees, [`World::true_slope_deg_at`]); NaN for no
    /// return.
    pub true_slope_deg: Vec<f32>,
    /// World hit points (metres), NaN for no return; empty unless `keep_geometry`.
    pub hit_m: Vec<[f32; 3]>,
    /// Unit surface normals at the hits (world frame), NaN for no return; empty unless
    /// `keep_geometry`.
    pub normal: Vec<[f32; 3]>,
    pub stats: RenderStats,
}

/// Linear-RGB albedos of one world. Jittered per world from its seed so that class colours move
/// between scenes (and overlap across the dataset).
#[derive(Clone, Debug, PartialEq)]
pub struct Palette {
    pub soil: [f64; 3],
    pub sand: [f64; 3],
    pub bedrock: [f64; 3],
    pub rock: [f64; 3],
    /// Dust colour (fine bright dust: what dusty surfaces tend to).
    pub dust: [f64; 3],
    /// How dusty bedrock is, 0..1 (towards `dust`).
    pub bedrock_dust: f64,
    /// How dusty rock tops are, 0..1.
    pub rock_dust: f64,
    /// Sky colour at the horizon and at the zenith (linear, before exposure).
    pub sky_horizon: [f64; 3],
    pub sky_zenith: [f64; 3],
    seed: u64,
}

fn srgb8_to_lin(c: [f64; 3]) -> [f64; 3] {
    c.map(|v| (v / 255.0).powf(2.2)) // libm powf
}

impl Palette {
    /// The palette of `world` (from its seed).
    pub fn for_world(world: &World) -> Palette {
        let mut r = SplitMix64::new(mix64(world.params.seed ^ 0xC010_0125));
        // A per-world global tint (dust colour, white balance) common to every material.
        let tint = [r.range(0.92, 1.08), r.range(0.92, 1.05), r.range(0.85, 1.1)];
        let jit = |r: &mut SplitMix64, c: [f64; 3], a: f64| {
            let b = r.range(1.0 - a, 1.0 + a);
            let h = [
                r.range(-a, a) * 0.5,
                r.range(-a, a) * 0.5,
                r.range(-a, a) * 0.5,
            ];
            [
                c[0] * b * (1.0 + h[0]),
                c[1] * b * (1.0 + h[1]),
                c[2] * b * (1.0 + h[2]),
            ]
        };
        let soil = jit(&mut r, [182.0, 122.0, 78.0], 0.12);
        // Sand: from dark basaltic (Bagnold-like) to dust-coated (looks like soil).
        let sand_t = r.next_f64();
        let sand = jit(
            &mut r,
            [
                lerp(112.0, 178.0, sand_t),
                lerp(84.0, 120.0, sand_t),
                lerp(66.0, 80.0, sand_t),
            ],
            0.1,
        );
        let bedrock = jit(&mut r, [168.0, 140.0, 112.0], 0.12);
        let rock = jit(&mut r, [92.0, 76.0, 64.0], 0.15);
        let dust = jit(&mut r, [196.0, 140.0, 92.0], 0.06);
        let bedrock_dust = r.range(0.1, 0.75);
        let rock_dust = r.range(0.1, 0.6);
        let sky_horizon = jit(&mut r, [222.0, 180.0, 140.0], 0.06);
        let sky_zenith = jit(&mut r, [150.0, 112.0, 86.0], 0.08);
        let t = |c: [f64; 3]| {
            let l = srgb8_to_lin(c);
            [l[0] * tint[0], l[1] * tint[1], l[2] * tint[2]]
        };
        Palette {
            soil: t(soil),
            sand: t(sand),
            bedrock: t(bedrock),
            rock: t(rock),
            dust: t(dust),
            bedrock_dust,
            rock_dust,
            sky_horizon: srgb8_to_lin(sky_horizon),
            sky_zenith: srgb8_to_lin(sky_zenith),
            seed: r.next_u64(),
        }
    }

    /// Albedo of one node's material (before world-space noise), `n_z` the normal's z.
    fn node_albedo(&self, mat: u8, tone: u8, nz: f64, dust_var: f64) -> [f64; 3] {
        let sem = mat & 3;
        let small_rock = mat & 0x80 != 0;
        let tn = (tone as f64 - 128.0) / 128.0; // -1..1
        if sem == SEM_BIG_ROCK || small_rock {
            let k = 0.8 + 0.35 * tn;
            let dusty = (self.rock_dust * nz * nz * (0.6 + 0.8 * dust_var)).clamp(0.0, 0.9);
            return mix(scale(self.rock, k), self.dust, dusty);
        }
        match sem {
            SEM_BEDROCK => {
                let k = 1.0 + 0.2 * tn;
                let d = (self.bedrock_dust * (0.5 + dust_var)).clamp(0.0, 0.95);
                mix(scale(self.bedrock, k), self.dust, d)
            }
            SEM_SAND => {
                // Ripple crests and dust-coated patches are brighter.
                let crest = smoothstep(0.2, 0.9, tn);
                mix(scale(self.sand, 1.0 + 0.12 * tn), self.dust, 0.35 * crest)
            }
            _ => scale(
                mix(self.soil, self.dust, 0.3 * (dust_var - 0.3).max(0.0)),
                1.0 + 0.1 * tn,
            ),
        }
    }
}

#[inline]
fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        lerp(a[0], b[0], t),
        lerp(a[1], b[1], t),
        lerp(a[2], b[2], t),
    ]
}

#[inline]
fn scale(a: [f64; 3], k: f64) -> [f64; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// Ray traversal over the world's max pyramid.
struct Tracer<'a> {
    world: &'a World,
    levels: &'a [(usize, usize, Vec<f32>)],
    top: usize,
    cells: f64,
    origin: f64,
    inv_cell: f64,
    hmax: f64,
    hmin: f64,
}

const EPS_T: f64 = 1e-6;

impl<'a> Tracer<'a> {
    fn new(world: &'a World) -> Tracer<'a> {
        let levels = &world.pyramid().levels;
        let (lo, hi) = world.height_range();
        Tracer {
            world,
            levels,
            top: levels.len() - 1,
            cells: (world.nodes_per_side() - 1) as f64,
            origin: world.origin_m(),
            inv_cell: 1.0 / world.cell_m(),
            hmax: hi as f64,
            hmin: lo as f64,
        }
    }

    /// First intersection of `o + t d` (t in `[t_min, t_max]`) with the terrain (front to back, so
    /// the first found is the nearest; shadow rays use the same). Returns the ray parameter.
    fn trace(
        &self,
        o: [f64; 3],
        d: [f64; 3],
        t_min: f64,
        t_max: f64,
        steps: &mut u64,
    ) -> Option<f64> {
        let ox = (o[0] - self.origin) * self.inv_cell;
        let oy = (o[1] - self.origin) * self.inv_cell;
        let dx = d[0] * self.inv_cell;
        let dy = d[1] * self.inv_cell;
        let (oz, dz) = (o[2], d[2]);
        let mut t0 = t_min;
        let mut t1 = t_max;
        // Clip to the grid's xy extent.
        for (p, dp) in [(ox, dx), (oy, dy)] {
            if dp == 0.0 {
                if p < 0.0 || p > self.cells {
                    return None;
                }
            } else {
                let a = (0.0 - p) / dp;
                let b = (self.cells - p) / dp;
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        // Clip to the height range.
        if dz == 0.0 {
            if oz > self.hmax {
                return None;
            }
        } else {
            let a = (self.hmax - oz) / dz;
            let b = (self.hmin - 1e-3 - oz) / dz;
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        if t0 > t1 {
            return None;
        }
        let mut t = t0;
        let mut level = self.top.min(8);
        let (sx, sy) = (dx > 0.0, dy > 0.0);
        while t < t1 {
            *steps += 1;
            let te = t + EPS_T;
            let px = ox + dx * te;
            let py = oy + dy * te;
            let size = (1usize << level) as f64;
            let inv_size = 1.0 / size; // exact: a power of two
            let (w, h, ref vals) = self.levels[level];
            // px, py >= 0 up to rounding: truncation is floor.
            let ix = ((px * inv_size).max(0.0) as usize).min(w - 1);
            let iy = ((py * inv_size).max(0.0) as usize).min(h - 1);
            let bx0 = ix as f64 * size;
            let by0 = iy as f64 * size;
            let bx1 = (bx0 + size).min(self.cells);
            let by1 = (by0 + size).min(self.cells);
            let tx = if dx != 0.0 {
                ((if sx { bx1 } else { bx0 }) - ox) / dx
            } else {
                f64::INFINITY
            };
            let ty = if dy != 0.0 {
                ((if sy { by1 } else { by0 }) - oy) / dy
            } else {
                f64::INFINITY
            };
            let t_exit = tx.min(ty).min(t1).max(te);
            let z_lo = (oz + dz * t).min(oz + dz * t_exit);
            let skip = z_lo > vals[iy * w + ix] as f64;
            if !skip && level > 0 {
                level -= 1;
                continue;
            }
            if !skip {
                if let Some(th) = self.cell_hit(ix, iy, ox, oy, dx, dy, oz, dz, t, t_exit) {
                    return Some(th);
                }
            }
            t = t_exit;
            // Go up a level only when the ray leaves the parent node.
            if level < self.top {
                let (nix, niy) = if tx <= ty {
                    (if sx { ix + 1 } else { ix.wrapping_sub(1) }, iy)
                } else {
                    (ix, if sy { iy + 1 } else { iy.wrapping_sub(1) })
                };
                if (nix >> 1) != (ix >> 1) || (niy >> 1) != (iy >> 1) {
                    level += 1;
                }
            }
        }
        None
    }

    /// Exact intersection of the ray segment `[ta, tb]` with the bilinear patch of cell `(i, j)`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn cell_hit(
        &self,
        i: usize,
        j: usize,
        ox: f64,
        oy: f64,
        dx: f64,
        dy: f64,
        oz: f64,
        dz: f64,
        ta: f64,
        tb: f64,
    ) -> Option<f64> {
        let [h00, h10, h01, h11] = self.world.cell_corners(i, j);
        let a = h00;
        let b = h10 - h00;
        let c = h01 - h00;
        let dd = h00 - h10 - h01 + h11;
        let sa = ox + dx * ta - i as f64;
        let ra = oy + dy * ta - j as f64;
        let za = oz + dz * ta;
        let cc = za - (a + b * sa + c * ra + dd * sa * ra);
        if cc <= 0.0 {
            return Some(ta);
        }
        let bb = dz - (b * dx + c * dy + dd * (sa * dy + ra * dx));
        let aa = -dd * dx * dy;
        let tau_max = tb - ta;
        let root = if aa.abs() < 1e-12 {
            if bb < 0.0 {
                Some(-cc / bb)
            } else {
                None
            }
        } else {
            let disc = bb * bb - 4.0 * aa * cc;
            if disc < 0.0 {
                None
            } else {
                let sq = disc.sqrt();
                let q = -0.5 * (bb + if bb >= 0.0 { sq } else { -sq });
                let r1 = if q != 0.0 { cc / q } else { f64::INFINITY };
                let r2 = q / aa;
                let (lo, hi) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
                if lo >= 0.0 {
                    Some(lo)
                } else if hi >= 0.0 {
                    Some(hi)
                } else {
                    None
                }
            }
        };
        match root {
            Some(tau) if tau <= tau_max => Some(ta + tau.max(0.0)),
            _ => None,
        }
    }
}

struct PixelOut {
    rgb: [u8; 3],
    depth: u16,
    sem: u8,
    slope: f32,
    hit: [f32; 3],
    normal: [f32; 3],
}

const NAN3: [f32; 3] = [f32::NAN; 3];

/// Soft-shoulder tone curve and gamma 1/2.2 to u8 (libm `exp`, `powf`).
#[inline]
fn to_u8(v: f64) -> u8 {
    // Linear up to 0.8, then a smooth shoulder towards 1.
    let x = if v < 0.8 {
        v.max(0.0)
    } else {
        1.0 - 0.2 * (-(v - 0.8) / 0.2).exp()
    };
    (x.powf(1.0 / 2.2) * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

struct Shader<'a> {
    world: &'a World,
    pal: Palette,
    sun: [f64; 3],
    light: &'a Lighting,
    sun_col: [f64; 3],
    amb_col: [f64; 3],
}

impl Shader<'_> {
    fn sky(&self, d: [f64; 3]) -> [f64; 3] {
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let up = (d[2] / l).max(0.0);
        let t = (1.0 - up).powi(3);
        let base = mix(self.pal.sky_zenith, self.pal.sky_horizon, t);
        // Forward scattering glow around the sun (bluish at its core, as seen from Mars).
        let cosg = ((d[0] * self.sun[0] + d[1] * self.sun[1] + d[2] * self.sun[2]) / l).max(0.0);
        let g = cosg.powi(16) * 0.5;
        let s = 0.9 * self.light.sun_intensity.min(1.2);
        [
            (base[0] + g * 0.8) * s,
            (base[1] + g * 0.85) * s,
            (base[2] + g * 1.0) * s,
        ]
    }

    /// Linear surface albedo at a hit.
    fn albedo(&self, x: f64, y: f64, z: f64, n: [f64; 3]) -> [f64; 3] {
        let nz = n[2];
        let seed = self.pal.seed;
        let (mats, tones, w) = self.world.cell_materials(x, y);
        let dust_var = 0.5 + 0.5 * fbm(seed ^ 3, x, y, 6.0, 2, 0.5);
        let mut a = [0.0; 3];
        for k in 0..4 {
            if w[k] == 0.0 {
                continue;
            }
            let c = self.pal.node_albedo(mats[k], tones[k], nz, dust_var);
            a[0] += w[k] * c[0];
            a[1] += w[k] * c[1];
            a[2] += w[k] * c[2];
        }
        // World-space noise shared by all materials: patches (5 m), blotches (0.5 m), grain (1 cm),
        // mottle (5 cm). The fine terms are sampled triplanar on steep faces (so they do not
        // stretch down crater walls and rock faces).
        let big = 0.16 * fbm(seed, x, y, 5.0, 2, 0.5);
        let fine = |a: f64, b: f64| {
            (
                0.10 * fbm(seed ^ 1, a, b, 0.5, 2, 0.5),
                0.2 * (grain(seed ^ 2, a, b, 100.0) - 0.5),
                0.09 * gradient_noise(seed ^ 4, a * 18.0, b * 18.0),
            )
        };
        let (mut mid, mut g, mut mottle) = (0.0, 0.0, 0.0);
        let wz = if nz > 0.8 {
            1.0
        } else {
            smoothstep(0.5, 0.8, nz)
        };
        if wz > 0.0 {
            let (a, b, c) = fine(x, y);
            mid += wz * a;
            g += wz * b;
            mottle += wz * c;
        }
        if wz < 1.0 {
            let (nx, ny) = (n[0].abs(), n[1].abs());
            let wx = (1.0 - wz) * nx / (nx + ny + 1e-12);
            let (a1, b1, c1) = fine(y + 17.0, z);
            let (a2, b2, c2) = fine(x - 29.0, z);
            mid += wx * a1 + (1.0 - wz - wx) * a2;
            g += wx * b1 + (1.0 - wz - wx) * b2;
            mottle += wx * c1 + (1.0 - wz - wx) * c2;
        }
        let k = (1.0 + big + mid + g + mottle).max(0.2);
        // A slight hue wander so a colour threshold cannot rely on the ratio of channels either.
        let hue = 0.06 * fbm(seed ^ 5, x, y, 3.0, 2, 0.5);
        [a[0] * k * (1.0 + hue), a[1] * k, a[2] * k * (1.0 - hue)]
    }
}

/// Renders `world` as seen by `camera` under `lighting`. Uses the current rayon pool; the result
/// does not depend on its size.
pub fn render(
    world: &World,
    camera: &SimCamera,
    lighting: &Lighting,
    options: &RenderOptions,
) -> RenderedFrame {
    let (w, h) = (camera.width, camera.height);
    let tracer = Tracer::new(world);
    let pal = Palette::for_world(world);
    let warm = 1.0 - 0.25 * (1.0 - smoothstep(5.0, 25.0, lighting.sun_elevation_deg));
    let shader = Shader {
        world,
        sun: lighting.sun_direction(),
        light: lighting,
        sun_col: [
            lighting.sun_intensity,
            lighting.sun_intensity * (0.96 * warm + 0.04),
            lighting.sun_intensity * (0.9 * warm + 0.02),
        ],
        amb_col: {
            let s = lighting.sky_ambient * lighting.sun_intensity.min(1.2) * 1.6;
            [
                s * pal.sky_horizon[0],
                s * pal.sky_horizon[1],
                s * pal.sky_horizon[2],
            ]
        },
        pal,
    };
    let rows: Vec<(Vec<PixelOut>, RenderStats)> = (0..h)
        .into_par_iter()
        .map(|v| {
            let mut st = RenderStats::default();
            let row = (0..w)
                .map(|u| render_pixel(&tracer, &shader, camera, options, u, v, &mut st))
                .collect();
            (row, st)
        })
        .collect();

    let keep = options.keep_geometry;
    let mut f = RenderedFrame {
        width: w,
        height: h,
        rgb: Vec::with_capacity(w * h * 3),
        depth_mm: Vec::with_capacity(w * h),
        semantic: Vec::with_capacity(w * h),
        true_slope_deg: Vec::with_capacity(w * h),
        hit_m: Vec::with_capacity(if keep { w * h } else { 0 }),
        normal: Vec::with_capacity(if keep { w * h } else { 0 }),
        stats: RenderStats::default(),
    };
    for (row, st) in rows {
        f.stats.primary_rays += st.primary_rays;
        f.stats.shadow_rays += st.shadow_rays;
        f.stats.steps += st.steps;
        for p in row {
            f.rgb.extend_from_slice(&p.rgb);
            f.depth_mm.push(p.depth);
            f.semantic.push(p.sem);
            f.true_slope_deg.push(p.slope);
            if keep {
                f.hit_m.push(p.hit);
                f.normal.push(p.normal);
            }
        }
    }
    f
}

fn render_pixel(
    tr: &Tracer,
    sh: &Shader,
    cam: &SimCamera,
    opt: &RenderOptions,
    u: usize,
    v: usize,
    st: &mut RenderStats,
) -> PixelOut {
    st.primary_rays += 1;
    let light = sh.light;
    let d = cam.ray_dir(u as f64, v as f64);
    let dl = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let o = cam.optical_to_world.translation_m;
    let exposure = light.exposure;
    // Trace a bit beyond the label range so far terrain is still drawn.
    let t_draw = (opt.max_range_m * 2.0).max(80.0) / dl;
    let hit = tr.trace(o, d, 1e-4, t_draw, &mut st.steps);
    let none = |c: [f64; 3]| PixelOut {
        rgb: [
            to_u8(c[0] * exposure),
            to_u8(c[1] * exposure),
            to_u8(c[2] * exposure),
        ],
        depth: 0,
        sem: SEM_NONE,
        slope: f32::NAN,
        hit: NAN3,
        normal: NAN3,
    };
    let Some(t) = hit else {
        if d[2] >= 0.0 {
            return none(sh.sky(d));
        }
        // Left the world below the horizon: hazy far ground.
        let far = mix(scale(sh.pal.soil, 0.6), sh.sky(d), 0.55);
        return none(far);
    };
    let p = [o[0] + d[0] * t, o[1] + d[1] * t, o[2] + d[2] * t];
    let g = sh.world.gradient_at(p[0], p[1]);
    let gl = (g[0] * g[0] + g[1] * g[1] + 1.0).sqrt();
    let n = [-g[0] / gl, -g[1] / gl, 1.0 / gl];
    let sun = sh.sun;
    let ndl = n[0] * sun[0] + n[1] * sun[1] + n[2] * sun[2];
    let mut vis = 0.0;
    if ndl > 0.0 {
        vis = 1.0;
        if opt.shadows {
            st.shadow_rays += 1;
            let so = [
                p[0] + n[0] * 0.003,
                p[1] + n[1] * 0.003,
                p[2] + n[2] * 0.003,
            ];
            if tr.trace(so, sun, 1e-4, 1e3, &mut st.steps).is_some() {
                vis = 0.0;
            }
        }
    }
    let alb = sh.albedo(p[0], p[1], p[2], n);
    let direct = ndl.max(0.0) * vis;
    // Sky irradiance: hemisphere term (tilted surfaces see less sky, some bounce from the ground).
    let sky = 0.55 + 0.45 * n[2];
    let mut c = [0.0; 3];
    for k in 0..3 {
        c[k] = alb[k] * (sh.sun_col[k] * direct + sh.amb_col[k] * sky);
    }
    let range = t * dl;
    if light.haze > 0.0 {
        let keep = (-light.haze * range).exp();
        let hz = sh.sky([d[0], d[1], 0.0]);
        for k in 0..3 {
            c[k] = c[k] * keep + hz[k] * 0.8 * (1.0 - keep);
        }
    }
    let rgb = [
        to_u8(c[0] * exposure),
        to_u8(c[1] * exposure),
        to_u8(c[2] * exposure),
    ];
    let mut z = t; // planar depth: optical z of the ray is 1 per unit t
    if opt.depth_noise_per_m2 > 0.0 {
        z += opt.depth_noise_per_m2
            * z
            * z
            * gauss(hash3(opt.noise_seed, u as i64, v as i64, 0x5DE9));
    }
    let mm = (z * 1000.0).round();
    if range > opt.max_range_m || !(1.0..=65535.0).contains(&mm) {
        return PixelOut {
            rgb,
            depth: 0,
            sem: SEM_NONE,
            slope: f32::NAN,
            hit: NAN3,
            normal: NAN3,
        };
    }
    PixelOut {
        rgb,
        depth: mm as u16,
        sem: sh.world.semantic_at(p[0], p[1]),
        slope: (g[0] * g[0] + g[1] * g[1]).sqrt().atan().to_degrees() as f32, // = World::true_slope_deg_at
        hit: [p[0] as f32, p[1] as f32, p[2] as f32],
        normal: [n[0] as f32, n[1] as f32, n[2] as f32],
    }
}

/// Majority downscale of a label image by the integer factor `k` (`w`, `h` multiples of `k`):
/// each output pixel takes the most frequent label of its `k x k` block; ties go to the smallest
/// id; 255 (none) is a label like any other (so a block that is mostly sky stays 255).
pub fn downscale_labels_majority(labels: &[u8], w: usize, h: usize, k: usize) -> Vec<u8> {
    assert!(
        k >= 1 && w.is_multiple_of(k) && h.is_multiple_of(k) && labels.len() == w * h,
        "bad label downscale shape"
    );
    let (ow, oh) = (w / k, h / k);
    let mut out = vec![0u8; ow * oh];
    let mut counts = [0u32; 256];
    for oy in 0..oh {
        for ox in 0..ow {
            for y in oy * k..(oy + 1) * k {
                for &l in &labels[y * w + ox * k..y * w + (ox + 1) * k] {
                    counts[l as usize] += 1;
                }
            }
            let mut best = 0usize;
            for id in 0..256 {
                if counts[id] > counts[best] {
                    best = id;
                }
            }
            out[oy * ow + ox] = best as u8;
            for y in oy * k..(oy + 1) * k {
                for &l in &labels[y * w + ox * k..y * w + (ox + 1) * k] {
                    counts[l as usize] = 0;
                }
            }
        }
    }
    out
}

/// Overlay colour of a semantic id: soil yellow, bedrock blue, sand green, big rock red, none
/// (sky / no return) shown without overlay.
pub fn semantic_colour(id: u8) -> Option<[u8; 3]> {
    match id {
        SEM_SOIL => Some([255, 210, 0]),
        SEM_BEDROCK => Some([30, 110, 255]),
        SEM_SAND => Some([40, 220, 60]),
        SEM_BIG_ROCK => Some([255, 20, 20]),
        _ => None,
    }
}

/// A contact sheet: for every frame `(rgb, semantic, width, height)` two tiles side by side, the
/// RGB image and the RGB image with a 45 % semantic colour overlay ([`semantic_colour`]), laid out
/// `cols` frames per row on a dark background with 4 px gaps. Frames wider than 256 px are
/// reduced by the smallest integer factor that brings them to 256 px or less (RGB by block
/// average, labels by [`downscale_labels_majority`]); frames that are not a multiple of that
/// factor are cropped to it.
pub fn contact_sheet(
    frames: &[(&[u8], &[u8], usize, usize)],
    cols: usize,
) -> regolith_io::png_io::RgbImage {
    use regolith_io::png_io::RgbImage;
    let cols = cols.max(1);
    let gap = 4;
    let tiles: Vec<(usize, usize, Vec<u8>, Vec<u8>)> = frames
        .iter()
        .map(|&(rgb, sem, w, h)| {
            let k = w.div_ceil(256).max(1);
            let (cw, ch) = (w / k * k, h / k * k);
            let (tw, th) = (cw / k, ch / k);
            let mut trgb = vec![0u8; tw * th * 3];
            for ty in 0..th {
                for tx in 0..tw {
                    let mut s = [0u32; 3];
                    for y in ty * k..(ty + 1) * k {
                        for x in tx * k..(tx + 1) * k {
                            for c in 0..3 {
                                s[c] += rgb[(y * w + x) * 3 + c] as u32;
                            }
                        }
                    }
                    for c in 0..3 {
                        trgb[(ty * tw + tx) * 3 + c] =
                            ((s[c] + (k * k / 2) as u32) / (k * k) as u32) as u8;
                    }
                }
            }
            let cropped: Vec<u8> = (0..ch)
                .flat_map(|y| sem[y * w..y * w + cw].iter().copied())
                .collect();
            let tsem = downscale_labels_majority(&cropped, cw, ch, k);
            (tw, th, trgb, tsem)
        })
        .collect();
    let tw = tiles.iter().map(|t| t.0).max().unwrap_or(1);
    let th = tiles.iter().map(|t| t.1).max().unwrap_or(1);
    let rows = frames.len().div_ceil(cols).max(1);
    let ncols = cols.min(frames.len().max(1));
    let width = ncols * (2 * tw + 2 * gap) + gap;
    let height = rows * (th + gap) + gap;
    let mut img = RgbImage::new(width, height, [24, 24, 24]);
    for (f, (w, h, rgb, sem)) in tiles.iter().enumerate() {
        let x0 = gap + (f % cols) * (2 * tw + 2 * gap);
        let y0 = gap + (f / cols) * (th + gap);
        for y in 0..*h {
            for x in 0..*w {
                let i = y * w + x;
                let c = [rgb[i * 3], rgb[i * 3 + 1], rgb[i * 3 + 2]];
                img.put(x0 + x, y0 + y, c);
                let o = match semantic_colour(sem[i]) {
                    Some(s) => {
                        let m = |a: u8, b: u8| ((a as u32 * 55 + b as u32 * 45 + 50) / 100) as u8;
                        [m(c[0], s[0]), m(c[1], s[1]), m(c[2], s[2])]
                    }
                    None => c,
                };
                img.put(x0 + tw + gap + x, y0 + y, o);
            }
        }
    }
    img
}
