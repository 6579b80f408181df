//! `regolith run` on the hybrid pipeline: the default run on the built-in simulated frame
//! with the embedded model writes every promised file; its .npy layers obey the fusion
//! equations with the weights summary.json states; the same frame given as user files gives
//! the same bits, and so does each frame of a folder run; `--class-veto` forbids exactly the
//! cells its class reaches in c_A and c_H; errors are one line.

use regolith_io::npy::read_npy;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn regolith() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
}

fn fresh(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-hybrid-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn u16s(path: &Path) -> (Vec<usize>, Vec<u16>) {
    let a = read_npy(path, 1 << 30).unwrap();
    assert_eq!(a.descr, "<u2", "{}", path.display());
    let v = a
        .data
        .chunks_exact(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .collect();
    (a.shape, v)
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

const UNKNOWN: u16 = 0xFFFF;

/// `(w1 a + w2 b + 2^14) >> 15` with Q15 weights from reals.
fn fused(a: u16, b: u16, w1: f64) -> u16 {
    let w1 = (w1 * 32768.0).round() as u32;
    ((w1 * a as u32 + (32768 - w1) * b as u32 + (1 << 14)) >> 15) as u16
}

/// Both vetoes off: the fusion equations then hold cell for cell, whatever the model says
/// (a cell the head calls big rock or confident sand is forbidden by default).
const NO_VETOES: [&str; 4] = ["--class-veto", "off", "--veto-semantic", "off"];

#[test]
fn default_run_writes_the_hybrid_map_and_its_layers_agree() {
    let out = fresh("default");
    // The fusion equations hold on the fused map; the vetoes (both on by default) are
    // checked on their own below and in `pipeline_settings`.
    let o = regolith()
        .args(["run", "--repeat", "1"])
        .args(NO_VETOES)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    for f in s["files"].as_array().unwrap() {
        let p = f["path"].as_str().unwrap();
        assert!(out.join(p).is_file(), "{p}");
    }
    for f in [
        "hybrid_grid.png",
        "semantic_overlay.png",
        "roughness_overlay.png",
        "slope_cost.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let m = &s["memory_bytes"];
    let part = |k: &str| m[k].as_u64().unwrap();
    assert_eq!(
        part("total_working"),
        part("arena") + part("scratch") + part("outputs")
    );
    assert!(s["timings_ms"]["total"].as_f64().unwrap() > 0.0);

    let w = &s["config"]["weights"];
    let (ws, wa) = (w["w_S"].as_f64().unwrap(), w["w_A"].as_f64().unwrap());
    assert_eq!(s["config"]["one_sided"], "strict");
    let layer = |n: &str| u16s(&out.join(format!("{n}_grid_q15.npy")));
    let (shape, sem) = layer("semantic");
    assert_eq!(shape, vec![100, 100]);
    let (_, rough) = layer("roughness");
    let (_, app) = layer("appearance");
    let (_, geo) = layer("geometry");
    let (_, hyb) = layer("hybrid");
    let mut known = 0;
    for c in 0..hyb.len() {
        // Strict: c_H is known exactly where both sides are; never a silent 0.
        if app[c] == UNKNOWN || geo[c] == UNKNOWN {
            assert_eq!(hyb[c], UNKNOWN, "cell {c}");
            continue;
        }
        known += 1;
        assert_eq!(hyb[c], fused(app[c], geo[c], wa), "cell {c}");
        // With mean aggregation, c_A of a cell is within one LSB of fusing the projected
        // c_sem and c_rough (it is the mean of per-pixel fused costs).
        let f = fused(sem[c], rough[c], ws) as i32;
        assert!(
            (app[c] as i32 - f).abs() <= 1,
            "cell {c}: {} vs {f}",
            app[c]
        );
    }
    assert!(known > 100, "{known} known cells");
    assert_eq!(
        s["counts"]["known_cells"]["hybrid"].as_u64().unwrap() as usize,
        known
    );
    let shares: f64 = ["soil", "bedrock", "sand", "big_rock"]
        .iter()
        .map(|k| s["class_shares"]["semantic"][k].as_f64().unwrap())
        .sum();
    assert!((shares - 1.0).abs() < 1e-9, "{shares}");

    // The same frame as user files: the same bits.
    let user = fresh("user");
    let i = out.join("sample_input");
    let o = regolith()
        .args(["run", "--repeat", "1"])
        .args(NO_VETOES)
        .arg("--out")
        .arg(&user)
        .arg("--rgb")
        .arg(i.join("rgb.png"))
        .arg("--depth")
        .arg(i.join("depth.png"))
        .arg("--camera")
        .arg(i.join("camera.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "hybrid_grid_q15.npy",
        "semantic_class.npy",
        "slope_cost_q15.npy",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(user.join(f)).unwrap(),
            "{f}"
        );
    }

    // use-known fills one-sided cells with the known side's cost (the vetoes off, as above).
    let uk = fresh("use-known");
    let o = regolith()
        .args(["run", "--repeat", "1", "--one-sided", "use-known"])
        .args(NO_VETOES)
        .arg("--out")
        .arg(&uk)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, hyb2) = u16s(&uk.join("hybrid_grid_q15.npy"));
    for c in 0..hyb2.len() {
        let want = match (app[c], geo[c]) {
            (UNKNOWN, UNKNOWN) => UNKNOWN,
            (a, UNKNOWN) => a,
            (UNKNOWN, g) => g,
            (a, g) => fused(a, g, wa),
        };
        assert_eq!(hyb2[c], want, "cell {c}");
    }
    // A folder in the dataset layout: each frame's layers in its own NNNN/.
    let data = fresh("folder-in");
    for sub in ["rgb", "depth", "meta"] {
        std::fs::create_dir_all(data.join(sub)).unwrap();
    }
    for n in ["0003", "0007"] {
        std::fs::copy(i.join("rgb.png"), data.join(format!("rgb/{n}.png"))).unwrap();
        std::fs::copy(i.join("depth.png"), data.join(format!("depth/{n}.png"))).unwrap();
        std::fs::copy(
            i.join("camera.json"),
            data.join(format!("meta/{n}_camera.json")),
        )
        .unwrap();
    }
    let fo = fresh("folder-out");
    let o = regolith()
        .args(["run", "--repeat", "1", "--quiet"])
        .args(NO_VETOES)
        .arg("--frames")
        .arg(&data)
        .arg("--out")
        .arg(&fo)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(&fo)["frames"].as_array().unwrap().len(), 2);
    for n in ["0003", "0007"] {
        assert_eq!(
            std::fs::read(fo.join(n).join("hybrid_grid_q15.npy")).unwrap(),
            std::fs::read(user.join("hybrid_grid_q15.npy")).unwrap(),
            "{n}"
        );
    }
    for d in [out, user, uk, data, fo] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn errors_are_one_line_naming_the_problem() {
    let out = fresh("errors");
    let o = regolith()
        .args(["run", "--downscale", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(
        e.contains("--downscale 2") && e.contains("working resolution"),
        "{e}"
    );
    assert!(!out.exists());

    // A model that is not a blob.
    let bad = fresh("bad-model");
    std::fs::create_dir_all(&bad).unwrap();
    let m = bad.join("m.rgm");
    std::fs::write(&m, b"not a model").unwrap();
    let o = regolith()
        .args(["run", "--out"])
        .arg(bad.join("o"))
        .arg("--model")
        .arg(&m)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        e.trim().lines().filter(|l| l.starts_with("error")).count(),
        1,
        "{e}"
    );
    assert!(e.contains("multitask model"), "{e}");
    let _ = std::fs::remove_dir_all(bad);
}

fn u32s(path: &Path) -> Vec<u32> {
    let a = read_npy(path, 1 << 30).unwrap();
    assert_eq!(a.descr, "<u4", "{}", path.display());
    a.data
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

#[test]
fn the_class_veto_forbids_exactly_the_cells_its_class_reaches() {
    let off = fresh("veto-off");
    let run = |dir: &Path, veto: &str| {
        let o = regolith()
            .args([
                "run",
                "--repeat",
                "1",
                "--quiet",
                "--class-veto",
                veto,
                "--out",
            ])
            .arg(dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&off, "off");
    assert_eq!(summary(&off)["config"]["class_veto"], Value::Null);
    // The most frequent class of the frame, at any confidence and share (one Q15 step):
    // every cell one of its pixels reaches is forbidden.
    let labels = read_npy(&off.join("semantic_class.npy"), 1 << 30).unwrap();
    assert_eq!(labels.descr, "|u1");
    let labels = &labels.data;
    let cells = u32s(&off.join("pixel_cells.npy"));
    let names = ["soil", "bedrock", "sand", "big_rock"];
    let count = |k: u8| {
        (labels.iter().zip(&cells))
            .filter(|&(&l, &c)| l == k && c != u32::MAX)
            .count()
    };
    let top = (0..4u8).max_by_key(|&k| count(k)).unwrap();
    let mut reached = vec![false; 100 * 100];
    for (&l, &c) in labels.iter().zip(&cells) {
        if l == top && c != u32::MAX {
            reached[c as usize] = true;
        }
    }
    let on = fresh("veto-on");
    let step = 1.0 / 32768.0;
    run(&on, &format!("{}:{step}:{step}", names[top as usize]));
    let v = &summary(&on)["config"]["class_veto"];
    assert_eq!(v["class"], names[top as usize]);
    assert_eq!(
        (v["confidence"].as_f64(), v["share"].as_f64()),
        (Some(step), Some(step))
    );
    for layer in ["semantic", "roughness", "geometry"] {
        let name = format!("{layer}_grid_q15.npy");
        assert_eq!(u16s(&on.join(&name)), u16s(&off.join(&name)), "{layer}");
    }
    let mut raised = 0;
    for layer in ["appearance", "hybrid"] {
        let name = format!("{layer}_grid_q15.npy");
        let (a, b) = (u16s(&off.join(&name)).1, u16s(&on.join(&name)).1);
        for c in 0..a.len() {
            let want = if reached[c] { 32768 } else { a[c] };
            assert_eq!(b[c], want, "{layer} cell {c}");
            raised += (b[c] != a[c]) as usize;
        }
    }
    assert!(raised > 0, "the veto changed nothing");
    // The default is sand at 0.8 in half a cell.
    let d = fresh("veto-default");
    run(&d, "sand:0.8:0.5");
    let o = fresh("veto-default-implicit");
    let st = regolith()
        .args(["run", "--repeat", "1", "--quiet", "--out"])
        .arg(&o)
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(
        summary(&o)["config"]["class_veto"],
        summary(&d)["config"]["class_veto"]
    );
    assert_eq!(
        std::fs::read(o.join("hybrid_grid_q15.npy")).unwrap(),
        std::fs::read(d.join("hybrid_grid_q15.npy")).unwrap()
    );
    let bad = regolith()
        .args(["run", "--class-veto", "mud:0.8:0.5", "--out"])
        .arg(fresh("veto-bad"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("mud:0.8:0.5"));
    for dir in [off, on, d, o] {
        let _ = std::fs::remove_dir_all(dir);
    }
}
