//! One whole hybrid frame through `regolith_core::pipeline::Pipeline::process`, for the
//! benchmark scripts: `bench/hybrid_callgrind.sh` counts the instructions of
//! [`process_frame`] (one `process` call) under callgrind, and `bench/hybrid_vs_authors.sh`
//! uses `--export-working` to hand the authors' script the very pixels the pipeline reads.
//!
//!   cargo run --release -p regolith-runner --example hybrid_frame -- \
//!       --rgb RGB.png --depth DEPTH.png --camera CAMERA.json \
//!       [--export-working DIR] [--repeat N]
//!
//! The pipeline is `regolith run`'s defaults (`PipelineConfig::new` around the default
//! geometry, the shipped multitask model). A frame wider than 256 px is downscaled first by
//! the core's integer kernels, as `regolith run` does; `--export-working DIR` writes that
//! working frame as `rgb.png`, `depth.png`, `camera.json`. Every buffer is allocated once at
//! the size the pipeline states. Without `--repeat` one frame runs and its counts are
//! printed; with it, N frames and the median and fastest whole-frame milliseconds.

use regolith_core::backproject::Point;
use regolith_core::cost::Cost;
use regolith_core::downscale::DepthRule;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::{CellAccumulator, GridConfig};
use regolith_core::normals::{NormalConfig, WindowMoments};
use regolith_core::pipeline::{
    FrameIn, FrameReport, GridLayer, Models, Outputs, Pipeline, PipelineConfig, Scratch,
};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_runner::frame_input::{auto_factor, downscale, export_frame, user_frame};
use std::path::PathBuf;
use std::time::Instant;

/// Every buffer of one frame, at the pipeline's stated sizes.
struct Buffers {
    arena: Vec<i8>,
    rays: Vec<[i64; 3]>,
    moments: Vec<WindowMoments>,
    points: Vec<Point>,
    cells: Vec<CellAccumulator>,
    labels: Vec<u8>,
    confidence: Vec<u16>,
    pixel_slope_cost: Vec<Cost>,
    pixel_cells: Vec<u32>,
    grids: Vec<Cost>,
}

/// The one call callgrind counts.
#[inline(never)]
fn process_frame(
    p: &mut Pipeline<'_>,
    b: &mut Buffers,
    rgb: &[u8],
    depth: &[u16],
) -> Result<FrameReport, String> {
    p.process(
        &FrameIn { rgb, depth },
        &mut Scratch {
            arena: &mut b.arena,
            rays: &mut b.rays,
            moments: &mut b.moments,
            points: &mut b.points,
            cells: &mut b.cells,
        },
        &mut Outputs {
            labels: &mut b.labels,
            confidence: &mut b.confidence,
            pixel_slope_cost: &mut b.pixel_slope_cost,
            pixel_cells: &mut b.pixel_cells,
            grids: &mut b.grids,
        },
    )
    .map_err(|e| format!("frame rejected by the core: {e}"))
}

struct Args {
    rgb: PathBuf,
    depth: PathBuf,
    camera: PathBuf,
    export: Option<PathBuf>,
    repeat: Option<usize>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = std::env::args().skip(1);
    let (mut rgb, mut depth, mut camera, mut export, mut repeat) = (None, None, None, None, None);
    while let Some(k) = a.next() {
        let mut val = || a.next().ok_or(format!("{k} needs a value"));
        match k.as_str() {
            "--rgb" => rgb = Some(PathBuf::from(val()?)),
            "--depth" => depth = Some(PathBuf::from(val()?)),
            "--camera" => camera = Some(PathBuf::from(val()?)),
            "--export-working" => export = Some(PathBuf::from(val()?)),
            "--repeat" => {
                let n: usize = val()?.parse().map_err(|e| format!("--repeat: {e}"))?;
                repeat = Some(n.max(1));
            }
            _ => return Err(format!("unknown argument {k} (see the file's header)")),
        }
    }
    let need = |p: Option<PathBuf>, k: &str| p.ok_or(format!("{k} is required"));
    Ok(Args {
        rgb: need(rgb, "--rgb")?,
        depth: need(depth, "--depth")?,
        camera: need(camera, "--camera")?,
        export,
        repeat,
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
    let model = regolith_models::DEFAULT.first().ok_or("no shipped model")?;
    let geometry = GeometryConfig {
        camera: frame.camera,
        normals: NormalConfig::DEFAULT,
        slope_cost: SlopeCostParams::DEFAULT,
        grid: GridConfig::DEFAULT,
    };
    let cfg = PipelineConfig::new(geometry, Models::Multitask(model.blob));
    let mut p = Pipeline::new(&cfg).map_err(|e| format!("configuration rejected: {e}"))?;
    let s = p.sizes();
    let mut b = Buffers {
        arena: vec![0; s.arena],
        rays: vec![[0; 3]; s.rays],
        moments: vec![WindowMoments::ZERO; s.moments],
        points: vec![Point::INVALID; s.points],
        cells: vec![CellAccumulator::default(); s.accumulators],
        labels: vec![0; s.labels],
        confidence: vec![0; s.labels],
        pixel_slope_cost: vec![Cost::UNKNOWN; s.pixel_layers],
        pixel_cells: vec![0; s.pixel_layers],
        grids: vec![Cost::UNKNOWN; s.grids],
    };
    let Some(n) = a.repeat else {
        let r = process_frame(&mut p, &mut b, &frame.rgb, &frame.depth)?;
        println!(
            "one frame {}x{} ({}): {} valid points, {} known normals, {} known hybrid cells",
            frame.width,
            frame.height,
            model.name,
            r.valid_points,
            r.known_normals,
            r.known_cells[GridLayer::Hybrid.index()]
        );
        return Ok(());
    };
    let mut ms = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        process_frame(&mut p, &mut b, &frame.rgb, &frame.depth)?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    println!(
        "{n} frames {}x{}: median {:.2} ms, fastest {:.2} ms per whole frame",
        frame.width,
        frame.height,
        ms[n / 2],
        ms[0]
    );
    Ok(())
}
