//! Grid aggregation, fusion and downscaling against the `f64` references.
//!
//! - `assign_cells` + `aggregate` equal `grid_reference` exactly (random grid sizes, odd ones
//!   included, resolutions, both aggregations; points inside, outside, on cell edges and
//!   invalid; costs including UNKNOWN); cells that no known cost reaches are UNKNOWN.
//! - `fuse` / `fuse_maps` within 1 LSB of `w1 a + w2 b` for random weights summing to 32768,
//!   both `UnknownPolicy` values; `Weights::new` rejects every other sum.
//! - `downscale_rgb` equals the f64 area mean rounded half up; `downscale_depth` equals a
//!   direct reference of the documented rule.

use std::cell::RefCell;

use proptest::prelude::*;
mod common;
use common::run;
use regolith_core::cost::Cost;
use regolith_core::downscale::{downscale_depth, downscale_rgb, DepthRule};
use regolith_core::error::{ConfigError, Real};
use regolith_core::fusion::{fuse, fuse_maps, UnknownPolicy, Weights};
use regolith_core::grid::{
    aggregate, assign_cells, Aggregation, CellAccumulator, GridConfig, NO_CELL,
};
use regolith_core::Point;
use regolith_sim::rng::SplitMix64;
use regolith_verify::reference::{
    cell_of_f64, downscale_depth_f64, downscale_rgb_f64, fuse_f64, grid_reference, COST_ONE,
};

fn grid_config() -> impl Strategy<Value = GridConfig> {
    (
        prop_oneof![4 => 1u16..=8, 4 => 1u16..=64, 1 => Just(100u16), 1 => Just(101u16)],
        prop_oneof![4 => 1u16..=8, 4 => 1u16..=64, 1 => Just(100u16), 1 => Just(99u16)],
        prop_oneof![1u16..=10, 1u16..=1000, Just(100u16), Just(65535u16)],
        prop_oneof![Just(Aggregation::Mean), Just(Aggregation::Max)],
    )
        .prop_map(
            |(cells_x, cells_y, resolution_mm, aggregation)| GridConfig {
                cells_x,
                cells_y,
                resolution_mm,
                aggregation,
            },
        )
}

fn cost() -> impl Strategy<Value = u16> {
    prop_oneof![
        6 => 0u16..=32768,
        1 => Just(0u16),
        1 => Just(32768u16),
        1 => Just(Cost::UNKNOWN.0),
    ]
}

/// Points around the grid: inside, just outside, on cell edges, far away, invalid.
fn points(g: GridConfig, n: usize) -> impl Strategy<Value = Vec<Point>> {
    let hx = g.cells_x as i64 * g.resolution_mm as i64 / 2;
    let hy = g.cells_y as i64 * g.resolution_mm as i64 / 2;
    let res = g.resolution_mm as i64;
    let coord = move |h: i64| {
        prop_oneof![
            6 => -h - 2 * res..=h + 2 * res,
            // Cell edges and their neighbours: x0 + k res + {-1, 0, 1} (x0 = -h exactly
            // when cells * res is even; half a mm off otherwise).
            3 => (-2i64..=(2 * h / res.max(1)) + 2, -1i64..=1).prop_map(move |(k, d)| -h + k * res + d),
            1 => -(1i64 << 20)..=(1i64 << 20),
        ]
        .prop_map(|x| x.clamp(-(1 << 20), 1 << 20) as i32)
    };
    prop::collection::vec(
        prop_oneof![
            9 => (coord(hx), coord(hy), -1000i32..1000).prop_map(|(x, y, z)| Point { x, y, z }),
            1 => Just(Point::INVALID),
        ],
        n,
    )
}

#[test]
fn grid_matches_reference() {
    let known_cells = RefCell::new((0u64, 0u64));
    let strat = (grid_config(), 0usize..400)
        .prop_flat_map(|(g, n)| (Just(g), points(g, n), prop::collection::vec(cost(), n)));
    run("grid_matches_reference", 3000, strat, |(g, pts, costs)| {
        let n = g.cells();
        let mut table = vec![0u32; pts.len()];
        let inside = assign_cells(&g, &pts, &mut table).unwrap();
        // The table against the real-valued cell formula.
        let mut expect_inside = 0;
        for (p, &c) in pts.iter().zip(table.iter()) {
            let r = cell_of_f64(&g, p);
            expect_inside += r.is_some() as usize;
            prop_assert_eq!(
                if c == NO_CELL { None } else { Some(c as usize) },
                r,
                "cell of {:?} in {:?}",
                p,
                g
            );
        }
        prop_assert_eq!(inside, expect_inside);
        let pc: Vec<Cost> = costs.iter().map(|&c| Cost(c)).collect();
        let mut scratch = vec![CellAccumulator::default(); n + 3];
        let mut cells = vec![Cost(12345); n];
        let known = aggregate(&g, &table, &pc, &mut scratch, &mut cells).unwrap();
        let reference = grid_reference(&g, &pts, &costs);
        prop_assert_eq!(known, reference.iter().filter(|c| c.is_some()).count());
        for (i, (c, r)) in cells.iter().zip(reference.iter()).enumerate() {
            match r {
                None => prop_assert_eq!(*c, Cost::UNKNOWN, "cell {}", i),
                Some(v) => prop_assert_eq!(c.0 as f64, *v, "cell {} of {:?}", i, g),
            }
        }
        let mut k = known_cells.borrow_mut();
        k.0 += known as u64;
        k.1 += n as u64;
        Ok(())
    });
    let (k, n) = known_cells.into_inner();
    eprintln!("grid: {k} known cells of {n}, all equal to the reference");
}

#[test]
fn aggregate_rejects_table_entries_beyond_grid() {
    let g = GridConfig {
        cells_x: 3,
        cells_y: 2,
        resolution_mm: 10,
        aggregation: Aggregation::Mean,
    };
    let mut scratch = vec![CellAccumulator::default(); 6];
    let mut cells = vec![Cost(0); 6];
    assert!(aggregate(&g, &[6], &[Cost(1)], &mut scratch, &mut cells).is_err());
    // Beyond the grid but with an unknown cost: skipped, not trusted either way.
    assert!(aggregate(
        &g,
        &[NO_CELL, 0],
        &[Cost(1), Cost(5)],
        &mut scratch,
        &mut cells
    )
    .is_ok());
    assert_eq!(cells[0], Cost(5));
}

fn weights() -> impl Strategy<Value = (u16, u16)> {
    prop_oneof![
        6 => (0u16..=32768).prop_map(|a| (a, 32768 - a)),
        1 => Just((16384u16, 16384u16)),
        1 => Just((0u16, 32768u16)),
        1 => Just((32768u16, 0u16)),
    ]
}

#[test]
fn fusion_matches_f64() {
    let max_err = RefCell::new(0.0f64);
    let policy = prop_oneof![Just(UnknownPolicy::Strict), Just(UnknownPolicy::UseKnown)];
    run(
        "fusion_matches_f64",
        4000,
        (
            weights(),
            policy,
            prop::collection::vec((cost(), cost()), 0..64),
        ),
        |((w1, w2), policy, pairs)| {
            let w = Weights::new(w1, w2).unwrap();
            prop_assert_eq!((w.first(), w.second()), (w1, w2));
            let a: Vec<Cost> = pairs.iter().map(|p| Cost(p.0)).collect();
            let b: Vec<Cost> = pairs.iter().map(|p| Cost(p.1)).collect();
            let mut out = vec![Cost(7); pairs.len()];
            fuse_maps(&a, &b, &w, policy, &mut out).unwrap();
            let mut m = max_err.borrow_mut();
            for i in 0..pairs.len() {
                let c = fuse(a[i], b[i], &w, policy);
                prop_assert_eq!(c, out[i]);
                let known = |x: Cost| x.is_known().then(|| x.0 as f64 / COST_ONE);
                let r = fuse_f64(
                    known(a[i]),
                    known(b[i]),
                    w1 as f64 / COST_ONE,
                    w2 as f64 / COST_ONE,
                    policy,
                );
                match r {
                    None => prop_assert_eq!(c, Cost::UNKNOWN, "{:?} {:?} {:?}", a[i], b[i], policy),
                    Some(r) => {
                        prop_assert!(
                            c.is_known(),
                            "{:?} {:?} {:?} -> {:?}",
                            a[i],
                            b[i],
                            policy,
                            c
                        );
                        let err = (c.0 as f64 - r * COST_ONE).abs();
                        *m = m.max(err);
                        prop_assert!(
                            err <= 1.0,
                            "fuse({:?}, {:?}) with ({}, {}): core {}, f64 {}",
                            a[i],
                            b[i],
                            w1,
                            w2,
                            c.0,
                            r * COST_ONE
                        );
                    }
                }
            }
            Ok(())
        },
    );
    eprintln!("fusion: max |core - f64| = {:.4} LSB", max_err.into_inner());
}

#[test]
fn weights_reject_other_sums() {
    run(
        "weights_reject_other_sums",
        5000,
        (any::<u16>(), any::<u16>()),
        |(a, b)| {
            let r = Weights::new(a, b);
            if a as u32 + b as u32 == 32768 {
                prop_assert!(r.is_ok());
            } else {
                prop_assert_eq!(
                    r,
                    Err(ConfigError::Weights {
                        first: Real::new(a as f64),
                        second: Real::new(b as f64)
                    }),
                    "{} + {}",
                    a,
                    b
                );
            }
            Ok(())
        },
    );
    assert!(Weights::from_first(f64::NAN).is_err());
    assert!(Weights::from_first(1.5).is_err());
    assert!(Weights::from_first(-0.1).is_err());
    assert_eq!(Weights::from_first(0.5).unwrap(), Weights::EQUAL);
}

fn image_dims() -> impl Strategy<Value = (usize, usize, usize)> {
    (1usize..=16, 1usize..=6, 1usize..=6).prop_map(|(k, bw, bh)| (k, bw * k, bh * k))
}

#[test]
fn downscale_rgb_matches_f64() {
    run(
        "downscale_rgb_matches_f64",
        3000,
        (image_dims(), any::<u64>(), 0u32..3),
        |((k, w, h), seed, mode)| {
            let mut st = SplitMix64::new(seed);
            let src: Vec<u8> = (0..w * h * 3)
                .map(|_| {
                    let r = st.next_u64();
                    match mode {
                        0 => r as u8,
                        // Saturated images: sums of 255s and ties.
                        1 => [0u8, 255, 128, 127][(r & 3) as usize],
                        _ => 100 + (r % 3) as u8,
                    }
                })
                .collect();
            let mut dst = vec![0u8; (w / k) * (h / k) * 3];
            downscale_rgb(&src, w, h, k, &mut dst).unwrap();
            prop_assert_eq!(dst, downscale_rgb_f64(&src, w, h, k));
            Ok(())
        },
    );
}

#[test]
fn downscale_depth_matches_rule() {
    let rule = (
        prop_oneof![3 => Just(0u16), 3 => 1u16..=256, 1 => any::<u16>()],
        prop_oneof![3 => Just(100u16), 3 => 0u16..=1000, 1 => any::<u16>()],
    )
        .prop_map(|(min_valid, max_spread_permille)| DepthRule {
            min_valid,
            max_spread_permille,
        });
    let valid_blocks = RefCell::new((0u64, 0u64));
    run(
        "downscale_depth_matches_rule",
        3000,
        (image_dims(), rule, any::<u64>(), 0u32..=64, 1u32..=64),
        |((k, w, h), rule, seed, p_invalid, spread_div)| {
            // Per block: a base depth; samples within base / spread_div of it, some 0 (with
            // probability p_invalid / 256), a few anywhere.
            let mut st = SplitMix64::new(seed);
            let (ow, oh) = (w / k, h / k);
            let bases: Vec<u32> = (0..ow * oh)
                .map(|_| 1 + (st.next_u64() % 65535) as u32)
                .collect();
            let mut src = vec![0u16; w * h];
            for y in 0..h {
                for x in 0..w {
                    let base = bases[(y / k) * ow + x / k];
                    let r = st.next_u64();
                    src[y * w + x] = if (r & 255) < p_invalid as u64 {
                        0
                    } else if (r >> 8).is_multiple_of(50) {
                        (r >> 16) as u16
                    } else {
                        let span = (base / spread_div).max(1);
                        let d =
                            base as i64 - span as i64 + ((r >> 16) % (2 * span as u64 + 1)) as i64;
                        d.clamp(1, 65535) as u16
                    };
                }
            }
            let mut dst = vec![1u16; ow * oh];
            downscale_depth(&src, w, h, k, &rule, &mut dst).unwrap();
            let r = downscale_depth_f64(&src, w, h, k, &rule);
            let mut v = valid_blocks.borrow_mut();
            v.0 += r.iter().filter(|&&x| x != 0).count() as u64;
            v.1 += r.len() as u64;
            prop_assert_eq!(dst, r, "k {} rule {:?}", k, rule);
            Ok(())
        },
    );
    let (v, n) = valid_blocks.into_inner();
    eprintln!("downscale_depth: {v} valid blocks of {n}, all equal to the reference");
}
