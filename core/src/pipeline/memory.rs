//! Every buffer's size, known from the configuration and the models before the first frame.

use super::process::GRID_LAYERS;
use crate::backproject::{backproject_scratch_len, Point, RayTerm};
use crate::cost::Cost;
use crate::error::{Bound, ConfigError, Error};
use crate::geometry::GeometryConfig;
use crate::grid::{grid_scratch_len, CellAccumulator};
use crate::normals::{normals_scratch_len, WindowMoments};
use core::mem::size_of;

/// Element counts of the buffers of [`super::Scratch`], [`super::Outputs`] and
/// [`super::FrameIn`], each in its documented element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sizes {
    /// Pixels per frame (`width * height`).
    pub pixels: usize,
    /// Grid cells per layer.
    pub cells: usize,
    /// `Scratch::arena` (`i8`): the larger model's arena (its activations).
    pub arena: usize,
    /// `Scratch::rays` ([`RayTerm`]).
    pub rays: usize,
    /// `Scratch::moments` ([`WindowMoments`]).
    pub moments: usize,
    /// `Scratch::points` ([`Point`]): one per pixel.
    pub points: usize,
    /// `Scratch::cells` ([`CellAccumulator`]): one per cell.
    pub accumulators: usize,
    /// `Scratch::shares` ([`Cost`]): one per cell (the class veto's share; needed even when
    /// no veto is configured, so the buffers do not depend on the configuration).
    pub shares: usize,
    /// `Outputs::labels` (`u8`) and `Outputs::confidence` (`u16`): two per pixel.
    pub labels: usize,
    /// `Outputs::pixel_slope_cost` ([`Cost`]) and `Outputs::pixel_cells` (`u32`).
    pub pixel_layers: usize,
    /// `Outputs::grids` ([`Cost`]): [`GRID_LAYERS`] grids.
    pub grids: usize,
    /// `FrameIn::rgb` (`u8`): three per pixel; `FrameIn::depth` (`u16`) has `pixels`.
    pub rgb: usize,
}

fn too_large(field: &'static str, v: usize) -> Error {
    Error::Config(ConfigError::ImageSize(Bound::new(
        field,
        v as f64,
        1.0,
        usize::MAX as f64,
    )))
}

impl Sizes {
    /// The sizes for a validated geometry and an arena of `arena` bytes.
    pub(super) fn of(g: &GeometryConfig, arena: usize) -> Result<Sizes, Error> {
        let pixels = g.pixels();
        let cells = g.grid.cells();
        let times = |n: usize, k: usize, field| n.checked_mul(k).ok_or(too_large(field, n));
        Ok(Sizes {
            pixels,
            cells,
            arena,
            rays: backproject_scratch_len(&g.camera),
            moments: normals_scratch_len(g.camera.intrinsics.width as usize, &g.normals),
            points: pixels,
            accumulators: grid_scratch_len(&g.grid),
            shares: cells,
            labels: times(pixels, 2, "pixels")?,
            pixel_layers: pixels,
            grids: times(cells, GRID_LAYERS, "grid cells")?,
            rgb: times(pixels, 3, "pixels")?,
        })
    }

    /// The same in bytes.
    pub fn memory(&self) -> Result<MemoryPlan, Error> {
        let b = |n: usize, size: usize| n.checked_mul(size).ok_or(too_large("buffer bytes", n));
        let sum = |parts: &[usize]| {
            parts
                .iter()
                .try_fold(0usize, |a, &x| a.checked_add(x))
                .ok_or(too_large("working memory bytes", usize::MAX))
        };
        let arena = self.arena;
        let scratch = sum(&[
            b(self.rays, size_of::<RayTerm>())?,
            b(self.moments, size_of::<WindowMoments>())?,
            b(self.points, size_of::<Point>())?,
            b(self.accumulators, size_of::<CellAccumulator>())?,
            b(self.shares, size_of::<Cost>())?,
        ])?;
        let outputs = sum(&[
            b(self.labels, size_of::<u8>() + size_of::<u16>())?,
            b(self.pixel_layers, size_of::<Cost>() + size_of::<u32>())?,
            b(self.grids, size_of::<Cost>())?,
        ])?;
        let input = sum(&[self.rgb, b(self.pixels, size_of::<u16>())?])?;
        Ok(MemoryPlan {
            arena,
            scratch,
            outputs,
            total_working: sum(&[arena, scratch, outputs])?,
            input,
        })
    }
}

/// Bytes of each part of a frame's memory ([`Sizes::memory`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MemoryPlan {
    /// The model arena (the larger of two networks' when two run in turn).
    pub arena: usize,
    /// Geometry and grid scratch (rays, column moments, points, cell accumulators, class
    /// veto shares).
    pub scratch: usize,
    /// Outputs: per-pixel labels, confidences, slope cost and cell table, and the grids.
    pub outputs: usize,
    /// `arena + scratch + outputs`: the whole frame's working memory.
    pub total_working: usize,
    /// The frame itself (RGB and depth), the caller's and not counted above.
    pub input: usize,
}
