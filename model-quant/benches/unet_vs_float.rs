//! Int8 core vs tract fp32 on the same UNet: per-frame time of
//! `regolith_core::model::engine::run` on a quantized blob and of tract running the float
//! ONNX it came from (only the graph output selected), same image, single thread.
//!
//! The models come from the environment (nothing is built here):
//!
//! | variable | what |
//! |---|---|
//! | `REGOLITH_BENCH_ONNX8`, `REGOLITH_BENCH_RGM8` | UNet-8 float ONNX and its `regolith-quant` blob |
//! | `REGOLITH_BENCH_ONNX16`, `REGOLITH_BENCH_RGM16` | the same for UNet-16 |
//! | `REGOLITH_BENCH_IMAGE` | optional RGB PNG of the model input size (else seeded noise) |
//! | `REGOLITH_BENCH_SECS` | optional criterion measurement time per function, seconds (default 10) |
//! | `REGOLITH_BENCH_ONE_FRAME=8` (or `16`) | run exactly one int8 frame of that model and exit (callgrind) |
//!
//! A model whose two paths are not both set is skipped with a message; with none set the
//! bench does nothing. `bench/unet_vs_onnxruntime.sh` sets them all.
//!
//! Printed per model before criterion's timings: MACs per frame (every conv and transposed
//! conv of the blob, padding taps counted, as `regolith-quant`'s report), arena bytes, blob
//! bytes, and the per-pixel argmax agreement of int8 and tract on the bench image. A line
//! starting `unet_vs_float:` carries the same in `key=value` form for scripts.

use criterion::{Criterion, SamplingMode, Throughput};
use regolith_core::model::engine::{self, Input};
use regolith_core::model::{ModelView, Op};
use regolith_core::nn::{conv2d_macs, transpose_conv_2x2_macs};
use regolith_quant::float_run::FloatRunner;
use regolith_quant::onnx_import;
use regolith_quant::pipeline::read_rgb_png;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

/// One model's paths from the environment, or why it is skipped.
fn paths(features: usize) -> Result<(PathBuf, PathBuf), String> {
    let onnx = std::env::var_os(format!("REGOLITH_BENCH_ONNX{features}"));
    let rgm = std::env::var_os(format!("REGOLITH_BENCH_RGM{features}"));
    match (onnx, rgm) {
        (Some(o), Some(r)) => Ok((o.into(), r.into())),
        _ => Err(format!(
            "unet_vs_float: UNet-{features} skipped: set REGOLITH_BENCH_ONNX{features} and \
             REGOLITH_BENCH_RGM{features} (float ONNX and its regolith-quant blob)"
        )),
    }
}

/// Multiply-accumulates of one frame of `view` (convolutions and transposed convolutions).
fn blob_macs(view: &ModelView<'_>) -> u64 {
    (0..view.layer_count())
        .map(|i| {
            let l = view.layer(i).expect("layer");
            let input = view.tensor(l.inputs[0]).expect("input tensor").shape();
            match l.op {
                Op::Conv { k } => {
                    let out = view.tensor(l.output).expect("output tensor").shape();
                    conv2d_macs(input, out.channels, k)
                }
                Op::TransposeConv2x2 => {
                    let out = view.tensor(l.output).expect("output tensor").shape();
                    transpose_conv_2x2_macs(input, out.channels)
                }
                _ => 0,
            }
        })
        .sum()
}

/// A quantized model with its buffers and the image it runs on.
struct Int8 {
    blob: Vec<u8>,
    rgb: Vec<u8>,
    arena: Vec<i8>,
    classes: Vec<u8>,
    conf: Vec<u16>,
    side: (usize, usize),
    macs: u64,
}

/// Seeded noise (xorshift) when no image is given.
fn noise(n: usize) -> Vec<u8> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 32) as u8
        })
        .collect()
}

fn load_int8(rgm: &PathBuf) -> Int8 {
    let blob = std::fs::read(rgm).unwrap_or_else(|e| panic!("{}: {e}", rgm.display()));
    let view = ModelView::new_checked(&blob).unwrap_or_else(|e| panic!("{}: {e:?}", rgm.display()));
    let inp = view.tensor(view.input()).expect("input tensor").shape();
    let logits = view.tensor(view.output()).expect("output tensor").shape();
    let side = (inp.height, inp.width);
    let rgb = match std::env::var_os("REGOLITH_BENCH_IMAGE") {
        Some(p) => {
            let (rgb, h, w) = read_rgb_png(PathBuf::from(&p).as_path()).expect("bench image");
            assert_eq!(
                (h, w, rgb.len()),
                (inp.height, inp.width, inp.height * inp.width * inp.channels),
                "REGOLITH_BENCH_IMAGE size vs model input"
            );
            rgb
        }
        None => noise(inp.height * inp.width * inp.channels),
    };
    let macs = blob_macs(&view);
    let arena = vec![0i8; view.arena_len()];
    let px = logits.height * logits.width;
    Int8 {
        rgb,
        arena,
        classes: vec![0u8; px],
        conf: vec![0u16; px],
        side,
        macs,
        blob,
    }
}

/// One int8 forward pass.
#[inline(never)]
fn int8_frame(view: &ModelView<'_>, m: &mut Int8) {
    engine::run(
        view,
        Input::Rgb(black_box(&m.rgb)),
        &mut m.arena,
        &mut m.classes,
        &mut m.conf,
    )
    .expect("engine::run");
    black_box(&m.classes);
}

/// Per-pixel argmax of tract's HWC output against the int8 classes.
fn agreement(float: &[f32], c: usize, classes: &[u8]) -> f64 {
    let same = float
        .chunks_exact(c)
        .zip(classes)
        .filter(|(p, &k)| {
            let best = p
                .iter()
                .enumerate()
                .fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
            best.0 == k as usize
        })
        .count();
    same as f64 / classes.len().max(1) as f64
}

fn bench(c: &mut Criterion, models: &[(usize, PathBuf, PathBuf)]) {
    let secs: f64 = std::env::var("REGOLITH_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let mut group = c.benchmark_group("unet_vs_float");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs_f64(secs));
    for (features, onnx, rgm) in models {
        let mut m = load_int8(rgm);
        let blob = m.blob.clone();
        let view = ModelView::new_checked(&blob).expect("blob");
        let net = onnx_import::load(onnx).unwrap_or_else(|e| panic!("{}: {e}", onnx.display()));
        let (h, w) = m.side;
        let tract = FloatRunner::new(onnx, h, w, 3, std::slice::from_ref(&net.output))
            .unwrap_or_else(|e| panic!("{}: {e}", onnx.display()));
        int8_frame(&view, &mut m);
        let out = tract.run(&m.rgb).expect("tract run");
        let (prob, [_, _, classes]) = &out[0];
        let agree = agreement(prob, *classes, &m.classes);
        println!(
            "UNet-{features} {h}x{w}x3 ({}): {} MACs/frame ({:.3} GMAC), arena {} bytes, blob {} bytes, \
             int8-vs-tract argmax agreement {:.4}",
            rgm.display(),
            m.macs,
            m.macs as f64 * 1e-9,
            m.arena.len(),
            m.blob.len(),
            agree
        );
        println!(
            "unet_vs_float: features={features} macs={} arena={} blob={} agreement={agree:.6}",
            m.macs,
            m.arena.len(),
            m.blob.len()
        );
        group.throughput(Throughput::Elements(m.macs));
        group.bench_function(format!("int8_unet{features}"), |b| {
            b.iter(|| int8_frame(&view, &mut m))
        });
        group.bench_function(format!("tract_fp32_unet{features}"), |b| {
            b.iter(|| black_box(tract.run(black_box(&m.rgb)).expect("tract run")))
        });
    }
    group.finish();
}

fn main() {
    if let Ok(v) = std::env::var("REGOLITH_BENCH_ONE_FRAME") {
        let features: usize = v.parse().expect("REGOLITH_BENCH_ONE_FRAME: 8 or 16");
        let (_, rgm) = paths(features).unwrap_or_else(|e| panic!("{e}"));
        let mut m = load_int8(&rgm);
        let blob = m.blob.clone();
        let view = ModelView::new_checked(&blob).expect("blob");
        int8_frame(&view, &mut m);
        println!(
            "UNet-{features}: {} MACs/frame, arena {} bytes, class[0] {}",
            m.macs,
            m.arena.len(),
            m.classes[0]
        );
        return;
    }
    let mut models = Vec::new();
    for features in [8usize, 16] {
        match paths(features) {
            Ok((onnx, rgm)) => models.push((features, onnx, rgm)),
            Err(e) => println!("{e}"),
        }
    }
    if models.is_empty() {
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c, &models);
    c.final_summary();
}
