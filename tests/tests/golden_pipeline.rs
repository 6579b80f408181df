//! The hybrid pipeline's golden digest (`regolith_tests::pipeline`): every output of one
//! frame through `Pipeline::process` (labels, confidences, slope cost, pixel cells, the five
//! grids) and the frame report, as one line compared with the checked-in constant.
//! `scripts/cross_check.sh` runs this on x86_64, big-endian PowerPC and AArch64 and diffs
//! the printed lines; `scripts/ffi_check.sh` checks the C interface gives the same line.
//!
//! Besides the digest, the outputs are checked against properties of the scene that do not
//! come from the code under test, so a digest of degenerate outputs cannot pass.

use regolith_core::cost::Cost;
use regolith_core::grid::NO_CELL;
use regolith_core::pipeline::GridLayer;
use regolith_tests::pipeline::{config, digest_line, frame, run, EXPECTED, HEIGHT, WIDTH};

fn bless(line: &str) {
    if !cfg!(target_arch = "x86_64") {
        panic!("bless the golden digest from an x86_64 run only");
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/pipeline.rs");
    let src = std::fs::read_to_string(path).expect("read pipeline.rs");
    let (begin, end) = ("// BEGIN GOLDEN\n", "// END GOLDEN\n");
    let a = src.find(begin).expect("begin marker") + begin.len();
    let b = src.find(end).expect("end marker");
    let block = format!(
        "/// The golden line of [`digest_line`] for [`config`] on [`frame`].\n\
         pub const EXPECTED: &str = \"{line}\";\n"
    );
    std::fs::write(path, format!("{}{}{}", &src[..a], block, &src[b..])).expect("write");
    eprintln!("blessed the pipeline golden digest into {path}");
}

#[test]
fn golden_pipeline_digest_matches_checked_in_constant() {
    let (rgb, depth) = frame();
    let r = run(&config(), &rgb, &depth).expect("golden frame runs");
    let line = digest_line(&rgb, &depth, &r);
    eprintln!("{line}");
    if std::env::var_os("REGOLITH_GOLDEN_BLESS").is_some() {
        bless(&line);
        return;
    }
    assert_eq!(line, EXPECTED, "pipeline digest changed");
}

#[test]
fn golden_pipeline_outputs_have_the_scene_properties() {
    let (rgb, depth) = frame();
    let r = run(&config(), &rgb, &depth).expect("golden frame runs");
    let (w, h) = (WIDTH as usize, HEIGHT as usize);
    let n = w * h;
    let rep = &r.report;
    assert!(rep.integrity_checked, "period 1 checks the first frame");
    // Every nonzero depth is a valid point (all are within range).
    let nonzero = depth.iter().filter(|&&d| d != 0).count();
    assert_eq!(rep.valid_points, nonzero);
    assert!(nonzero > n / 2 && nonzero < n, "sky and dropouts are invalid");
    // Both heads answer on every pixel with one of their four classes.
    assert!(r.labels.iter().all(|&c| c < 4));
    assert!(r.confidence.iter().all(|&q| q > 0 && q <= 32768));
    let sem: u32 = rep.semantic_pixels.iter().sum();
    let rough: u32 = rep.roughness_pixels.iter().sum();
    assert_eq!((sem as usize, rough as usize), (n, n));
    // Flat floor far from the pillar and the image border: slope near 0, cost near 0.
    // Inside the pillar (a vertical wall): slope 90 deg, above t = 70 deg, cost 1.
    let at = |u: usize, v: usize| r.slope_cost[v * w + u];
    for (u, v) in [(4, 26), (27, 26)] {
        if depth[v * w + u] != 0 {
            let c = at(u, v);
            assert!(c.is_known() && c.0 < 3277, "floor ({u}, {v}): {c:?}");
        }
    }
    for (u, v) in [(15, 10), (14, 12)] {
        if depth[v * w + u] != 0 {
            assert_eq!(at(u, v), Cost::ONE, "pillar ({u}, {v})");
        }
    }
    // Sky pixels have no cell.
    assert!(r.pixel_cells[..5 * w].iter().all(|&c| c == NO_CELL));
    // Each grid has known cells; geometry is known only where a known normal lands, a
    // subset of the appearance cells; UseKnown makes c_H known on their union.
    let k = rep.known_cells;
    let app = k[GridLayer::Appearance.index()];
    let geo = k[GridLayer::Geometry.index()];
    assert!(k.iter().all(|&c| c > 0), "{k:?}");
    assert!(geo <= app);
    assert_eq!(k[GridLayer::Hybrid.index()], app);
    assert_eq!(k[GridLayer::Semantic.index()], app);
    // The pillar's cells cost more than the floor's in the geometry grid.
    let g = &r.grids[GridLayer::Geometry.index() * r.cells..][..r.cells];
    let max = g.iter().filter(|c| c.is_known()).map(|c| c.0).max();
    assert_eq!(max, Some(Cost::ONE.0));
}

#[test]
fn golden_pipeline_is_repeatable() {
    let (rgb, depth) = frame();
    let a = run(&config(), &rgb, &depth).expect("runs");
    let b = run(&config(), &rgb, &depth).expect("runs");
    assert_eq!(digest_line(&rgb, &depth, &a), digest_line(&rgb, &depth, &b));
}
