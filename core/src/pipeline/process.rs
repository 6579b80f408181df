//! The per-frame call: buffers, stages and what a frame reports.

use super::config::{Nets, Pipeline};
use super::error::{ModelSlot, PipelineError};
use crate::appearance_cost::{cost_of, AppearanceError, ReductionTable, MAX_CLASSES};
use crate::backproject::{backproject, Point, RayTerm};
use crate::cost::Cost;
use crate::error::{check_len, check_scratch, BufferKind, Error};
use crate::fusion::{fuse, fuse_maps, UnknownPolicy};
use crate::grid::{
    aggregate, aggregate_iter, assign_cells, Aggregation, CellAccumulator, GridConfig,
};
use crate::model::{run, Input, ModelError, ModelView};
use crate::normals::{for_each_normal, DepthView, WindowMoments};
use crate::slope::slope_of;
use crate::slope_cost::slope_cost;
use crate::source_veto::apply_veto;

/// Number of grid layers in [`Outputs::grids`].
pub const GRID_LAYERS: usize = 5;

/// The grid layers, in their order in [`Outputs::grids`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GridLayer {
    /// c_sem: Table 1 cost of the semantic class.
    Semantic,
    /// c_rough: Table 2 cost of the roughness level.
    Roughness,
    /// c_A = w_S c_sem + w_R c_rough.
    Appearance,
    /// c_G: Equation 1 slope cost.
    Geometry,
    /// c_H = w_A c_A + w_G c_G.
    Hybrid,
}

impl GridLayer {
    /// Every layer, in buffer order.
    pub const ALL: [GridLayer; GRID_LAYERS] = [
        GridLayer::Semantic,
        GridLayer::Roughness,
        GridLayer::Appearance,
        GridLayer::Geometry,
        GridLayer::Hybrid,
    ];

    /// Position in [`Outputs::grids`] (layer `i` is cells `[i * cells, (i + 1) * cells)`).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Short lower-case name (file and topic names).
    pub const fn name(self) -> &'static str {
        match self {
            GridLayer::Semantic => "semantic",
            GridLayer::Roughness => "roughness",
            GridLayer::Appearance => "appearance",
            GridLayer::Geometry => "geometry",
            GridLayer::Hybrid => "hybrid",
        }
    }
}

/// One RGB-D frame at working resolution, row-major.
#[derive(Debug, Clone, Copy)]
pub struct FrameIn<'a> {
    /// RGB8 interleaved, `3 * pixels` bytes.
    pub rgb: &'a [u8],
    /// Depth in millimetres along the optical axis, 0 = invalid, `pixels` values.
    pub depth: &'a [u16],
}

/// Working memory, reused every frame; each buffer may be longer than
/// [`super::Sizes`] states (the rest is untouched).
pub struct Scratch<'a> {
    /// Model arena, `Sizes::arena` bytes.
    pub arena: &'a mut [i8],
    /// Back-projection ray terms, `Sizes::rays`.
    pub rays: &'a mut [RayTerm],
    /// Normal window column moments, `Sizes::moments`.
    pub moments: &'a mut [WindowMoments],
    /// Points in `base_link`, `Sizes::points` (valid after the frame, for inspection).
    pub points: &'a mut [Point],
    /// Grid accumulators, `Sizes::accumulators`.
    pub cells: &'a mut [CellAccumulator],
    /// The class veto's share per cell, `Sizes::shares` (valid after a frame with a veto).
    pub shares: &'a mut [Cost],
}

/// A frame's outputs, each exactly the length [`super::Sizes`] states.
pub struct Outputs<'a> {
    /// Per-pixel semantic class (first `pixels`), then roughness level (next `pixels`).
    pub labels: &'a mut [u8],
    /// Per-pixel confidence (the top class's softmax probability, Q15), same layout.
    pub confidence: &'a mut [u16],
    /// Per-pixel Equation 1 cost, [`Cost::UNKNOWN`] where the normal is unknown.
    pub pixel_slope_cost: &'a mut [Cost],
    /// Per-pixel grid cell ([`crate::grid::NO_CELL`] outside the grid or invalid depth).
    pub pixel_cells: &'a mut [u32],
    /// The [`GRID_LAYERS`] grids in [`GridLayer`] order, each `cells` long, in the
    /// `nav_msgs/OccupancyGrid` layout of [`crate::grid`]; [`Cost::UNKNOWN`] marks unknown.
    pub grids: &'a mut [Cost],
}

/// A stage of [`Pipeline::process_observed`], reported when it finishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Stage {
    /// CRC re-check of the model blobs (reported also on frames that skip it).
    Integrity,
    /// The network(s): classes and confidences.
    Appearance,
    /// Depth to points.
    Backproject,
    /// Normals, slope and Equation 1 cost per pixel.
    Normals,
    /// The pixel-to-cell table.
    Cells,
    /// The four projected grids.
    Aggregate,
    /// c_H, then the class veto and the semantic veto on c_A and c_H when configured.
    Fuse,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 7] = [
        Stage::Integrity,
        Stage::Appearance,
        Stage::Backproject,
        Stage::Normals,
        Stage::Cells,
        Stage::Aggregate,
        Stage::Fuse,
    ];

    /// Short lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Integrity => "integrity",
            Stage::Appearance => "appearance",
            Stage::Backproject => "backproject",
            Stage::Normals => "normals",
            Stage::Cells => "cells",
            Stage::Aggregate => "aggregate",
            Stage::Fuse => "fuse",
        }
    }
}

/// What one frame found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameReport {
    /// Whether this frame re-checked the blobs' CRC (and they matched).
    pub integrity_checked: bool,
    /// Pixels with a valid point.
    pub valid_points: usize,
    /// Pixels with a known normal.
    pub known_normals: usize,
    /// Valid points inside the grid.
    pub points_in_grid: usize,
    /// Known cells of each grid, in [`GridLayer`] order.
    pub known_cells: [usize; GRID_LAYERS],
    /// Pixels per semantic class.
    pub semantic_pixels: [u32; MAX_CLASSES],
    /// Pixels per roughness level.
    pub roughness_pixels: [u32; MAX_CLASSES],
}

fn model_err(slot: ModelSlot) -> impl Fn(ModelError) -> PipelineError {
    move |error| PipelineError::Model { slot, error }
}

fn scratch_part<T>(buf: &mut [T], n: usize) -> Result<&mut [T], Error> {
    check_scratch(n, buf.len())?;
    buf.get_mut(..n).ok_or(Error::BufferLength {
        buffer: BufferKind::Scratch,
        expected: n,
        actual: 0,
    })
}

fn halves<T>(buf: &mut [T], n: usize, kind: BufferKind) -> Result<(&mut [T], &mut [T]), Error> {
    let actual = buf.len();
    match buf.split_at_mut_checked(n) {
        Some((a, b)) if a.len() == b.len() => Ok((a, b)),
        _ => Err(Error::BufferLength {
            buffer: kind,
            expected: n.saturating_mul(2),
            actual,
        }),
    }
}

/// Checks a head's outputs against its table and counts pixels per class.
fn check_head(
    slot: ModelSlot,
    labels: &[u8],
    confidence: &[u16],
    table: &ReductionTable,
) -> Result<[u32; MAX_CLASSES], PipelineError> {
    let mut counts = [0u32; MAX_CLASSES];
    let classes = table.classes();
    for (index, (&class, &value)) in labels.iter().zip(confidence).enumerate() {
        let error = if class as usize >= classes {
            AppearanceError::Class {
                index,
                class,
                classes: classes as u16,
            }
        } else if value > Cost::ONE.0 {
            AppearanceError::Confidence { index, value }
        } else {
            if let Some(k) = counts.get_mut(class as usize) {
                *k += 1;
            }
            continue;
        };
        return Err(PipelineError::Appearance { slot, error });
    }
    Ok(counts)
}

/// `1 - r[class] x confidence`; a class outside the table (ruled out by [`check_head`])
/// would cost 1.0.
#[inline]
fn head_cost(table: &ReductionTable, class: u8, confidence: u16) -> Cost {
    cost_of(table.get(class).unwrap_or(0), confidence)
}

impl Pipeline<'_> {
    /// Runs the whole pipeline on one frame (see the module docs).
    ///
    /// Errors, before any output is written: a buffer of the wrong length (named), or a
    /// failed CRC re-check ([`PipelineError::Integrity`]). After the network runs, only a
    /// blob altered since validation can make a model or appearance error. Nothing panics.
    pub fn process(
        &mut self,
        frame: &FrameIn<'_>,
        scratch: &mut Scratch<'_>,
        out: &mut Outputs<'_>,
    ) -> Result<FrameReport, PipelineError> {
        self.process_observed(frame, scratch, out, &mut |_| {})
    }

    /// [`Pipeline::process`], calling `done(stage)` after each stage (a host times the
    /// stages with it; the core has no clock).
    pub fn process_observed(
        &mut self,
        frame: &FrameIn<'_>,
        scratch: &mut Scratch<'_>,
        out: &mut Outputs<'_>,
        done: &mut dyn FnMut(Stage),
    ) -> Result<FrameReport, PipelineError> {
        let z = self.sizes;
        let hw = z.pixels;
        check_len(BufferKind::Rgb, z.rgb, frame.rgb.len())?;
        check_len(BufferKind::Depth, hw, frame.depth.len())?;
        check_len(BufferKind::Classes, z.labels, out.labels.len())?;
        check_len(BufferKind::Confidence, z.labels, out.confidence.len())?;
        check_len(BufferKind::PixelCosts, hw, out.pixel_slope_cost.len())?;
        check_len(BufferKind::PixelCells, hw, out.pixel_cells.len())?;
        check_len(BufferKind::Cells, z.grids, out.grids.len())?;
        let arena = scratch_part(scratch.arena, z.arena)?;
        let rays = scratch_part(scratch.rays, z.rays)?;
        let moments = scratch_part(scratch.moments, z.moments)?;
        let points = scratch_part(scratch.points, z.points)?;
        let acc = scratch_part(scratch.cells, z.accumulators)?;
        let shares = scratch_part(scratch.shares, z.shares)?;

        let integrity_checked = self.until_check == 0;
        if integrity_checked {
            for (slot, view) in self.models().into_iter().flatten() {
                match view.verify_crc() {
                    Ok(()) => {}
                    Err(ModelError::Crc { stored, computed }) => {
                        return Err(PipelineError::Integrity {
                            slot,
                            stored,
                            computed,
                        })
                    }
                    Err(error) => return Err(PipelineError::Model { slot, error }),
                }
            }
            self.until_check = self.integrity_period.saturating_sub(1);
        } else {
            self.until_check -= 1;
        }
        done(Stage::Integrity);

        let rgb = Input::Rgb(frame.rgb);
        let net = |view: &ModelView<'_>, slot, arena: &mut [i8], labels, conf| {
            let arena = scratch_part(arena, view.arena_len())?;
            run(view, rgb, arena, labels, conf).map_err(model_err(slot))
        };
        match self.nets {
            Nets::Multitask {
                view,
                semantic_first,
            } => {
                net(
                    &view,
                    ModelSlot::Multitask,
                    arena,
                    out.labels,
                    out.confidence,
                )?;
                if !semantic_first {
                    // The engine writes heads in layer order; the outputs are semantic first.
                    let (a, b) = halves(out.labels, hw, BufferKind::Classes)?;
                    a.iter_mut().zip(b).for_each(|(x, y)| core::mem::swap(x, y));
                    let (a, b) = halves(out.confidence, hw, BufferKind::Confidence)?;
                    a.iter_mut().zip(b).for_each(|(x, y)| core::mem::swap(x, y));
                }
            }
            Nets::TwoNets {
                semantic,
                roughness,
            } => {
                let (ls, lr) = halves(out.labels, hw, BufferKind::Classes)?;
                let (cs, cr) = halves(out.confidence, hw, BufferKind::Confidence)?;
                net(&semantic, ModelSlot::Semantic, arena, ls, cs)?;
                net(&roughness, ModelSlot::Roughness, arena, lr, cr)?;
            }
        }
        done(Stage::Appearance);
        let (ls, lr) = halves(out.labels, hw, BufferKind::Classes)?;
        let (cs, cr) = halves(out.confidence, hw, BufferKind::Confidence)?;
        let (ls, lr, cs, cr) = (&*ls, &*lr, &*cs, &*cr);
        let semantic_pixels = check_head(ModelSlot::Semantic, ls, cs, &self.semantic)?;
        let roughness_pixels = check_head(ModelSlot::Roughness, lr, cr, &self.roughness)?;

        let g = &self.geometry;
        let valid_points = backproject(&g.camera, frame.depth, rays, points)?;
        done(Stage::Backproject);
        let w = g.camera.intrinsics.width as usize;
        let h = g.camera.intrinsics.height as usize;
        let costs = &mut *out.pixel_slope_cost;
        let sc = &g.slope_cost;
        let view = DepthView {
            depth_mm: frame.depth,
            fx_q16: g.camera.intrinsics.fx_q16,
        };
        let known_normals = for_each_normal(points, view, w, h, &g.normals, moments, |i, n| {
            let s = slope_of(&n);
            if let Some(c) = costs.get_mut(i) {
                *c = if s.is_known() {
                    slope_cost(s, sc)
                } else {
                    Cost::UNKNOWN
                };
            }
        })?;
        done(Stage::Normals);
        let points_in_grid = assign_cells(&g.grid, points, out.pixel_cells)?;
        done(Stage::Cells);

        let no_cells = Error::BufferLength {
            buffer: BufferKind::Cells,
            expected: z.grids,
            actual: 0,
        };
        // A validated grid has cells; the type says so to the compiler too.
        let cells_nz = core::num::NonZeroUsize::new(z.cells).ok_or(no_cells)?;
        let mut layers = out.grids.chunks_exact_mut(cells_nz.get());
        let (Some(g_sem), Some(g_rough), Some(g_app), Some(g_geo), Some(g_hyb)) = (
            layers.next(),
            layers.next(),
            layers.next(),
            layers.next(),
            layers.next(),
        ) else {
            return Err(no_cells.into());
        };
        let cells = &*out.pixel_cells;
        let (st, rt, aw) = (&self.semantic, &self.roughness, &self.appearance_weights);
        let sem = || ls.iter().zip(cs).map(|(&c, &q)| head_cost(st, c, q));
        let rough = || lr.iter().zip(cr).map(|(&c, &q)| head_cost(rt, c, q));
        // Both appearance costs are known for every pixel, so Strict never applies here.
        let app = sem()
            .zip(rough())
            .map(|(a, b)| fuse(a, b, aw, UnknownPolicy::Strict));
        let k_sem = aggregate_iter(&g.grid, cells, sem(), acc, g_sem)?;
        let k_rough = aggregate_iter(&g.grid, cells, rough(), acc, g_rough)?;
        aggregate_iter(&g.grid, cells, app, acc, g_app)?;
        let k_geo = aggregate(&g.grid, cells, out.pixel_slope_cost, acc, g_geo)?;
        done(Stage::Aggregate);
        fuse_maps(g_app, g_geo, &self.hybrid_weights, self.one_sided, g_hyb)?;
        if let Some(v) = self.class_veto {
            // Table 1 makes sand a cost, and a cost threshold cannot tell sand from
            // uncertain soil; the head's class and confidence can (README "Closed loop
            // (measured)"). The share is a mean whatever the grid's rule: it is a fraction of
            // the cell's pixels. c_sem, c_rough and c_G stay the sources' own maps.
            let mean = GridConfig {
                aggregation: Aggregation::Mean,
                ..g.grid
            };
            let hits = ls.iter().zip(cs).map(|(&l, &q)| v.hit(l, q));
            aggregate_iter(&mean, cells, hits, acc, shares)?;
            apply_veto(g_app, shares, v.veto())?;
            apply_veto(g_hyb, shares, v.veto())?;
        }
        if let Some(v) = self.semantic_veto {
            // After the class veto: both only raise a cell (max with a floor), so the order
            // does not change the bits.
            apply_veto(g_app, g_sem, v)?;
            apply_veto(g_hyb, g_sem, v)?;
        }
        // Counted after the veto: a lethal share makes an unknown fused cell known.
        let known = |grid: &[Cost]| grid.iter().filter(|c| c.is_known()).count();
        let known_cells = [k_sem, k_rough, known(g_app), k_geo, known(g_hyb)];
        done(Stage::Fuse);
        Ok(FrameReport {
            integrity_checked,
            valid_points,
            known_normals,
            points_in_grid,
            known_cells,
            semantic_pixels,
            roughness_pixels,
        })
    }
}
