//! `regolith run` on the hybrid pipeline: the built-in simulated frame, a user's frame or a
//! directory of frames, through the core with the embedded (or given) models.

use crate::frame_input::{auto_factor, downscale, export_frame, user_frame, Frame};
use crate::hybrid_report::{hybrid_figures, write_hybrid_outputs, HYBRID_OUTPUTS};
use crate::hybrid_run::{HybridRun, StageMs};
use crate::options;
use crate::pipeline_settings::PipelineSettings;
use crate::report::{RUN_MANIFEST, RUN_OUTPUT_SET};
use regolith_core::appearance_cost::ReductionTable;
use regolith_core::downscale::DepthRule;
use regolith_core::fusion::UnknownPolicy;
use regolith_core::pipeline::{FrameReport, GridLayer, Models, PipelineConfig};
use regolith_io::out_dir;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Largest model file read (a blob or an ONNX), by every command that takes one.
pub const MAX_MODEL_BYTES: u64 = 1 << 30;

/// Where the frames come from.
pub enum Source {
    /// The built-in simulated frame `index`.
    Sim { seed: u64, index: usize },
    /// A user's RGB, depth and camera files.
    User {
        rgb: PathBuf,
        depth: PathBuf,
        camera: PathBuf,
    },
    /// A folder in the layout `regolith dataset` writes.
    Folder(PathBuf),
}

/// Everything `regolith run` needs for a hybrid run (options already checked).
pub struct HybridArgs {
    pub out: PathBuf,
    pub source: Source,
    pub downscale: Option<usize>,
    /// Normals, Equation 1 thresholds, grid, tables, weights, one-sided rule and CRC period
    /// (the camera is each frame's).
    pub settings: PipelineSettings,
    pub models: Vec<PathBuf>,
    pub repeat: usize,
    pub force: bool,
    pub quiet: bool,
}

/// Owned model bytes and where they came from.
struct ModelBytes {
    names: Vec<String>,
    blobs: Vec<Vec<u8>>,
}

fn load_models(paths: &[PathBuf]) -> Result<ModelBytes, String> {
    if paths.is_empty() {
        let m = regolith_models::DEFAULT;
        return Ok(ModelBytes {
            names: m
                .iter()
                .map(|s| format!("embedded {}.rgm", s.name))
                .collect(),
            blobs: m.iter().map(|s| s.blob.to_vec()).collect(),
        });
    }
    if paths.len() > 2 {
        return Err(format!(
            "{} --model: give one multitask model or two (semantic, then roughness)",
            paths.len()
        ));
    }
    let blobs = paths
        .iter()
        .map(|p| regolith_io::bounded::read_capped(p, MAX_MODEL_BYTES, "model blob"))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    Ok(ModelBytes {
        names: paths.iter().map(|p| p.display().to_string()).collect(),
        blobs,
    })
}

impl ModelBytes {
    fn models(&self) -> Result<Models<'_>, String> {
        match self.blobs.as_slice() {
            [m] => Ok(Models::Multitask(m)),
            [s, r] => Ok(Models::TwoNets {
                semantic: s,
                roughness: r,
            }),
            _ => Err("no model".into()),
        }
    }
}

/// Frames of a dataset-layout folder: (name, rgb, depth, camera), sorted.
fn folder_frames(dir: &Path) -> Result<Vec<(String, PathBuf, PathBuf, PathBuf)>, String> {
    let rgb_dir = dir.join("rgb");
    let rd = std::fs::read_dir(&rgb_dir)
        .map_err(|e| format!("{}: cannot list the frames: {e}", rgb_dir.display()))?;
    let mut names: Vec<String> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().to_str().map(String::from))
        .filter_map(|n| n.strip_suffix(".png").map(String::from))
        .filter(|n| !n.is_empty() && n.len() <= 16 && n.bytes().all(|b| b.is_ascii_digit()))
        .collect();
    names.sort();
    if names.is_empty() {
        return Err(format!("{}: no NNNN.png frames", rgb_dir.display()));
    }
    Ok(names
        .into_iter()
        .map(|n| {
            let rgb = rgb_dir.join(format!("{n}.png"));
            let depth = dir.join("depth").join(format!("{n}.png"));
            let cam = dir.join("meta").join(format!("{n}_camera.json"));
            (n, rgb, depth, cam)
        })
        .collect())
}

fn to_working(frame: Frame, k: Option<usize>) -> Result<Frame, String> {
    let k = match k {
        Some(k) => options::downscale_factor(k, frame.width, frame.height)?,
        None => auto_factor(frame.width, frame.height),
    };
    downscale(frame, k, &DepthRule::DEFAULT)
}

/// The fastest of `repeat` runs of one frame.
fn run_frame(
    run: &mut HybridRun<'_>,
    frame: &Frame,
    repeat: usize,
) -> Result<(FrameReport, StageMs), String> {
    let mut best: Option<(FrameReport, StageMs)> = None;
    for _ in 0..repeat.max(1) {
        let r = run.process(&frame.rgb, &frame.depth)?;
        if best.as_ref().is_none_or(|b| r.1.total < b.1.total) {
            best = Some(r);
        }
    }
    best.ok_or_else(|| "no run".into())
}

fn config<'m>(
    a: &HybridArgs,
    frame: &Frame,
    models: Models<'m>,
) -> Result<PipelineConfig<'m>, String> {
    Ok(a.settings.config(frame.camera, models))
}

fn config_json(c: &PipelineConfig<'_>, names: &[String]) -> Value {
    let q = |w: u16| w as f64 / 32768.0;
    let table = |t: &ReductionTable| t.values().iter().map(|&v| q(v)).collect::<Vec<_>>();
    let g = &c.geometry;
    json!({
        "models": names,
        "weights": {
            "w_S": q(c.appearance_weights.first()), "w_R": q(c.appearance_weights.second()),
            "w_A": q(c.hybrid_weights.first()), "w_G": q(c.hybrid_weights.second()),
        },
        "reduction_tables": {"semantic": table(&c.semantic), "roughness": table(&c.roughness)},
        "one_sided": match c.one_sided { UnknownPolicy::Strict => "strict", UnknownPolicy::UseKnown => "use-known" },
        "integrity_period_frames": c.integrity_period,
        "class_veto": crate::options::class_veto_json(c.class_veto),
        "semantic_veto": crate::options::veto_json(c.semantic_veto),
        "grid": {
            "cells_x": g.grid.cells_x, "cells_y": g.grid.cells_y,
            "resolution_m": g.grid.resolution_mm as f64 / 1000.0,
            "origin_m": [-(g.grid.cells_x as f64) * g.grid.resolution_mm as f64 / 2000.0,
                         -(g.grid.cells_y as f64) * g.grid.resolution_mm as f64 / 2000.0],
            "frame_id": "base_link",
            "aggregation": match g.grid.aggregation { regolith_core::grid::Aggregation::Mean => "mean", regolith_core::grid::Aggregation::Max => "max" },
        },
        "slope_cost_deg": {"t_soft": g.slope_cost.t_soft().to_degrees(), "t": g.slope_cost.t().to_degrees()},
        "normals": {"radius_px": g.normals.radius_px, "min_neighbours": g.normals.min_neighbours,
                    "unit_depth_mm": g.normals.unit_depth_mm, "min_radius_px": g.normals.min_radius_px},
        "working_size": [g.camera.intrinsics.width, g.camera.intrinsics.height],
    })
}

fn short_summary(run: &HybridRun<'_>, r: &FrameReport, t: &StageMs) -> String {
    let s = run.sizes;
    let pct = |n: usize, d: usize| 100.0 * n as f64 / d.max(1) as f64;
    let sem = ["soil", "bedrock", "sand", "big rock"]
        .iter()
        .zip(r.semantic_pixels)
        .map(|(n, c)| format!("{n} {:.0}%", pct(c as usize, s.pixels)))
        .collect::<Vec<_>>()
        .join(", ");
    let hybrid = r.known_cells[GridLayer::Hybrid.index()];
    format!(
        "regolith: hybrid map in {:.1} ms ({:.1} ms networks); {sem}; {} of {} cells known ({:.0}% unknown); working memory {:.2} MiB",
        t.total,
        t.stages[1],
        hybrid,
        s.cells,
        100.0 - pct(hybrid, s.cells),
        run.memory.total_working as f64 / (1u64 << 20) as f64
    )
}

/// `regolith run` without `--geometry-only`.
pub fn run_hybrid(a: HybridArgs) -> Result<(), String> {
    let inputs: Vec<(&str, &Path)> = match &a.source {
        Source::User { rgb, depth, camera } => {
            vec![("--rgb", rgb), ("--depth", depth), ("--camera", camera)]
        }
        Source::Folder(d) => vec![("--frames", d)],
        Source::Sim { .. } => vec![],
    };
    if let (Source::Sim { .. }, Some(k)) = (&a.source, a.downscale) {
        if k != 1 {
            return Err(format!(
                "--downscale {k}: the built-in simulated frame is rendered at working resolution (256x256); --downscale applies to --rgb/--depth/--camera and --frames"
            ));
        }
    }
    let mut inputs = inputs;
    inputs.extend(a.models.iter().map(|p| ("--model", p.as_path())));
    options::check_out_dir(&a.out, &inputs)?;
    out_dir::check(&a.out, &RUN_OUTPUT_SET, a.force)?;
    let models = load_models(&a.models)?;
    match &a.source {
        Source::Folder(dir) => run_folder(&a, dir, &models),
        _ => run_single(&a, &models),
    }
}

fn run_single(a: &HybridArgs, models: &ModelBytes) -> Result<(), String> {
    let (frame, sample) = match &a.source {
        Source::Sim { seed, index } => {
            eprintln!(
                "regolith: rendering the built-in simulated frame (seed {seed}, frame {index})"
            );
            let (f, _) = crate::sim_frame::sim_frame(*seed, *index)?;
            (f.clone(), Some(f))
        }
        Source::User { rgb, depth, camera } => (user_frame(rgb, depth, camera)?, None),
        Source::Folder(_) => return Err("not a single frame".into()),
    };
    let frame = to_working(frame, a.downscale)?;
    let cfg = config(a, &frame, models.models()?)?;
    let mut run = HybridRun::new(&cfg)?;
    let (report, times) = run_frame(&mut run, &frame, a.repeat)?;
    out_dir::prepare(&a.out, &RUN_OUTPUT_SET, a.force)?;
    let mut files = write_hybrid_outputs(&a.out, &frame, &run).map_err(|e| e.to_string())?;
    if let Some(f) = &sample {
        export_frame(f, &a.out.join("sample_input"))?;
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
        .map(|f| out_dir::file_entry(&a.out, f))
        .collect::<Result<Vec<_>, _>>()?;
    let mut s = hybrid_figures(&run, &report, &times, a.repeat);
    s["tool"] = json!("regolith run");
    s["mode"] = json!("hybrid");
    s["source"] = json!(frame.source);
    s["config"] = config_json(&cfg, &models.names);
    s["files"] = Value::Array(entries);
    regolith_io::json::write_json(&a.out.join(RUN_MANIFEST), &s).map_err(|e| e.to_string())?;
    if !a.quiet {
        eprintln!("{}", short_summary(&run, &report, &times));
    }
    eprintln!(
        "regolith: wrote {} files and summary.json to {} (hybrid_grid.png is the map)",
        files.len(),
        a.out.display()
    );
    Ok(())
}

fn run_folder(a: &HybridArgs, dir: &Path, models: &ModelBytes) -> Result<(), String> {
    let frames = folder_frames(dir)?;
    out_dir::prepare(&a.out, &RUN_OUTPUT_SET, a.force)?;
    let bar = regolith_io::progress::frame_bar(!a.quiet, frames.len());
    let mut per_frame = Vec::new();
    let mut files = Vec::new();
    let mut run: Option<HybridRun<'_>> = None;
    for (name, rgb, depth, cam) in &frames {
        let frame = to_working(user_frame(rgb, depth, cam)?, a.downscale)
            .map_err(|e| format!("frame {name}: {e}"))?;
        let cfg = config(a, &frame, models.models()?)?;
        // One pipeline for the folder, rebuilt only when a frame's camera differs.
        if run
            .as_ref()
            .is_none_or(|r| r.pipeline.geometry().camera != frame.camera)
        {
            run = Some(HybridRun::new(&cfg).map_err(|e| format!("frame {name}: {e}"))?);
        }
        let Some(r) = run.as_mut() else {
            return Err("no pipeline".into());
        };
        let (report, times) =
            run_frame(r, &frame, a.repeat).map_err(|e| format!("frame {name}: {e}"))?;
        let sub = a.out.join(name);
        std::fs::create_dir_all(&sub).map_err(|e| format!("{}: {e}", sub.display()))?;
        let written = write_hybrid_outputs(&sub, &frame, r).map_err(|e| e.to_string())?;
        files.extend(written.iter().map(|f| format!("{name}/{f}")));
        let mut fig = hybrid_figures(r, &report, &times, a.repeat);
        fig["frame"] = json!(name);
        fig["source"] = json!(frame.source);
        per_frame.push(fig);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let entries = files
        .iter()
        .map(|f| out_dir::file_entry(&a.out, f))
        .collect::<Result<Vec<_>, _>>()?;
    let s = json!({
        "tool": "regolith run",
        "mode": "hybrid, folder",
        "source": dir.display().to_string(),
        "frames": per_frame,
        "files": entries,
    });
    regolith_io::json::write_json(&a.out.join(RUN_MANIFEST), &s).map_err(|e| e.to_string())?;
    eprintln!(
        "regolith: {} frames; wrote {} files and summary.json to {}",
        frames.len(),
        files.len(),
        a.out.display()
    );
    Ok(())
}

/// Whether `rel` is a file a hybrid run writes (also inside a folder run's `NNNN/`).
pub fn hybrid_owns(rel: &str) -> bool {
    match rel.split_once('/') {
        Some((d, f)) => {
            !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()) && HYBRID_OUTPUTS.contains(&f)
        }
        None => HYBRID_OUTPUTS.contains(&rel),
    }
}
