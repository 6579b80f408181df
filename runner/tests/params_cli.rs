//! `--params FILE.yaml` from the command line: `regolith bag --params` with changed weights
//! gives grids that differ from the defaults' and equal `regolith run`'s with the same
//! weights as flags (or as the same file) on the same frame; flags given on the command line
//! override the file.

use regolith_bag::{run_bag, BagOptions, FrameLayers, GridShape, PairedFrame};
use regolith_runner::frame_input::{export_frame, Frame};
use std::path::{Path, PathBuf};
use std::process::Command;

fn regolith() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-params-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    err
}

fn q15(path: &Path) -> Vec<u16> {
    let arr = regolith_io::npy::parse_npy(&std::fs::read(path).unwrap()).unwrap();
    arr.data
        .chunks_exact(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .collect()
}

const LAYERS: [&str; 5] = ["hybrid", "semantic", "roughness", "appearance", "geometry"];

/// `regolith bag IN --params F? --layers-dir` -> frame 0's five layers.
fn bag_layers(dir: &Path, bag: &Path, extra: &[&str]) -> Vec<Vec<u16>> {
    let layers = dir.join("layers");
    ok(regolith()
        .arg("bag")
        .arg(bag)
        .arg("--out")
        .arg(dir.join("grids.mcap"))
        .arg("--layers-dir")
        .arg(&layers)
        .args(extra));
    LAYERS
        .iter()
        .map(|l| q15(&layers.join(format!("0000_{l}_q15.npy"))))
        .collect()
}

/// `regolith run --rgb --depth --camera` on the exported frame -> its five grids.
fn run_layers(dir: &Path, frame: &Path, extra: &[&str]) -> Vec<Vec<u16>> {
    ok(regolith()
        .args(["run", "--repeat", "1", "--quiet", "--out"])
        .arg(dir)
        .arg("--rgb")
        .arg(frame.join("rgb.png"))
        .arg("--depth")
        .arg(frame.join("depth.png"))
        .arg("--camera")
        .arg(frame.join("camera.json"))
        .args(extra));
    LAYERS
        .iter()
        .map(|l| q15(&dir.join(format!("{l}_grid_q15.npy"))))
        .collect()
}

#[test]
fn bag_with_params_equals_run_with_the_same_weights_and_differs_from_the_defaults() {
    let root = scratch("cli");
    let bag = root.join("sim.mcap");
    ok(regolith()
        .args([
            "sim-bag",
            "--frames",
            "1",
            "--render-size",
            "256",
            "--working-size",
            "256",
            "--out",
        ])
        .arg(&bag));
    // The bag's frame 0 as the files `regolith run` reads (as the bag command sees it).
    let frame_dir = root.join("frame");
    let mut exported = 0;
    run_bag(
        &bag,
        &root.join("unused.mcap"),
        &BagOptions::default(),
        &mut |f: &PairedFrame| {
            let frame = Frame {
                width: f.camera.width,
                height: f.camera.height,
                rgb: f.rgb.clone(),
                depth: f.depth_mm.clone(),
                camera: f.camera.to_core().map_err(|e| e.to_string())?,
                truth: None,
                source: "bag frame".into(),
            };
            export_frame(&frame, &frame_dir)?;
            exported += 1;
            Ok(FrameLayers {
                grid: GridShape {
                    cells_x: 1,
                    cells_y: 1,
                    resolution_m: 0.1,
                },
                layers: Vec::new(),
                overlays: Vec::new(),
                world: None,
            })
        },
    )
    .unwrap();
    assert_eq!(exported, 1);

    let params = root.join("weights.yaml");
    std::fs::write(
        &params,
        "regolith_node:\n  ros__parameters:\n    weights:\n      semantic: 0.2\n      appearance: 0.85\n",
    )
    .unwrap();
    let p = params.to_str().unwrap();

    let default_bag = bag_layers(&scratch("bag-default"), &bag, &[]);
    let params_bag = bag_layers(&scratch("bag-params"), &bag, &["--params", p]);
    let flags_run = run_layers(
        &scratch("run-flags"),
        &frame_dir,
        &["--w-semantic", "0.2", "--w-appearance", "0.85"],
    );
    let file_run = run_layers(&scratch("run-file"), &frame_dir, &["--params", p]);
    let override_run = run_layers(
        &scratch("run-override"),
        &frame_dir,
        &[
            "--params",
            p,
            "--w-semantic",
            "0.7",
            "--w-appearance",
            "0.5",
        ],
    );
    let default_run = run_layers(&scratch("run-default"), &frame_dir, &[]);

    // The weights change c_A and c_H only; the head and geometry grids stay.
    for (i, name) in LAYERS.iter().enumerate() {
        let changed = matches!(*name, "hybrid" | "appearance");
        assert_eq!(
            default_bag[i] != params_bag[i],
            changed,
            "{name}: bag --params against the defaults"
        );
        assert!(
            params_bag[i].iter().any(|&q| q != 0xFFFF),
            "{name} has known cells"
        );
    }
    assert_eq!(
        params_bag, flags_run,
        "bag --params = run --w-semantic/--w-appearance"
    );
    assert_eq!(params_bag, file_run, "bag --params = run --params");
    assert_eq!(default_bag, default_run, "bag = run with the defaults");
    assert_eq!(
        override_run, default_run,
        "flags on the command line override the file"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn params_topics_apply_to_bag_and_flags_override_them() {
    let root = scratch("topics");
    let bag = root.join("sim.mcap");
    ok(regolith()
        .args([
            "sim-bag",
            "--frames",
            "1",
            "--render-size",
            "256",
            "--working-size",
            "256",
            "--out",
        ])
        .arg(&bag));
    let params = root.join("topics.yaml");
    std::fs::write(
        &params,
        "/**:\n  ros__parameters:\n    rgb_topic: /elsewhere/image\n",
    )
    .unwrap();
    let run = |extra: &[&str]| {
        regolith()
            .arg("bag")
            .arg(&bag)
            .arg("--out")
            .arg(root.join("out.mcap"))
            .arg("--params")
            .arg(&params)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/elsewhere/image"), "{err}");
    let o = run(&["--rgb-topic", "/camera/color/image_raw"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // A bad file is one error line naming the file and the key.
    std::fs::write(
        &params,
        "regolith_node:\n  ros__parameters:\n    weights.semantik: 0.5\n",
    )
    .unwrap();
    let o = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: ")
            && err.contains("topics.yaml")
            && err.contains("weights.semantik"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}
