//! The quantizer on real ONNX files: BatchNorm folding checked against tract (which runs
//! the BatchNorm nodes unfolded), refusal of unsupported graphs with the op and node named,
//! and the quantization formulas against their definitions.

use regolith_core::error::{BufferKind, Error};
use regolith_core::model::engine::{self, Input};
use regolith_core::model::{HeadInfo, HeadTask, ModelError, ModelView};
use regolith_quant::calibrate::RangeMethod;
use regolith_quant::float_run::FloatRunner;
use regolith_quant::heads::HeadSpec;
use regolith_quant::onnx_import::{self, FloatOp};
use regolith_quant::pipeline::{run, Job};
use regolith_quant::quantize::{activation_params, quantize_multiplier};
use std::path::{Path, PathBuf};
use tract_onnx::pb;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Writes `n` smooth, varied 32x32 RGB PNGs into a fresh directory.
fn synthetic_images(dir: &Path, n: usize) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    for i in 0..n {
        let mut px = Vec::with_capacity(32 * 32 * 3);
        for y in 0..32u32 {
            for x in 0..32u32 {
                let t = i as u32 * 37;
                px.push(((x * 8 + t) % 256) as u8);
                px.push(((y * 8 + 2 * t) % 256) as u8);
                px.push((((x ^ y) * 5 + 3 * t) % 256) as u8);
            }
        }
        let f = std::fs::File::create(dir.join(format!("{i:02}.png"))).unwrap();
        let mut e = png::Encoder::new(std::io::BufWriter::new(f), 32, 32);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.write_header().unwrap().write_image_data(&px).unwrap();
    }
}

#[test]
fn batch_norm_is_folded_and_the_int8_net_tracks_tract() {
    let net = onnx_import::load(&data("unet2_bn.onnx")).unwrap();
    let folded = net
        .layers
        .iter()
        .filter(|l| l.nodes.iter().any(|n| n.contains("BatchNormalization")))
        .count();
    assert_eq!(folded, 18, "every BatchNormalization folded into its conv");
    assert!(net.softmax);
    assert_eq!(net.layers.len(), 31);

    let dir = std::env::temp_dir().join(format!("regolith-quant-bn-{}", std::process::id()));
    synthetic_images(&dir, 6);
    for method in [RangeMethod::MinMax, RangeMethod::Percentile(99.9)] {
        let out = run(&Job {
            onnx: data("unet2_bn.onnx"),
            calib: dir.clone(),
            method,
            max_images: None,
            eval: None,
            heads: None,
        })
        .unwrap();
        let r = &out.report;
        assert!(r.engine_matches_trace);
        assert_eq!(r.calibration_images, 6);
        // Greedy by size is not always optimal (here 8192 B against a 7936 B bound).
        assert!(r.activation_len >= r.activation_lower_bound);
        assert!(
            r.activation_len * 4 <= r.activation_lower_bound * 5,
            "{} vs {}",
            r.activation_len,
            r.activation_lower_bound
        );
        assert_eq!(r.concat_copies, 0);
        // A wrong fold (scale or shift per channel) leaves the int8 tensor uncorrelated with
        // tract's: SQNR near 0 dB. int8 of a correct fold gives tens of dB at the first
        // layers and degrades slowly through the network.
        let sq: Vec<f64> = r.layers.iter().filter_map(|l| l.sqnr_db).collect();
        println!(
            "{method:?}: SQNR dB {sq:.1?}, agreement {:.4}",
            r.argmax_agreement
        );
        // Percentile clipping trades SQNR at the clipped tensors for resolution elsewhere.
        let floor = if method == RangeMethod::MinMax {
            30.0
        } else {
            10.0
        };
        assert!(sq.iter().all(|&s| s > floor), "{sq:?}");
        assert!(r.argmax_agreement >= 0.99);
        for l in &r.layers {
            if l.op == "maxpool2x2" || l.op == "concat" {
                assert!(l.input_scales.iter().all(|&s| s == l.output_scale));
                assert!(l
                    .input_zero_points
                    .iter()
                    .all(|&z| z == l.output_zero_point));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn node(
    op: &str,
    name: &str,
    inputs: &[&str],
    outputs: &[&str],
    attrs: Vec<pb::AttributeProto>,
) -> pb::NodeProto {
    pb::NodeProto {
        op_type: op.into(),
        name: name.into(),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: outputs.iter().map(|s| s.to_string()).collect(),
        attribute: attrs,
        ..Default::default()
    }
}

fn ints(name: &str, v: &[i64]) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn tensor_input(name: &str) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{dimension::Value, Dimension};
    let dim = |v: i64| Dimension {
        value: Some(Value::DimValue(v)),
        ..Default::default()
    };
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: 1,
                shape: Some(pb::TensorShapeProto {
                    dim: vec![dim(1), dim(3), dim(8), dim(8)],
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn weights(name: &str, dims: &[i64]) -> pb::TensorProto {
    let n: i64 = dims.iter().product();
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: 1,
        float_data: (0..n).map(|i| (i % 7) as f32 * 0.1 - 0.3).collect(),
        ..Default::default()
    }
}

fn model(nodes: Vec<pb::NodeProto>, inits: Vec<pb::TensorProto>, output: &str) -> pb::ModelProto {
    pb::ModelProto {
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        graph: Some(pb::GraphProto {
            node: nodes,
            initializer: inits,
            input: vec![tensor_input("x")],
            output: vec![pb::ValueInfoProto {
                name: output.into(),
                ..Default::default()
            }],
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn conv3(name: &str, x: &str, y: &str, strides: &[i64]) -> pb::NodeProto {
    node(
        "Conv",
        name,
        &[x, "w"],
        &[y],
        vec![
            ints("kernel_shape", &[3, 3]),
            ints("pads", &[1, 1, 1, 1]),
            ints("strides", strides),
        ],
    )
}

#[test]
fn a_well_formed_tiny_graph_imports() {
    let m = model(
        vec![conv3("c0", "x", "y", &[1, 1])],
        vec![weights("w", &[4, 3, 3, 3])],
        "y",
    );
    let net = onnx_import::from_proto(&m).unwrap();
    assert_eq!(net.layers.len(), 1);
    match &net.layers[0].op {
        FloatOp::Conv {
            k,
            cout,
            cin,
            weights,
            relu,
            ..
        } => {
            assert_eq!((*k, *cout, *cin, *relu), (3, 4, 3, false));
            // OIHW (o=1, i=2, ky=0, kx=1) -> OHWI (o=1, ky=0, kx=1, i=2).
            let oihw = |o: usize, i: usize, ky: usize, kx: usize| ((o * 3 + i) * 3 + ky) * 3 + kx;
            let ohwi = |o: usize, ky: usize, kx: usize, i: usize| ((o * 3 + ky) * 3 + kx) * 3 + i;
            let src = oihw(1, 2, 0, 1);
            assert_eq!(weights[ohwi(1, 0, 1, 2)], (src % 7) as f32 * 0.1 - 0.3);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn unsupported_ops_and_forms_are_refused_by_name() {
    let w = || vec![weights("w", &[4, 3, 3, 3])];
    let cases: Vec<(pb::ModelProto, &[&str])> = vec![
        (
            model(
                vec![
                    conv3("c0", "x", "y", &[1, 1]),
                    node("Sigmoid", "act_7", &["y"], &["z"], vec![]),
                ],
                w(),
                "z",
            ),
            &["Sigmoid", "act_7"],
        ),
        (
            model(vec![conv3("down_2", "x", "y", &[2, 2])], w(), "y"),
            &["down_2", "stride 1"],
        ),
        (
            model(
                vec![
                    node(
                        "MaxPool",
                        "p0",
                        &["x"],
                        &["p"],
                        vec![ints("kernel_shape", &[2, 2]), ints("strides", &[2, 2])],
                    ),
                    node("Relu", "r_after_pool", &["p"], &["r"], vec![]),
                ],
                vec![],
                "r",
            ),
            &["r_after_pool", "Relu"],
        ),
        (
            model(
                vec![node(
                    "MaxPool",
                    "p3",
                    &["x"],
                    &["p"],
                    vec![ints("kernel_shape", &[3, 3]), ints("strides", &[2, 2])],
                )],
                vec![],
                "p",
            ),
            &["p3", "kernel 2"],
        ),
        (
            model(
                vec![node(
                    "Conv",
                    "c_dyn",
                    &["x", "w_not_init"],
                    &["y"],
                    vec![ints("kernel_shape", &[3, 3])],
                )],
                vec![],
                "y",
            ),
            &["c_dyn", "initializer"],
        ),
    ];
    for (m, words) in cases {
        let e = onnx_import::from_proto(&m).unwrap_err();
        for w in words {
            assert!(e.contains(w), "error {e:?} should name {w:?}");
        }
    }
}

#[test]
fn quantize_multiplier_meets_its_definition() {
    // M = q 2^(shift - 31), q in [2^30, 2^31): the representation is exact to half a unit
    // of q's last place.
    let mut x = 0x1234_5678_9abc_def0u64;
    for i in 0..200_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let e = (x % 60) as i32 - 40; // 2^-40 .. 2^19
        let f = 0.5 + (x >> 11) as f64 / (1u64 << 53) as f64 * 0.5;
        let m = if i == 0 {
            1.0 - 1e-12
        } else {
            f * 2f64.powi(e)
        };
        let (q, s) = quantize_multiplier(m).unwrap();
        if q == 0 {
            assert!(m < 2f64.powi(-31), "{m} became 0");
            continue;
        }
        assert!((1 << 30..=i32::MAX).contains(&q), "{m}: q {q}");
        let back = q as f64 * 2f64.powi(s - 31);
        assert!(
            (back - m).abs() <= 2f64.powi(s - 32) * 1.0000001,
            "{m}: {q} {s}"
        );
    }
    assert_eq!(quantize_multiplier(0.0).unwrap(), (0, 0));
    assert!(quantize_multiplier(f64::NAN).is_err());
    assert!(quantize_multiplier(-1.0).is_err());
    assert!(quantize_multiplier(2f64.powi(40)).is_err());
}

#[test]
fn activation_parameters_represent_zero_and_cover_the_range() {
    for (lo, hi) in [
        (0.0f32, 1.0f32),
        (-1.0, 1.0),
        (-3.0, 0.5),
        (0.2, 7.0),
        (-5.0, -1.0),
        (0.0, 0.0),
    ] {
        let (s, zp) = activation_params(lo, hi);
        assert!((-128..=127).contains(&zp));
        // Real 0 is the integer zp exactly; the widened range fits in [-128, 127].
        let (lo, hi) = (lo.min(0.0) as f64, hi.max(0.0) as f64);
        assert!(s * (-128 - zp) as f64 <= lo + s, "{lo}..{hi}: {s} {zp}");
        assert!(s * (127 - zp) as f64 >= hi - s, "{lo}..{hi}: {s} {zp}");
    }
    // A ReLU output range [0, x] has zp -128 (0 is the lowest value).
    assert_eq!(activation_params(0.0, 4.0).1, -128);
}

/// A weight initializer with `dims` and no values (crafted: the dims are all that count).
fn crafted_weights(name: &str, dims: &[i64]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: 1,
        ..Default::default()
    }
}

#[test]
fn crafted_dims_give_an_error_not_a_panic() {
    let conv1 = |w: &str| {
        node(
            "Conv",
            "c_big",
            &["x", w],
            &["y"],
            vec![ints("kernel_shape", &[1, 1]), ints("pads", &[0, 0, 0, 0])],
        )
    };
    let big = 1i64 << 32;
    let cases: Vec<(Vec<i64>, &[&str])> = vec![
        // 2^32 * 2^32 wraps to 0 in u64: zero values would "match" without checked_mul.
        (vec![big, big, 1, 1], &["w", "more than"]),
        (vec![big, big, big, big], &["w", "more than"]),
        (vec![i64::MAX, 2, 1, 1], &["w", "more than"]),
        (vec![-1, 3, 1, 1], &["w", "dim -1"]),
        // Zero output channels: no values, and a layer the blob could not hold.
        (vec![0, 3, 1, 1], &["c_big", "output channels 0"]),
        (vec![0, big, 1, 1], &["c_big", "output channels 0"]),
    ];
    for (dims, words) in cases {
        let m = model(vec![conv1("w")], vec![crafted_weights("w", &dims)], "y");
        let r = std::panic::catch_unwind(|| onnx_import::from_proto(&m));
        let e = r
            .unwrap_or_else(|_| panic!("dims {dims:?} panicked"))
            .expect_err("crafted dims accepted");
        for w in words {
            assert!(
                e.contains(w),
                "dims {dims:?}: error {e:?} should name {w:?}"
            );
        }
    }
    // More channels than the blob's u16 fields hold, with every value present.
    let m = model(
        vec![conv1("w")],
        vec![weights("w", &[70_000, 3, 1, 1])],
        "y",
    );
    let e = onnx_import::from_proto(&m).unwrap_err();
    assert!(e.contains("output channels 70000"), "{e}");
}

/// Runs the `regolith-quant` binary; returns the exit code and stderr.
fn quant_cli(args: &[&std::ffi::OsStr]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_regolith-quant"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `regolith-quant --onnx ONNX --calib CALIB --out OUT`; returns the exit code and stderr.
fn quant_cli_onnx_calib_out(onnx: &Path, calib: &Path, out: &Path) -> (i32, String) {
    quant_cli(&[
        "--onnx".as_ref(),
        onnx.as_os_str(),
        "--calib".as_ref(),
        calib.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ])
}

#[test]
fn cli_refuses_an_out_that_overwrites_an_input_or_another_output() {
    let dir = std::env::temp_dir().join(format!("rq-cli-out-{}", std::process::id()));
    let (calib, eval) = (dir.join("calib"), dir.join("eval"));
    std::fs::create_dir_all(&calib).unwrap();
    std::fs::create_dir_all(&eval).unwrap();
    let onnx = dir.join("model.onnx");
    std::fs::write(&onnx, b"not checked before the outputs").unwrap();
    std::fs::write(calib.join("a.png"), b"png").unwrap();
    std::fs::write(eval.join("b.png"), b"png").unwrap();
    let cases: Vec<(PathBuf, &str)> = vec![
        (onnx.clone(), "--onnx"),
        (calib.join("a.png"), "--calib"),
        (calib.join("new.rgm"), "--calib"),
        (eval.join("b.png"), "--eval"),
        (dir.join("m.report.json"), "JSON report"),
        (dir.join("m.report.txt"), "text report"),
    ];
    for (out, word) in cases {
        let (code, err) = quant_cli(&[
            "--onnx".as_ref(),
            onnx.as_os_str(),
            "--calib".as_ref(),
            calib.as_os_str(),
            "--eval".as_ref(),
            eval.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert_eq!(code, 1, "--out {}: {err}", out.display());
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(err.contains(word), "--out {}: {err}", out.display());
    }
    // Nothing was touched.
    assert_eq!(
        std::fs::read(&onnx).unwrap(),
        b"not checked before the outputs"
    );
    assert_eq!(std::fs::read(calib.join("a.png")).unwrap(), b"png");
    assert!(!dir.join("m.report.json").exists());
    // A fine --out gets past the check and fails on the model itself, also in one line.
    let (code, err) = quant_cli_onnx_calib_out(&onnx, &calib, &dir.join("m.rgm"));
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("model.onnx"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_writes_the_blob_and_text_report_before_the_json_report_that_lists_them() {
    let dir = std::env::temp_dir().join(format!("rq-cli-write-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let calib = dir.join("calib");
    synthetic_images(&calib, 3);
    // A stale report from an earlier run: it must not survive beside the new blob.
    std::fs::write(dir.join("m.report.json"), b"stale").unwrap();
    let onnx = data("unet2_bn.onnx");
    let (code, err) = quant_cli_onnx_calib_out(&onnx, &calib, &dir.join("m.rgm"));
    assert_eq!(code, 0, "{err}");
    let blob = std::fs::read(dir.join("m.rgm")).unwrap();
    regolith_core::model::blob::ModelView::new_checked(&blob).expect("the written blob loads");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("m.report.json")).unwrap()).unwrap();
    let files = report["files"]
        .as_array()
        .expect("the JSON report lists its files");
    let listed: Vec<&str> = files.iter().map(|f| f["path"].as_str().unwrap()).collect();
    assert_eq!(listed, ["m.rgm", "m.report.txt"]);
    for f in files {
        let bytes = std::fs::read(dir.join(f["path"].as_str().unwrap())).unwrap();
        assert_eq!(f["bytes"].as_u64(), Some(bytes.len() as u64));
        let crc = format!("0x{:08x}", regolith_core::crc32::crc32(&bytes));
        assert_eq!(f["crc32"].as_str(), Some(crc.as_str()));
    }
    let leftovers: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(regolith_io::atomic::TEMP_PREFIX))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The two-head test network, made by (see training/export_random.py):
/// `python3 training/export_random.py --features 2 --seed 3 --heads semantic:4,roughness:4
///  --out model-quant/tests/data/unet2_multitask.onnx`
const MULTITASK: &str = "unet2_multitask.onnx";

fn head(task: HeadTask, first_channel: usize, classes: usize) -> HeadInfo {
    HeadInfo {
        task,
        first_channel,
        classes,
    }
}

#[test]
fn a_multitask_onnx_becomes_a_two_head_blob_and_each_head_tracks_tract_on_its_window() {
    let net = onnx_import::load(&data(MULTITASK)).unwrap();
    assert!(!net.softmax, "the multitask export has no Softmax");
    let spec = |task, classes| HeadSpec { task, classes };
    assert_eq!(
        net.heads,
        [spec(HeadTask::Semantic, 4), spec(HeadTask::Roughness, 4)]
    );

    let dir = std::env::temp_dir().join(format!("regolith-quant-mt-{}", std::process::id()));
    synthetic_images(&dir, 4);
    let out = run(&Job {
        onnx: data(MULTITASK),
        calib: dir.clone(),
        method: RangeMethod::MinMax,
        max_images: None,
        eval: Some(dir.clone()),
        heads: None,
    })
    .unwrap();
    let view = ModelView::new_checked(&out.blob).unwrap();
    assert_eq!(view.head_count(), 2);
    assert_eq!(view.head(0), Some(head(HeadTask::Semantic, 0, 4)));
    assert_eq!(view.head(1), Some(head(HeadTask::Roughness, 4, 4)));
    assert_eq!(view.head(2), None);
    let r = &out.report;
    assert!(r.engine_matches_trace);
    let tasks: Vec<&str> = r.heads.iter().map(|h| h.task.as_str()).collect();
    assert_eq!(tasks, ["semantic", "roughness"]);
    let e = r.eval.as_ref().unwrap();
    assert_eq!(e.heads.len(), 2);
    println!(
        "per head agreement {:?}",
        r.heads
            .iter()
            .map(|h| (h.task.clone(), h.argmax_agreement))
            .collect::<Vec<_>>()
    );
    assert!(r.heads.iter().all(|h| h.argmax_agreement >= 0.95));
    let table = regolith_quant::pipeline::table(r);
    assert!(
        table.contains("head semantic (channels 0..4)")
            && table.contains("head roughness (channels 4..8)"),
        "{table}"
    );

    // Independently of the report: each head's int8 classes against tract's argmax of the
    // float logits over that head's channels only.
    let logits = net.layers.last().unwrap().output.clone();
    let float = FloatRunner::new(&data(MULTITASK), 32, 32, 3, &[logits]).unwrap();
    let mut arena = vec![0i8; view.arena_len()];
    let (mut classes, mut conf) = (vec![0u8; 2 * 32 * 32], vec![0u16; 2 * 32 * 32]);
    let (mut same, mut total, mut seen) = ([0usize; 2], 0usize, [[false; 4]; 2]);
    for i in 0..4 {
        let (rgb, _, _) =
            regolith_quant::pipeline::read_rgb_png(&dir.join(format!("{i:02}.png"))).unwrap();
        engine::run(&view, Input::Rgb(&rgb), &mut arena, &mut classes, &mut conf).unwrap();
        let f = float.run(&rgb).unwrap();
        for (p, px) in f[0].0.chunks_exact(8).enumerate() {
            total += 1;
            for h in 0..2 {
                let w = &px[4 * h..4 * h + 4];
                let best = (0..4).fold(0, |b, c| if w[c] > w[b] { c } else { b });
                let c = classes[h * 1024 + p];
                assert!(c < 4, "head {h} class {c} outside its 4 classes");
                seen[h][c as usize] = true;
                same[h] += (c as usize == best) as usize;
            }
        }
    }
    for h in 0..2 {
        let rate = same[h] as f64 / total as f64;
        assert!(rate >= 0.95, "head {h}: {rate}");
        assert!(
            seen[h].iter().filter(|&&s| s).count() >= 2,
            "head {h} gives one class everywhere"
        );
    }
    // The buffers must hold both heads.
    let short = engine::run(
        &view,
        Input::Rgb(&vec![0u8; 32 * 32 * 3]),
        &mut arena,
        &mut classes[..1024],
        &mut conf,
    );
    assert!(
        matches!(
            short,
            Err(ModelError::Run(Error::BufferLength {
                buffer: BufferKind::Classes,
                expected: 2048,
                actual: 1024
            }))
        ),
        "{short:?}"
    );

    // --heads overrides the metadata: one semantic head over all 8 channels.
    let one = run(&Job {
        onnx: data(MULTITASK),
        calib: dir.clone(),
        method: RangeMethod::MinMax,
        max_images: Some(1),
        eval: None,
        heads: Some(vec![spec(HeadTask::Semantic, 8)]),
    })
    .unwrap();
    let v = ModelView::new_checked(&one.blob).unwrap();
    assert_eq!(v.head_count(), 1);
    assert_eq!(v.head(0), Some(head(HeadTask::Semantic, 0, 8)));
    // Counts that do not sum to the output's channels are refused.
    let bad = run(&Job {
        onnx: data(MULTITASK),
        calib: dir.clone(),
        method: RangeMethod::MinMax,
        max_images: Some(1),
        eval: None,
        heads: Some(vec![spec(HeadTask::Semantic, 4)]),
    })
    .unwrap_err();
    assert!(
        bad.contains("declare 4 channels") && bad.contains("has 8"),
        "{bad}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_model_without_the_heads_key_keeps_one_unspecified_head() {
    let net = onnx_import::load(&data("unet2_bn.onnx")).unwrap();
    assert!(net.heads.is_empty());
    let dir = std::env::temp_dir().join(format!("regolith-quant-1h-{}", std::process::id()));
    synthetic_images(&dir, 6);
    let out = run(&Job {
        onnx: data("unet2_bn.onnx"),
        calib: dir.clone(),
        method: RangeMethod::MinMax,
        max_images: None,
        eval: None,
        heads: None,
    })
    .unwrap();
    let v = ModelView::new_checked(&out.blob).unwrap();
    assert_eq!(v.head_count(), 1);
    assert_eq!(v.head(0), Some(head(HeadTask::Unspecified, 0, 4)));
    assert_eq!(out.report.heads.len(), 1);
    assert_eq!(out.report.heads[0].task, "unspecified");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_heads_key_or_option_is_refused_naming_the_entry() {
    use tract_onnx::prelude::Framework;
    let bytes = std::fs::read(data(MULTITASK)).unwrap();
    let mut proto = tract_onnx::onnx()
        .proto_model_for_read(&mut bytes.as_slice())
        .unwrap();
    for (value, want) in [
        ("semantic:4,depth:4", "unknown task 'depth'"),
        ("semantic:4,semantic:4", "given twice"),
        ("semantic", "not task:channels"),
    ] {
        proto.metadata_props = vec![pb::StringStringEntryProto {
            key: "regolith.heads".into(),
            value: value.into(),
        }];
        let e = onnx_import::from_proto(&proto).unwrap_err();
        assert!(e.contains("regolith.heads") && e.contains(want), "{e}");
    }
    let dir = std::env::temp_dir().join(format!("rq-cli-heads-{}", std::process::id()));
    let calib = dir.join("calib");
    synthetic_images(&calib, 1);
    let (code, err) = quant_cli(&[
        "--onnx".as_ref(),
        data(MULTITASK).as_os_str(),
        "--calib".as_ref(),
        calib.as_os_str(),
        "--out".as_ref(),
        dir.join("m.rgm").as_os_str(),
        "--heads".as_ref(),
        "semantic:4,elevation:4".as_ref(),
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--heads") && err.contains("'elevation'"),
        "{err}"
    );
    assert!(!dir.join("m.rgm").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
