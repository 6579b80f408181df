//! `regolith-quant`: float ONNX UNet -> int8 Regolith flight model (blob) and report.
//!
//! `regolith-quant --onnx MODEL.onnx --calib DIR --out MODEL.rgm` writes `MODEL.rgm`,
//! `MODEL.report.txt` (the table is also printed) and, last, `MODEL.report.json`, which lists
//! the other two with length and CRC-32; each atomically. An `--out` whose
//! files would overwrite an input or each other is refused before any work.

use clap::Parser;
use regolith_quant::calibrate::RangeMethod;
use regolith_quant::outputs::{check, Outputs};
use regolith_quant::pipeline::{run, table, Job};
use std::path::{Path, PathBuf};

/// Quantize a float ONNX UNet (Conv, BatchNormalization, Relu, MaxPool, ConvTranspose,
/// Concat, Softmax) to a TFLite-int8 Regolith model blob, calibrated with tract over RGB
/// PNG images. A multitask network (one output split into per-task heads) is declared by
/// the ONNX metadata key regolith.heads (e.g. semantic:4,roughness:4) or --heads.
#[derive(Parser, Debug)]
#[command(name = "regolith-quant", version)]
struct Args {
    /// Float ONNX model (NCHW input, RGB scaled by 1/255).
    #[arg(long)]
    onnx: PathBuf,
    /// Directory of RGB PNG calibration images, all of the model input size.
    #[arg(long)]
    calib: PathBuf,
    /// Output blob.
    #[arg(long)]
    out: PathBuf,
    /// Activation ranges: min/max, or percentile clipping.
    #[arg(long, value_enum, default_value = "minmax")]
    method: Method,
    /// Percentile for --method percentile (in (50, 100]).
    #[arg(long, default_value_t = 99.99)]
    percentile: f64,
    /// Use at most this many calibration images (sorted by name).
    #[arg(long)]
    max_images: Option<usize>,
    /// Held-out RGB PNGs on which int8 is also compared with float (report only).
    #[arg(long)]
    eval: Option<PathBuf>,
    /// The model's heads, task:channels in output channel order (tasks: semantic,
    /// roughness), e.g. semantic:4,roughness:4 for a multitask network with 8 output
    /// logits; one Head is written per entry, each compared with float on its own.
    /// Overrides the ONNX metadata_props key regolith.heads; without either, one head
    /// reads all channels (task unspecified).
    #[arg(long)]
    heads: Option<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Method {
    Minmax,
    Percentile,
}

fn fail(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(1);
}

fn main() {
    let a = Args::parse();
    let mut dirs = vec![("--calib", a.calib.as_path())];
    if let Some(e) = &a.eval {
        dirs.push(("--eval", e.as_path()));
    }
    let outputs = check(&a.out, &a.onnx, &dirs).unwrap_or_else(|e| fail(&e));
    let heads = a.heads.as_deref().map(|h| {
        regolith_quant::heads::parse(h).unwrap_or_else(|e| fail(&format!("--heads: {e}")))
    });
    let job = Job {
        onnx: a.onnx,
        calib: a.calib,
        method: match a.method {
            Method::Minmax => RangeMethod::MinMax,
            Method::Percentile => RangeMethod::Percentile(a.percentile),
        },
        max_images: a.max_images,
        eval: a.eval,
        heads,
    };
    let out = run(&job).unwrap_or_else(|e| fail(&e));
    let text = table(&out.report);
    write_outputs(&outputs, &out, &text).unwrap_or_else(|e| fail(&e));
    print!("{text}");
    println!("wrote {}", a.out.display());
}

/// Writes the blob, the text report, then the JSON report (the manifest: it lists the other two,
/// which sit beside it, with length and CRC-32), each atomically; an earlier JSON report is
/// removed first.
fn write_outputs(
    outputs: &Outputs,
    out: &regolith_quant::pipeline::Outcome,
    text: &str,
) -> Result<(), String> {
    let (blob, txt, json) = (
        outputs.blob.as_path(),
        outputs.report_txt.as_path(),
        outputs.report_json.as_path(),
    );
    use regolith_io::atomic::write_bytes_atomic;
    use regolith_io::out_dir::{file_entry, retire_manifest};
    retire_manifest(json)?;
    write_bytes_atomic(blob, &out.blob).map_err(|e| e.to_string())?;
    write_bytes_atomic(txt, text.as_bytes()).map_err(|e| e.to_string())?;
    let dir = match json.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let entry = |p: &Path| {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
        file_entry(dir, &name.unwrap_or_default())
    };
    let mut report = serde_json::to_value(&out.report).map_err(|e| e.to_string())?;
    if let Some(m) = report.as_object_mut() {
        m.insert(
            "files".into(),
            serde_json::Value::Array(vec![entry(blob)?, entry(txt)?]),
        );
    }
    let bytes = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    write_bytes_atomic(json, bytes.as_bytes()).map_err(|e| e.to_string())
}
