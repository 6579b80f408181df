//! `regolith bag IN.mcap --out OUT.mcap`: a camera bag in, cost grids out (regolith-bag's
//! `run_bag` around the hybrid pipeline).
//!
//! Each RGB-D pair is brought to working resolution as `regolith run` does (integer
//! downscale towards 256 px wide, core kernels), with the camera from CameraInfo and tf, and
//! goes through the core's hybrid pipeline with the embedded models and the default
//! configuration. Written per frame: `/regolith/{hybrid,semantic,roughness,appearance,
//! geometry}_grid` (nav_msgs/OccupancyGrid) and `/regolith/{semantic,roughness}_overlay`
//! (rgb8, the class map blended over the working-resolution RGB). `--layers-dir DIR` also
//! writes each frame's grids as `DIR/NNNN_<layer>_q15.npy` (u16 Q15, 65535 = unknown: the
//! exact values the OccupancyGrids are made from).

use regolith_bag::{run_bag, BagOptions, FrameLayers, GridShape, Layer, Overlay, PairedFrame};
use regolith_core::downscale::DepthRule;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::GridConfig;
use regolith_core::normals::NormalConfig;
use regolith_core::pipeline::{GridLayer, Models, PipelineConfig};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_eval::Task;
use regolith_runner::frame_input::{auto_factor, downscale, Frame};
use regolith_runner::hybrid_report::overlay;
use regolith_runner::hybrid_run::HybridRun;
use std::path::PathBuf;

/// Largest `--slop-ms`.
const MAX_SLOP_MS: f64 = 10_000.0;

#[derive(clap::Args)]
pub struct BagArgs {
    /// Input bag: a single rosbag2 .mcap file.
    pub input: PathBuf,
    /// Output bag (a single .mcap file, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// sensor_msgs/Image topic of the colour camera (rgb8 or bgr8).
    #[arg(long, default_value = "/camera/color/image_raw")]
    pub rgb_topic: String,
    /// sensor_msgs/Image topic of depth registered to the colour camera (16UC1 mm or 32FC1 m).
    #[arg(long, default_value = "/camera/depth/image_raw")]
    pub depth_topic: String,
    /// sensor_msgs/CameraInfo topic of the colour camera.
    #[arg(long, default_value = "/camera/color/camera_info")]
    pub camera_info_topic: String,
    /// Largest RGB-depth stamp difference of a pair, milliseconds (0..=10000).
    #[arg(long, default_value_t = 20.0, value_parser = parse_slop_ms)]
    pub slop_ms: f64,
    /// Also write each frame's layers as .npy into this folder (created if missing).
    #[arg(long)]
    pub layers_dir: Option<PathBuf>,
}

fn parse_slop_ms(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(0.0..=MAX_SLOP_MS).contains(&v) {
        return Err(format!("{v} is outside 0..={MAX_SLOP_MS} ms"));
    }
    Ok(v)
}

/// Whether two paths name one file (the same path, a symlink or a hard link to it).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

pub fn bag(args: BagArgs) -> Result<(), String> {
    // The output replaces its path atomically: never let that path be the input bag.
    if same_file(&args.input, &args.out) {
        return Err(format!(
            "--out {} is the input bag; choose another output file",
            args.out.display()
        ));
    }
    let opts = BagOptions {
        rgb_topic: args.rgb_topic,
        depth_topic: args.depth_topic,
        camera_info_topic: args.camera_info_topic,
        slop_ns: (args.slop_ms * 1e6).round() as u64,
        ..BagOptions::default()
    };
    if let Some(dir) = &args.layers_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create the folder: {e}", dir.display()))?;
    }
    let grid = GridConfig::DEFAULT;
    let blobs: Vec<&[u8]> = regolith_models::DEFAULT.iter().map(|m| m.blob).collect();
    let models = match blobs.as_slice() {
        [m] => Models::Multitask(m),
        [s, r] => Models::TwoNets {
            semantic: s,
            roughness: r,
        },
        _ => return Err("no embedded model".to_string()),
    };
    let mut hybrid: Option<HybridRun<'_>> = None;
    let layers_dir = args.layers_dir.clone();
    let mut process = |f: &PairedFrame| -> Result<FrameLayers, String> {
        let camera = f
            .camera
            .to_core()
            .map_err(|e| format!("camera rejected: {e}"))?;
        let full = Frame {
            width: f.camera.width,
            height: f.camera.height,
            rgb: f.rgb.clone(),
            depth: f.depth_mm.clone(),
            camera,
            truth: None,
            source: format!("bag frame {}", f.index),
        };
        let k = auto_factor(full.width, full.height);
        let frame = downscale(full, k, &DepthRule::DEFAULT)?;
        if hybrid
            .as_ref()
            .is_none_or(|h| h.pipeline.geometry().camera != frame.camera)
        {
            let config = PipelineConfig::new(
                GeometryConfig {
                    camera: frame.camera,
                    normals: NormalConfig::DEFAULT,
                    slope_cost: SlopeCostParams::DEFAULT,
                    grid,
                },
                models,
            );
            hybrid = Some(HybridRun::new(&config)?);
        }
        let Some(run) = hybrid.as_mut() else {
            return Err("no pipeline".to_string());
        };
        run.process(&frame.rgb, &frame.depth)?;
        let shape = GridShape {
            cells_x: u32::from(grid.cells_x),
            cells_y: u32::from(grid.cells_y),
            resolution_m: f64::from(grid.resolution_mm) / 1000.0,
        };
        let layers: Vec<(Layer, Vec<u16>)> = [
            (Layer::Hybrid, GridLayer::Hybrid),
            (Layer::Semantic, GridLayer::Semantic),
            (Layer::Roughness, GridLayer::Roughness),
            (Layer::Appearance, GridLayer::Appearance),
            (Layer::Geometry, GridLayer::Geometry),
        ]
        .into_iter()
        .map(|(l, g)| (l, run.grid(g).iter().map(|c| c.0).collect()))
        .collect();
        if let Some(dir) = &layers_dir {
            for (layer, values) in &layers {
                let path = dir.join(format!("{:04}_{}_q15.npy", f.index, layer.name()));
                regolith_io::npy::write_npy(
                    &path,
                    &[shape.cells_y as usize, shape.cells_x as usize],
                    values,
                )
                .map_err(|e| e.to_string())?;
            }
        }
        let (classes, levels, _, _) = run.heads();
        let overlays = [
            ("semantic_overlay", Task::Semantic, classes),
            ("roughness_overlay", Task::Roughness, levels),
        ]
        .into_iter()
        .map(|(name, task, labels)| {
            let img = overlay(task, &frame.rgb, labels, frame.width, frame.height);
            Overlay {
                name: name.to_string(),
                width: img.width as u32,
                height: img.height as u32,
                rgb: img.data,
            }
        })
        .collect();
        Ok(FrameLayers {
            grid: shape,
            layers,
            overlays,
        })
    };
    let report = run_bag(&args.input, &args.out, &opts, &mut process).map_err(|e| e.to_string())?;
    println!(
        "regolith bag: {} RGB, {} depth frames, {} pairs within {} ms -> {} ({})",
        report.rgb_frames,
        report.depth_frames,
        report.pairs,
        args.slop_ms,
        args.out.display(),
        report.topics.join(", ")
    );
    Ok(())
}
