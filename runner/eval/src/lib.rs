//! `regolith eval`: runs the appearance networks, int8 through the core engine and float
//! through tract on the same ONNX, over a dataset split, and writes into `--out`:
//!
//! | file | what |
//! |---|---|
//! | `metrics.json` | per model kind (`int8`, `float`) and task: mIoU, pixel accuracy, IoU per class, confusion matrix; argmax agreement int8 vs float; mean confidence; appearance-cost error against the ground-truth cost (per task and for `c_A`); frames, split, models (bytes, SHA-256); written last, it lists every other file (length, CRC-32) |
//! | `confusion_TASK.png` | the int8 and float confusion matrices side by side |
//! | `overlays/NNNN_TASK.png` | RGB, ground truth, int8 prediction, with a legend (first `--overlays` frames) |
//! | `overlays/NNNN_cost.png` | appearance cost from the int8 network beside the cost from the ground-truth labels |
//! | `predictions/TASK_NNNN.png` | with `--save-predictions`: int8 classes per pixel, 8-bit grey |
//! | `predictions/TASK_NNNN_confidence.png` | with `--save-predictions`: int8 Q15 confidence per pixel, 16-bit grey |
//!
//! Metrics come from confusion matrices accumulated over all labelled pixels of all frames
//! ([`confusion`]). The appearance cost is the core's [`regolith_core::appearance_cost`]; the
//! ground-truth cost is the same formula with confidence 1.0 and the label's class, and the
//! mean absolute difference is over labelled pixels only.

pub mod confusion;
pub mod dataset;
pub mod models;
pub mod pictures;

use confusion::Confusion;
use dataset::Split;
use models::{LoadedModel, ModelPair};
use regolith_core::appearance_cost::{appearance_costs, label_costs, ReductionTable};
use regolith_core::cost::Cost;
use regolith_core::fusion::{fuse_maps, UnknownPolicy, Weights};
use regolith_io::out_dir::{self, OutputSet};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// An appearance task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Task {
    Semantic,
    Roughness,
}

impl Task {
    /// Both tasks, in the order they are reported.
    pub const ALL: [Task; 2] = [Task::Semantic, Task::Roughness];

    /// Name: the dataset's label folder and the metrics key.
    pub fn name(self) -> &'static str {
        match self {
            Task::Semantic => "semantic",
            Task::Roughness => "roughness",
        }
    }

    /// From a name.
    pub fn from_name(s: &str) -> Option<Task> {
        Task::ALL.into_iter().find(|t| t.name() == s)
    }

    /// Class names, by id.
    pub fn class_names(self) -> &'static [&'static str] {
        match self {
            Task::Semantic => &["soil", "bedrock", "sand", "big_rock"],
            Task::Roughness => &["LV0", "LV1", "LV2", "LV3"],
        }
    }

    /// The paper's reduction table of the task (Table 1 or 2).
    pub fn reductions(self) -> ReductionTable {
        match self {
            Task::Semantic => ReductionTable::SEMANTIC,
            Task::Roughness => ReductionTable::ROUGHNESS,
        }
    }
}

/// What to evaluate and where to write.
pub struct EvalOptions {
    /// Dataset folder.
    pub data: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Split (`None`: test if `splits.json` exists, else all frames).
    pub split: Option<Split>,
    /// Models with the task of each head.
    pub models: Vec<ModelPair>,
    /// Write the int8 classes of every frame.
    pub save_predictions: bool,
    /// Overlay pictures for this many first frames.
    pub overlays: usize,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Write into a folder holding other files.
    pub force: bool,
    /// `w_S` of `c_A = w_S c_sem + w_R c_rough` (`w_R = 1 - w_S`).
    pub weights: Weights,
}

/// The manifest of `regolith eval`, written last.
pub const EVAL_MANIFEST: &str = "metrics.json";

fn eval_owns(rel: &str) -> bool {
    let png = rel.ends_with(".png");
    match rel.split_once('/') {
        None => png && rel.starts_with("confusion_"),
        Some(("overlays", f)) | Some(("predictions", f)) => png && !f.contains('/'),
        Some(_) => false,
    }
}

/// The output set of `regolith eval` for `regolith_io::out_dir`.
pub const EVAL_OUTPUT_SET: OutputSet<'static> = OutputSet {
    tool: "regolith eval",
    manifests: &[EVAL_MANIFEST],
    item_manifest: &|_| false,
    removed_last: &[],
    owns: &eval_owns,
};

/// What one run of the evaluation found, for the command's last message.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Frames evaluated.
    pub frames: usize,
    /// The split used.
    pub split: Split,
    /// `metrics.json` as written.
    pub metrics: Value,
}

/// Per-task totals over the frames.
struct TaskStats {
    int8: Confusion,
    float: Confusion,
    agree: u64,
    pixels: u64,
    conf_int8: f64,
    conf_float: f64,
    cost_err_int8: u64,
    cost_err_float: u64,
    cost_pixels: u64,
    frames_labelled: usize,
    frames_without_labels: usize,
}

impl TaskStats {
    fn new(classes: usize) -> Self {
        TaskStats {
            int8: Confusion::new(classes),
            float: Confusion::new(classes),
            agree: 0,
            pixels: 0,
            conf_int8: 0.0,
            conf_float: 0.0,
            cost_err_int8: 0,
            cost_err_float: 0,
            cost_pixels: 0,
            frames_labelled: 0,
            frames_without_labels: 0,
        }
    }

    /// Counts one frame's head output against its labels (if any); returns its cost maps.
    fn add_frame(&mut self, ft: &FrameTask, name: &str) -> Result<CostMaps, String> {
        let pixels = ft.out.int8_classes.len();
        let o = &ft.out;
        self.pixels += pixels as u64;
        self.agree += o
            .int8_classes
            .iter()
            .zip(&o.float_classes)
            .filter(|(a, b)| a == b)
            .count() as u64;
        self.conf_int8 += o
            .int8_confidence
            .iter()
            .map(|&c| c as f64 / 32768.0)
            .sum::<f64>();
        self.conf_float += o
            .float_confidence
            .iter()
            .map(|&c| c as f64 / 32768.0)
            .sum::<f64>();
        let table = ft.task.reductions();
        let mut c_int8 = vec![Cost::UNKNOWN; pixels];
        let mut c_float = vec![Cost::UNKNOWN; pixels];
        appearance_costs(&o.int8_classes, &o.int8_confidence, &table, &mut c_int8)
            .map_err(core_err)?;
        appearance_costs(&o.float_classes, &o.float_confidence, &table, &mut c_float)
            .map_err(core_err)?;
        let mut c_truth = vec![Cost::UNKNOWN; pixels];
        match &ft.labels {
            Some(l) => {
                self.frames_labelled += 1;
                let bad = |e: String| format!("frame {name}, {}: {e}", ft.task.name());
                self.int8.add(l, &o.int8_classes).map_err(bad)?;
                self.float.add(l, &o.float_classes).map_err(bad)?;
                label_costs(l, &table, &mut c_truth).map_err(|e| bad(e.to_string()))?;
                let (s, n) = abs_diff(&c_int8, &c_truth);
                let (sf, _) = abs_diff(&c_float, &c_truth);
                self.cost_err_int8 += s;
                self.cost_err_float += sf;
                self.cost_pixels += n;
            }
            None => self.frames_without_labels += 1,
        }
        Ok(CostMaps {
            task: ft.task,
            int8: c_int8,
            float: c_float,
            truth: c_truth,
        })
    }
}

/// Sum of `|a - b|` (Q15) over pixels where `b` is known, and their count.
fn abs_diff(a: &[Cost], b: &[Cost]) -> (u64, u64) {
    let mut s = 0u64;
    let mut n = 0u64;
    for (&x, &y) in a.iter().zip(b) {
        if y.is_known() && x.is_known() {
            s += (x.0 as i64 - y.0 as i64).unsigned_abs();
            n += 1;
        }
    }
    (s, n)
}

fn mean(sum: f64, n: u64) -> Option<f64> {
    (n > 0).then(|| sum / n as f64)
}

fn core_err(e: impl std::fmt::Display) -> String {
    format!("appearance cost: {e}")
}

/// One frame's per-task results.
struct FrameTask {
    task: Task,
    out: models::HeadOutput,
    labels: Option<Vec<u8>>,
}

/// One task's appearance cost maps of a frame: from the int8 and float heads, and from the
/// labels (unknown where unlabelled).
struct CostMaps {
    task: Task,
    int8: Vec<Cost>,
    float: Vec<Cost>,
    truth: Vec<Cost>,
}

/// Runs the evaluation (see the crate docs). Every option and input size is checked before
/// the output folder is touched.
pub fn evaluate(opts: &EvalOptions) -> Result<Outcome, String> {
    let (names, split) = dataset::list_frames(&opts.data, opts.split)?;
    out_dir::check(&opts.out, &EVAL_OUTPUT_SET, opts.force)?;
    // Frame size from the first RGB image; every model must take it.
    let first = regolith_io::png_io::read_rgb_png(&dataset::rgb_path(&opts.data, &names[0]))
        .map_err(|e| e.to_string())?;
    let (width, height) = (first.width, first.height);
    let mut loaded: Vec<LoadedModel> = Vec::with_capacity(opts.models.len());
    for m in &opts.models {
        loaded.push(LoadedModel::load(m, width, height)?);
    }
    let mut tasks: Vec<Task> = loaded
        .iter()
        .flat_map(|m| m.heads.iter().map(|h| h.task))
        .collect();
    let n_heads = tasks.len();
    tasks.sort();
    tasks.dedup();
    if tasks.len() != n_heads {
        return Err("two heads of the given models have the same task".into());
    }
    dataset::check_frames(&opts.data, &names, &tasks, width, height)?;
    let mut stats: Vec<(Task, TaskStats)> = tasks
        .iter()
        .map(|&t| (t, TaskStats::new(t.class_names().len())))
        .collect();
    let (mut ca_err_int8, mut ca_err_float, mut ca_pixels) = (0u64, 0u64, 0u64);

    out_dir::prepare(&opts.out, &EVAL_OUTPUT_SET, opts.force)?;
    let mut files: Vec<String> = Vec::new();
    if opts.overlays > 0 {
        mkdir(&opts.out.join("overlays"))?;
    }
    if opts.save_predictions {
        mkdir(&opts.out.join("predictions"))?;
    }

    let bar = regolith_io::progress::frame_bar(opts.progress, names.len());
    let pixels = width * height;
    for (fi, name) in names.iter().enumerate() {
        let rgb = if fi == 0 {
            first.clone()
        } else {
            dataset::read_rgb(&opts.data, name, width, height)?
        };
        let mut frame: Vec<FrameTask> = Vec::new();
        for m in loaded.iter_mut() {
            for out in m.run(&rgb.data).map_err(|e| format!("frame {name}: {e}"))? {
                let task = out.task;
                let labels = dataset::read_labels(
                    &dataset::label_path(&opts.data, task, name),
                    width,
                    height,
                )?;
                frame.push(FrameTask { task, out, labels });
            }
        }
        // Per-task metrics and cost maps.
        let mut cost_maps: Vec<CostMaps> = Vec::new();
        for ft in &frame {
            let st = &mut stats
                .iter_mut()
                .find(|(t, _)| *t == ft.task)
                .expect("every head's task has stats")
                .1;
            let maps = st.add_frame(ft, name)?;
            let o = &ft.out;
            if opts.save_predictions {
                let rel = format!("predictions/{}_{name}.png", ft.task.name());
                regolith_io::png_io::write_gray8_png(
                    &opts.out.join(&rel),
                    width,
                    height,
                    &o.int8_classes,
                )
                .map_err(|e| e.to_string())?;
                files.push(rel);
                let rel = format!("predictions/{}_{name}_confidence.png", ft.task.name());
                regolith_io::png_io::write_gray16_png(
                    &opts.out.join(&rel),
                    width,
                    height,
                    &o.int8_confidence,
                )
                .map_err(|e| e.to_string())?;
                files.push(rel);
            }
            if fi < opts.overlays {
                let truth = ft.labels.clone().unwrap_or_else(|| vec![255; pixels]);
                let img = pictures::panels(
                    &[
                        ("RGB", rgb.clone()),
                        (
                            "ground truth",
                            pictures::class_image(ft.task, &truth, width, height),
                        ),
                        (
                            "int8",
                            pictures::class_image(ft.task, &o.int8_classes, width, height),
                        ),
                    ],
                    &pictures::class_legend(ft.task),
                    &format!("frame {name}, {}", ft.task.name()),
                );
                let rel = format!("overlays/{name}_{}.png", ft.task.name());
                save(&opts.out, &rel, &img, &mut files)?;
            }
            cost_maps.push(maps);
        }
        // c_A where both tasks are present.
        let sem = cost_maps.iter().find(|c| c.task == Task::Semantic);
        let rough = cost_maps.iter().find(|c| c.task == Task::Roughness);
        let shown = if let (Some(s), Some(r)) = (sem, rough) {
            let fuse = |a: &[Cost], b: &[Cost]| -> Result<Vec<Cost>, String> {
                let mut o = vec![Cost::UNKNOWN; pixels];
                fuse_maps(a, b, &opts.weights, UnknownPolicy::Strict, &mut o).map_err(core_err)?;
                Ok(o)
            };
            let (ai, af, at) = (
                fuse(&s.int8, &r.int8)?,
                fuse(&s.float, &r.float)?,
                fuse(&s.truth, &r.truth)?,
            );
            let (e, n) = abs_diff(&ai, &at);
            ca_err_int8 += e;
            ca_err_float += abs_diff(&af, &at).0;
            ca_pixels += n;
            Some(("c_A", ai, at))
        } else {
            cost_maps
                .first()
                .map(|c| (c.task.name(), c.int8.clone(), c.truth.clone()))
        };
        if let (true, Some((what, pred, truth))) = (fi < opts.overlays, shown) {
            let img = pictures::panels(
                &[
                    ("RGB", rgb.clone()),
                    ("int8 cost", pictures::cost_image(&pred, width, height)),
                    ("truth cost", pictures::cost_image(&truth, width, height)),
                ],
                &[
                    ([0, 0, 0], "0 free".into()),
                    ([128, 128, 128], "0.5".into()),
                    ([255, 255, 255], "1 blocked".into()),
                    ([40, 60, 160], "no label".into()),
                ],
                &format!("frame {name}, appearance cost {what}"),
            );
            save(
                &opts.out,
                &format!("overlays/{name}_cost.png"),
                &img,
                &mut files,
            )?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();

    for (task, st) in &stats {
        let img = pictures::confusion_picture(*task, &st.int8, Some(&st.float));
        save(
            &opts.out,
            &format!("confusion_{}.png", task.name()),
            &img,
            &mut files,
        )?;
    }

    let metrics = metrics_json(
        opts,
        &loaded,
        &stats,
        split,
        names.len(),
        (ca_err_int8, ca_err_float, ca_pixels),
        &files,
    )?;
    regolith_io::atomic::write_bytes_atomic(
        &opts.out.join(EVAL_MANIFEST),
        regolith_io::json::pretty(&metrics).as_bytes(),
    )
    .map_err(|e| e.to_string())?;
    Ok(Outcome {
        frames: names.len(),
        split,
        metrics,
    })
}

fn mkdir(p: &Path) -> Result<(), String> {
    std::fs::create_dir_all(p).map_err(|e| format!("{}: cannot create: {e}", p.display()))
}

fn save(
    out: &Path,
    rel: &str,
    img: &regolith_io::png_io::RgbImage,
    files: &mut Vec<String>,
) -> Result<(), String> {
    img.save_png(&out.join(rel)).map_err(|e| e.to_string())?;
    files.push(rel.to_string());
    Ok(())
}

fn q15_mean(sum: u64, n: u64) -> Option<f64> {
    mean(sum as f64 / 32768.0, n)
}

fn metrics_json(
    opts: &EvalOptions,
    models: &[LoadedModel],
    stats: &[(Task, TaskStats)],
    split: Split,
    frames: usize,
    ca: (u64, u64, u64),
    files: &[String],
) -> Result<Value, String> {
    let mut int8 = serde_json::Map::new();
    let mut float = serde_json::Map::new();
    let mut agreement = serde_json::Map::new();
    let mut cost_int8 = serde_json::Map::new();
    let mut cost_float = serde_json::Map::new();
    let mut frame_counts = serde_json::Map::new();
    for (task, st) in stats {
        let names = task.class_names();
        let mut a = st.int8.to_json(names);
        a["mean_confidence"] = json!(mean(st.conf_int8, st.pixels));
        let mut b = st.float.to_json(names);
        b["mean_confidence"] = json!(mean(st.conf_float, st.pixels));
        int8.insert(task.name().into(), a);
        float.insert(task.name().into(), b);
        agreement.insert(task.name().into(), json!(mean(st.agree as f64, st.pixels)));
        cost_int8.insert(
            task.name().into(),
            json!(q15_mean(st.cost_err_int8, st.cost_pixels)),
        );
        cost_float.insert(
            task.name().into(),
            json!(q15_mean(st.cost_err_float, st.cost_pixels)),
        );
        frame_counts.insert(
            task.name().into(),
            json!({"labelled": st.frames_labelled, "skipped_no_label_file": st.frames_without_labels}),
        );
    }
    if stats.len() == 2 {
        cost_int8.insert("c_A".into(), json!(q15_mean(ca.0, ca.2)));
        cost_float.insert("c_A".into(), json!(q15_mean(ca.1, ca.2)));
    }
    let reductions: serde_json::Map<String, Value> = stats
        .iter()
        .map(|(t, _)| {
            let r = t.reductions();
            let v: serde_json::Map<String, Value> = t
                .class_names()
                .iter()
                .zip(r.values())
                .map(|(n, &q)| (n.to_string(), json!(q as f64 / 32768.0)))
                .collect();
            (t.name().to_string(), Value::Object(v))
        })
        .collect();
    let entries = files
        .iter()
        .map(|f| out_dir::file_entry(&opts.out, f))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(json!({
        "int8": int8,
        "float": float,
        "argmax_agreement_int8_vs_float": agreement,
        "appearance_cost_mad": {
            "int8": cost_int8,
            "float": cost_float,
            "weights": {"w_S": opts.weights.first() as f64 / 32768.0, "w_R": opts.weights.second() as f64 / 32768.0},
            "reduction_tables": reductions,
            "definition": "mean |cost - ground-truth cost| over labelled pixels, costs in [0, 1]; cost = 1 - r[class] * confidence (Q15, core appearance_cost), ground truth with confidence 1 and the label; float confidences rounded to Q15; c_A = w_S c_sem + w_R c_rough over pixels labelled for both tasks",
        },
        "frames": frames,
        "frames_per_task": frame_counts,
        "split": split.name(),
        "data": opts.data.display().to_string(),
        "models": models.iter().map(LoadedModel::describe).collect::<Vec<_>>(),
        "notes": {
            "metrics": "from confusion matrices accumulated over all labelled pixels of all frames (rows truth, columns prediction); label 255 ignored",
            "iou_null": "IoU of a class absent from both truth and prediction is null and excluded from miou",
            "mean_confidence": "mean top-1 probability over all pixels",
        },
        "files": entries,
    }))
}
