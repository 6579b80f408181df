//! Roughness ground truth (paper Section 3.2.1) on analytic surfaces of known roughness, rendered
//! to planar depth (mm) by a small ray-caster in this file: a pinhole mast camera 1.8 m above a
//! heightfield, tilted down 30 deg.

use rayon::prelude::*;
use regolith_sim::roughness::*;

// ---------------------------------------------------------------------------------------------
// Analytic world and ray-caster (world: X forward, Y left, Z up; camera optical: x right, y down,
// z forward).

#[derive(Clone, Copy, Debug)]
enum Surface {
    /// z = z0 + gx x + gy y.
    Plane { gx: f64, gy: f64, z0: f64 },
    /// Spherical caps of height `h` and base radius `r` on z = 0, centres on a square grid of
    /// pitch `pitch` (>= 2 r) through the origin.
    Caps { h: f64, r: f64, pitch: f64 },
    /// z = amp sin(2 pi x / wl) sin(2 pi y / wl).
    Sine { amp: f64, wl: f64 },
    /// Ripples across the view: z = amp sin(2 pi x / wl).
    Ripple { amp: f64, wl: f64 },
}

impl Surface {
    fn height(&self, x: f64, y: f64) -> f64 {
        match *self {
            Surface::Plane { gx, gy, z0 } => z0 + gx * x + gy * y,
            Surface::Caps { h, r, pitch } => {
                if h <= 0.0 {
                    return 0.0;
                }
                let dx = x - (x / pitch).round() * pitch;
                let dy = y - (y / pitch).round() * pitch;
                let rho2 = dx * dx + dy * dy;
                if rho2 >= r * r {
                    return 0.0;
                }
                let rs = (r * r + h * h) / (2.0 * h);
                ((h - rs) + (rs * rs - rho2).sqrt()).max(0.0)
            }
            Surface::Sine { amp, wl } => {
                let k = 2.0 * std::f64::consts::PI / wl;
                amp * (k * x).sin() * (k * y).sin()
            }
            Surface::Ripple { amp, wl } => amp * (2.0 * std::f64::consts::PI * x / wl).sin(),
        }
    }
    fn bounds(&self) -> (f64, f64) {
        match *self {
            Surface::Plane { .. } => unreachable!(),
            Surface::Caps { h, .. } => (0.0, h.max(0.0)),
            Surface::Sine { amp, .. } | Surface::Ripple { amp, .. } => (-amp.abs(), amp.abs()),
        }
    }
    /// Horizontal march step, metres.
    fn step(&self) -> f64 {
        match *self {
            Surface::Plane { .. } => unreachable!(),
            Surface::Caps { r, .. } => (r / 16.0).min(0.01),
            Surface::Sine { wl, .. } | Surface::Ripple { wl, .. } => wl / 32.0,
        }
    }
}

struct Cam {
    k: Intrinsics,
    w: usize,
    h: usize,
    pos: [f64; 3],
    axes: [[f64; 3]; 3], // optical x, y, z in world
}

fn mast_cam(w: usize, h: usize, cam_h: f64, tilt_deg: f64, hfov_deg: f64) -> Cam {
    let f = (w as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
    let (s, c) = tilt_deg.to_radians().sin_cos();
    Cam {
        k: Intrinsics {
            fx: f,
            fy: f,
            cx: (w as f64 - 1.0) / 2.0,
            cy: (h as f64 - 1.0) / 2.0,
        },
        w,
        h,
        pos: [0.0, 0.0, cam_h],
        axes: [[0.0, -1.0, 0.0], [-s, 0.0, -c], [c, 0.0, -s]],
    }
}

const MAX_DEPTH_M: f64 = 25.0;

struct Frame {
    depth: Vec<u16>,
    /// True height of the surface at the hit point (NaN: no return).
    hit_h: Vec<f64>,
}

fn render(cam: &Cam, surf: &Surface) -> Frame {
    let rows: Vec<(Vec<u16>, Vec<f64>)> = (0..cam.h)
        .into_par_iter()
        .map(|v| {
            let mut drow = vec![0u16; cam.w];
            let mut hrow = vec![f64::NAN; cam.w];
            for u in 0..cam.w {
                let a = (u as f64 - cam.k.cx) / cam.k.fx;
                let b = (v as f64 - cam.k.cy) / cam.k.fy;
                let [ax, ay, az] = cam.axes;
                let d = [
                    ax[0] * a + ay[0] * b + az[0],
                    ax[1] * a + ay[1] * b + az[1],
                    ax[2] * a + ay[2] * b + az[2],
                ];
                // t is the planar depth: d has optical z component 1.
                if let Some(t) = cast(cam.pos, d, surf) {
                    if t > 0.0 && t <= MAX_DEPTH_M {
                        let z = (t * 1000.0).round();
                        if (1.0..=65535.0).contains(&z) {
                            drow[u] = z as u16;
                            hrow[u] = surf.height(cam.pos[0] + t * d[0], cam.pos[1] + t * d[1]);
                        }
                    }
                }
            }
            (drow, hrow)
        })
        .collect();
    let mut depth = Vec::with_capacity(cam.w * cam.h);
    let mut hit_h = Vec::with_capacity(cam.w * cam.h);
    for (d, h) in rows {
        depth.extend(d);
        hit_h.extend(h);
    }
    Frame { depth, hit_h }
}

fn cast(c: [f64; 3], d: [f64; 3], surf: &Surface) -> Option<f64> {
    if let Surface::Plane { gx, gy, z0 } = *surf {
        let den = d[2] - gx * d[0] - gy * d[1];
        if den.abs() < 1e-12 {
            return None;
        }
        let t = (z0 + gx * c[0] + gy * c[1] - c[2]) / den;
        return (t > 0.0).then_some(t);
    }
    let (lo, hi) = surf.bounds();
    if d[2] >= 0.0 {
        return None;
    }
    let t_in = ((hi - c[2]) / d[2]).max(0.0);
    let t_out = (lo - c[2]) / d[2];
    if t_in > MAX_DEPTH_M {
        return None;
    }
    let f = |t: f64| c[2] + t * d[2] - surf.height(c[0] + t * d[0], c[1] + t * d[1]);
    let dt = surf.step() / (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-9);
    let mut t0 = t_in;
    let mut t1 = t_in;
    loop {
        if f(t1) <= 0.0 {
            break;
        }
        if t1 >= t_out {
            return None;
        }
        t0 = t1;
        t1 = (t1 + dt).min(t_out);
    }
    for _ in 0..60 {
        let m = 0.5 * (t0 + t1);
        if f(m) > 0.0 {
            t0 = m;
        } else {
            t1 = m;
        }
    }
    Some(t1)
}

// ---------------------------------------------------------------------------------------------
// Helpers

fn cam512() -> Cam {
    mast_cam(512, 512, 1.8, 30.0, 90.0)
}

fn valid_count(h: &[usize; 5]) -> usize {
    h[0] + h[1] + h[2] + h[3]
}

/// Level histogram of the pixels whose true surface height is at least `min_h` (metres).
fn hist_where(frame: &Frame, map: &RoughnessMap, min_h: f64) -> [usize; 5] {
    let mut h = [0usize; 5];
    for (i, &l) in map.level.iter().enumerate() {
        if frame.hit_h[i] >= min_h {
            h[if l <= 3 { l as usize } else { 4 }] += 1;
        }
    }
    h
}

fn share(h: &[usize; 5], lv: usize) -> f64 {
    h[lv] as f64 / valid_count(h).max(1) as f64
}

fn share_at_least(h: &[usize; 5], lv: usize) -> f64 {
    h[lv..4].iter().sum::<usize>() as f64 / valid_count(h).max(1) as f64
}

/// Label / depth / roughness consistency checks common to every frame.
fn check_consistency(depth: &[u16], map: &RoughnessMap, p: &RoughnessParams) {
    assert_eq!(map.level.len(), depth.len());
    assert_eq!(map.roughness_mm.len(), depth.len());
    for (i, &z) in depth.iter().enumerate() {
        let r = map.roughness_mm[i];
        let l = map.level[i];
        if z == 0 {
            assert_eq!(l, LEVEL_NONE, "no-return pixel {i} must be 255");
            assert!(r.is_nan());
        }
        if l == LEVEL_NONE {
            assert!(r.is_nan());
        } else {
            assert!(z > 0);
            assert!(r >= 1.0, "roughness {r} below the 1 mm clamp");
            assert_eq!(l, level_of(r as f64, p));
        }
    }
    if p.method == Method::Footprint {
        assert!(map.patches.is_empty());
        return;
    }
    // The patches tile the image exactly once.
    let mut seen = vec![0u8; depth.len()];
    for fit in &map.patches {
        let pt = fit.patch;
        for y in pt.y0..pt.y0 + pt.h {
            for x in pt.x0..pt.x0 + pt.w {
                seen[y * map.width + x] += 1;
            }
        }
    }
    assert!(
        seen.iter().all(|&s| s == 1),
        "patches must cover every pixel exactly once"
    );
}

// ---------------------------------------------------------------------------------------------
// Tests

#[test]
fn level_of_boundaries() {
    let p = RoughnessParams::default();
    assert_eq!(p.method, Method::Footprint);
    assert_eq!(p.lv1_lv2_mm, 20.0);
    assert_eq!(level_of(0.0, &p), 0);
    assert_eq!(level_of(0.5, &p), 0);
    assert_eq!(level_of(1.0, &p), 0);
    assert_eq!(level_of(3.999, &p), 0);
    assert_eq!(level_of(4.0, &p), 1);
    assert_eq!(level_of(19.999, &p), 1);
    assert_eq!(level_of(20.0, &p), 2);
    assert_eq!(level_of(99.999, &p), 2);
    assert_eq!(level_of(100.0, &p), 3);
    assert_eq!(level_of(1e6, &p), 3);
    assert_eq!(level_of(f64::NAN, &p), LEVEL_NONE);
    let q = RoughnessParams {
        lv1_lv2_mm: 10.0,
        ..RoughnessParams::patch()
    };
    assert_eq!(level_of(9.999, &q), 1);
    assert_eq!(level_of(10.0, &q), 2);
}

#[test]
fn jacobi_eigen_solver() {
    let check = |m: [[f64; 3]; 3], expect: Option<[f64; 3]>| {
        let (vals, vecs) = sym3_eigen(m);
        assert!(vals[0] <= vals[1] && vals[1] <= vals[2]);
        let scale = m
            .iter()
            .flatten()
            .map(|x| x.abs())
            .fold(0.0, f64::max)
            .max(1e-300);
        for i in 0..3 {
            let v = vecs[i];
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-12);
            for r in 0..3 {
                let av = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
                assert!(
                    (av - vals[i] * v[r]).abs() < 1e-11 * scale,
                    "A v != lambda v: {m:?}"
                );
            }
            for j in 0..i {
                let dot: f64 = (0..3).map(|r| vecs[i][r] * vecs[j][r]).sum();
                assert!(dot.abs() < 1e-12);
            }
        }
        if let Some(e) = expect {
            for i in 0..3 {
                assert!((vals[i] - e[i]).abs() < 1e-11 * scale, "{vals:?} != {e:?}");
            }
        }
    };
    check(
        [[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]],
        Some([1.0, 2.0, 3.0]),
    );
    check(
        [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]],
        Some([1.0, 3.0, 5.0]),
    );
    check(
        [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]],
        Some([0.0, 0.0, 3.0]),
    );
    check([[0.0; 3]; 3], Some([0.0, 0.0, 0.0]));
    check(
        [[4.0, -2.0, 1e-9], [-2.0, 7.0, 3.0], [1e-9, 3.0, 1e-6]],
        None,
    );
    // Rotated diag(1e-6, 2, 1e4): a thin plane patch's covariance, very ill-conditioned.
    let (s, c) = 0.7f64.sin_cos();
    let (s2, c2) = 1.3f64.sin_cos();
    let r = [[c, -s * c2, s * s2], [s, c * c2, -c * s2], [0.0, s2, c2]];
    let d = [1e-6, 2.0, 1e4];
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum();
        }
    }
    check(m, Some(d));
}

#[test]
fn planes_are_lv0_everywhere() {
    let cam = cam512();
    let p = RoughnessParams::patch();
    let t = |deg: f64| deg.to_radians().tan();
    let planes = [
        (0.0, 0.0),
        (t(10.0), 0.0),
        (t(-10.0), 0.0),
        (t(25.0), 0.0),
        (t(-20.0), 0.0),
        (0.0, t(15.0)),
        (t(12.0), t(-18.0)),
        (t(40.0), 0.0),
    ];
    for &(gx, gy) in &planes {
        let frame = render(&cam, &Surface::Plane { gx, gy, z0: 0.0 });
        let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
        check_consistency(&frame.depth, &map, &p);
        let h = map.histogram();
        let n = valid_count(&h);
        assert!(
            n > cam.w * cam.h / 4,
            "plane ({gx}, {gy}): only {n} labelled pixels"
        );
        assert!(
            share(&h, 0) >= 0.99,
            "plane ({gx}, {gy}): LV0 share {} ({h:?})",
            share(&h, 0)
        );
        assert_eq!(h[3], 0, "plane ({gx}, {gy}) has LV3 pixels: {h:?}");
        let max_r = map
            .roughness_mm
            .iter()
            .filter(|r| !r.is_nan())
            .fold(0.0f32, |a, &b| a.max(b));
        eprintln!("plane gx={gx:.3} gy={gy:.3}: hist {h:?}, max r = {max_r:.2} mm");
    }
}

#[test]
fn no_return_is_255_and_sky_rows_stay_none() {
    let cam = cam512();
    let p = RoughnessParams::patch();
    // Flat ground: the top of the image (above the horizon and beyond 25 m) has no return.
    let mut frame = render(
        &cam,
        &Surface::Plane {
            gx: 0.0,
            gy: 0.0,
            z0: 0.0,
        },
    );
    assert!(
        frame.depth[..cam.w].iter().all(|&z| z == 0),
        "top row should be sky"
    );
    // A hole of no returns, and a sparse region with too few points for a plane.
    for y in 380..420 {
        for x in 100..180 {
            frame.depth[y * cam.w + x] = 0;
        }
    }
    let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    check_consistency(&frame.depth, &map, &p);
    // Patches with too few points are none.
    for fit in &map.patches {
        if fit.n_points < p.min_points {
            assert!(fit.plane.is_none());
        }
    }
    sparse_inputs_are_none(&cam, &p);
}

/// Inputs with no plane to fit are none under `p`: all depth invalid, fewer valid points than
/// `min_points` (16 x 16 image), and a single valid row (collinear points).
fn sparse_inputs_are_none(cam: &Cam, p: &RoughnessParams) -> Intrinsics {
    let zeros = vec![0u16; cam.w * cam.h];
    let map = roughness_from_depth(&zeros, cam.w, cam.h, &cam.k, p);
    assert!(map.level.iter().all(|&l| l == LEVEL_NONE));
    assert!(map.roughness_mm.iter().all(|r| r.is_nan()));
    let (w, h) = (16, 16);
    let mut d = vec![0u16; w * h];
    for i in 0..(p.min_points - 1) {
        d[i * 7 % (w * h)] = 2000;
    }
    let k = Intrinsics {
        fx: 20.0,
        fy: 20.0,
        cx: 7.5,
        cy: 7.5,
    };
    let map = roughness_from_depth(&d, w, h, &k, p);
    assert!(map.level.iter().all(|&l| l == LEVEL_NONE));
    let mut d = vec![0u16; w * h];
    for x in 0..w {
        d[5 * w + x] = 2000;
    }
    let q = RoughnessParams {
        min_points: 4,
        ..p.clone()
    };
    let map = roughness_from_depth(&d, w, h, &k, &q);
    assert!(map.level.iter().all(|&l| l == LEVEL_NONE));
    k
}

#[test]
fn patch_size_grows_for_closer_areas() {
    let cam = cam512();
    let p = RoughnessParams::patch();
    let frame = render(
        &cam,
        &Surface::Plane {
            gx: 0.0,
            gy: 0.0,
            z0: 0.0,
        },
    );
    let patches = tile_patches(&frame.depth, cam.w, cam.h, &cam.k, &p);
    // Band heights grow monotonically towards the bottom (closer) on flat ground, and match
    // patch_m * f / z at the band's depth within rounding and the fixed point's tolerance.
    let mut last_h = 0;
    let mut last_y0 = usize::MAX;
    for pt in &patches {
        if pt.y0 == last_y0 {
            continue;
        }
        last_y0 = pt.y0;
        let zc = frame.depth[(pt.y0 + pt.h / 2) * cam.w + cam.w / 2];
        if zc > 0 && pt.y0 + pt.h < cam.h {
            assert!(
                pt.h + 1 >= last_h,
                "band at {} shrinks: {} < {last_h}",
                pt.y0,
                pt.h
            );
            let expect = patch_side_px(Some(zc as f64 / 1000.0), cam.k.fy, &p) as f64;
            assert!(
                (pt.h as f64 - expect).abs() <= 0.15 * expect + 1.0,
                "band at {}: {} px, expected ~{expect}",
                pt.y0,
                pt.h
            );
            last_h = pt.h;
        }
    }
    let top = patches
        .iter()
        .find(|pt| frame.depth[pt.y0 * cam.w] > 0)
        .unwrap();
    let bottom = patches.last().unwrap();
    assert!(
        bottom.h >= 4 * top.h,
        "bottom {} vs top {}",
        bottom.h,
        top.h
    );
    assert_eq!(patch_side_px(Some(2.0), 256.0, &p), 128);
    let half = RoughnessParams {
        patch_m: 0.5,
        ..p.clone()
    };
    assert_eq!(patch_side_px(Some(2.0), 256.0, &half), 64);
    assert_eq!(patch_side_px(Some(2.0), 255.0, &half), 64); // 63.75 rounds up
    assert_eq!(patch_side_px(Some(100.0), 256.0, &p), p.min_patch_px);
    assert_eq!(patch_side_px(Some(0.01), 256.0, &p), p.max_patch_px);
    assert_eq!(patch_side_px(None, 256.0, &p), p.min_patch_px);
}

fn caps_frame(h_mm: f64, r: f64, pitch: f64) -> (Cam, Frame) {
    let cam = cam512();
    let frame = render(
        &cam,
        &Surface::Caps {
            h: h_mm / 1000.0,
            r,
            pitch,
        },
    );
    (cam, frame)
}

#[test]
fn bumps_of_known_height_give_the_expected_level() {
    let p = RoughnessParams::patch();
    // 10 mm bumps: the bump tops are LV1 (the plane sits near the mean height, ~2-3 mm above the
    // ground between bumps, which stays LV0).
    let (cam, frame) = caps_frame(10.0, 0.1, 0.3);
    let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    check_consistency(&frame.depth, &map, &p);
    let tops = hist_where(&frame, &map, 0.009);
    let all = map.histogram();
    eprintln!("H=10 mm: tops {tops:?}, all {all:?}");
    assert!(
        share(&tops, 1) >= 0.6,
        "10 mm tops should be mostly LV1: {tops:?}"
    );
    assert_eq!(all[3], 0);
    assert!(share(&all, 2) < 0.01, "{all:?}");

    // 50 mm bumps: LV2 at the tops.
    let (cam, frame) = caps_frame(50.0, 0.1, 0.3);
    let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    check_consistency(&frame.depth, &map, &p);
    let tops = hist_where(&frame, &map, 0.045);
    let all = map.histogram();
    eprintln!("H=50 mm: tops {tops:?}, all {all:?}");
    assert!(
        share(&tops, 2) >= 0.6,
        "50 mm tops should be mostly LV2: {tops:?}"
    );
    assert!(share(&all, 2) > 0.05, "{all:?}");

    // 300 mm rocks: LV3 at the rock points. Hemispheres (0.6 m wide): LV3 is the majority at the
    // tops; narrower rocks with steep flanks (0.4 m wide): LV3 for most of the tops.
    let (cam, frame) = caps_frame(300.0, 0.3, 1.2);
    let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    check_consistency(&frame.depth, &map, &p);
    let tops = hist_where(&frame, &map, 0.2);
    eprintln!("H=300 mm r=0.3 m: tops {tops:?}, all {:?}", map.histogram());
    assert!(
        share(&tops, 3) >= 0.5,
        "300 mm hemisphere tops should be mostly LV3: {tops:?}"
    );
    let (cam, frame) = caps_frame(300.0, 0.2, 1.2);
    let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    check_consistency(&frame.depth, &map, &p);
    let tops = hist_where(&frame, &map, 0.2);
    eprintln!("H=300 mm r=0.2 m: tops {tops:?}, all {:?}", map.histogram());
    assert!(
        share(&tops, 3) >= 0.7,
        "300 mm rock tops should be LV3: {tops:?}"
    );
}

#[test]
fn patch_footprint_controls_what_a_big_rock_is() {
    // With a footprint smaller than the rock, patches lying entirely on the rock's face fit the
    // face and see only its curvature (LV2); the default footprint (1 m) makes the rock LV3.
    let (cam, frame) = caps_frame(300.0, 0.3, 1.2);
    let small = RoughnessParams {
        patch_m: 0.5,
        ..RoughnessParams::patch()
    };
    let a = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &small);
    let b = roughness_from_depth(
        &frame.depth,
        cam.w,
        cam.h,
        &cam.k,
        &RoughnessParams::patch(),
    );
    let ta = hist_where(&frame, &a, 0.2);
    let tb = hist_where(&frame, &b, 0.2);
    eprintln!("hemisphere tops: patch 0.5 m {ta:?}, default {tb:?}");
    assert!(share(&ta, 2) > share(&ta, 3));
    assert!(share(&tb, 3) > share(&ta, 3) + 0.2);
}

#[test]
fn sine_relief_levels() {
    let p = RoughnessParams::patch();
    let cam = cam512();
    for &(amp_mm, lv) in &[(1.5, 0usize), (10.0, 1), (60.0, 2)] {
        let frame = render(
            &cam,
            &Surface::Sine {
                amp: amp_mm / 1000.0,
                wl: 0.25,
            },
        );
        let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
        check_consistency(&frame.depth, &map, &p);
        let peaks = hist_where(&frame, &map, 0.8 * amp_mm / 1000.0);
        eprintln!(
            "sine amp {amp_mm} mm: peaks {peaks:?}, all {:?}",
            map.histogram()
        );
        assert!(
            share(&peaks, lv) >= 0.6,
            "sine amp {amp_mm} mm peaks should be LV{lv}: {peaks:?}"
        );
    }
}

#[test]
fn level_histogram_shifts_monotonically_with_height() {
    let p = RoughnessParams::patch();
    let heights = [0.0, 3.0, 10.0, 25.0, 50.0, 100.0, 150.0];
    let mut prev: Option<([f64; 3], f64)> = None;
    for &h in &heights {
        let (cam, frame) = caps_frame(h, 0.15, 0.4);
        let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
        check_consistency(&frame.depth, &map, &p);
        let hist = map.histogram();
        let at_least = [
            share_at_least(&hist, 1),
            share_at_least(&hist, 2),
            share_at_least(&hist, 3),
        ];
        let (sum, n) = map
            .roughness_mm
            .iter()
            .filter(|r| !r.is_nan())
            .fold((0.0f64, 0usize), |(s, n), &r| (s + r as f64, n + 1));
        let mean = sum / n as f64;
        eprintln!("H={h} mm: hist {hist:?}, >=LV1/2/3 {at_least:.4?}, mean r {mean:.2} mm");
        if let Some((pa, pm)) = prev {
            for lv in 0..3 {
                assert!(
                    at_least[lv] + 1e-9 >= pa[lv],
                    "share >= LV{} fell at H={h}: {pa:?} -> {at_least:?}",
                    lv + 1
                );
            }
            assert!(mean > pm, "mean roughness fell at H={h}");
        }
        prev = Some((at_least, mean));
    }
}

#[test]
fn inlier_refit_keeps_rocks_lv3_and_cleans_the_ground_around_them() {
    let (cam, frame) = caps_frame(300.0, 0.3, 1.2);
    let plain = RoughnessParams::patch();
    let robust = RoughnessParams {
        inlier_refit_mm: Some(100.0),
        ..RoughnessParams::patch()
    };
    let a = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &plain);
    let b = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &robust);
    check_consistency(&frame.depth, &b, &robust);
    let ground_a = hist_where_ground(&frame, &a);
    let ground_b = hist_where_ground(&frame, &b);
    let tops_b = hist_where(&frame, &b, 0.2);
    eprintln!("rocks: ground plain {ground_a:?}, ground refit {ground_b:?}, tops refit {tops_b:?}");
    assert!(share(&tops_b, 3) >= share(&hist_where(&frame, &a, 0.2), 3) - 0.02);
    assert!(share_at_least(&ground_b, 1) < share_at_least(&ground_a, 1));
}

fn hist_where_ground(frame: &Frame, map: &RoughnessMap) -> [usize; 5] {
    let mut h = [0usize; 5];
    for (i, &l) in map.level.iter().enumerate() {
        if frame.hit_h[i] == 0.0 {
            h[if l <= 3 { l as usize } else { 4 }] += 1;
        }
    }
    h
}

#[test]
fn deterministic_and_thread_count_independent() {
    let (cam, frame) = caps_frame(50.0, 0.1, 0.3);
    let p = RoughnessParams::patch();
    let a = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    let b = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let c = pool.install(|| roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p));
    for other in [&b, &c] {
        assert_eq!(a.level, other.level);
        assert_eq!(a.patches, other.patches);
        let bits = |m: &RoughnessMap| {
            m.roughness_mm
                .iter()
                .map(|r| r.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(other));
    }
}

/// A measurement, not a check (speed is never asserted): run it by hand with
/// `cargo test --release -p regolith-sim --test roughness timing_1024 -- --ignored --nocapture`.
#[test]
#[ignore = "a measurement; run with --ignored --nocapture"]
fn timing_1024() {
    let cam = mast_cam(1024, 1024, 1.8, 30.0, 45.0);
    let frame = render(
        &cam,
        &Surface::Caps {
            h: 0.05,
            r: 0.1,
            pitch: 0.3,
        },
    );
    for p in [RoughnessParams::patch(), RoughnessParams::default()] {
        let _ = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p); // warm-up
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t0 = std::time::Instant::now();
            let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
            best = best.min(t0.elapsed().as_secs_f64());
            std::hint::black_box(map);
        }
        let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
        check_consistency(&frame.depth, &map, &p);
        eprintln!(
            "roughness_from_depth 1024x1024 {:?}: best of 3 = {:.1} ms ({} patches, {} threads)",
            p.method,
            best * 1e3,
            map.patches.len(),
            rayon::current_num_threads()
        );
    }
}

#[test]
fn back_projection_and_equation_3() {
    let k = Intrinsics {
        fx: 500.0,
        fy: 400.0,
        cx: 319.5,
        cy: 239.5,
    };
    let depth = [0u16, 2000, 3000, 4000];
    let cloud = point_cloud_mm(&depth, 2, 2, &k);
    assert_eq!(cloud[0], None);
    assert_eq!(
        cloud[1],
        Some([
            (1.0 - 319.5) * 2000.0 / 500.0,
            -239.5 * 2000.0 / 400.0,
            2000.0
        ])
    );
    assert_eq!(back_project_mm(320, 240, 1000.0, &k), [1.0, 1.25, 1000.0]);
    // Equation 3 normalises by |(a, b, c)|, so a non-unit normal gives the same distance.
    let unit = Plane {
        normal: [0.0, 0.0, 1.0],
        d_mm: -2000.0,
        rms_mm: 0.0,
    };
    let scaled = Plane {
        normal: [0.0, 0.0, 2.0],
        d_mm: -4000.0,
        rms_mm: 0.0,
    };
    for q in [[5.0, -7.0, 3000.0], [0.0, 0.0, 1990.0]] {
        let a = point_plane_distance_mm(&unit, q);
        assert_eq!(a, point_plane_distance_mm(&scaled, q));
        assert_eq!(a, (q[2] - 2000.0).abs());
    }
}

// ---------------------------------------------------------------------------------------------
// Footprint method (the default), and the properties it has and the patch method lacks.

fn footprint() -> RoughnessParams {
    RoughnessParams::default()
}

fn run(cam: &Cam, frame: &Frame, p: &RoughnessParams) -> RoughnessMap {
    let map = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, p);
    check_consistency(&frame.depth, &map, p);
    map
}

/// Share of adjacent labelled pixel pairs (right and down neighbours) whose labels differ.
/// Only pixels `i` with `keep(i)` count.
fn label_change_rate(map: &RoughnessMap, keep: impl Fn(usize) -> bool) -> f64 {
    let (w, h) = (map.width, map.height);
    let (mut pairs, mut changes) = (0usize, 0usize);
    for v in 0..h {
        for u in 0..w {
            let a = map.level[v * w + u];
            if a == LEVEL_NONE || !keep(v * w + u) {
                continue;
            }
            for (du, dv) in [(1, 0), (0, 1)] {
                if u + du < w && v + dv < h {
                    let b = map.level[(v + dv) * w + u + du];
                    if b != LEVEL_NONE && keep((v + dv) * w + u + du) {
                        pairs += 1;
                        changes += usize::from(a != b);
                    }
                }
            }
        }
    }
    changes as f64 / pairs.max(1) as f64
}

/// Largest share of one level among the labelled pixels.
fn dominant_share(h: &[usize; 5]) -> f64 {
    (0..4).map(|l| share(h, l)).fold(0.0, f64::max)
}

#[test]
fn footprint_planes_are_lv0() {
    let cam = cam512();
    let p = footprint();
    let t = |deg: f64| deg.to_radians().tan();
    for &(gx, gy) in &[
        (0.0, 0.0),
        (t(15.0), 0.0),
        (t(-20.0), t(10.0)),
        (t(40.0), 0.0),
    ] {
        let frame = render(&cam, &Surface::Plane { gx, gy, z0: 0.0 });
        let map = run(&cam, &frame, &p);
        let h = map.histogram();
        eprintln!("footprint plane ({gx:.3}, {gy:.3}): {h:?}");
        assert!(valid_count(&h) > cam.w * cam.h / 4, "{h:?}");
        assert!(share(&h, 0) >= 0.99, "plane ({gx}, {gy}): {h:?}");
        assert_eq!(h[3], 0);
    }
}

#[test]
fn footprint_bumps_and_rocks_give_the_expected_level() {
    let p = footprint();
    // Bumps label the whole field (the footprint holds bumps and the ground between them).
    for &(h_mm, lv) in &[(10.0, 1usize), (50.0, 2)] {
        let (cam, frame) = caps_frame(h_mm, 0.1, 0.3);
        let map = run(&cam, &frame, &p);
        let all = map.histogram();
        let tops = hist_where(&frame, &map, 0.9 * h_mm / 1000.0);
        eprintln!("footprint H={h_mm} mm: all {all:?}, tops {tops:?}");
        assert!(share(&all, lv) >= 0.9, "{h_mm} mm bumps: {all:?}");
        assert!(share(&tops, lv) >= 0.95, "{h_mm} mm tops: {tops:?}");
        assert_eq!(all[3], 0);
    }
    // 300 mm rocks 0.3 m wide: every rock point at least LV2, a large part LV3 (a footprint
    // wholly on the rock's top sees its curvature, not the step to the ground).
    let (cam, frame) = caps_frame(300.0, 0.15, 1.2);
    let map = run(&cam, &frame, &p);
    let tops = hist_where(&frame, &map, 0.2);
    let ground = hist_where_ground(&frame, &map);
    eprintln!("footprint rocks 300 mm r=0.15 m: tops {tops:?}, ground {ground:?}");
    assert!(share_at_least(&tops, 2) >= 0.95, "{tops:?}");
    assert!(share(&tops, 3) >= 0.3, "{tops:?}");
    // The halo: ground within half a footprint of a rock is rough too, the rest is not.
    assert!(share_at_least(&ground, 2) < 0.35, "{ground:?}");
    assert!(share(&ground, 0) + share(&ground, 1) > 0.6, "{ground:?}");
}

#[test]
fn footprint_has_no_seams_where_the_patch_method_has() {
    let (cam, frame) = caps_frame(50.0, 0.1, 0.3);
    let a = run(&cam, &frame, &footprint());
    let b = run(&cam, &frame, &RoughnessParams::patch());
    let (ra, rb) = (
        label_change_rate(&a, |_| true),
        label_change_rate(&b, |_| true),
    );
    eprintln!("label changes between neighbours, 50 mm bumps: footprint {ra:.4}, patch {rb:.4}");
    assert!(ra < 0.005, "footprint: {ra}");
    assert!(rb > 4.0 * ra.max(0.001), "patch {rb} vs footprint {ra}");
}

#[test]
fn ripple_field_gets_one_level() {
    let cam = cam512();
    // 8 mm amplitude, 0.3 m wavelength: RMS 5.7 mm, twice that LV1; a point's own distance to a
    // plane runs from 0 to 8 mm (LV0 and LV1 bands).
    let frame = render(
        &cam,
        &Surface::Ripple {
            amp: 0.008,
            wl: 0.3,
        },
    );
    let a = run(&cam, &frame, &footprint());
    let b = run(&cam, &frame, &RoughnessParams::patch());
    // Up to 5 m, where the 512-pixel camera resolves the ripples (beyond, a pixel spans a
    // large part of a wavelength along the track).
    let near = |map: &RoughnessMap| {
        let mut h = [0usize; 5];
        for (i, &l) in map.level.iter().enumerate() {
            let z = frame.depth[i];
            if z > 0 && z <= 5000 {
                h[if l <= 3 { l as usize } else { 4 }] += 1;
            }
        }
        h
    };
    let (ha, hb) = (near(&a), near(&b));
    eprintln!("ripples within 5 m: footprint {ha:?}, patch {hb:?}");
    assert!(share(&ha, 1) >= 0.99, "footprint: {ha:?}");
    assert!(dominant_share(&hb) < 0.9, "patch: {hb:?}");
    let within = |i: usize| frame.depth[i] > 0 && frame.depth[i] <= 5000;
    let (ra, rb) = (label_change_rate(&a, within), label_change_rate(&b, within));
    eprintln!("ripples within 5 m: label changes footprint {ra:.4}, patch {rb:.4}");
    assert!(ra < 0.002 && rb > 0.02, "{ra} {rb}");
}

#[test]
fn gentle_dune_stays_lv0_lv1_within_5_m() {
    // 5 m wavelength, 0.3 m amplitude (curvature at most 0.47 /m). Beyond about 5 m the camera
    // sees the dune at grazing angles and its lee flanks are hidden, so windows straddle depth
    // jumps; the check is on the ground up to 5 m.
    let cam = cam512();
    let frame = render(&cam, &Surface::Sine { amp: 0.3, wl: 5.0 });
    let near = |map: &RoughnessMap| {
        let mut h = [0usize; 5];
        for (i, &l) in map.level.iter().enumerate() {
            let z = frame.depth[i];
            if z > 0 && z <= 5000 {
                h[if l <= 3 { l as usize } else { 4 }] += 1;
            }
        }
        h
    };
    let ha = near(&run(&cam, &frame, &footprint()));
    let hb = near(&run(&cam, &frame, &RoughnessParams::patch()));
    eprintln!("dune within 5 m: footprint {ha:?}, patch {hb:?}");
    assert!(valid_count(&ha) > cam.w * cam.h / 3);
    assert!(share_at_least(&ha, 2) < 0.005, "footprint: {ha:?}");
    assert!(share_at_least(&hb, 2) > 0.1, "patch: {hb:?}");
}

#[test]
fn footprint_no_return_and_too_few_points_are_none() {
    let cam = cam512();
    let p = footprint();
    let mut frame = render(
        &cam,
        &Surface::Plane {
            gx: 0.0,
            gy: 0.0,
            z0: 0.0,
        },
    );
    for y in 380..420 {
        for x in 100..180 {
            frame.depth[y * cam.w + x] = 0;
        }
    }
    let map = run(&cam, &frame, &p);
    assert!(map.level[400 * cam.w + 140] == LEVEL_NONE);
    let k = sparse_inputs_are_none(&cam, &p);
    // Empty and one-pixel images.
    assert!(roughness_from_depth(&[], 0, 0, &k, &p).level.is_empty());
    assert_eq!(
        roughness_from_depth(&[1000], 1, 1, &k, &p).level,
        vec![LEVEL_NONE]
    );
}

#[test]
fn footprint_deterministic_and_thread_count_independent() {
    let (cam, frame) = caps_frame(50.0, 0.1, 0.3);
    let p = footprint();
    let a = roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let c = pool.install(|| roughness_from_depth(&frame.depth, cam.w, cam.h, &cam.k, &p));
    let bits = |m: &RoughnessMap| {
        m.roughness_mm
            .iter()
            .map(|r| r.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(a.level, c.level);
    assert_eq!(bits(&a), bits(&c));
}

#[test]
fn footprint_size_sets_the_scale() {
    // A larger footprint reaches farther from a rock: more ground around it is LV2 or more.
    let (cam, frame) = caps_frame(300.0, 0.15, 1.2);
    let small = RoughnessParams {
        footprint_m: 0.3,
        ..footprint()
    };
    let large = RoughnessParams {
        footprint_m: 0.5,
        ..footprint()
    };
    let gs = hist_where_ground(&frame, &run(&cam, &frame, &small));
    let gl = hist_where_ground(&frame, &run(&cam, &frame, &large));
    eprintln!("ground near rocks: footprint 0.3 m {gs:?}, 0.5 m {gl:?}");
    assert!(share_at_least(&gl, 2) > share_at_least(&gs, 2) + 0.05);
}

#[test]
fn smallest_eigenpair_matches_jacobi() {
    use regolith_sim::roughness_footprint::sym3_smallest;
    let mut rng = regolith_sim::rng::SplitMix64::new(9);
    for case in 0..20000 {
        // A random rotation times diag(l1, l2, l3) with spreads like a window's covariance:
        // l1 down to 1e-9 of l3, and near-double smallest roots.
        let (a, b, c) = (
            rng.range(0.0, 6.3),
            rng.range(0.0, 3.1),
            rng.range(0.0, 6.3),
        );
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let (sc, cc) = c.sin_cos();
        let rz1 = [[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, cb, -sb], [0.0, sb, cb]];
        let rz2 = [[cc, -sc, 0.0], [sc, cc, 0.0], [0.0, 0.0, 1.0]];
        let mul = |p: [[f64; 3]; 3], q: [[f64; 3]; 3]| {
            let mut o = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    o[i][j] = (0..3).map(|k| p[i][k] * q[k][j]).sum();
                }
            }
            o
        };
        let r = mul(mul(rz1, rx), rz2);
        let l3 = 10f64.powf(rng.range(2.0, 8.0));
        let l2 = l3 * rng.range(1e-3, 1.0);
        let l1 = if case % 5 == 0 {
            l2 * rng.range(0.99, 1.0)
        } else {
            l3 * 10f64.powf(rng.range(-9.0, -1.0)).min(l2 / l3)
        };
        let d = [l1, l2, l3];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum();
            }
        }
        let (vals, vecs) = sym3_eigen(m);
        let (n, got) = sym3_smallest(m);
        // Compared with the truth, as Jacobi's. Near a double smallest root Newton's method
        // and the polynomial are good to about sqrt(eps) of l3 (there the RMS it gives moves by
        // less than 1e-7 of itself).
        let separated = l2 > 1.01 * l1;
        let tol = if separated {
            1e-12 * l3 + 1e-9 * l1
        } else {
            1e-7 * l3
        };
        assert!((got[0] - l1).abs() <= tol, "{case}: {got:?} vs {d:?}");
        assert!((vals[0] - l1).abs() <= 1e-12 * l3 + 1e-9 * l1);
        // l2 and l3 only serve the degeneracy test; near l2 = l3 they are good to sqrt(eps).
        assert!((got[2] - l3).abs() <= 1e-6 * l3, "{case}: {got:?} vs {d:?}");
        assert!((got[1] - l2).abs() <= 1e-6 * l3, "{case}: {got:?} vs {d:?}");
        // The eigenvector where the smallest root is well separated.
        if separated {
            let dot: f64 = (0..3).map(|i| n[i] * vecs[0][i]).sum();
            assert!(dot.abs() > 1.0 - 1e-6, "{case}: {n:?} vs {:?}", vecs[0]);
        }
    }
}
