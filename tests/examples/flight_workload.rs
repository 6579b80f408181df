//! The flight-CPU instruction-count workload (`bench/flight_cpu.sh`): runs one part of the
//! per-frame work `N` times on the built-in 256x256 golden frame
//! (`regolith_tests::pipeline::FULL`: floor, pillar, hashed noise and dropouts), so that an
//! instruction counter run with `N = 0` and `N = 1` gives one frame's instructions by
//! subtraction (setup, frame synthesis and model checks cancel).
//!
//!   flight_workload WORKLOAD N [BLOB]
//!
//! WORKLOAD:
//! - `geometry`: `regolith_core::geometry::process_depth` (back-projection, normals, slope,
//!   Equation 1, pixel -> cell, the geometry grid), the golden case's configuration;
//! - `unet8`: one `regolith_core::model::run` of the UNet-8 semantic model
//!   `tests/golden/unet8_semantic.rgm` (256x256x3 in);
//! - `shipped`: the same with the shipped multitask model (`regolith_models::DEFAULT`);
//! - `frame`: the whole hybrid frame, `Pipeline::process` with the shipped model (the
//!   golden case's configuration).
//!
//! With `BLOB` (a multitask `.rgm` file, e.g. the shipped model quantized for a smaller
//! input), `shipped` and `frame` run that model instead, and `frame` and `geometry` run the
//! golden scene scaled to the blob's input size ([`scaled`]: focal length, horizon row and
//! pillar in proportion), so a smaller working size can be counted as a whole.
//!
//! It prints one line `WORKLOAD n=N macs=M ...`, where `M` is the network's
//! multiply-accumulates per frame (every convolution and transposed convolution, padding
//! taps included, as `verify`'s `unet_int8` bench counts them; 0 for `geometry`), then a
//! digest of the last output, so a run that computed nothing would show.

use regolith_core::backproject::Point;
use regolith_core::checksum::Fnv1a;
use regolith_core::cost::Cost;
use regolith_core::geometry::{process_depth, FrameBuffers, Scratch as GeometryScratch};
use regolith_core::grid::CellAccumulator;
use regolith_core::model::{run, Input, ModelView, Op};
use regolith_core::nn::{conv2d_macs, transpose_conv_2x2_macs};
use regolith_core::normals::{Normal, WindowMoments};
use regolith_core::pipeline::{FrameIn, Models, Outputs, Pipeline, Scratch};
use regolith_core::Angle;
use regolith_tests::pipeline::{config_of, frame_of, Spec, FULL};
use std::hint::black_box;
use std::process::ExitCode;

/// The UNet-8 semantic model of the golden tests.
static UNET8: &[u8] = include_bytes!("../golden/unet8_semantic.rgm");

/// Multiply-accumulates of one forward pass of `v`.
fn macs(v: &ModelView<'_>) -> Result<u64, String> {
    let mut total = 0u64;
    for i in 0..v.layer_count() {
        let l = v.layer(i).map_err(|e| format!("layer {i}: {e:?}"))?;
        let shape = |t: u16| v.tensor(t).map(|t| t.shape()).ok_or("bad tensor id");
        total += match l.op {
            Op::Conv { k } => conv2d_macs(shape(l.inputs[0])?, shape(l.output)?.channels, k),
            Op::TransposeConv2x2 => {
                transpose_conv_2x2_macs(shape(l.inputs[0])?, shape(l.output)?.channels)
            }
            // An op with weights that this count does not know would make the MACs (and
            // instructions per MAC) silently wrong: refuse instead.
            op if op.has_params() => return Err(format!("layer {i}: MACs of {op:?} unknown")),
            _ => 0,
        };
    }
    Ok(total)
}

/// [`FULL`] scaled to a `side` x `side` frame (the camera's field of view kept).
fn scaled(side: u16) -> Spec {
    let r = |x: u32| (x * side as u32 + FULL.width as u32 / 2) / FULL.width as u32;
    Spec {
        name: "pipeline_scaled",
        width: side,
        height: side,
        focal_px: r(FULL.focal_px),
        horizon_row: r(FULL.horizon_row),
        pillar_columns: FULL.pillar_columns.map(r),
    }
}

/// The golden scene for `blob`'s input size ([`FULL`] without a blob).
fn spec_for(blob: Option<&[u8]>) -> Result<Spec, String> {
    let Some(b) = blob else { return Ok(FULL) };
    let v = ModelView::new_checked(b).map_err(|e| format!("model: {e:?}"))?;
    let s = v.tensor(v.input()).ok_or("no input tensor")?.shape();
    if s.height != s.width || s.width > u16::MAX as usize {
        return Err(format!("input {}x{} is not square", s.height, s.width));
    }
    Ok(if s.width == FULL.width as usize {
        FULL
    } else {
        scaled(s.width as u16)
    })
}

fn geometry(n: usize, spec: &Spec) -> Result<String, String> {
    let config = config_of(spec, Models::Multitask(regolith_models::DEFAULT[0].blob)).geometry;
    let (_, depth) = frame_of(spec);
    let px = config.pixels();
    let lens = config.scratch_lens();
    let mut points = vec![Point::INVALID; px];
    let mut normals = vec![Normal::UNKNOWN; px];
    let mut slopes = vec![Angle::UNKNOWN; px];
    let mut pixel_costs = vec![Cost::UNKNOWN; px];
    let mut pixel_cells = vec![0u32; px];
    let mut grid = vec![Cost::UNKNOWN; config.grid.cells()];
    let mut rays = vec![[0i64; 3]; lens.rays];
    let mut moments = vec![WindowMoments::ZERO; lens.moments];
    let mut cells = vec![CellAccumulator::default(); lens.cells];
    let mut known = 0;
    for _ in 0..n {
        let stats = process_depth(
            &config,
            black_box(&depth),
            &mut FrameBuffers {
                points: &mut points,
                normals: &mut normals,
                slopes: &mut slopes,
                pixel_costs: &mut pixel_costs,
                pixel_cells: &mut pixel_cells,
                grid: &mut grid,
            },
            &mut GeometryScratch {
                rays: &mut rays,
                moments: &mut moments,
                cells: &mut cells,
            },
        )
        .map_err(|e| format!("process_depth: {e:?}"))?;
        known = stats.known_cells;
    }
    let mut h = Fnv1a::new();
    grid.iter().for_each(|c| h.u16(c.0));
    Ok(format!(
        "macs=0 known_cells={known} grid={:016x}",
        h.finish()
    ))
}

fn network(blob: &[u8], n: usize) -> Result<String, String> {
    let v = ModelView::new_checked(blob).map_err(|e| format!("model: {e:?}"))?;
    let (rgb, _) = frame_of(&spec_for(Some(blob))?);
    let out = v.tensor(v.output()).ok_or("no output tensor")?.shape();
    let labels = out.height * out.width * v.head_count();
    let mut arena = vec![0i8; v.arena_len()];
    let mut classes = vec![0u8; labels];
    let mut confidence = vec![0u16; labels];
    for _ in 0..n {
        run(
            &v,
            Input::Rgb(black_box(&rgb)),
            &mut arena,
            &mut classes,
            &mut confidence,
        )
        .map_err(|e| format!("run: {e:?}"))?;
    }
    let mut h = Fnv1a::new();
    h.bytes(&classes);
    Ok(format!("macs={} labels={:016x}", macs(&v)?, h.finish()))
}

fn frame(n: usize, blob: &[u8], spec: &Spec) -> Result<String, String> {
    let config = config_of(spec, Models::Multitask(blob));
    let (rgb, depth) = frame_of(spec);
    let mut p = Pipeline::new(&config).map_err(|e| format!("pipeline: {e:?}"))?;
    let mut net_macs = 0;
    for (_, v) in p.models().into_iter().flatten() {
        net_macs += macs(&v)?;
    }
    let s = p.sizes();
    let mut arena = vec![0i8; s.arena];
    let mut rays = vec![[0i64; 3]; s.rays];
    let mut moments = vec![WindowMoments::ZERO; s.moments];
    let mut points = vec![Point::INVALID; s.points];
    let mut acc = vec![CellAccumulator::default(); s.accumulators];
    let mut shares = vec![Cost::UNKNOWN; s.shares];
    let mut labels = vec![0u8; s.labels];
    let mut confidence = vec![0u16; s.labels];
    let mut slope_cost = vec![Cost::ZERO; s.pixel_layers];
    let mut pixel_cells = vec![0u32; s.pixel_layers];
    let mut grids = vec![Cost::ZERO; s.grids];
    for _ in 0..n {
        p.process(
            &FrameIn {
                rgb: black_box(&rgb),
                depth: black_box(&depth),
            },
            &mut Scratch {
                arena: &mut arena,
                rays: &mut rays,
                moments: &mut moments,
                points: &mut points,
                cells: &mut acc,
                shares: &mut shares,
            },
            &mut Outputs {
                labels: &mut labels,
                confidence: &mut confidence,
                pixel_slope_cost: &mut slope_cost,
                pixel_cells: &mut pixel_cells,
                grids: &mut grids,
            },
        )
        .map_err(|e| format!("process: {e:?}"))?;
    }
    let mut h = Fnv1a::new();
    grids.iter().for_each(|c| h.u16(c.0));
    Ok(format!("macs={net_macs} grids={:016x}", h.finish()))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n = args.get(1).and_then(|n| n.parse::<usize>().ok());
    let (Some(workload), Some(n)) = (args.first(), n) else {
        eprintln!("usage: flight_workload geometry|unet8|shipped|frame N [BLOB]");
        return ExitCode::from(2);
    };
    let file = match args.get(2).map(std::fs::read).transpose() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("flight_workload: {}: {e}", args[2]);
            return ExitCode::FAILURE;
        }
    };
    let blob = file.as_deref().unwrap_or(regolith_models::DEFAULT[0].blob);
    let result = spec_for(file.as_deref()).and_then(|spec| match workload.as_str() {
        "geometry" => geometry(n, &spec),
        "unet8" => network(UNET8, n),
        "shipped" => network(blob, n),
        "frame" => frame(n, blob, &spec),
        other => Err(format!("unknown workload {other}")),
    });
    match result {
        Ok(line) => {
            println!("{workload} n={n} {line}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("flight_workload {workload}: {e}");
            ExitCode::FAILURE
        }
    }
}
