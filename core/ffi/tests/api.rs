//! The C interface called from Rust: its outputs equal the core's own `Pipeline` on the same
//! frame (both model arrangements), its sizes equal the core's memory plan, and every
//! refusal at the pointer boundary gives its status without touching the outputs.

use regolith_core::appearance_cost::ReductionTable;
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::pipeline::GridLayer;
use regolith_core::pipeline::{Models, Pipeline};
use regolith_core::source_veto::Veto;
use regolith_ffi::*;
use regolith_tests::pipeline::{camera, config, frame, run, PipelineRun, MODEL};
use std::ptr::{null, null_mut};

/// Single-head 32x32 UNet, 4 classes, task unspecified (takes the slot it is given).
static SINGLE: &[u8] = include_bytes!("../../../tests/golden/unet_tiny.rgm");

/// The C configuration of `regolith_tests::pipeline::config()`, written field by field.
fn c_config(model: &[u8]) -> RegolithConfig {
    let mut c = std::mem::MaybeUninit::<RegolithConfig>::uninit();
    // SAFETY: a valid pointer to writable storage for one config.
    assert_eq!(
        unsafe { regolith_config_default(c.as_mut_ptr()) },
        RegolithStatus::Ok
    );
    // SAFETY: regolith_config_default wrote it.
    let mut c = unsafe { c.assume_init() };
    let cam = camera();
    let i = cam.intrinsics;
    c.width = i.width;
    c.height = i.height;
    c.fx_q16 = i.fx_q16;
    c.fy_q16 = i.fy_q16;
    c.cx_q16 = i.cx_q16;
    c.cy_q16 = i.cy_q16;
    for (k, v) in cam.extrinsics.rotation_q30.iter().flatten().enumerate() {
        c.rotation_q30[k] = *v;
    }
    c.translation_mm = cam.extrinsics.translation_mm;
    c.grid_cells_x = 80;
    c.grid_cells_y = 40;
    c.grid_resolution_mm = 100;
    c.grid_aggregation = RegolithAggregation::Max as u32;
    c.one_sided = RegolithOneSided::UseKnown as u32;
    c.multitask_model = RegolithBlob {
        data: model.as_ptr(),
        len: model.len(),
    };
    c
}

fn sizes(c: &RegolithConfig) -> RegolithSizes {
    let mut s = RegolithSizes::default();
    let mut d = detail();
    // SAFETY: valid pointers; the blobs outlive the call.
    let st = unsafe { regolith_sizes(c, &mut s, &mut d) };
    assert_eq!(st, RegolithStatus::Ok, "{}", message(&d));
    s
}

fn detail() -> RegolithErrorDetail {
    // SAFETY: all-zero is a valid detail (status OK, kinds None, empty message).
    unsafe { std::mem::zeroed() }
}

fn message(d: &RegolithErrorDetail) -> String {
    let bytes: Vec<u8> = d
        .message
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

fn new_pipeline() -> Box<RegolithPipeline> {
    Box::new(RegolithPipeline {
        opaque: [0; REGOLITH_PIPELINE_WORDS],
    })
}

/// Caller buffers of the stated sizes; `scratch` as u64 words for its alignment.
struct Bufs {
    scratch: Vec<u64>,
    labels: Vec<u8>,
    confidence: Vec<u16>,
    slope: Vec<u16>,
    cells: Vec<u32>,
    grids: Vec<u16>,
}

impl Bufs {
    fn new(s: &RegolithSizes) -> Bufs {
        Bufs {
            scratch: vec![0; s.scratch_bytes.div_ceil(8)],
            labels: vec![0; s.labels_len],
            confidence: vec![0; s.confidence_len],
            slope: vec![0; s.pixel_slope_cost_len],
            cells: vec![0; s.pixel_cells_len],
            grids: vec![0; s.grids_len],
        }
    }

    fn c(&mut self) -> RegolithBuffers {
        RegolithBuffers {
            scratch: self.scratch.as_mut_ptr().cast(),
            scratch_bytes: self.scratch.len() * 8,
            labels: self.labels.as_mut_ptr(),
            labels_len: self.labels.len(),
            confidence: self.confidence.as_mut_ptr(),
            confidence_len: self.confidence.len(),
            pixel_slope_cost: self.slope.as_mut_ptr(),
            pixel_slope_cost_len: self.slope.len(),
            pixel_cells: self.cells.as_mut_ptr(),
            pixel_cells_len: self.cells.len(),
            grids: self.grids.as_mut_ptr(),
            grids_len: self.grids.len(),
        }
    }

    fn same_as(&self, r: &PipelineRun) {
        assert_eq!(self.labels, r.labels);
        assert_eq!(self.confidence, r.confidence);
        assert!(self.slope.iter().eq(r.slope_cost.iter().map(|c| &c.0)));
        assert_eq!(self.cells, r.pixel_cells);
        assert!(self.grids.iter().eq(r.grids.iter().map(|c| &c.0)));
    }
}

fn c_frame(rgb: &[u8], depth: &[u16]) -> RegolithFrame {
    RegolithFrame {
        rgb: rgb.as_ptr(),
        rgb_len: rgb.len(),
        depth: depth.as_ptr(),
        depth_len: depth.len(),
    }
}

fn report_zero() -> RegolithReport {
    // SAFETY: all-zero integers.
    unsafe { std::mem::zeroed() }
}

/// Runs one frame through the C interface.
fn process(
    p: &mut RegolithPipeline,
    f: &RegolithFrame,
    b: &RegolithBuffers,
) -> (RegolithStatus, RegolithReport, RegolithErrorDetail) {
    let mut r = report_zero();
    let mut d = detail();
    // SAFETY: every pointer refers to live memory of the stated size (or is the refusal
    // under test, which the interface checks before any access).
    let st = unsafe { regolith_process(p, f, b, &mut r, &mut d) };
    (st, r, d)
}

fn init(c: &RegolithConfig, p: &mut RegolithPipeline) -> (RegolithStatus, RegolithErrorDetail) {
    let mut d = detail();
    // SAFETY: valid pointers; the blobs outlive the pipeline in every test.
    let st = unsafe { regolith_pipeline_init(c, p, &mut d) };
    (st, d)
}

/// A pipeline of `c` through the interface, one frame, which must succeed: its buffers and
/// report.
fn run_one(c: &RegolithConfig, rgb: &[u8], depth: &[u16]) -> (Bufs, RegolithReport) {
    let mut b = Bufs::new(&sizes(c));
    let mut p = new_pipeline();
    assert_eq!(init(c, &mut p).0, RegolithStatus::Ok);
    let (st, r, d) = process(&mut p, &c_frame(rgb, depth), &b.c());
    assert_eq!(st, RegolithStatus::Ok, "{}", message(&d));
    (b, r)
}

#[test]
fn outputs_equal_the_core_pipeline_multitask() {
    let (rgb, depth) = frame();
    let want = run(&config(), &rgb, &depth).expect("core runs");
    let (b, r) = run_one(&c_config(MODEL), &rgb, &depth);
    b.same_as(&want);
    let w = &want.report;
    assert_eq!(r.integrity_checked, 1);
    assert_eq!(r.valid_points as usize, w.valid_points);
    assert_eq!(r.known_normals as usize, w.known_normals);
    assert_eq!(r.points_in_grid as usize, w.points_in_grid);
    assert!(r
        .known_cells
        .iter()
        .zip(w.known_cells)
        .all(|(&a, b)| a as usize == b));
    assert_eq!(r.semantic_pixels, w.semantic_pixels);
    assert_eq!(r.roughness_pixels, w.roughness_pixels);
}

#[test]
fn outputs_equal_the_core_pipeline_two_nets_and_the_integrity_period() {
    let (rgb, depth) = frame();
    let mut core = config();
    core.models = Models::TwoNets {
        semantic: SINGLE,
        roughness: SINGLE,
    };
    core.integrity_period = 2;
    let want = run(&core, &rgb, &depth).expect("core runs");
    let mut c = c_config(MODEL);
    c.models = RegolithModels::TwoNets as u32;
    c.multitask_model = RegolithBlob {
        data: null(),
        len: 0,
    };
    let blob = RegolithBlob {
        data: SINGLE.as_ptr(),
        len: SINGLE.len(),
    };
    c.semantic_model = blob;
    c.roughness_model = blob;
    c.integrity_period = 2;
    let s = sizes(&c);
    let mut b = Bufs::new(&s);
    let mut p = new_pipeline();
    assert_eq!(init(&c, &mut p).0, RegolithStatus::Ok);
    let f = c_frame(&rgb, &depth);
    let checked: Vec<u8> = (0..4)
        .map(|_| {
            let (st, r, d) = process(&mut p, &f, &b.c());
            assert_eq!(st, RegolithStatus::Ok, "{}", message(&d));
            b.same_as(&want);
            r.integrity_checked
        })
        .collect();
    assert_eq!(checked, [1, 0, 1, 0]);
}

/// Turns the C configuration's class veto on.
fn on(c: &mut RegolithConfig, class: u16, confidence: u16, share: u16) {
    c.class_veto_class = class;
    c.class_veto_confidence_q15 = confidence;
    c.class_veto_share_q15 = share;
}

#[test]
fn the_class_veto_is_off_by_default_and_maps_to_the_core() {
    let (rgb, depth) = frame();
    let c = c_config(MODEL);
    // Off by default, as the core's PipelineConfig::new.
    assert_eq!(c.class_veto_class, REGOLITH_CLASS_VETO_OFF);
    assert_eq!(config().class_veto, None);
    let off = run(&config(), &rgb, &depth).expect("core runs");
    // Sand (class 2) at any confidence in any share: the golden frame has sand pixels.
    let mut core = config();
    core.class_veto = ClassVeto::new(2, 1, Cost(1));
    let want = run(&core, &rgb, &depth).expect("core runs");
    let mut c = c;
    on(&mut c, 2, 1, 1);
    let (b, r) = run_one(&c, &rgb, &depth);
    b.same_as(&want);
    assert!(r
        .known_cells
        .iter()
        .zip(want.report.known_cells)
        .all(|(&a, b)| a as usize == b));
    // The veto changed the map (so the mapping above is tested), c_A's cells only raised.
    let a = GridLayer::Appearance.index() * want.cells;
    let (on_a, off_a) = (&want.grids[a..][..want.cells], &off.grids[a..][..off.cells]);
    assert!(on_a != off_a);
    assert!(on_a
        .iter()
        .zip(off_a)
        .all(|(x, y)| x == y || *x == Cost::ONE));
}

#[test]
fn the_semantic_veto_is_off_by_default_and_maps_to_the_core() {
    let (rgb, depth) = frame();
    let c = c_config(MODEL);
    assert_eq!(
        (c.semantic_veto_threshold_q15, c.semantic_veto_floor_q15),
        (0, 0)
    );
    assert_eq!(config().semantic_veto, None);
    let off = run(&config(), &rgb, &depth).expect("core runs");
    // A threshold low enough to fire on the golden frame, and a floor under 1.0.
    let mut core = config();
    core.semantic_veto = Veto::new(Cost(8000), Cost(30000));
    let want = run(&core, &rgb, &depth).expect("core runs");
    let mut c = c;
    c.semantic_veto_threshold_q15 = 8000;
    c.semantic_veto_floor_q15 = 30000;
    let (b, _) = run_one(&c, &rgb, &depth);
    b.same_as(&want);
    let h = GridLayer::Hybrid.index() * want.cells;
    assert!(want.grids[h..][..want.cells] != off.grids[h..][..off.cells]);
}

#[test]
fn sizes_are_the_core_memory_plan() {
    let c = c_config(MODEL);
    let s = sizes(&c);
    let core = Pipeline::new(&config()).expect("builds");
    let z = core.sizes();
    let m = z.memory().expect("plan");
    assert_eq!((s.pixels, s.cells), (z.pixels, z.cells));
    assert_eq!((s.rgb_len, s.depth_len), (z.rgb, z.pixels));
    assert_eq!((s.labels_len, s.confidence_len), (z.labels, z.labels));
    assert_eq!(s.grids_len, z.grids);
    assert_eq!(s.arena_bytes, m.arena);
    assert_eq!(s.input_bytes, m.input);
    let outputs = s.labels_bytes
        + s.confidence_bytes
        + s.pixel_slope_cost_bytes
        + s.pixel_cells_bytes
        + s.grids_bytes;
    assert_eq!(outputs, m.outputs);
    // The scratch block holds the core's scratch and arena, plus at most 7 bytes of
    // alignment padding per part (six parts).
    assert!(s.scratch_bytes >= m.scratch + m.arena && s.scratch_bytes <= m.scratch + m.arena + 42);
    assert_eq!(z.shares, z.cells);
    assert_eq!(s.total_working_bytes, s.scratch_bytes + outputs);
}

#[test]
fn config_fields_and_values_are_checked() {
    let mut p = new_pipeline();
    let good = c_config(MODEL);
    type Edit = fn(&mut RegolithConfig);
    let cases: [(Edit, RegolithStatus); 16] = [
        (|c| c.models = 2, RegolithStatus::ConfigField),
        (|c| c.one_sided = 9, RegolithStatus::ConfigField),
        (|c| c.grid_aggregation = 2, RegolithStatus::ConfigField),
        (|c| c.semantic_classes = 257, RegolithStatus::ConfigField),
        (|c| c.semantic_classes = 3, RegolithStatus::Mismatch),
        (|c| c.t_soft_deg = 80.0, RegolithStatus::Config),
        (|c| c.integrity_period = 0, RegolithStatus::Config),
        (|c| c.rotation_q30[0] = 1 << 29, RegolithStatus::Config),
        // The class veto: a class beyond the table (the core's check), beyond u8, and
        // confidence or share outside 1..=32768.
        (|c| on(c, 4, 26214, 16384), RegolithStatus::Config),
        (|c| on(c, 256, 26214, 16384), RegolithStatus::ConfigField),
        (|c| on(c, 2, 0, 16384), RegolithStatus::ConfigField),
        (|c| on(c, 2, 26214, 0), RegolithStatus::ConfigField),
        (|c| on(c, 2, 26214, 32769), RegolithStatus::ConfigField),
        // The semantic veto: a floor of 0 or a value above 1.0.
        (
            |c| c.semantic_veto_threshold_q15 = 29491,
            RegolithStatus::ConfigField,
        ),
        (
            |c| {
                c.semantic_veto_threshold_q15 = 32769;
                c.semantic_veto_floor_q15 = 32768;
            },
            RegolithStatus::ConfigField,
        ),
        (
            |c| c.multitask_model.data = null(),
            RegolithStatus::NullPointer,
        ),
    ];
    for (i, (edit, want)) in cases.iter().enumerate() {
        let mut c = good;
        edit(&mut c);
        let (st, d) = init(&c, &mut p);
        assert_eq!((i, st), (i, *want), "{}", message(&d));
        assert_eq!(d.status, st);
        assert!(!message(&d).is_empty());
    }
    // A blob truncated by one byte fails validation.
    let mut c = good;
    c.multitask_model.len -= 1;
    let (st, d) = init(&c, &mut p);
    assert_eq!(
        (st, d.model),
        (RegolithStatus::Model, RegolithModelSlot::Multitask)
    );
    // The default tables are the paper's.
    assert_eq!(
        &good.semantic_reduction_q15[..4],
        ReductionTable::SEMANTIC.values()
    );
    assert_eq!(good.semantic_classes, 4);
    // NULL arguments.
    // SAFETY: NULL is refused before any access.
    let st = unsafe { regolith_pipeline_init(null(), &mut *p, null_mut()) };
    assert_eq!(st, RegolithStatus::NullPointer);
    // SAFETY: as above.
    let st = unsafe { regolith_pipeline_init(&good, null_mut(), null_mut()) };
    assert_eq!(st, RegolithStatus::NullPointer);
    // SAFETY: as above.
    assert_eq!(
        unsafe { regolith_config_default(null_mut()) },
        RegolithStatus::NullPointer
    );
}

#[test]
fn boundary_refusals_leave_the_outputs_alone() {
    let (rgb, depth) = frame();
    let c = c_config(MODEL);
    let s = sizes(&c);
    let mut b = Bufs::new(&s);
    let mut p = new_pipeline();
    assert_eq!(init(&c, &mut p).0, RegolithStatus::Ok);
    let f = c_frame(&rgb, &depth);
    b.grids.fill(0x1234);
    let base = b.c();
    let k = RegolithBufferKind::Scratch;
    let misaligned = RegolithBuffers {
        scratch: base.scratch.cast::<u8>().wrapping_add(4).cast(),
        scratch_bytes: base.scratch_bytes - 4,
        ..base
    };
    let short = RegolithBuffers {
        scratch_bytes: s.scratch_bytes - 1,
        ..base
    };
    let long_grids = RegolithBuffers {
        grids_len: s.grids_len + 1,
        ..base
    };
    let grids_on_labels = RegolithBuffers {
        grids: base.labels.cast(),
        grids_len: s.labels_len / 2,
        ..base
    };
    let null_cells = RegolithBuffers {
        pixel_cells: null_mut(),
        ..base
    };
    let mut model_copy = MODEL.to_vec();
    let cases = [
        (misaligned, RegolithStatus::Misaligned, k),
        (short, RegolithStatus::BufferLength, k),
        (
            long_grids,
            RegolithStatus::BufferLength,
            RegolithBufferKind::Grids,
        ),
        (
            grids_on_labels,
            RegolithStatus::Overlap,
            RegolithBufferKind::Labels,
        ),
        (
            null_cells,
            RegolithStatus::NullPointer,
            RegolithBufferKind::PixelCells,
        ),
    ];
    for (i, (bufs, want, kind)) in cases.iter().enumerate() {
        let (st, r, d) = process(&mut p, &f, bufs);
        assert_eq!((i, st, d.buffer), (i, *want, *kind), "{}", message(&d));
        assert_eq!(r.valid_points, 0, "report untouched");
        assert!(b.grids.iter().all(|&g| g == 0x1234), "grids untouched");
    }
    // Outputs inside the model blob or the pipeline storage are refused.
    let mc = c_config(&model_copy);
    let mut p2 = new_pipeline();
    assert_eq!(init(&mc, &mut p2).0, RegolithStatus::Ok);
    let into_model = RegolithBuffers {
        labels: model_copy.as_mut_ptr(),
        labels_len: s.labels_len.min(model_copy.len()),
        ..base
    };
    let (st, _, _) = process(&mut p2, &f, &into_model);
    assert_eq!(st, RegolithStatus::Overlap);
    let into_storage = RegolithBuffers {
        labels: p2.opaque.as_mut_ptr().cast(),
        labels_len: 64,
        ..base
    };
    let (st, _, _) = process(&mut p2, &f, &into_storage);
    assert_eq!(st, RegolithStatus::Overlap);
    // Depth shorter than the frame.
    let f_short = RegolithFrame {
        depth_len: depth.len() - 1,
        ..f
    };
    let (st, _, d) = process(&mut p, &f_short, &base);
    assert_eq!(
        (st, d.buffer, d.expected, d.actual),
        (
            RegolithStatus::BufferLength,
            RegolithBufferKind::Depth,
            depth.len(),
            depth.len() - 1
        )
    );
    // A NULL detail is allowed; the status still says what happened.
    let mut r = report_zero();
    // SAFETY: valid pointers but a NULL detail, which the interface allows.
    let st = unsafe { regolith_process(&mut *p, &f_short, &base, &mut r, null_mut()) };
    assert_eq!(st, RegolithStatus::BufferLength);
    // Zero-filled and released storage.
    let mut zero = new_pipeline();
    assert_eq!(
        process(&mut zero, &f, &base).0,
        RegolithStatus::NotInitialised
    );
    // SAFETY: valid storage.
    unsafe { regolith_pipeline_release(&mut *p) };
    assert_eq!(process(&mut p, &f, &base).0, RegolithStatus::NotInitialised);
}

#[test]
fn every_status_has_its_own_message() {
    let mut seen = std::collections::HashSet::new();
    for code in 0..=11u32 {
        // SAFETY: the function returns a static NUL-terminated string.
        let m = unsafe { std::ffi::CStr::from_ptr(regolith_error_message(code)) };
        let m = m.to_str().expect("ASCII").to_owned();
        assert_ne!(m, "unknown status code", "code {code}");
        assert!(seen.insert(m), "code {code} repeats a message");
    }
    // SAFETY: as above.
    let m = unsafe { std::ffi::CStr::from_ptr(regolith_error_message(12)) };
    assert_eq!(m.to_str(), Ok("unknown status code"));
    assert_eq!(RegolithStatus::Appearance as u32, 11);
}

#[test]
fn shipped_model_at_256x256_fits_4_mib_and_runs() {
    let blob = regolith_models::DEFAULT[0].blob;
    let mut c = RegolithConfig::defaults();
    let cam = regolith_core::camera::Camera {
        intrinsics: regolith_core::camera::Intrinsics::from_f64(
            256, 256, 222.0, 222.0, 127.5, 127.5,
        )
        .expect("intrinsics"),
        extrinsics: regolith_core::camera::Extrinsics::mast(1.2, 0.3, 25.0).expect("mast"),
    };
    let i = cam.intrinsics;
    (c.width, c.height) = (i.width, i.height);
    (c.fx_q16, c.fy_q16, c.cx_q16, c.cy_q16) = (i.fx_q16, i.fy_q16, i.cx_q16, i.cy_q16);
    for (k, v) in cam.extrinsics.rotation_q30.iter().flatten().enumerate() {
        c.rotation_q30[k] = *v;
    }
    c.translation_mm = cam.extrinsics.translation_mm;
    c.multitask_model = RegolithBlob {
        data: blob.as_ptr(),
        len: blob.len(),
    };
    let s = sizes(&c);
    eprintln!(
        "256x256, shipped multitask model, 100x100 grid: scratch {} B (arena {} B), outputs {} B, total working {} B",
        s.scratch_bytes,
        s.arena_bytes,
        s.total_working_bytes - s.scratch_bytes,
        s.total_working_bytes
    );
    // The target: the whole frame's working memory at most 4 MiB.
    assert!(
        s.total_working_bytes <= 4 << 20,
        "{}",
        s.total_working_bytes
    );
    let n = s.pixels;
    let mut rng = regolith_sim::rng::SplitMix64::new(7);
    let rgb: Vec<u8> = (0..3 * n).map(|_| rng.next_u64() as u8).collect();
    let depth = vec![2500u16; n];
    let mut b = Bufs::new(&s);
    let mut p = new_pipeline();
    assert_eq!(init(&c, &mut p).0, RegolithStatus::Ok);
    let (st, r, d) = process(&mut p, &c_frame(&rgb, &depth), &b.c());
    assert_eq!(st, RegolithStatus::Ok, "{}", message(&d));
    assert_eq!(r.valid_points as usize, n);
    assert_eq!(r.semantic_pixels.iter().sum::<u32>() as usize, n);
    assert!(b.labels.iter().all(|&l| l < 4));
}
