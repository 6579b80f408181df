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
//! the size the pipeline states (`HybridRun`). Without `--repeat` one frame runs and its counts are
//! printed; with it, N frames and the median and fastest whole-frame milliseconds.

use regolith_core::downscale::DepthRule;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::GridConfig;
use regolith_core::normals::NormalConfig;
use regolith_core::pipeline::{FrameReport, GridLayer, Models, PipelineConfig};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_runner::frame_input::{auto_factor, downscale, export_frame, user_frame};
use regolith_runner::hybrid_run::HybridRun;
use std::path::PathBuf;
use std::time::Instant;

/// The one call callgrind counts.
#[inline(never)]
fn process_frame(
    run: &mut HybridRun<'_>,
    rgb: &[u8],
    depth: &[u16],
) -> Result<FrameReport, String> {
    run.process_untimed(rgb, depth)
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
    let mut run = HybridRun::new(&cfg)?;
    let Some(n) = a.repeat else {
        let r = process_frame(&mut run, &frame.rgb, &frame.depth)?;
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
        process_frame(&mut run, &frame.rgb, &frame.depth)?;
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
