//! `regolith-quant`: float ONNX UNet -> int8 Regolith flight model (blob) and report.
//!
//! `regolith-quant --onnx MODEL.onnx --calib DIR --out MODEL.rgm` writes `MODEL.rgm`,
//! `MODEL.report.json` and `MODEL.report.txt` (the table is also printed). An `--out` whose
//! files would overwrite an input or each other is refused before any work.

use clap::Parser;
use regolith_quant::calibrate::RangeMethod;
use regolith_quant::outputs::check;
use regolith_quant::pipeline::{run, table, Job};
use std::path::{Path, PathBuf};

/// Quantize a float ONNX UNet (Conv, BatchNormalization, Relu, MaxPool, ConvTranspose,
/// Concat, Softmax) to a TFLite-int8 Regolith model blob, calibrated with tract over RGB
/// PNG images.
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
    let job = Job {
        onnx: a.onnx,
        calib: a.calib,
        method: match a.method {
            Method::Minmax => RangeMethod::MinMax,
            Method::Percentile => RangeMethod::Percentile(a.percentile),
        },
        max_images: a.max_images,
        eval: a.eval,
    };
    let out = run(&job).unwrap_or_else(|e| fail(&e));
    let text = table(&out.report);
    let json = serde_json::to_string_pretty(&out.report).unwrap_or_default();
    let write = |p: &Path, bytes: &[u8]| {
        if let Err(e) = std::fs::write(p, bytes) {
            fail(&format!("{}: {e}", p.display()));
        }
    };
    write(&outputs.blob, &out.blob);
    write(&outputs.report_json, json.as_bytes());
    write(&outputs.report_txt, text.as_bytes());
    print!("{text}");
    println!("wrote {}", a.out.display());
}
