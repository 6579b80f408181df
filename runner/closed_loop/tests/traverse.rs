//! The closed loop on synthetic terrain with a perfect forward-looking sensor: it reaches
//! the goal on open ground, refuses to drive through a wall of rocks, takes the gap in a
//! wall, and its summary does not depend on how the scenes were split.

use regolith_closed_loop::drive::{
    drive, drive_observed, near_look_heading, oracle, oracle_costs, pose2, EndReason, Look,
    LoopConfig, NearAim, StepRecord, Views, MAX_LOOKS, NEAR_LOOK_APART_DEG,
};
use regolith_closed_loop::nearest_view::NearestView;
use regolith_closed_loop::scenario::{draw, Scenario};
use regolith_closed_loop::summary::{scene_json, summary};
use regolith_closed_loop::truth::{Hazard, Truth};
use regolith_core::cost::Cost;
use serde_json::Value;

/// Flat soil with an optional rock wall at 0 <= x < 0.4, except a gap `gap.0 <= y < gap.1`,
/// and an optional rock disc (centre, radius).
struct Field {
    wall: bool,
    gap: (f64, f64),
    disc: Option<((f64, f64), f64)>,
}

impl Field {
    /// Open ground.
    const OPEN: Field = Field {
        wall: false,
        gap: (0.0, 0.0),
        disc: None,
    };
    /// The wall with a gap (`(99.0, 99.0)`: none).
    fn wall(gap: (f64, f64)) -> Field {
        Field {
            wall: true,
            gap,
            ..Field::OPEN
        }
    }
    /// Open ground with one rock disc.
    fn disc(centre: (f64, f64), r: f64) -> Field {
        Field {
            disc: Some((centre, r)),
            ..Field::OPEN
        }
    }
}

impl Truth for Field {
    fn hazard_at(&self, x: f64, y: f64) -> Option<Hazard> {
        let in_wall =
            self.wall && (0.0..0.4).contains(&x) && !(self.gap.0..self.gap.1).contains(&y);
        let in_disc = self
            .disc
            .is_some_and(|((cx, cy), r)| (x - cx).hypot(y - cy) < r);
        (in_wall || in_disc).then_some(Hazard::BigRock)
    }
    fn slope_deg_at(&self, _: f64, _: f64) -> f64 {
        0.0
    }
    fn semantic_at(&self, x: f64, y: f64) -> u8 {
        if self.hazard_at(x, y).is_some() {
            3
        } else {
            0
        }
    }
    fn bounds(&self) -> (f64, f64, f64, f64) {
        (-10.0, 10.0, -10.0, 10.0)
    }
}

/// A perfect sensor: the local cells at `(lx, ly)` (metres, base_link) that `sees` keeps get
/// the true cost (rock 1.0, soil 0.1), everything else unknown.
fn sense(
    truth: &Field,
    cfg: &LoopConfig,
    pose: (f64, f64, f64),
    sees: &dyn Fn(f64, f64) -> bool,
) -> Vec<Cost> {
    let g = cfg.grid;
    let res = g.resolution_mm as f64 / 1000.0;
    let (s, c) = pose.2.to_radians().sin_cos();
    let mut out = vec![Cost::UNKNOWN; g.cells()];
    for row in 0..g.cells_y as usize {
        for col in 0..g.cells_x as usize {
            let lx = (col as f64 + 0.5) * res - g.cells_x as f64 * res / 2.0;
            let ly = (row as f64 + 0.5) * res - g.cells_y as f64 * res / 2.0;
            if !sees(lx, ly) {
                continue;
            }
            let (wx, wy) = (pose.0 + c * lx - s * ly, pose.1 + s * lx + c * ly);
            let rock = (-2..=2).any(|j| {
                (-2..=2).any(|i| {
                    truth
                        .hazard_at(wx + i as f64 * 0.02, wy + j as f64 * 0.02)
                        .is_some()
                })
            });
            out[row * g.cells_x as usize + col] = if rock { Cost::ONE } else { Cost(3277) };
        }
    }
    out
}

/// A perfect forward camera: cells 1-8 m ahead within +-22.5 deg.
fn perceive(truth: &Field, cfg: &LoopConfig, pose: (f64, f64, f64)) -> Vec<Cost> {
    sense(truth, cfg, pose, &|lx, ly| {
        (1.0..=8.0).contains(&lx) && ly.abs() <= lx * 22.5f64.to_radians().tan()
    })
}

fn run(truth: &Field, s: &Scenario) -> regolith_closed_loop::drive::Traverse {
    let cfg = LoopConfig::for_bounds(truth.bounds());
    let o = oracle(&oracle_costs(truth, &cfg), &cfg, s).unwrap_or((Vec::new(), 0.0));
    let mut p = |_: usize, pose, _| Ok(perceive(truth, &cfg, pose).into());
    drive(truth, &cfg, s, o, &[5], &mut p).unwrap()
}

const ACROSS: Scenario = Scenario {
    start: (-6.0, 0.0, 0.0),
    goal: (6.0, 0.0),
};

#[test]
fn open_ground_reaches_the_goal_on_a_near_straight_line() {
    let t = run(&Field::OPEN, &ACROSS);
    assert_eq!(t.end, EndReason::Goal);
    assert_eq!(t.hazard_entries(), [0, 0, 0]);
    assert!(t.driven_m < 12.0 * 1.05, "driven {} m", t.driven_m);
    assert!((t.oracle_m - 12.0).abs() < 0.2, "oracle {} m", t.oracle_m);
    assert_eq!(t.snapshots.len(), 1);
}

#[test]
fn a_wall_of_rocks_stops_the_rover_before_it() {
    let t = run(&Field::wall((99.0, 99.0)), &ACROSS);
    assert_eq!(t.end, EndReason::NoPath);
    assert_eq!(t.hazard_entries(), [0, 0, 0]);
    let last = *t.driven.last().unwrap();
    assert!(last.0 < -0.3, "stopped at {last:?}");
    // It saw the wall: the map holds lethal cells along x = 0.
    assert!(
        t.map
            .iter()
            .filter(|c| c.is_known() && c.0 >= 29_491)
            .count()
            > 20
    );
}

#[test]
fn a_gap_in_the_wall_is_found_and_taken() {
    let truth = Field::wall((3.0, 5.0));
    let t = run(&truth, &ACROSS);
    assert_eq!(
        t.end,
        EndReason::Goal,
        "ended {:?} at {:?}",
        t.end,
        t.driven.last()
    );
    assert_eq!(t.hazard_entries(), [0, 0, 0]);
    // It crossed x = 0 inside the gap.
    let crossing = t
        .driven
        .windows(2)
        .find(|w| w[0].0 < 0.2 && w[1].0 >= 0.2)
        .unwrap();
    assert!(
        (3.0..5.0).contains(&crossing[1].1),
        "crossed at {crossing:?}"
    );
    assert!(t.driven_m > t.oracle_m * 0.95);
}

#[test]
fn draws_are_deterministic_in_range_and_on_safe_ground() {
    let truth = Field::wall((3.0, 5.0));
    for seed in 0..20u64 {
        let a = draw(&truth, seed, 0, 5.0, 9.0).unwrap();
        assert_eq!(Some(a), draw(&truth, seed, 0, 5.0, 9.0));
        assert!((5.0..=9.0).contains(&a.straight_m()));
        assert!(truth.hazard_at(a.start.0, a.start.1).is_none());
        assert!(truth.hazard_at(a.goal.0, a.goal.1).is_none());
    }
}

#[test]
fn the_summary_is_the_same_for_any_split_of_the_scenes() {
    let truth = Field::wall((3.0, 5.0));
    let cfg = LoopConfig::for_bounds(truth.bounds());
    let costs = oracle_costs(&truth, &cfg);
    let scenes: Vec<Value> = (0..4)
        .map(|i| {
            let s = draw(&truth, i, 0, 5.0, 9.0).unwrap();
            let o = oracle(&costs, &cfg, &s).unwrap();
            let mut p = |_: usize, pose, _| Ok(perceive(&truth, &cfg, pose).into());
            let t = drive(&truth, &cfg, &s, o, &[], &mut p).unwrap();
            scene_json(i as usize, i, "hybrid", &s, &t, 0.0)
        })
        .collect();
    let strip = |mut v: Value| {
        v.as_object_mut().unwrap().remove("time_per_frame_ms");
        for s in v["per_scene"].as_array_mut().unwrap() {
            s.as_object_mut().unwrap().remove("time_ms");
        }
        v
    };
    let whole = strip(summary("hybrid", 1, &scenes));
    let reordered: Vec<Value> = [3, 1, 0, 2].iter().map(|&i| scenes[i].clone()).collect();
    assert_eq!(whole, strip(summary("hybrid", 1, &reordered)));
    assert_eq!(whole["scenes"], 4);
    let reached = scenes.iter().filter(|v| v["reached"] == true).count();
    assert_eq!(
        whole["reached_rate"].as_f64().unwrap(),
        reached as f64 / 4.0
    );
}

#[test]
fn a_blind_rover_enters_the_wall_and_the_log_says_the_map_never_saw_it() {
    let truth = Field::wall((99.0, 99.0));
    let cfg = LoopConfig::for_bounds(truth.bounds());
    // Sees nothing: every cell stays unknown, which the planner may cross at its cost.
    let mut blind = |_: usize, _, _| Ok(vec![Cost::UNKNOWN; cfg.grid.cells()].into());
    let t = drive(&truth, &cfg, &ACROSS, (Vec::new(), 0.0), &[], &mut blind).unwrap();
    assert_eq!(t.end, EndReason::Goal);
    // Straight through the 0.4 m wall: one rock entry, on the wall, logged as unseen.
    assert_eq!(t.hazard_entries(), [1, 0, 0]);
    assert_eq!(t.entries.len(), 1);
    let e = t.entries[0];
    assert_eq!(e.hazard, Hazard::BigRock);
    assert!((0.0..0.4).contains(&e.at.0) && e.at.1.abs() < 0.2, "{e:?}");
    assert_eq!(e.map_cost, Some(Cost::UNKNOWN));
    assert!(e.range_m <= cfg.step_m + 1e-9);
    // The scene file carries the log.
    let v = scene_json(0, 0, "hybrid", &ACROSS, &t, 0.0);
    assert_eq!(v["entries"][0]["type"], "big_rock");
    assert_eq!(v["entries"][0]["map_cost"], "unknown");
    // The perfect sensor of the other tests enters nothing, so it logs nothing.
    let seen = run(&truth, &ACROSS);
    assert!(seen.entries.is_empty());
}

/// The rover's goal seen as a rock from afar (a false positive that clears, as the real head's
/// do, once the goal is within 5 m): without the goal approach the run ends at the first
/// frame that sees it; with it the rover keeps driving, re-images the goal and reaches it.
#[test]
fn a_goal_mapped_blocked_by_mistake_is_approached_and_reached() {
    let truth = Field::OPEN;
    let phantom = Field::disc(ACROSS.goal, 0.3);
    let cfg = LoopConfig::for_bounds(truth.bounds());
    let o = oracle(&oracle_costs(&truth, &cfg), &cfg, &ACROSS).unwrap();
    let far = |p: (f64, f64, f64)| (p.0 - ACROSS.goal.0).hypot(p.1 - ACROSS.goal.1) > 5.0;
    let mut seen = |_: usize, p: (f64, f64, f64), _| {
        Ok(perceive(if far(p) { &phantom } else { &truth }, &cfg, p).into())
    };
    let no_approach = LoopConfig {
        goal_approach_m: 0.0,
        ..cfg
    };
    let stop = drive(&truth, &no_approach, &ACROSS, o.clone(), &[], &mut seen).unwrap();
    assert_eq!(stop.end, EndReason::GoalBlocked);
    // It stopped at the first frame that saw the phantom (the sensor reaches 8 m).
    let last = *stop.driven.last().unwrap();
    assert!((last.0 - ACROSS.goal.0).hypot(last.1 - ACROSS.goal.1) > 5.0);
    let mut seen = |_: usize, p: (f64, f64, f64), _| {
        Ok(perceive(if far(p) { &phantom } else { &truth }, &cfg, p).into())
    };
    let t = drive(&truth, &cfg, &ACROSS, o, &[], &mut seen).unwrap();
    assert_eq!(t.end, EndReason::Goal, "ended at {:?}", t.driven.last());
    assert!(t.frames > 5);
    assert!(t.entries.is_empty());
}

/// A goal inside a real rock: the rover drives to the open cell nearest it, re-images for the
/// map's hold count, and ends `GoalBlocked` there without entering the rock.
#[test]
fn a_goal_inside_a_rock_is_approached_and_given_up_without_an_entry() {
    let truth = Field::disc(ACROSS.goal, 0.6);
    let cfg = LoopConfig::for_bounds(truth.bounds());
    let mut p = |_: usize, pose, _| Ok(perceive(&truth, &cfg, pose).into());
    let t = drive(&truth, &cfg, &ACROSS, (Vec::new(), 0.0), &[], &mut p).unwrap();
    assert_eq!(t.end, EndReason::GoalBlocked);
    assert!(t.entries.is_empty(), "{:?}", t.entries);
    let last = *t.driven.last().unwrap();
    let d = (last.0 - ACROSS.goal.0).hypot(last.1 - ACROSS.goal.1);
    // Outside the rock and its inflation, within the approach radius.
    assert!(
        d > 0.6 && d <= cfg.goal_approach_m + 0.1,
        "ended {d} m from the goal"
    );
    // It stood and re-imaged before giving up: the last hold_frames + 1 frames add no
    // distance.
    let k = cfg.map.hold_frames as usize;
    let tail = &t.driven[t.driven.len() - 1 - k..];
    assert!(tail.iter().all(|&q| q == last), "{tail:?}");
}

/// A rover whose primary camera sees nothing but whose secondary view (a perfect hazard
/// camera, 0.5-2 m all round) fills the never-seen cells: it stops before the wall instead of
/// entering it as the blind rover does.
#[test]
fn a_secondary_view_fills_the_blind_map_and_keeps_the_rover_out_of_the_wall() {
    let truth = Field::wall((99.0, 99.0));
    let cfg = LoopConfig::for_bounds(truth.bounds());
    let g = cfg.grid;
    let near = |pose: (f64, f64, f64)| {
        sense(&truth, &cfg, pose, &|lx, ly| {
            (0.5..=2.0).contains(&lx.hypot(ly))
        })
    };
    let mut p = |_: usize, pose, _| {
        Ok(Views {
            primary: vec![Cost::UNKNOWN; g.cells()],
            fill: Some(near(pose)),
        })
    };
    let t = drive(&truth, &cfg, &ACROSS, (Vec::new(), 0.0), &[], &mut p).unwrap();
    assert!(t.entries.is_empty(), "{:?}", t.entries);
    assert_eq!(t.end, EndReason::NoPath);
    let last = *t.driven.last().unwrap();
    assert!(last.0 < -0.3, "stopped at {last:?}");
}

/// A rover set down facing away from its goal turns in place and looks before it drives
/// (never more than MAX_LOOKS turns in a row); with the rule off (the default) it drives off
/// at once, blind.
#[test]
fn a_rover_facing_away_from_the_goal_looks_before_it_turns() {
    let truth = Field::OPEN;
    let away = Scenario {
        start: (-6.0, 0.0, 180.0),
        goal: (6.0, 0.0),
    };
    let cfg = LoopConfig {
        turn_look_deg: 45.0,
        ..LoopConfig::for_bounds(truth.bounds())
    };
    let mut poses = Vec::new();
    let mut p = |_: usize, pose: (f64, f64, f64), _| {
        poses.push(pose);
        Ok(perceive(&truth, &cfg, pose).into())
    };
    let t = drive(&truth, &cfg, &away, (Vec::new(), 0.0), &[], &mut p).unwrap();
    assert_eq!(t.end, EndReason::Goal);
    assert!(t.turns_in_place >= 1);
    // The first step turned on the spot; the second frame faces the goal (the heading of
    // the plan's first cell half a metre out).
    assert_eq!(t.driven[1], t.driven[0]);
    assert!(
        poses[1].2.abs() < 30.0,
        "second frame heading {}",
        poses[1].2
    );
    // Never more than MAX_LOOKS turns in a row.
    let k = MAX_LOOKS as usize + 2;
    for w in t.driven.windows(k) {
        assert!(w.iter().any(|&q| q != w[0]), "{w:?}");
    }
    let off = LoopConfig::for_bounds(truth.bounds());
    let mut p = |_: usize, pose, _| Ok(perceive(&truth, &off, pose).into());
    let blind = drive(&truth, &off, &away, (Vec::new(), 0.0), &[], &mut p).unwrap();
    assert_eq!(blind.turns_in_place, 0);
    assert_ne!(blind.driven[1], blind.driven[0]);
}

/// A perfect mast looking down: cells 0.25-2.3 m ahead within +-22.5 deg.
fn perceive_near(truth: &Field, cfg: &LoopConfig, pose: (f64, f64, f64)) -> Vec<Cost> {
    sense(truth, cfg, pose, &|lx, ly| {
        (0.25..=2.3).contains(&lx) && ly.abs() <= (lx + 0.5) * 22.5f64.to_radians().tan()
    })
}

/// A rock 0.5-0.9 m ahead of the start, inside the travel view's blind zone (it starts 1 m
/// out): without the near-field look the rover drives into it, logged as never seen; with it
/// the first step looks down, maps the rock and drives round it. Looks come only where the
/// step crosses unseen ground: after the start, driving straight, the travel frames have
/// seen every step before it is driven.
#[test]
fn the_near_look_sees_a_rock_under_the_travel_view_and_the_rover_avoids_it() {
    let truth = Field::disc((-5.3, 0.0), 0.2);
    let base = LoopConfig::for_bounds(truth.bounds());
    let mut p = |_: usize, pose, look| {
        assert_eq!(look, Look::Mast, "near look while off");
        Ok(perceive(&truth, &base, pose).into())
    };
    let blind = drive(&truth, &base, &ACROSS, (Vec::new(), 0.0), &[], &mut p).unwrap();
    assert_eq!(blind.hazard_entries(), [1, 0, 0]);
    assert_eq!(blind.entries[0].map_cost, Some(Cost::UNKNOWN));
    assert_eq!(blind.near_looks, 0);

    let cfg = LoopConfig {
        near_look: true,
        ..base
    };
    let mut looks = Vec::new();
    let mut p = |step: usize, pose: (f64, f64, f64), look| {
        looks.push((step, look, pose));
        Ok(match look {
            Look::Mast => perceive(&truth, &cfg, pose),
            Look::Near => perceive_near(&truth, &cfg, pose),
        }
        .into())
    };
    let t = drive(&truth, &cfg, &ACROSS, (Vec::new(), 0.0), &[], &mut p).unwrap();
    assert_eq!(t.end, EndReason::Goal);
    assert!(t.entries.is_empty(), "{:?}", t.entries);
    assert!(t.near_looks >= 1);
    assert_eq!(
        t.frames,
        t.near_looks + looks.iter().filter(|l| l.1 == Look::Mast).count()
    );
    // The first step looked down, from where it stood, toward its step.
    let first = looks.iter().find(|l| l.1 == Look::Near).unwrap();
    assert_eq!(first.0, 1);
    assert_eq!((first.2 .0, first.2 .1), (ACROSS.start.0, ACROSS.start.1));
    assert!(first.2 .2.abs() < 60.0, "panned to {}", first.2 .2);
    // Open ground beyond the start is seen before it is driven: few looks after step 2.
    let late = looks
        .iter()
        .filter(|l| l.1 == Look::Near && l.0 > 2)
        .count();
    assert!(late <= 2, "{late} near looks after step 2: {looks:?}");
}

/// A near look folded as a second opinion (`near_look_raises`) never lowers a cell of the
/// map, while by the update rule a near view cheaper than the travel view does.
#[test]
fn a_raising_near_look_never_lowers_the_map() {
    let truth = Field::disc((-5.3, 0.0), 0.2);
    let base = LoopConfig {
        near_look: true,
        ..LoopConfig::for_bounds(truth.bounds())
    };
    // Cells the near look made cheaper than they were just before it.
    let lowered = |raises: bool| -> usize {
        let cfg = LoopConfig {
            near_look_raises: raises,
            ..base
        };
        // The near view prices what it sees at a third of its cost (known cells stay known).
        let mut p = |_: usize, pose, look| {
            Ok(match look {
                Look::Mast => perceive(&truth, &cfg, pose),
                Look::Near => perceive_near(&truth, &cfg, pose)
                    .into_iter()
                    .map(|c| if c.is_known() { Cost(c.0 / 3) } else { c })
                    .collect(),
            }
            .into())
        };
        let mut before: Vec<Cost> = Vec::new();
        let mut lowered = 0;
        let mut looks = 0;
        let mut observe = |r: &StepRecord<'_>| {
            if r.look == Look::Near {
                looks += 1;
                lowered += before
                    .iter()
                    .zip(r.map)
                    .filter(|(a, b)| a.is_known() && b.0 < a.0)
                    .count();
            }
            before = r.map.to_vec();
            Ok(())
        };
        drive_observed(
            &truth,
            &cfg,
            &ACROSS,
            (Vec::new(), 0.0),
            &[],
            &mut p,
            &mut observe,
        )
        .unwrap();
        assert!(looks >= 1);
        lowered
    };
    assert!(
        lowered(false) > 0,
        "the fixture must lower cells by the update rule"
    );
    assert_eq!(lowered(true), 0);
}

/// A step that bends: 0.6 m east over never-seen ground, then north over ground the travel
/// view has seen. Aimed at the step's end, the look faces north-east; aimed at the unseen
/// cells, east, where they are. A step over seen ground only calls for no look either way.
#[test]
fn the_near_look_aims_at_the_end_of_the_step_or_at_its_unseen_cells() {
    let cfg = LoopConfig {
        near_look: true,
        ..LoopConfig::for_bounds((-5.0, 5.0, -5.0, 5.0))
    };
    let m = &cfg.map;
    let cell = |x: f64, y: f64| {
        m.cell_at((x * 1000.0).round() as i64, (y * 1000.0).round() as i64)
            .unwrap()
    };
    let at = (0.05, 0.05);
    let mut path: Vec<u32> = (0..=6).map(|i| cell(0.05 + 0.1 * i as f64, 0.05)).collect();
    path.extend((1..=6).map(|j| cell(0.65, 0.05 + 0.1 * j as f64)));
    let mut costs = vec![Cost(3000); m.cells()];
    for &c in &path[..=6] {
        costs[c as usize] = Cost::UNKNOWN;
    }
    let aim = |a: NearAim, costs: &[Cost]| {
        let c = LoopConfig {
            near_look_aim: a,
            ..cfg
        };
        near_look_heading(&c, costs, &NearestView::new(c.map), &path, at)
    };
    // The step's end: 1 m along, 0.6 east then 0.4 north.
    let end = aim(NearAim::StepEnd, &costs).unwrap();
    assert!((end - 0.4f64.atan2(0.6).to_degrees()).abs() < 1e-6, "{end}");
    // The unseen cells 0.3-0.6 m east (the first ones lie under the body): due east.
    let unseen = aim(NearAim::Unseen, &costs).unwrap();
    assert!(unseen.abs() < 1e-6, "{unseen}");
    for c in costs.iter_mut() {
        *c = Cost(3000);
    }
    assert_eq!(aim(NearAim::StepEnd, &costs), None);
    assert_eq!(aim(NearAim::Unseen, &costs), None);
}

/// With a recheck range, step cells seen only from farther than it call for a look as unseen
/// ones do; seen from nearer, they do not.
#[test]
fn the_near_look_rechecks_ground_seen_only_from_far() {
    let cfg = LoopConfig {
        near_look: true,
        near_look_aim: NearAim::Unseen,
        ..LoopConfig::for_bounds((-5.0, 5.0, -5.0, 5.0))
    };
    let m = &cfg.map;
    let cell = |x: f64, y: f64| {
        m.cell_at((x * 1000.0).round() as i64, (y * 1000.0).round() as i64)
            .unwrap()
    };
    // A straight step east; every cell known.
    let path: Vec<u32> = (0..=10)
        .map(|i| cell(0.05 + 0.1 * i as f64, 0.05))
        .collect();
    let costs = vec![Cost(3000); m.cells()];
    // One view of the whole local grid from 3 m west of the rover: the step's cells were
    // seen from 3.3-4 m.
    let mut nearest = NearestView::new(cfg.map);
    let seen_all = vec![Cost(3000); cfg.grid.cells()];
    nearest
        .note(&cfg.grid, &seen_all, &pose2((-2.95, 0.05, 0.0)))
        .unwrap();
    let aim = |recheck: Option<f64>, nearest: &NearestView| {
        let c = LoopConfig {
            near_look_recheck_m: recheck,
            ..cfg
        };
        near_look_heading(&c, &costs, nearest, &path, (0.05, 0.05))
    };
    assert_eq!(aim(None, &nearest), None);
    assert_eq!(aim(Some(5.0), &nearest), None);
    let east = aim(Some(2.0), &nearest).unwrap();
    assert!(east.abs() < 1e-6, "{east}");
    // Seen again from the rover's own place: within 1 m, no look at 2 m.
    nearest
        .note(&cfg.grid, &seen_all, &pose2((0.05, 0.05, 0.0)))
        .unwrap();
    assert_eq!(aim(Some(2.0), &nearest), None);
}

/// The rock of the test above, with up to three looks a step aimed at the unseen cells: the
/// first look shows the rock, the replanned step bends round it into ground beside it that no
/// view has seen, and the mast looks there too before it drives. Looks of one step face at
/// least NEAR_LOOK_APART_DEG apart and never exceed the limit; each has its record, in order.
#[test]
fn further_looks_see_the_ground_a_step_bends_into() {
    let truth = Field::disc((-5.3, 0.0), 0.2);
    let cfg = LoopConfig {
        near_look: true,
        near_look_aim: NearAim::Unseen,
        near_looks_per_step: 3,
        ..LoopConfig::for_bounds(truth.bounds())
    };
    let mut looks = Vec::new();
    let mut p = |step: usize, pose: (f64, f64, f64), look| {
        looks.push((step, look, pose.2));
        Ok(match look {
            Look::Mast => perceive(&truth, &cfg, pose),
            Look::Near => perceive_near(&truth, &cfg, pose),
        }
        .into())
    };
    let mut records = Vec::new();
    let mut observe = |r: &StepRecord<'_>| {
        records.push((r.step, r.look));
        Ok(())
    };
    let t = drive_observed(
        &truth,
        &cfg,
        &ACROSS,
        (Vec::new(), 0.0),
        &[],
        &mut p,
        &mut observe,
    )
    .unwrap();
    assert_eq!(t.end, EndReason::Goal);
    assert!(t.entries.is_empty(), "{:?}", t.entries);
    let first: Vec<f64> = looks
        .iter()
        .filter(|l| l.0 == 1 && l.1 == Look::Near)
        .map(|l| l.2)
        .collect();
    assert!(first.len() >= 2, "step 1 looked {first:?}");
    for step in 1..=t.frames {
        let pans: Vec<f64> = looks
            .iter()
            .filter(|l| l.0 == step && l.1 == Look::Near)
            .map(|l| l.2)
            .collect();
        assert!(pans.len() <= 3, "step {step}: {pans:?}");
        for (i, a) in pans.iter().enumerate() {
            for b in &pans[..i] {
                let apart = ((a - b + 180.0f64).rem_euclid(360.0) - 180.0).abs();
                assert!(apart >= NEAR_LOOK_APART_DEG, "step {step}: {pans:?}");
            }
        }
    }
    // One record per view, in the order the views were taken.
    let views: Vec<(usize, Look)> = looks.iter().map(|l| (l.0, l.1)).collect();
    assert_eq!(records, views);
    assert_eq!(t.frames, views.len());
}
