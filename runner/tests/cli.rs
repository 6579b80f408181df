//! End-to-end checks of the `regolith` command.

use std::path::{Path, PathBuf};
use std::process::Command;

fn regolith() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json"))
        .expect("JSON")
}

#[test]
fn sample_run_writes_outputs_and_meets_accuracy_then_user_frame_reproduces_it() {
    let a = fresh_dir("sample");
    let st = regolith()
        .args(["run", "--geometry-only", "--repeat", "1", "--out"])
        .arg(&a)
        .status()
        .expect("runs");
    assert!(st.success());
    for f in [
        "summary.json",
        "slope_map.png",
        "cost_grid.png",
        "pixel_cost.png",
        "slope_deg.npy",
        "cost_grid.npy",
        "pixel_cost.npy",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    let s = summary(&a);
    let counts = &s["counts"];
    assert_eq!(counts["pixels"], 65536);
    assert!(counts["known_cells"].as_u64().unwrap() > 500);
    let away = &s["slope_error_deg"]["away_from_edges"];
    // Away from feature edges the integer pipeline must track the analytic slopes closely.
    assert!(away["median"].as_f64().unwrap() < 0.25, "{away}");
    assert!(away["p95"].as_f64().unwrap() < 2.0, "{away}");
    for stage in ["backproject_ms", "normals_ms", "slope_ms", "total_ms"] {
        assert!(s["timings_ms"]["stages"][stage].as_f64().unwrap() > 0.0);
    }

    // The exported sample frame, read back as a user's files, gives the same grid bit for bit.
    let b = fresh_dir("user");
    let inp = a.join("sample_input");
    let st = regolith()
        .args(["run", "--geometry-only", "--repeat", "1", "--out"])
        .arg(&b)
        .arg("--rgb")
        .arg(inp.join("rgb.png"))
        .arg("--depth")
        .arg(inp.join("depth.png"))
        .arg("--camera")
        .arg(inp.join("camera.json"))
        .status()
        .expect("runs");
    assert!(st.success());
    for f in ["cost_grid_q15.npy", "slope_bam.npy", "points_mm.npy"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    assert!(summary(&b)["slope_error_deg"].is_null());
}

#[test]
fn bad_inputs_give_errors_naming_the_file() {
    let dir = fresh_dir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let not_png = dir.join("depth.png");
    std::fs::write(&not_png, b"not a png").unwrap();
    let cam = dir.join("camera.json");
    std::fs::write(&cam, b"{\"width\": 4}").unwrap();
    let out = regolith()
        .args(["run", "--geometry-only", "--out"])
        .arg(dir.join("o"))
        .arg("--rgb")
        .arg(&not_png)
        .arg("--depth")
        .arg(&not_png)
        .arg("--camera")
        .arg(&cam)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("camera.json"), "{err}");

    let out = regolith()
        .args(["run", "--geometry-only", "--out"])
        .arg(dir.join("o2"))
        .args(["--t-soft-deg", "80", "--t-deg", "70"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("t-soft"));
}
