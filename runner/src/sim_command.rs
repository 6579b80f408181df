//! `regolith sim`: closed-loop traverses in the simulator (regolith-closed-loop), the rover
//! perceiving with the core pipeline and the embedded models, and `regolith sim-merge`,
//! which joins the scene files of shards into one summary.

use crate::paired_frame_run::models_of;
use crate::sim_record::{as_bag_error, Recorder, SimRecording};
use regolith_bag::write::write_bag_atomic;
use regolith_closed_loop::calibration;
use regolith_closed_loop::drive::{
    drive_observed, oracle, oracle_costs, pose2, Look, LoopConfig, NearAim, StepRecord, Traverse,
    Views,
};
use regolith_closed_loop::picture::{sequence_picture, traverse_picture};
use regolith_closed_loop::scenario::draw;
use regolith_closed_loop::summary::{scene_json, summary};
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::global_map::GlobalMap;
use regolith_core::grid::{
    aggregate_iter, grid_scratch_len, Aggregation, CellAccumulator, GridConfig,
};
use regolith_core::pipeline::{GridLayer, Models};
use regolith_core::planner::PlannerConfig;
use regolith_core::source_veto::{apply_veto, Veto};
use regolith_runner::hybrid_command::MAX_MODEL_BYTES;
use regolith_runner::hybrid_run::HybridRun;
use regolith_runner::options::{
    class_veto_json, parse_class_veto, parse_veto, veto_json, ClassVetoArg, VetoArg,
};
use regolith_runner::pipeline_settings::PipelineSettings;
use regolith_sim::dataset::{camera_file_of, scene_seed};
use regolith_sim::traverse::{
    render_hazcam, render_pose, traverse_world, HazcamOptions, TraverseFrame, TraverseOptions,
};
use serde_json::Value;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Snapshot steps of the Fig. 4-like sequence (the paper shows 5, 20, 35 and 55).
const SEQUENCE_STEPS: [usize; 4] = [5, 20, 35, 55];
/// Tries per scene to find a start and goal the oracle can join.
const SCENARIO_TRIES: u64 = 16;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// c_H: appearance and geometry fused.
    Hybrid,
    /// c_G only.
    Geometry,
    /// c_A only.
    Appearance,
}

impl Mode {
    fn layer(self) -> GridLayer {
        match self {
            Mode::Hybrid => GridLayer::Hybrid,
            Mode::Geometry => GridLayer::Geometry,
            Mode::Appearance => GridLayer::Appearance,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Mode::Hybrid => "hybrid",
            Mode::Geometry => "geometry",
            Mode::Appearance => "appearance",
        }
    }
}

#[derive(clap::Args)]
pub struct SimArgs {
    /// Scenes to run (scene i uses the world of dataset scene seed (--seed, i)).
    #[arg(long, default_value_t = 50)]
    pub scenes: usize,
    /// Run seed.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Which grid the rover plans on.
    #[arg(long, value_enum, default_value_t = Mode::Hybrid)]
    pub mode: Mode,
    /// Output directory: scenes/*.json, pictures/*.png, summary.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Run only shard K of N (scenes i with i % N == K), e.g. 0/4.
    #[arg(long, default_value = "0/1")]
    pub shard: String,
    /// Render resolution, square (a multiple of --working-size, factor 1..=16).
    #[arg(long, default_value_t = 1024,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(32..=4096))]
    pub render_size: usize,
    /// Working resolution, square: the frame the pipeline sees, and so the appearance
    /// model's input size (embedded models: 256 and the flight-size 128; others need --model).
    #[arg(long, default_value_t = 256,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(32..=1024))]
    pub working_size: usize,
    /// Multitask int8 model blob (.rgm, from regolith-quant) instead of the embedded one,
    /// e.g. the shipped ONNX quantized for a --working-size of 128 (README, "Flight CPUs").
    #[arg(long, value_name = "FILE.rgm")]
    pub model: Option<PathBuf>,
    /// Mast camera tilt below the horizon, degrees (the training set spans 20-35). The image's
    /// lower edge meets flat ground 1.15 m ahead at 35 (1.65 m at 25, where cells 1-1.65 m
    /// ahead of the start are never seen); the default was chosen by the 50-scene
    /// measurement (README "Closed loop (measured)").
    #[arg(long, default_value_t = 35.0,
          value_parser = parse_tilt)]
    pub tilt: f64,
    /// Start-goal distance range, metres.
    #[arg(long, default_value_t = 20.0)]
    pub min_distance: f64,
    /// Start-goal distance range, metres.
    #[arg(long, default_value_t = 30.0)]
    pub max_distance: f64,
    /// Step budget as a multiple of the straight distance (in 1 m steps), plus 10.
    #[arg(long, default_value_t = 3.0)]
    pub budget_factor: f64,
    /// While the goal is mapped blocked, approach the open cell nearest it within this many
    /// metres, re-imaging it, before giving up (0: give up at once).
    #[arg(long, default_value_t = 2.0)]
    pub goal_approach: f64,
    /// Look before a turn: when the plan leaves the heading by more than this many degrees,
    /// the rover turns in place and takes a frame before driving, up to 3 times in a row
    /// (180: never, the default; 45 gained nothing in the measurement, README "Closed loop
    /// (measured)").
    #[arg(long, default_value_t = 180.0)]
    pub turn_look: f64,
    /// Near-field look: before a step that would cross ground the map has never seen, pan
    /// the mast toward the step and tilt it down to this many degrees (30-80) for one more
    /// frame, through its own pipeline, then replan (`LoopConfig::near_look`); `off`: never.
    /// At 60 deg (the default, chosen by the 50-scene measurement, README "Closed loop
    /// (measured)") the image spans 0.24-2.3 m ahead of a 1.8 m mast. --record writes the
    /// looks as frames of their own, the camera mounting on /tf with every frame.
    #[arg(long, default_value = "60", value_parser = parse_near_tilt)]
    pub near_look: NearLook,
    /// How a near-field look's grid is folded into the world map: `raise` (a second opinion:
    /// it adds hazards and fills never-seen cells, never lowers a cost the travel view left;
    /// `LoopConfig::near_look_raises`) or `update` (the map's rule, the newest view wins).
    /// Default `raise`, chosen by the closed-loop measurement (README "Closed loop
    /// (measured)": over seeds 7 and 8, 59 successes and 7 entries against 58 and 11).
    /// `regolith bag --world-map` folds every recorded view by the update rule, so a
    /// recording replays to the rover's map with `update`.
    #[arg(long, value_enum, default_value_t = NearFold::Raise)]
    pub near_look_fold: NearFold,
    /// Where the near-field look points: `end` (the step's end) or `unseen` (the centroid of
    /// the step's never-seen cells, which on a step that bends can lie outside the image of
    /// a look at its end; `LoopConfig::near_look_aim`). Default `unseen`, with --near-looks 3
    /// and --margin 0.8 (README "Closed loop (measured)").
    #[arg(long, value_enum, default_value_t = NearAimArg::Unseen)]
    pub near_look_aim: NearAimArg,
    /// Near-field looks per step, at most: after a look the step is replanned, and while the
    /// new step still crosses never-seen ground in a direction no look of the step has faced
    /// (20 deg apart), the mast looks again (`LoopConfig::near_looks_per_step`). Default 3.
    #[arg(long, default_value_t = 3,
          value_parser = clap::builder::RangedU64ValueParser::<u8>::new().range(1..=4))]
    pub near_looks: u8,
    /// Near-field look also on ground seen only from farther than M metres: a step cell no
    /// view has seen from within M calls for a look as a never-seen one does
    /// (`LoopConfig::near_look_recheck_m`; the heads are coarse far away). Default off: at
    /// 2.5 it gained 2 scenes on the seed it was tried on and lost 2 net on a fresh one
    /// (runner/closed_loop/RESULTS.md).
    #[arg(long, value_name = "M|off", default_value = "off", value_parser = recheck_range)]
    pub near_look_recheck: Recheck,
    /// ROS 2 parameter file for the pipeline (weights, aggregation, tables; runner/ros/params/
    /// regolith_node.yaml shows every key).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Planner: k of the edge cost length x (1 + k cost).
    #[arg(long, default_value_t = 10.0)]
    pub cost_weight: f64,
    /// Planner and map: cells at or above this cost are hazards (forbidden, held).
    #[arg(long, default_value_t = 0.9)]
    pub lethal: f64,
    /// Planner: cost of unknown cells (at or above --lethal: unknown is forbidden).
    #[arg(long, default_value_t = 0.5)]
    pub unknown_cost: f64,
    /// Planner: hazards are inflated by this radius, metres (the rover's half-width).
    #[arg(long, default_value_t = 0.3)]
    pub inflation: f64,
    /// Planner: hazard margin beyond --inflation, metres: cells there cost at least a price
    /// falling linearly from --margin-cost at the inflation's edge to 0 at the margin's
    /// (`PlannerConfig::margin_cells`), so the plan keeps off a hazard's mapped edge, where
    /// the head's sand stops short of the sand; 0: none. The default 0.8 (with 0.7 and the
    /// further looks) was chosen by the closed-loop measurement (README "Closed loop
    /// (measured)").
    #[arg(long, default_value_t = 0.8)]
    pub margin: f64,
    /// Planner: cost of the margin's first ring (below --lethal).
    #[arg(long, default_value_t = 0.7)]
    pub margin_cost: f64,
    /// Map: clear views needed before a seen hazard is forgotten.
    #[arg(long, default_value_t = 3)]
    pub hold_frames: u8,
    /// Semantic veto (the pipeline's, on c_A and c_H), `T` or `T:F`: cells whose c_sem
    /// reaches T cost at least F (default 1.0: forbidden) whatever the fused cost; `off`.
    /// Given, it sets the pipeline's semantic veto over a --params file's `semantic_veto`;
    /// not given, the file's (if it has one) or else 0.9: c_sem is 1.0 where the head says
    /// big rock (Table 1's reduction is 0), so this keeps a rock lethal where the weighted
    /// sum with c_G would price it under the lethal threshold; chosen by the closed-loop
    /// measurement (README "Closed loop (measured)").
    #[arg(long, value_parser = parse_veto)]
    pub veto_semantic: Option<VetoArg>,
    /// Veto from c_G (hybrid and geometry modes), `T` or `T:F`: cells whose Equation 1 cost
    /// reaches T cost at least F (default 1.0: forbidden) whatever the fused cost; `off`.
    #[arg(long, default_value = "off", value_parser = parse_veto)]
    pub veto_geometry: VetoArg,
    /// Class veto (the pipeline's, on c_A and c_H), `CLASS:CONF:SHARE` (e.g. `sand:0.8:0.5`):
    /// cells where at least SHARE of the pixels are that semantic class (soil, bedrock, sand,
    /// big_rock) with confidence at least CONF are forbidden; `off`. Given, it sets the
    /// pipeline's class veto over a --params file's `class_veto`; not given, the file's
    /// (if it has one) or else `sand:0.8:0.5`, the default chosen by the 50-scene
    /// measurement (README "Closed loop (measured)").
    #[arg(long, value_parser = parse_class_veto)]
    pub veto_class: Option<ClassVetoArg>,
    /// Labels the class veto reads: `model` (the semantic head) or `truth` (the simulator's
    /// labels, confidence 1: an upper bound on what a better segmentation would give; an
    /// ablation, not a perception mode).
    #[arg(long, value_enum, default_value_t = VetoLabels::Model)]
    pub veto_labels: VetoLabels,
    /// A second, body-mounted hazard camera (`--hazcam-mount`; default 90 deg field of view,
    /// 0.8 m high, 0.6 m ahead, tilted 45 deg, depth used to 3 m, rendered at --render-size)
    /// run through its own pipeline every step, its grid filling only map cells never seen
    /// before (the mast camera's view always rules): `on` every such cell, `hazards` only
    /// those it prices at or above --unknown-cost. Default `off`: with the shipped models
    /// (trained on mast views) both made traverses worse in the measurement (README "Closed
    /// loop (measured)").
    #[arg(long, value_enum, default_value_t = Hazcam::Off)]
    pub hazcam: Hazcam,
    /// The hazard camera's mounting and optics, `HEIGHT:FORWARD:TILT:FOV:RANGE` (metres,
    /// metres, degrees, degrees, metres); e.g. `1.8:0.5:55:45:4` is the mast camera looking
    /// down.
    #[arg(long, default_value = "0.8:0.6:45:90:3", value_parser = parse_hazcam_mount)]
    pub hazcam_mount: HazcamOptions,
    /// Record each traverse as a rosbag2 (MCAP) bag, DIR/bags/scene_NNNNN.mcap: the camera
    /// frames (replayable by `regolith bag`), the grid folded in, the world map and the plan
    /// per step.
    #[arg(long)]
    pub record: bool,
    /// No pictures.
    #[arg(long)]
    pub no_pictures: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// A hazard camera's mounting and optics (the render and working sizes are the defaults).
fn parse_hazcam_mount(s: &str) -> Result<HazcamOptions, String> {
    let bad = || {
        format!(
            "{s}: expected HEIGHT:FORWARD:TILT:FOV:RANGE (height 0.1-5 m, forward -2-2 m, \
             tilt 0-90 deg, field of view 10-150 deg, range 0.5-20 m)"
        )
    };
    let v: Vec<f64> = s
        .split(':')
        .map(|t| t.parse::<f64>().map_err(|_| bad()))
        .collect::<Result<_, _>>()?;
    let [h, f, t, fov, r] = v[..] else {
        return Err(bad());
    };
    let ok = (0.1..=5.0).contains(&h)
        && (-2.0..=2.0).contains(&f)
        && (0.0..=90.0).contains(&t)
        && (10.0..=150.0).contains(&fov)
        && (0.5..=20.0).contains(&r);
    ok.then(|| HazcamOptions {
        height_m: h,
        forward_m: f,
        tilt_deg: t,
        hfov_deg: fov,
        max_range_m: r,
        ..HazcamOptions::default()
    })
    .ok_or_else(bad)
}

/// Whether the rover has a hazard camera, and what of its view the map takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Hazcam {
    /// Its grid fills every never-seen cell it sees.
    On,
    /// Only its evidence of hazards: never-seen cells it prices at or above the planner's
    /// unknown cost (cells it prices cheaper stay unknown).
    Hazards,
    /// The mast camera alone.
    Off,
}

/// `--near-look-fold`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum NearFold {
    Update,
    Raise,
}

/// `--near-look-aim`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum NearAimArg {
    End,
    Unseen,
}

/// Where the class veto's labels come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VetoLabels {
    /// The semantic head.
    Model,
    /// The simulator's ground truth.
    Truth,
}

/// A cost in `[0, 1]` as Q15 (rounded), `None` outside (NaN included).
fn cost_of(v: f64) -> Option<Cost> {
    (0.0..=1.0)
        .contains(&v)
        .then(|| Cost((v * 32768.0).round() as u16))
}

/// Runs `frame` through the pipeline in `slot`, building it on the first frame from the
/// frame's camera.
fn see<'s>(
    slot: &'s mut Option<HybridRun<'static>>,
    frame: &TraverseFrame,
    settings: &PipelineSettings,
    models: regolith_core::pipeline::Models<'static>,
) -> Result<&'s HybridRun<'static>, String> {
    if slot.is_none() {
        let camera = camera_file_of(&frame.frame)
            .camera
            .to_core()
            .map_err(|e| format!("simulated camera: {e}"))?;
        *slot = Some(HybridRun::new(&settings.config(camera, models))?);
    }
    let Some(r) = slot.as_mut() else {
        return Err("no pipeline".into());
    };
    r.process_untimed(&frame.frame.rgb, &frame.frame.depth_mm)?;
    Ok(r)
}

/// Per cell of the last frame, the share of its pixels whose simulator label (`truth`) is
/// the veto's class, by the core's mean aggregation of a 0 / 1 per-pixel value: the class veto of
/// `--veto-labels truth` (confidence 1). With the head's labels the core applies the veto
/// itself (`PipelineSettings::class_veto`).
fn class_share(
    run: &HybridRun<'_>,
    grid: &GridConfig,
    veto: ClassVeto,
    truth: &[u8],
) -> Result<Vec<Cost>, String> {
    let grid = GridConfig {
        aggregation: Aggregation::Mean,
        ..*grid
    };
    let mut acc = vec![CellAccumulator::default(); grid_scratch_len(&grid)];
    let mut out = vec![Cost::UNKNOWN; grid.cells()];
    // A true label is a hit at confidence 1.0.
    aggregate_iter(
        &grid,
        &run.pixel_cells,
        truth.iter().map(|&l| veto.hit(l, Cost::ONE.0)),
        &mut acc,
        &mut out,
    )
    .map_err(|e| format!("class share: {e:?}"))?;
    Ok(out)
}

/// The near-field look's tilt, degrees, or none (`off`).
#[derive(Clone, Copy, Debug)]
pub struct NearLook(Option<f64>);

/// `off`, or a number in `range`; `what` names it in the error.
fn off_or_in(
    s: &str,
    range: std::ops::RangeInclusive<f64>,
    what: &str,
) -> Result<Option<f64>, String> {
    if s == "off" {
        return Ok(None);
    }
    s.parse::<f64>()
        .ok()
        .filter(|v| range.contains(v))
        .map(Some)
        .ok_or_else(|| {
            format!(
                "{s}: expected off or {what} in [{}, {}]",
                range.start(),
                range.end()
            )
        })
}

fn parse_near_tilt(s: &str) -> Result<NearLook, String> {
    off_or_in(s, 30.0..=80.0, "a near-look tilt (degrees)").map(NearLook)
}

fn parse_tilt(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|t| (0.0..=60.0).contains(t))
        .ok_or_else(|| format!("{s}: expected a tilt in [0, 60] degrees"))
}

/// `--near-look-recheck`: a range in metres, or `off`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recheck(Option<f64>);

fn recheck_range(s: &str) -> Result<Recheck, String> {
    off_or_in(s, 0.5..=10.0, "a range (metres)").map(Recheck)
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("--shard {s}: expected K/N"))?;
    let (k, n): (usize, usize) = (
        k.parse()
            .map_err(|_| format!("--shard {s}: K is not a number"))?,
        n.parse()
            .map_err(|_| format!("--shard {s}: N is not a number"))?,
    );
    if n == 0 || k >= n {
        return Err(format!("--shard {s}: needs 0 <= K < N"));
    }
    Ok((k, n))
}

fn write_json(path: &Path, v: &Value) -> Result<(), String> {
    let text = serde_json::to_string_pretty(v).map_err(|e| e.to_string())?;
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))
}

pub fn sim(args: SimArgs) -> Result<(), String> {
    let (k, n) = parse_shard(&args.shard)?;
    let ws = args.working_size;
    if !args.render_size.is_multiple_of(ws) || args.render_size / ws > 16 {
        return Err(format!(
            "--render-size {} must be a multiple of --working-size {ws} (factor 1..=16)",
            args.render_size
        ));
    }
    if !(args.min_distance > 0.0 && args.min_distance <= args.max_distance) {
        return Err("--min-distance must be positive and at most --max-distance".into());
    }
    let scenes_dir = args.out.join("scenes");
    let pictures = args.out.join("pictures");
    std::fs::create_dir_all(&scenes_dir).map_err(|e| format!("{}: {e}", scenes_dir.display()))?;
    if !args.no_pictures {
        std::fs::create_dir_all(&pictures).map_err(|e| format!("{}: {e}", pictures.display()))?;
    }
    let options = TraverseOptions {
        render_size: args.render_size,
        working_size: ws,
        tilt_deg: args.tilt,
        ..TraverseOptions::default()
    };
    // The near-field look's camera: the same mast, tilted down.
    let near_options = TraverseOptions {
        tilt_deg: args.near_look.0.unwrap_or(args.tilt),
        ..options.clone()
    };
    let mut settings = match &args.params {
        Some(p) => {
            let params = regolith_runner::params_file::load(p)?;
            regolith_runner::params_file::note_skipped(&params, Some(p));
            params.pipeline
        }
        None => PipelineSettings::DEFAULT,
    };
    // The flag over the params file over the default (`PipelineSettings::DEFAULT`).
    if let Some(v) = args.veto_semantic {
        settings.semantic_veto = v.0;
    }
    let class_veto = args.veto_class.map_or(settings.class_veto, |v| v.0);
    // The head's labels: the core applies the veto (to c_A and c_H, as every front end).
    // The simulator's: the sim computes the share below, and the core must not apply it too.
    settings.class_veto = match args.veto_labels {
        VetoLabels::Model => class_veto,
        VetoLabels::Truth => None,
    };
    let truth_veto = match args.veto_labels {
        VetoLabels::Model => None,
        VetoLabels::Truth => class_veto,
    };
    let q15 =
        |name: &str, v: f64| cost_of(v).ok_or_else(|| format!("--{name} {v} is outside [0, 1]"));
    if !(0.0..=255.0).contains(&args.cost_weight) {
        return Err(format!(
            "--cost-weight {} is outside [0, 255]",
            args.cost_weight
        ));
    }
    if !(0.0..=180.0).contains(&args.turn_look) {
        return Err(format!(
            "--turn-look {} is outside [0, 180] degrees",
            args.turn_look
        ));
    }
    if !(0.0..=10.0).contains(&args.goal_approach) {
        return Err(format!(
            "--goal-approach {} is outside [0, 10] m",
            args.goal_approach
        ));
    }
    if !(0.0..=6.4).contains(&args.inflation) {
        return Err(format!(
            "--inflation {} is outside [0, 6.4] m",
            args.inflation
        ));
    }
    let planner = PlannerConfig {
        cost_weight_q8: (args.cost_weight * 256.0).round() as u16,
        lethal: q15("lethal", args.lethal)?,
        unknown_cost: q15("unknown-cost", args.unknown_cost)?,
        inflation_cells: 0,
        margin_cells: 0,
        margin_cost: q15("margin-cost", args.margin_cost)?,
    };
    if !(0.0..=6.4).contains(&args.margin) {
        return Err(format!("--margin {} is outside [0, 6.4] m", args.margin));
    }
    planner.validate().map_err(|e| format!("planner: {e:?}"))?;
    // The embedded set for this size; another size keeps the default, which the pipeline
    // then refuses with both sizes named.
    let embedded = regolith_models::for_working_size(ws).unwrap_or(regolith_models::DEFAULT);
    let models = match &args.model {
        // Read once and kept for the run (the pipelines borrow it for 'static).
        Some(p) => {
            let bytes = regolith_io::bounded::read_capped(p, MAX_MODEL_BYTES, "model blob")
                .map_err(|e| e.to_string())?;
            Models::Multitask(Box::leak(bytes.into_boxed_slice()))
        }
        None => models_of(embedded)?,
    };
    let model_name = match &args.model {
        Some(p) => p.display().to_string(),
        None => format!(
            "embedded {}",
            embedded
                .iter()
                .map(|m| m.name)
                .collect::<Vec<_>>()
                .join("+")
        ),
    };
    let mine: Vec<usize> = (0..args.scenes).filter(|i| i % n == k).collect();
    let bar = regolith_io::progress::frame_bar(!args.quiet, mine.len());
    let mut results = Vec::new();
    for &scene in &mine {
        let ss = scene_seed(args.seed, scene);
        let world = traverse_world(ss, &options);
        let mut cfg = LoopConfig::for_bounds(world.bounds());
        cfg.budget_factor = args.budget_factor;
        cfg.goal_approach_m = args.goal_approach;
        cfg.turn_look_deg = args.turn_look;
        cfg.near_look = args.near_look.0.is_some();
        cfg.near_look_raises = args.near_look_fold == NearFold::Raise;
        cfg.near_looks_per_step = args.near_looks;
        cfg.near_look_recheck_m = args.near_look_recheck.0;
        cfg.near_look_aim = match args.near_look_aim {
            NearAimArg::End => NearAim::StepEnd,
            NearAimArg::Unseen => NearAim::Unseen,
        };
        cfg.grid = settings.grid;
        cfg.planner = PlannerConfig {
            inflation_cells: (args.inflation * 1000.0 / cfg.map.resolution_mm as f64).round()
                as u16,
            margin_cells: (args.margin * 1000.0 / cfg.map.resolution_mm as f64).round() as u16,
            ..planner
        };
        cfg.planner
            .validate()
            .map_err(|e| format!("planner: {e:?}"))?;
        cfg.map.lethal = planner.lethal;
        cfg.map.hold_frames = args.hold_frames;
        let true_costs = oracle_costs(&world, &cfg);
        let mut found = None;
        for attempt in 0..SCENARIO_TRIES {
            let Some(s) = draw(&world, ss, attempt, args.min_distance, args.max_distance) else {
                continue;
            };
            if let Some(o) = oracle(&true_costs, &cfg, &s) {
                found = Some((s, o));
                break;
            }
        }
        let Some((scenario, oracle_path)) = found else {
            // Kept as a scene file, so a merged run counts it like a single run.
            let v = serde_json::json!({"scene": scene, "scene_seed": ss, "mode": args.mode.name(),
                "skipped": "no start and goal the oracle can join without a hazard"});
            write_json(&scenes_dir.join(format!("scene_{scene:05}.json")), &v)?;
            bar.inc(1);
            continue;
        };
        // One pipeline per camera (each has its own intrinsics and mounting), built on the
        // first frame from the camera the simulator rendered.
        let mut run: Option<HybridRun<'static>> = None;
        let mut haz_run: Option<HybridRun<'static>> = None;
        let mut near_run: Option<HybridRun<'static>> = None;
        let hazcam = (args.hazcam != Hazcam::Off).then(|| HazcamOptions {
            render_size: args.render_size,
            working_size: ws,
            ..args.hazcam_mount.clone()
        });
        let mut render_ms = 0.0;
        let layer = args.mode.layer();
        // The geometry veto is the planner's (the semantic one is the pipeline's).
        let vetoes: Vec<(GridLayer, Veto)> = [(
            GridLayer::Geometry,
            args.veto_geometry.0,
            args.mode != Mode::Appearance,
        )]
        .into_iter()
        .filter_map(|(l, t, used)| t.filter(|_| used).map(|t| (l, t)))
        .collect();
        // Every layer folded into its own world map too (newest view wins), for the
        // calibration histograms.
        let n_cells = cfg.map.cells();
        let mut layer_store: Vec<(Vec<Cost>, Vec<u8>)> = GridLayer::ALL
            .iter()
            .map(|_| (vec![Cost::UNKNOWN; n_cells], vec![0u8; n_cells]))
            .collect();
        let newest = regolith_core::global_map::GlobalMapConfig {
            hold_frames: 0,
            ..cfg.map
        };
        let mut layer_maps = layer_store
            .iter_mut()
            .map(|(c, h)| GlobalMap::new(newest, c, h))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("layer map rejected: {e:?}"))?;
        let grid = cfg.grid;
        // The traverse, recorded into `rec` when there is one.
        let mut go = |rec: Option<&mut dyn Recorder>| -> Result<Traverse, String> {
            let rec = RefCell::new(rec);
            let mut perceive =
                |step: usize, pose: (f64, f64, f64), look: Look| -> Result<Views, String> {
                    let t0 = Instant::now();
                    let near = look == Look::Near;
                    let f = render_pose(
                        &world,
                        step,
                        pose,
                        if near { &near_options } else { &options },
                    );
                    // The hazard camera looks once a step, with the mast's travel frame.
                    let h = hazcam
                        .as_ref()
                        .filter(|_| !near)
                        .map(|h| render_hazcam(&world, step, pose, &options, h));
                    render_ms += t0.elapsed().as_secs_f64() * 1e3;
                    if let Some(r) = rec.borrow_mut().as_mut() {
                        r.frame(step, look, &f)?;
                    }
                    // The mast's grid is the primary view (the map's update rule); the hazard
                    // camera's only fills cells the map has never seen (its images are outside the
                    // models' training views). Each camera's layers go to the calibration maps
                    // the same way.
                    let mut views = Views {
                        primary: Vec::new(),
                        fill: None,
                    };
                    let mast = if near { &mut near_run } else { &mut run };
                    let cameras = [(Some(&f), mast, true), (h.as_ref(), &mut haz_run, false)];
                    for (frame, slot, primary) in cameras {
                        let Some(frame) = frame else { continue };
                        let r = see(slot, frame, &settings, models)?;
                        let mut out = r.grid(layer).to_vec();
                        for &(l, t) in &vetoes {
                            apply_veto(&mut out, r.grid(l), t)
                                .map_err(|e| format!("veto: {e:?}"))?;
                        }
                        if let (Some(v), true) = (truth_veto, args.mode != Mode::Geometry) {
                            let share = class_share(r, &grid, v, &frame.frame.semantic)?;
                            apply_veto(&mut out, &share, v.veto())
                                .map_err(|e| format!("veto: {e:?}"))?;
                        }
                        for (m, &l) in layer_maps.iter_mut().zip(GridLayer::ALL.iter()) {
                            let folded = if primary {
                                m.update(&grid, r.grid(l), &pose2(pose))
                            } else {
                                m.fill_unknown(&grid, r.grid(l), &pose2(pose))
                            };
                            folded.map_err(|e| format!("layer map: {e:?}"))?;
                        }
                        if primary {
                            views.primary = out;
                            continue;
                        }
                        if args.hazcam == Hazcam::Hazards {
                            // Never make a never-seen cell look cheaper than unknown.
                            for c in out
                                .iter_mut()
                                .filter(|c| c.is_known() && c.0 < planner.unknown_cost.0)
                            {
                                *c = Cost::UNKNOWN;
                            }
                        }
                        views.fill = Some(out);
                    }
                    Ok(views)
                };
            let mut observe = |r: &StepRecord<'_>| -> Result<(), String> {
                match rec.borrow_mut().as_mut() {
                    Some(w) => w.step(r),
                    None => Ok(()),
                }
            };
            drive_observed(
                &world,
                &cfg,
                &scenario,
                oracle_path.clone(),
                &SEQUENCE_STEPS,
                &mut perceive,
                &mut observe,
            )
        };
        let t = if args.record {
            let bags = args.out.join("bags");
            std::fs::create_dir_all(&bags).map_err(|e| format!("{}: {e}", bags.display()))?;
            let mut done = None;
            write_bag_atomic(&bags.join(format!("scene_{scene:05}.mcap")), |w| {
                let mut r =
                    SimRecording::new(w, args.mode.name(), cfg.grid, cfg.map, cfg.near_look)?;
                done = Some(go(Some(&mut r)).map_err(as_bag_error)?);
                Ok(())
            })
            .map_err(|e| e.to_string())?;
            done.ok_or("the recording ended without a traverse")?
        } else {
            go(None)?
        };
        let layers: Vec<(&str, &[Cost])> = GridLayer::ALL
            .iter()
            .zip(&layer_maps)
            .map(|(l, m)| (l.name(), m.costs()))
            .collect();
        let histograms = calibration::histograms(&world, &cfg.map, &layers);
        drop(layers);
        drop(layer_maps);
        // Perception time as the pipeline alone: the closure also rendered.
        let mut t = t;
        t.perception_ms -= render_ms;
        let mut v = scene_json(scene, ss, args.mode.name(), &scenario, &t, render_ms);
        v["config"] = serde_json::json!({
            "w_semantic": settings.appearance_weights.first() as f64 / 32768.0,
            "w_appearance": settings.hybrid_weights.first() as f64 / 32768.0,
            "aggregation": format!("{:?}", settings.grid.aggregation).to_lowercase(),
            "one_sided": format!("{:?}", settings.one_sided),
            "cost_weight": args.cost_weight, "lethal": args.lethal, "unknown_cost": args.unknown_cost,
            "inflation_m": args.inflation, "hold_frames": args.hold_frames,
            "margin_m": args.margin, "margin_cost": args.margin_cost,
            "goal_approach_m": args.goal_approach, "turn_look_deg": args.turn_look,
            "near_look_tilt_deg": args.near_look.0,
            "near_look_fold": format!("{:?}", args.near_look_fold).to_lowercase(),
            "near_look_aim": format!("{:?}", args.near_look_aim).to_lowercase(),
            "near_looks_per_step": args.near_looks,
            "near_look_recheck_m": args.near_look_recheck.0,
            "render_size": args.render_size, "working_size": ws,
            "model": model_name,
            "step_m": cfg.step_m, "tilt_deg": args.tilt,
            "veto_semantic": veto_json(settings.semantic_veto), "veto_geometry": args.veto_geometry.json(),
            "veto_class": class_veto_json(class_veto),
            "veto_labels": format!("{:?}", args.veto_labels).to_lowercase(),
            "hazcam": hazcam.as_ref().map(|h| serde_json::json!({
                "fill": format!("{:?}", args.hazcam).to_lowercase(),
                "hfov_deg": h.hfov_deg, "forward_m": h.forward_m, "height_m": h.height_m,
                "tilt_deg": h.tilt_deg, "max_range_m": h.max_range_m,
                "render_size": h.render_size, "working_size": h.working_size})),
        });
        v["calibration"] = histograms;
        write_json(&scenes_dir.join(format!("scene_{scene:05}.json")), &v)?;
        if !args.no_pictures {
            traverse_picture(&world, &cfg.map, &scenario, &t)
                .save(&pictures.join(format!("scene_{scene:05}.png")))?;
            if !t.snapshots.is_empty() {
                sequence_picture(&cfg.map, &scenario, &t.snapshots)
                    .save(&pictures.join(format!("scene_{scene:05}_sequence.png")))?;
            }
        }
        results.push(v);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let s = summary(args.mode.name(), args.seed, &read_scenes(&scenes_dir)?);
    write_json(&args.out.join("summary.json"), &s)?;
    println!(
        "regolith sim: {} scene(s) of {} ({}), success {:.1} %, reached {:.1} %, hazard entries {}, median path / oracle {}",
        results.len(),
        args.scenes,
        args.mode.name(),
        100.0 * s["success_rate"].as_f64().unwrap_or(0.0),
        100.0 * s["reached_rate"].as_f64().unwrap_or(0.0),
        s["hazard_entries_total"],
        s["path_length_ratio_to_oracle"]["median"]
    );
    Ok(())
}

/// Every scene file of a directory.
fn read_scenes(dir: &Path) -> Result<Vec<Value>, String> {
    let mut out = Vec::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    names.sort();
    for p in names {
        let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        out.push(serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?);
    }
    Ok(out)
}

#[derive(clap::Args)]
pub struct SimMergeArgs {
    /// Output directory (summary.json and scenes/).
    #[arg(long)]
    pub out: PathBuf,
    /// The shards' output directories.
    #[arg(required = true, num_args = 1..)]
    pub inputs: Vec<PathBuf>,
}

pub fn sim_merge(args: SimMergeArgs) -> Result<(), String> {
    let mut all = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for d in &args.inputs {
        for v in read_scenes(&d.join("scenes"))? {
            let i = v["scene"]
                .as_u64()
                .ok_or("a scene file without a scene index")?;
            if !seen.insert(i) {
                return Err(format!("scene {i} appears in two shards"));
            }
            all.push(v);
        }
    }
    let first = all.first().ok_or("no scene files in the inputs")?;
    let (mode, seed) = (first["mode"].clone(), first["seed"].clone());
    let mode = mode.as_str().unwrap_or("?").to_string();
    if all
        .iter()
        .any(|v| v["mode"].as_str() != Some(mode.as_str()))
    {
        return Err("the shards ran different modes".into());
    }
    let summaries: Vec<Value> = args
        .inputs
        .iter()
        .filter_map(|d| std::fs::read_to_string(d.join("summary.json")).ok())
        .filter_map(|t| serde_json::from_str::<Value>(&t).ok())
        .collect();
    let seed = summaries
        .first()
        .and_then(|s| s["seed"].as_u64())
        .or(seed.as_u64())
        .unwrap_or(0);
    if summaries.iter().any(|s| s["seed"].as_u64() != Some(seed)) {
        return Err("the shards ran different seeds".into());
    }
    let scenes_dir = args.out.join("scenes");
    std::fs::create_dir_all(&scenes_dir).map_err(|e| format!("{}: {e}", scenes_dir.display()))?;
    for v in &all {
        let i = v["scene"].as_u64().unwrap_or(0);
        write_json(&scenes_dir.join(format!("scene_{i:05}.json")), v)?;
    }
    let s = summary(&mode, seed, &all);
    write_json(&args.out.join("summary.json"), &s)?;
    println!(
        "regolith sim-merge: {} scene(s) from {} shard(s)",
        all.len(),
        args.inputs.len()
    );
    Ok(())
}
