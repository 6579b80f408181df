//! The core's A* against a brute-force Dijkstra written here from the documented rules
//! (8-connected, no corner cutting, step cost floor(L (2^23 + k c) / 2^23), L = 1000 / 1414),
//! on random small fields: same reachability, same optimal cost, and the returned path is
//! legal and costs what the planner says. Plus the field builder (inflation, unknown cells)
//! and the typed capacity errors.

use proptest::prelude::*;
use regolith_core::cost::Cost;
use regolith_core::planner::astar::{plan, OpenList};
use regolith_core::planner::traversal::build_field;
use regolith_core::planner::{PlanError, PlannerConfig, BLOCKED};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

fn step(len: u64, c: u16, k: u16) -> u64 {
    ((len as u128 * ((1u128 << 23) + k as u128 * c as u128)) >> 23) as u64
}

fn neighbours(field: &[u16], w: usize, h: usize, c: usize) -> Vec<(usize, u64)> {
    let (x, y) = ((c % w) as i64, (c / w) as i64);
    let open = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < w as i64
            && y < h as i64
            && field[y as usize * w + x as usize] != BLOCKED
    };
    let mut out = Vec::new();
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            if (dx, dy) == (0, 0) || !open(x + dx, y + dy) {
                continue;
            }
            let diagonal = dx != 0 && dy != 0;
            if diagonal && !(open(x + dx, y) && open(x, y + dy)) {
                continue;
            }
            out.push((
                (y + dy) as usize * w + (x + dx) as usize,
                if diagonal { 1414 } else { 1000 },
            ));
        }
    }
    out
}

fn dijkstra(field: &[u16], w: usize, h: usize, s: usize, t: usize, k: u16) -> Option<u64> {
    let mut dist = vec![u64::MAX; w * h];
    let mut heap = BinaryHeap::new();
    dist[s] = 0;
    heap.push(Reverse((0u64, s)));
    while let Some(Reverse((d, c))) = heap.pop() {
        if d > dist[c] {
            continue;
        }
        if c == t {
            return Some(d);
        }
        for (n, len) in neighbours(field, w, h, c) {
            let nd = d + step(len, field[n], k);
            if nd < dist[n] {
                dist[n] = nd;
                heap.push(Reverse((nd, n)));
            }
        }
    }
    None
}

fn cfg(k: u16) -> PlannerConfig {
    PlannerConfig {
        cost_weight_q8: k,
        ..PlannerConfig::DEFAULT
    }
}

fn run(
    field: &[u16],
    w: usize,
    h: usize,
    s: usize,
    t: usize,
    k: u16,
    path: &mut [u32],
) -> Result<regolith_core::planner::astar::Plan, PlanError> {
    let mut g = vec![0u64; w * h];
    let mut st = vec![0u8; w * h];
    let mut open: Box<OpenList<4096>> = Box::new(OpenList::new());
    plan(
        &cfg(k),
        w as u16,
        h as u16,
        field,
        s as u32,
        t as u32,
        &mut g,
        &mut st,
        &mut *open,
        path,
    )
}

fn field_strategy() -> impl Strategy<Value = (usize, usize, Vec<u16>)> {
    (1usize..=12, 1usize..=12).prop_flat_map(|(w, h)| {
        let cell = prop_oneof![3 => Just(BLOCKED), 2 => Just(0u16), 5 => 0u16..=32768];
        (Just(w), Just(h), prop::collection::vec(cell, w * h))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn astar_is_optimal_and_its_path_is_legal(
        (w, h, mut field) in field_strategy(),
        s in any::<prop::sample::Index>(),
        t in any::<prop::sample::Index>(),
        k in prop_oneof![Just(0u16), Just(256), 0u16..=u16::MAX],
    ) {
        let (s, t) = (s.index(w * h), t.index(w * h));
        field[s] = field[s].min(32768);
        field[t] = field[t].min(32768);
        let mut path = vec![u32::MAX; w * h];
        let got = run(&field, w, h, s, t, k, &mut path);
        match dijkstra(&field, w, h, s, t, k) {
            None => prop_assert_eq!(got, Err(PlanError::NoPath)),
            Some(best) => {
                let p = got.expect("a path exists");
                prop_assert_eq!(p.cost, best);
                let cells: Vec<usize> = path[..p.cells].iter().map(|&c| c as usize).collect();
                prop_assert_eq!(cells[0], s);
                prop_assert_eq!(*cells.last().unwrap(), t);
                let mut sum = 0u64;
                for pair in cells.windows(2) {
                    let n = neighbours(&field, w, h, pair[0]);
                    let len = n.iter().find(|(c, _)| *c == pair[1]).map(|&(_, l)| l);
                    prop_assert!(len.is_some(), "illegal step {:?}", pair);
                    sum += step(len.unwrap(), field[pair[1]], k);
                }
                prop_assert_eq!(sum, p.cost);
                prop_assert!(path[p.cells..].iter().all(|&c| c == u32::MAX));
            }
        }
    }
}

#[test]
fn a_wall_of_rocks_is_refused_and_a_gap_is_taken() {
    // 9 x 9, wall along column 4; start left, goal right.
    let (w, h) = (9usize, 9usize);
    let mut field = vec![0u16; w * h];
    for y in 0..h {
        field[y * w + 4] = BLOCKED;
    }
    let (s, t) = (4 * w + 1, 4 * w + 7);
    let mut path = vec![0u32; w * h];
    assert_eq!(
        run(&field, w, h, s, t, 2560, &mut path),
        Err(PlanError::NoPath)
    );
    field[8 * w + 4] = 0;
    let p = run(&field, w, h, s, t, 2560, &mut path).unwrap();
    assert!(path[..p.cells].contains(&((8 * w + 4) as u32)));
}

#[test]
fn a_full_open_list_is_an_error_and_writes_no_path() {
    let (w, h) = (8usize, 8usize);
    let field = vec![0u16; w * h];
    let mut g = vec![0u64; w * h];
    let mut st = vec![0u8; w * h];
    let mut open: OpenList<4> = OpenList::new();
    let mut path = vec![7u32; w * h];
    let r = plan(
        &cfg(256),
        8,
        8,
        &field,
        0,
        63,
        &mut g,
        &mut st,
        &mut open,
        &mut path,
    );
    assert_eq!(r, Err(PlanError::OpenListFull { capacity: 4 }));
    assert!(path.iter().all(|&c| c == 7));
    // The same search with room succeeds: 7 diagonal steps.
    let r = run(&field, w, h, 0, 63, 256, &mut path).unwrap();
    assert_eq!((r.cells, r.cost), (8, 7 * 1414));
    let mut short = vec![0u32; 5];
    assert_eq!(
        run(&field, w, h, 0, 63, 256, &mut short),
        Err(PlanError::PathTooLong {
            cells: 8,
            capacity: 5
        })
    );
}

#[test]
fn blocked_or_outside_endpoints_are_typed_errors() {
    let mut field = vec![0u16; 16];
    field[5] = BLOCKED;
    let mut path = vec![0u32; 16];
    assert_eq!(
        run(&field, 4, 4, 5, 0, 0, &mut path),
        Err(PlanError::StartBlocked)
    );
    assert_eq!(
        run(&field, 4, 4, 0, 5, 0, &mut path),
        Err(PlanError::GoalBlocked)
    );
    assert_eq!(
        run(&field, 4, 4, 16, 0, 0, &mut path),
        Err(PlanError::StartOutside)
    );
    assert_eq!(
        run(&field, 4, 4, 0, 99, 0, &mut path),
        Err(PlanError::GoalOutside)
    );
}

#[test]
fn field_inflates_hazards_by_a_disc_and_prices_unknown_cells() {
    let (w, h) = (11usize, 11usize);
    let mut costs = vec![Cost(1000); w * h];
    costs[5 * w + 5] = Cost(32768); // a rock in the middle
    costs[0] = Cost::UNKNOWN;
    let mut field = vec![0u16; w * h];
    let c = PlannerConfig {
        inflation_cells: 2,
        unknown_cost: Cost(16384),
        ..PlannerConfig::DEFAULT
    };
    let stats = build_field(&c, 11, 11, &costs, &mut field).unwrap();
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as i64 - 5, y as i64 - 5);
            let want = if dx * dx + dy * dy <= 4 {
                BLOCKED
            } else if (x, y) == (0, 0) {
                16384
            } else {
                1000
            };
            assert_eq!(field[y * w + x], want, "cell ({x}, {y})");
        }
    }
    assert_eq!((stats.hazards, stats.blocked), (1, 13));
    // Unknown at or above lethal is blocked, and not inflated.
    let c = PlannerConfig {
        unknown_cost: Cost(32768),
        ..c
    };
    let stats = build_field(&c, 11, 11, &costs, &mut field).unwrap();
    assert_eq!((field[0], field[1], stats.blocked), (BLOCKED, 1000, 14));
    let bad = PlannerConfig {
        inflation_cells: 65,
        ..c
    };
    assert!(matches!(
        build_field(&bad, 11, 11, &costs, &mut field),
        Err(PlanError::Config(_))
    ));
    assert!(matches!(
        build_field(&c, 11, 10, &costs, &mut field),
        Err(PlanError::Core(_))
    ));
}

/// The field as its documentation defines it, written here by brute force over every
/// hazard, with the margin's ring from a float square root.
fn field_by_definition(cfg: &PlannerConfig, w: usize, h: usize, costs: &[Cost]) -> Vec<u16> {
    let hazard = |c: Cost| c.is_known() && c.0 >= cfg.lethal.0;
    let (r, m) = (cfg.inflation_cells as i64, cfg.margin_cells as i64);
    (0..w * h)
        .map(|i| {
            let c = costs[i];
            let mut f = if hazard(c) {
                BLOCKED
            } else if !c.is_known() {
                if cfg.unknown_cost.0 >= cfg.lethal.0 {
                    BLOCKED
                } else {
                    cfg.unknown_cost.0
                }
            } else {
                c.0
            };
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (j, _) in costs.iter().enumerate().filter(|(_, &c)| hazard(c)) {
                let (dx, dy) = ((j % w) as i64 - x, (j / w) as i64 - y);
                let d2 = dx * dx + dy * dy;
                if d2 <= r * r {
                    f = BLOCKED;
                } else if m > 0 && d2 <= (r + m) * (r + m) {
                    let ring = ((d2 as f64).sqrt().ceil() as i64) - r;
                    let price = (cfg.margin_cost.0 as i64 * (m + 1 - ring) / m) as u16;
                    f = f.max(price);
                }
            }
            f
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn field_matches_its_definition_with_inflation_and_margin(
        (w, h) in (1usize..=12, 1usize..=12),
        seed in prop::collection::vec(prop_oneof![
            1 => Just(Cost::UNKNOWN), 1 => Just(Cost(32768)), 6 => (0u16..=32768).prop_map(Cost)], 144),
        r in 0u16..=4,
        m in 0u16..=5,
        margin in 0u16..29_491,
        unknown in 0u16..=32768,
    ) {
        let costs = &seed[..w * h];
        let c = PlannerConfig {
            inflation_cells: r,
            margin_cells: m,
            margin_cost: Cost(margin),
            unknown_cost: Cost(unknown),
            ..PlannerConfig::DEFAULT
        };
        let mut field = vec![0u16; w * h];
        let stats = build_field(&c, w as u16, h as u16, costs, &mut field).unwrap();
        let want = field_by_definition(&c, w, h, costs);
        prop_assert_eq!(&field, &want);
        prop_assert_eq!(stats.blocked as usize, want.iter().filter(|&&f| f == BLOCKED).count());
    }
}

#[test]
fn the_margin_prices_rings_beyond_the_inflation_and_never_walls() {
    // One rock at (5, 5) on soil 1000; inflation 1, margin 3 at 0.6 (Q15 19661).
    let (w, h) = (11usize, 11usize);
    let mut costs = vec![Cost(1000); w * h];
    costs[5 * w + 5] = Cost(32768);
    let c = PlannerConfig {
        inflation_cells: 1,
        margin_cells: 3,
        margin_cost: Cost(19661),
        ..PlannerConfig::DEFAULT
    };
    let mut field = vec![0u16; w * h];
    build_field(&c, 11, 11, &costs, &mut field).unwrap();
    let at = |x: usize, y: usize| field[y * w + x];
    assert_eq!(at(6, 5), BLOCKED); // distance 1: the rover's half-width
    assert_eq!(at(6, 6), 19661); // sqrt 2 -> ring 1, the full price
    assert_eq!(at(7, 5), 19661); // 2 -> ring 1
    assert_eq!(at(7, 6), 13107); // sqrt 5 -> ring 2: 19661 x 2 / 3
    assert_eq!(at(8, 5), 13107); // 3 -> ring 2
    assert_eq!(at(9, 5), 6553); // 4 -> ring 3: 19661 / 3
    assert_eq!(at(9, 6), 1000); // sqrt 17 -> ring 4: beyond, the soil's own cost
    assert_eq!(at(0, 0), 1000);
    // A margin priced at lethal would be a wall: refused.
    let wall = PlannerConfig {
        margin_cost: c.lethal,
        ..c
    };
    assert!(matches!(
        build_field(&wall, 11, 11, &costs, &mut field),
        Err(PlanError::Config(_))
    ));
    let wide = PlannerConfig {
        inflation_cells: 60,
        margin_cells: 5,
        ..c
    };
    assert!(matches!(
        build_field(&wide, 11, 11, &costs, &mut field),
        Err(PlanError::Config(_))
    ));
}
