//! A model under evaluation: its int8 blob (run by the core engine) and its float ONNX (run
//! by tract through `regolith_quant::float_run`), with the task of each head.

use crate::Task;
use regolith_core::model::blob::ModelView;
use regolith_core::model::engine::{self, Input};
use regolith_core::model::{HeadInfo, HeadTask};
use regolith_quant::float_run::FloatRunner;
use regolith_quant::pipeline::float_heads;
use serde_json::{json, Value};
use std::borrow::Cow;

/// An int8 blob and its float ONNX, as bytes (read from files or embedded).
#[derive(Debug, Clone)]
pub struct ModelPair {
    /// Where it came from (a path, or the embedded model's name), for messages.
    pub name: String,
    /// The `.rgm` blob.
    pub blob: Cow<'static, [u8]>,
    /// Where the ONNX came from.
    pub onnx_name: String,
    /// The float ONNX.
    pub onnx: Cow<'static, [u8]>,
    /// The task of a single head whose blob does not state one (`--task`); a stated task
    /// must agree with it.
    pub task: Option<Task>,
}

/// One head's results on one frame: int8 and float class and Q15 confidence per pixel.
pub struct HeadOutput {
    pub task: Task,
    pub int8_classes: Vec<u8>,
    pub int8_confidence: Vec<u16>,
    pub float_classes: Vec<u8>,
    /// The float top-1 probability rounded to Q15.
    pub float_confidence: Vec<u16>,
}

/// A head of a model: its task and its channel window in the output.
#[derive(Debug, Clone, Copy)]
pub struct Head {
    pub task: Task,
    pub window: HeadInfo,
}

/// A model ready to run on frames of one size.
pub struct LoadedModel<'a> {
    pair: &'a ModelPair,
    view: ModelView<'a>,
    arena: Vec<i8>,
    float: FloatRunner,
    float_softmax: bool,
    pixels: usize,
    /// Output channels (every head's window).
    channels: usize,
    /// Its heads.
    pub heads: Vec<Head>,
}

impl<'a> LoadedModel<'a> {
    /// Validates the blob, checks it takes `width x height` RGB and gives a class map of the
    /// same size, and prepares tract for the ONNX at that size.
    pub fn load(pair: &'a ModelPair, width: usize, height: usize) -> Result<Self, String> {
        let m = &pair.name;
        let view = ModelView::new_checked(&pair.blob).map_err(|e| format!("{m}: {e}"))?;
        let input = view
            .tensor(view.input())
            .ok_or_else(|| format!("{m}: no input tensor"))?
            .shape();
        if (input.width, input.height, input.channels) != (width, height, 3) {
            return Err(format!(
                "{m}: the model takes {}x{}x{} input, the frames are {width}x{height} RGB",
                input.width, input.height, input.channels
            ));
        }
        let output = view
            .tensor(view.output())
            .ok_or_else(|| format!("{m}: no output tensor"))?
            .shape();
        if (output.width, output.height) != (width, height) {
            return Err(format!(
                "{m}: the model's class map is {}x{}, the frames are {width}x{height}",
                output.width, output.height
            ));
        }
        let n = view.head_count();
        if pair.task.is_some() && n != 1 {
            return Err(format!(
                "{m}: --task names the task of a single-head model; this one has {n} heads, each stating its task"
            ));
        }
        let mut heads = Vec::with_capacity(n);
        for i in 0..n {
            let info = view
                .head(i)
                .ok_or_else(|| format!("{m}: head {i} missing"))?;
            let stated = match info.task {
                HeadTask::Semantic => Some(Task::Semantic),
                HeadTask::Roughness => Some(Task::Roughness),
                HeadTask::Unspecified => None,
            };
            let task = match (stated, pair.task) {
                (Some(s), Some(t)) if s != t => {
                    return Err(format!(
                        "{m}: --task {} but the model's head is {}",
                        t.name(),
                        s.name()
                    ))
                }
                (Some(s), _) => s,
                (None, Some(t)) => t,
                (None, None) => {
                    return Err(format!(
                        "{m}: head {i} does not state its task: give --task semantic or --task roughness"
                    ))
                }
            };
            let want = task.class_names().len();
            if info.classes != want {
                return Err(format!(
                    "{m}: the {} head has {} classes, the task has {want}",
                    task.name(),
                    info.classes
                ));
            }
            heads.push(Head { task, window: info });
        }
        let o = &pair.onnx_name;
        let net = regolith_quant::onnx_import::load_bytes(&pair.onnx, o)?;
        if net.softmax && n > 1 {
            return Err(format!(
                "{o}: a Softmax over all channels of a {n}-head model; export the logits"
            ));
        }
        let float = FloatRunner::from_bytes(
            &pair.onnx,
            height,
            width,
            3,
            std::slice::from_ref(&net.output),
        )
        .map_err(|e| format!("{o}: {e}"))?;
        Ok(LoadedModel {
            pair,
            arena: vec![0i8; view.arena_len()],
            view,
            float,
            float_softmax: net.softmax,
            pixels: width * height,
            channels: output.channels,
            heads,
        })
    }

    /// Runs int8 and float on one RGB frame (HWC): one output per head.
    pub fn run(&mut self, rgb: &[u8]) -> Result<Vec<HeadOutput>, String> {
        let n = self.pixels;
        let heads = self.heads.len();
        let (mut classes, mut conf) = (vec![0u8; n * heads], vec![0u16; n * heads]);
        engine::run(
            &self.view,
            Input::Rgb(rgb),
            &mut self.arena,
            &mut classes,
            &mut conf,
        )
        .map_err(|e| format!("{}: int8 run: {e}", self.pair.name))?;
        let f = self
            .float
            .run(rgb)
            .map_err(|e| format!("{}: float run: {e}", self.pair.onnx_name))?;
        let (values, [fh, fw, fc]) = f
            .into_iter()
            .next()
            .ok_or_else(|| format!("{}: no float output", self.pair.onnx_name))?;
        if fh * fw != n || fc != self.channels {
            return Err(format!(
                "{}: float output {fw}x{fh}x{fc}, the int8 model gives {n} pixels of {} channels",
                self.pair.onnx_name, self.channels
            ));
        }
        // Each head's window, head-major like the engine's output; a softmax over the window
        // unless the graph ends in one (single head only, checked at load).
        let windows: Vec<HeadInfo> = self.heads.iter().map(|h| h.window).collect();
        let float = float_heads(&values, fc, &windows, self.float_softmax);
        let mut out = Vec::with_capacity(heads);
        for (i, h) in self.heads.iter().enumerate() {
            let fcls = &float[i * n..(i + 1) * n];
            out.push(HeadOutput {
                task: h.task,
                int8_classes: classes[i * n..(i + 1) * n].to_vec(),
                int8_confidence: conf[i * n..(i + 1) * n].to_vec(),
                float_classes: fcls.iter().map(|p| p.0).collect(),
                float_confidence: fcls
                    .iter()
                    .map(|p| (p.1.clamp(0.0, 1.0) * 32768.0 + 0.5) as u16)
                    .collect(),
            });
        }
        Ok(out)
    }

    /// `{"blob": {name, bytes, sha256}, "onnx": {...}, "heads": [...]}`.
    pub fn describe(&self) -> Value {
        let p = self.pair;
        json!({
            "blob": {"name": p.name, "bytes": p.blob.len(), "sha256": sha256_hex(&p.blob)},
            "onnx": {"name": p.onnx_name, "bytes": p.onnx.len(), "sha256": sha256_hex(&p.onnx)},
            "heads": self.heads.iter().map(|h| json!({"task": h.task.name(), "classes": h.window.classes, "first_channel": h.window.first_channel})).collect::<Vec<_>>(),
            "arena_bytes": self.view.arena_len(),
        })
    }
}

/// Lower-case hex SHA-256 of `bytes` (the manifest's and metrics.json's file digests).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}
