//! The whole int8 network against the float model run by tract on the same ONNX file and
//! images: a small UNet-8 trained on simulator frames (`verify/data/`, see its README),
//! quantized by `regolith-quant` over the committed calibration images, run by the core
//! engine on held-out test-split images.
//!
//! Asserted: per-pixel argmax agreement >= 99 % (the target for a trained model),
//! small mean confidence difference, int8 accuracy against the labels within 1 point of the
//! float model's, and the engine equal to the layer-by-layer trace.

use regolith_core::model::blob::ModelView;
use regolith_core::model::engine::{self, Input};
use regolith_quant::calibrate::RangeMethod;
use regolith_quant::float_run::FloatRunner;
use regolith_quant::onnx_import;
use regolith_quant::pipeline::{float_classes, read_rgb_png, run, Agreement, Job};
use std::path::{Path, PathBuf};

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data").join(p)
}

fn read_labels(p: &Path) -> Vec<u8> {
    let mut dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0u8; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    buf.truncate(info.buffer_size());
    buf
}

/// Eval images `NNNN.png` with their labels `NNNN_semantic.png`.
fn eval_set() -> Vec<(Vec<u8>, Vec<u8>, String)> {
    let mut names: Vec<String> = std::fs::read_dir(data("eval"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".png") && !n.contains('_'))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let (rgb, _, _) = read_rgb_png(&data("eval").join(&n)).unwrap();
            let labels = read_labels(&data("eval").join(n.replace(".png", "_semantic.png")));
            (rgb, labels, n)
        })
        .collect()
}

/// Int8 (engine, `blob`) against tract float on the eval set: the agreement, and the pixel
/// accuracy of int8 and float against the labels.
fn compare(blob: &[u8], onnx: &Path) -> (Agreement, f64, f64) {
    let view = ModelView::new_checked(blob).unwrap();
    let t = view.tensor(view.input()).unwrap();
    let (h, w) = (t.shape().height, t.shape().width);
    let net = onnx_import::load(onnx).unwrap();
    let float = FloatRunner::new(onnx, h, w, 3, std::slice::from_ref(&net.output)).unwrap();
    let set = eval_set();
    assert!(set.len() >= 2, "eval images missing");
    let mut arena = vec![0i8; view.arena_len()];
    let (mut classes, mut conf) = (vec![0u8; h * w], vec![0u16; h * w]);
    let mut agree = Agreement::default();
    let (mut labelled, mut right_int8, mut right_float) = (0u64, 0u64, 0u64);
    for (rgb, labels, name) in &set {
        engine::run(&view, Input::Rgb(rgb), &mut arena, &mut classes, &mut conf).unwrap();
        let f = float.run(rgb).unwrap();
        let fc = float_classes(&f[0].0, 4, net.softmax);
        let mut one = Agreement::default();
        one.add(&classes, &conf, &fc);
        println!(
            "{name}: agreement {:.4} %, mean |conf diff| {:.5}",
            100.0 * one.rate(),
            one.mean_conf_diff()
        );
        agree.add(&classes, &conf, &fc);
        for ((&l, &c), &(f, _)) in labels.iter().zip(&classes).zip(&fc) {
            if l < 4 {
                labelled += 1;
                right_int8 += (c == l) as u64;
                right_float += (f == l) as u64;
            }
        }
    }
    (
        agree,
        right_int8 as f64 / labelled as f64,
        right_float as f64 / labelled as f64,
    )
}

fn quantize_committed_model() -> regolith_quant::pipeline::Outcome {
    run(&Job {
        onnx: data("unet8_semantic.onnx"),
        calib: data("calib"),
        method: RangeMethod::MinMax,
        max_images: None,
        eval: None,
        heads: None,
    })
    .unwrap()
}

#[test]
fn int8_unet_agrees_with_tract_float() {
    let out = quantize_committed_model();
    assert!(out.report.engine_matches_trace);
    let (agree, acc_i, acc_f) = compare(&out.blob, &data("unet8_semantic.onnx"));
    println!(
        "{} pixels: argmax agreement {:.4} %, mean |conf diff| {:.5}, max {:.5}; \
         pixel accuracy int8 {:.4} float {:.4}; calibration-set agreement {:.4} %",
        agree.pixels,
        100.0 * agree.rate(),
        agree.mean_conf_diff(),
        agree.abs_conf_max,
        acc_i,
        acc_f,
        100.0 * out.report.argmax_agreement
    );
    assert!(agree.rate() >= 0.99, "agreement {}", agree.rate());
    assert!(
        agree.mean_conf_diff() < 0.02,
        "mean confidence difference {}",
        agree.mean_conf_diff()
    );
    assert!(
        acc_i >= acc_f - 0.01,
        "int8 accuracy {acc_i} vs float {acc_f}"
    );
}

/// The cross-target golden `tests/golden/unet8_semantic.rgm` must be a faithful int8 version
/// of the committed ONNX. `REGOLITH_GOLDEN_BLESS=1` rewrites it from the quantizer (tract's
/// float ranges could differ in the last bits between CPUs, so it is not compared byte for
/// byte with a fresh quantization).
#[test]
fn golden_unet8_blob_is_a_quantization_of_the_committed_model() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/unet8_semantic.rgm");
    if std::env::var_os("REGOLITH_GOLDEN_BLESS").is_some() {
        std::fs::write(&path, quantize_committed_model().blob).unwrap();
    }
    let blob = std::fs::read(&path).unwrap();
    let (agree, _, _) = compare(&blob, &data("unet8_semantic.onnx"));
    assert!(agree.rate() >= 0.99, "agreement {}", agree.rate());
}
