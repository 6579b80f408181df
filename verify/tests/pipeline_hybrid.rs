//! The hybrid pipeline (`regolith_core::pipeline`) against the same frame run stage by
//! stage through the core's separately verified public functions: the engine, the
//! appearance cost maps, per-pixel fusion, the geometry half (`process_depth`), grid
//! aggregation and map fusion. Every output (labels, confidences, slope costs, the
//! pixel-to-cell table and all five grids) must be identical, for random small networks,
//! depth frames and configurations, in both model arrangements; plus the construction
//! errors, the buffer errors and the integrity-check schedule.

mod model_common;

use model_common::{centre_logits, unet, Rng};
use proptest::prelude::*;
use regolith_core::appearance_cost::{appearance_costs, ReductionTable};
use regolith_core::backproject::Point;
use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::error::{BufferKind, Error};
use regolith_core::fusion::{fuse_maps, UnknownPolicy, Weights};
use regolith_core::geometry::{process_depth, FrameBuffers, GeometryConfig, Scratch as GScratch};
use regolith_core::grid::{
    aggregate, aggregate_iter, Aggregation, CellAccumulator, GridConfig, NO_CELL,
};
use regolith_core::model::layout::HeadRepr;
use regolith_core::model::{run, HeadTask, Input, ModelView};
use regolith_core::normals::{Normal, NormalConfig, WindowMoments};
use regolith_core::pipeline::{
    FrameIn, GridLayer, Mismatch, ModelSlot, Models, Outputs, Pipeline, PipelineConfig,
    PipelineError, Scratch, Sizes,
};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_core::source_veto::apply_veto;
use regolith_quant::blob_writer::{write, GraphDesc, LayerDesc, PlanOptions};
use regolith_verify::nn_reference::exp_table_q30;

/// A random 2-level UNet on `h x w` RGB with the given heads (task, classes), centred.
fn net(h: usize, w: usize, heads: &[(HeadTask, u16)], seed: u64, rgb: &[u8]) -> Vec<u8> {
    let channels: u16 = heads.iter().map(|h| h.1).sum();
    let mut g: GraphDesc = unet(2, 2, h, w, channels as usize, seed);
    centre_logits(&mut g, rgb);
    g.layers.pop();
    let mut first = 0u16;
    for &(task, classes) in heads {
        g.layers.push(LayerDesc::Head {
            input: g.output,
            exp_table: exp_table_q30(0.05),
            head: HeadRepr {
                task,
                first_channel: if heads.len() == 1 { 0 } else { first },
                classes: if heads.len() == 1 { 0 } else { classes },
            },
        });
        first += classes;
    }
    write(&g, PlanOptions::default()).unwrap().0
}

fn geometry(w: u16, h: u16, grid: GridConfig, radius: u8) -> GeometryConfig {
    let f = w as f64 * 0.9;
    GeometryConfig {
        camera: Camera {
            intrinsics: Intrinsics::from_f64(w, h, f, f, w as f64 / 2.0, h as f64 / 2.0).unwrap(),
            extrinsics: Extrinsics::mast(1.2, 0.3, 25.0).unwrap(),
        },
        normals: NormalConfig {
            radius_px: radius,
            min_neighbours: 3,
            ..NormalConfig::FIXED_5X5
        },
        slope_cost: SlopeCostParams::DEFAULT,
        grid,
    }
}

/// Owned buffers of the sizes the pipeline states.
struct Bufs {
    arena: Vec<i8>,
    rays: Vec<[i64; 3]>,
    moments: Vec<WindowMoments>,
    points: Vec<Point>,
    cells: Vec<CellAccumulator>,
    shares: Vec<Cost>,
    labels: Vec<u8>,
    confidence: Vec<u16>,
    slope: Vec<Cost>,
    pixel_cells: Vec<u32>,
    grids: Vec<Cost>,
}

impl Bufs {
    fn new(s: &Sizes) -> Bufs {
        Bufs {
            arena: vec![0; s.arena],
            rays: vec![[0; 3]; s.rays],
            moments: vec![WindowMoments::ZERO; s.moments],
            points: vec![Point::INVALID; s.points],
            cells: vec![CellAccumulator::default(); s.accumulators],
            shares: vec![Cost::UNKNOWN; s.shares],
            labels: vec![0; s.labels],
            confidence: vec![0; s.labels],
            slope: vec![Cost::ZERO; s.pixel_layers],
            pixel_cells: vec![0; s.pixel_layers],
            grids: vec![Cost::ZERO; s.grids],
        }
    }

    fn process(
        &mut self,
        p: &mut Pipeline<'_>,
        rgb: &[u8],
        depth: &[u16],
    ) -> Result<regolith_core::pipeline::FrameReport, PipelineError> {
        p.process(
            &FrameIn { rgb, depth },
            &mut Scratch {
                arena: &mut self.arena,
                rays: &mut self.rays,
                moments: &mut self.moments,
                points: &mut self.points,
                cells: &mut self.cells,
                shares: &mut self.shares,
            },
            &mut Outputs {
                labels: &mut self.labels,
                confidence: &mut self.confidence,
                pixel_slope_cost: &mut self.slope,
                pixel_cells: &mut self.pixel_cells,
                grids: &mut self.grids,
            },
        )
    }
}

/// The frame stage by stage; returns (labels, confidence, slope cost, cells, grids).
#[allow(clippy::type_complexity)]
fn staged(
    cfg: &PipelineConfig<'_>,
    rgb: &[u8],
    depth: &[u16],
) -> (Vec<u8>, Vec<u16>, Vec<Cost>, Vec<u32>, Vec<Cost>) {
    let g = &cfg.geometry;
    let n = g.pixels();
    let mut labels = vec![0u8; 2 * n];
    let mut conf = vec![0u16; 2 * n];
    fn infer<'b>(bytes: &'b [u8], rgb: &[u8], l: &mut [u8], c: &mut [u16]) -> ModelView<'b> {
        let v = ModelView::new_checked(bytes).unwrap();
        let mut arena = vec![0i8; v.arena_len()];
        run(&v, Input::Rgb(rgb), &mut arena, l, c).unwrap();
        v
    }
    match cfg.models {
        Models::Multitask(b) => {
            let v = infer(b, rgb, &mut labels, &mut conf);
            if v.head(0).unwrap().task == HeadTask::Roughness {
                let (a, b) = labels.split_at_mut(n);
                a.swap_with_slice(b);
                let (a, b) = conf.split_at_mut(n);
                a.swap_with_slice(b);
            }
        }
        Models::TwoNets {
            semantic,
            roughness,
        } => {
            let (ls, lr) = labels.split_at_mut(n);
            let (cs, cr) = conf.split_at_mut(n);
            infer(semantic, rgb, ls, cs);
            infer(roughness, rgb, lr, cr);
        }
    }
    let mut c_sem = vec![Cost::ZERO; n];
    let mut c_rough = vec![Cost::ZERO; n];
    let mut c_app = vec![Cost::ZERO; n];
    appearance_costs(&labels[..n], &conf[..n], &cfg.semantic, &mut c_sem).unwrap();
    appearance_costs(&labels[n..], &conf[n..], &cfg.roughness, &mut c_rough).unwrap();
    let aw = &cfg.appearance_weights;
    fuse_maps(&c_sem, &c_rough, aw, UnknownPolicy::Strict, &mut c_app).unwrap();

    let l = g.scratch_lens();
    let (mut points, mut normals) = (vec![Point::INVALID; n], vec![Normal::UNKNOWN; n]);
    let mut slopes = vec![regolith_core::Angle(0); n];
    let (mut costs, mut cells) = (vec![Cost::ZERO; n], vec![0u32; n]);
    let mut grid_g = vec![Cost::ZERO; g.grid.cells()];
    let (mut rays, mut mom) = (
        vec![[0i64; 3]; l.rays],
        vec![WindowMoments::ZERO; l.moments],
    );
    let mut acc = vec![CellAccumulator::default(); l.cells];
    process_depth(
        g,
        depth,
        &mut FrameBuffers {
            points: &mut points,
            normals: &mut normals,
            slopes: &mut slopes,
            pixel_costs: &mut costs,
            pixel_cells: &mut cells,
            grid: &mut grid_g,
        },
        &mut GScratch {
            rays: &mut rays,
            moments: &mut mom,
            cells: &mut acc,
        },
    )
    .unwrap();
    let m = g.grid.cells();
    let mut grids = vec![Cost::ZERO; 5 * m];
    for (k, layer) in [&c_sem, &c_rough, &c_app].into_iter().enumerate() {
        aggregate(
            &g.grid,
            &cells,
            layer,
            &mut acc,
            &mut grids[k * m..(k + 1) * m],
        )
        .unwrap();
    }
    grids[3 * m..4 * m].copy_from_slice(&grid_g);
    let (a, rest) = grids.split_at_mut(3 * m);
    let (geo, hyb) = rest.split_at_mut(m);
    fuse_maps(&a[2 * m..], geo, &cfg.hybrid_weights, cfg.one_sided, hyb).unwrap();
    if let Some(v) = cfg.class_veto {
        for (c, lethal) in class_veto_reference(&labels[..n], &conf[..n], &cells, m, v)
            .into_iter()
            .enumerate()
        {
            if lethal {
                grids[2 * m + c] = Cost::ONE;
                grids[4 * m + c] = Cost::ONE;
            }
        }
    }
    (labels, conf, costs, cells, grids)
}

/// The class veto in f64, per cell: forbidden where the share of the cell's pixels that are
/// `v`'s class at confidence >= its confidence, `hits / pixels` as a real, reaches the share.
/// The core keeps the share as a Q15 cost (rounded half up), so the real is rounded to Q15
/// before the compare; a cell no pixel reaches is never forbidden.
fn class_veto_reference(
    labels: &[u8],
    conf: &[u16],
    cells: &[u32],
    m: usize,
    v: ClassVeto,
) -> Vec<bool> {
    let mut pixels = vec![0u32; m];
    let mut hits = vec![0u32; m];
    for ((&l, &q), &c) in labels.iter().zip(conf).zip(cells) {
        if c == NO_CELL {
            continue;
        }
        pixels[c as usize] += 1;
        if l == v.class() && q as f64 / 32768.0 >= v.confidence() as f64 / 32768.0 {
            hits[c as usize] += 1;
        }
    }
    pixels
        .iter()
        .zip(&hits)
        .map(|(&p, &h)| {
            let share = h as f64 / p as f64;
            p > 0 && (share * 32768.0 + 0.5).floor() >= v.share().0 as f64
        })
        .collect()
}

/// A depth frame: a tilted plane with bumps, holes and far returns.
fn depth_frame(w: usize, h: usize, seed: u64) -> Vec<u16> {
    let mut rng = Rng::new(seed);
    (0..w * h)
        .map(|i| {
            let (u, v) = ((i % w) as i64, (i / w) as i64);
            match rng.range(0, 20) {
                0 => 0,
                1 => rng.range(200, 60000) as u16,
                _ => (1500 + 9000 * (h as i64 - v) / h as i64 + 7 * u + rng.range(-40, 40)) as u16,
            }
        })
        .collect()
}

fn rgb_frame(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng::new(seed ^ 0xc0105);
    (0..w * h * 3).map(|_| rng.next() as u8).collect()
}

const SR: [(HeadTask, u16); 2] = [(HeadTask::Semantic, 4), (HeadTask::Roughness, 4)];
const RS: [(HeadTask, u16); 2] = [(HeadTask::Roughness, 4), (HeadTask::Semantic, 4)];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn pipeline_equals_the_stages_run_one_by_one(
        wq in 2usize..6, hq in 2usize..5, seed in any::<u64>(),
        two_nets in any::<bool>(), roughness_first in any::<bool>(),
        ws in 0u16..=32768, wa in 0u16..=32768, use_known in any::<bool>(),
        max in any::<bool>(), cells_x in 1u16..40, cells_y in 1u16..40, res in 50u16..800,
        radius in 1u8..4,
        // Mostly on, at confidences the random heads reach (their top-class softmax).
        veto in proptest::option::weighted(0.75, (0u8..4, 1u16..=20000, 1u16..=32768)),
    ) {
        let (w, h) = (wq * 4, hq * 4);
        let rgb = rgb_frame(w, h, seed);
        let depth = depth_frame(w, h, seed);
        let (multi, sem, rough);
        let models = if two_nets {
            sem = net(h, w, &[(HeadTask::Semantic, 4)], seed, &rgb);
            rough = net(h, w, &[(HeadTask::Unspecified, 4)], seed ^ 1, &rgb);
            Models::TwoNets { semantic: &sem, roughness: &rough }
        } else {
            multi = net(h, w, if roughness_first { &RS } else { &SR }, seed, &rgb);
            Models::Multitask(&multi)
        };
        let grid = GridConfig {
            cells_x, cells_y, resolution_mm: res,
            aggregation: if max { Aggregation::Max } else { Aggregation::Mean },
        };
        let mut cfg = PipelineConfig::new(geometry(w as u16, h as u16, grid, radius), models);
        cfg.appearance_weights = Weights::from_q15(ws);
        cfg.hybrid_weights = Weights::from_q15(wa);
        cfg.one_sided = if use_known { UnknownPolicy::UseKnown } else { UnknownPolicy::Strict };
        cfg.class_veto = veto.and_then(|(c, q, s)| ClassVeto::new(c, q, Cost(s)));
        let mut p = Pipeline::new(&cfg).unwrap();
        let mut b = Bufs::new(&p.sizes());
        let report = b.process(&mut p, &rgb, &depth).unwrap();
        let (labels, conf, costs, cells, grids) = staged(&cfg, &rgb, &depth);
        prop_assert_eq!(&b.labels, &labels);
        prop_assert_eq!(&b.confidence, &conf);
        prop_assert_eq!(&b.slope, &costs);
        prop_assert_eq!(&b.pixel_cells, &cells);
        prop_assert_eq!(&b.grids, &grids);
        let m = grid.cells();
        for layer in GridLayer::ALL {
            let known = grids[layer.index() * m..][..m].iter().filter(|c| c.is_known()).count();
            prop_assert_eq!(report.known_cells[layer.index()], known);
        }
        let n = w * h;
        for k in 0..4u8 {
            let count = |s: &[u8]| s.iter().filter(|&&c| c == k).count() as u32;
            prop_assert_eq!(report.semantic_pixels[k as usize], count(&labels[..n]));
            prop_assert_eq!(report.roughness_pixels[k as usize], count(&labels[n..]));
        }
        // A one-sided cell is never free by accident: strict leaves it unknown (unless the
        // class veto forbids it).
        if !use_known && cfg.class_veto.is_none() {
            for c in 0..m {
                let (a, g) = (grids[2 * m + c], grids[3 * m + c]);
                prop_assert_eq!(grids[4 * m + c].is_known(), a.is_known() && g.is_known());
            }
        }
        // Same input, same bits, again (no state leaks between frames).
        let first = b.grids.clone();
        b.process(&mut p, &rgb, &depth).unwrap();
        prop_assert_eq!(&b.grids, &first);
    }
}

fn small() -> (Vec<u8>, Vec<u16>, Vec<u8>, GeometryConfig) {
    let (w, h) = (12, 8);
    let rgb = rgb_frame(w, h, 3);
    let model = net(h, w, &SR, 3, &rgb);
    let g = geometry(w as u16, h as u16, GridConfig::DEFAULT, 2);
    (rgb, depth_frame(w, h, 3), model, g)
}

#[test]
fn integrity_is_rechecked_on_the_configured_frames() {
    let (rgb, depth, model, g) = small();
    for period in [1u32, 3, 7] {
        let mut cfg = PipelineConfig::new(g, Models::Multitask(&model));
        cfg.integrity_period = period;
        let mut p = Pipeline::new(&cfg).unwrap();
        let mut b = Bufs::new(&p.sizes());
        for frame in 0..15u32 {
            let r = b.process(&mut p, &rgb, &depth).unwrap();
            // The fixture exercises the whole map: varied classes and known hybrid cells.
            assert!(r.semantic_pixels.iter().filter(|&&n| n > 0).count() > 1);
            assert!(r.known_cells[GridLayer::Hybrid.index()] > 0);
            assert_eq!(
                r.integrity_checked,
                frame % period == 0,
                "period {period}, frame {frame}"
            );
        }
    }
}

#[test]
fn construction_refuses_what_does_not_fit() {
    let (rgb, _, model, g) = small();
    let mut cfg = PipelineConfig::new(g, Models::Multitask(&model));
    cfg.integrity_period = 0;
    assert!(matches!(
        Pipeline::new(&cfg).unwrap_err(),
        PipelineError::Core(Error::Config(_))
    ));

    // A camera of another size than the network's input.
    let other = geometry(16, 8, GridConfig::DEFAULT, 2);
    let e = Pipeline::new(&PipelineConfig::new(other, Models::Multitask(&model))).unwrap_err();
    assert_eq!(
        e,
        PipelineError::Mismatch {
            slot: ModelSlot::Multitask,
            what: Mismatch::Input {
                height: 8,
                width: 12,
                channels: 3,
                camera: (16, 8)
            }
        }
    );
    assert_eq!(
        e.to_string(),
        "multitask model takes 12x8x3 input, the camera gives 16x8x3"
    );

    // A table with three classes for a four-class head.
    let mut cfg = PipelineConfig::new(g, Models::Multitask(&model));
    cfg.semantic = ReductionTable::from_reals(&[0.8, 0.7, 0.5]).unwrap();
    assert_eq!(
        Pipeline::new(&cfg).unwrap_err(),
        PipelineError::Mismatch {
            slot: ModelSlot::Semantic,
            what: Mismatch::Classes { table: 3, head: 4 }
        }
    );

    // A single-task model as the multitask one, and a semantic net in the roughness slot.
    let single = net(8, 12, &[(HeadTask::Semantic, 4)], 5, &rgb);
    let e = Pipeline::new(&PipelineConfig::new(g, Models::Multitask(&single))).unwrap_err();
    assert_eq!(
        e,
        PipelineError::Mismatch {
            slot: ModelSlot::Multitask,
            what: Mismatch::Heads { count: 1 }
        }
    );
    let two = Models::TwoNets {
        semantic: &single,
        roughness: &single,
    };
    assert_eq!(
        Pipeline::new(&PipelineConfig::new(g, two)).unwrap_err(),
        PipelineError::Mismatch {
            slot: ModelSlot::Roughness,
            what: Mismatch::Task {
                found: HeadTask::Semantic
            }
        }
    );

    // A corrupted blob is refused at construction with the model named.
    let mut bad = model.clone();
    let last = bad.len() - 1;
    bad[last] ^= 1;
    assert!(matches!(
        Pipeline::new(&PipelineConfig::new(g, Models::Multitask(&bad))).unwrap_err(),
        PipelineError::Model {
            slot: ModelSlot::Multitask,
            ..
        }
    ));
}

#[test]
fn every_wrong_buffer_is_named_before_anything_runs() {
    let (rgb, depth, model, g) = small();
    let mut p = Pipeline::new(&PipelineConfig::new(g, Models::Multitask(&model))).unwrap();
    let s = p.sizes();
    let named = |e: PipelineError| match e {
        PipelineError::Core(Error::BufferLength { buffer, .. }) => buffer,
        other => panic!("{other:?}"),
    };
    let mut b = Bufs::new(&s);
    assert_eq!(
        named(b.process(&mut p, &rgb[1..], &depth).unwrap_err()),
        BufferKind::Rgb
    );
    assert_eq!(
        named(b.process(&mut p, &rgb, &depth[1..]).unwrap_err()),
        BufferKind::Depth
    );
    type Spoil = fn(&mut Bufs);
    let cases: [(Spoil, BufferKind); 8] = [
        (|b| b.labels.push(0), BufferKind::Classes),
        (
            |b| {
                b.confidence.pop();
            },
            BufferKind::Confidence,
        ),
        (|b| b.slope.push(Cost::ZERO), BufferKind::PixelCosts),
        (|b| b.pixel_cells.push(0), BufferKind::PixelCells),
        (
            |b| {
                b.grids.pop();
            },
            BufferKind::Cells,
        ),
        (
            |b| {
                b.arena.pop();
            },
            BufferKind::Scratch,
        ),
        (
            |b| {
                b.points.pop();
            },
            BufferKind::Scratch,
        ),
        (
            |b| {
                b.shares.pop();
            },
            BufferKind::Scratch,
        ),
    ];
    for (spoil, kind) in cases {
        let mut b = Bufs::new(&s);
        spoil(&mut b);
        b.grids.iter_mut().for_each(|c| *c = Cost(12345));
        assert_eq!(named(b.process(&mut p, &rgb, &depth).unwrap_err()), kind);
        if kind != BufferKind::Cells {
            assert!(
                b.grids.iter().all(|&c| c == Cost(12345)),
                "output written before the error"
            );
        }
    }
    // Longer scratch is accepted and gives the same result.
    let mut exact = Bufs::new(&s);
    exact.process(&mut p, &rgb, &depth).unwrap();
    let mut roomy = Bufs::new(&s);
    roomy.arena.resize(s.arena + 100, 7);
    roomy.points.resize(s.points + 3, Point::INVALID);
    roomy.shares.resize(s.shares + 5, Cost(9));
    roomy.process(&mut p, &rgb, &depth).unwrap();
    assert_eq!(roomy.grids, exact.grids);
}

#[test]
fn memory_plan_is_the_byte_size_of_the_stated_buffers() {
    let (_, _, model, g) = small();
    let p = Pipeline::new(&PipelineConfig::new(g, Models::Multitask(&model))).unwrap();
    let s = p.sizes();
    let m = s.memory().unwrap();
    use std::mem::size_of_val;
    let b = Bufs::new(&s);
    let scratch = size_of_val(&b.rays[..])
        + size_of_val(&b.moments[..])
        + size_of_val(&b.points[..])
        + size_of_val(&b.cells[..])
        + size_of_val(&b.shares[..]);
    let outputs = size_of_val(&b.labels[..])
        + size_of_val(&b.confidence[..])
        + size_of_val(&b.slope[..])
        + size_of_val(&b.pixel_cells[..])
        + size_of_val(&b.grids[..]);
    assert_eq!(m.arena, ModelView::new_checked(&model).unwrap().arena_len());
    assert_eq!(m.scratch, scratch);
    assert_eq!(m.outputs, outputs);
    assert_eq!(m.total_working, m.arena + scratch + outputs);
    assert_eq!(m.input, 12 * 8 * 5);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The core's veto stages (per-pixel hit, mean aggregation, lethal veto) on random
    /// labels, confidences, cells and fused costs against the f64 reference.
    #[test]
    fn class_veto_equals_the_f64_reference(
        pixels in proptest::collection::vec((0u8..4, 0u16..=32768, 0u32..7), 1..200),
        fused in proptest::collection::vec(prop_oneof![0u16..=32768, Just(0xFFFFu16)], 6),
        class in 0u8..4, confidence in 1u16..=32768, share in 1u16..=32768,
        max in any::<bool>(), at_pixel in any::<bool>(), at_cell in any::<bool>(),
        pick in any::<proptest::sample::Index>(),
    ) {
        let m = 6;
        // Half the cases put a threshold exactly on a value that occurs: a pixel's
        // confidence, or cell 0's share of hits rounded to Q15 (the boundaries).
        let confidence = if at_pixel { pick.get(&pixels).1.max(1) } else { confidence };
        let share = if at_cell {
            let v = ClassVeto::new(class, confidence, Cost::ONE).unwrap();
            let in0 = pixels.iter().filter(|p| p.2 == 0);
            let (n, h) = in0.fold((0u32, 0u32), |(n, h), p| (n + 1, h + (v.hit(p.0, p.1) == Cost::ONE) as u32));
            if n == 0 { share } else { (((65536 * h + n) / (2 * n)) as u16).max(1) }
        } else {
            share
        };
        let v = ClassVeto::new(class, confidence, Cost(share)).unwrap();
        // Cell 6 stands for a pixel outside the grid.
        let cells: Vec<u32> = pixels.iter().map(|p| if p.2 == 6 { NO_CELL } else { p.2 }).collect();
        let labels: Vec<u8> = pixels.iter().map(|p| p.0).collect();
        let conf: Vec<u16> = pixels.iter().map(|p| p.1).collect();
        // The share is a mean whatever the grid's rule (the pipeline copies the grid config).
        let grid = GridConfig {
            cells_x: 3, cells_y: 2, resolution_mm: 100,
            aggregation: if max { Aggregation::Max } else { Aggregation::Mean },
        };
        let mean = GridConfig { aggregation: Aggregation::Mean, ..grid };
        let mut acc = vec![CellAccumulator::default(); m];
        let mut shares = vec![Cost::ZERO; m];
        let hits = labels.iter().zip(&conf).map(|(&l, &q)| v.hit(l, q));
        aggregate_iter(&mean, &cells, hits, &mut acc, &mut shares).unwrap();
        let mut out: Vec<Cost> = fused.iter().map(|&c| Cost(c)).collect();
        apply_veto(&mut out, &shares, v.veto()).unwrap();
        let want = class_veto_reference(&labels, &conf, &cells, m, v);
        for c in 0..m {
            let expected = if want[c] { Cost::ONE } else { Cost(fused[c]) };
            prop_assert_eq!(out[c], expected, "cell {}", c);
        }
    }
}
