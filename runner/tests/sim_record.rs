//! `regolith sim --record`: the bag of a traverse holds one camera frame, grid, map and plan per
//! view (a step's travel frame and its near-field look), and replaying its camera frames through `regolith bag` gives back, cell for cell, the
//! hybrid grids the rover planned with (the class and semantic vetoes included), and its tf gives back the rover's world map.

use regolith_bag::messages::nav_msgs::{OccupancyGrid, Path as NavPath};
use regolith_bag::messages::sensor_msgs::Image;
use regolith_bag::messages::tf2_msgs::TFMessage;
use regolith_bag::read::InputBag;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

const LIMIT: u64 = 1 << 30;

fn regolith(args: &[&str], paths: &[&Path]) {
    let st = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args(args)
        .args(paths)
        .status()
        .unwrap();
    assert!(st.success(), "regolith {args:?} failed");
}

#[test]
fn a_recorded_traverse_replays_to_the_grids_the_rover_planned_with() {
    let dir = std::env::temp_dir().join(format!("regolith-sim-record-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run");
    regolith(
        &[
            "sim",
            "--scenes",
            "1",
            "--seed",
            "11",
            "--render-size",
            "256",
            "--min-distance",
            "5",
            "--max-distance",
            "7",
            "--quiet",
            "--no-pictures",
            "--record",
            // The near-field look is on (the default): its frames are recorded too. `regolith
            // bag` folds every view by the map's update rule, so the look is folded by it here
            // as well (the default `raise` would keep cells a look priced cheaper).
            "--near-look-fold",
            "update",
            // The default class and semantic vetoes are the pipeline's own
            // (PipelineSettings::DEFAULT, as `regolith bag` uses): the grid folded in is the
            // pipeline's hybrid grid, which is what `regolith bag` writes and folds.
            "--out",
        ],
        &[&out],
    );
    let scene: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("scenes/scene_00000.json")).unwrap(),
    )
    .unwrap();
    assert!(
        scene.get("skipped").is_none(),
        "scene 0 of seed 11 was skipped"
    );
    let frames = scene["frames"].as_u64().unwrap() as usize;
    let looks = scene["near_looks"].as_u64().unwrap() as usize;
    assert!(
        looks > 0 && frames > looks,
        "{frames} frames, {looks} near looks"
    );
    let bag_path = out.join("bags/scene_00000.mcap");
    let bag = InputBag::open_all(&bag_path, LIMIT).unwrap();
    let rgb = bag
        .messages::<Image>("/camera/color/image_raw", "rgb")
        .unwrap();
    let depth = bag
        .messages::<Image>("/camera/depth/image_raw", "depth")
        .unwrap();
    let tf = bag.messages::<TFMessage>("/tf", "tf").unwrap();
    let grids = bag
        .messages::<OccupancyGrid>("/regolith/hybrid_grid", "grid")
        .unwrap();
    let maps = bag
        .messages::<OccupancyGrid>("/regolith/map", "map")
        .unwrap();
    let plans = bag.messages::<NavPath>("/regolith/plan", "plan").unwrap();
    for n in [
        rgb.len(),
        depth.len(),
        tf.len(),
        grids.len(),
        maps.len(),
        plans.len(),
    ] {
        assert_eq!(n, frames);
    }
    // The mast moves: every /tf message carries `odom -> base_link` and the camera
    // mounting, which takes exactly two values (the travel tilt and the near look's), the
    // near one on `looks` frames: the first look of a step half a second after its travel
    // frame, a further one 0.1 s after the one before.
    let mut mounts: Vec<([f64; 4], usize)> = Vec::new();
    for (_, t) in &tf {
        assert_eq!(t.transforms.len(), 2);
        assert_eq!(t.transforms[0].child_frame_id, "base_link");
        assert_eq!(t.transforms[1].header.frame_id, "base_link");
        let q = t.transforms[1].transform.rotation;
        let q = [q.x, q.y, q.z, q.w];
        match mounts.iter_mut().find(|(m, _)| *m == q) {
            Some((_, n)) => *n += 1,
            None => mounts.push((q, 1)),
        }
    }
    mounts.sort_by_key(|&(_, n)| std::cmp::Reverse(n));
    assert_eq!(mounts.len(), 2, "{mounts:?}");
    assert_eq!(mounts[1].1, looks);
    let ns = |t: &TFMessage| t.transforms[0].header.stamp.to_nanos().unwrap();
    let start = ns(&tf[0].1);
    let offsets: Vec<u64> = tf
        .iter()
        .map(|(_, t)| (ns(t) - start) % 1_000_000_000)
        .collect();
    let late = offsets.iter().filter(|&&o| o >= 500_000_000).count();
    assert_eq!(late, looks);
    assert!(
        offsets
            .iter()
            .all(|&o| o == 0 || (o >= 500_000_000 && (o - 500_000_000) % 100_000_000 == 0)),
        "{offsets:?}"
    );
    // Each plan starts in the rover's cell: within a cell diagonal of the recorded pose.
    for ((_, plan), (_, t)) in plans.iter().zip(&tf) {
        let Some(first) = plan.poses.first() else {
            continue;
        };
        let p = t.transforms[0].transform.translation;
        let d = (first.pose.position.x - p.x).hypot(first.pose.position.y - p.y);
        assert!(d <= 0.0708, "plan starts {d} m from the rover");
    }
    // The world map only gains knowledge: a cell once known stays known.
    for w in maps.windows(2) {
        let (a, b) = (&w[0].1.data, &w[1].1.data);
        assert!(a.iter().zip(b).all(|(&x, &y)| x == -1 || y != -1));
    }
    // Replay the camera frames through the bag path, the world map fed by the bag's tf on
    // the rover's map geometry: the same hybrid grids, and the same world map.
    let replay = dir.join("replay.mcap");
    regolith(
        &[
            "bag",
            "--world-map",
            "odom",
            "--world-origin=-20,-20",
            "--world-size-m",
            "40",
            "--out",
        ],
        &[&replay, &bag_path],
    );
    let again = InputBag::open_all(&replay, LIMIT).unwrap();
    let replayed = again
        .messages::<OccupancyGrid>("/regolith/hybrid_grid", "grid")
        .unwrap();
    assert_eq!(replayed.len(), frames);
    for ((_, a), (_, b)) in grids.iter().zip(&replayed) {
        assert_eq!(a.info, b.info);
        assert_eq!(a.header.stamp, b.header.stamp);
        assert_eq!(a.data, b.data);
    }
    let replayed_maps = again
        .messages::<OccupancyGrid>("/regolith/map", "map")
        .unwrap();
    assert_eq!(replayed_maps.len(), frames);
    for ((_, a), (_, b)) in maps.iter().zip(&replayed_maps) {
        assert_eq!(a.info, b.info);
        assert_eq!(a.header, b.header);
        // The pose comes back through tf's quaternion and f64 translation, so a heading can
        // round to a neighbouring binary angle: allow a few cells at footprint edges.
        let differ = a.data.iter().zip(&b.data).filter(|(x, y)| x != y).count();
        assert!(
            differ * 1000 <= a.data.len(),
            "{differ} of {} cells differ",
            a.data.len()
        );
    }
    // The same world map from a params file's `world_map.*` keys instead of the flags.
    let params = dir.join("world.yaml");
    std::fs::write(
        &params,
        "regolith_node:\n  ros__parameters:\n    world_map:\n      frame: odom\n      \
         origin: [-20, -20]\n      size_m: 40.0\n",
    )
    .unwrap();
    let from_file = dir.join("from_file.mcap");
    let st = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .arg("bag")
        .arg("--params")
        .arg(&params)
        .arg("--out")
        .arg(&from_file)
        .arg(&bag_path)
        .status()
        .unwrap();
    assert!(st.success());
    let file_maps = InputBag::open_all(&from_file, LIMIT)
        .unwrap()
        .messages::<OccupancyGrid>("/regolith/map", "map")
        .unwrap();
    assert_eq!(file_maps.len(), frames);
    for ((_, a), (_, b)) in replayed_maps.iter().zip(&file_maps) {
        assert_eq!((&a.header, &a.info, &a.data), (&b.header, &b.info, &b.data));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
