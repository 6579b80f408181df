//! Every buffer's size, and the one scratch block's layout.
//!
//! The core's scratch is six typed buffers (model arena, ray terms, column moments, points,
//! cell accumulators, class veto shares) whose element types are Rust's. The C caller gives one block of
//! `scratch_bytes` aligned to `REGOLITH_SCRATCH_ALIGN`; this module cuts it, largest
//! alignment first, so each part starts aligned.

use crate::status::{Fault, RegolithErrorDetail, RegolithStatus};
use core::mem::{align_of, size_of};
use regolith_core::backproject::{Point, RayTerm};
use regolith_core::cost::Cost;
use regolith_core::grid::CellAccumulator;
use regolith_core::normals::WindowMoments;
use regolith_core::pipeline::{Pipeline, Sizes, GRID_LAYERS};

/// Alignment the scratch block needs, bytes.
pub const REGOLITH_SCRATCH_ALIGN: usize = 8;

/// Grids in `RegolithBuffers::grids`: c_sem, c_rough, c_A, c_G, c_H, each `cells` long.
pub const REGOLITH_GRID_LAYERS: usize = 5;

const _: () = {
    assert!(REGOLITH_GRID_LAYERS == GRID_LAYERS);
    assert!(align_of::<WindowMoments>() <= REGOLITH_SCRATCH_ALIGN);
    assert!(align_of::<RayTerm>() <= REGOLITH_SCRATCH_ALIGN);
    assert!(align_of::<CellAccumulator>() <= REGOLITH_SCRATCH_ALIGN);
    assert!(align_of::<Point>() <= REGOLITH_SCRATCH_ALIGN);
};

/// Element counts and bytes of every buffer `regolith_process` takes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RegolithSizes {
    /// Pixels per frame.
    pub pixels: usize,
    /// Cells per grid.
    pub cells: usize,
    /// `RegolithFrame::rgb` (uint8_t): 3 per pixel, interleaved RGB.
    pub rgb_len: usize,
    /// `RegolithFrame::depth` (uint16_t, mm, 0 = invalid): 1 per pixel.
    pub depth_len: usize,
    /// `RegolithBuffers::labels` (uint8_t): semantic classes, then roughness levels.
    pub labels_len: usize,
    /// `RegolithBuffers::confidence` (uint16_t, Q15): same layout.
    pub confidence_len: usize,
    /// `RegolithBuffers::pixel_slope_cost` (uint16_t, Q15, 0xFFFF unknown).
    pub pixel_slope_cost_len: usize,
    /// `RegolithBuffers::pixel_cells` (uint32_t, 0xFFFFFFFF no cell).
    pub pixel_cells_len: usize,
    /// `RegolithBuffers::grids` (uint16_t, Q15, 0xFFFF unknown): `REGOLITH_GRID_LAYERS`
    /// grids.
    pub grids_len: usize,
    /// Bytes of the labels buffer.
    pub labels_bytes: usize,
    /// Bytes of the confidence buffer.
    pub confidence_bytes: usize,
    /// Bytes of the slope cost buffer.
    pub pixel_slope_cost_bytes: usize,
    /// Bytes of the pixel cell buffer.
    pub pixel_cells_bytes: usize,
    /// Bytes of the grids buffer.
    pub grids_bytes: usize,
    /// Bytes of the one scratch block (aligned to `REGOLITH_SCRATCH_ALIGN`).
    pub scratch_bytes: usize,
    /// Of which the model arena (the larger network's when two run in turn).
    pub arena_bytes: usize,
    /// Scratch plus every output: the whole frame's working memory, bytes.
    pub total_working_bytes: usize,
    /// The frame itself (RGB and depth), bytes; the caller's and not in the total.
    pub input_bytes: usize,
}

/// Byte offsets of the scratch parts in the block.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScratchLayout {
    pub moments: usize,
    pub rays: usize,
    pub cells: usize,
    pub points: usize,
    pub shares: usize,
    pub arena: usize,
    pub total: usize,
}

fn next(at: usize, n: usize, size: usize, align: usize) -> Option<(usize, usize)> {
    let start = at.checked_add(align - 1)? / align * align;
    Some((start, start.checked_add(n.checked_mul(size)?)?))
}

impl ScratchLayout {
    pub(crate) fn of(s: &Sizes) -> Option<ScratchLayout> {
        let (moments, end) = next(0, s.moments, size_of::<WindowMoments>(), 8)?;
        let (rays, end) = next(end, s.rays, size_of::<RayTerm>(), 8)?;
        let (cells, end) = next(end, s.accumulators, size_of::<CellAccumulator>(), 8)?;
        let (points, end) = next(end, s.points, size_of::<Point>(), 8)?;
        let (shares, end) = next(end, s.shares, size_of::<Cost>(), 8)?;
        let (arena, total) = next(end, s.arena, 1, 8)?;
        Some(ScratchLayout {
            moments,
            rays,
            cells,
            points,
            shares,
            arena,
            total,
        })
    }
}

fn too_large() -> Fault {
    Fault::at(
        RegolithStatus::Config,
        crate::status::RegolithBufferKind::None,
        "buffer sizes overflow the address space",
    )
}

/// The C sizes of a built pipeline.
pub(crate) fn sizes_of(p: &Pipeline<'_>) -> Result<RegolithSizes, Fault> {
    let s = p.sizes();
    let layout = ScratchLayout::of(&s).ok_or(too_large())?;
    let b = |n: usize, k: usize| n.checked_mul(k).ok_or(too_large());
    let out = RegolithSizes {
        pixels: s.pixels,
        cells: s.cells,
        rgb_len: s.rgb,
        depth_len: s.pixels,
        labels_len: s.labels,
        confidence_len: s.labels,
        pixel_slope_cost_len: s.pixel_layers,
        pixel_cells_len: s.pixel_layers,
        grids_len: s.grids,
        labels_bytes: s.labels,
        confidence_bytes: b(s.labels, 2)?,
        pixel_slope_cost_bytes: b(s.pixel_layers, size_of::<Cost>())?,
        pixel_cells_bytes: b(s.pixel_layers, 4)?,
        grids_bytes: b(s.grids, size_of::<Cost>())?,
        scratch_bytes: layout.total,
        arena_bytes: s.arena,
        total_working_bytes: 0,
        input_bytes: b(s.pixels, 5)?,
    };
    let total = [
        out.labels_bytes,
        out.confidence_bytes,
        out.pixel_slope_cost_bytes,
        out.pixel_cells_bytes,
        out.grids_bytes,
    ]
    .iter()
    .try_fold(out.scratch_bytes, |a, &x| a.checked_add(x))
    .ok_or(too_large())?;
    Ok(RegolithSizes {
        total_working_bytes: total,
        ..out
    })
}

/// Validates `config` and its model blobs as `regolith_pipeline_init` does (one CRC pass
/// over each blob) and writes every buffer's size to `*sizes`.
///
/// # Safety
/// `config` and its blobs as for `regolith_pipeline_init`; `sizes` valid for one write;
/// `detail` NULL or valid for one write.
#[no_mangle]
pub unsafe extern "C" fn regolith_sizes(
    config: *const crate::RegolithConfig,
    sizes: *mut RegolithSizes,
    detail: *mut RegolithErrorDetail,
) -> RegolithStatus {
    let result = (|| {
        crate::boundary::region(sizes, 1, crate::RegolithBufferKind::Output, true)?;
        // SAFETY: the config and blob contracts are this function's.
        let p = unsafe { crate::handle::build(config) }?;
        let s = sizes_of(&p)?;
        // SAFETY: `sizes` checked non-null and aligned; valid for one write by the contract;
        // `write` does not read the old contents.
        unsafe { sizes.write(s) };
        Ok(())
    })();
    // SAFETY: `detail` is NULL or valid for one write (contract).
    unsafe { crate::status::report(result, detail) }
}
