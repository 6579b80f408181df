//! `regolith sim` end to end on a few short simulated traverses (rendered, perceived by the
//! pipeline with the shipped models): the files it promises exist and agree with each
//! other, and two shards merged by `regolith sim-merge` give the one-run summary.

use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

fn sim(out: &Path, extra: &[&str]) {
    sim_scenes(out, "3", extra)
}

/// `regolith sim` on `scenes` short traverses of seed 11 into `out`, then `extra` (the
/// render size included: clap refuses an option given twice).
fn sim_command(out: &Path, scenes: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_regolith"));
    c.args(["sim", "--scenes", scenes, "--seed", "11"])
        .args([
            "--min-distance",
            "5",
            "--max-distance",
            "7",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .args(extra);
    c
}

/// [`sim_command`] rendering at 256, which must succeed.
fn sim_scenes(out: &Path, scenes: &str, extra: &[&str]) {
    let extra = [&["--render-size", "256"], extra].concat();
    assert!(sim_command(out, scenes, &extra).status().unwrap().success());
}

fn read(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The summary without what depends on the machine's speed.
fn deterministic(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("time_per_frame_ms");
    for s in v["per_scene"].as_array_mut().unwrap() {
        s.as_object_mut().unwrap().remove("time_ms");
    }
    v
}

#[test]
fn sim_writes_consistent_results_and_shards_merge_to_the_same_summary() {
    let dir = std::env::temp_dir().join(format!("regolith-sim-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let whole = dir.join("whole");
    sim(&whole, &[]);
    let s = read(&whole.join("summary.json"));
    let per = s["per_scene"].as_array().unwrap();
    let skipped = s["scenes_skipped"].as_array().unwrap().len();
    assert_eq!(per.len() + skipped, 3);
    assert!(!per.is_empty(), "every scene skipped");
    let frames: u64 = per.iter().map(|v| v["frames"].as_u64().unwrap()).sum();
    assert_eq!(s["frames_processed"].as_u64().unwrap(), frames);
    assert!(frames > 0);
    // The default rover has the mast camera alone.
    assert_eq!(s["config"]["hazcam"], Value::Null);
    let entries: u64 = per
        .iter()
        .map(|v| v["hazard_entries_total"].as_u64().unwrap())
        .sum();
    assert_eq!(s["hazard_entries_total"].as_u64().unwrap(), entries);
    // The entry log holds one record per counted entry, of the counted type, and the
    // summary's map-state buckets share them out.
    let by_map = &s["entries_by_map"];
    let bucketed: u64 = ["unknown", "below_0_5", "below_lethal", "lethal"]
        .iter()
        .map(|k| by_map[k].as_u64().unwrap())
        .sum();
    assert_eq!(bucketed, entries);
    for v in per {
        let log = v["entries"].as_array().unwrap();
        assert_eq!(
            log.len() as u64,
            v["hazard_entries_total"].as_u64().unwrap()
        );
        for t in ["big_rock", "sand", "slope"] {
            let n = log.iter().filter(|e| e["type"] == t).count() as u64;
            assert_eq!(n, v["hazard_entries"][t].as_u64().unwrap(), "{t}");
        }
        for e in log {
            assert!(e["step"].as_u64().unwrap() <= v["frames"].as_u64().unwrap());
            assert!(
                e["range_m"].as_f64().unwrap() <= 1.0 + 1e-6,
                "beyond one step"
            );
        }
    }
    for v in per {
        let i = v["scene"].as_u64().unwrap();
        assert!(whole.join(format!("pictures/scene_{i:05}.png")).is_file());
        let d = v["straight_m"].as_f64().unwrap();
        assert!((5.0..=7.0).contains(&d));
        if v["reached"] == true {
            // Never shorter than the straight line, less the goal tolerance.
            assert!(v["driven_m"].as_f64().unwrap() >= d - 0.5 - 1e-9);
        }
    }
    let (a, b) = (dir.join("a"), dir.join("b"));
    sim(&a, &["--shard", "0/2", "--no-pictures"]);
    sim(&b, &["--shard", "1/2", "--no-pictures"]);
    let merged = dir.join("merged");
    let st = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args(["sim-merge", "--out"])
        .arg(&merged)
        .arg(&a)
        .arg(&b)
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(
        deterministic(read(&merged.join("summary.json"))),
        deterministic(s)
    );
    // A shard merged twice is refused.
    let st = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args(["sim-merge", "--out"])
        .arg(dir.join("twice"))
        .arg(&a)
        .arg(&a)
        .status()
        .unwrap();
    assert!(!st.success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn vetoes_are_recorded_checked_and_calibration_counts_the_seen_cells() {
    let dir = std::env::temp_dir().join(format!("regolith-sim-veto-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let refused = |flag: &str, bad: &str| {
        let st = Command::new(env!("CARGO_BIN_EXE_regolith"))
            .args(["sim", "--scenes", "1", "--quiet", flag, bad, "--out"])
            .arg(dir.join("bad"))
            .status()
            .unwrap();
        assert!(!st.success(), "{flag} {bad} was accepted");
    };
    for bad in ["0", "1.5", "-0.2", "NaN", "x", "0.5:0", "0.5:2", "0.5:"] {
        refused("--veto-semantic", bad);
    }
    for bad in [
        "sand",
        "sand:0.8",
        "mud:0.8:0.5",
        "sand:0:0.5",
        "sand:0.8:1.5",
        "sand:0.8:0.5:1",
    ] {
        refused("--veto-class", bad);
    }
    refused("--veto-labels", "oracle");
    for bad in ["-1", "61", "NaN"] {
        refused("--tilt", bad);
    }
    for bad in ["-1", "11", "NaN"] {
        refused("--goal-approach", bad);
    }
    for bad in ["29", "81", "NaN", "x", "on"] {
        refused("--near-look", bad);
    }
    refused("--near-look-fold", "max");
    for bad in ["0.2", "11", "NaN", "on"] {
        refused("--near-look-recheck", bad);
    }
    refused("--hazcam", "maybe");
    for bad in [
        "0.8:0.6:45:90",
        "0.8:0.6:45:90:3:1",
        "0:0.6:45:90:3",
        "0.8:0.6:95:90:3",
        "x",
    ] {
        refused("--hazcam-mount", bad);
    }
    let out = dir.join("veto");
    sim(
        &out,
        &[
            "--no-pictures",
            "--veto-semantic",
            "0.5:0.85",
            "--veto-geometry",
            "0.75",
            "--veto-class",
            "sand:0.8:0.5",
            "--veto-labels",
            "truth",
            "--tilt",
            "35",
            "--hazcam",
            "hazards",
            "--hazcam-mount",
            "1.8:0.5:55:45:4",
            "--goal-approach",
            "1.5",
            "--near-look",
            "60",
            "--near-look-recheck",
            "2.5",
        ],
    );
    let s = read(&out.join("summary.json"));
    let (vs, vg) = (&s["config"]["veto_semantic"], &s["config"]["veto_geometry"]);
    // Recorded as the Q15 values used: 0.85 is 27853 / 32768.
    assert_eq!(
        (&vs["threshold"], &vs["floor"]),
        (&json!(0.5), &json!(27853.0 / 32768.0))
    );
    assert_eq!(
        (&vg["threshold"], &vg["floor"]),
        (&json!(0.75), &json!(1.0))
    );
    let vc = &s["config"]["veto_class"];
    assert_eq!((&vc["class"], &vc["share"]), (&json!("sand"), &json!(0.5)));
    assert_eq!(s["config"]["veto_labels"], json!("truth"));
    assert_eq!(s["config"]["tilt_deg"], json!(35.0));
    let h = &s["config"]["hazcam"];
    assert_eq!(
        (&h["fill"], &h["height_m"]),
        (&json!("hazards"), &json!(1.8))
    );
    assert_eq!(
        (&h["tilt_deg"], &h["max_range_m"]),
        (&json!(55.0), &json!(4.0))
    );
    assert_eq!(s["config"]["goal_approach_m"], json!(1.5));
    assert_eq!(s["config"]["near_look_tilt_deg"], json!(60.0));
    assert_eq!(s["config"]["near_look_fold"], json!("raise"));
    assert_eq!(s["config"]["near_look_recheck_m"], json!(2.5));
    // The first step of a traverse always looks down: the travel view at 35 deg starts
    // 1.15 m out, so the first metre is unseen. Each look is one of the frames.
    let mut looks = 0;
    for v in s["per_scene"].as_array().unwrap() {
        let n = v["near_looks"].as_u64().unwrap();
        if v["frames"].as_u64().unwrap() > 1 {
            assert!(n >= 1, "scene {} took no near look", v["scene"]);
        }
        assert!(n < v["frames"].as_u64().unwrap());
        looks += n;
    }
    assert_eq!(s["near_looks"].as_u64().unwrap(), looks);
    // Every layer's world map saw cells; c_sem, c_rough and c_A are known wherever a pixel
    // lands, c_G only where a normal is known too.
    let cells = |layer: &str| -> u64 {
        let d = &s["calibration"][layer];
        ["soil", "bedrock", "sand", "big_rock", "steep"]
            .iter()
            .map(|c| d[c]["cells"].as_u64().unwrap())
            .sum()
    };
    let sem = cells("semantic");
    assert!(sem > 0);
    assert_eq!(cells("roughness"), sem);
    assert_eq!(cells("appearance"), sem);
    assert!(cells("geometry") > 0 && cells("geometry") <= sem);
    assert!(cells("hybrid") >= cells("geometry"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The class veto: a params file's `class_veto` holds unless `--veto-class` is given, and
/// with neither the measured default (`sand:0.8:0.5`) is used. One short scene each.
#[test]
fn veto_class_flag_overrides_the_params_file_only_when_given() {
    let dir = std::env::temp_dir().join(format!("regolith-sim-vc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let params = dir.join("p.yaml");
    std::fs::write(
        &params,
        "regolith_node:\n  ros__parameters:\n    class_veto:\n      class: big_rock\n      confidence: 0.6\n      share: 0.25\n",
    )
    .unwrap();
    let recorded = |name: &str, extra: &[&str]| -> Value {
        let out = dir.join(name);
        sim_scenes(&out, "1", &[&["--no-pictures"], extra].concat());
        read(&out.join("summary.json"))["config"]["veto_class"].clone()
    };
    let p = params.to_str().unwrap();
    let file = recorded("file", &["--params", p]);
    assert_eq!(
        (&file["class"], &file["share"]),
        (&json!("big_rock"), &json!(0.25))
    );
    assert_eq!(
        recorded("flag", &["--params", p, "--veto-class", "off"]),
        Value::Null
    );
    let default = recorded("default", &[]);
    assert_eq!(
        (&default["class"], &default["share"]),
        (&json!("sand"), &json!(0.5))
    );
    // The measured semantic veto is on by default (0.9 as Q15: 29491 / 32768), and `off`
    // turns it off.
    let sem = |name: &str| -> Value {
        read(&dir.join(name).join("summary.json"))["config"]["veto_semantic"].clone()
    };
    let d = sem("default");
    assert_eq!(
        (&d["threshold"], &d["floor"]),
        (&json!(29491.0 / 32768.0), &json!(1.0))
    );
    let _ = recorded("sem_off", &["--veto-semantic", "off"]);
    assert_eq!(sem("sem_off"), Value::Null);
    // It is the pipeline's: a params file's `semantic_veto` sets it, the flag wins over it.
    let sem_params = dir.join("sem.yaml");
    std::fs::write(
        &sem_params,
        "regolith_node:\n  ros__parameters:\n    semantic_veto:\n      threshold: 0.75\n      floor: 0.5\n",
    )
    .unwrap();
    let sp = sem_params.to_str().unwrap();
    let _ = recorded("sem_file", &["--params", sp]);
    assert_eq!(
        sem("sem_file"),
        json!({"threshold": 24576.0 / 32768.0, "floor": 0.5})
    );
    let _ = recorded("sem_flag", &["--params", sp, "--veto-semantic", "0.95"]);
    assert_eq!(
        sem("sem_flag"),
        json!({"threshold": 31130.0 / 32768.0, "floor": 1.0})
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--working-size` and `--model`: the pipeline runs at the working size with the given
/// blob (the 32x32 two-head golden UNet here), the summary records both; 128 without
/// `--model` runs the embedded flight-size model; a working size the model does not take,
/// or one that does not divide the render size, is refused with a message that says so.
#[test]
fn working_size_runs_the_given_model_and_mismatches_are_refused() {
    let dir = std::env::temp_dir().join(format!("regolith-sim-ws-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/unet_tiny_2head.rgm");
    let model = model.to_str().unwrap();
    let out = dir.join("small");
    sim_scenes(
        &out,
        "1",
        &["--no-pictures", "--working-size", "32", "--model", model],
    );
    let s = read(&out.join("summary.json"));
    assert_eq!(s["config"]["working_size"], json!(32));
    assert_eq!(s["config"]["model"], json!(model));
    assert_eq!(s["scenes"], json!(1), "the scene ran");
    assert!(s["frames_processed"].as_u64().unwrap() > 0);
    // Without --model, 128 runs the embedded flight-size model.
    let flight = dir.join("flight");
    sim_scenes(&flight, "1", &["--no-pictures", "--working-size", "128"]);
    let s = read(&flight.join("summary.json"));
    assert_eq!(s["config"]["model"], json!("embedded appearance_mt8_128"));
    assert_eq!(s["config"]["working_size"], json!(128));
    assert!(s["frames_processed"].as_u64().unwrap() > 0);
    let refused = |extra: &[&str]| -> String {
        let o = sim_command(
            &dir.join("refused"),
            "1",
            &[&["--no-pictures"], extra].concat(),
        )
        .output()
        .unwrap();
        assert!(!o.status.success(), "{extra:?} was accepted");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // 128 has its embedded flight-size model; 64 has none, so the default is refused.
    let e = refused(&["--render-size", "256", "--working-size", "64"]);
    assert!(
        e.contains("256x256x3 input") && e.contains("64x64x3"),
        "{e}"
    );
    let e = refused(&["--render-size", "300", "--working-size", "128"]);
    assert!(e.contains("multiple of --working-size 128"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
