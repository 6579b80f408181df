//! The hybrid pipeline's settings apart from the camera and the models (normals, Equation 1
//! thresholds, grid, Tables 1-2, weights, one-sided rule, CRC period, class and semantic vetoes), held in the core's own
//! validated types, so `regolith run` flags, a `--params` file and the bag / ros commands
//! configure the pipeline the same way.

use regolith_core::appearance_cost::ReductionTable;
use regolith_core::camera::Camera;
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::fusion::{UnknownPolicy, Weights};
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::GridConfig;
use regolith_core::normals::NormalConfig;
use regolith_core::pipeline::{self, Models, PipelineConfig};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_core::source_veto::Veto;

/// Everything in a [`PipelineConfig`] but the camera and the models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PipelineSettings {
    pub normals: NormalConfig,
    pub slope_cost: SlopeCostParams,
    pub grid: GridConfig,
    /// Table 1 (soil, bedrock, sand, big rock).
    pub semantic: ReductionTable,
    /// Table 2 (LV0..LV3).
    pub roughness: ReductionTable,
    /// `(w_S, w_R)`.
    pub appearance_weights: Weights,
    /// `(w_A, w_G)`.
    pub hybrid_weights: Weights,
    pub one_sided: UnknownPolicy,
    pub integrity_period: u32,
    /// The core's class veto on c_A and c_H ([`regolith_core::class_veto`]); `None` gives
    /// the paper's map.
    pub class_veto: Option<ClassVeto>,
    /// The core's semantic veto on c_A and c_H ([`regolith_core::source_veto`], from the
    /// c_sem grid); `None` gives the paper's map.
    pub semantic_veto: Option<Veto>,
}

/// The host's default class veto: sand at confidence 0.8 (Q15 26214) in half a cell's pixels
/// (Q15 16384), the default the 50-scene closed-loop measurement chose (README "Closed loop
/// (measured)"). The core's own default ([`PipelineConfig::new`]) is none.
pub const DEFAULT_CLASS_VETO: Option<ClassVeto> = ClassVeto::new(2, 26214, Cost(16384));

/// The host's default semantic veto: c_sem at or above 0.9 (Q15 29491) is lethal. c_sem is
/// 1.0 where the head says big rock (Table 1's reduction 0), so a rock stays forbidden where
/// the weighted sum with a low c_G would price it under the planner's lethal 0.9; the default
/// the closed-loop measurement chose (README "Closed loop (measured)": seed 7 hybrid 85 % / 9
/// entries without it, 91 % / 4 with it). The core's own default is none.
pub const DEFAULT_SEMANTIC_VETO: Option<Veto> = Veto::lethal(Cost(29491));

impl PipelineSettings {
    /// The core's defaults, the same as [`PipelineConfig::new`] gives, except the vetoes:
    /// [`DEFAULT_CLASS_VETO`] (sand:0.8:0.5) and [`DEFAULT_SEMANTIC_VETO`] (0.9, lethal), the
    /// measured defaults (`None` for both is the paper's map).
    pub const DEFAULT: PipelineSettings = PipelineSettings {
        normals: NormalConfig::DEFAULT,
        slope_cost: SlopeCostParams::DEFAULT,
        grid: GridConfig::DEFAULT,
        semantic: ReductionTable::SEMANTIC,
        roughness: ReductionTable::ROUGHNESS,
        appearance_weights: pipeline::APPEARANCE_WEIGHTS,
        hybrid_weights: pipeline::HYBRID_WEIGHTS,
        one_sided: UnknownPolicy::Strict,
        integrity_period: pipeline::INTEGRITY_PERIOD,
        class_veto: DEFAULT_CLASS_VETO,
        semantic_veto: DEFAULT_SEMANTIC_VETO,
    };

    /// The pipeline configuration for a frame's `camera` and the `models`.
    pub fn config<'m>(&self, camera: Camera, models: Models<'m>) -> PipelineConfig<'m> {
        let mut c = PipelineConfig::new(
            GeometryConfig {
                camera,
                normals: self.normals,
                slope_cost: self.slope_cost,
                grid: self.grid,
            },
            models,
        );
        c.semantic = self.semantic;
        c.roughness = self.roughness;
        c.appearance_weights = self.appearance_weights;
        c.hybrid_weights = self.hybrid_weights;
        c.one_sided = self.one_sided;
        c.integrity_period = self.integrity_period;
        c.class_veto = self.class_veto;
        c.semantic_veto = self.semantic_veto;
        c
    }
}

impl Default for PipelineSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
