//! `regolith bag IN.mcap --out OUT.mcap`: a camera bag in, cost grids out (regolith-bag's
//! `run_bag` around the hybrid pipeline).
//!
//! Each RGB-D pair, with the camera from CameraInfo and tf, goes through the hybrid pipeline
//! as [`PairedFrameRun`] runs it. Written per frame: `/regolith/{hybrid,semantic,roughness,appearance,
//! geometry}_grid` (nav_msgs/OccupancyGrid) and `/regolith/{semantic,roughness}_overlay`
//! (rgb8, the class map blended over the working-resolution RGB). `--layers-dir DIR` also
//! writes each frame's grids as `DIR/NNNN_<layer>_q15.npy` (u16 Q15, 65535 = unknown: the
//! exact values the OccupancyGrids are made from). `--world-map FRAME` folds each hybrid grid
//! into the core's world map (`regolith_core::global_map`, its update rule) at the frame's
//! `base_link` pose in FRAME from the bag's tf, and writes the map after each frame on
//! `/regolith/map` (OccupancyGrid in FRAME): the pose input for recorded data.

use crate::paired_frame_run::PairedFrameRun;
use crate::world_map_fold::{fold_world, WorldMap, WorldMapArgs};
use regolith_bag::{run_bag, BagOptions, FrameLayers, PairedFrame};
use regolith_runner::options::parse_slop_ms;
use regolith_runner::params_file::{self, CameraTopics};
use std::path::PathBuf;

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
    /// ROS 2 parameter file (`regolith_node: ros__parameters:`; runner/ros/params/
    /// regolith_node.yaml lists every parameter): pipeline settings, topics and slop; the
    /// topic and slop flags given here override it.
    #[arg(long, value_name = "FILE.yaml")]
    pub params: Option<PathBuf>,
    #[command(flatten)]
    pub world: WorldMapArgs,
    /// Ids of the flags given on the command line (filled in by main).
    #[arg(skip)]
    pub explicit: Vec<String>,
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
    let params = args.params.as_deref().map(params_file::load).transpose()?;
    if let Some(p) = &params {
        params_file::note_skipped(p, args.params.as_deref());
    }
    let given = |id: &str| args.explicit.iter().any(|e| e == id);
    let node = params.as_ref().map(|p| &p.node);
    let topics = params_file::camera_topics(
        &given,
        CameraTopics {
            rgb: args.rgb_topic,
            depth: args.depth_topic,
            camera_info: args.camera_info_topic,
            slop_ms: args.slop_ms,
        },
        node,
    );
    let slop_ms = topics.slop_ms;
    let world_args = args.world.clone().with_file(&given, node);
    world_args.check()?;
    let opts = BagOptions {
        rgb_topic: topics.rgb,
        depth_topic: topics.depth,
        camera_info_topic: topics.camera_info,
        slop_ns: (slop_ms * 1e6).round() as u64,
        world_frame: world_args.world_map.clone(),
        ..BagOptions::default()
    };
    if let Some(dir) = &args.layers_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create the folder: {e}", dir.display()))?;
    }
    let settings = params.as_ref().map(|p| p.pipeline).unwrap_or_default();
    let mut runner = PairedFrameRun::new(settings)?;
    let layers_dir = args.layers_dir.clone();
    let mut world: Option<WorldMap> = None;
    let mut process = |f: &PairedFrame| -> Result<FrameLayers, String> {
        let mut out = runner.run(f, true)?;
        fold_world(&mut world, &world_args, &settings.grid, f, &mut out)?;
        if let Some(dir) = &layers_dir {
            let shape = out.grid;
            for (layer, values) in &out.layers {
                let path = dir.join(format!("{:04}_{}_q15.npy", f.index, layer.name()));
                regolith_io::npy::write_npy(
                    &path,
                    &[shape.cells_y as usize, shape.cells_x as usize],
                    values,
                )
                .map_err(|e| e.to_string())?;
            }
        }
        Ok(out)
    };
    let report = run_bag(&args.input, &args.out, &opts, &mut process).map_err(|e| e.to_string())?;
    println!(
        "regolith bag: {} RGB, {} depth frames, {} pairs within {} ms -> {} ({})",
        report.rgb_frames,
        report.depth_frames,
        report.pairs,
        slop_ms,
        args.out.display(),
        report.topics.join(", ")
    );
    Ok(())
}
