//! `regolith ros`: a live ROS 2 node over DDS (regolith-ros) running the hybrid pipeline on
//! each RGB-depth pair and publishing the five grids (runner/ros/README.md).

use crate::paired_frame_run::PairedFrameRun;
use crate::world_map_fold::{fold_world, WorldMap, WorldMapArgs};
use regolith_ros::{domain_from_env, run_node, stop_on_signals, NodeConfig};
use regolith_runner::options::parse_slop_ms;
use regolith_runner::params_file::{self, pick, CameraTopics};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct RosArgs {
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
    /// Depth of each bounded queue (DDS reader caches, pairing queues), 1..=64.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub queue: u16,
    /// ROS 2 parameter file (`regolith_node: ros__parameters:`; runner/ros/params/
    /// regolith_node.yaml lists every parameter): pipeline settings, topics, slop and queue;
    /// the flags given here override it.
    #[arg(long, value_name = "FILE.yaml")]
    pub params: Option<PathBuf>,
    /// Ids of the flags given on the command line (filled in by main).
    #[arg(skip)]
    pub explicit: Vec<String>,
    /// Also publish the semantic and roughness overlays (sensor_msgs/Image rgb8) on
    /// /regolith/semantic_overlay and /regolith/roughness_overlay.
    #[arg(long)]
    pub overlays: bool,
    /// A stats line (counts, drops, latency) every this many seconds while they change;
    /// 0: only at exit.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(0..=86400))]
    pub stats_secs: u32,
    /// The world map (`--world-map odom`): each frame's hybrid grid folded in at its
    /// base_link pose from /tf at the RGB stamp, published on /regolith/map.
    #[command(flatten)]
    pub world: WorldMapArgs,
}

pub fn ros(args: RosArgs) -> Result<(), String> {
    let domain_id = domain_from_env(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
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
    let cfg = NodeConfig {
        rgb_topic: topics.rgb,
        depth_topic: topics.depth,
        camera_info_topic: topics.camera_info,
        slop_ns: (slop_ms * 1e6).round() as u64,
        queue: usize::from(pick(given("queue"), args.queue, node.map(|n| n.queue))),
        domain_id,
        overlays: args.overlays,
        world_frame: world_args.world_map.clone(),
        stats_every: (args.stats_secs > 0)
            .then(|| std::time::Duration::from_secs(u64::from(args.stats_secs))),
        ..NodeConfig::default()
    };
    let overlays = cfg.overlays;
    let stop = stop_on_signals()?;
    let settings = params.as_ref().map(|p| p.pipeline).unwrap_or_default();
    let mut runner = PairedFrameRun::new(settings)?;
    let mut world: Option<WorldMap> = None;
    eprintln!(
        "regolith ros: node /regolith_node on domain {domain_id}: {} + {} (slop {} ms) + {}, \
         /tf_static, /tf -> /regolith/{{hybrid,semantic,roughness,appearance,geometry}}_grid",
        cfg.rgb_topic, cfg.depth_topic, slop_ms, cfg.camera_info_topic
    );
    if let Some(w) = &cfg.world_frame {
        eprintln!("regolith ros: world map in '{w}' -> /regolith/map");
    }
    let mut frame = |f: &regolith_bag::PairedFrame| {
        let mut out = runner.run(f, overlays)?;
        fold_world(&mut world, &world_args, &settings.grid, f, &mut out)?;
        Ok(out)
    };
    let stats = run_node(&cfg, &stop, &mut frame, &mut |line| {
        eprintln!("regolith ros: {line}")
    })?;
    eprintln!("regolith ros: stopped: {}", stats.line());
    Ok(())
}
