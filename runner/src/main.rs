//! `regolith`: runs the Regolith core on a frame and writes what a person and a script need.

use clap::{Parser, Subcommand, ValueEnum};
use regolith_core::downscale::DepthRule;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::{Aggregation, GridConfig};
use regolith_core::normals::NormalConfig;
use regolith_core::slope_cost::SlopeCostParams;
use regolith_runner::frame_input::{
    auto_factor, downscale, export_frame, sample_frame, user_frame, Frame,
};
use regolith_runner::geometry_run::GeometryRun;
use regolith_runner::report::{summary, write_outputs};
use regolith_sim::scene::SceneOptions;
use std::path::PathBuf;
use std::process::ExitCode;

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

#[derive(Subcommand)]
enum Command {
    /// Process one RGB-D frame (the built-in analytic scene unless --rgb/--depth/--camera
    /// are given) and write summary.json, pictures and .npy layers into --out.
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
        /// Integer downscale factor to working resolution (default: towards 256 px wide).
        #[arg(long)]
        downscale: Option<usize>,
        /// Normal window radius in pixels (window (2r+1)^2).
        #[arg(long, default_value_t = NormalConfig::DEFAULT.radius_px)]
        radius: u8,
        /// Fewest valid points in the window for a normal.
        #[arg(long)]
        min_neighbours: Option<u16>,
        /// Equation 1 soft threshold, degrees.
        #[arg(long, default_value_t = 30.0)]
        t_soft_deg: f64,
        /// Equation 1 threshold, degrees.
        #[arg(long, default_value_t = 70.0)]
        t_deg: f64,
        /// Grid side, metres (square grid centred on base_link).
        #[arg(long, default_value_t = 10.0)]
        grid_m: f64,
        /// Grid resolution, metres.
        #[arg(long, default_value_t = 0.1)]
        resolution_m: f64,
        /// Per-cell aggregation.
        #[arg(long, value_enum, default_value_t = AggregationArg::Mean)]
        aggregation: AggregationArg,
        /// Sample scene only: depth noise standard deviation at 1 m, mm (grows with range^2).
        #[arg(long, default_value_t = 0.0)]
        noise_mm_at_1m: f64,
        /// Sample scene only: seed of the depth noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Times to run the geometry path on the frame (the fastest is reported).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
    },
    /// Render the synthetic training set (paper Section 3.2): RGB, depth, semantic and roughness
    /// labels, true slope and metadata per frame at working resolution, plus splits.json,
    /// stats.json (class shares, Weighted Cross Entropy weights), contact sheets and timing.json.
    Dataset(DatasetArgs),
    /// Runs the geometry path of the sample frame on a thread with a stack of --bytes and
    /// exits 0 if it completes (a stack overflow aborts the process). Used by
    /// bench/geometry_vs_open3d.sh to bound the core's peak stack.
    #[command(hide = true)]
    ProbeStack {
        /// Thread stack size in bytes.
        #[arg(long)]
        bytes: usize,
    },
}

#[derive(clap::Args)]
struct DatasetArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Number of frames (the paper's set has 670).
    #[arg(long, default_value_t = 670)]
    count: usize,
    /// Dataset seed: the same seed and options give byte-identical files.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: one per CPU); results do not depend on it.
    #[arg(long)]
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
    /// Stereo-like depth noise, standard deviation per metre of depth squared (0 = exact depth).
    #[arg(long, default_value_t = 0.0)]
    depth_noise_per_m2: f64,
    /// Side of each world, metres.
    #[arg(long, default_value_t = 40.0, hide = true)]
    world_size_m: f64,
    /// Do not draw the progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `regolith dataset`: see `regolith_sim::dataset`.
fn dataset(args: DatasetArgs) -> Result<(), String> {
    use regolith_sim::dataset::{generate_dataset, DatasetOptions};
    let opts = DatasetOptions {
        count: args.count,
        seed: args.seed,
        render_size: args.size,
        working_size: args.working,
        frames_per_scene: args.frames_per_scene,
        depth_noise_per_m2: args.depth_noise_per_m2,
        world_size_m: args.world_size_m,
        ..DatasetOptions::default()
    };
    opts.validate()?;
    let go = || generate_dataset(&args.out, &opts, !args.quiet);
    eprintln!(
        "regolith: rendering {} frames ({} scenes) at {}x{} -> {}x{} into {}",
        opts.count,
        opts.scenes(),
        opts.render_size,
        opts.render_size,
        opts.working_size,
        opts.working_size,
        args.out.display()
    );
    let report = match args.workers {
        Some(0) => return Err("--workers must be at least 1".into()),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| format!("cannot start {n} worker threads: {e}"))?
            .install(go)?,
        None => go()?,
    };
    eprintln!(
        "regolith: {} frames in {:.1} s ({:.3} frames/s, {} workers); wrote splits.json, stats.json, contact_sheet.png, timing.json",
        report.frames, report.wall_s, report.frames_per_s, report.workers
    );
    Ok(())
}

fn grid_config(
    grid_m: f64,
    resolution_m: f64,
    aggregation: AggregationArg,
) -> Result<GridConfig, String> {
    if !(resolution_m.is_finite() && resolution_m >= 0.001 && resolution_m <= 65.0) {
        return Err(format!(
            "--resolution-m {resolution_m}: must be between 0.001 and 65 m"
        ));
    }
    let cells = (grid_m / resolution_m).round();
    if !(cells >= 1.0 && cells <= 2048.0) {
        return Err(format!("--grid-m {grid_m} at --resolution-m {resolution_m}: gives {cells} cells per side; 1..=2048 allowed"));
    }
    let g = GridConfig {
        cells_x: cells as u16,
        cells_y: cells as u16,
        resolution_mm: (resolution_m * 1000.0).round() as u16,
        aggregation: match aggregation {
            AggregationArg::Mean => Aggregation::Mean,
            AggregationArg::Max => Aggregation::Max,
        },
    };
    g.validate()
        .map_err(|e| format!("grid rejected by the core: {e:?}"))?;
    Ok(g)
}

/// See `Command::ProbeStack`. Buffers are allocated before the thread starts, so the
/// thread's stack holds only the core's frames (plus the closure and thread start-up).
fn probe_stack(bytes: usize) -> Result<(), String> {
    let (frame, _) = sample_frame(1024, 4, &SceneOptions::default())?;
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

fn run(cmd: Command) -> Result<(), String> {
    let Command::Run {
        out,
        rgb,
        depth,
        camera,
        downscale: factor,
        radius,
        min_neighbours,
        t_soft_deg,
        t_deg,
        grid_m,
        resolution_m,
        aggregation,
        noise_mm_at_1m,
        seed,
        repeat,
    } = cmd
    else {
        return Err("not a run command".into());
    };
    let side = 2 * radius as u16 + 1;
    let normals = NormalConfig {
        radius_px: radius,
        min_neighbours: min_neighbours.unwrap_or(side * side / 2 + 1),
    };
    normals.validate().map_err(|_| {
        format!(
            "--radius {radius} / --min-neighbours: radius must be 1..=7 and min-neighbours 3..={}",
            side * side
        )
    })?;
    let slope_cost = SlopeCostParams::from_degrees(t_soft_deg, t_deg).map_err(|_| {
        format!("--t-soft-deg {t_soft_deg} --t-deg {t_deg}: need 0 < t_soft < t <= 90")
    })?;
    let grid = grid_config(grid_m, resolution_m, aggregation)?;

    let (frame, truth): (Frame, _) = match (rgb, depth, camera) {
        (Some(r), Some(d), Some(c)) => {
            eprintln!(
                "regolith: reading {}, {}, {}",
                r.display(),
                d.display(),
                c.display()
            );
            (user_frame(&r, &d, &c)?, None)
        }
        _ => {
            eprintln!("regolith: rendering the built-in analytic scene (1024x1024)");
            let options = SceneOptions {
                noise_mm_at_1m,
                seed,
            };
            let k = factor.unwrap_or(4);
            if k == 0 || 1024 % k != 0 {
                return Err(format!("--downscale {k}: must divide 1024"));
            }
            let (f, t) = sample_frame(1024, k, &options)?;
            let dir = out.join("sample_input");
            export_frame(&f, &dir)?;
            eprintln!(
                "regolith: the sample frame is also in {} (rgb.png, depth.png, camera.json) for --rgb/--depth/--camera",
                dir.display()
            );
            (f, Some(t))
        }
    };
    let k = factor.unwrap_or_else(|| auto_factor(frame.width, frame.height));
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
        frame.width,
        frame.height,
        repeat.max(1)
    );
    let mut best = None;
    for _ in 0..repeat.max(1) {
        let (stats, times) = run
            .process(&frame.depth)
            .map_err(|e| format!("frame rejected by the core: {e}"))?;
        if best.as_ref().map_or(
            true,
            |(_, t): &(_, regolith_runner::geometry_run::StageTimes)| times.total_ms < t.total_ms,
        ) {
            best = Some((stats, times));
        }
    }
    let (stats, times) = best.expect("at least one run");

    std::fs::create_dir_all(&out)
        .map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let files = write_outputs(&out, &frame, truth.as_ref(), &run).map_err(|e| e.to_string())?;
    let s = summary(
        &frame,
        truth.as_ref(),
        &run,
        &stats,
        &times,
        repeat.max(1),
        &files,
    );
    let path = out.join("summary.json");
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::ProbeStack { bytes } => probe_stack(bytes),
        Command::Dataset(args) => dataset(args),
        cmd => run(cmd),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("regolith: error: {e}");
            ExitCode::FAILURE
        }
    }
}
