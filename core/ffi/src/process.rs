//! The per-frame call on caller buffers.

use crate::boundary::{disjoint, region, slice, slice_mut, Region};
use crate::handle::{access, RegolithPipeline};
use crate::sizes::{ScratchLayout, REGOLITH_GRID_LAYERS};
use crate::status::{Fault, RegolithBufferKind as K, RegolithErrorDetail, RegolithStatus};
use crate::REGOLITH_MAX_CLASSES;
use core::mem::{align_of, size_of};
use regolith_core::backproject::{Point, RayTerm};
use regolith_core::cost::Cost;
use regolith_core::grid::CellAccumulator;
use regolith_core::normals::WindowMoments;
use regolith_core::pipeline::{FrameIn, FrameReport, Outputs, Scratch};

// The C side passes `uint16_t *` for `Cost` buffers: `Cost` is one `u16` field, so equal
// size and alignment put that field at offset 0 and make the layouts identical.
const _: () = {
    assert!(size_of::<Cost>() == size_of::<u16>());
    assert!(align_of::<Cost>() == align_of::<u16>());
};

/// One RGB-D frame at working resolution, row-major.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RegolithFrame {
    /// RGB8 interleaved, `RegolithSizes::rgb_len` bytes.
    pub rgb: *const u8,
    /// Bytes at `rgb`.
    pub rgb_len: usize,
    /// Depth along the optical axis, mm, 0 = invalid, `RegolithSizes::depth_len` values
    /// (2-byte aligned).
    pub depth: *const u16,
    /// Values at `depth`.
    pub depth_len: usize,
}

/// The caller's working memory and outputs. Each `*_len` is in elements and must equal the
/// `RegolithSizes` figure (scratch: at least `scratch_bytes`). The memory must be
/// initialised (static, zero-filled or written once); it is not cleared per frame. No two
/// buffers may overlap each other, the frame, the blobs or the pipeline storage.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RegolithBuffers {
    /// Scratch block, aligned to `REGOLITH_SCRATCH_ALIGN`.
    pub scratch: *mut core::ffi::c_void,
    /// Bytes at `scratch`.
    pub scratch_bytes: usize,
    /// Per-pixel semantic class (first `pixels`), then roughness level.
    pub labels: *mut u8,
    /// Elements at `labels`.
    pub labels_len: usize,
    /// Per-pixel confidence, Q15, same layout.
    pub confidence: *mut u16,
    /// Elements at `confidence`.
    pub confidence_len: usize,
    /// Per-pixel Equation 1 cost, Q15, 0xFFFF unknown.
    pub pixel_slope_cost: *mut u16,
    /// Elements at `pixel_slope_cost`.
    pub pixel_slope_cost_len: usize,
    /// Per-pixel grid cell, 0xFFFFFFFF none.
    pub pixel_cells: *mut u32,
    /// Elements at `pixel_cells`.
    pub pixel_cells_len: usize,
    /// c_sem, c_rough, c_A, c_G, c_H grids, each `cells` long (nav_msgs/OccupancyGrid
    /// layout: column along +x, row along +y), Q15, 0xFFFF unknown.
    pub grids: *mut u16,
    /// Elements at `grids`.
    pub grids_len: usize,
}

/// What one frame found.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RegolithReport {
    /// 1 if this frame re-checked the blobs' CRC (and they matched).
    pub integrity_checked: u8,
    /// Pixels with a valid point.
    pub valid_points: u32,
    /// Pixels with a known normal.
    pub known_normals: u32,
    /// Valid points inside the grid.
    pub points_in_grid: u32,
    /// Known cells of each grid (c_sem, c_rough, c_A, c_G, c_H).
    pub known_cells: [u32; REGOLITH_GRID_LAYERS],
    /// Pixels per semantic class.
    pub semantic_pixels: [u32; REGOLITH_MAX_CLASSES],
    /// Pixels per roughness level.
    pub roughness_pixels: [u32; REGOLITH_MAX_CLASSES],
}

fn count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

fn to_c(r: &FrameReport) -> RegolithReport {
    RegolithReport {
        integrity_checked: r.integrity_checked as u8,
        valid_points: count(r.valid_points),
        known_normals: count(r.known_normals),
        points_in_grid: count(r.points_in_grid),
        known_cells: r.known_cells.map(count),
        semantic_pixels: r.semantic_pixels,
        roughness_pixels: r.roughness_pixels,
    }
}

/// A part of the scratch block: `n` elements of `T` at byte `offset`.
///
/// # Safety
/// `base` is the checked, 8-aligned scratch region `r`, and `offset + n * size_of::<T>()`
/// lies within it (the layout guarantees both); the part overlaps no other part.
unsafe fn part<'a, T>(base: *mut u8, offset: usize, n: usize) -> &'a mut [T] {
    // SAFETY: in bounds of the block (contract), so `add` stays inside one allocation;
    // `offset` is a multiple of 8 >= align_of::<T>() on an 8-aligned base, so aligned. The
    // element types (integer arrays and structs of integers) are valid for any initialised
    // bytes, and the block is initialised (the header's contract).
    unsafe { core::slice::from_raw_parts_mut(base.add(offset).cast::<T>(), n) }
}

/// # Safety
/// As [`regolith_process`].
unsafe fn run(
    pipeline: *mut RegolithPipeline,
    frame: *const RegolithFrame,
    buffers: *const RegolithBuffers,
    out: *mut RegolithReport,
) -> Result<(), Fault> {
    let fr = region(frame, 1, K::Frame, false)?;
    let br = region(buffers, 1, K::Buffers, false)?;
    let or = region(out, 1, K::Output, true)?;
    // SAFETY: `pipeline` storage contract is this function's.
    let inner = unsafe { access(pipeline) }?;
    // SAFETY: checked non-null and aligned; initialised and readable (contract).
    let f = unsafe { slice(frame, &fr) }.first().copied();
    // SAFETY: as above.
    let b = unsafe { slice(buffers, &br) }.first().copied();
    let (Some(f), Some(b)) = (f, b) else {
        return Err(Fault::at(
            RegolithStatus::NullPointer,
            K::Frame,
            "null pointer",
        ));
    };
    let rgb = region(f.rgb, f.rgb_len, K::Rgb, false)?;
    let depth = region(f.depth, f.depth_len, K::Depth, false)?;
    // Checked as `u64`s for the block's 8-byte alignment, measured in bytes.
    let scratch = region(b.scratch.cast::<u64>(), 0, K::Scratch, true)?;
    let scratch = Region {
        bytes: region(b.scratch.cast::<u8>(), b.scratch_bytes, K::Scratch, true)?.bytes,
        ..scratch
    };
    let labels = region(b.labels, b.labels_len, K::Labels, true)?;
    let conf = region(b.confidence, b.confidence_len, K::Confidence, true)?;
    let slope = region(
        b.pixel_slope_cost,
        b.pixel_slope_cost_len,
        K::PixelSlopeCost,
        true,
    )?;
    let cells = region(b.pixel_cells, b.pixel_cells_len, K::PixelCells, true)?;
    let grids = region(b.grids, b.grids_len, K::Grids, true)?;
    let storage = region(pipeline, 1, K::Pipeline, true)?;
    let [m0, m1] = inner.blob_regions();
    disjoint(&[
        scratch, labels, conf, slope, cells, grids, or, storage, rgb, depth, fr, br, m0, m1,
    ])?;

    let layout = ScratchLayout::of(&inner.pipeline.sizes()).ok_or(Fault::scratch(usize::MAX, 0))?;
    if scratch.bytes < layout.total {
        return Err(Fault::scratch(layout.total, scratch.bytes));
    }
    let s = inner.pipeline.sizes();
    let base = b.scratch.cast::<u8>();
    // SAFETY (the six parts): `base` is the scratch region checked above (non-null,
    // 8-aligned as a `u64` pointer, `scratch.bytes >= layout.total`); the layout places
    // each part at an 8-aligned offset, in order and without overlap, ending by
    // `layout.total`.
    let mut sc = Scratch {
        // SAFETY: see above.
        moments: unsafe { part::<WindowMoments>(base, layout.moments, s.moments) },
        // SAFETY: see above.
        rays: unsafe { part::<RayTerm>(base, layout.rays, s.rays) },
        // SAFETY: see above.
        cells: unsafe { part::<CellAccumulator>(base, layout.cells, s.accumulators) },
        // SAFETY: see above.
        points: unsafe { part::<Point>(base, layout.points, s.points) },
        // SAFETY: see above.
        shares: unsafe { part::<Cost>(base, layout.shares, s.shares) },
        // SAFETY: see above.
        arena: unsafe { part::<i8>(base, layout.arena, s.arena) },
    };
    // SAFETY (inputs and outputs): each region was checked for its pointer and element type
    // and the written ones are disjoint from every other region; initialised memory and no
    // other thread touching it are the header's contract. `Cost` has `u16`'s layout
    // (asserted above).
    let frame_in = FrameIn {
        // SAFETY: see above.
        rgb: unsafe { slice(f.rgb, &rgb) },
        // SAFETY: see above.
        depth: unsafe { slice(f.depth, &depth) },
    };
    let mut outputs = Outputs {
        // SAFETY: see above.
        labels: unsafe { slice_mut(b.labels, &labels) },
        // SAFETY: see above.
        confidence: unsafe { slice_mut(b.confidence, &conf) },
        // SAFETY: see above.
        pixel_slope_cost: unsafe { slice_mut(b.pixel_slope_cost.cast::<Cost>(), &slope) },
        // SAFETY: see above.
        pixel_cells: unsafe { slice_mut(b.pixel_cells, &cells) },
        // SAFETY: see above.
        grids: unsafe { slice_mut(b.grids.cast::<Cost>(), &grids) },
    };
    let r = inner.pipeline.process(&frame_in, &mut sc, &mut outputs)?;
    // SAFETY: checked non-null and aligned, disjoint from the other regions; valid for one
    // write (contract); `write` does not read the old contents.
    unsafe { out.write(to_c(&r)) };
    Ok(())
}

/// Runs the whole pipeline on one frame: the CRC re-check when due, the network(s), the
/// geometry half, the grids and their fusion, into the caller's buffers; `*report` gets the
/// frame's counts. Allocates nothing.
///
/// On an error nothing is written to `*report`; a buffer error or a failed CRC re-check is
/// found before any output is written.
///
/// # Safety
/// `pipeline` initialised by `regolith_pipeline_init` (or zero-filled or released, which is
/// refused), its blobs still valid; `frame`, `buffers` and the memory they point to valid,
/// initialised and of the lengths they state, not touched by another thread during the
/// call; `report` valid for one write; `detail` NULL or valid for one write.
#[no_mangle]
pub unsafe extern "C" fn regolith_process(
    pipeline: *mut RegolithPipeline,
    frame: *const RegolithFrame,
    buffers: *const RegolithBuffers,
    report: *mut RegolithReport,
    detail: *mut RegolithErrorDetail,
) -> RegolithStatus {
    // SAFETY: every pointer's contract is this function's.
    let result = unsafe { run(pipeline, frame, buffers, report) };
    // SAFETY: `detail` is NULL or valid for one write (contract).
    unsafe { crate::status::report(result, detail) }
}
