//! Where a frame comes from: the built-in analytic sample scene or a user's files; and the
//! integer downscale to working resolution (through the core, as on the rover).

use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::downscale::{downscale_depth, downscale_rgb, DepthRule};
use regolith_io::camera_file::{read_camera_file, CameraFile};
use regolith_io::png_io::{read_depth_png_limited, read_rgb_png_limited, ReadLimits};
use regolith_io::pose::{HostCamera, RigidTransform};
use regolith_sim::scene::{render, SceneCamera, SceneOptions};
use std::path::Path;

/// Per-pixel truth of the analytic scene at working resolution.
#[derive(Clone)]
pub struct Truth {
    /// True slope, degrees (NaN: no surface).
    pub slope_deg: Vec<f64>,
    /// Which scene feature each pixel sees.
    pub feature: Vec<u8>,
    /// Chebyshev distance to the nearest other feature, pixels.
    pub edge_distance_px: Vec<u16>,
}

/// One RGB-D frame with its camera.
#[derive(Clone)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Interleaved RGB8.
    pub rgb: Vec<u8>,
    /// Depth, mm, 0 = invalid.
    pub depth: Vec<u16>,
    /// Camera for this resolution.
    pub camera: Camera,
    /// Known truth (sample scene only).
    pub truth: Option<Truth>,
    /// Where it came from, in words.
    pub source: String,
}

/// The built-in sample: the analytic scene rendered at `full` x `full` by the default
/// navigation camera, to be downscaled by `k`; truth rendered directly at `full / k`.
pub fn sample_frame(
    full: usize,
    k: usize,
    options: &SceneOptions,
) -> Result<(Frame, Truth), String> {
    let cam = SceneCamera::navcam(full, full);
    let frame = render(&cam, options);
    let truth_frame = render(&cam.downscaled(k), &SceneOptions::default());
    let camera = Camera {
        intrinsics: Intrinsics::from_f64(full as u16, full as u16, cam.fx, cam.fy, cam.cx, cam.cy)
            .map_err(|e| format!("sample intrinsics: {e}"))?,
        extrinsics: Extrinsics {
            rotation_q30: cam.rotation_q30,
            translation_mm: cam.translation_mm,
        },
    };
    let truth = Truth {
        slope_deg: truth_frame.true_slope_deg,
        feature: truth_frame.feature,
        edge_distance_px: truth_frame.edge_distance_px,
    };
    Ok((
        Frame {
            width: full,
            height: full,
            rgb: frame.rgb,
            depth: frame.depth_mm,
            camera,
            truth: None,
            source: format!(
                "built-in analytic scene, navigation camera {full}x{full}, depth noise {} mm at 1 m",
                options.noise_mm_at_1m
            ),
        },
        truth,
    ))
}

/// Writes a frame at its own resolution as the files a user passes to `regolith run`
/// (`rgb.png`, `depth.png`, `camera.json`) into `dir`.
pub fn export_frame(frame: &Frame, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let i = &frame.camera.intrinsics;
    let e = &frame.camera.extrinsics;
    let q16 = |x: i32| x as f64 / 65536.0;
    let mut rotation = [[0.0; 3]; 3];
    for (r, row) in rotation.iter_mut().zip(e.rotation_q30.iter()) {
        for (o, &q) in r.iter_mut().zip(row.iter()) {
            *o = q as f64 / (1u64 << 30) as f64;
        }
    }
    let cam = CameraFile {
        camera: HostCamera {
            width: frame.width,
            height: frame.height,
            fx: q16(i.fx_q16),
            fy: q16(i.fy_q16),
            cx: q16(i.cx_q16),
            cy: q16(i.cy_q16),
            camera_to_base_link: RigidTransform {
                rotation,
                translation_m: e.translation_mm.map(|t| t as f64 / 1000.0),
            },
        },
        depth_scale_mm: 1.0,
    };
    regolith_io::camera_file::write_camera_file(&dir.join("camera.json"), &cam)
        .map_err(|e| e.to_string())?;
    regolith_io::png_io::write_rgb_png(&dir.join("rgb.png"), frame.width, frame.height, &frame.rgb)
        .map_err(|e| e.to_string())?;
    regolith_io::png_io::write_gray16_png(
        &dir.join("depth.png"),
        frame.width,
        frame.height,
        &frame.depth,
    )
    .map_err(|e| e.to_string())?;
    Ok(())
}

/// A user's frame: RGB PNG, 16-bit depth PNG and the camera JSON (see `camera_file`).
pub fn user_frame(rgb_path: &Path, depth_path: &Path, camera_path: &Path) -> Result<Frame, String> {
    let cam: CameraFile = read_camera_file(camera_path).map_err(|e| e.to_string())?;
    crate::options::check_camera_for_core(&cam)
        .map_err(|e| format!("{}: {e}", camera_path.display()))?;
    // The camera file's size bounds both decoders before they allocate.
    let limits = ReadLimits::expecting(cam.width, cam.height);
    let rgb = read_rgb_png_limited(rgb_path, &limits).map_err(|e| e.to_string())?;
    let depth = read_depth_png_limited(depth_path, &limits).map_err(|e| e.to_string())?;
    if (rgb.width, rgb.height) != (cam.width, cam.height) {
        return Err(format!(
            "{}: image is {}x{} but {} says {}x{}",
            rgb_path.display(),
            rgb.width,
            rgb.height,
            camera_path.display(),
            cam.width,
            cam.height
        ));
    }
    if (depth.width, depth.height) != (cam.width, cam.height) {
        return Err(format!(
            "{}: image is {}x{} but {} says {}x{}",
            depth_path.display(),
            depth.width,
            depth.height,
            camera_path.display(),
            cam.width,
            cam.height
        ));
    }
    let mut d = depth.data;
    if cam.depth_scale_mm != 1.0 {
        // Configuration-side conversion to the core's millimetres; saturates at 65.535 m.
        for x in d.iter_mut() {
            let mm = (*x as f64 * cam.depth_scale_mm).round();
            *x = if mm >= 65535.0 { 0 } else { mm as u16 };
        }
    }
    let camera = cam
        .camera
        .to_core()
        .map_err(|e| format!("{}: {e}", camera_path.display()))?;
    Ok(Frame {
        width: cam.width,
        height: cam.height,
        rgb: rgb.data,
        depth: d,
        camera,
        truth: None,
        source: format!(
            "user frame: {}, {}, {}",
            rgb_path.display(),
            depth_path.display(),
            camera_path.display()
        ),
    })
}

/// Downscales a frame by `k` with the core's integer kernels (k = 1 returns it unchanged).
pub fn downscale(frame: Frame, k: usize, rule: &DepthRule) -> Result<Frame, String> {
    if k == 1 {
        return Ok(frame);
    }
    let (w, h) = (frame.width / k, frame.height / k);
    let mut rgb = vec![0u8; w * h * 3];
    let mut depth = vec![0u16; w * h];
    let err = |e: regolith_core::Error| {
        format!(
            "cannot downscale {}x{} by {k}: {e} (the factor must be 1..={} and divide both sides)",
            frame.width,
            frame.height,
            regolith_core::downscale::MAX_FACTOR
        )
    };
    downscale_rgb(&frame.rgb, frame.width, frame.height, k, &mut rgb).map_err(err)?;
    downscale_depth(&frame.depth, frame.width, frame.height, k, rule, &mut depth).map_err(err)?;
    let intrinsics = frame
        .camera
        .intrinsics
        .downscaled(k as u16)
        .map_err(|e| format!("cannot downscale the intrinsics by {k}: {e}"))?;
    Ok(Frame {
        width: w,
        height: h,
        rgb,
        depth,
        camera: Camera {
            intrinsics,
            extrinsics: frame.camera.extrinsics,
        },
        truth: frame.truth,
        source: format!("{}, downscaled by {k}", frame.source),
    })
}

/// The factor that brings `width x height` closest to the paper's 256 px working width
/// while dividing both sides.
pub fn auto_factor(width: usize, height: usize) -> usize {
    let mut best = 1;
    for k in 1..=regolith_core::downscale::MAX_FACTOR {
        if width.is_multiple_of(k) && height.is_multiple_of(k) && width / k >= 256 {
            best = k;
        }
    }
    best
}
