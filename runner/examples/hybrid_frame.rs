//! Whole hybrid frame on the core, single thread, for the benchmark scripts
//! (`bench/hybrid_vs_authors.sh`, `bench/hybrid_callgrind.sh`): the geometry path, the
//! shipped multitask int8 network, the per-pixel appearance costs (Tables 1 and 2), c_A,
//! its projection into the grid through the pixel -> cell table, and c_H. It stands in for
//! `regolith_core::pipeline::Pipeline::process` until that lands, and assembles the frame
//! from the same core calls. Every buffer is allocated once, before the first frame.
//!
//!   cargo run --release -p regolith-runner --example hybrid_frame -- \
//!       --rgb RGB.png --depth DEPTH.png --camera CAMERA.json \
//!       [--repeat N] [--warmup W] [--json OUT.json] [--export-working DIR] [--once]
//!
//! A frame larger than 256 px wide is downscaled first by the core's integer kernels, as
//! `regolith run` does (not timed); `--export-working DIR` writes that working frame as
//! `rgb.png`, `depth.png`, `camera.json`, so another program can process the same pixels.
//! `--once` runs one frame and prints nothing but its counts (for callgrind, which counts
//! only `process_frame`).

use regolith_core::angle::Angle;
use regolith_core::appearance_cost::{appearance_costs, ReductionTable};
use regolith_core::backproject::{Point, RayTerm};
use regolith_core::cost::Cost;
use regolith_core::downscale::DepthRule;
use regolith_core::fusion::{fuse_maps, UnknownPolicy, Weights};
use regolith_core::geometry::{
    process_depth_observed, FrameBuffers, GeometryConfig, GeometryStats, Scratch, Stage,
};
use regolith_core::grid::{aggregate, CellAccumulator, GridConfig};
use regolith_core::model::blob::ModelView;
use regolith_core::model::engine::{self, Input};
use regolith_core::model::heads::HeadTask;
use regolith_core::normals::{Normal, NormalConfig, WindowMoments};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_runner::frame_input::{auto_factor, downscale, export_frame, user_frame};
use std::path::PathBuf;
use std::time::Instant;

/// Stage names in the order they run; `timings_ms` uses them as keys.
const STAGES: [&str; 12] = [
    "integrity_crc",
    "backproject",
    "normals",
    "slope",
    "slope_cost",
    "assign_cells",
    "aggregate_geometry",
    "appearance_network",
    "appearance_cost",
    "appearance_fusion",
    "appearance_projection",
    "hybrid_fusion",
];

struct Hybrid<'m> {
    config: GeometryConfig,
    points: Vec<Point>,
    normals: Vec<Normal>,
    slopes: Vec<Angle>,
    pixel_costs: Vec<Cost>,
    pixel_cells: Vec<u32>,
    geometry_grid: Vec<Cost>,
    rays: Vec<RayTerm>,
    moments: Vec<WindowMoments>,
    cells: Vec<CellAccumulator>,
    view: ModelView<'m>,
    arena: Vec<i8>,
    classes: Vec<u8>,
    confidence: Vec<u16>,
    semantic_cost: Vec<Cost>,
    roughness_cost: Vec<Cost>,
    appearance_cost: Vec<Cost>,
    appearance_grid: Vec<Cost>,
    hybrid_grid: Vec<Cost>,
    semantic: ReductionTable,
    roughness: ReductionTable,
    w_appearance: Weights,
    w_hybrid: Weights,
}

fn err<E: std::fmt::Display>(what: &'static str) -> impl Fn(E) -> String {
    move |e| format!("{what}: {e}")
}

/// One whole frame; `lap(i)` is called when stage `STAGES[i]` ends.
#[inline(never)]
fn process_frame(
    h: &mut Hybrid<'_>,
    rgb: &[u8],
    depth: &[u16],
    lap: &mut dyn FnMut(usize),
) -> Result<GeometryStats, String> {
    h.view.verify_crc().map_err(err("weights integrity"))?;
    lap(0);
    let mut frame = FrameBuffers {
        points: &mut h.points,
        normals: &mut h.normals,
        slopes: &mut h.slopes,
        pixel_costs: &mut h.pixel_costs,
        pixel_cells: &mut h.pixel_cells,
        grid: &mut h.geometry_grid,
    };
    let mut scratch = Scratch {
        rays: &mut h.rays,
        moments: &mut h.moments,
        cells: &mut h.cells,
    };
    let stats = process_depth_observed(&h.config, depth, &mut frame, &mut scratch, &mut |s| {
        lap(match s {
            Stage::Backproject => 1,
            Stage::Normals => 2,
            Stage::Slope => 3,
            Stage::SlopeCost => 4,
            Stage::AssignCells => 5,
            Stage::Aggregate => 6,
        })
    })
    .map_err(err("geometry"))?;
    engine::run(
        &h.view,
        Input::Rgb(rgb),
        &mut h.arena,
        &mut h.classes,
        &mut h.confidence,
    )
    .map_err(err("appearance network"))?;
    lap(7);
    let n = depth.len();
    let (sem_c, rough_c) = h.classes.split_at(n);
    let (sem_p, rough_p) = h.confidence.split_at(n);
    appearance_costs(sem_c, sem_p, &h.semantic, &mut h.semantic_cost)
        .map_err(err("semantic cost"))?;
    appearance_costs(rough_c, rough_p, &h.roughness, &mut h.roughness_cost)
        .map_err(err("roughness cost"))?;
    lap(8);
    fuse_maps(
        &h.semantic_cost,
        &h.roughness_cost,
        &h.w_appearance,
        UnknownPolicy::Strict,
        &mut h.appearance_cost,
    )
    .map_err(err("appearance fusion"))?;
    lap(9);
    aggregate(
        &h.config.grid,
        &h.pixel_cells,
        &h.appearance_cost,
        &mut h.cells,
        &mut h.appearance_grid,
    )
    .map_err(err("appearance projection"))?;
    lap(10);
    fuse_maps(
        &h.appearance_grid,
        &h.geometry_grid,
        &h.w_hybrid,
        UnknownPolicy::UseKnown,
        &mut h.hybrid_grid,
    )
    .map_err(err("hybrid fusion"))?;
    lap(11);
    Ok(stats)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

struct Args {
    rgb: PathBuf,
    depth: PathBuf,
    camera: PathBuf,
    repeat: usize,
    warmup: usize,
    json: Option<PathBuf>,
    export: Option<PathBuf>,
    once: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut a = std::env::args().skip(1);
    let (mut rgb, mut depth, mut camera) = (None, None, None);
    let (mut repeat, mut warmup, mut json, mut export, mut once) = (20, 3, None, None, false);
    while let Some(k) = a.next() {
        let mut val = || a.next().ok_or(format!("{k} needs a value"));
        match k.as_str() {
            "--rgb" => rgb = Some(PathBuf::from(val()?)),
            "--depth" => depth = Some(PathBuf::from(val()?)),
            "--camera" => camera = Some(PathBuf::from(val()?)),
            "--repeat" => repeat = val()?.parse().map_err(err("--repeat"))?,
            "--warmup" => warmup = val()?.parse().map_err(err("--warmup"))?,
            "--json" => json = Some(PathBuf::from(val()?)),
            "--export-working" => export = Some(PathBuf::from(val()?)),
            "--once" => once = true,
            _ => return Err(format!("unknown argument {k} (see the file's header)")),
        }
    }
    let need = |p: Option<PathBuf>, k: &str| p.ok_or(format!("{k} is required"));
    Ok(Args {
        rgb: need(rgb, "--rgb")?,
        depth: need(depth, "--depth")?,
        camera: need(camera, "--camera")?,
        repeat: repeat.max(1),
        warmup,
        json,
        export,
        once,
    })
}

fn main() -> Result<(), String> {
    let a = parse_args()?;
    let frame = user_frame(&a.rgb, &a.depth, &a.camera)?;
    let k = auto_factor(frame.width, frame.height);
    let frame = downscale(frame, k, &DepthRule::DEFAULT)?;
    if let Some(dir) = &a.export {
        export_frame(&frame, dir)?;
    }
    let config = GeometryConfig {
        camera: frame.camera,
        normals: NormalConfig::DEFAULT,
        slope_cost: SlopeCostParams::DEFAULT,
        grid: GridConfig::DEFAULT,
    };
    let model = regolith_models::DEFAULT.first().ok_or("no shipped model")?;
    let view = ModelView::new_checked(model.blob).map_err(err(model.name))?;
    let n = frame.width * frame.height;
    let heads = view.head_count();
    let tasks: Vec<_> = (0..heads)
        .filter_map(|i| view.head(i))
        .map(|h| h.task)
        .collect();
    if tasks != [HeadTask::Semantic, HeadTask::Roughness] {
        return Err(format!(
            "{}: heads {tasks:?}, want [Semantic, Roughness]",
            model.name
        ));
    }
    let cells = config.grid.cells();
    config.validate().map_err(err("geometry configuration"))?;
    let lens = config.scratch_lens();
    let mut h = Hybrid {
        config,
        points: vec![Point::INVALID; n],
        normals: vec![Normal::UNKNOWN; n],
        slopes: vec![Angle::UNKNOWN; n],
        pixel_costs: vec![Cost::UNKNOWN; n],
        pixel_cells: vec![0; n],
        geometry_grid: vec![Cost::UNKNOWN; cells],
        rays: vec![[0; 3]; lens.rays],
        moments: vec![WindowMoments::ZERO; lens.moments],
        cells: vec![CellAccumulator::default(); lens.cells],
        arena: vec![0; view.arena_len()],
        view,
        classes: vec![0; heads * n],
        confidence: vec![0; heads * n],
        semantic_cost: vec![Cost::UNKNOWN; n],
        roughness_cost: vec![Cost::UNKNOWN; n],
        appearance_cost: vec![Cost::UNKNOWN; n],
        appearance_grid: vec![Cost::UNKNOWN; cells],
        hybrid_grid: vec![Cost::UNKNOWN; cells],
        semantic: ReductionTable::SEMANTIC,
        roughness: ReductionTable::ROUGHNESS,
        // The paper's w_S > w_R; the authors' code used 0.5 / 0.5. Timing does not depend on it.
        w_appearance: Weights::from_first(0.6).map_err(err("weights"))?,
        w_hybrid: Weights::from_first(0.5).map_err(err("weights"))?,
    };
    let memory = h.config.frame_bytes()
        + h.config.scratch_bytes()
        + h.arena.len()
        + h.classes.len()
        + h.confidence.len() * 2
        + (3 * n + 2 * cells) * 2;
    if a.once {
        let s = process_frame(&mut h, &frame.rgb, &frame.depth, &mut |_| {})?;
        let known = h.hybrid_grid.iter().filter(|c| c.is_known()).count();
        println!(
            "one frame {}x{}: {} valid points, {} known normals, {known} known hybrid cells",
            frame.width, frame.height, s.valid_points, s.known_normals
        );
        return Ok(());
    }
    let mut laps = vec![Vec::new(); STAGES.len()];
    let mut totals = Vec::new();
    let mut stats = GeometryStats::default();
    for i in 0..a.warmup + a.repeat {
        let start = Instant::now();
        let mut last = start;
        let mut these = [0.0; STAGES.len()];
        stats = process_frame(&mut h, &frame.rgb, &frame.depth, &mut |s| {
            let now = Instant::now();
            these[s] = (now - last).as_secs_f64() * 1e3;
            last = now;
        })?;
        let total = start.elapsed().as_secs_f64() * 1e3;
        if i >= a.warmup {
            totals.push(total);
            for (l, t) in laps.iter_mut().zip(these) {
                l.push(t);
            }
        }
    }
    let mut median_ms = serde_json::Map::new();
    let mut fastest_ms = serde_json::Map::new();
    for (name, l) in STAGES.iter().zip(laps.iter_mut()) {
        fastest_ms.insert(
            name.to_string(),
            l.iter().cloned().fold(f64::MAX, f64::min).into(),
        );
        median_ms.insert(name.to_string(), median(l).into());
    }
    fastest_ms.insert(
        "total".into(),
        totals.iter().cloned().fold(f64::MAX, f64::min).into(),
    );
    median_ms.insert("total".into(), median(&mut totals).into());
    let known = h.hybrid_grid.iter().filter(|c| c.is_known()).count();
    let out = serde_json::json!({
        "what": "regolith core whole hybrid frame (runner/examples/hybrid_frame.rs), 1 thread",
        "frame": {"width": frame.width, "height": frame.height, "source": frame.source},
        "model": model.name,
        "repeat": a.repeat,
        "warmup": a.warmup,
        "timings_ms": median_ms,
        "fastest_ms": fastest_ms,
        "counts": {
            "valid_points": stats.valid_points,
            "known_normals": stats.known_normals,
            "known_geometry_cells": stats.known_cells,
            "known_hybrid_cells": known,
        },
        "memory_bytes": {"total_working": memory},
    });
    let text = serde_json::to_string_pretty(&out).map_err(err("json"))?;
    match &a.json {
        Some(p) => std::fs::write(p, &text).map_err(err("--json"))?,
        None => println!("{text}"),
    }
    Ok(())
}
