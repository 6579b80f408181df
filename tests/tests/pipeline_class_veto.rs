//! The pipeline's class veto on the golden 32x32 frame ([`SMALL`]): the head's labels,
//! confidences and pixel-to-cell table of the veto-off run say which cells hold enough
//! confident pixels of the class; exactly those cells become 1.0 in c_A and c_H, and every
//! other output (per-pixel outputs, c_sem, c_rough, c_G, the other cells) stays bit for bit.

use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::error::{ConfigError, Error};
use regolith_core::grid::NO_CELL;
use regolith_core::pipeline::{GridLayer, Pipeline, PipelineError};
use regolith_tests::pipeline::{config, frame, run, PipelineRun};

const SAND: u8 = 2;

/// Per cell, (pixels, hits) counted from the veto-off run's outputs.
fn hits_per_cell(r: &PipelineRun, veto: ClassVeto) -> Vec<(u32, u32)> {
    let n = r.pixel_cells.len();
    let mut per = vec![(0u32, 0u32); r.cells];
    for i in 0..n {
        let c = r.pixel_cells[i];
        if c == NO_CELL {
            continue;
        }
        let e = &mut per[c as usize];
        e.0 += 1;
        // Semantic labels are the first `n` entries.
        if r.labels[i] == veto.class() && r.confidence[i] >= veto.confidence() {
            e.1 += 1;
        }
    }
    per
}

/// Runs the frame with `veto` and checks it against the veto-off run; returns the number
/// of cells the veto forbade.
fn check(veto: ClassVeto) -> usize {
    let (rgb, depth) = frame();
    let off = run(&config(), &rgb, &depth).unwrap();
    let mut cfg = config();
    cfg.class_veto = Some(veto);
    let on = run(&cfg, &rgb, &depth).unwrap();
    on.assert_sources_unchanged(&off);
    let per = hits_per_cell(&off, veto);
    let mut forbidden = 0;
    for (c, &(pixels, hits)) in per.iter().enumerate() {
        // share >= S, with the share rounded to Q15 as the core stores it:
        // round(32768 h / p) >= S  <=>  65536 h + p >= 2 S p  (integers, no division).
        let lethal = pixels > 0
            && 65536 * hits as u64 + pixels as u64 >= 2 * veto.share().0 as u64 * pixels as u64;
        forbidden += lethal as usize;
        for l in [GridLayer::Appearance, GridLayer::Hybrid] {
            let (a, b) = (off.layer(l)[c], on.layer(l)[c]);
            if lethal {
                assert_eq!(b, Cost::ONE, "{l:?} cell {c}: {hits} of {pixels} hits");
            } else {
                assert_eq!(b, a, "{l:?} cell {c}: {hits} of {pixels} hits");
            }
        }
    }
    let k = |r: &PipelineRun, l: GridLayer| r.report.known_cells[l.index()];
    let known = |g: &[Cost]| g.iter().filter(|c| c.is_known()).count();
    assert_eq!(
        k(&on, GridLayer::Hybrid),
        known(on.layer(GridLayer::Hybrid))
    );
    forbidden
}

#[test]
fn cells_with_enough_confident_hits_are_forbidden_and_nothing_else_changes() {
    // Any sand pixel at any confidence forbids its cell: the frame has 151 sand pixels.
    let all = check(ClassVeto::new(SAND, 1, Cost(1)).unwrap());
    assert!(all > 0, "the fixture must exercise the veto");
    // The measured default (0.8, 0.5) and stricter rules forbid no more cells.
    let default = check(ClassVeto::new(SAND, 26214, Cost(16384)).unwrap());
    let whole = check(ClassVeto::new(SAND, 1, Cost::ONE).unwrap());
    assert!(default <= all && whole <= all);
    // Soil, most of the frame's pixels, is forbidden where it holds half a cell.
    let soil = check(ClassVeto::new(0, 1, Cost(16384)).unwrap());
    assert!(soil > 0);
    // At the confidence of the most confident sand pixel: a hit needs exactly that value.
    let (rgb, depth) = frame();
    let off = run(&config(), &rgb, &depth).unwrap();
    let n = off.pixel_cells.len();
    let top = (0..n)
        .filter(|&i| off.labels[i] == SAND && off.pixel_cells[i] != NO_CELL)
        .map(|i| off.confidence[i])
        .max()
        .unwrap();
    assert!(check(ClassVeto::new(SAND, top, Cost(1)).unwrap()) > 0);
    // A class no pixel has forbids nothing.
    assert_eq!(check(ClassVeto::new(3, 1, Cost(1)).unwrap()), 0);
}

#[test]
fn a_class_outside_the_semantic_table_is_refused() {
    let mut cfg = config();
    cfg.class_veto = ClassVeto::new(4, 1, Cost(1));
    assert_eq!(
        Pipeline::new(&cfg).unwrap_err(),
        PipelineError::Core(Error::Config(ConfigError::ClassVeto {
            class: 4,
            classes: 4
        }))
    );
    cfg.class_veto = ClassVeto::new(3, 1, Cost(1));
    assert!(Pipeline::new(&cfg).is_ok());
}
