//! Link-time proof that no panic path of regolith-core survives optimisation.
//!
//! Every public entry point of the core that a flight program calls at configuration or per
//! frame is called below from a `#[no_mangle] extern "C"` function whose inputs arrive as raw
//! pointers, lengths and scalars, so the optimiser knows nothing about them. The panic
//! handler calls [`regolith_core_panic_path_survived`], which is defined nowhere: if any panic
//! call remains reachable from these functions after LTO, the link fails naming that symbol.
//! `scripts/no_panic_check.sh` builds this for Cortex-M7 and big-endian PowerPC, and lists
//! the functions that hold the panic calls when it fails (feature `report`).
//!
//! Not called, and why:
//! - `Display` / `defmt::Format` of the errors and faults: host-side reporting; core's float
//!   formatting (the `Bound` messages print `f64`) holds core's own assertions, which this
//!   check would report against the core library, not regolith's code.
//! - `HeadTask::name`, `HeadTask::from_name`: host tooling (names in reports and JSON).
//! - `layout::*Repr::emit`, `wire::put_*`, `entry_mut`: the writers of the blob format,
//!   used by the quantizer on the host, never on board. (`parse` and the readers are called.)
//! - `Angle::to_degrees` / `to_radians`, `Cost::to_f32`, `Real::get`: conversions for
//!   reporting (plain float arithmetic, no indexing).
//! - `process_depth_observed`: what `process_depth` runs (with a no-op observer).
//!
//! The crate's only `unsafe` turns the C arguments into slices ([`slice`], [`slice_mut`]) and
//! calls the undefined symbol from the panic handler.

#![no_std]
#![no_main]

use core::ffi::c_void;

use regolith_core::angle::Angle;
use regolith_core::appearance_cost::{appearance_costs, cost_of, label_costs, ReductionTable};
use regolith_core::backproject::{backproject, backproject_pixel, Point, RayTerm};
use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::checksum::Fnv1a;
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::crc32::{crc32, Crc32};
use regolith_core::downscale::{downscale_depth, downscale_rgb, DepthRule};
use regolith_core::eigen::smallest_eigenvector;
use regolith_core::fixed;
use regolith_core::fusion::{fuse, fuse_maps, UnknownPolicy, Weights};
use regolith_core::geometry::{process_depth, FrameBuffers, GeometryConfig, Scratch};
use regolith_core::global_map::{GlobalMap, GlobalMapConfig, Pose2};
use regolith_core::grid::aggregate_iter;
use regolith_core::grid::{aggregate, assign_cells, Aggregation, CellAccumulator, GridConfig};
use regolith_core::model::layout::{entry, HeaderRepr, LayerRepr, TensorRepr};
use regolith_core::model::{run, HeadInfo, HeadTask, Input, ModelView, Op};
use regolith_core::nn::conv_tiled::{
    conv2d_packed, conv2d_packed_lanes, conv2d_packed_portable, PackedConv2d,
};
use regolith_core::nn::head::{argmax_confidence, check_exp_table, classify_pixel};
use regolith_core::nn::panel::pack_conv_weights;
use regolith_core::nn::upconv::{transpose_conv_2x2_gather, transpose_conv_2x2_lanes};
use regolith_core::nn::{
    concat_channels, conv2d, copy_channels, max_pool_2x2, transpose_conv_2x2, ChannelRequant,
    Conv2d, I32s, Layout, Shape, TensorMut, TensorRef, TransposeConv2x2,
};
use regolith_core::normals::{
    estimate_normals, normal_from_moments, DepthView, Normal, NormalConfig,
};
use regolith_core::normals::{for_each_normal, WindowMoments};
use regolith_core::pipeline::{
    FrameIn, Models, Outputs, Pipeline, PipelineConfig, Scratch as PScratch,
};
use regolith_core::planner::astar::{plan, OpenList};
use regolith_core::planner::traversal::build_field;
use regolith_core::planner::PlannerConfig;
use regolith_core::quant;
use regolith_core::slope::{slope_of, slopes};
use regolith_core::slope_cost::{slope_cost, slope_costs, SlopeCostParams};
use regolith_core::source_veto::{apply_veto, Veto};
use regolith_core::wire;

#[cfg(not(feature = "report"))]
extern "C" {
    /// Defined nowhere: referencing it makes the link fail.
    fn regolith_core_panic_path_survived() -> !;
}

/// A normal configuration from one opaque word: radius (bits 0-7), min neighbours (8-23),
/// smallest radius (24-27) and the adaptive rule's unit depth (28-31, x 4096 mm).
fn normal_config_of(word: u32) -> NormalConfig {
    NormalConfig {
        radius_px: word as u8,
        min_neighbours: (word >> 8) as u16,
        min_radius_px: (word >> 24) as u8 & 15,
        unit_depth_mm: (word >> 28) as u16 * 4096,
    }
}

#[cfg(not(feature = "report"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // SAFETY: never runs; the call exists only to leave an undefined symbol if reachable.
    unsafe { regolith_core_panic_path_survived() }
}

#[cfg(feature = "report")]
#[panic_handler]
#[inline(never)]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {}
}

/// The prebuilt `compiler_builtins` of the Linux targets (the PowerPC build) carries unwind
/// tables that name this personality routine; with `panic = "abort"` nothing unwinds, so it
/// is never called, but the link needs the symbol.
#[cfg(target_os = "linux")]
#[no_mangle]
pub extern "C" fn rust_eh_personality() {}

/// `n` elements at `p` as a slice.
///
/// # Safety
/// `p` is valid for reads of `n` elements of `T`, aligned, and not written during `'a`.
unsafe fn slice<'a, T>(p: *const c_void, n: usize) -> &'a [T] {
    // SAFETY: the caller's contract above is exactly from_raw_parts' requirement.
    unsafe { core::slice::from_raw_parts(p.cast::<T>(), n) }
}

/// `n` elements at `p` as a mutable slice.
///
/// # Safety
/// `p` is valid for reads and writes of `n` elements of `T`, aligned, and not otherwise
/// accessed during `'a`.
unsafe fn slice_mut<'a, T>(p: *mut c_void, n: usize) -> &'a mut [T] {
    // SAFETY: the caller's contract above is exactly from_raw_parts_mut's requirement.
    unsafe { core::slice::from_raw_parts_mut(p.cast::<T>(), n) }
}

fn code<T, E>(r: Result<T, E>) -> i32 {
    match r {
        Ok(_) => 0,
        Err(_) => 1,
    }
}

/// A camera from 15 raw integers (no validation here: the core's functions do it).
fn camera_of(c: &[i32; 15]) -> Camera {
    Camera {
        intrinsics: Intrinsics {
            width: c[0] as u16,
            height: c[1] as u16,
            fx_q16: c[2],
            fy_q16: c[3],
            cx_q16: c[4],
            cy_q16: c[5],
        },
        extrinsics: Extrinsics {
            rotation_q30: [
                [c[6], c[7], c[8]],
                [c[9], c[10], c[11]],
                [c[12], c[13], c[14]],
            ],
            translation_mm: [c[0] >> 16, c[1] >> 16, c[2] >> 16],
        },
    }
}

fn grid_of(g: &[u32; 4]) -> GridConfig {
    GridConfig {
        cells_x: g[0] as u16,
        cells_y: g[1] as u16,
        resolution_mm: g[2] as u16,
        aggregation: if g[3] & 1 == 0 {
            Aggregation::Mean
        } else {
            Aggregation::Max
        },
    }
}

fn policy_of(p: u32) -> UnknownPolicy {
    if p & 1 == 0 {
        UnknownPolicy::Strict
    } else {
        UnknownPolicy::UseKnown
    }
}

/// Configuration: camera, extrinsics, slope thresholds, weights, tables from reals.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_configure(
    f: *const c_void,
    out: *mut c_void,
    r: *const c_void,
    rn: usize,
    w: u16,
    h: u16,
    k: u16,
    tilt: f32,
) -> i32 {
    // SAFETY: C contract: `f` holds 26 f64, `out` 15 i32, `r` `rn` f64.
    let (f, out, r) = unsafe {
        (
            slice::<f64>(f, 26),
            slice_mut::<i32>(out, 15),
            slice::<f64>(r, rn),
        )
    };
    let mut e = 0;
    let g = |i: usize| f.get(i).copied().unwrap_or(0.0);
    match Intrinsics::from_f64(w, h, g(0), g(1), g(2), g(3)) {
        Ok(i) => {
            e += code(i.validate());
            match i.downscaled(k) {
                Ok(d) => {
                    out[0] = d.fx_q16;
                    out[1] = d.pixels() as i32;
                }
                Err(_) => e += 1,
            }
        }
        Err(_) => e += 1,
    }
    let rot = [
        [g(4), g(5), g(6)],
        [g(7), g(8), g(9)],
        [g(10), g(11), g(12)],
    ];
    match Extrinsics::from_f64(rot, [g(13), g(14), g(15)]) {
        Ok(x) => out[2] = x.rotation_q30[1][2],
        Err(_) => e += 1,
    }
    match Extrinsics::mast(g(16) as f32, g(17) as f32, tilt) {
        Ok(x) => {
            e += code(x.validate());
            out[3] = x.translation_mm[2];
        }
        Err(_) => e += 1,
    }
    match SlopeCostParams::from_degrees(g(18), g(19)) {
        Ok(p) => out[4] = p.t().0 as i32 ^ p.t_soft().0 as i32,
        Err(_) => e += 1,
    }
    match Angle::from_degrees(g(20)) {
        Ok(a) => out[5] = a.0 as i32,
        Err(_) => e += 1,
    }
    match Weights::from_first(g(21)) {
        Ok(x) => out[6] = x.first() as i32 + x.second() as i32,
        Err(_) => e += 1,
    }
    match ReductionTable::from_reals(r) {
        Ok(t) => out[7] = t.classes() as i32 + t.get(k as u8).unwrap_or(0) as i32,
        Err(_) => e += 1,
    }
    e
}

/// Camera and grid validation, integer-side constructors.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_validate(
    cam: *const c_void,
    grid: *const c_void,
    normals: u32,
    t_soft: u32,
    t: u32,
    w1: u16,
    w2: u16,
    table: *const c_void,
    tn: usize,
) -> i32 {
    // SAFETY: C contract: `cam` holds 15 i32, `grid` 4 u32, `table` `tn` u16.
    let (cam, grid, table) = unsafe {
        (
            slice::<i32>(cam, 15),
            slice::<u32>(grid, 4),
            slice::<u16>(table, tn),
        )
    };
    let (Ok(cam), Ok(grid)) = (<&[i32; 15]>::try_from(cam), <&[u32; 4]>::try_from(grid)) else {
        return -1;
    };
    let c = camera_of(cam);
    let n = normal_config_of(normals);
    code(c.validate())
        + code(c.intrinsics.validate())
        + code(c.extrinsics.validate())
        + code(grid_of(grid).validate())
        + code(n.validate())
        + code(SlopeCostParams::new(Angle(t_soft), Angle(t)))
        + code(Weights::new(w1, w2))
        + code(ReductionTable::new(table))
}

/// The whole geometry path (backproject, normals, slope, slope cost, grid) in one call.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_process_depth(
    cam: *const c_void,
    grid: *const c_void,
    normals: u32,
    t_soft: u32,
    t: u32,
    depth: *const c_void,
    bufs: *const *mut c_void,
    lens: *const usize,
) -> i32 {
    // SAFETY: C contract: `cam` 15 i32, `grid` 4 u32, `bufs` and `lens` 9 entries each.
    let (cam, grid, bufs, lens) = unsafe {
        (
            slice::<i32>(cam.cast(), 15),
            slice::<u32>(grid.cast(), 4),
            slice::<*mut c_void>(bufs.cast(), 9),
            slice::<usize>(lens.cast(), 10),
        )
    };
    let (Ok(cam), Ok(grid), Ok(b), Ok(l)) = (
        <&[i32; 15]>::try_from(cam),
        <&[u32; 4]>::try_from(grid),
        <&[*mut c_void; 9]>::try_from(bufs),
        <&[usize; 10]>::try_from(lens),
    ) else {
        return -1;
    };
    let Ok(slope_cost) = SlopeCostParams::new(Angle(t_soft), Angle(t)) else {
        return -2;
    };
    let config = GeometryConfig {
        camera: camera_of(cam),
        normals: normal_config_of(normals),
        slope_cost,
        grid: grid_of(grid),
    };
    // SAFETY: C contract: buffer i holds lens[i] elements of its type, none overlapping.
    let (depth, mut frame, mut scratch) = unsafe {
        (
            slice::<u16>(depth, l[9]),
            FrameBuffers {
                points: slice_mut::<Point>(b[0], l[0]),
                normals: slice_mut::<Normal>(b[1], l[1]),
                slopes: slice_mut::<Angle>(b[2], l[2]),
                pixel_costs: slice_mut::<Cost>(b[3], l[3]),
                pixel_cells: slice_mut::<u32>(b[4], l[4]),
                grid: slice_mut::<Cost>(b[5], l[5]),
            },
            Scratch {
                rays: slice_mut::<RayTerm>(b[6], l[6]),
                moments: slice_mut::<WindowMoments>(b[7], l[7]),
                cells: slice_mut::<CellAccumulator>(b[8], l[8]),
            },
        )
    };
    let sizes = config.frame_bytes() as i32 + config.scratch_bytes() as i32;
    match process_depth(&config, depth, &mut frame, &mut scratch) {
        Ok(s) => s.known_cells as i32 + sizes,
        Err(_) => -3,
    }
}

/// Each geometry stage alone, as a caller composing its own pipeline would.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_geometry_stages(
    cam: *const c_void,
    grid: *const c_void,
    normals: u32,
    t_soft: u32,
    t: u32,
    w: usize,
    h: usize,
    depth: *const c_void,
    bufs: *const *mut c_void,
    lens: *const usize,
    u: u16,
    v: u16,
) -> i32 {
    // SAFETY: C contract: `cam` 15 i32, `grid` 4 u32, `bufs` 9 and `lens` 10 entries.
    let (cam, grid, bufs, lens) = unsafe {
        (
            slice::<i32>(cam, 15),
            slice::<u32>(grid, 4),
            slice::<*mut c_void>(bufs.cast(), 9),
            slice::<usize>(lens.cast(), 10),
        )
    };
    let (Ok(cam), Ok(grid), Ok(b), Ok(l)) = (
        <&[i32; 15]>::try_from(cam),
        <&[u32; 4]>::try_from(grid),
        <&[*mut c_void; 9]>::try_from(bufs),
        <&[usize; 10]>::try_from(lens),
    ) else {
        return -1;
    };
    let camera = camera_of(cam);
    let grid = grid_of(grid);
    let nc = normal_config_of(normals);
    let Ok(p) = SlopeCostParams::new(Angle(t_soft), Angle(t)) else {
        return -2;
    };
    // SAFETY: C contract: buffer i holds lens[i] elements of its type, none overlapping.
    let (depth, points, nrm, slp, costs, cells, gridc, rays, moments, acc) = unsafe {
        (
            slice::<u16>(depth, l[9]),
            slice_mut::<Point>(b[0], l[0]),
            slice_mut::<Normal>(b[1], l[1]),
            slice_mut::<Angle>(b[2], l[2]),
            slice_mut::<Cost>(b[3], l[3]),
            slice_mut::<u32>(b[4], l[4]),
            slice_mut::<Cost>(b[5], l[5]),
            slice_mut::<RayTerm>(b[6], l[6]),
            slice_mut::<WindowMoments>(b[7], l[7]),
            slice_mut::<CellAccumulator>(b[8], l[8]),
        )
    };
    let mut e = code(backproject(&camera, depth, rays, points));
    let view = DepthView {
        depth_mm: depth,
        fx_q16: camera.intrinsics.fx_q16,
    };
    e += code(estimate_normals(points, view, w, h, &nc, moments, nrm));
    e += code(slopes(nrm, slp));
    e += code(slope_costs(slp, &p, costs));
    e += code(assign_cells(&grid, points, cells));
    e += code(aggregate(&grid, cells, costs, acc, gridc));
    let d = depth.first().copied().unwrap_or(0);
    let q = backproject_pixel(&camera, u, v, d);
    e += grid.cell_of(&q).unwrap_or(0) as i32;
    e
}

/// Per-pixel and small helpers of the geometry side.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_geometry_parts(
    x: *const c_void,
    t_soft: u32,
    t: u32,
    min_neighbours: u16,
    out: *mut c_void,
) -> u32 {
    // SAFETY: C contract: `x` holds 16 i64, `out` 8 u32.
    let (x, out) = unsafe { (slice::<i64>(x, 16), slice_mut::<u32>(out, 8)) };
    let g = |i: usize| x.get(i).copied().unwrap_or(0);
    let p = Point {
        x: g(0) as i32,
        y: g(1) as i32,
        z: g(2) as i32,
    };
    let mut m = WindowMoments::of_point(&p);
    m.add(&WindowMoments::of_point(&Point {
        x: g(3) as i32,
        y: g(4) as i32,
        z: g(5) as i32,
    }));
    m.sub(&WindowMoments::of_point(&p));
    let n = normal_from_moments(&m, min_neighbours);
    let cov = m.scaled_covariance();
    let ev = smallest_eigenvector(&[g(6), g(7), g(8), g(9), g(10), g(11)]);
    let a = slope_of(&Normal {
        v: [g(12) as i32, g(13) as i32, g(14) as i32],
    });
    let c = match SlopeCostParams::new(Angle(t_soft), Angle(t)) {
        Ok(params) => slope_cost(a, &params).0 as u32,
        Err(_) => 0,
    };
    let mut o = [0u32; 8];
    o[0] = n.v[0] as u32 ^ m.count() as u32;
    o[1] = cov[5] as u32;
    o[2] = ev.map(|v| v[0] as u32).unwrap_or(1);
    o[3] = a.0 ^ c;
    o[4] = fixed::isqrt_u64(g(15) as u64) ^ fixed::bit_length(g(0) as u64);
    o[5] = fixed::sqrt_approx_u64(g(15) as u64) as u32
        ^ fixed::atan2_first_quadrant(g(1) as u64, g(2) as u64).0;
    o[6] = fixed::ratio_q30(g(3) as u64, g(4) as u64) as u32
        ^ core::num::NonZeroU64::new(g(6) as u64).map_or(0, |d| fixed::div_round(g(5), d)) as u32
        ^ fixed::shr_round(g(7), g(8) as u32) as u32
        ^ fixed::shr_round_up(g(9), g(10) as u32) as u32;
    o[7] = a.is_known() as u32 + p.is_valid() as u32;
    for (d, s) in out.iter_mut().zip(o) {
        *d = s;
    }
    c
}

/// Integer downscaling of RGB and depth.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_downscale(
    rgb: *const c_void,
    rgb_len: usize,
    depth: *const c_void,
    depth_len: usize,
    w: usize,
    h: usize,
    k: usize,
    min_valid: u16,
    spread: u16,
    rgb_out: *mut c_void,
    rgb_out_len: usize,
    depth_out: *mut c_void,
    depth_out_len: usize,
) -> i32 {
    // SAFETY: C contract: each pointer holds its length of elements, outputs not aliased.
    let (rgb, depth, ro, dout) = unsafe {
        (
            slice::<u8>(rgb, rgb_len),
            slice::<u16>(depth, depth_len),
            slice_mut::<u8>(rgb_out, rgb_out_len),
            slice_mut::<u16>(depth_out, depth_out_len),
        )
    };
    let rule = DepthRule {
        min_valid,
        max_spread_permille: spread,
    };
    code(downscale_rgb(rgb, w, h, k, ro)) + code(downscale_depth(depth, w, h, k, &rule, dout))
}

/// Appearance cost maps and the weighted fusion of two maps.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_appearance(
    table: *const c_void,
    tn: usize,
    classes: *const c_void,
    confidence: *const c_void,
    n: usize,
    out: *mut c_void,
    out_n: usize,
    w1: u16,
    w2: u16,
    policy: u32,
    fused: *mut c_void,
    fused_n: usize,
) -> i32 {
    // SAFETY: C contract: each pointer holds its length of elements, outputs not aliased.
    let (table, classes, confidence, out, fused) = unsafe {
        (
            slice::<u16>(table, tn),
            slice::<u8>(classes, n),
            slice::<u16>(confidence, n),
            slice_mut::<Cost>(out, out_n),
            slice_mut::<Cost>(fused, fused_n),
        )
    };
    let (Ok(t), Ok(w)) = (ReductionTable::new(table), Weights::new(w1, w2)) else {
        return -1;
    };
    let p = policy_of(policy);
    let mut e = code(appearance_costs(classes, confidence, &t, out));
    let Some((a, b)) = out.split_at_mut_checked(out_n / 2) else {
        return -2;
    };
    e += code(label_costs(classes, &ReductionTable::SEMANTIC, b));
    e += code(fuse_maps(a, b, &w, p, fused));
    let c = cost_of(w1, w2);
    e + fuse(c, Cost(w2), &w, p).0 as i32 + t.values().len() as i32
}

/// A model blob: validation, tables, integrity checks and a whole forward pass.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_model(
    blob: *const c_void,
    blob_len: usize,
    input: *const c_void,
    input_len: usize,
    int8: u32,
    arena: *mut c_void,
    arena_len: usize,
    classes: *mut c_void,
    confidence: *mut c_void,
    out_len: usize,
    i: usize,
) -> i32 {
    // SAFETY: C contract: each pointer holds its length of elements, outputs not aliased.
    let (blob, rgb, int8_in, arena, classes, confidence) = unsafe {
        (
            slice::<u8>(blob, blob_len),
            slice::<u8>(input, input_len),
            slice::<i8>(input, input_len),
            slice_mut::<i8>(arena, arena_len),
            slice_mut::<u8>(classes, out_len),
            slice_mut::<u16>(confidence, out_len),
        )
    };
    let view = match ModelView::new_checked(blob) {
        Ok(v) => v,
        Err(_) => return -1,
    };
    let mut e = code(view.verify_crc()) + code(view.verify_all());
    e += code(view.layer(i));
    e += view
        .tensor(i as u16)
        .map(|t| t.buffer_len().unwrap_or(0))
        .unwrap_or(0) as i32;
    e += view.footprint(i as u16).map(|f| f.0).unwrap_or(0) as i32;
    e += view.head(i).map(|h| h.classes).unwrap_or(0) as i32;
    e += (view.arena_len() + view.activation_len()) as i32;
    e += (view.tensor_count() + view.layer_count() + view.head_count()) as i32;
    e += (view.input() as usize + view.output() as usize + view.input_mode() as usize) as i32;
    e += view.bytes().len() as i32;
    let input = if int8 & 1 == 0 {
        Input::Rgb(rgb)
    } else {
        Input::Int8(int8_in)
    };
    e + code(run(&view, input, arena, classes, confidence))
}

/// The blob format's readers and the head windows (used by validation and by tools on
/// board that inspect a blob).
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_blob_format(bytes: *const c_void, n: usize, at: usize, x: u32) -> i32 {
    // SAFETY: C contract: `bytes` holds `n` bytes.
    let b = unsafe { slice::<u8>(bytes, n) };
    let mut e = 0;
    if let Some(h) = entry(b, at) {
        e += code(HeaderRepr::parse(h));
    }
    if let Some(t) = entry(b, at) {
        e += code(TensorRepr::parse(t));
    }
    if let Some(l) = entry(b, at) {
        match LayerRepr::parse(l) {
            Ok(r) => e += code(r.check_unused()),
            Err(_) => e += 1,
        }
    }
    e += code(Op::from_code(x as u8, (x >> 8) as u8));
    let task = match HeadTask::from_code(x >> 16) {
        Ok(t) => t,
        Err(_) => HeadTask::Unspecified,
    };
    let h = HeadInfo::resolve(task, x as u16, (x >> 4) as u16, at);
    let g = HeadInfo::resolve(task, (x >> 8) as u16, (x >> 12) as u16, at);
    e += code(h.check_window(n));
    e += code(h.check_follows(&g, &[task]));
    e += task.code() as i32;
    let field = || at..at.wrapping_add(x as usize & 7);
    e += wire::u8_at(b, field()).unwrap_or(0) as i32;
    e += wire::u16_at(b, field()).unwrap_or(0) as i32;
    e += wire::i16_at(b, field()).unwrap_or(0) as i32;
    e += wire::u32_at(b, field()).unwrap_or(0) as i32;
    e += wire::i32_at(b, at).unwrap_or(0);
    e += wire::range(b, at, x as usize).map(|r| r.len()).unwrap_or(0) as i32;
    e
}

fn requant_of<'a>(p: &'a [i32], n: usize, act: u32) -> ChannelRequant<'a> {
    let part = |k: usize| p.get(k * n..(k + 1) * n).unwrap_or(&[]);
    ChannelRequant {
        bias: I32s::Native(part(0)),
        multipliers: I32s::Native(part(1)),
        shifts: I32s::Native(part(2)),
        act_min: act as i8 as i32,
        act_max: (act >> 8) as i8 as i32,
    }
}

fn layout_of(s: &[usize]) -> Layout {
    let g = |i: usize| s.get(i).copied().unwrap_or(0);
    Layout::window(Shape::new(g(0), g(1), g(2)), g(3), g(4))
}

/// The int8 kernels on caller tensors (shapes, strides and offsets all opaque).
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_nn(
    op: u32,
    a: *const c_void,
    a_len: usize,
    b: *const c_void,
    b_len: usize,
    out: *mut c_void,
    out_len: usize,
    shapes: *const c_void,
    weights: *const c_void,
    weights_len: usize,
    params: *const c_void,
    params_len: usize,
    cout: usize,
    act: u32,
    zp: i32,
) -> i32 {
    // SAFETY: C contract: each pointer holds its length of elements, `shapes` 15 usize,
    // `out` aliases neither input.
    let (a, b, out, s, w, p) = unsafe {
        (
            slice::<i8>(a, a_len),
            slice::<i8>(b, b_len),
            slice_mut::<i8>(out, out_len),
            slice::<usize>(shapes, 15),
            slice::<i8>(weights, weights_len),
            slice::<i32>(params, params_len),
        )
    };
    let la = layout_of(s.get(0..5).unwrap_or(&[]));
    let lb = layout_of(s.get(5..10).unwrap_or(&[]));
    let lo = layout_of(s.get(10..15).unwrap_or(&[]));
    let ta = TensorRef {
        data: a,
        layout: la,
        zero_point: zp,
    };
    let tb = TensorRef {
        data: b,
        layout: lb,
        zero_point: zp >> 8,
    };
    let to = TensorMut {
        data: out,
        layout: lo,
        zero_point: zp >> 16,
    };
    let rq = requant_of(p, cout, act);
    // The packed convolution's operands, for each of its paths.
    let packed = PackedConv2d {
        kernel_size: (op >> 8) as usize,
        weights: w,
        requant: rq,
    };
    match op & 15 {
        0 => code(conv2d(
            &Conv2d {
                kernel_size: (op >> 8) as usize,
                weights: w,
                requant: rq,
            },
            ta,
            to,
        )),
        5 => code(conv2d_packed(&packed, ta, to)),
        7 => code(pack_conv_weights(
            ta.data,
            (op >> 8) as usize,
            la.shape.channels,
            cout,
            to.data,
        )),
        6 => code(conv2d_packed_portable(&packed, ta, to)),
        8 => code(conv2d_packed_lanes(&packed, ta, to)),
        1 => code(transpose_conv_2x2(
            &TransposeConv2x2 {
                weights: w,
                requant: rq,
            },
            ta,
            to,
        )),
        9 | 10 => {
            let up = TransposeConv2x2 {
                weights: w,
                requant: rq,
            };
            // The tiled path (x86-64 and AArch64 run it with their vector tiles) and the
            // gather, whatever this target's own dispatch is.
            if op & 15 == 9 {
                code(transpose_conv_2x2_lanes(&up, ta, to))
            } else {
                code(transpose_conv_2x2_gather(&up, ta, to))
            }
        }
        2 => code(max_pool_2x2(ta, to)),
        3 => code(copy_channels(ta, to)),
        _ => code(concat_channels(ta, tb, to)),
    }
}

/// The classification head: exp-table check, one pixel, and a whole logits tensor.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_head(
    logits: *const c_void,
    n: usize,
    shape: *const c_void,
    zp: i32,
    table: *const c_void,
    table_len: usize,
    classes: *mut c_void,
    confidence: *mut c_void,
    out_len: usize,
) -> i32 {
    // SAFETY: C contract: each pointer holds its length of elements, `shape` 5 usize,
    // outputs not aliased.
    let (logits, s, t, classes, confidence) = unsafe {
        (
            slice::<i8>(logits, n),
            slice::<usize>(shape, 5),
            slice::<i32>(table, table_len),
            slice_mut::<u8>(classes, out_len),
            slice_mut::<u16>(confidence, out_len),
        )
    };
    let table = I32s::Native(t);
    let le = I32s::Le(slice_bytes(logits));
    let mut e = code(check_exp_table(table)) + code(check_exp_table(le));
    let (class, cf) = classify_pixel(logits, table);
    e += class as i32 + cf as i32;
    let x = TensorRef {
        data: logits,
        layout: layout_of(s),
        zero_point: zp,
    };
    e + code(argmax_confidence(x, table, classes, confidence))
}

/// The logits' bytes as the blob's little-endian `i32` storage (a second `I32s` kind).
fn slice_bytes(x: &[i8]) -> &[u8] {
    // SAFETY: i8 and u8 have the same size and alignment; the slice is only read.
    unsafe { slice::<u8>(x.as_ptr().cast(), x.len()) }
}

/// Sizes and operation counts a caller reads before the first frame.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_counts(
    s: *const c_void,
    cam: *const c_void,
    grid: *const c_void,
) -> u64 {
    // SAFETY: C contract: `s` holds 5 usize, `cam` 15 i32, `grid` 4 u32.
    let (s, cam, grid) = unsafe {
        (
            slice::<usize>(s, 5),
            slice::<i32>(cam, 15),
            slice::<u32>(grid, 4),
        )
    };
    let (Ok(cam), Ok(grid)) = (<&[i32; 15]>::try_from(cam), <&[u32; 4]>::try_from(grid)) else {
        return 0;
    };
    let l = layout_of(s);
    let sh = l.shape;
    let camera = camera_of(cam);
    let grid = grid_of(grid);
    let n = (sh.pixels().unwrap_or(0) ^ sh.elements().unwrap_or(0)) as u64
        ^ l.buffer_len().unwrap_or(0) as u64
        ^ l.is_dense() as u64
        ^ regolith_core::nn::conv2d_macs(sh, s[3], s[4])
        ^ regolith_core::nn::transpose_conv_2x2_macs(sh, s[3])
        ^ regolith_core::nn::pool::max_pool_2x2_ops(sh)
        ^ regolith_core::nn::head::argmax_confidence_ops(sh)
        ^ regolith_core::nn::pool::max_pool_2x2_output_shape(sh).map_or(0, |o| o.width as u64)
        ^ regolith_core::backproject::backproject_scratch_len(&camera) as u64
        ^ regolith_core::normals::normals_scratch_len(s[0], &normal_config_of(s[1] as u32)) as u64
        ^ regolith_core::grid::grid_scratch_len(&grid) as u64
        ^ I32s::Native(&[]).len().unwrap_or(0) as u64
        ^ Cost(s[1] as u16).is_known() as u64;
    n ^ camera.intrinsics.pixels() as u64
}

/// The requantization arithmetic and parameter checks.
#[no_mangle]
pub extern "C" fn np_quant(x: i32, m: i32, s: i32, zp: i32, lo: i32, hi: i32) -> i32 {
    quant::saturating_rounding_doubling_high_mul(x, m)
        ^ quant::rounding_divide_by_pot(x, s)
        ^ quant::multiply_by_quantized_multiplier(x, m, s)
        ^ quant::requantize(x, m, s, zp, lo, hi) as i32
        ^ code(quant::check_multiplier(m, s))
        ^ code(quant::check_zero_point(zp))
        ^ code(quant::check_activation(lo, hi))
}

/// Integrity and digests: CRC-32 (one shot and incremental) and FNV-1a.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_checksums(bytes: *const c_void, n: usize, split: usize) -> u64 {
    // SAFETY: C contract: `bytes` holds `n` bytes.
    let b = unsafe { slice::<u8>(bytes, n) };
    let (x, y) = b.split_at(split.min(b.len()));
    let mut c = Crc32::new();
    c.update(x);
    c.update(y);
    let mut f = Fnv1a::new();
    f.bytes(x);
    f.u16(split as u16);
    f.u32(split as u32);
    f.i32(split as i32);
    (crc32(b) as u64) ^ ((c.finish() as u64) << 32) ^ f.finish()
}

/// The hybrid pipeline: configuration from raw values (one or two model blobs, a class veto
/// from raw class / confidence / share, invalid ones included), its sizes and memory plan,
/// and one frame on caller buffers; plus the two geometry helpers it uses.
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_pipeline(
    cam: *const c_void,
    grid: *const c_void,
    params: *const c_void,
    blobs: *const *const c_void,
    blob_lens: *const usize,
    frame: *const *const c_void,
    bufs: *const *mut c_void,
    lens: *const usize,
    frames: u32,
) -> i32 {
    // SAFETY: C contract: `cam` 15 i32, `grid` 4 u32, `params` 8 u32, `blobs` and
    // `blob_lens` 2 entries, `frame` 2 (rgb, depth), `bufs` 11 and `lens` 13 entries.
    let (cam, grid, pr, bl, bn, fr, b, l) = unsafe {
        (
            slice::<i32>(cam, 15),
            slice::<u32>(grid, 4),
            slice::<u32>(params, 8),
            slice::<*const c_void>(blobs.cast(), 2),
            slice::<usize>(blob_lens.cast(), 2),
            slice::<*const c_void>(frame.cast(), 2),
            slice::<*mut c_void>(bufs.cast(), 11),
            slice::<usize>(lens.cast(), 13),
        )
    };
    let (Ok(cam), Ok(grid), Ok(pr), Ok(bl), Ok(bn), Ok(fr), Ok(b), Ok(l)) = (
        <&[i32; 15]>::try_from(cam),
        <&[u32; 4]>::try_from(grid),
        <&[u32; 8]>::try_from(pr),
        <&[*const c_void; 2]>::try_from(bl),
        <&[usize; 2]>::try_from(bn),
        <&[*const c_void; 2]>::try_from(fr),
        <&[*mut c_void; 11]>::try_from(b),
        <&[usize; 13]>::try_from(l),
    ) else {
        return -1;
    };
    let Ok(slope_cost) = SlopeCostParams::new(Angle(pr[0]), Angle(pr[1])) else {
        return -2;
    };
    let geometry = GeometryConfig {
        camera: camera_of(cam),
        normals: normal_config_of(pr[2]),
        slope_cost,
        grid: grid_of(grid),
    };
    // SAFETY: C contract: blob i holds blob_lens[i] bytes.
    let (m0, m1) = unsafe { (slice::<u8>(bl[0], bn[0]), slice::<u8>(bl[1], bn[1])) };
    let models = if pr[3] & 1 == 0 {
        Models::Multitask(m0)
    } else {
        Models::TwoNets {
            semantic: m0,
            roughness: m1,
        }
    };
    let mut config = PipelineConfig::new(geometry, models);
    config.appearance_weights = Weights::from_q15(pr[4] as u16);
    config.hybrid_weights = Weights::from_q15(pr[5] as u16);
    config.one_sided = if pr[3] & 2 == 0 {
        UnknownPolicy::Strict
    } else {
        UnknownPolicy::UseKnown
    };
    config.integrity_period = pr[6];
    // pr[7]: bit 31 on, class in bits 24..31, confidence and share Q15 in 12 bits each
    // (scaled by 9, so 0 and values above 1.0 are reachable).
    config.class_veto = if pr[7] >> 31 == 1 {
        let class = (pr[7] >> 24) as u8 & 0x7F;
        let conf = ((pr[7] >> 12) & 0xFFF) as u16 * 9;
        let share = (pr[7] & 0xFFF) as u16 * 9;
        ClassVeto::new(class, conf, Cost(share))
    } else {
        None
    };
    let mut p = match Pipeline::new(&config) {
        Ok(p) => p,
        Err(_) => return -3,
    };
    let sizes = p.sizes();
    let mut e = code(sizes.memory());
    // SAFETY: C contract: buffer i holds lens[i] elements of its type, none overlapping;
    // the frame's rgb holds lens[11] bytes and its depth lens[12] values.
    let (rgb, depth, arena, rays, moments, points, acc, labels, conf, slope, cells, grids, shares) = unsafe {
        (
            slice::<u8>(fr[0], l[11]),
            slice::<u16>(fr[1], l[12]),
            slice_mut::<i8>(b[0], l[0]),
            slice_mut::<RayTerm>(b[1], l[1]),
            slice_mut::<WindowMoments>(b[2], l[2]),
            slice_mut::<Point>(b[3], l[3]),
            slice_mut::<CellAccumulator>(b[4], l[4]),
            slice_mut::<u8>(b[5], l[5]),
            slice_mut::<u16>(b[6], l[6]),
            slice_mut::<Cost>(b[7], l[7]),
            slice_mut::<u32>(b[8], l[8]),
            slice_mut::<Cost>(b[9], l[9]),
            slice_mut::<Cost>(b[10], l[10]),
        )
    };
    for _ in 0..frames {
        e += code(p.process(
            &FrameIn { rgb, depth },
            &mut PScratch {
                arena: &mut *arena,
                rays: &mut *rays,
                moments: &mut *moments,
                points: &mut *points,
                cells: &mut *acc,
                shares: &mut *shares,
            },
            &mut Outputs {
                labels: &mut *labels,
                confidence: &mut *conf,
                pixel_slope_cost: &mut *slope,
                pixel_cells: &mut *cells,
                grids: &mut *grids,
            },
        ));
    }
    // The two geometry helpers the pipeline is built on, called alone too.
    let (w, h) = (cam[0] as usize, cam[1] as usize);
    let mut sum = 0u32;
    let view = DepthView {
        depth_mm: depth,
        fx_q16: geometry.camera.intrinsics.fx_q16,
    };
    e += code(for_each_normal(
        points,
        view,
        w,
        h,
        &geometry.normals,
        moments,
        |i, n| {
            sum = sum.wrapping_add(i as u32 ^ n.v[2] as u32);
        },
    ));
    e += code(aggregate_iter(
        &geometry.grid,
        cells,
        slope.iter().copied(),
        acc,
        grids,
    ));
    e + (sum & 1) as i32
}

/// The world map and the planner: map construction and update from a robot-centric grid at
/// an opaque pose, a source veto, the traversal field and A* (open list of 64 entries on the
/// stack).
///
/// # Safety
/// Each pointer holds what the body's SAFETY comment names, outputs not aliased.
#[no_mangle]
pub unsafe extern "C" fn np_map_plan(
    m: *const c_void,
    g: *const c_void,
    local: *const c_void,
    local_len: usize,
    costs: *mut c_void,
    hold: *mut c_void,
    field: *mut c_void,
    best: *mut c_void,
    state: *mut c_void,
    path: *mut c_void,
    n: usize,
    pose: *const c_void,
    p: u64,
) -> i32 {
    // SAFETY: C contract: `m` 7 i64, `g` 4 u32, `pose` 3 i64, `local` local_len u16, and
    // `costs`, `hold`, `field`, `best`, `state`, `path` n elements each.
    let (m, g, local, costs, hold, field, best, state, path, pose) = unsafe {
        (
            &*m.cast::<[i64; 7]>(),
            &*g.cast::<[u32; 4]>(),
            slice::<Cost>(local, local_len),
            slice_mut::<Cost>(costs, n),
            slice_mut::<u8>(hold, n),
            slice_mut::<u16>(field, n),
            slice_mut::<u64>(best, n),
            slice_mut::<u8>(state, n),
            slice_mut::<u32>(path, n),
            &*pose.cast::<[i64; 3]>(),
        )
    };
    let cfg = GlobalMapConfig {
        cells_x: m[0] as u16,
        cells_y: m[1] as u16,
        resolution_mm: m[2] as u16,
        origin_x_mm: m[3],
        origin_y_mm: m[4],
        lethal: Cost(m[5] as u16),
        hold_frames: m[6] as u8,
    };
    let pose = Pose2 {
        x_mm: pose[0],
        y_mm: pose[1],
        yaw: Angle(pose[2] as u32),
    };
    let mut e = 0;
    let (c, s) = pose.yaw.cos_sin_q30();
    e += (c ^ s) & 1;
    e += cfg.cell_at(pose.x_mm, pose.y_mm).unwrap_or(0) as i32;
    let (x, _) = cfg.cell_centre(p as u32);
    e += x as i32;
    match GlobalMap::new(cfg, &mut *costs, &mut *hold) {
        Ok(mut map) => {
            e += code(map.update(&grid_of(g), local, &pose));
            e += map.costs().len() as i32;
        }
        Err(_) => return e + 1,
    }
    if let Ok(mut map) = GlobalMap::resume(cfg, &mut *costs, &mut *hold) {
        e += code(map.update(&grid_of(g), local, &pose));
        e += code(map.fill_unknown(&grid_of(g), local, &pose));
        e += code(map.raise(&grid_of(g), local, &pose));
    }
    if let Some(v) = Veto::new(Cost((p >> 8) as u16), Cost((p >> 24) as u16)) {
        e += code(apply_veto(&mut *costs, local, v));
    }
    let planner = PlannerConfig {
        cost_weight_q8: p as u16,
        lethal: Cost((p >> 16) as u16),
        unknown_cost: Cost((p >> 32) as u16),
        inflation_cells: (p >> 48) as u16 & 0xFF,
        margin_cells: (p >> 56) as u16,
        margin_cost: Cost((p >> 40) as u16),
    };
    let (w, h) = (cfg.cells_x, cfg.cells_y);
    e += code(build_field(&planner, w, h, costs, field));
    let mut open: OpenList<64> = OpenList::new();
    e += code(plan(
        &planner,
        w,
        h,
        field,
        (p >> 8) as u32,
        (p >> 40) as u32,
        best,
        state,
        &mut open,
        path,
    ));
    e
}

/// A deliberately panicking call: with `prove_teeth` the default build must fail to link.
///
/// # Safety
/// `bytes` holds `n` bytes.
#[cfg(feature = "prove_teeth")]
#[no_mangle]
pub unsafe extern "C" fn np_prove_teeth(bytes: *const c_void, n: usize, i: usize) -> u8 {
    // SAFETY: C contract: `bytes` holds `n` bytes.
    let b = unsafe { slice::<u8>(bytes, n) };
    b[i]
}
