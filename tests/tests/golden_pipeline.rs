//! The hybrid pipeline's golden digests (`regolith_tests::pipeline`): every output of one
//! frame through `Pipeline::process` (labels, confidences, slope cost, pixel cells, the five
//! grids) and the frame report, one line per case compared with the checked-in constants.
//! `scripts/cross_check.sh` runs this on x86_64, big-endian PowerPC and AArch64 and diffs
//! the printed lines; `scripts/ffi_check.sh` checks the C interface gives the small case's.
//!
//! Besides the digests, the outputs are checked against properties of the scene that do not
//! come from the code under test, so a digest of degenerate outputs cannot pass.

use regolith_core::cost::Cost;
use regolith_core::grid::NO_CELL;
use regolith_core::pipeline::{GridLayer, PipelineConfig};
use regolith_tests::pipeline::{
    config, config_full, digest_line, frame_of, run, PipelineRun, Spec, EXPECTED, EXPECTED_FULL,
    FULL, PILLAR_MM, SMALL,
};
use std::sync::OnceLock;

fn bless(small: &str, full: &str) {
    if !cfg!(target_arch = "x86_64") {
        panic!("bless the golden digests from an x86_64 run only");
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/pipeline.rs");
    let src = std::fs::read_to_string(path).expect("read pipeline.rs");
    let (begin, end) = ("// BEGIN GOLDEN\n", "// END GOLDEN\n");
    let a = src.find(begin).expect("begin marker") + begin.len();
    let b = src.find(end).expect("end marker");
    let block = format!(
        "/// The golden line of [`digest_line`] for [`SMALL`].\n\
         pub const EXPECTED: &str = \"{small}\";\n\
         /// The golden line of [`digest_line`] for [`FULL`].\n\
         pub const EXPECTED_FULL: &str = \"{full}\";\n"
    );
    std::fs::write(path, format!("{}{}{}", &src[..a], block, &src[b..])).expect("write");
    eprintln!("blessed the pipeline golden digests into {path}");
}

type Case = (String, Vec<u16>, PipelineRun);

fn case(spec: &Spec, cfg: &PipelineConfig<'_>) -> Case {
    let (rgb, depth) = frame_of(spec);
    let r = run(cfg, &rgb, &depth).expect("golden frame runs");
    (digest_line(spec.name, &rgb, &depth, &r), depth, r)
}

/// The full-size case, run once for both tests (it takes seconds under qemu).
fn full() -> &'static Case {
    static FULL_CASE: OnceLock<Case> = OnceLock::new();
    FULL_CASE.get_or_init(|| case(&FULL, &config_full()))
}

#[test]
fn golden_pipeline_digests_match_checked_in_constants() {
    let (small, _, _) = case(&SMALL, &config());
    let full = &full().0;
    // One line per case, for scripts/cross_check.sh to compare across CPUs.
    eprintln!("{small}\n{full}");
    if std::env::var_os("REGOLITH_GOLDEN_BLESS").is_some() {
        bless(&small, full);
        return;
    }
    assert_eq!(small, EXPECTED, "small pipeline digest changed");
    assert_eq!(full, EXPECTED_FULL, "full-size pipeline digest changed");
}

/// Properties of the scene every case must show.
fn check_scene(spec: &Spec, depth: &[u16], r: &PipelineRun) {
    let (w, h) = (spec.width as usize, spec.height as usize);
    let n = w * h;
    let rep = &r.report;
    assert!(rep.integrity_checked, "period 1 checks the first frame");
    // Every nonzero depth is a valid point (all are within range).
    let nonzero = depth.iter().filter(|&&d| d != 0).count();
    assert_eq!(rep.valid_points, nonzero);
    assert!(
        nonzero > n / 2 && nonzero < n,
        "sky and dropouts are invalid"
    );
    // Both heads answer on every pixel with one of their four classes.
    assert!(r.labels.iter().all(|&c| c < 4));
    assert!(r.confidence.iter().all(|&q| q > 0 && q <= 32768));
    let sem: u32 = rep.semantic_pixels.iter().sum();
    let rough: u32 = rep.roughness_pixels.iter().sum();
    assert_eq!((sem as usize, rough as usize), (n, n));
    // Flat floor far from the pillar and the image border: slope near 0, cost near 0.
    // Inside the pillar (a vertical wall): slope 90 deg, above t = 70 deg, cost 1.
    let at = |u: usize, v: usize| (depth[v * w + u] != 0).then(|| r.slope_cost[v * w + u]);
    let floor_row = h * 13 / 16;
    for u in [w / 8, w * 7 / 8 - 1] {
        if let Some(c) = at(u, floor_row) {
            assert!(
                c.is_known() && c.0 < 3277,
                "floor ({u}, {floor_row}): {c:?}"
            );
        }
    }
    let pillar_rows = spec.focal_px * 800 / PILLAR_MM;
    let (pu, pv) = (
        ((spec.pillar_columns[0] + spec.pillar_columns[1]) / 2) as usize,
        (spec.horizon_row + pillar_rows / 2) as usize,
    );
    for (u, v) in [(pu, pv), (pu - 1, pv + 2)] {
        if let Some(c) = at(u, v) {
            assert_eq!(c, Cost::ONE, "pillar ({u}, {v})");
        }
    }
    // Sky pixels have no cell.
    let sky = (spec.horizon_row as usize + 1) * w;
    assert!(r.pixel_cells[..sky].iter().all(|&c| c == NO_CELL));
    // Each grid has known cells; geometry is known only where a known normal lands, a
    // subset of the appearance cells; UseKnown makes c_H known on their union.
    let k = rep.known_cells;
    let app = k[GridLayer::Appearance.index()];
    let geo = k[GridLayer::Geometry.index()];
    assert!(k.iter().all(|&c| c > 0), "{k:?}");
    assert!(geo <= app);
    assert_eq!(k[GridLayer::Hybrid.index()], app);
    assert_eq!(k[GridLayer::Semantic.index()], app);
    // The pillar's cells cost 1 in the geometry grid.
    let g = &r.grids[GridLayer::Geometry.index() * r.cells..][..r.cells];
    let max = g.iter().filter(|c| c.is_known()).map(|c| c.0).max();
    assert_eq!(max, Some(Cost::ONE.0));
}

#[test]
fn golden_pipeline_outputs_have_the_scene_properties() {
    let (_, depth, r) = case(&SMALL, &config());
    check_scene(&SMALL, &depth, &r);
    let (_, depth, r) = full();
    check_scene(&FULL, depth, r);
    // The trained model finds more than one class on the full-size frame.
    let classes = r.report.semantic_pixels.iter().filter(|&&n| n > 0).count();
    assert!(classes > 1, "{:?}", &r.report.semantic_pixels[..4]);
}

#[test]
fn golden_pipeline_is_repeatable() {
    let (a, _, _) = case(&SMALL, &config());
    let (b, _, _) = case(&SMALL, &config());
    assert_eq!(a, b);
}
