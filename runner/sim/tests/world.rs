//! Tests of the simulator's world and renderer (runner::sim).

use std::sync::OnceLock;
use std::time::Instant;

use regolith_sim::terrain::{SEM_BIG_ROCK, SEM_NONE};
use regolith_sim::{
    contact_sheet, downscale_labels_majority, render, Lighting, RenderOptions, RenderedFrame,
    SimCamera, World, WorldParams, BIG_ROCK_HEIGHT_M,
};

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

/// The default world for seed 7, shared by the tests (generation takes a moment).
fn world7() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| {
        let t = Instant::now();
        let w = World::generate(&WorldParams::new(7));
        eprintln!(
            "world 7: {} x {} nodes generated in {:.2} s, classes {:?}, {} rocks ({} big)",
            w.nodes_per_side(),
            w.nodes_per_side(),
            t.elapsed().as_secs_f64(),
            w.class_fractions(),
            w.rocks().len(),
            w.rocks().iter().filter(|r| r.big).count()
        );
        w
    })
}

fn navcam(world: &World, size: usize, seed: u64) -> SimCamera {
    navcam_tilt(world, size, seed, 25.0)
}

fn navcam_tilt(world: &World, size: usize, seed: u64, tilt_deg: f64) -> SimCamera {
    let (x, y, yaw) = world.random_rover_pose(seed);
    SimCamera::mast_on(world, size, size, 45.0, 1.8, tilt_deg, x, y, yaw)
}

#[test]
fn camera_conventions() {
    let cam = SimCamera::mast(64, 64, 90.0, 1.5, 30.0, 1.0, 2.0, 90.0);
    // Optical axis: forward (+y in the world for yaw 90) and down 30 deg.
    let z = [
        cam.optical_to_world.rotation[0][2],
        cam.optical_to_world.rotation[1][2],
        cam.optical_to_world.rotation[2][2],
    ];
    assert!(z[0].abs() < 1e-12 && (z[1] - 30f64.to_radians().cos()).abs() < 1e-12);
    assert!((z[2] + 0.5).abs() < 1e-12);
    // Image x (right) points to world +x when facing +y.
    assert!(
        (cam.optical_to_world.rotation[0][0] - 1.0).abs() < 1e-12
            && cam.optical_to_world.rotation[1][0].abs() < 1e-12
    );
    // Camera 0.5 m ahead of the rover centre at mast height.
    assert!(
        (cam.optical_to_world.translation_m[0] - 1.0).abs() < 1e-12
            && (cam.optical_to_world.translation_m[1] - 2.5).abs() < 1e-12
    );
    assert!((cam.optical_to_world.translation_m[2] - 1.5).abs() < 1e-12);
    // camera_to_base_link agrees with the analytic navcam convention (30 deg tilt).
    let cb = cam.camera_to_base_link();
    let p = cb.apply([0.0, 0.0, 1.0]);
    assert!((p[0] - 0.5 - 30f64.to_radians().cos()).abs() < 1e-12 && (p[2] - 1.0).abs() < 1e-12);
    // World = base_link_to_world(camera_to_base_link(p)).
    let q = cam.base_link_to_world().apply(cb.apply([0.3, -0.2, 2.0]));
    let r = cam.camera_to_world().apply([0.3, -0.2, 2.0]);
    for k in 0..3 {
        assert!((q[k] - r[k]).abs() < 1e-12);
    }
    // Principal point at the centre, 90 deg hfov -> f = w / 2.
    assert!((cam.fx - 32.0).abs() < 1e-9 && cam.cx == 31.5);
}

#[test]
fn world_generation_is_deterministic_for_any_thread_count() {
    let mut p = WorldParams::new(11);
    p.size_m = 10.0;
    let a = pool(1).install(|| World::generate(&p));
    let b = pool(2).install(|| World::generate(&p));
    assert_eq!(a.heights(), b.heights());
    assert_eq!(a.material_bytes(), b.material_bytes());
    assert_eq!(a.tone_grid(), b.tone_grid());
    assert_eq!(a.slope_deg_grid(), b.slope_deg_grid());
    let mut q = p.clone();
    q.seed = 12;
    let c = World::generate(&q);
    assert_ne!(a.heights(), c.heights());
}

#[test]
fn render_is_deterministic_for_any_thread_count() {
    let w = world7();
    let cam = navcam(w, 192, 3);
    let light = Lighting::random(5);
    let opt = RenderOptions {
        depth_noise_per_m2: 4e-4,
        noise_seed: 9,
        ..RenderOptions::default()
    };
    let a = pool(1).install(|| render(w, &cam, &light, &opt));
    let b = pool(2).install(|| render(w, &cam, &light, &opt));
    let c = render(w, &cam, &light, &opt);
    for f in [&b, &c] {
        assert_eq!(a.rgb, f.rgb);
        assert_eq!(a.depth_mm, f.depth_mm);
        assert_eq!(a.semantic, f.semantic);
        let bits = |v: &RenderedFrame| {
            v.true_slope_deg
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(f));
        assert_eq!(a.stats, f.stats);
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

#[test]
fn labels_are_consistent_with_geometry() {
    let w = world7();
    let mut big_px = 0usize;
    let mut big_above = Vec::new();
    let mut sky_px = 0usize;
    for seed in 0..4u64 {
        // Two frames with the horizon in view (tilt below half the field of view).
        let cam = navcam_tilt(w, 256, seed, if seed < 2 { 25.0 } else { 12.0 });
        let f = render(w, &cam, &Lighting::random(seed), &RenderOptions::default());
        for v in 0..f.height {
            for u in 0..f.width {
                let i = v * f.width + u;
                let d = cam.ray_dir(u as f64, v as f64);
                // No return <=> depth 0 <=> label 255 <=> NaN slope.
                assert_eq!(
                    f.depth_mm[i] == 0,
                    f.semantic[i] == SEM_NONE,
                    "pixel {u},{v}"
                );
                assert_eq!(f.semantic[i] == SEM_NONE, f.true_slope_deg[i].is_nan());
                if d[2] >= 0.0 {
                    // Above the horizon: the world's max height is below the camera only if the ray
                    // misses; every upward ray from above the terrain is sky here.
                    if cam.optical_to_world.translation_m[2] > w.height_range().1 as f64 {
                        assert_eq!(f.semantic[i], SEM_NONE);
                        assert_eq!(f.depth_mm[i], 0);
                        sky_px += 1;
                    }
                }
                if f.semantic[i] == SEM_BIG_ROCK {
                    big_px += 1;
                    let h = f.hit_m[i];
                    let (x, y) = (h[0] as f64, h[1] as f64);
                    // Planar depth of the hit agrees with the depth image.
                    let z = cam.planar_depth([x, y, h[2] as f64]);
                    assert!((z * 1000.0 - f.depth_mm[i] as f64).abs() <= 1.0);
                    // Median terrain height on a ring; the ring radius covers the largest rock.
                    let ring: Vec<f64> = (0..48)
                        .map(|k| {
                            let a = k as f64 / 48.0 * std::f64::consts::TAU;
                            let r = 1.0f64.max(w.params.max_rock_diameter_m * 0.7);
                            w.height_at(x + r * a.cos(), y + r * a.sin())
                        })
                        .collect();
                    big_above.push(w.height_at(x, y) - median(ring));
                }
            }
        }
    }
    assert!(sky_px > 0, "some sky expected");
    assert!(big_px > 50, "big rocks should be visible ({big_px} px)");
    let above_frac = big_above
        .iter()
        .filter(|&&a| a > 0.25 * BIG_ROCK_HEIGHT_M)
        .count() as f64
        / big_above.len() as f64;
    let med = median(big_above.clone());
    eprintln!("big-rock pixels: {big_px}, median height above ring median {med:.3} m, {:.1} % above 0.25*BIG", above_frac * 100.0);
    assert!(above_frac > 0.6, "{above_frac}");
    assert!(med > 0.4 * BIG_ROCK_HEIGHT_M, "{med}");
}

#[test]
fn true_slope_matches_heightfield_finite_differences() {
    let w = world7();
    let cam = navcam(w, 256, 1);
    let f = render(w, &cam, &Lighting::default(), &RenderOptions::default());
    // Half a cell: an estimate independent of the node central differences the truth uses.
    let e = 0.5 * w.cell_m();
    let mut errs = Vec::new();
    let mut steep = 0;
    for (i, &s) in f.true_slope_deg.iter().enumerate() {
        if s.is_nan() {
            continue;
        }
        let h = f.hit_m[i];
        let (x, y) = (h[0] as f64, h[1] as f64);
        // The hit lies on the surface.
        assert!(
            (w.height_at(x, y) - h[2] as f64).abs() < 2e-3,
            "hit off the surface"
        );
        let gx = (w.height_at(x + e, y) - w.height_at(x - e, y)) / (2.0 * e);
        let gy = (w.height_at(x, y + e) - w.height_at(x, y - e)) / (2.0 * e);
        let fd = (gx * gx + gy * gy).sqrt().atan().to_degrees();
        errs.push((fd - s as f64).abs());
        if s > 30.0 {
            steep += 1;
        }
    }
    let n = errs.len();
    errs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let (med, p90) = (errs[n / 2], errs[n * 9 / 10]);
    eprintln!("true slope vs finite differences: {n} px, median {med:.3} deg, p90 {p90:.3} deg, {steep} px > 30 deg");
    assert!(med < 1.0 && p90 < 4.0, "median {med} p90 {p90}");
}

#[test]
fn steep_crater_walls_exist_when_asked() {
    let mut p = WorldParams::new(21);
    p.size_m = 16.0;
    p.crater_count = 3;
    p.crater_max_wall_slope_deg = 80.0;
    let w = World::generate(&p);
    let steep = w.slope_deg_grid().iter().filter(|&&s| s > 70.0).count();
    let max_wall = w
        .craters()
        .iter()
        .map(|c| c.wall_slope_deg())
        .fold(0.0, f64::max);
    eprintln!("nodes > 70 deg: {steep}, steepest crater wall {max_wall:.1} deg");
    assert!(steep > 100);
}

#[test]
fn majority_downscale() {
    let l = [0u8, 0, 1, 1, 0, 3, 1, 255, 2, 2, 255, 255, 3, 2, 255, 255];
    assert_eq!(downscale_labels_majority(&l, 4, 4, 2), vec![0, 1, 2, 255]);
    // Tie 1 vs 3 -> smallest id.
    assert_eq!(downscale_labels_majority(&[3, 1, 1, 3], 2, 2, 2), vec![1]);
}

/// Frames from several varied worlds at 256 px (rendered at 1024 and majority/box-downscaled,
/// as the dataset does), used by the separability test.
fn varied_frames(count: u64, size: usize) -> Vec<(World, SimCamera, RenderedFrame)> {
    (0..count)
        .map(|s| {
            let w = World::generate(&WorldParams::varied(100 + s));
            let cam = navcam(&w, size, s);
            let f = render(
                &w,
                &cam,
                &Lighting::random(200 + s),
                &RenderOptions::default(),
            );
            (w, cam, f)
        })
        .collect()
}

#[test]
fn colour_alone_does_not_separate_the_classes() {
    let frames = varied_frames(4, 256);
    let mut sum = [[0f64; 3]; 4];
    let mut cnt = [0usize; 4];
    for (_, _, f) in &frames {
        for (i, &s) in f.semantic.iter().enumerate() {
            if s < 4 {
                for (acc, &v) in sum[s as usize].iter_mut().zip(&f.rgb[i * 3..i * 3 + 3]) {
                    *acc += v as f64;
                }
                cnt[s as usize] += 1;
            }
        }
    }
    eprintln!("pixels per class (soil, bedrock, sand, big rock): {cnt:?}");
    assert!(
        cnt.iter().all(|&c| c > 0),
        "every class must appear: {cnt:?}"
    );
    let mean: Vec<[f64; 3]> = (0..4).map(|k| sum[k].map(|v| v / cnt[k] as f64)).collect();
    let (mut ok, mut tot) = (0usize, 0usize);
    let mut per = [[0usize; 2]; 4];
    for (_, _, f) in &frames {
        for (i, &s) in f.semantic.iter().enumerate() {
            if s >= 4 {
                continue;
            }
            let px = [
                f.rgb[i * 3] as f64,
                f.rgb[i * 3 + 1] as f64,
                f.rgb[i * 3 + 2] as f64,
            ];
            let best = (0..4)
                .min_by(|&a, &b| {
                    let da: f64 = (0..3).map(|c| (px[c] - mean[a][c]).powi(2)).sum();
                    let db: f64 = (0..3).map(|c| (px[c] - mean[b][c]).powi(2)).sum();
                    da.partial_cmp(&db).unwrap()
                })
                .unwrap();
            tot += 1;
            per[s as usize][1] += 1;
            if best == s as usize {
                ok += 1;
                per[s as usize][0] += 1;
            }
        }
    }
    let acc = ok as f64 / tot as f64;
    let recall: Vec<String> = per
        .iter()
        .map(|p| format!("{:.2}", p[0] as f64 / p[1].max(1) as f64))
        .collect();
    eprintln!("nearest-class-mean colour classifier: accuracy {:.1} % over {tot} px, per-class recall {recall:?}, means {mean:.0?}", acc * 100.0);
    assert!(acc < 0.9, "colour alone separates the classes ({acc})");
}

/// Six 1024 x 1024 frames from varied worlds: timings, and the contact sheet written to
/// /tmp/sim_contact.png for a person to look at.
#[test]
fn contact_sheet_and_throughput() {
    let mut frames = Vec::new();
    let mut gen_s = Vec::new();
    let mut rays = 0u64;
    let mut render_s = 0.0;
    for s in 0..6u64 {
        let t = Instant::now();
        let w = World::generate(&WorldParams::varied(300 + s));
        gen_s.push(t.elapsed().as_secs_f64());
        let cam = navcam(&w, 1024, s);
        let light = Lighting::random(400 + s);
        let t = Instant::now();
        let f = render(
            &w,
            &cam,
            &light,
            &RenderOptions {
                keep_geometry: false,
                ..RenderOptions::default()
            },
        );
        let dt = t.elapsed().as_secs_f64();
        render_s += dt;
        rays += f.stats.primary_rays + f.stats.shadow_rays;
        eprintln!(
            "frame {s}: gen {:.2} s, render {:.3} s, {} + {} rays, {:.1} steps/ray, {:.2} Mrays/s, sun el {:.0} deg, classes {:?}",
            gen_s[s as usize],
            dt,
            f.stats.primary_rays,
            f.stats.shadow_rays,
            f.stats.steps as f64 / (f.stats.primary_rays + f.stats.shadow_rays) as f64,
            (f.stats.primary_rays + f.stats.shadow_rays) as f64 / dt / 1e6,
            light.sun_elevation_deg,
            w.class_fractions()
        );
        regolith_io::png_io::write_rgb_png(
            std::path::Path::new(&format!("/tmp/sim_frame_{s}.png")),
            f.width,
            f.height,
            &f.rgb,
        )
        .unwrap();
        frames.push(f);
    }
    eprintln!(
        "world generation mean {:.2} s; render {:.3} s/frame, {:.2} Mrays/s (primary + shadow) on {} threads",
        gen_s.iter().sum::<f64>() / gen_s.len() as f64,
        render_s / 6.0,
        rays as f64 / render_s / 1e6,
        rayon::current_num_threads()
    );
    let list: Vec<(&[u8], &[u8], usize, usize)> = frames
        .iter()
        .map(|f| (f.rgb.as_slice(), f.semantic.as_slice(), f.width, f.height))
        .collect();
    let sheet = contact_sheet(&list, 2);
    assert_eq!(sheet.width, 2 * (2 * 256 + 8) + 4);
    sheet
        .save_png(std::path::Path::new("/tmp/sim_contact.png"))
        .unwrap();
}
