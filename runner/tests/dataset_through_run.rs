//! Tests of the synthetic training set (`regolith_sim::dataset`), the traverse API
//! (`regolith_sim::traverse`) and `regolith dataset`: determinism for any worker count, splits by
//! scene, class statistics and weights, label consistency, and the geometry core on simulated
//! frames against the simulator's true slope. They stay with the runner because they read the
//! dataset back through its frame input and geometry run (and its CLI), sharing one generated set.

mod common;
use common::tree;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use regolith_core::angle::Angle;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::GridConfig;
use regolith_core::normals::NormalConfig;
use regolith_core::slope_cost::SlopeCostParams;
use regolith_io::png_io::{read_depth_png, read_rgb_png};
use regolith_runner::frame_input::user_frame;
use regolith_runner::geometry_run::GeometryRun;
use regolith_sim::dataset::{
    generate_dataset, inverse_frequency_weights, split_scenes, DatasetOptions, Split,
};
use regolith_sim::traverse::{
    render_hazcam, render_pose, render_traverse_in, traverse_world, HazcamOptions, TraverseFrame,
    TraverseOptions,
};
use serde_json::Value;

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "regolith-sim-dataset-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small, fast set: 5 frames in 3 scenes (2 per scene), 256 -> 64 px, 12 m worlds.
fn small_options() -> DatasetOptions {
    DatasetOptions {
        count: 5,
        seed: 42,
        render_size: 256,
        working_size: 64,
        frames_per_scene: 2,
        world_size_m: 12.0,
        contact_sheet_frames: 4,
        ..DatasetOptions::default()
    }
}

/// The small set rendered once with 1 worker (shared by several tests).
fn small_set() -> &'static PathBuf {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let d = tmp("small-1");
        let r = pool(1)
            .install(|| generate_dataset(&d, &small_options(), false))
            .expect("dataset");
        eprintln!("small set: {} frames in {:.2} s", r.frames, r.wall_s);
        d
    })
}

fn read_gray8(path: &Path) -> (usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0u8; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(
        info.color_type,
        png::ColorType::Grayscale,
        "{}",
        path.display()
    );
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

fn read_f32_npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    let (descr, shape) = regolith_io::npy::read_npy_header(&bytes).expect("npy header");
    assert_eq!(descr, "<f4");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let data = bytes[10 + hlen..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    (shape, data)
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn same_seed_gives_identical_bytes_for_any_worker_count() {
    let a = small_set();
    let b = tmp("small-2");
    pool(2)
        .install(|| generate_dataset(&b, &small_options(), false))
        .expect("dataset");
    let c = tmp("small-2b");
    pool(2)
        .install(|| generate_dataset(&c, &small_options(), false))
        .expect("dataset");
    let (ta, tb, tc) = (tree(a), tree(&b), tree(&c));
    let files: Vec<&String> = ta.keys().collect();
    assert_eq!(files, tb.keys().collect::<Vec<_>>());
    assert_eq!(files, tc.keys().collect::<Vec<_>>());
    // 5 frames x (rgb, depth, semantic, roughness, slope, meta, camera) + dataset.json, splits,
    // stats, 2 sheets, timing.
    assert_eq!(ta.len(), 5 * 7 + 6, "{files:?}");
    let mut compared = 0;
    for (k, v) in &ta {
        if k == "timing.json" {
            continue; // the only file with times in it
        }
        assert!(tb[k] == *v, "{k} differs between 1 and 2 workers");
        assert!(tc[k] == *v, "{k} differs between two runs");
        compared += 1;
    }
    assert_eq!(compared, ta.len() - 1);
    // A different seed gives different frames.
    let mut o = small_options();
    o.seed = 43;
    o.count = 1;
    let d = tmp("small-seed43");
    generate_dataset(&d, &o, false).expect("dataset");
    assert_ne!(
        std::fs::read(d.join("rgb/0000.png")).unwrap(),
        ta["rgb/0000.png"]
    );
    for p in [b, c, d] {
        let _ = std::fs::remove_dir_all(p);
    }
}

#[test]
fn splits_are_by_scene_and_cover_every_frame() {
    // The split function on the paper's set size: 670 frames / 5 = 134 scenes.
    let s = split_scenes(134, 1, [0.7, 0.15, 0.15]);
    let n = |x: Split| s.iter().filter(|&&v| v == x).count();
    assert_eq!(
        (n(Split::Train), n(Split::Val), n(Split::Test)),
        (94, 20, 20)
    );
    assert_eq!(s, split_scenes(134, 1, [0.7, 0.15, 0.15]));
    assert_ne!(s, split_scenes(134, 2, [0.7, 0.15, 0.15]));
    for k in 1..12 {
        let s = split_scenes(k, 9, [0.7, 0.15, 0.15]);
        assert!(s.contains(&Split::Train), "{k} scenes: no train scene");
        if k >= 3 {
            assert!(
                s.contains(&Split::Val) && s.contains(&Split::Test),
                "{k}: {s:?}"
            );
        }
    }
    // The written splits.json.
    let d = small_set();
    let sp = json(&d.join("splits.json"));
    let frame_scene: Vec<u64> = sp["frame_scene"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(frame_scene, vec![0, 0, 1, 1, 2]);
    let mut seen = BTreeSet::new();
    let mut scene_split: BTreeMap<u64, &str> = BTreeMap::new();
    for name in ["train", "val", "test"] {
        for f in sp[name].as_array().unwrap() {
            let f = f.as_u64().unwrap();
            assert!(seen.insert(f), "frame {f} in two splits");
            let sc = frame_scene[f as usize];
            let prev = scene_split.insert(sc, name);
            assert!(
                prev.is_none() || prev == Some(name),
                "scene {sc} in {prev:?} and {name}"
            );
            let meta = json(&d.join(format!("meta/{f:04}.json")));
            assert_eq!(meta["split"], name);
            assert_eq!(meta["scene"].as_u64().unwrap(), sc);
        }
        let scenes: BTreeSet<u64> = sp["scenes_per_split"][name]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        for (sc, n) in &scene_split {
            assert_eq!(*n == name, scenes.contains(sc));
        }
    }
    assert_eq!(seen, (0..5).collect::<BTreeSet<u64>>());
    assert_eq!(scene_split.len(), 3);
    assert_eq!(
        scene_split.values().collect::<BTreeSet<_>>().len(),
        3,
        "3 scenes: one per split"
    );
}

#[test]
fn stats_shares_sum_to_one_and_weights_are_inverse_frequency() {
    // 1/p = 2, 4, 4 (mean 10/3) -> 0.6, 1.2, 1.2; absent class 0.
    let w = inverse_frequency_weights(&[0.5, 0.25, 0.25, 0.0]);
    assert!((w[0] - 0.6).abs() < 1e-12 && (w[1] - 1.2).abs() < 1e-12 && (w[2] - 1.2).abs() < 1e-12);
    assert_eq!(w[3], 0.0);

    let d = small_set();
    let st = json(&d.join("stats.json"));
    let sp = json(&d.join("splits.json"));
    for (key, names) in [
        ("semantic", ["soil", "bedrock", "sand", "big_rock"]),
        ("roughness", ["LV0", "LV1", "LV2", "LV3"]),
    ] {
        let b = &st[key];
        for part in ["overall", "train", "val", "test"] {
            let share: f64 = names
                .iter()
                .map(|n| b[part]["share"][n].as_f64().unwrap())
                .sum();
            if b[part]["labelled_pixels"].as_u64().unwrap() > 0 {
                assert!(
                    (share - 1.0).abs() < 1e-9,
                    "{key} {part}: shares sum to {share}"
                );
            }
        }
        // Weights: w_c * p_c is the same for every present class; mean over present classes 1.
        let p: Vec<f64> = names
            .iter()
            .map(|n| b["train"]["share"][n].as_f64().unwrap())
            .collect();
        let wt: Vec<f64> = names
            .iter()
            .map(|n| b["weights"][n].as_f64().unwrap())
            .collect();
        let present: Vec<usize> = (0..4).filter(|&c| p[c] > 0.0).collect();
        let k = wt[present[0]] * p[present[0]];
        for &c in &present {
            assert!(
                (wt[c] * p[c] - k).abs() < 1e-9 * k,
                "{key}: {wt:?} vs {p:?}"
            );
        }
        let mean = present.iter().map(|&c| wt[c]).sum::<f64>() / present.len() as f64;
        assert!((mean - 1.0).abs() < 1e-9);
        for c in 0..4 {
            if p[c] == 0.0 {
                assert_eq!(wt[c], 0.0);
            }
        }
        // The counts are those of the label files (train split and overall).
        let dir = if key == "semantic" {
            "semantic"
        } else {
            "roughness"
        };
        let mut overall = [0u64; 5];
        let mut train = [0u64; 5];
        let train_frames: BTreeSet<u64> = sp["train"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        for f in 0..5u64 {
            let (_, _, l) = read_gray8(&d.join(format!("{dir}/{f:04}.png")));
            for &x in &l {
                let c = if x < 4 { x as usize } else { 4 };
                overall[c] += 1;
                if train_frames.contains(&f) {
                    train[c] += 1;
                }
            }
        }
        for (c, n) in names.iter().enumerate() {
            assert_eq!(
                b["overall"]["pixels"][n].as_u64().unwrap(),
                overall[c],
                "{key} {n}"
            );
            assert_eq!(
                b["train"]["pixels"][n].as_u64().unwrap(),
                train[c],
                "{key} {n}"
            );
        }
        assert_eq!(b["overall"]["none_pixels"].as_u64().unwrap(), overall[4]);
    }
    assert_eq!(st["frames"], 5);
}

/// Semantic 255 exactly where depth is 0; roughness 255 there too; slope NaN exactly there.
fn check_label_consistency(d: &Path, frames: usize) {
    for f in 0..frames {
        let depth = read_depth_png(&d.join(format!("depth/{f:04}.png"))).unwrap();
        let (w, h, sem) = read_gray8(&d.join(format!("semantic/{f:04}.png")));
        let (_, _, rough) = read_gray8(&d.join(format!("roughness/{f:04}.png")));
        let (shape, slope) = read_f32_npy(&d.join(format!("slope/{f:04}.npy")));
        let rgb = read_rgb_png(&d.join(format!("rgb/{f:04}.png"))).unwrap();
        assert_eq!((depth.width, depth.height), (w, h));
        assert_eq!((rgb.width, rgb.height), (w, h));
        assert_eq!(shape, vec![h, w]);
        let mut valid = 0;
        for i in 0..w * h {
            let none = depth.data[i] == 0;
            assert_eq!(
                sem[i] == 255,
                none,
                "frame {f} pixel {i}: semantic {} depth {}",
                sem[i],
                depth.data[i]
            );
            assert!(sem[i] <= 3 || sem[i] == 255);
            assert!(rough[i] <= 3 || rough[i] == 255);
            if none {
                assert_eq!(rough[i], 255, "frame {f} pixel {i}");
            }
            assert_eq!(slope[i].is_nan(), none, "frame {f} pixel {i}");
            if !none {
                valid += 1;
                assert!((0.0..=90.0).contains(&slope[i]));
            }
        }
        assert!(valid > w * h / 4, "frame {f}: only {valid} valid pixels");
        // The camera file reads back with the working size.
        let cam =
            regolith_io::camera_file::read_camera_file(&d.join(format!("meta/{f:04}_camera.json")))
                .unwrap();
        assert_eq!((cam.width, cam.height), (w, h));
        let meta = json(&d.join(format!("meta/{f:04}.json")));
        // (serde_json's default float parsing may differ from the written value by an ulp.)
        assert!((meta["intrinsics"]["fx"].as_f64().unwrap() - cam.fx).abs() < 1e-9);
        let t = &meta["camera_to_base_link"]["translation_m"];
        for k in 0..3 {
            assert!((t[k].as_f64().unwrap() - cam.translation_m()[k]).abs() < 1e-12);
        }
    }
}

#[test]
fn labels_are_consistent_with_depth() {
    check_label_consistency(small_set(), 5);
}

/// The paper-resolution frames (1024 -> 256) of one full-size scene, for the geometry check.
fn full_set() -> &'static PathBuf {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let d = tmp("full");
        let o = DatasetOptions {
            count: 3,
            seed: 7,
            frames_per_scene: 3,
            ..DatasetOptions::default()
        };
        let r = generate_dataset(&d, &o, false).expect("dataset");
        eprintln!(
            "full-size set: {} frames 1024 -> 256 in {:.1} s (world {:.1} s, render {:.1} s, roughness {:.1} s)",
            r.frames, r.wall_s, r.world_gen_s, r.render_s, r.roughness_s
        );
        d
    })
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// |core slope - true slope| of the frames `frames` of the set in `d`, read back from the files
/// as a user would pass them to `regolith run`: (all pixels with both known, those away from
/// label edges, per semantic class), each with the frame's label; prints per-frame figures.
fn slope_errors(d: &Path, frames: std::ops::Range<usize>) -> (Vec<f64>, Vec<f64>, [Vec<f64>; 4]) {
    let mut all = Vec::new();
    let mut away = Vec::new();
    let mut by_class: [Vec<f64>; 4] = Default::default();
    let normals = NormalConfig::DEFAULT;
    let r = normals.radius_px as i64 + 1;
    for f in frames {
        let frame = user_frame(
            &d.join(format!("rgb/{f:04}.png")),
            &d.join(format!("depth/{f:04}.png")),
            &d.join(format!("meta/{f:04}_camera.json")),
        )
        .expect("user frame");
        let config = GeometryConfig {
            camera: frame.camera,
            normals,
            slope_cost: SlopeCostParams::DEFAULT,
            grid: GridConfig::DEFAULT,
        };
        let mut run = GeometryRun::new(config).expect("config");
        run.process(&frame.depth).expect("frame");
        let (_, truth) = read_f32_npy(&d.join(format!("slope/{f:04}.npy")));
        let (w, h, sem) = read_gray8(&d.join(format!("semantic/{f:04}.png")));
        let (mut fa, mut fb) = (Vec::new(), Vec::new());
        for v in 0..h as i64 {
            for u in 0..w as i64 {
                let i = (v * w as i64 + u) as usize;
                let s = run.slopes[i];
                if s == Angle::UNKNOWN || truth[i].is_nan() {
                    continue;
                }
                let e = (s.to_degrees() - truth[i] as f64).abs();
                fa.push(e);
                by_class[sem[i] as usize].push(e);
                // Away from label edges and depth holes: the whole window (+1) has one label.
                let mut clean = true;
                'w: for dv in -r..=r {
                    for du in -r..=r {
                        let (x, y) = (u + du, v + dv);
                        if x < 0
                            || y < 0
                            || x >= w as i64
                            || y >= h as i64
                            || sem[(y * w as i64 + x) as usize] != sem[i]
                        {
                            clean = false;
                            break 'w;
                        }
                    }
                }
                if clean {
                    fb.push(e);
                }
            }
        }
        let (m1, p1) = median_p95(&mut fa.clone());
        let (m2, p2) = median_p95(&mut fb.clone());
        eprintln!(
            "frame {f}: |core slope - true slope| over {} px: median {m1:.2} deg, p95 {p1:.2} deg; away from label edges ({} px): median {m2:.2}, p95 {p2:.2}",
            fa.len(),
            fb.len()
        );
        all.extend(fa);
        away.extend(fb);
    }
    (all, away, by_class)
}

fn median_p95(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (quantile(v, 0.5), quantile(v, 0.95))
}

fn print_summary(
    n: usize,
    all: &mut [f64],
    away: &mut [f64],
    by_class: &mut [Vec<f64>; 4],
) -> [f64; 4] {
    let (m, p) = median_p95(all);
    let (ma, pa) = median_p95(away);
    eprintln!(
        "GEOMETRY vs TRUTH ({n} frames): all {} px: median {m:.2} deg, p95 {p:.2} deg; away from label edges {} px: median {ma:.2} deg, p95 {pa:.2} deg",
        all.len(),
        away.len()
    );
    for (c, v) in by_class.iter_mut().enumerate() {
        let (mc, pc) = median_p95(v);
        eprintln!(
            "  {}: {} px, median {mc:.2} deg, p95 {pc:.2} deg",
            ["soil", "bedrock", "sand", "big rock"][c],
            v.len()
        );
    }
    [m, p, ma, pa]
}

/// THE KEY CHECK: the core's geometry path on simulated frames (read back from the files as a
/// user would pass them to `regolith run`) agrees with the simulator's true slope.
#[test]
fn geometry_core_slope_agrees_with_simulator_truth() {
    let d = full_set();
    check_label_consistency(d, 3);
    let (mut all, mut away, mut by_class) = slope_errors(d, 0..3);
    let [m, p, ma, pa] = print_summary(3, &mut all, &mut away, &mut by_class);
    assert!(all.len() > 3 * 256 * 256 / 4);
    assert!(m < 2.0, "median {m}");
    assert!(ma < 2.0, "median away from edges {ma}");
    // The tail is rock faces, crater walls and depth edges (the core's window straddles them).
    assert!(p < 25.0, "p95 {p}");
    assert!(pa < 15.0, "p95 away from edges {pa}");
}

/// The same check over a whole set made by `regolith dataset`:
/// `REGOLITH_DATASET_DIR=/tmp/ds20 cargo test --release -p regolith-runner --test dataset_through_run -- --ignored --nocapture`
#[test]
#[ignore = "needs REGOLITH_DATASET_DIR"]
fn geometry_core_slope_on_a_dataset_dir() {
    let d = PathBuf::from(std::env::var("REGOLITH_DATASET_DIR").expect("REGOLITH_DATASET_DIR"));
    let n = json(&d.join("stats.json"))["frames"].as_u64().unwrap() as usize;
    check_label_consistency(&d, n);
    let (mut all, mut away, mut by_class) = slope_errors(&d, 0..n);
    print_summary(n, &mut all, &mut away, &mut by_class);
}

#[test]
fn traverse_renders_poses_in_one_world() {
    let o = TraverseOptions {
        render_size: 128,
        working_size: 64,
        world_size_m: 12.0,
        ..TraverseOptions::default()
    };
    let t = Instant::now();
    let world = traverse_world(5, &o);
    let poses = [(-3.0, 0.0, 0.0), (-2.5, 0.1, 5.0), (-2.0, 0.2, 10.0)];
    let a = render_traverse_in(&world, &poses, &o);
    let b = render_traverse_in(&world, &poses[1..2], &o);
    eprintln!(
        "traverse: 3 frames + 1 in {:.2} s",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(a.len(), 3);
    // Same pose, same frame (also alone).
    assert_eq!(a[1].frame.rgb, b[0].frame.rgb);
    assert_eq!(a[1].frame.depth_mm, b[0].frame.depth_mm);
    for (i, f) in a.iter().enumerate() {
        assert_eq!(f.index, i);
        assert_eq!(f.pose, poses[i]);
        assert_eq!((f.frame.width, f.frame.height), (64, 64));
        assert_eq!(f.camera_to_base_link, a[0].camera_to_base_link);
        let (x, y, yaw) = poses[i];
        assert_eq!(f.rover_pose, [x, y, world.height_at(x, y), yaw]);
        let t = f.base_link_to_world.translation_m;
        assert_eq!([t[0], t[1]], [x, y]);
        // camera_to_world = base_link_to_world o camera_to_base_link.
        let p = f
            .base_link_to_world
            .apply(f.camera_to_base_link.apply([0.1, 0.2, 3.0]));
        let q = f.camera_to_world.apply([0.1, 0.2, 3.0]);
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-9);
        }
        let valid = f.frame.depth_mm.iter().filter(|&&d| d > 0).count();
        assert!(valid > 64 * 64 / 4, "frame {i}: {valid} valid");
        for j in 0..64 * 64 {
            assert_eq!(f.frame.semantic[j] == 255, f.frame.depth_mm[j] == 0);
        }
    }
    assert_ne!(a[0].frame.rgb, a[2].frame.rgb);
}

/// Forward distances (base_link x, metres) of the valid pixels of a frame's centre column.
fn centre_column_reach(f: &TraverseFrame) -> Vec<f64> {
    let w = &f.frame;
    let cam = &w.camera;
    let u = w.width / 2;
    (0..w.height)
        .filter_map(|v| {
            let d = w.depth_mm[v * w.width + u];
            (d > 0).then(|| {
                let z = d as f64 / 1000.0;
                let p = [
                    (u as f64 - cam.cx) / cam.fx * z,
                    (v as f64 - cam.cy) / cam.fy * z,
                    z,
                ];
                f.camera_to_base_link.apply(p)[0]
            })
        })
        .collect()
}

#[test]
fn hazcam_sees_the_ground_the_mast_camera_starts_beyond_and_drops_far_depth() {
    let o = TraverseOptions {
        render_size: 128,
        working_size: 64,
        tilt_deg: 35.0,
        world_size_m: 12.0,
        ..TraverseOptions::default()
    };
    let h = HazcamOptions {
        render_size: 128,
        working_size: 64,
        ..HazcamOptions::default()
    };
    let world = traverse_world(5, &o);
    let pose = (-3.0, 0.0, 0.0);
    let mast = render_pose(&world, 0, pose, &o);
    let haz = render_hazcam(&world, 0, pose, &o, &h);
    let near = |f: &TraverseFrame| centre_column_reach(f).into_iter().fold(f64::MAX, f64::min);
    // The mast's image meets the ground about 1.65 m ahead of the rover centre; the hazcam's
    // from its own foot (0.6 m), so the rover's next metre is in view.
    assert!(near(&mast) > 1.4, "mast nearest {}", near(&mast));
    assert!(near(&haz) < 0.9, "hazcam nearest {}", near(&haz));
    let max_mm = (h.max_range_m * 1000.0) as u16;
    let w = &haz.frame;
    assert!(w.depth_mm.iter().all(|&d| d <= max_mm));
    assert!(w.depth_mm.iter().filter(|&&d| d > 0).count() > 64 * 64 / 4);
    for j in 0..64 * 64 {
        assert_eq!(w.semantic[j] == 255, w.depth_mm[j] == 0);
    }
    // The hazcam's mounting, not the mast's.
    let t = haz.camera_to_base_link.translation_m;
    assert_eq!(t, [h.forward_m, 0.0, h.height_m]);
}

#[test]
fn cli_dataset_frame_runs_through_regolith_run() {
    let exe = env!("CARGO_BIN_EXE_regolith");
    let d = tmp("cli");
    let out = std::process::Command::new(exe)
        .args([
            "dataset",
            "--count",
            "2",
            "--seed",
            "3",
            "--size",
            "128",
            "--working",
            "64",
        ])
        .args([
            "--frames-per-scene",
            "2",
            "--world-size-m",
            "12",
            "--workers",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "splits.json",
        "stats.json",
        "contact_sheet.png",
        "timing.json",
        "meta/0001_camera.json",
    ] {
        assert!(d.join(f).exists(), "{f}");
    }
    let run = d.join("run");
    let out = std::process::Command::new(exe)
        .arg("run")
        .arg("--geometry-only")
        .arg("--rgb")
        .arg(d.join("rgb/0001.png"))
        .arg("--depth")
        .arg(d.join("depth/0001.png"))
        .arg("--camera")
        .arg(d.join("meta/0001_camera.json"))
        .args(["--repeat", "1", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(run.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&d);
}
