//! Owns the buffers of the core's hybrid pipeline (sized once from the pipeline's stated
//! sizes, as a flight build sizes them statically) and times each stage of a frame.

use regolith_core::backproject::Point;
use regolith_core::cost::Cost;
use regolith_core::grid::CellAccumulator;
use regolith_core::normals::WindowMoments;
use regolith_core::pipeline::{
    FrameIn, FrameReport, GridLayer, MemoryPlan, Outputs, Pipeline, PipelineConfig, Scratch, Sizes,
    Stage,
};
use std::time::Instant;

/// The pipeline and every buffer of one frame.
pub struct HybridRun<'m> {
    /// The validated pipeline.
    pub pipeline: Pipeline<'m>,
    /// Its sizes.
    pub sizes: Sizes,
    /// Its memory plan.
    pub memory: MemoryPlan,
    arena: Vec<i8>,
    rays: Vec<[i64; 3]>,
    moments: Vec<WindowMoments>,
    /// Points in `base_link` of the last frame.
    pub points: Vec<Point>,
    cells: Vec<CellAccumulator>,
    shares: Vec<Cost>,
    /// Semantic class then roughness level per pixel.
    pub labels: Vec<u8>,
    /// Q15 confidences, same layout.
    pub confidence: Vec<u16>,
    /// Equation 1 cost per pixel.
    pub pixel_slope_cost: Vec<Cost>,
    /// Pixel-to-cell table.
    pub pixel_cells: Vec<u32>,
    /// The five grids in [`GridLayer`] order.
    pub grids: Vec<Cost>,
}

/// Wall-clock milliseconds of each stage of one frame, in [`Stage::ALL`] order, and the total.
#[derive(Debug, Clone, Default)]
pub struct StageMs {
    /// Per stage.
    pub stages: [f64; 7],
    /// Whole `process` call.
    pub total: f64,
}

impl<'m> HybridRun<'m> {
    /// Validates `config` and allocates every buffer at the stated size.
    pub fn new(config: &PipelineConfig<'m>) -> Result<Self, String> {
        let pipeline = Pipeline::new(config)
            .map_err(|e| format!("configuration rejected by the core: {e}"))?;
        let s = pipeline.sizes();
        let memory = s.memory().map_err(|e| e.to_string())?;
        Ok(HybridRun {
            pipeline,
            sizes: s,
            memory,
            arena: vec![0; s.arena],
            rays: vec![[0; 3]; s.rays],
            moments: vec![WindowMoments::ZERO; s.moments],
            points: vec![Point::INVALID; s.points],
            cells: vec![CellAccumulator::default(); s.accumulators],
            shares: vec![Cost::UNKNOWN; s.shares],
            labels: vec![0; s.labels],
            confidence: vec![0; s.labels],
            pixel_slope_cost: vec![Cost::UNKNOWN; s.pixel_layers],
            pixel_cells: vec![0; s.pixel_layers],
            grids: vec![Cost::UNKNOWN; s.grids],
        })
    }

    /// The pipeline and the caller-memory views of every buffer.
    fn parts(&mut self) -> (&mut Pipeline<'m>, Scratch<'_>, Outputs<'_>) {
        (
            &mut self.pipeline,
            Scratch {
                arena: &mut self.arena,
                rays: &mut self.rays,
                moments: &mut self.moments,
                points: &mut self.points,
                cells: &mut self.cells,
                shares: &mut self.shares,
            },
            Outputs {
                labels: &mut self.labels,
                confidence: &mut self.confidence,
                pixel_slope_cost: &mut self.pixel_slope_cost,
                pixel_cells: &mut self.pixel_cells,
                grids: &mut self.grids,
            },
        )
    }

    /// Runs one frame (RGB8 and depth in mm at working resolution), untimed: exactly one
    /// `Pipeline::process` call (what the instruction-count bench measures).
    pub fn process_untimed(&mut self, rgb: &[u8], depth: &[u16]) -> Result<FrameReport, String> {
        let (p, mut scratch, mut out) = self.parts();
        p.process(&FrameIn { rgb, depth }, &mut scratch, &mut out)
            .map_err(|e| format!("frame rejected by the core: {e}"))
    }

    /// Runs one frame (RGB8 and depth in mm at working resolution) and times its stages.
    pub fn process(&mut self, rgb: &[u8], depth: &[u16]) -> Result<(FrameReport, StageMs), String> {
        let mut times = StageMs::default();
        let t0 = Instant::now();
        let mut last = t0;
        let (p, mut scratch, mut out) = self.parts();
        let report = p
            .process_observed(
                &FrameIn { rgb, depth },
                &mut scratch,
                &mut out,
                &mut |stage| {
                    let now = Instant::now();
                    if let Some(i) = Stage::ALL.iter().position(|&s| s == stage) {
                        times.stages[i] = (now - last).as_secs_f64() * 1e3;
                    }
                    last = now;
                },
            )
            .map_err(|e| format!("frame rejected by the core: {e}"))?;
        times.total = t0.elapsed().as_secs_f64() * 1e3;
        Ok((report, times))
    }

    /// One grid layer of the last frame.
    pub fn grid(&self, layer: GridLayer) -> &[Cost] {
        let n = self.sizes.cells;
        &self.grids[layer.index() * n..(layer.index() + 1) * n]
    }

    /// Semantic classes, roughness levels, semantic and roughness confidences of the last frame.
    pub fn heads(&self) -> (&[u8], &[u8], &[u16], &[u16]) {
        let n = self.sizes.pixels;
        (
            &self.labels[..n],
            &self.labels[n..],
            &self.confidence[..n],
            &self.confidence[n..],
        )
    }
}
