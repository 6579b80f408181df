//! `regolith`: runs the Regolith core on a frame and writes what a person and a script need.

use clap::builder::RangedU64ValueParser;
use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use regolith_core::downscale::{DepthRule, MAX_FACTOR};
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::{Aggregation, GridConfig};
use regolith_core::normals::{NormalConfig, MAX_RADIUS};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_io::out_dir;
use regolith_runner::frame_input::{
    auto_factor, downscale, export_frame, sample_frame, user_frame, Frame,
};
use regolith_runner::geometry_run::GeometryRun;
use regolith_runner::hybrid_command::MAX_MODEL_BYTES;
use regolith_runner::options;
use regolith_runner::params_file::pick;
use regolith_runner::pipeline_settings::PipelineSettings;
use regolith_runner::report::{summary, write_outputs, RUN_MANIFEST, RUN_OUTPUT_SET};
use regolith_sim::scene::SceneOptions;
use std::path::PathBuf;
use std::process::ExitCode;

mod bag_command;
mod paired_frame_run;
mod play_command;
mod ros_command;
mod sim_bag;
mod sim_command;
mod sim_record;
mod world_map_fold;

/// Side of the built-in sample frame, pixels.
const SAMPLE_SIDE: usize = 1024;
/// Largest `--repeat`.
const MAX_REPEAT: u64 = 1000;
/// Largest `--workers` (each holds a world and a frame).
const MAX_WORKERS: usize = 64;

#[derive(Parser)]
#[command(
    name = "regolith",
    version,
    about = "Deterministic terrain-traversability core for planetary rovers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum AggregationArg {
    Mean,
    Max,
}

#[derive(Clone, Copy, ValueEnum)]
enum OneSidedArg {
    /// c_H unknown where only one side saw the cell.
    Strict,
    /// c_H = the known side's cost there.
    UseKnown,
}

#[derive(Subcommand)]
enum Command {
    /// Run the hybrid pipeline (appearance networks + geometry, fused) on one RGB-D frame
    /// (the built-in simulated frame unless --rgb/--depth/--camera or --frames are given) and
    /// write summary.json, pictures (hybrid_grid.png is the map) and .npy layers into --out.
    /// With --geometry-only: the geometry half alone (on the built-in analytic scene with its
    /// slope truth unless a frame is given).
    Run {
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// RGB PNG of a user frame (8-bit).
        #[arg(long, requires_all = ["depth", "camera"])]
        rgb: Option<PathBuf>,
        /// Depth PNG of a user frame (16-bit grey, millimetres, 0 = invalid; REP-118).
        #[arg(long, requires_all = ["rgb", "camera"])]
        depth: Option<PathBuf>,
        /// Camera JSON of a user frame (see the README).
        #[arg(long, requires_all = ["rgb", "depth"])]
        camera: Option<PathBuf>,
        /// Integer downscale factor to working resolution, 1..=16, dividing both sides
        /// (default: towards 256 px wide).
        #[arg(long, value_parser = RangedU64ValueParser::<usize>::new().range(1..=MAX_FACTOR as u64))]
        downscale: Option<usize>,
        /// Normal window radius in pixels (window (2r+1)^2), 1..=7.
        #[arg(long, default_value_t = NormalConfig::DEFAULT.radius_px,
              value_parser = clap::value_parser!(u8).range(1..=MAX_RADIUS as i64))]
        radius: u8,
        /// Fewest valid points in the window for a normal, 3..=(2r+1)^2 for the smallest
        /// radius (default: more than half of the smallest window).
        #[arg(long)]
        min_neighbours: Option<u16>,
        /// Depth-adaptive normal window: depth (mm) at which a 1000 px focal length gives
        /// radius 1; radius = clamp(round(sqrt(z / Z1 * fx / 1000)), --min-radius, --radius).
        /// 0: the fixed window of --radius.
        #[arg(long, default_value_t = NormalConfig::DEFAULT.unit_depth_mm)]
        unit_depth_mm: u16,
        /// Smallest radius of the depth-adaptive window, 1..=--radius.
        #[arg(long)]
        min_radius: Option<u8>,
        /// Equation 1 soft threshold, degrees (0 < t_soft < t).
        #[arg(long, default_value_t = 30.0, value_parser = options::parse_threshold_deg)]
        t_soft_deg: f64,
        /// Equation 1 threshold, degrees (t <= 90).
        #[arg(long, default_value_t = 70.0, value_parser = options::parse_threshold_deg)]
        t_deg: f64,
        /// Grid side, metres (square grid centred on base_link); a whole number of cells,
        /// at most 2048 per side.
        #[arg(long, default_value_t = 10.0, value_parser = options::parse_grid_m)]
        grid_m: f64,
        /// Grid resolution, metres (whole millimetres, 0.001..=65.535).
        #[arg(long, default_value_t = 0.1, value_parser = options::parse_resolution_m)]
        resolution_m: f64,
        /// Per-cell aggregation.
        #[arg(long, value_enum, default_value_t = AggregationArg::Mean)]
        aggregation: AggregationArg,
        /// Sample scene only: depth noise standard deviation at 1 m, mm (grows with range^2),
        /// 0..=1000.
        #[arg(long, default_value_t = 0.0, value_parser = options::parse_noise_mm_at_1m)]
        noise_mm_at_1m: f64,
        /// Sample scene only: seed of the depth noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Times to run the geometry path on the frame (the fastest is reported), 1..=1000.
        #[arg(long, default_value_t = 5,
              value_parser = RangedU64ValueParser::<usize>::new().range(1..=MAX_REPEAT))]
        repeat: usize,
        /// Write into an --out folder that also holds files regolith run did not write
        /// (they are left alone; regolith run's own files are cleared first).
        #[arg(long)]
        force: bool,
        /// The geometry half only (no networks); without a frame, the built-in analytic scene
        /// with its slope truth.
        #[arg(long)]
        geometry_only: bool,
        /// A folder of frames in the layout `regolith dataset` writes (rgb/NNNN.png,
        /// depth/NNNN.png, meta/NNNN_camera.json): every frame, outputs in --out/NNNN/.
        #[arg(long, conflicts_with_all = ["rgb", "depth", "camera", "geometry_only"])]
        frames: Option<PathBuf>,
        /// Int8 model blob (.rgm): one multitask model, or two (semantic, then roughness);
        /// default: the shipped model embedded in this binary.
        #[arg(
            long = "model",
            value_name = "FILE.rgm",
            conflicts_with = "geometry_only"
        )]
        models: Vec<PathBuf>,
        /// w_S of c_A = w_S c_sem + (1 - w_S) c_rough, 0..=1 (rounded to Q15).
        #[arg(long, default_value_t = 0.7, value_parser = options::parse_weight)]
        w_semantic: f64,
        /// w_A of c_H = w_A c_A + (1 - w_A) c_G, 0..=1 (rounded to Q15).
        #[arg(long, default_value_t = 0.5, value_parser = options::parse_weight)]
        w_appearance: f64,
        /// c_H of a cell only one side saw.
        #[arg(long, value_enum, default_value_t = OneSidedArg::Strict)]
        one_sided: OneSidedArg,
        /// Re-check the model blobs' CRC every this many frames, 1..=1000000.
        #[arg(long, default_value_t = 1,
              value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
        integrity_period: u32,
        /// Class veto on c_A and c_H, `CLASS:CONF:SHARE` (CLASS soil, bedrock, sand or
        /// big_rock; CONF, SHARE in (0, 1]): cells where at least SHARE of the pixels are
        /// CLASS at head confidence >= CONF cost 1.0. `off` gives the paper's map; the default
        /// is the one the closed-loop measurement chose (README "Closed loop (measured)").
        #[arg(long, default_value = "sand:0.8:0.5", value_parser = options::parse_class_veto)]
        class_veto: options::ClassVetoArg,
        /// Semantic veto on c_A and c_H, `T` or `T:F` (in (0, 1]): cells whose c_sem reaches
        /// T cost at least F (default 1.0: forbidden). `off` gives the paper's map; the
        /// default 0.9 keeps cells the head calls big rock forbidden (c_sem 1.0), the rule the
        /// closed-loop measurement chose (README "Closed loop (measured)").
        #[arg(long, default_value = "0.9", value_parser = options::parse_veto)]
        veto_semantic: options::VetoArg,
        /// Built-in simulated frame: its index in the held-out simulated set.
        #[arg(long, default_value_t = 0,
              value_parser = RangedU64ValueParser::<usize>::new().range(0..=9999))]
        sim_frame: usize,
        /// Print less (no progress bar, no summary line).
        #[arg(long)]
        quiet: bool,
        /// ROS 2 parameter file (`regolith_node: ros__parameters:`, as `regolith ros
        /// --params`): thresholds, normals, grid, weights, tables, one-sided rule, CRC period;
        /// flags given here override it (--grid-m replaces its cell counts).
        #[arg(long, value_name = "FILE.yaml")]
        params: Option<PathBuf>,
    },
    /// Render the synthetic training set (paper Section 3.2): RGB, depth, semantic and roughness
    /// labels, true slope and metadata per frame at working resolution, plus splits.json,
    /// stats.json (class shares, Weighted Cross Entropy weights), contact sheets and timing.json.
    Dataset(DatasetArgs),
    /// Evaluate appearance networks over a dataset split: the int8 core and the float ONNX
    /// (tract) against the labels; writes metrics.json, confusion matrices, overlays and
    /// the appearance-cost error against the ground-truth cost.
    Eval(EvalArgs),
    /// Read a rosbag2 (MCAP) camera bag (sensor_msgs/Image RGB and depth, CameraInfo, tf) and
    /// write a bag of nav_msgs/OccupancyGrid cost grids and overlays (runner/bag/README.md).
    Bag(bag_command::BagArgs),
    /// A live ROS 2 node over DDS (no ROS install): subscribes to camera images, CameraInfo
    /// and tf, publishes the five nav_msgs/OccupancyGrid cost grids (runner/ros/README.md).
    Ros(ros_command::RosArgs),
    /// Publish a rosbag2 (MCAP) bag's topics over DDS with their recorded timing, like
    /// `ros2 bag play` (runner/ros/README.md).
    Play(play_command::PlayArgs),
    /// Record a simulated traverse as a rosbag2 (MCAP) camera bag for `regolith bag`.
    SimBag(sim_bag::SimBagArgs),
    /// Closed-loop traverses in the simulator: perceive, map, plan with the core's A*, drive;
    /// scored against ground truth (summary.json, pictures; runner/closed_loop/README.md).
    Sim(sim_command::SimArgs),
    /// Join the scene files of `regolith sim --shard` runs into one summary.
    SimMerge(sim_command::SimMergeArgs),
    /// Runs the geometry path of the sample frame on a thread with a stack of --bytes and
    /// exits 0 if it completes (a stack overflow aborts the process). Used by
    /// bench/geometry_vs_open3d.sh to bound the core's peak stack.
    #[command(hide = true)]
    ProbeStack {
        /// Thread stack size in bytes, 16 KiB..=1 GiB.
        #[arg(long, value_parser = RangedU64ValueParser::<usize>::new().range(16 << 10..=1 << 30))]
        bytes: usize,
    },
}

#[derive(clap::Args)]
struct DatasetArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Number of frames, 1..=10000 (the paper's set has 670).
    #[arg(long, default_value_t = 670)]
    count: usize,
    /// Dataset seed: the same seed and options give byte-identical files.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads, 1..=64 (default: one per CPU); results do not depend on it. Each
    /// worker holds one world and one frame in memory.
    #[arg(long, value_parser = RangedU64ValueParser::<usize>::new().range(1..=MAX_WORKERS as u64))]
    workers: Option<usize>,
    /// Render resolution (square), pixels.
    #[arg(long, default_value_t = 1024)]
    size: usize,
    /// Working (output) resolution (square), pixels; must divide --size (factor 1..=16).
    #[arg(long, default_value_t = 256)]
    working: usize,
    /// Frames (rover poses) per generated world.
    #[arg(long, default_value_t = 5)]
    frames_per_scene: usize,
    /// Stereo-like depth noise, standard deviation per metre of depth squared (0 = exact
    /// depth), 0..=1.
    #[arg(long, default_value_t = 0.0)]
    depth_noise_per_m2: f64,
    /// Side of each world, metres, 4..=100.
    #[arg(long, default_value_t = 40.0, hide = true)]
    world_size_m: f64,
    /// Roughness ground truth: `footprint` (a plane over a wheel-sized footprint around each
    /// point, labelled by the spread of the footprint's points) or `patch` (the paper's: one
    /// plane per image patch, each point labelled by its own distance).
    #[arg(long, default_value = "footprint", value_parser = ["footprint", "patch"])]
    roughness_method: String,
    /// Side of the footprint of the footprint method on the surface, metres, 0.05..=2.
    #[arg(long, default_value_t = 0.4)]
    roughness_footprint_m: f64,
    /// Range of the camera's tilt below the horizon, `LO:HI` degrees, drawn uniformly per
    /// frame (0..=80). The default is the paper's mast views; a steeper range (e.g. `45:65`)
    /// renders the near-field looks of `regolith sim --near-look`.
    #[arg(long, default_value = "20:35", value_parser = parse_range_pair)]
    tilt: [f64; 2],
    /// Do not draw the progress bar.
    #[arg(long)]
    quiet: bool,
    /// Write into an --out folder holding other files or a dataset made with other options:
    /// the dataset's own files are cleared first, other files are left alone.
    #[arg(long)]
    force: bool,
    /// Render only shard K of N (1 <= K <= N <= scenes): the frames of scenes
    /// [(K-1) S / N, K S / N), byte-identical to the same frames of a whole run, and
    /// shard_K_of_N.json; shards may share one --out folder. Join them with --merge.
    #[arg(long, value_name = "K/N", conflicts_with = "merge")]
    shard: Option<String>,
    /// Join the shards rendered with the same options into SHARD_DIR... (none: into --out
    /// itself) into --out: checks and copies their frames, then writes splits.json, stats.json
    /// and the contact sheets as a whole run does.
    #[arg(long, value_name = "SHARD_DIR", num_args = 0..)]
    merge: Option<Vec<PathBuf>>,
}

#[derive(clap::Args)]
struct EvalArgs {
    /// Dataset folder in the layout `regolith dataset` writes (rgb/, semantic/, roughness/,
    /// splits.json).
    #[arg(long)]
    data: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Int8 model blob (.rgm, from regolith-quant); repeat for two single-task models.
    #[arg(long = "model", value_name = "FILE.rgm")]
    models: Vec<PathBuf>,
    /// Float ONNX of each --model, in the same order (run by tract).
    #[arg(long = "onnx", value_name = "FILE.onnx")]
    onnx: Vec<PathBuf>,
    /// Task of each --model's head, in the same order, for single-head blobs that do not
    /// state it (a stated task must agree); leave out when every head states its task.
    #[arg(long = "task", value_name = "TASK", value_parser = ["semantic", "roughness"])]
    tasks: Vec<String>,
    /// Frames to evaluate: a split of splits.json, or every rgb/*.png (default: test when
    /// splits.json exists, else all).
    #[arg(long, value_parser = ["test", "val", "train", "all"])]
    split: Option<String>,
    /// Also write the int8 classes of every frame as predictions/TASK_NNNN.png (8-bit grey)
    /// and their Q15 confidences as predictions/TASK_NNNN_confidence.png (16-bit grey).
    #[arg(long)]
    save_predictions: bool,
    /// Overlay pictures for this many first frames, 0..=100.
    #[arg(long, default_value_t = 3,
          value_parser = RangedU64ValueParser::<usize>::new().range(0..=MAX_OVERLAYS))]
    overlays: usize,
    /// w_S of c_A = w_S c_sem + (1 - w_S) c_rough, 0..=1 (rounded to Q15).
    #[arg(long, default_value_t = 0.5, value_parser = options::parse_weight)]
    w_semantic: f64,
    /// Do not draw the progress bar.
    #[arg(long)]
    quiet: bool,
    /// Write into an --out folder that also holds files regolith eval did not write (they
    /// are left alone; regolith eval's own files are cleared first).
    #[arg(long)]
    force: bool,
}

/// Largest `--overlays`.
const MAX_OVERLAYS: u64 = 100;

/// `regolith eval`: see `regolith_eval`.
fn eval(args: EvalArgs) -> Result<(), String> {
    use regolith_eval::dataset::Split;
    use regolith_eval::models::ModelPair;
    use regolith_eval::{evaluate, EvalOptions, Task};
    let split = args
        .split
        .as_deref()
        .map(|s| Split::from_name(s).ok_or_else(|| format!("--split {s}: test, val, train or all")))
        .transpose()?;
    if args.onnx.len() != args.models.len() {
        return Err(format!(
            "{} --model and {} --onnx: give one --onnx (the float model) per --model, in the same order",
            args.models.len(),
            args.onnx.len()
        ));
    }
    if !args.tasks.is_empty() && args.tasks.len() != args.models.len() {
        return Err(format!(
            "{} --model and {} --task: give the task (semantic or roughness) of each --model, in the same order, or none",
            args.models.len(),
            args.tasks.len()
        ));
    }
    let weights = regolith_core::fusion::Weights::from_first(args.w_semantic)
        .map_err(|e| format!("--w-semantic: {e}"))?;
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--data", &args.data)];
    inputs.extend(args.models.iter().map(|p| ("--model", p.as_path())));
    inputs.extend(args.onnx.iter().map(|p| ("--onnx", p.as_path())));
    options::check_out_dir(&args.out, &inputs)?;
    let read = |p: &PathBuf, what: &str| {
        regolith_io::bounded::read_capped(p, MAX_MODEL_BYTES, what).map_err(|e| e.to_string())
    };
    let mut models = Vec::new();
    if args.models.is_empty() {
        // The shipped models (regolith-models), embedded in this binary.
        for s in regolith_models::DEFAULT {
            models.push(ModelPair {
                name: format!("embedded {}.rgm", s.name),
                blob: s.blob.into(),
                onnx_name: format!("embedded {}.onnx", s.name),
                onnx: s.onnx.into(),
                task: None,
            });
        }
    }
    for (i, (m, o)) in args.models.iter().zip(&args.onnx).enumerate() {
        let task = match args.tasks.get(i) {
            Some(t) => Some(
                Task::from_name(t).ok_or_else(|| format!("--task {t}: semantic or roughness"))?,
            ),
            None => None,
        };
        models.push(ModelPair {
            name: m.display().to_string(),
            blob: read(m, "model blob")?.into(),
            onnx_name: o.display().to_string(),
            onnx: read(o, "ONNX model")?.into(),
            task,
        });
    }
    let opts = EvalOptions {
        data: args.data,
        out: args.out,
        split,
        models,
        save_predictions: args.save_predictions,
        overlays: args.overlays,
        progress: !args.quiet,
        force: args.force,
        weights,
    };
    let outcome = evaluate(&opts)?;
    let m = &outcome.metrics;
    for kind in ["int8", "float"] {
        for task in Task::ALL {
            let t = &m[kind][task.name()];
            if t.is_object() {
                eprintln!(
                    "regolith: {kind} {}: mIoU {}, pixel accuracy {}",
                    task.name(),
                    fmt_metric(&t["miou"]),
                    fmt_metric(&t["pixel_accuracy"])
                );
            }
        }
    }
    eprintln!(
        "regolith: {} frames of the {} split; wrote {}",
        outcome.frames,
        outcome.split.name(),
        opts.out.join(regolith_eval::EVAL_MANIFEST).display()
    );
    Ok(())
}

fn fmt_metric(v: &serde_json::Value) -> String {
    v.as_f64().map_or("n/a".into(), |x| format!("{x:.4}"))
}

/// `LO:HI`, two numbers (their order and range are checked by the options' validation).
fn parse_range_pair(s: &str) -> Result<[f64; 2], String> {
    let bad = || format!("{s}: expected LO:HI, two numbers");
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let num = |t: &str| t.trim().parse::<f64>().map_err(|_| bad());
    Ok([num(a)?, num(b)?])
}

/// `regolith dataset`: see `regolith_sim::dataset`.
fn dataset(args: DatasetArgs) -> Result<(), String> {
    use regolith_sim::dataset::{
        generate_dataset_part, merge_dataset, parse_shard, shard_manifest_name, DatasetOptions,
        Part,
    };
    use regolith_sim::roughness::{Method, RoughnessParams};
    let method = Method::from_name(&args.roughness_method).ok_or_else(|| {
        format!(
            "--roughness-method {}: footprint or patch",
            args.roughness_method
        )
    })?;
    let opts = DatasetOptions {
        count: args.count,
        seed: args.seed,
        render_size: args.size,
        working_size: args.working,
        frames_per_scene: args.frames_per_scene,
        depth_noise_per_m2: args.depth_noise_per_m2,
        world_size_m: args.world_size_m,
        roughness: RoughnessParams {
            method,
            footprint_m: args.roughness_footprint_m,
            ..RoughnessParams::default()
        },
        tilt_deg: args.tilt,
        ..DatasetOptions::default()
    };
    opts.validate()?;
    let part = match &args.shard {
        Some(text) => parse_shard(text, &opts)?,
        None => Part::Whole,
    };
    options::check_out_dir(&args.out, &[])?;
    let go = || match &args.merge {
        Some(dirs) => merge_dataset(&args.out, dirs, &opts, !args.quiet, args.force),
        None => generate_dataset_part(&args.out, &opts, !args.quiet, args.force, part),
    };
    let report = match args.workers {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| format!("cannot start {n} worker threads: {e}"))?
            .install(go)?,
        None => go()?,
    };
    if report.kept > 0 && args.merge.is_none() {
        eprintln!(
            "regolith: kept {} complete frames of an earlier run with the same options",
            report.kept
        );
    }
    let wrote = match part {
        Part::Shard { k, n } => shard_manifest_name(k, n),
        Part::Whole | Part::Finalise => {
            "splits.json, stats.json, contact_sheet.png, timing.json".into()
        }
    };
    eprintln!(
        "regolith: {} frames in {:.1} s ({:.3} frames/s, {} workers); wrote {wrote}",
        report.frames, report.wall_s, report.frames_per_s, report.workers
    );
    Ok(())
}

/// See `Command::ProbeStack`. Buffers are allocated before the thread starts, so the
/// thread's stack holds only the core's frames (plus the closure and thread start-up).
fn probe_stack(bytes: usize) -> Result<(), String> {
    let (frame, _) = sample_frame(SAMPLE_SIDE, 4, &SceneOptions::default())?;
    let frame = downscale(frame, 4, &DepthRule::DEFAULT)?;
    let config = GeometryConfig {
        camera: frame.camera,
        normals: NormalConfig::DEFAULT,
        slope_cost: SlopeCostParams::DEFAULT,
        grid: GridConfig::DEFAULT,
    };
    let mut run = GeometryRun::new(config).map_err(|e| e.to_string())?;
    let depth = frame.depth;
    let handle = std::thread::Builder::new()
        .stack_size(bytes)
        .spawn(move || run.process(&depth).map(|(s, _)| s.known_normals))
        .map_err(|e| format!("cannot start a thread with {bytes} bytes of stack: {e}"))?;
    let known = handle
        .join()
        .map_err(|_| "the probe thread panicked".to_string())?;
    let known = known.map_err(|e| e.to_string())?;
    println!("ok: {bytes} bytes of stack, {known} normals");
    Ok(())
}

fn run(cmd: Command, explicit: &[String]) -> Result<(), String> {
    let Command::Run {
        out,
        rgb,
        depth,
        camera,
        downscale: factor,
        radius,
        min_neighbours,
        unit_depth_mm,
        min_radius,
        t_soft_deg,
        t_deg,
        grid_m,
        resolution_m,
        aggregation,
        noise_mm_at_1m,
        seed,
        repeat,
        force,
        geometry_only,
        frames,
        models,
        w_semantic,
        w_appearance,
        one_sided,
        integrity_period,
        class_veto,
        veto_semantic,
        sim_frame,
        quiet,
        params,
    } = cmd
    else {
        return Err("not a run command".into());
    };
    // Every option is checked before anything is read, rendered or created. A --params file
    // gives the values of the flags not given on the command line.
    let file = params
        .as_deref()
        .map(regolith_runner::params_file::load)
        .transpose()?;
    let given = |id: &str| explicit.iter().any(|e| e == id);
    let fv = file.as_ref().map(|p| &p.values);
    let radius = pick(given("radius"), radius, fv.and_then(|v| v.radius_px));
    let min_neighbours = if given("min_neighbours") {
        min_neighbours
    } else {
        fv.and_then(|v| v.min_neighbours).or(min_neighbours)
    };
    let unit_depth_mm = pick(
        given("unit_depth_mm"),
        unit_depth_mm,
        fv.and_then(|v| v.unit_depth_mm),
    );
    let min_radius = if given("min_radius") {
        min_radius
    } else {
        fv.and_then(|v| v.min_radius_px).or(min_radius)
    };
    let normals = options::normal_config(radius, min_neighbours, unit_depth_mm, min_radius)?;
    let slope_cost = options::slope_cost(
        pick(
            given("t_soft_deg"),
            t_soft_deg,
            fv.and_then(|v| v.t_soft_deg),
        ),
        pick(given("t_deg"), t_deg, fv.and_then(|v| v.t_deg)),
    )?;
    let aggregation = match aggregation {
        AggregationArg::Mean => Aggregation::Mean,
        AggregationArg::Max => Aggregation::Max,
    };
    let aggregation = pick(
        given("aggregation"),
        aggregation,
        fv.and_then(|v| v.aggregation),
    );
    let resolution_m = pick(
        given("resolution_m"),
        resolution_m,
        fv.and_then(|v| v.resolution_m),
    );
    let grid = match &file {
        // The file counts cells; --grid-m (metres) replaces them.
        Some(p) if !given("grid_m") => {
            let g = GridConfig {
                resolution_mm: options::resolution_mm(resolution_m)
                    .map_err(|e| format!("--resolution-m {e}"))?,
                aggregation,
                ..p.pipeline.grid
            };
            g.validate().map_err(|e| {
                format!(
                    "--params grid.cells_x {} x grid.cells_y {} at --resolution-m {resolution_m:?}: {e}",
                    g.cells_x, g.cells_y
                )
            })?;
            g
        }
        _ => options::grid_config(grid_m, resolution_m, aggregation)?,
    };
    let weights = |w: f64, flag: &str| {
        regolith_core::fusion::Weights::from_first(w).map_err(|e| format!("{flag}: {e}"))
    };
    let one_sided = match one_sided {
        OneSidedArg::Strict => regolith_core::fusion::UnknownPolicy::Strict,
        OneSidedArg::UseKnown => regolith_core::fusion::UnknownPolicy::UseKnown,
    };
    let defaults = PipelineSettings::DEFAULT;
    let settings = PipelineSettings {
        normals,
        slope_cost,
        grid,
        semantic: file
            .as_ref()
            .map_or(defaults.semantic, |p| p.pipeline.semantic),
        roughness: file
            .as_ref()
            .map_or(defaults.roughness, |p| p.pipeline.roughness),
        appearance_weights: weights(
            pick(
                given("w_semantic"),
                w_semantic,
                fv.and_then(|v| v.w_semantic),
            ),
            "--w-semantic",
        )?,
        hybrid_weights: weights(
            pick(
                given("w_appearance"),
                w_appearance,
                fv.and_then(|v| v.w_appearance),
            ),
            "--w-appearance",
        )?,
        one_sided: pick(given("one_sided"), one_sided, fv.and_then(|v| v.one_sided)),
        integrity_period: pick(
            given("integrity_period"),
            integrity_period,
            fv.and_then(|v| v.integrity_period),
        ),
        class_veto: pick(
            given("class_veto"),
            class_veto.0,
            file.as_ref().map(|p| p.pipeline.class_veto),
        ),
        semantic_veto: pick(
            given("veto_semantic"),
            veto_semantic.0,
            file.as_ref().map(|p| p.pipeline.semantic_veto),
        ),
    };
    if !geometry_only {
        use regolith_runner::hybrid_command::{run_hybrid, HybridArgs, Source};
        let source = match (rgb, depth, camera, frames) {
            (Some(rgb), Some(depth), Some(camera), _) => Source::User { rgb, depth, camera },
            (_, _, _, Some(dir)) => Source::Folder(dir),
            _ => Source::Sim {
                seed: regolith_runner::sim_frame::SIM_SEED,
                index: sim_frame,
            },
        };
        return run_hybrid(HybridArgs {
            out,
            source,
            downscale: factor,
            settings,
            models,
            repeat,
            force,
            quiet,
        });
    }
    let user = match (rgb, depth, camera) {
        (Some(r), Some(d), Some(c)) => {
            options::check_out_dir(&out, &[("--rgb", &r), ("--depth", &d), ("--camera", &c)])?;
            Some((r, d, c))
        }
        _ => {
            options::check_out_dir(&out, &[])?;
            if let Some(k) = factor {
                options::downscale_factor(k, SAMPLE_SIDE, SAMPLE_SIDE)?;
            }
            None
        }
    };
    // Refused before any work; cleared (manifest first) only once there is something to write.
    out_dir::check(&out, &RUN_OUTPUT_SET, force)?;

    let (frame, truth): (Frame, _) = match &user {
        Some((r, d, c)) => (user_frame(r, d, c)?, None),
        None => {
            eprintln!(
                "regolith: rendering the built-in analytic scene ({SAMPLE_SIDE}x{SAMPLE_SIDE})"
            );
            let options = SceneOptions {
                noise_mm_at_1m,
                seed,
            };
            let (f, t) = sample_frame(SAMPLE_SIDE, factor.unwrap_or(4), &options)?;
            (f, Some(t))
        }
    };
    let k = match factor {
        Some(k) => options::downscale_factor(k, frame.width, frame.height)?,
        None => auto_factor(frame.width, frame.height),
    };
    if let Some((r, d, c)) = &user {
        eprintln!(
            "regolith: read {}, {}, {}",
            r.display(),
            d.display(),
            c.display()
        );
    }
    let sample = user.is_none().then(|| frame.clone());
    eprintln!(
        "regolith: downscaling {}x{} by {k} (integer, core kernels)",
        frame.width, frame.height
    );
    let frame = downscale(frame, k, &DepthRule::DEFAULT)?;

    let config = GeometryConfig {
        camera: frame.camera,
        normals,
        slope_cost,
        grid,
    };
    let mut run =
        GeometryRun::new(config).map_err(|e| format!("configuration rejected by the core: {e}"))?;
    eprintln!(
        "regolith: geometry path on {}x{} ({} runs)",
        frame.width, frame.height, repeat
    );
    let mut best = None;
    for _ in 0..repeat {
        let (stats, times) = run
            .process(&frame.depth)
            .map_err(|e| format!("frame rejected by the core: {e}"))?;
        if best
            .as_ref()
            .is_none_or(|(_, t): &(_, regolith_runner::geometry_run::StageTimes)| {
                times.total_ms < t.total_ms
            })
        {
            best = Some((stats, times));
        }
    }
    let (stats, times) = best.expect("at least one run");

    out_dir::prepare(&out, &RUN_OUTPUT_SET, force)?;
    if let Some(f) = &sample {
        let dir = out.join("sample_input");
        export_frame(f, &dir)?;
        eprintln!(
            "regolith: the sample frame is also in {} (rgb.png, depth.png, camera.json) for --rgb/--depth/--camera",
            dir.display()
        );
    }
    let mut files = write_outputs(&out, &frame, truth.as_ref(), &run).map_err(|e| e.to_string())?;
    if sample.is_some() {
        files.extend(
            [
                "sample_input/rgb.png",
                "sample_input/depth.png",
                "sample_input/camera.json",
            ]
            .map(String::from),
        );
    }
    let entries = files
        .iter()
        .map(|f| out_dir::file_entry(&out, f))
        .collect::<Result<Vec<_>, _>>()?;
    let s = summary(
        &frame,
        truth.as_ref(),
        &run,
        &stats,
        &times,
        repeat,
        &entries,
    );
    let path = out.join(RUN_MANIFEST);
    regolith_io::atomic::write_bytes_atomic(
        &path,
        serde_json::to_string_pretty(&s)
            .expect("JSON of plain values")
            .as_bytes(),
    )
    .map_err(|e| e.to_string())?;
    eprintln!(
        "regolith: {:.2} ms geometry path; {} of {} pixels with a normal; {} of {} cells known",
        times.total_ms,
        stats.known_normals,
        config.pixels(),
        stats.known_cells,
        config.grid.cells()
    );
    if let Some(e) = s["slope_error_deg"]["away_from_edges"].as_object() {
        eprintln!(
            "regolith: slope error vs analytic truth away from edges: median {:.3} deg, p95 {:.3} deg",
            e["median"].as_f64().unwrap_or(f64::NAN),
            e["p95"].as_f64().unwrap_or(f64::NAN)
        );
    }
    eprintln!(
        "regolith: wrote {} files and summary.json to {}",
        files.len(),
        out.display()
    );
    Ok(())
}

/// Ids of the arguments of the subcommand in `m` that were given on the command line (not
/// defaults), so that they can override a `--params` file.
fn explicit_ids(m: &clap::ArgMatches) -> Vec<String> {
    match m.subcommand() {
        Some((_, sub)) => sub
            .ids()
            .filter(|id| sub.value_source(id.as_str()) == Some(ValueSource::CommandLine))
            .map(|id| id.as_str().to_string())
            .collect(),
        None => Vec::new(),
    }
}

fn main() -> ExitCode {
    let parsed = Cli::command()
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m).map(|cli| (cli, explicit_ids(&m))));
    let (mut cli, explicit) = match parsed {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version go to stdout with their own exit code.
            let _ = e.print();
            return ExitCode::from(e.exit_code() as u8);
        }
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            eprintln!("error: no command given: use `regolith run`, `regolith bag`, `regolith ros`, `regolith sim-bag`, `regolith dataset` or `regolith eval` (see regolith --help)");
            return ExitCode::FAILURE;
        }
        Err(e) => {
            eprintln!("{}", options::one_line(&e.render().to_string()));
            return ExitCode::FAILURE;
        }
    };
    let mut explicit_run = Vec::new();
    match &mut cli.command {
        Command::Bag(a) => a.explicit = explicit,
        Command::Ros(a) => a.explicit = explicit,
        _ => explicit_run = explicit,
    }
    let result = match cli.command {
        Command::ProbeStack { bytes } => probe_stack(bytes),
        Command::Dataset(args) => dataset(args),
        Command::Eval(args) => eval(args),
        Command::Bag(args) => bag_command::bag(args),
        Command::Ros(args) => ros_command::ros(args),
        Command::Play(args) => play_command::play_command(args),
        Command::SimBag(args) => sim_bag::sim_bag(args),
        Command::Sim(args) => sim_command::sim(args),
        Command::SimMerge(args) => sim_command::sim_merge(args),
        cmd => run(cmd, &explicit_run),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}", options::one_line(&format!("error: {e}")));
            ExitCode::FAILURE
        }
    }
}
