//! `regolith eval` end to end on a small rendered dataset (6 frames of 64x64, 3 scenes) with
//! the committed UNet-8 quantized here for 64x64 frames.
//!
//! The metrics in `metrics.json` are checked against a confusion matrix this test builds
//! itself from the per-frame predictions (`--save-predictions`) and the label PNGs, and the
//! appearance-cost error against costs computed here in `f64` from the saved classes and
//! confidences. The semantic network is also run as the "roughness" model (4 classes as
//! well): its metrics on that task are poor, but it exercises two models and `c_A`.
//! Errors are one line, exit code 1, and create nothing at `--out`.

mod common;

use regolith_quant::calibrate::RangeMethod;
use regolith_quant::pipeline::{run, Job};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const SIDE: usize = 64;
const TABLE_SEM: [f64; 4] = [0.8, 0.7, 0.5, 0.0];
const TABLE_ROUGH: [f64; 4] = [0.85, 0.6, 0.4, 0.1];

fn regolith() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn onnx() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../verify/data/unet8_semantic.onnx")
}

/// The dataset and a 64x64 blob of the committed model (calibrated on the set's train frames).
fn fixture() -> &'static (PathBuf, PathBuf) {
    static F: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    F.get_or_init(|| {
        let data = scratch("data");
        let out = regolith()
            .args([
                "dataset",
                "--count",
                "6",
                "--size",
                "128",
                "--working",
                "64",
            ])
            .args(["--frames-per-scene", "2", "--quiet", "--out"])
            .arg(&data)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        let calib = scratch("calib");
        std::fs::create_dir_all(&calib).unwrap();
        let splits = json(&data.join("splits.json"));
        for id in splits["train"].as_array().unwrap() {
            let n = format!("{:04}.png", id.as_u64().unwrap());
            std::fs::copy(data.join("rgb").join(&n), calib.join(&n)).unwrap();
        }
        (data, quantize(onnx(), calib, "blob"))
    })
}

/// Quantizes `onnx` (min/max over the PNGs in `calib`) into the scratch blob `name.rgm`.
fn quantize(onnx: PathBuf, calib: PathBuf, name: &str) -> PathBuf {
    let q = run(&Job {
        onnx,
        calib,
        method: RangeMethod::MinMax,
        max_images: None,
        eval: None,
        heads: None,
    })
    .unwrap();
    let blob = scratch(name).with_extension("rgm");
    std::fs::write(&blob, &q.blob).unwrap();
    blob
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn read_png(p: &Path) -> (png::ColorType, png::BitDepth, Vec<u8>) {
    let mut dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0u8; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (SIDE as u32, SIDE as u32));
    buf.truncate(info.buffer_size());
    (info.color_type, info.bit_depth, buf)
}

fn gray8(p: &Path) -> Vec<u8> {
    let (c, d, b) = read_png(p);
    assert_eq!((c, d), (png::ColorType::Grayscale, png::BitDepth::Eight));
    b
}

fn gray16(p: &Path) -> Vec<u16> {
    let (c, d, b) = read_png(p);
    assert_eq!((c, d), (png::ColorType::Grayscale, png::BitDepth::Sixteen));
    b.chunks_exact(2)
        .map(|x| u16::from_be_bytes([x[0], x[1]]))
        .collect()
}

/// `regolith eval` on the fixture with both tasks, plus `extra`.
fn eval(out: &Path, extra: &[&str]) -> Output {
    let (data, blob) = fixture();
    regolith()
        .arg("eval")
        .arg("--data")
        .arg(data)
        .args(["--quiet", "--out"])
        .arg(out)
        .arg("--model")
        .arg(blob)
        .arg("--onnx")
        .arg(onnx())
        .args(["--task", "semantic"])
        .arg("--model")
        .arg(blob)
        .arg("--onnx")
        .arg(onnx())
        .args(["--task", "roughness"])
        .args(extra)
        .output()
        .unwrap()
}

/// Confusion (rows truth) from label and prediction maps, labels >= 4 skipped.
fn confusion(pairs: &[(Vec<u8>, Vec<u8>)]) -> [[u64; 4]; 4] {
    let mut m = [[0u64; 4]; 4];
    for (truth, pred) in pairs {
        for (&t, &p) in truth.iter().zip(pred) {
            if t < 4 {
                m[t as usize][p as usize] += 1;
            }
        }
    }
    m
}

fn close(v: &Value, want: f64) -> bool {
    v.as_f64().is_some_and(|x| (x - want).abs() < 1e-12)
}

/// Checks `metrics.json` (`m`) of a run with `--split all --save-predictions` and both tasks
/// against a confusion matrix and `f64` costs computed here from the saved int8 classes and
/// confidences and the label PNGs.
fn check_against_predictions(out: &Path, m: &Value, agreement_floor: Option<f64>) {
    let (data, _) = fixture();
    let names = ["0000", "0001", "0002", "0003", "0004", "0005"];
    let (mut ca_sum, mut ca_n) = (0.0f64, 0u64);
    let mut sem_costs: Vec<Vec<Option<(f64, f64)>>> = Vec::new();
    for (task, table, names_of) in [
        (
            "semantic",
            TABLE_SEM,
            ["soil", "bedrock", "sand", "big_rock"],
        ),
        ("roughness", TABLE_ROUGH, ["LV0", "LV1", "LV2", "LV3"]),
    ] {
        let mut pairs = Vec::new();
        let (mut err, mut n) = (0.0f64, 0u64);
        for (fi, name) in names.iter().enumerate() {
            let labels = gray8(&data.join(task).join(format!("{name}.png")));
            let pred = gray8(&out.join(format!("predictions/{task}_{name}.png")));
            let conf = gray16(&out.join(format!("predictions/{task}_{name}_confidence.png")));
            assert!(pred.iter().all(|&c| c < 4));
            assert!(conf.iter().all(|&c| c <= 32768));
            // (predicted cost, truth cost) per pixel, None where unlabelled.
            let costs: Vec<Option<(f64, f64)>> = labels
                .iter()
                .zip(&pred)
                .zip(&conf)
                .map(|((&l, &p), &c)| {
                    (l < 4).then(|| {
                        let r = (table[p as usize] * 32768.0).round() / 32768.0;
                        let rt = (table[l as usize] * 32768.0).round() / 32768.0;
                        (1.0 - r * c as f64 / 32768.0, 1.0 - rt)
                    })
                })
                .collect();
            for (a, b) in costs.iter().flatten() {
                err += (a - b).abs();
                n += 1;
            }
            if task == "semantic" {
                sem_costs.push(costs);
            } else {
                // c_A = 0.5 c_sem + 0.5 c_rough where both are labelled.
                for (s, r) in sem_costs[fi].iter().zip(&costs) {
                    if let (Some(s), Some(r)) = (s, r) {
                        ca_sum += (0.5 * (s.0 + r.0) - 0.5 * (s.1 + r.1)).abs();
                        ca_n += 1;
                    }
                }
            }
            pairs.push((labels, pred));
        }
        let c = confusion(&pairs);
        let got = &m["int8"][task];
        assert_eq!(
            got["confusion"],
            serde_json::to_value(c.map(|r| r.to_vec()).to_vec()).unwrap(),
            "{task}"
        );
        let total: u64 = c.iter().flatten().sum();
        let right: u64 = (0..4).map(|k| c[k][k]).sum();
        assert!(close(&got["pixel_accuracy"], right as f64 / total as f64));
        let mut ious = Vec::new();
        for k in 0..4 {
            let row: u64 = c[k].iter().sum();
            let col: u64 = (0..4).map(|t| c[t][k]).sum();
            let union = row + col - c[k][k];
            let v = &got["iou"][names_of[k]];
            if union == 0 {
                assert!(v.is_null(), "{task} {k}");
            } else {
                let iou = c[k][k] as f64 / union as f64;
                assert!(close(v, iou), "{task} class {k}: {v} vs {iou}");
                ious.push(iou);
            }
        }
        let miou = ious.iter().sum::<f64>() / ious.len() as f64;
        assert!(
            close(&got["miou"], miou),
            "{task}: {} vs {miou}",
            got["miou"]
        );
        // The costs here are reals; the core rounds each to Q15 (half an LSB).
        let mad = m["appearance_cost_mad"]["int8"][task].as_f64().unwrap();
        assert!(
            (mad - err / n as f64).abs() <= 0.5 / 32768.0,
            "{task}: {mad} vs {}",
            err / n as f64
        );
        // The float model is a different implementation of the same network: close to int8
        // (for a trained network; a random one has small margins).
        if let Some(floor) = agreement_floor {
            let agree = m["argmax_agreement_int8_vs_float"][task].as_f64().unwrap();
            assert!(agree >= floor, "{task}: agreement {agree}");
            let fm = m["float"][task]["pixel_accuracy"].as_f64().unwrap();
            assert!(
                (fm - right as f64 / total as f64).abs() < 0.03,
                "{task}: float {fm}"
            );
        }
    }
    let ca = m["appearance_cost_mad"]["int8"]["c_A"].as_f64().unwrap();
    // Three roundings (two costs, the fusion): within 1.5 LSB.
    assert!(
        (ca - ca_sum / ca_n as f64).abs() <= 1.5 / 32768.0,
        "{ca} vs {}",
        ca_sum / ca_n as f64
    );
}

#[test]
fn metrics_equal_those_computed_from_the_saved_predictions() {
    let out = scratch("all");
    let o = eval(&out, &["--split", "all", "--save-predictions"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["frames"], 6);
    assert_eq!(m["split"], "all");
    check_against_predictions(&out, &m, Some(0.95));
    // Pictures and the manifest.
    for f in ["confusion_semantic.png", "confusion_roughness.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(out.join("overlays/0000_semantic.png").is_file());
    assert!(out.join("overlays/0002_cost.png").is_file());
    assert!(!out.join("overlays/0003_cost.png").exists());
    let listed = regolith_io::out_dir::verify_manifest(&out, &m).unwrap();
    let on_disk = common::tree(&out).len();
    assert_eq!(listed + 1, on_disk, "metrics.json lists every other file");
    for model in m["models"].as_array().unwrap() {
        assert_eq!(model["onnx"]["sha256"].as_str().unwrap().len(), 64);
    }
}

/// A two-head blob (semantic channels 0-3, roughness 4-7; tasks from the ONNX's
/// `regolith.heads`) evaluated as one --model without --task: both tasks are reported, each
/// from its own window.
#[test]
fn a_two_head_model_reports_both_tasks() {
    let (data, _) = fixture();
    let onnx = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../model-quant/tests/data/unet2_multitask.onnx");
    let calib = scratch("calib-mt");
    std::fs::create_dir_all(&calib).unwrap();
    std::fs::copy(data.join("rgb/0000.png"), calib.join("0000.png")).unwrap();
    let blob = quantize(onnx.clone(), calib, "blob-mt");
    let out = scratch("two-head");
    let o = regolith()
        .arg("eval")
        .arg("--data")
        .arg(data)
        .args(["--quiet", "--split", "all", "--save-predictions", "--out"])
        .arg(&out)
        .arg("--model")
        .arg(&blob)
        .arg("--onnx")
        .arg(&onnx)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m = json(&out.join("metrics.json"));
    let heads = &m["models"][0]["heads"];
    assert_eq!(heads[0]["task"], "semantic");
    assert_eq!(heads[1]["task"], "roughness");
    assert_eq!(heads[1]["first_channel"], 4);
    check_against_predictions(&out, &m, None);
    // The two heads are different windows: their class maps differ somewhere.
    let a = gray8(&out.join("predictions/semantic_0000.png"));
    let b = gray8(&out.join("predictions/roughness_0000.png"));
    assert_ne!(a, b);
    // A stated task that --task contradicts is refused.
    let o = regolith()
        .arg("eval")
        .arg("--data")
        .arg(data)
        .args(["--quiet", "--out"])
        .arg(scratch("two-head-task"))
        .arg("--model")
        .arg(&blob)
        .arg("--onnx")
        .arg(&onnx)
        .args(["--task", "semantic"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("2 heads"), "{}", stderr(&o));
}

#[test]
fn the_default_split_is_test_and_frames_without_labels_are_skipped() {
    let (data, blob) = fixture();
    // A copy of the set without one test frame's semantic labels.
    let copy = scratch("copy");
    for sub in ["rgb", "semantic", "roughness"] {
        std::fs::create_dir_all(copy.join(sub)).unwrap();
        for e in std::fs::read_dir(data.join(sub)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, copy.join(sub).join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::copy(data.join("splits.json"), copy.join("splits.json")).unwrap();
    let test: Vec<u64> = json(&data.join("splits.json"))["test"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert!(!test.is_empty());
    std::fs::remove_file(copy.join(format!("semantic/{:04}.png", test[0]))).unwrap();
    let out = scratch("test-split");
    let o = regolith()
        .arg("eval")
        .arg("--data")
        .arg(&copy)
        .args(["--quiet", "--out"])
        .arg(&out)
        .arg("--model")
        .arg(blob)
        .arg("--onnx")
        .arg(onnx())
        .args(["--task", "semantic", "--overlays", "0"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["split"], "test");
    assert_eq!(m["frames"], test.len());
    assert_eq!(m["frames_per_task"]["semantic"]["skipped_no_label_file"], 1);
    assert_eq!(
        m["frames_per_task"]["semantic"]["labelled"],
        test.len() as u64 - 1
    );
    let labelled: u64 = test[1..]
        .iter()
        .map(|i| {
            gray8(&data.join(format!("semantic/{i:04}.png")))
                .iter()
                .filter(|&&l| l < 4)
                .count() as u64
        })
        .sum();
    assert_eq!(m["int8"]["semantic"]["labelled_pixels"], labelled);
    assert!(m["int8"].get("roughness").is_none());
    assert!(!out.join("overlays").exists());
}

fn refused(args: &[std::ffi::OsString], out: &Path, says: &str) {
    let o = regolith().args(args).output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_eq!(e.lines().count(), 1, "one line: {e}");
    assert!(e.starts_with("error: "), "{e}");
    assert!(e.contains(says), "{e} should say {says}");
    assert!(!out.exists(), "{} created", out.display());
}

#[test]
fn bad_inputs_are_one_clear_line() {
    let (data, blob) = fixture();
    let out = scratch("refused");
    let o = onnx();
    let base = |d: &Path, b: &Path| -> Vec<std::ffi::OsString> {
        vec![
            "eval".into(),
            "--data".into(),
            d.into(),
            "--out".into(),
            out.clone().into(),
            "--model".into(),
            b.into(),
            "--onnx".into(),
            o.clone().into(),
            "--task".into(),
            "semantic".into(),
            "--quiet".into(),
        ]
    };
    // No rgb/ folder.
    let empty = scratch("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(&base(&empty, blob), &out, "no rgb/ folder");
    // The committed blob takes 256x256 frames.
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/unet8_semantic.rgm");
    refused(
        &base(data, &golden),
        &out,
        "the model takes 256x256x3 input",
    );
    // A label of the wrong size.
    let bad = scratch("badlabel");
    for sub in ["rgb", "semantic"] {
        std::fs::create_dir_all(bad.join(sub)).unwrap();
    }
    std::fs::copy(data.join("rgb/0000.png"), bad.join("rgb/0000.png")).unwrap();
    regolith_io::png_io::write_gray8_png(&bad.join("semantic/0000.png"), 32, 32, &[0; 1024])
        .unwrap();
    refused(&base(&bad, blob), &out, "label image is 32x32");
    // Counts of --model, --onnx and --task must agree.
    let mut v = base(data, blob);
    v.truncate(v.len() - 3);
    v.push("--quiet".into());
    refused(&v, &out, "--task");
    // No split of that name.
    let mut v = base(data, blob);
    v.extend(["--split".into(), "everything".into()]);
    refused(&v, &out, "--split");
    // A --split in a folder without splits.json.
    let mut v = base(&bad, blob);
    v.extend(["--split".into(), "test".into()]);
    refused(&v, &out, "splits.json does not exist");
    // A corrupt blob.
    let junk = scratch("junk").with_extension("rgm");
    std::fs::write(&junk, b"not a model").unwrap();
    refused(&base(data, &junk), &out, "junk");
}

#[test]
fn a_folder_with_foreign_files_is_refused_without_force() {
    let out = scratch("foreign");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let o = eval(&out, &["--overlays", "0"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("notes.txt"));
    assert!(!out.join("metrics.json").exists());
    let o = eval(&out, &["--overlays", "0", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
    assert!(out.join("metrics.json").is_file());
    // Still refused without --force while notes.txt is there; once it is gone, a rerun over
    // regolith eval's own outputs needs no --force.
    let o = eval(&out, &["--overlays", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let o = eval(&out, &["--overlays", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let costs = std::fs::read_dir(out.join("overlays"))
        .unwrap()
        .filter(|e| {
            let n = e.as_ref().unwrap().file_name();
            n.to_string_lossy().ends_with("_cost.png")
        })
        .count();
    assert_eq!(costs, 1, "--overlays 1: one frame's cost picture");
}

#[test]
fn without_model_flags_the_embedded_shipped_models_are_run() {
    // The shipped blob takes 256x256 frames: two of them, one scene.
    let data = scratch("data-256");
    let o = regolith()
        .args([
            "dataset",
            "--count",
            "2",
            "--size",
            "256",
            "--working",
            "256",
        ])
        .args(["--frames-per-scene", "2", "--quiet", "--out"])
        .arg(&data)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = scratch("embedded");
    let o = regolith()
        .args([
            "eval",
            "--split",
            "all",
            "--quiet",
            "--overlays",
            "0",
            "--data",
        ])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["frames"].as_u64(), Some(2));
    let models = m["models"].as_array().unwrap();
    assert_eq!(models.len(), regolith_models::DEFAULT.len());
    let manifest: Value = serde_json::from_str(regolith_models::MANIFEST).unwrap();
    for (got, shipped) in models.iter().zip(regolith_models::DEFAULT) {
        for (kind, ext) in [("blob", "rgm"), ("onnx", "onnx")] {
            let file = format!("{}.{ext}", shipped.name);
            assert_eq!(
                got[kind]["sha256"], manifest["files"][&file]["sha256"],
                "{file}: metrics.json names another file than the embedded one"
            );
        }
    }
    // Both tasks come from the shipped heads, with no --task.
    for task in ["semantic", "roughness"] {
        for kind in ["int8", "float"] {
            let acc = m[kind][task]["pixel_accuracy"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&acc), "{kind} {task}: {acc}");
        }
    }
}
