//! Tests of the analytic RGB-D scene (`regolith_sim::scene`).

use regolith_sim::scene::*;

fn navcam256() -> SceneFrame {
    render(&SceneCamera::navcam(256, 256), &SceneOptions::default())
}

fn count(frame: &SceneFrame, feature: u8) -> usize {
    frame.feature.iter().filter(|&&f| f == feature).count()
}

fn f64_bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_frames_identical(a: &SceneFrame, b: &SceneFrame) {
    assert_eq!(a.camera, b.camera);
    assert_eq!(a.depth_mm, b.depth_mm);
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.feature, b.feature);
    assert_eq!(a.edge_distance_px, b.edge_distance_px);
    assert_eq!(f64_bits(&a.true_slope_deg), f64_bits(&b.true_slope_deg));
    let na: Vec<u64> = a
        .true_normal
        .iter()
        .flatten()
        .map(|x| x.to_bits())
        .collect();
    let nb: Vec<u64> = b
        .true_normal
        .iter()
        .flatten()
        .map(|x| x.to_bits())
        .collect();
    assert_eq!(na, nb);
}

#[test]
fn render_is_deterministic() {
    assert_frames_identical(&navcam256(), &navcam256());
    let noisy = SceneOptions {
        noise_mm_at_1m: 2.0,
        seed: 7,
    };
    let cam = SceneCamera::navcam(128, 96);
    assert_frames_identical(&render(&cam, &noisy), &render(&cam, &noisy));
}

#[test]
fn buffer_sizes_and_no_return_consistency() {
    let f = navcam256();
    let n = 256 * 256;
    assert_eq!(f.depth_mm.len(), n);
    assert_eq!(f.rgb.len(), 3 * n);
    assert_eq!(f.true_slope_deg.len(), n);
    assert_eq!(f.true_normal.len(), n);
    assert_eq!(f.feature.len(), n);
    assert_eq!(f.edge_distance_px.len(), n);
    for i in 0..n {
        let none = f.depth_mm[i] == 0;
        assert_eq!(none, f.feature[i] == FEATURE_NONE, "pixel {i}");
        assert_eq!(none, f.true_slope_deg[i].is_nan(), "pixel {i}");
        assert_eq!(
            none,
            f.true_normal[i].iter().all(|x| x.is_nan()),
            "pixel {i}"
        );
    }
}

#[test]
fn true_normal_is_unit_and_up() {
    let f = navcam256();
    for (i, n) in f.true_normal.iter().enumerate() {
        if f.depth_mm[i] == 0 {
            continue;
        }
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-12, "pixel {i}: |n| = {len}");
        assert!(n[2] >= 0.0, "pixel {i}: normal {n:?} points down");
        let slope = n[2].acos().to_degrees();
        assert!((slope - f.true_slope_deg[i]).abs() < 1e-6, "pixel {i}");
    }
}

/// Signed distance of `p` to the analytic surface of `feature`, from the public scene description.
fn surface_distance(feature: u8, p: [f64; 3]) -> f64 {
    match feature {
        FEATURE_GROUND => p[2],
        FEATURE_BOULDER => {
            let c = BOULDER.centre_m;
            let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - BOULDER.radius_m
        }
        FEATURE_STEP_FACE => p[0] - STEP.x_front_m,
        FEATURE_STEP_TOP => p[2] - STEP.height_m,
        f => {
            let s = SLOPES
                .iter()
                .find(|s| s.feature == f)
                .expect("planar slope feature");
            (p[2] - s.gradient * (p[0] - s.x_start_m)) / (1.0 + s.gradient * s.gradient).sqrt()
        }
    }
}

fn in_sector(p: [f64; 3], lmin: f64, lmax: f64, tol: f64) -> bool {
    let dx = p[0] - SECTOR_APEX_M[0];
    let dy = p[1] - SECTOR_APEX_M[1];
    dy >= lmin * dx - tol && dy <= lmax * dx + tol
}

#[test]
fn back_projected_depth_lies_on_feature_surface() {
    for cam in [SceneCamera::navcam(256, 256), SceneCamera::navcam(200, 150)] {
        let f = render(&cam, &SceneOptions::default());
        let mut checked = 0usize;
        for v in 0..cam.height {
            for u in 0..cam.width {
                let i = v * cam.width + u;
                if f.depth_mm[i] == 0 {
                    continue;
                }
                let feat = f.feature[i];
                assert_ne!(
                    feat, FEATURE_WALL,
                    "side/back faces must be invisible from the navcam"
                );
                let p = cam.back_project(u, v, f.depth_mm[i] as f64 / 1000.0);
                let ray = cam.ray_optical(u, v);
                let ray_len = (ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]).sqrt();
                // Depth rounding moves the point by at most 0.5 mm along the ray.
                let tol = 0.5e-3 * ray_len + 1e-9;
                let d = surface_distance(feat, p);
                assert!(
                    d.abs() <= tol,
                    "pixel ({u},{v}) feature {feat}: {d} m off the surface (tol {tol})"
                );
                // And within the feature's region (loosely: a few cm).
                let r = 0.02;
                match feat {
                    FEATURE_GROUND => {}
                    FEATURE_BOULDER => assert!(p[2] >= -r),
                    FEATURE_STEP_FACE => {
                        assert!(p[2] >= -r && p[2] <= STEP.height_m + r);
                        assert!(in_sector(p, STEP.lateral_min, STEP.lateral_max, r));
                    }
                    FEATURE_STEP_TOP => {
                        assert!(p[0] >= STEP.x_front_m - r && p[0] <= STEP.x_back_m + r);
                        assert!(in_sector(p, STEP.lateral_min, STEP.lateral_max, r));
                    }
                    _ => {
                        let s = SLOPES.iter().find(|s| s.feature == feat).unwrap();
                        assert!(
                            p[0] >= s.x_start_m - r && p[0] <= s.x_end_m + r,
                            "pixel ({u},{v}) x {}",
                            p[0]
                        );
                        assert!(in_sector(p, s.lateral_min, s.lateral_max, r));
                    }
                }
                checked += 1;
            }
        }
        assert!(checked > cam.width * cam.height / 2);
    }
}

#[test]
fn slope_features_have_true_slope_of_their_gradient() {
    let f = navcam256();
    for s in SLOPES.iter() {
        let expected = s.gradient.atan().to_degrees();
        assert_eq!(
            feature_true_slope_deg(s.feature).map(|x| (x - expected).abs() < 1e-12),
            Some(true)
        );
        let mut n = 0;
        for i in 0..f.feature.len() {
            if f.feature[i] == s.feature {
                assert!(
                    (f.true_slope_deg[i] - expected).abs() < 1e-9,
                    "feature {}: {}",
                    s.feature,
                    f.true_slope_deg[i]
                );
                n += 1;
            }
        }
        assert!(n >= 200, "feature {} has only {n} pixels", s.feature);
    }
    for (feat, expected) in [
        (FEATURE_GROUND, 0.0),
        (FEATURE_STEP_TOP, 0.0),
        (FEATURE_STEP_FACE, 90.0),
    ] {
        for i in 0..f.feature.len() {
            if f.feature[i] == feat {
                assert!((f.true_slope_deg[i] - expected).abs() < 1e-9);
            }
        }
    }
    // Boulder: no overhang, slope ranges up to the rim angle acos(depth of centre / r).
    let rim = (-BOULDER.centre_m[2] / BOULDER.radius_m)
        .acos()
        .to_degrees();
    for i in 0..f.feature.len() {
        if f.feature[i] == FEATURE_BOULDER {
            assert!(f.true_slope_deg[i] <= rim + 1e-6);
        }
    }
    // The human-readable names quote the same slopes.
    let names = feature_names();
    for &(id, name) in names {
        if let Some(deg) = feature_true_slope_deg(id) {
            assert!(
                name.contains(&format!("({deg:.2} deg)")),
                "{name} vs {deg:.2}"
            );
        }
    }
    assert!(names
        .iter()
        .any(|&(id, name)| id == FEATURE_BOULDER && name.contains(&format!("{rim:.2} deg"))));
    assert!(feature_true_slope_deg(FEATURE_RAMP).unwrap() > 70.0);
}

#[test]
fn navcam_sees_every_feature() {
    let f = navcam256();
    println!("navcam 256x256 feature pixel counts:");
    for &(id, name) in feature_names() {
        println!("  {id:3} {:6}  {name}", count(&f, id));
    }
    for feat in [
        FEATURE_GROUND,
        FEATURE_RAMP,
        FEATURE_STEP_FACE,
        FEATURE_STEP_TOP,
        FEATURE_BOULDER,
    ] {
        assert!(
            count(&f, feat) >= 200,
            "feature {feat}: {} pixels",
            count(&f, feat)
        );
    }
    assert_eq!(count(&f, FEATURE_WALL), 0);
    // Mostly ground, little or no sky; ramp pixels really are untraversable.
    assert!(count(&f, FEATURE_GROUND) > 256 * 256 / 3);
    assert!(count(&f, FEATURE_NONE) < 256 * 256 / 50);
    for i in 0..f.feature.len() {
        if f.feature[i] == FEATURE_RAMP {
            assert!(f.true_slope_deg[i] > 70.0);
        }
        if f.depth_mm[i] != 0 {
            assert!(
                (1500..=15000).contains(&f.depth_mm[i]),
                "depth {}",
                f.depth_mm[i]
            );
        }
    }
    // Some pixels are well away from every discontinuity.
    for feat in [
        FEATURE_GROUND,
        FEATURE_RAMP,
        FEATURE_BOULDER,
        FEATURE_STEP_FACE,
    ] {
        let far = (0..f.feature.len())
            .filter(|&i| f.feature[i] == feat && f.edge_distance_px[i] >= 3)
            .count();
        assert!(far >= 50, "feature {feat}: {far} interior pixels");
    }
}

#[test]
fn depth_content_hash() {
    // Published FNV-1a 64 test vectors: "" and "foobar" (as little-endian u16 pairs "fo","ob","ar").
    assert_eq!(fnv1a64_depth(&[]), 0xcbf2_9ce4_8422_2325);
    assert_eq!(
        fnv1a64_depth(&[
            u16::from_le_bytes(*b"fo"),
            u16::from_le_bytes(*b"ob"),
            u16::from_le_bytes(*b"ar")
        ]),
        0x8594_4171_f739_67e8
    );
    let a = navcam256();
    let h = fnv1a64_depth(&a.depth_mm);
    println!("FNV-1a64(depth_mm, navcam 256x256, no noise) = {h:#018x}");
    assert_eq!(h, fnv1a64_depth(&navcam256().depth_mm));
    // Noise changes the content but not the return mask.
    let noisy = render(
        &SceneCamera::navcam(256, 256),
        &SceneOptions {
            noise_mm_at_1m: 1.0,
            seed: 1,
        },
    );
    assert_ne!(fnv1a64_depth(&noisy.depth_mm), h);
}

#[test]
fn noise_is_bounded_seeded_and_keeps_the_mask() {
    let cam = SceneCamera::navcam(256, 256);
    let clean = render(&cam, &SceneOptions::default());
    let amp = 3.0;
    let a = render(
        &cam,
        &SceneOptions {
            noise_mm_at_1m: amp,
            seed: 11,
        },
    );
    let b = render(
        &cam,
        &SceneOptions {
            noise_mm_at_1m: amp,
            seed: 12,
        },
    );
    assert_ne!(a.depth_mm, b.depth_mm);
    assert_eq!(a.feature, clean.feature);
    assert_eq!(a.rgb, clean.rgb);
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let mut n = 0usize;
    for i in 0..clean.depth_mm.len() {
        assert_eq!(a.depth_mm[i] == 0, clean.depth_mm[i] == 0);
        if clean.depth_mm[i] == 0 {
            continue;
        }
        let z = clean.depth_mm[i] as f64 / 1000.0;
        let diff = a.depth_mm[i] as f64 - clean.depth_mm[i] as f64;
        assert!(
            diff.abs() <= 6f64.sqrt() * amp * z * z * 1.001 + 1.0,
            "pixel {i}: {diff} mm at {z} m"
        );
        let e = diff / (amp * z * z);
        sum += e;
        sum2 += e * e;
        n += 1;
    }
    // Zero mean, std-dev = noise_mm_at_1m at 1 m (scaled by z^2).
    let mean = sum / n as f64;
    let std = (sum2 / n as f64 - mean * mean).sqrt();
    assert!(mean.abs() < 0.02, "mean {mean}");
    assert!((std - 1.0).abs() < 0.03, "std {std}");
}

#[test]
fn downscaled_camera_matches_lower_resolution_navcam() {
    assert_eq!(
        SceneCamera::navcam(1024, 1024).downscaled(4),
        SceneCamera::navcam(256, 256)
    );
    assert_eq!(
        SceneCamera::navcam(512, 512).downscaled(1),
        SceneCamera::navcam(512, 512)
    );
    let c = SceneCamera::navcam(640, 480).downscaled(2);
    assert_eq!((c.width, c.height), (320, 240));
    assert_eq!((c.cx, c.cy), (159.5, 119.5));
    // The Q30 rotation is orthonormal to quantisation accuracy and pitches 30 deg down.
    let r = SceneCamera::navcam(8, 8).rotation_f64();
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            let e = if i == j { 1.0 } else { 0.0 };
            assert!((d - e).abs() < 4.0 / (1u64 << 30) as f64);
        }
    }
    assert_eq!(r[2][2], -0.5); // optical z has base z = -sin 30 deg
    assert_eq!(
        SceneCamera::navcam(8, 8).translation_mm,
        NAVCAM_TRANSLATION_MM
    );
}

#[test]
fn edge_distance_matches_brute_force() {
    let cam = SceneCamera::navcam(48, 40);
    let f = render(&cam, &SceneOptions::default());
    let (w, h) = (cam.width, cam.height);
    for v in 0..h {
        for u in 0..w {
            let l = f.feature[v * w + u];
            let mut best = 255usize;
            for qv in 0..h {
                for qu in 0..w {
                    if f.feature[qv * w + qu] != l {
                        best = best.min(u.abs_diff(qu).max(v.abs_diff(qv)));
                    }
                }
            }
            assert_eq!(
                f.edge_distance_px[v * w + u] as usize,
                best.min(255),
                "pixel ({u},{v})"
            );
        }
    }
}

#[test]
fn render_1024_timing() {
    let cam = SceneCamera::navcam(1024, 1024);
    let t = std::time::Instant::now();
    let f = render(
        &cam,
        &SceneOptions {
            noise_mm_at_1m: 1.0,
            seed: 3,
        },
    );
    println!("render 1024x1024: {:?}", t.elapsed());
    assert_eq!(f.depth_mm.len(), 1024 * 1024);
}

#[test]
fn scene_camera_host_pose_is_exactly_its_quantized_pose() {
    for cam in [
        SceneCamera::navcam(256, 256),
        SceneCamera::navcam(640, 480).downscaled(2),
    ] {
        let core = cam.camera.to_core().expect("navcam fits the core");
        assert_eq!(core.extrinsics.rotation_q30, cam.rotation_q30);
        assert_eq!(core.extrinsics.translation_mm, cam.translation_mm);
        assert_eq!(cam.camera.camera_to_base_link.rotation, cam.rotation_f64());
        assert_eq!(
            cam.camera.camera_to_base_link.translation_m,
            cam.translation_m()
        );
    }
}
