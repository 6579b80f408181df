//! Per-scene results and the run summary. The summary is a function of the scene files
//! alone (sorted by scene index), so merging the shards of a run gives the summary of the
//! whole run; only `time_per_frame_ms` depends on the machine.

use crate::drive::{EndReason, Traverse};
use crate::scenario::Scenario;
use crate::truth::Hazard;
use serde_json::{json, Value};

/// The JSON of one scene's traverse (`DIR/scenes/scene_NNNNN.json`).
pub fn scene_json(
    scene: usize,
    scene_seed: u64,
    mode: &str,
    s: &Scenario,
    t: &Traverse,
    render_ms: f64,
) -> Value {
    let reached = t.end == EndReason::Goal;
    let counts = t.hazard_entries();
    let total: u32 = counts.iter().sum();
    let by_type: serde_json::Map<String, Value> = Hazard::ALL
        .iter()
        .zip(counts)
        .map(|(h, n)| (h.name().to_string(), json!(n)))
        .collect();
    let entries: Vec<Value> = t
        .entries
        .iter()
        .map(|e| {
            json!({
                "step": e.step,
                "at": [e.at.0, e.at.1],
                "type": e.hazard.name(),
                "map_cost": match e.map_cost {
                    Some(c) if c.is_known() => json!(c.0 as f64 / 32768.0),
                    Some(_) => json!("unknown"),
                    None => Value::Null,
                },
                "range_m": e.range_m,
                "nearest_view_m": e.nearest_view_m,
            })
        })
        .collect();
    json!({
        "scene": scene,
        "scene_seed": scene_seed,
        "mode": mode,
        "start": [s.start.0, s.start.1, s.start.2],
        "goal": [s.goal.0, s.goal.1],
        "straight_m": s.straight_m(),
        "end": t.end.name(),
        "reached": reached,
        "success": reached && total == 0,
        "frames": t.frames,
        "turns_in_place": t.turns_in_place,
        "near_looks": t.near_looks,
        "hazard_entries_total": total,
        "hazard_entries": by_type,
        "entries": entries,
        "driven_m": t.driven_m,
        "oracle_m": t.oracle_m,
        "path_length_ratio_to_oracle": if reached && t.oracle_m > 0.0 { json!(t.driven_m / t.oracle_m) } else { Value::Null },
        "time_ms": { "render": render_ms, "perception": t.perception_ms, "planning": t.planning_ms },
    })
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    })
}

/// The summary of a run from its scene JSONs (any order; sorted here by scene).
pub fn summary(mode: &str, seed: u64, scenes: &[Value]) -> Value {
    let mut s: Vec<&Value> = scenes.iter().collect();
    s.sort_by_key(|v| v["scene"].as_u64().unwrap_or(u64::MAX));
    let skipped: Vec<u64> = s
        .iter()
        .filter(|v| v.get("skipped").is_some())
        .filter_map(|v| v["scene"].as_u64())
        .collect();
    s.retain(|v| v.get("skipped").is_none());
    let n = s.len();
    let count = |k: &str| s.iter().filter(|v| v[k].as_bool() == Some(true)).count();
    let sum_u = |f: &dyn Fn(&Value) -> u64| s.iter().map(|v| f(v)).sum::<u64>();
    let frames = sum_u(&|v| v["frames"].as_u64().unwrap_or(0));
    let by_type: serde_json::Map<String, Value> = Hazard::ALL
        .iter()
        .map(|h| {
            (
                h.name().to_string(),
                json!(sum_u(&|v| v["hazard_entries"][h.name()]
                    .as_u64()
                    .unwrap_or(0))),
            )
        })
        .collect();
    let ratios: Vec<f64> = s
        .iter()
        .filter_map(|v| v["path_length_ratio_to_oracle"].as_f64())
        .collect();
    let per_frame = |k: &str| {
        let t: f64 = s
            .iter()
            .map(|v| v["time_ms"][k].as_f64().unwrap_or(0.0))
            .sum();
        if frames > 0 {
            t / frames as f64
        } else {
            0.0
        }
    };
    let mut ends = serde_json::Map::new();
    for v in &s {
        let e = v["end"].as_str().unwrap_or("?").to_string();
        let c = ends.get(&e).and_then(Value::as_u64).unwrap_or(0);
        ends.insert(e, json!(c + 1));
    }
    let mut calibration = json!({});
    for v in &s {
        crate::calibration::add(&mut calibration, &v["calibration"]);
    }
    // What the map said where the rover entered: never seen, cheap, costly, or a hazard
    // (then the drive cut a corner or the inflation was too small).
    let mut by_map = [0u64; 4];
    for v in &s {
        let lethal = v["config"]["lethal"].as_f64().unwrap_or(0.9);
        for e in v["entries"].as_array().into_iter().flatten() {
            let k = match e["map_cost"].as_f64() {
                None => 0,
                Some(c) if c < 0.5 => 1,
                Some(c) if c < lethal => 2,
                Some(_) => 3,
            };
            by_map[k] += 1;
        }
    }
    let rate = |c: usize| if n > 0 { c as f64 / n as f64 } else { 0.0 };
    json!({
        "mode": mode,
        "seed": seed,
        "config": s.first().map(|v| v["config"].clone()).unwrap_or(Value::Null),
        "scenes": n,
        "scenes_skipped": skipped,
        "success_rate": rate(count("success")),
        "reached_rate": rate(count("reached")),
        "hazard_entries_total": sum_u(&|v| v["hazard_entries_total"].as_u64().unwrap_or(0)),
        "hazard_entries": by_type,
        "ends": ends,
        "entries_by_map": {
            "unknown": by_map[0], "below_0_5": by_map[1], "below_lethal": by_map[2], "lethal": by_map[3],
        },
        "path_length_ratio_to_oracle": {
            "median": median(ratios.clone()),
            "per_scene": s.iter().map(|v| v["path_length_ratio_to_oracle"].clone()).collect::<Vec<_>>(),
        },
        "frames_processed": frames,
        "near_looks": sum_u(&|v| v["near_looks"].as_u64().unwrap_or(0)),
        "time_per_frame_ms": { "render": per_frame("render"), "perception": per_frame("perception"), "planning": per_frame("planning") },
        "calibration": crate::calibration::describe(&calibration),
        // Without the histograms: the summary's calibration holds their sum.
        "per_scene": s.iter().map(|v| {
            let mut v = (*v).clone();
            if let Some(o) = v.as_object_mut() {
                o.remove("calibration");
            }
            v
        }).collect::<Vec<_>>(),
    })
}
