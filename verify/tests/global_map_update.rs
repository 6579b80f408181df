//! The world map's sampling against an f64 transform, and its update rule.

use proptest::prelude::*;
use regolith_core::angle::Angle;
use regolith_core::cost::Cost;
use regolith_core::global_map::{GlobalMap, GlobalMapConfig, MapError, Pose2};
use regolith_core::grid::{Aggregation, GridConfig};

fn map_cfg(hold: u8) -> GlobalMapConfig {
    GlobalMapConfig {
        cells_x: 60,
        cells_y: 50,
        resolution_mm: 100,
        origin_x_mm: -3000,
        origin_y_mm: -2000,
        lethal: Cost(29_491),
        hold_frames: hold,
    }
}

fn local_cfg(nx: u16, ny: u16) -> GridConfig {
    GridConfig {
        cells_x: nx,
        cells_y: ny,
        resolution_mm: 100,
        aggregation: Aggregation::Mean,
    }
}

/// Local cell of world point (wx, wy) seen from the pose, in f64, and the distance from the
/// point's local coordinates to the nearest cell boundary (mm).
fn local_cell_f64(g: &GridConfig, pose: &Pose2, wx: f64, wy: f64) -> (Option<usize>, f64) {
    let a = pose.yaw.to_radians();
    let (dx, dy) = (wx - pose.x_mm as f64, wy - pose.y_mm as f64);
    let (lx, ly) = (a.cos() * dx + a.sin() * dy, a.cos() * dy - a.sin() * dx);
    let res = g.resolution_mm as f64;
    let (fx, fy) = (
        (lx + g.cells_x as f64 * res / 2.0) / res,
        (ly + g.cells_y as f64 * res / 2.0) / res,
    );
    let margin = ((fx - fx.round()).abs().min((fy - fy.round()).abs())) * res;
    let (col, row) = (fx.floor(), fy.floor());
    let inside = col >= 0.0 && row >= 0.0 && col < g.cells_x as f64 && row < g.cells_y as f64;
    (
        inside.then(|| row as usize * g.cells_x as usize + col as usize),
        margin,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Every world cell takes the local cell its centre falls in (checked where the centre
    /// is more than 1 mm from a local cell edge: the integer transform rounds to the mm).
    #[test]
    fn sampling_matches_the_f64_transform(
        x in -2500i64..2500, y in -1500i64..1500, yaw in any::<u32>(),
        nx in 1u16..=30, ny in 1u16..=30,
    ) {
        let g = local_cfg(nx, ny);
        let local: Vec<Cost> = (0..g.cells() as u16).map(Cost).collect();
        let mut costs = vec![Cost(0); 3000];
        let mut hold = vec![0u8; 3000];
        let cfg = map_cfg(0);
        let mut map = GlobalMap::new(cfg, &mut costs, &mut hold).unwrap();
        let pose = Pose2 { x_mm: x, y_mm: y, yaw: Angle(yaw) };
        let stats = map.update(&g, &local, &pose).unwrap();
        let mut covered = 0;
        for (cell, c) in map.costs().iter().enumerate() {
            let (wx, wy) = cfg.cell_centre(cell as u32);
            let (want, margin) = local_cell_f64(&g, &pose, wx as f64, wy as f64);
            covered += want.is_some() as u32;
            if margin > 1.0 {
                match want {
                    Some(l) => prop_assert_eq!(*c, local[l], "cell {}", cell),
                    None => prop_assert_eq!(*c, Cost::UNKNOWN, "cell {}", cell),
                }
            }
        }
        // Counted cells agree up to the boundary cases.
        prop_assert!((stats.cells_covered as i64 - covered as i64).abs() <= (nx + ny) as i64 * 2);
    }
}

#[test]
fn a_quarter_turn_puts_forward_on_world_left() {
    // 3 x 1 local grid: cells at x = -0.1, 0, +0.1 m; the forward one is a rock.
    let g = local_cfg(3, 1);
    let local = [Cost(100), Cost(200), Cost(32768)];
    let (mut costs, mut hold) = (vec![Cost(0); 3000], vec![0u8; 3000]);
    let cfg = map_cfg(0);
    let mut map = GlobalMap::new(cfg, &mut costs, &mut hold).unwrap();
    let pose = Pose2 {
        x_mm: 1050,
        y_mm: 550,
        yaw: Angle::QUARTER,
    };
    map.update(&g, &local, &pose).unwrap();
    let at = |x, y| map.costs()[cfg.cell_at(x, y).unwrap() as usize];
    assert_eq!(at(1050, 650), Cost(32768)); // forward = world +y
    assert_eq!(at(1050, 550), Cost(200));
    assert_eq!(at(1050, 450), Cost(100));
    assert_eq!(at(1150, 550), Cost::UNKNOWN);
    assert_eq!(map.costs().iter().filter(|c| c.is_known()).count(), 3);
}

/// A 1 x 1 local grid seen at (50, 50) mm, heading 0, and the one world cell it covers.
fn one_cell() -> (GridConfig, Pose2, usize) {
    let pose = Pose2 {
        x_mm: 50,
        y_mm: 50,
        yaw: Angle(0),
    };
    (
        local_cfg(1, 1),
        pose,
        map_cfg(2).cell_at(50, 50).unwrap() as usize,
    )
}

#[test]
fn update_rule_unknown_keeps_newest_wins_and_hazards_are_held() {
    let (g, pose, cell) = one_cell();
    let (mut costs, mut hold) = (vec![Cost(0); 3000], vec![0u8; 3000]);
    let mut map = GlobalMap::new(map_cfg(2), &mut costs, &mut hold).unwrap();
    let see = |map: &mut GlobalMap, c: Cost| {
        map.update(&g, &[c], &pose).unwrap();
        map.costs()[cell]
    };
    assert_eq!(see(&mut map, Cost::UNKNOWN), Cost::UNKNOWN);
    assert_eq!(see(&mut map, Cost(5000)), Cost(5000));
    assert_eq!(see(&mut map, Cost::UNKNOWN), Cost(5000)); // unknown keeps
    assert_eq!(see(&mut map, Cost(3000)), Cost(3000)); // newest wins
    assert_eq!(see(&mut map, Cost(30000)), Cost(30000)); // a hazard
    assert_eq!(see(&mut map, Cost(1000)), Cost(30000)); // held: 1 of 2 clear views
    assert_eq!(see(&mut map, Cost::UNKNOWN), Cost(30000)); // unknown does not count
    assert_eq!(see(&mut map, Cost(1000)), Cost(1000)); // second clear view clears it
    assert_eq!(see(&mut map, Cost(31000)), Cost(31000));
    assert_eq!(see(&mut map, Cost(32000)), Cost(32000)); // a new hazard restarts the hold
    assert_eq!(see(&mut map, Cost(10)), Cost(32000));
    assert_eq!(see(&mut map, Cost(20)), Cost(20));
}

#[test]
fn bad_maps_and_poses_are_typed_errors() {
    let (mut costs, mut hold) = (vec![Cost(0); 3000], vec![0u8; 3000]);
    let bad = GlobalMapConfig {
        cells_x: 0,
        ..map_cfg(0)
    };
    assert!(matches!(
        GlobalMap::new(bad, &mut costs, &mut hold),
        Err(MapError::Size { .. })
    ));
    let bad = GlobalMapConfig {
        lethal: Cost(0),
        ..map_cfg(0)
    };
    assert_eq!(
        GlobalMap::new(bad, &mut costs, &mut hold).unwrap_err(),
        MapError::Lethal(0)
    );
    let bad = GlobalMapConfig {
        origin_x_mm: i64::MAX,
        ..map_cfg(0)
    };
    assert!(matches!(
        GlobalMap::new(bad, &mut costs, &mut hold),
        Err(MapError::Coordinate(_))
    ));
    let mut short = vec![Cost(0); 2999];
    assert!(matches!(
        GlobalMap::new(map_cfg(0), &mut short, &mut hold),
        Err(MapError::Core(_))
    ));
    let mut map = GlobalMap::new(map_cfg(0), &mut costs, &mut hold).unwrap();
    let far = Pose2 {
        x_mm: i64::MIN,
        y_mm: 0,
        yaw: Angle(0),
    };
    assert!(matches!(
        map.update(&local_cfg(1, 1), &[Cost(1)], &far),
        Err(MapError::Coordinate(_))
    ));
    assert!(matches!(
        map.update(
            &local_cfg(2, 1),
            &[Cost(1)],
            &Pose2 {
                x_mm: 0,
                y_mm: 0,
                yaw: Angle(0)
            }
        ),
        Err(MapError::Core(_))
    ));
    assert!(map.costs().iter().all(|c| !c.is_known()));
}

#[test]
fn a_resumed_map_keeps_its_cells_and_hold_and_continues_the_rule() {
    let g = local_cfg(1, 1);
    let cfg = map_cfg(2);
    let (mut costs, mut hold) = (vec![Cost(0); 3000], vec![0u8; 3000]);
    let pose = Pose2 {
        x_mm: 50,
        y_mm: 50,
        yaw: Angle(0),
    };
    let cell = cfg.cell_at(50, 50).unwrap() as usize;
    {
        let mut map = GlobalMap::new(cfg, &mut costs, &mut hold).unwrap();
        map.update(&g, &[Cost(30000)], &pose).unwrap(); // a hazard, held for 2 clear views
    }
    let mut map = GlobalMap::resume(cfg, &mut costs, &mut hold).unwrap();
    assert_eq!(map.costs()[cell], Cost(30000));
    assert_eq!(map.costs()[0], Cost::UNKNOWN); // not cleared
    map.update(&g, &[Cost(1000)], &pose).unwrap();
    assert_eq!(map.costs()[cell], Cost(30000)); // the hold survived the resume
    map.update(&g, &[Cost(1000)], &pose).unwrap();
    assert_eq!(map.costs()[cell], Cost(1000));
    // Hold counts above the configuration's are capped; invalid stored costs refused.
    hold[cell] = 200;
    costs[cell] = Cost(30000);
    let mut map = GlobalMap::resume(cfg, &mut costs, &mut hold).unwrap();
    map.update(&g, &[Cost(1000)], &pose).unwrap();
    map.update(&g, &[Cost(1000)], &pose).unwrap();
    assert_eq!(map.costs()[cell], Cost(1000));
    costs[7] = Cost(40000);
    assert_eq!(
        GlobalMap::resume(cfg, &mut costs, &mut hold).unwrap_err(),
        MapError::StoredCost { cell: 7 }
    );
    assert!(GlobalMap::resume(cfg, &mut costs[..10], &mut hold).is_err());
}

/// A 20 x 20 local grid in which every cost 0..=1.0 appears (from offset `c`; in u32 so that
/// no step overflows, which debug builds check).
fn every_cost(c: u16) -> (GridConfig, Vec<Cost>) {
    let g = local_cfg(20, 20);
    let local = (0..g.cells() as u32)
        .map(|i| Cost(((i * 97 + c as u32) % 32769) as u16))
        .collect();
    (g, local)
}

/// What a primary update of an empty map gives each cell.
fn on_empty(cfg: GlobalMapConfig, g: &GridConfig, local: &[Cost], pose: &Pose2) -> Vec<Cost> {
    let (mut fresh, mut fresh_hold) = (vec![Cost(0); 3000], vec![0u8; 3000]);
    let mut map = GlobalMap::new(cfg, &mut fresh, &mut fresh_hold).unwrap();
    map.update(g, local, pose).unwrap();
    map.costs().to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 100, ..ProptestConfig::default() })]

    /// A secondary view fills exactly the never-seen cells: each takes what a primary update
    /// of an empty map would give it, and every cell seen before keeps its cost and hold.
    #[test]
    fn fill_unknown_writes_only_never_seen_cells(
        x in -2500i64..2500, y in -1500i64..1500, yaw in any::<u32>(),
        seen in proptest::collection::vec(any::<bool>(), 3000),
        c in 0u16..=32768,
    ) {
        let (g, local) = every_cost(c);
        let cfg = map_cfg(2);
        let pose = Pose2 { x_mm: x, y_mm: y, yaw: Angle(yaw) };
        let want = on_empty(cfg, &g, &local, &pose);
        // A map where the `seen` cells hold a lethal cost (held) from an earlier view.
        let before: Vec<Cost> =
            seen.iter().map(|&s| if s { Cost(30000) } else { Cost::UNKNOWN }).collect();
        let hold_before: Vec<u8> = seen.iter().map(|&s| if s { 2 } else { 0 }).collect();
        let (mut costs, mut hold) = (before.clone(), hold_before.clone());
        let mut map = GlobalMap::resume(cfg, &mut costs, &mut hold).unwrap();
        let stats = map.fill_unknown(&g, &local, &pose).unwrap();
        let mut filled = 0;
        for (i, &s) in seen.iter().enumerate() {
            if s {
                prop_assert_eq!(map.costs()[i], Cost(30000), "cell {}", i);
            } else {
                prop_assert_eq!(map.costs()[i], want[i], "cell {}", i);
                filled += want[i].is_known() as u32;
            }
        }
        prop_assert_eq!(stats.cells_observed, filled);
        for (i, &s) in seen.iter().enumerate() {
            if s {
                prop_assert_eq!(hold[i], 2, "hold of cell {}", i);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 100, ..ProptestConfig::default() })]

    /// A second opinion only raises: each cell ends at the dearer of what it had and what a
    /// primary update of an empty map gives it (never-seen cells take the latter), a cell it
    /// wrote with a lethal cost is held afresh, and every other cell keeps its hold.
    #[test]
    fn raise_keeps_the_dearer_cost(
        x in -2500i64..2500, y in -1500i64..1500, yaw in any::<u32>(),
        before in proptest::collection::vec(prop_oneof![Just(Cost::UNKNOWN), (0u16..=32768).prop_map(Cost)], 3000),
        hold_before in proptest::collection::vec(0u8..=2, 3000),
        c in 0u16..=32768,
    ) {
        let (g, local) = every_cost(c);
        let cfg = map_cfg(2);
        let pose = Pose2 { x_mm: x, y_mm: y, yaw: Angle(yaw) };
        let o = on_empty(cfg, &g, &local, &pose);
        let (mut costs, mut hold) = (before.clone(), hold_before.clone());
        let mut map = GlobalMap::resume(cfg, &mut costs, &mut hold).unwrap();
        let stats = map.raise(&g, &local, &pose).unwrap();
        let mut written = 0;
        for i in 0..3000 {
            let (b, n) = (before[i], o[i]);
            let takes = n.is_known() && (!b.is_known() || n.0 > b.0);
            let want = if takes { n } else { b };
            prop_assert_eq!(map.costs()[i], want, "cell {}: before {:?}, seen {:?}", i, b, n);
            written += takes as u32;
        }
        prop_assert_eq!(stats.cells_observed, written);
        for i in 0..3000 {
            let (b, n) = (before[i], o[i]);
            let takes = n.is_known() && (!b.is_known() || n.0 > b.0);
            let want = match (takes, n.0 >= cfg.lethal.0) {
                (true, true) => 2,
                (true, false) => 0,
                (false, _) => hold_before[i],
            };
            prop_assert_eq!(hold[i], want, "hold of cell {}", i);
        }
    }
}

#[test]
fn a_filled_hazard_is_held_and_a_primary_view_then_rules_the_cell() {
    let (g, pose, cell) = one_cell();
    let (mut costs, mut hold) = (vec![Cost(0); 3000], vec![0u8; 3000]);
    let mut map = GlobalMap::new(map_cfg(2), &mut costs, &mut hold).unwrap();
    let fill = |map: &mut GlobalMap, c: Cost| {
        map.fill_unknown(&g, &[c], &pose).unwrap();
        map.costs()[cell]
    };
    let see = |map: &mut GlobalMap, c: Cost| {
        map.update(&g, &[c], &pose).unwrap();
        map.costs()[cell]
    };
    assert_eq!(fill(&mut map, Cost::UNKNOWN), Cost::UNKNOWN);
    assert_eq!(fill(&mut map, Cost(30000)), Cost(30000)); // a never-seen cell takes it
    assert_eq!(fill(&mut map, Cost(1000)), Cost(30000)); // known now: fill is ignored
    assert_eq!(see(&mut map, Cost(1000)), Cost(30000)); // held like any hazard: 1 of 2
    assert_eq!(see(&mut map, Cost(1000)), Cost(1000)); // the primary view clears it
    assert_eq!(fill(&mut map, Cost(32768)), Cost(1000)); // and fill never overrides it
}
