//! Kill-loop tests: `regolith run` and `regolith dataset` are SIGKILLed at seeded random points
//! spread over one uninterrupted run's duration, and after every kill the output folder is
//! checked: a manifest, where present, lists only files that exist with the listed length and
//! CRC-32 and parse; every file under its final name parses. A last run without kill must then
//! give what a clean run gives.

mod common;
use common::tree;
use regolith_io::out_dir::verify_manifest;
use regolith_sim::dataset::{complete_frame_meta, frame_file_index, frame_meta_path};
use regolith_sim::rng::SplitMix64;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const KILLS: usize = 25;

/// The loops run one at a time, so that each measures and kills on an otherwise idle machine
/// (as far as the test harness goes).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-kill-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn regolith(args: &[&str], out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_regolith"));
    c.args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// Runs to completion; returns the wall time.
fn run_clean(args: &[&str], out: &Path) -> Duration {
    let t = Instant::now();
    let st = regolith(args, out).status().unwrap();
    assert!(st.success(), "regolith {args:?} failed");
    t.elapsed()
}

/// Starts the command and SIGKILLs it after `delay` (unless it finished first).
fn run_killed(args: &[&str], out: &Path, delay: Duration) -> bool {
    let mut child = regolith(args, out).spawn().unwrap();
    let end = Instant::now() + delay;
    while Instant::now() < end {
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let finished = child.try_wait().unwrap().is_some();
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    !finished
}

fn is_temp(rel: &str) -> bool {
    rel.rsplit('/')
        .next()
        .unwrap()
        .starts_with(regolith_io::atomic::TEMP_PREFIX)
}

/// Parses a file by its kind with regolith-io's readers.
fn parses(dir: &Path, rel: &str) -> Result<(), String> {
    let p = dir.join(rel);
    let e = |e: regolith_io::FileError| e.to_string();
    if rel.ends_with(".npy") {
        regolith_io::npy::read_npy(&p, 1 << 30)
            .map(|_| ())
            .map_err(e)
    } else if rel.ends_with(".json") {
        regolith_io::json::read_json(&p, 1 << 30)
            .map(|_| ())
            .map_err(e)
    } else if rel.ends_with("depth.png") || rel.starts_with("depth/") {
        regolith_io::png_io::read_depth_png(&p)
            .map(|_| ())
            .map_err(e)
    } else if rel.ends_with(".png") {
        regolith_io::png_io::read_rgb_png(&p).map(|_| ()).map_err(e)
    } else {
        Err(format!("{rel}: unexpected file"))
    }
}

/// Every output file (PNG, .npy, JSON) under its final name parses.
fn check_every_file_parses(dir: &Path) {
    let output = |r: &str| [".png", ".npy", ".json"].iter().any(|x| r.ends_with(x));
    for rel in tree(dir).keys().filter(|r| !is_temp(r) && output(r)) {
        if let Err(e) = parses(dir, rel) {
            panic!(
                "{}: a file under its final name is broken: {e}",
                dir.display()
            );
        }
    }
}

fn read_manifest(dir: &Path, name: &str) -> Option<Value> {
    let p = dir.join(name);
    p.exists()
        .then(|| regolith_io::json::read_json(&p, 1 << 30).expect("a manifest parses"))
}

/// The manifest's files exist with their lengths and CRC-32 and parse.
fn check_manifest(dir: &Path, m: &Value) {
    verify_manifest(dir, m).unwrap_or_else(|e| panic!("manifest beside a broken file: {e}"));
    for f in m["files"].as_array().unwrap() {
        parses(dir, f["path"].as_str().unwrap()).unwrap();
    }
}

fn without_timings(mut s: Value) -> Value {
    s.as_object_mut().unwrap().remove("timings_ms");
    s
}

#[test]
fn killed_runs_never_leave_a_manifest_beside_a_broken_file() {
    let _serial = serial();
    let args = ["run", "--geometry-only", "--repeat", "1"];
    let clean = tmp("run-clean");
    let t = run_clean(&args, &clean);
    let reference = without_timings(read_manifest(&clean, "summary.json").unwrap());
    check_manifest(&clean, &reference);

    let dir = tmp("run-killed");
    let mut rng = SplitMix64::new(0x5EED_0001);
    let (mut killed, mut with_manifest) = (0, 0);
    let span = t.as_secs_f64() * 1.1;
    for k in 0..KILLS {
        let delay = Duration::from_secs_f64(rng.range(0.0, span));
        // Two window radii give different layers, so a manifest left from the other one would
        // not match the files beside it.
        let radius = ["2", "3"][rng.below(2) as usize];
        let args = [
            "run",
            "--geometry-only",
            "--repeat",
            "1",
            "--radius",
            radius,
        ];
        killed += run_killed(&args, &dir, delay) as usize;
        check_every_file_parses(&dir);
        if let Some(m) = read_manifest(&dir, "summary.json") {
            with_manifest += 1;
            check_manifest(&dir, &m);
        }
        // Now and then a finished folder, so that the next kill hits a rerun over complete
        // outputs (where an old summary.json must not survive beside a half-written layer).
        if k % 5 == 4 {
            run_clean(&args, &dir);
            check_manifest(&dir, &read_manifest(&dir, "summary.json").unwrap());
        }
    }
    eprintln!(
        "run: clean {:.2} s; {killed} of {KILLS} killed, {with_manifest} folders with summary.json",
        t.as_secs_f64()
    );
    assert!(
        killed >= KILLS / 2,
        "most runs are killed before they finish"
    );

    run_clean(&args, &dir);
    let m = read_manifest(&dir, "summary.json").unwrap();
    check_manifest(&dir, &m);
    assert_eq!(without_timings(m), reference);
    let left: Vec<String> = tree(&dir).into_keys().filter(|r| is_temp(r)).collect();
    assert!(
        left.is_empty(),
        "temporary files left after a clean rerun: {left:?}"
    );
}

/// The dataset's manifest chain: stats.json lists splits.json, the sheets and every frame's
/// meta; each meta present (complete or not yet cleared) lists its frame's files.
fn check_dataset(dir: &Path, count: usize) -> bool {
    check_every_file_parses(dir);
    for rel in tree(dir).keys() {
        if let Some(i) = frame_file_index(rel).filter(|&i| *rel == frame_meta_path(i)) {
            assert!(
                complete_frame_meta(dir, i).is_some(),
                "{rel}: a frame meta beside a missing or changed file"
            );
        }
    }
    match read_manifest(dir, "stats.json") {
        Some(m) => {
            check_manifest(dir, &m);
            for i in 0..count {
                assert!(
                    complete_frame_meta(dir, i).is_some(),
                    "frame {i} incomplete"
                );
            }
            true
        }
        None => false,
    }
}

#[test]
fn killed_datasets_resume_to_the_same_bytes() {
    let _serial = serial();
    let args = [
        "dataset",
        "--count",
        "6",
        "--size",
        "128",
        "--working",
        "32",
        "--frames-per-scene",
        "2",
        "--world-size-m",
        "6",
        "--workers",
        "2",
        "--quiet",
    ];
    let clean = tmp("dataset-clean");
    let t = run_clean(&args, &clean);
    assert!(check_dataset(&clean, 6));
    let mut reference = tree(&clean);
    reference.remove("timing.json");

    let dir = tmp("dataset-killed");
    let mut rng = SplitMix64::new(0x5EED_0002);
    let (mut killed, mut runs, mut complete) = (0, 0, 0);
    let span = t.as_secs_f64() * 1.1;
    // A run that resumes has less left to do, so the delays often outlast it; a finished
    // folder is then removed so that the next run starts from scratch again.
    while killed < KILLS && runs < 4 * KILLS {
        runs += 1;
        let delay = Duration::from_secs_f64(rng.range(0.0, span));
        killed += run_killed(&args, &dir, delay) as usize;
        if check_dataset(&dir, 6) {
            complete += 1;
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
    eprintln!(
        "dataset: clean {:.2} s; {killed} of {runs} runs killed, {complete} completed",
        t.as_secs_f64()
    );
    assert_eq!(killed, KILLS, "{KILLS} kills within {runs} runs");
    // The last state is a killed folder (or none); the rerun resumes it.

    run_clean(&args, &dir);
    assert!(check_dataset(&dir, 6));
    let mut got = tree(&dir);
    got.remove("timing.json");
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        reference.keys().collect::<Vec<_>>()
    );
    for (k, v) in &reference {
        assert!(got[k] == *v, "{k} differs from the uninterrupted run's");
    }
}

#[test]
fn dataset_with_other_options_is_refused_and_force_clears_it() {
    let _serial = serial();
    let base = [
        "dataset",
        "--size",
        "64",
        "--working",
        "32",
        "--frames-per-scene",
        "2",
        "--world-size-m",
        "4",
        "--quiet",
    ];
    let with = |extra: &[&'static str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        a
    };
    let dir = tmp("dataset-options");
    run_clean(&with(&["--count", "3"]), &dir);
    let out = regolith(&with(&["--count", "1"]), &dir)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("other options") && err.contains("--force"),
        "{err}"
    );
    assert!(
        dir.join("meta/0002.json").exists(),
        "a refusal removes nothing"
    );

    std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
    run_clean(&with(&["--count", "1", "--force"]), &dir);
    assert!(check_dataset(&dir, 1));
    let frames: Vec<String> = tree(&dir)
        .into_keys()
        .filter(|r| frame_file_index(r).is_some_and(|i| i > 0))
        .collect();
    assert!(
        frames.is_empty(),
        "frames splits.json does not list: {frames:?}"
    );
    assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"mine");
}

#[test]
fn run_refuses_foreign_files_and_force_keeps_them() {
    let _serial = serial();
    let args = ["run", "--geometry-only", "--repeat", "1"];
    let dir = tmp("run-foreign");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
    let out = regolith(&args, &dir)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("notes.txt") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!dir.join("summary.json").exists());

    let mut forced = args.to_vec();
    forced.push("--force");
    run_clean(&forced, &dir);
    check_manifest(&dir, &read_manifest(&dir, "summary.json").unwrap());
    assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"mine");

    let s = |n: &str| dir.join("sample_input").join(n);
    let stale = dir.join("true_slope.png");
    assert!(stale.exists());
    // A user frame (no truth layers) into a copy of the sample's outputs: the stale truth goes.
    let copy = tmp("run-foreign-copy");
    std::fs::create_dir_all(&copy).unwrap();
    for (k, v) in tree(&dir) {
        if k != "notes.txt" && !k.starts_with("sample_input/") {
            std::fs::write(copy.join(&k), v).unwrap();
        }
    }
    let out = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args(["run", "--geometry-only", "--repeat", "1", "--out"])
        .arg(&copy)
        .arg("--rgb")
        .arg(s("rgb.png"))
        .arg("--depth")
        .arg(s("depth.png"))
        .arg("--camera")
        .arg(s("camera.json"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !copy.join("true_slope.png").exists(),
        "stale truth layer kept"
    );
    check_manifest(&copy, &read_manifest(&copy, "summary.json").unwrap());
}
