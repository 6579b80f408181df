//! The pipeline's semantic veto on the golden 32x32 frame: where the veto-off run's c_sem grid
//! reaches the threshold, c_A and c_H become at least the floor (an unknown fused cell takes the
//! floor), every other cell and every other output stays bit for bit; with the class veto too,
//! the result is the same whichever rule is thought of as first.

use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::pipeline::GridLayer;
use regolith_core::source_veto::Veto;
use regolith_tests::pipeline::{config, frame, run};

/// What the rule makes of `fused` where c_sem is `sem`, written out here as the oracle.
fn expected(fused: Cost, sem: Cost, threshold: u16, floor: u16) -> Cost {
    let fires = sem.0 != 0xFFFF && sem.0 >= threshold;
    match (fires, fused.0) {
        (false, _) => fused,
        (true, 0xFFFF) => Cost(floor),
        (true, f) => Cost(f.max(floor)),
    }
}

/// Runs the frame with `veto` (and `class`) against the same run without the semantic veto;
/// returns the cells of c_H it raised.
fn check(threshold: u16, floor: u16, class: Option<ClassVeto>) -> usize {
    let (rgb, depth) = frame();
    let mut base = config();
    base.class_veto = class;
    let off = run(&base, &rgb, &depth).unwrap();
    let mut cfg = base;
    cfg.semantic_veto = Veto::new(Cost(threshold), Cost(floor));
    assert!(cfg.semantic_veto.is_some());
    let on = run(&cfg, &rgb, &depth).unwrap();
    on.assert_sources_unchanged(&off);
    let sem = off.layer(GridLayer::Semantic);
    let mut raised = 0;
    for l in [GridLayer::Appearance, GridLayer::Hybrid] {
        for (c, (&a, &b)) in off.layer(l).iter().zip(on.layer(l)).enumerate() {
            assert_eq!(
                b,
                expected(a, sem[c], threshold, floor),
                "{l:?} cell {c}: c_sem {}",
                sem[c].0
            );
            raised += usize::from(l == GridLayer::Hybrid && a != b);
        }
    }
    let known = |g: &[Cost]| g.iter().filter(|c| c.is_known()).count();
    let k = on.report.known_cells[GridLayer::Hybrid.index()];
    assert_eq!(k, known(on.layer(GridLayer::Hybrid)));
    raised
}

#[test]
fn cells_whose_semantic_cost_reaches_the_threshold_are_raised_and_nothing_else_changes() {
    let (rgb, depth) = frame();
    let off = run(&config(), &rgb, &depth).unwrap();
    let mut sem: Vec<u16> = off
        .layer(GridLayer::Semantic)
        .iter()
        .filter(|c| c.is_known())
        .map(|c| c.0)
        .collect();
    sem.sort_unstable();
    assert!(sem.len() > 10, "the fixture must have semantic cells");
    let median = sem[sem.len() / 2];
    let top = *sem.last().unwrap();
    // Lethal at the median: about half the seen cells.
    assert!(check(median, Cost::ONE.0, None) > 0);
    // A floor in the middle of those cells' fused costs: the dearer half stays, the cheaper
    // half rises to it.
    let hyb = off.layer(GridLayer::Hybrid);
    let mut under: Vec<u16> = off
        .layer(GridLayer::Semantic)
        .iter()
        .zip(hyb)
        .filter(|(s, h)| s.is_known() && s.0 >= median && h.is_known())
        .map(|(_, h)| h.0)
        .collect();
    under.sort_unstable();
    assert!(
        under.len() > 2,
        "the fixture must have fused cells under the veto"
    );
    let floor = under[under.len() / 2] + 1;
    assert!(
        floor <= *under.last().unwrap(),
        "the fused costs must differ"
    );
    assert!(check(median, floor, None) > 0);
    // At the dearest c_sem of the frame: a cell needs exactly that value.
    assert!(check(top, Cost::ONE.0, None) > 0);
    // Above every c_sem of the frame: nothing changes.
    if top < Cost::ONE.0 {
        assert_eq!(check(top + 1, Cost::ONE.0, None), 0);
    }
    // With the class veto (sand, any confidence, any share) as well.
    let sand = ClassVeto::new(2, 1, Cost(1));
    assert!(sand.is_some());
    check(median, Cost::ONE.0, sand);
    check(median, floor, sand);
}
