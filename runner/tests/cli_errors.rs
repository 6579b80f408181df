//! Hostile and out-of-range options of the `regolith` command: each must be refused with one
//! line on stderr that starts with `error: `, names the option and states the limit, exit code
//! 1, and nothing created at `--out`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

fn regolith() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-clierr-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The sample frame exported by one valid run, as a user's rgb.png, depth.png, camera.json.
fn user_files() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = scratch("sample");
        let out = regolith()
            .args(["run", "--geometry-only", "--repeat", "1", "--out"])
            .arg(&d)
            .output()
            .expect("runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        d.join("sample_input")
    })
}

fn user_args(camera: &Path) -> Vec<String> {
    let i = user_files();
    vec![
        "--rgb".into(),
        i.join("rgb.png").display().to_string(),
        "--depth".into(),
        i.join("depth.png").display().to_string(),
        "--camera".into(),
        camera.display().to_string(),
    ]
}

/// A copy of the sample camera file with `key` set to `value` (a JSON number text).
fn camera_with(name: &str, key: &str, value: &str) -> PathBuf {
    let text = std::fs::read_to_string(user_files().join("camera.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v[key] = serde_json::from_str(value).unwrap();
    let dir = scratch(&format!("cam-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("camera.json");
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    p
}

/// Runs `args` with `--out OUT` (a fresh path) and checks the refusal: exit code 1, one
/// stderr line starting with `error: ` that contains every `needles` entry, OUT not created.
fn refused(sub: &str, args: &[&str], needles: &[&str]) -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    let out_dir = scratch(&format!("out{}", N.fetch_add(1, Ordering::Relaxed)));
    let out: Output = regolith()
        .arg(sub)
        .args(if sub == "run" {
            &["--geometry-only"][..]
        } else {
            &[]
        })
        .arg("--out")
        .arg(&out_dir)
        .args(args)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{sub} {args:?}: {err}");
    assert_eq!(
        err.lines().count(),
        1,
        "{sub} {args:?}: not one line: {err}"
    );
    assert!(err.starts_with("error: "), "{sub} {args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{sub} {args:?}: {err:?} lacks {n:?}");
    }
    assert!(
        !out_dir.exists(),
        "{sub} {args:?}: created {}",
        out_dir.display()
    );
    err
}

#[test]
fn downscale_factor_states_the_real_limit() {
    // The user frame (1024 x 1024) used to divide by zero at --downscale 0.
    let cam = user_files().join("camera.json");
    let user = user_args(&cam);
    let user: Vec<&str> = user.iter().map(String::as_str).collect();
    for k in ["0", "17", "32"] {
        let mut a = user.clone();
        a.extend(["--downscale", k]);
        refused("run", &a, &["--downscale", "1..=16"]);
        refused("run", &["--downscale", k], &["--downscale", "1..=16"]);
    }
    let mut a = user.clone();
    a.extend(["--downscale", "3"]);
    let e = refused(
        "run",
        &a,
        &["--downscale", "must divide both sides", "1024x1024"],
    );
    assert!(e.contains("1, 2, 4, 8, 16"), "{e}");
}

#[test]
fn radius_and_min_neighbours_ranges() {
    let e = refused("run", &["--radius", "0"], &["--radius", "1..=7"]);
    assert!(!e.contains("3..=1"), "{e}");
    refused("run", &["--radius", "8"], &["--radius", "1..=7"]);
    refused(
        "run",
        &["--radius", "1", "--min-neighbours", "10"],
        &["--min-neighbours", "3..=9"],
    );
    refused(
        "run",
        &["--radius", "7", "--min-neighbours", "2"],
        &["--min-neighbours", "3..=225"],
    );
}

#[test]
fn grid_must_be_whole_cells_within_the_core_limit() {
    // 1.5 mm would round to 2 mm and give a 2.67 m grid.
    refused(
        "run",
        &["--resolution-m", "0.0015", "--grid-m", "2"],
        &["--resolution-m", "whole number of millimetres"],
    );
    refused(
        "run",
        &["--grid-m", "2.05", "--resolution-m", "0.1"],
        &["--grid-m", "whole number"],
    );
    refused(
        "run",
        &["--grid-m", "300", "--resolution-m", "0.1"],
        &["--grid-m", "3000", "1..=2048"],
    );
    refused(
        "run",
        &["--resolution-m", "0"],
        &["--resolution-m", "0.001..=65.535"],
    );
    refused(
        "run",
        &["--resolution-m", "70"],
        &["--resolution-m", "0.001..=65.535"],
    );
}

#[test]
fn a_grid_of_whole_cells_is_used_exactly() {
    let d = scratch("grid-ok");
    let out = regolith()
        .args([
            "run",
            "--geometry-only",
            "--repeat",
            "1",
            "--grid-m",
            "2",
            "--resolution-m",
            "0.002",
        ])
        .arg("--out")
        .arg(&d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["config"]["grid_cells"], serde_json::json!([1000, 1000]));
    assert_eq!(s["config"]["grid_resolution_mm"], 2);
}

#[test]
fn non_finite_and_out_of_range_reals_are_refused() {
    for bad in ["nan", "inf", "-inf", "NaN"] {
        for opt in [
            "--noise-mm-at-1m",
            "--t-soft-deg",
            "--t-deg",
            "--grid-m",
            "--resolution-m",
        ] {
            // `--opt=-inf`: a separate "-inf" would read as a flag.
            refused("run", &[&format!("{opt}={bad}")], &[opt, "finite"]);
        }
        refused(
            "dataset",
            &[&format!("--world-size-m={bad}")],
            &["--world-size-m", "4..=100"],
        );
        refused(
            "dataset",
            &[&format!("--depth-noise-per-m2={bad}")],
            &["--depth-noise-per-m2", "0..=1"],
        );
    }
    for bad in ["40:30", "-1:20", "20:81", "nan:30"] {
        refused(
            "dataset",
            &[&format!("--tilt={bad}")],
            &["--tilt", "0 <= LO <= HI <= 80"],
        );
    }
    for bad in ["20", "a:b", "20:30:40"] {
        refused(
            "dataset",
            &[&format!("--tilt={bad}")],
            &["--tilt", "expected LO:HI"],
        );
    }
    refused(
        "run",
        &["--noise-mm-at-1m=-1"],
        &["--noise-mm-at-1m", "0..=1000"],
    );
    refused("run", &["--t-deg", "91"], &["--t-deg", "0..=90"]);
    refused(
        "run",
        &["--t-soft-deg", "80", "--t-deg", "70"],
        &["--t-soft-deg", "0 < t_soft < t <= 90"],
    );
    refused(
        "run",
        &["--t-soft-deg", "0"],
        &["--t-soft-deg", "0 < t_soft"],
    );
    refused("run", &["--repeat", "0"], &["--repeat", "1..=1000"]);
}

#[test]
fn dataset_limits_are_checked_before_any_folder_is_made() {
    refused(
        "dataset",
        &["--count", "1000000000000"],
        &["--count", "1..=10000"],
    );
    let max = usize::MAX.to_string();
    refused("dataset", &["--count", &max], &["--count", "1..=10000"]);
    refused("dataset", &["--count", "0"], &["--count", "1..=10000"]);
    refused(
        "dataset",
        &["--world-size-m", "1e9"],
        &["--world-size-m", "4..=100"],
    );
    refused(
        "dataset",
        &["--world-size-m", "3"],
        &["--world-size-m", "4..=100"],
    );
    refused("dataset", &["--workers", "0"], &["--workers", "1..=64"]);
    refused(
        "dataset",
        &["--frames-per-scene", "0"],
        &["--frames-per-scene", "1..=10000"],
    );
    refused("dataset", &["--size", "9000"], &["--size", "8192"]);
    refused(
        "dataset",
        &["--size", "1024", "--working", "3"],
        &["--working", "1..=16"],
    );
    for v in ["0", "-0.4", "5", "nan"] {
        refused(
            "dataset",
            &[&format!("--roughness-footprint-m={v}")],
            &["--roughness-footprint-m", "0.05..=2"],
        );
    }
    refused(
        "dataset",
        &["--roughness-method", "plane"],
        &["--roughness-method", "footprint", "patch"],
    );
}

#[test]
fn depth_scale_outside_its_range_is_refused() {
    for v in ["1e300", "1e-300", "0", "-1"] {
        let cam = camera_with(&format!("scale{v}"), "depth_scale_mm", v);
        let a = user_args(&cam);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        refused(
            "run",
            &a,
            &["depth_scale_mm", "0.001..=1000", "camera.json"],
        );
    }
}

#[test]
fn camera_values_outside_the_core_ranges_name_the_field() {
    for (key, v, range) in [
        ("fx", "50000", "1..=32000"),
        ("fy", "0.5", "1..=32000"),
        ("cx", "5000", "-1024..=2048"),
    ] {
        let cam = camera_with(key, key, v);
        let a = user_args(&cam);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        refused("run", &a, &[key, range, "camera.json"]);
    }
}

#[test]
fn out_that_would_overwrite_an_input_is_refused() {
    let i = user_files();
    let cam = i.join("camera.json");
    let a = user_args(&cam);
    let before: Vec<Vec<u8>> = ["rgb.png", "depth.png", "camera.json"]
        .iter()
        .map(|f| std::fs::read(i.join(f)).unwrap())
        .collect();
    for out in [
        i.to_path_buf(),
        i.join("."),
        i.join("..").join("sample_input"),
        // The earlier sample run's folder: a rerun there would clear its sample_input/.
        i.join(".."),
        i.join("rgb.png"),
        i.join("camera.json"),
    ] {
        let o = regolith()
            .args(["run", "--geometry-only", "--repeat", "1", "--out"])
            .arg(&out)
            .args(&a)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{}: {err}", out.display());
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("error: --out "), "{err}");
    }
    let after: Vec<Vec<u8>> = ["rgb.png", "depth.png", "camera.json"]
        .iter()
        .map(|f| std::fs::read(i.join(f)).unwrap())
        .collect();
    assert!(before == after, "an input was modified");

    // A file as the dataset's --out.
    let f = scratch("file-out");
    std::fs::write(&f, b"keep").unwrap();
    let o = regolith()
        .args(["dataset", "--count", "1", "--out"])
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("error: --out ") && err.contains("is a file"),
        "{err}"
    );
    assert_eq!(std::fs::read(&f).unwrap(), b"keep");
}

#[test]
fn usage_errors_are_one_line_and_exit_1() {
    refused("run", &["--no-such-option"], &["--no-such-option"]);
    refused("run", &["--radius", "two"], &["--radius"]);
    let o = regolith().arg("run").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains("--out"), "{err}");
    let o = regolith().output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: no command"), "{err}");
    // Help is not an error.
    let o = regolith().args(["run", "--help"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("--downscale"));
}
