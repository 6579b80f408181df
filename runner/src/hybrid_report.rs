//! What `regolith run` writes for a hybrid frame: the input, overlays of the two heads with
//! legends, the slope cost per pixel and the five grids as colour-mapped pictures with a
//! scale, raw layers as .npy, and the figures that go into summary.json.

use crate::frame_input::Frame;
use crate::hybrid_run::{HybridRun, StageMs};
use crate::picture::{draw_marker, field_to_picture, render_picture, Colormap, Field, PictureSpec};
use regolith_core::cost::Cost;
use regolith_core::grid::{Aggregation, GridConfig};
use regolith_core::pipeline::{FrameReport, GridLayer, Stage};
use regolith_eval::pictures::{class_legend, palette, panels};
use regolith_eval::Task;
use regolith_io::error::FileError;
use regolith_io::npy::write_npy;
use regolith_io::png_io::{write_rgb_png, RgbImage};
use serde_json::{json, Value};
use std::path::Path;

/// Files of a hybrid run (besides summary.json).
pub const HYBRID_OUTPUTS: &[&str] = &[
    "rgb.png",
    "semantic_overlay.png",
    "roughness_overlay.png",
    "slope_cost.png",
    "semantic_grid.png",
    "roughness_grid.png",
    "appearance_grid.png",
    "geometry_grid.png",
    "hybrid_grid.png",
    "semantic_class.npy",
    "roughness_level.npy",
    "semantic_confidence_q15.npy",
    "roughness_confidence_q15.npy",
    "slope_cost_q15.npy",
    "pixel_cells.npy",
    "depth_mm.npy",
    "semantic_grid_q15.npy",
    "roughness_grid_q15.npy",
    "appearance_grid_q15.npy",
    "geometry_grid_q15.npy",
    "hybrid_grid_q15.npy",
    "hybrid_grid.npy",
];

/// Titles of the grid pictures.
fn grid_title(layer: GridLayer) -> &'static str {
    match layer {
        GridLayer::Semantic => "Semantic cost grid c_sem (Table 1)",
        GridLayer::Roughness => "Roughness cost grid c_rough (Table 2)",
        GridLayer::Appearance => "Appearance cost grid c_A",
        GridLayer::Geometry => "Geometry cost grid c_G (Equation 1)",
        GridLayer::Hybrid => "Hybrid cost grid c_H",
    }
}

/// The grid as a display field: forward (+x) up, left (+y) left, as seen from above.
pub fn grid_display(g: &GridConfig, costs: &[Cost]) -> (usize, usize, Vec<f32>) {
    let (cx, cy) = (g.cells_x as usize, g.cells_y as usize);
    let mut out = vec![f32::NAN; cx * cy];
    for row in 0..cx {
        for col in 0..cy {
            let (x_idx, y_idx) = (cx - 1 - row, cy - 1 - col);
            if let Some(c) = costs.get(y_idx * cx + x_idx) {
                out[row * cy + col] = c.to_f32().unwrap_or(f32::NAN);
            }
        }
    }
    (cy, cx, out)
}

/// A cost grid as seen from above (forward up), colour-mapped with a scale, base_link marked.
pub fn grid_picture(
    g: &GridConfig,
    costs: &[Cost],
    title: &str,
    unknown_label: &str,
    ticks: &[f32],
) -> RgbImage {
    let res_note = format!(
        "{} x {} cells of {} mm, {} per cell",
        g.cells_x,
        g.cells_y,
        g.resolution_mm,
        match g.aggregation {
            Aggregation::Mean => "mean",
            Aggregation::Max => "max",
        }
    );
    let notes = [
        "forward (+x) is up, left (+y) is left",
        "white cross: base_link",
        res_note.as_str(),
    ];
    let (gw, gh, values) = grid_display(g, costs);
    let spec = PictureSpec {
        title,
        units: "cost",
        min: 0.0,
        max: 1.0,
        colormap: Colormap::CostGreenRed,
        ticks,
        scale: (500 / gw.max(gh)).clamp(1, 8),
        unknown_label,
        flip_vertical: false,
        notes: &notes,
    };
    let field = Field {
        width: gw,
        height: gh,
        values: &values,
    };
    let mut img = render_picture(&field, &spec);
    let (mx, my) = field_to_picture(&field, &spec, gw as f32 / 2.0, gh as f32 / 2.0);
    draw_marker(&mut img, mx, my, [255, 255, 255]);
    img
}

/// The class map blended half and half over the RGB.
fn overlay(task: Task, rgb: &[u8], classes: &[u8], w: usize, h: usize) -> RgbImage {
    let pal = palette(task);
    let mut img = RgbImage::new(w, h, [0, 0, 0]);
    for (i, &c) in classes.iter().enumerate().take(w * h) {
        let p = pal.get(c as usize).copied().unwrap_or([0, 0, 0]);
        let px = [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]];
        let mix = |k: usize| (px[k] as u16 + p[k] as u16).div_ceil(2) as u8;
        img.put(i % w, i / w, [mix(0), mix(1), mix(2)]);
    }
    img
}

fn rgb_image(rgb: &[u8], w: usize, h: usize) -> RgbImage {
    let mut img = RgbImage::new(w, h, [0, 0, 0]);
    for i in 0..w * h {
        img.put(i % w, i / w, [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]]);
    }
    img
}

fn q15(c: &[Cost]) -> Vec<u16> {
    c.iter().map(|c| c.0).collect()
}

/// Writes every picture and layer of the last frame of `run` into `dir`; returns the names.
pub fn write_hybrid_outputs(
    dir: &Path,
    frame: &Frame,
    run: &HybridRun<'_>,
) -> Result<Vec<String>, FileError> {
    let (w, h) = (frame.width, frame.height);
    let g = run.pipeline.geometry().grid;
    let (sem, rough, sem_q, rough_q) = run.heads();
    write_rgb_png(&dir.join("rgb.png"), w, h, &frame.rgb)?;
    for (task, classes, q, name) in [
        (Task::Semantic, sem, sem_q, "semantic_overlay.png"),
        (Task::Roughness, rough, rough_q, "roughness_overlay.png"),
    ] {
        let mean_conf = q.iter().map(|&v| v as f64).sum::<f64>() / q.len().max(1) as f64 / 32768.0;
        let title = format!(
            "{} head (int8 UNet), mean confidence {:.2}",
            task.name(),
            mean_conf
        );
        let over = overlay(task, &frame.rgb, classes, w, h);
        panels(
            &[
                ("input", rgb_image(&frame.rgb, w, h)),
                ("classes over input", over),
            ],
            &class_legend(task),
            &title,
        )
        .save_png(&dir.join(name))?;
    }
    let scale = if w <= 320 { 2 } else { 1 };
    let cost_ticks = [0.0, 0.25, 0.5, 0.75, 1.0];
    let slope_f: Vec<f32> = run
        .pixel_slope_cost
        .iter()
        .map(|c| c.to_f32().unwrap_or(f32::NAN))
        .collect();
    render_picture(
        &Field {
            width: w,
            height: h,
            values: &slope_f,
        },
        &PictureSpec {
            title: "Slope cost per pixel (Equation 1)",
            units: "cost",
            min: 0.0,
            max: 1.0,
            colormap: Colormap::CostGreenRed,
            ticks: &cost_ticks,
            scale,
            unknown_label: "unknown (no normal)",
            flip_vertical: false,
            notes: &["camera view; t_soft 30 deg, t 70 deg"],
        },
    )
    .save_png(&dir.join("slope_cost.png"))?;
    for layer in GridLayer::ALL {
        grid_picture(
            &g,
            run.grid(layer),
            grid_title(layer),
            "unknown",
            &cost_ticks,
        )
        .save_png(&dir.join(format!("{}_grid.png", layer.name())))?;
    }
    write_npy(&dir.join("semantic_class.npy"), &[h, w], sem)?;
    write_npy(&dir.join("roughness_level.npy"), &[h, w], rough)?;
    write_npy(&dir.join("semantic_confidence_q15.npy"), &[h, w], sem_q)?;
    write_npy(&dir.join("roughness_confidence_q15.npy"), &[h, w], rough_q)?;
    write_npy(
        &dir.join("slope_cost_q15.npy"),
        &[h, w],
        &q15(&run.pixel_slope_cost),
    )?;
    write_npy(&dir.join("pixel_cells.npy"), &[h, w], &run.pixel_cells)?;
    write_npy(&dir.join("depth_mm.npy"), &[h, w], &frame.depth)?;
    let shape = [g.cells_y as usize, g.cells_x as usize];
    for layer in GridLayer::ALL {
        let name = format!("{}_grid_q15.npy", layer.name());
        write_npy(&dir.join(name), &shape, &q15(run.grid(layer)))?;
    }
    let hybrid: Vec<f32> = run
        .grid(GridLayer::Hybrid)
        .iter()
        .map(|c| c.to_f32().unwrap_or(f32::NAN))
        .collect();
    write_npy(&dir.join("hybrid_grid.npy"), &shape, &hybrid)?;
    Ok(HYBRID_OUTPUTS.iter().map(|s| s.to_string()).collect())
}

/// Shares of each class among `pixels`, by name.
fn shares(task: Task, counts: &[u32], pixels: usize) -> Value {
    let mut m = serde_json::Map::new();
    for (name, &n) in task.class_names().iter().zip(counts) {
        m.insert(name.to_string(), json!(n as f64 / pixels.max(1) as f64));
    }
    Value::Object(m)
}

/// The frame's figures for summary.json: timings, class shares, unknown shares, memory.
pub fn hybrid_figures(
    run: &HybridRun<'_>,
    report: &FrameReport,
    times: &StageMs,
    repeat: usize,
) -> Value {
    let s = run.sizes;
    let mut t = serde_json::Map::new();
    for (stage, ms) in Stage::ALL.iter().zip(times.stages) {
        t.insert(stage.name().to_string(), json!(ms));
    }
    t.insert("total".into(), json!(times.total));
    let mut unknown = serde_json::Map::new();
    for layer in GridLayer::ALL {
        let known = report.known_cells[layer.index()];
        unknown.insert(
            format!("{}_grid_cells", layer.name()),
            json!(1.0 - known as f64 / s.cells.max(1) as f64),
        );
    }
    unknown.insert(
        "pixels_without_valid_depth".into(),
        json!(1.0 - report.valid_points as f64 / s.pixels.max(1) as f64),
    );
    unknown.insert(
        "pixels_without_normal".into(),
        json!(1.0 - report.known_normals as f64 / s.pixels.max(1) as f64),
    );
    let m = run.memory;
    json!({
        "timings_ms": Value::Object(t),
        "timings_note": format!("wall clock of the fastest of {repeat} runs of the whole frame, single thread; stages of that run"),
        "class_shares": {
            "semantic": shares(Task::Semantic, &report.semantic_pixels, s.pixels),
            "roughness": shares(Task::Roughness, &report.roughness_pixels, s.pixels),
        },
        "unknown_share": Value::Object(unknown),
        "memory_bytes": {
            "arena": m.arena,
            "scratch": m.scratch,
            "outputs": m.outputs,
            "total_working": m.total_working,
            "input_frame": m.input,
            "target_total_working": 4u64 << 20,
        },
        "counts": {
            "pixels": s.pixels,
            "valid_points": report.valid_points,
            "known_normals": report.known_normals,
            "points_in_grid": report.points_in_grid,
            "grid_cells": s.cells,
            "known_cells": GridLayer::ALL.iter().map(|l| (l.name().to_string(), json!(report.known_cells[l.index()]))).collect::<serde_json::Map<_, _>>(),
        },
        "integrity_checked": report.integrity_checked,
    })
}
