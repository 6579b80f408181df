//! One paired RGB-D frame (from a bag or a live ROS 2 graph) through the hybrid pipeline:
//! brought to working resolution as `regolith run` does (integer downscale towards 256 px
//! wide, core kernels), with the embedded models and the given [`PipelineSettings`] (the
//! defaults, or a `--params` file's), giving the five grids as Q15 layers. The pipeline is
//! rebuilt only when the camera changes.

use regolith_bag::{FrameLayers, GridShape, Layer, Overlay, PairedFrame};
use regolith_core::downscale::DepthRule;
use regolith_core::pipeline::{GridLayer, Models};
use regolith_eval::Task;
use regolith_runner::frame_input::{auto_factor, downscale, Frame};
use regolith_runner::hybrid_report::overlay;
use regolith_runner::hybrid_run::HybridRun;
use regolith_runner::pipeline_settings::PipelineSettings;

/// The embedded (shipped) appearance models of the default 256x256 working size.
pub fn embedded_models() -> Result<Models<'static>, String> {
    models_of(regolith_models::DEFAULT)
}

/// One shipped set as the pipeline's models: one multitask net or a semantic and a
/// roughness net.
pub fn models_of(set: &'static [regolith_models::ShippedModel]) -> Result<Models<'static>, String> {
    let blobs: Vec<&'static [u8]> = set.iter().map(|m| m.blob).collect();
    match blobs.as_slice() {
        [m] => Ok(Models::Multitask(m)),
        [s, r] => Ok(Models::TwoNets {
            semantic: s,
            roughness: r,
        }),
        _ => Err("no embedded model".to_string()),
    }
}

/// The pipeline, built on the first frame and whenever the camera changes.
pub struct PairedFrameRun {
    settings: PipelineSettings,
    models: Models<'static>,
    hybrid: Option<HybridRun<'static>>,
}

impl PairedFrameRun {
    /// With the embedded models and `settings`.
    pub fn new(settings: PipelineSettings) -> Result<Self, String> {
        let models = embedded_models()?;
        Ok(PairedFrameRun {
            settings,
            models,
            hybrid: None,
        })
    }

    /// The five grids of `f` and, with `overlays`, the semantic and roughness overlays.
    pub fn run(&mut self, f: &PairedFrame, overlays: bool) -> Result<FrameLayers, String> {
        let camera = f
            .camera
            .to_core()
            .map_err(|e| format!("camera rejected: {e}"))?;
        let full = Frame {
            width: f.camera.width,
            height: f.camera.height,
            rgb: f.rgb.clone(),
            depth: f.depth_mm.clone(),
            camera,
            truth: None,
            source: format!("frame {}", f.index),
        };
        let k = auto_factor(full.width, full.height);
        let frame = downscale(full, k, &DepthRule::DEFAULT)?;
        if self
            .hybrid
            .as_ref()
            .is_none_or(|h| h.pipeline.geometry().camera != frame.camera)
        {
            let config = self.settings.config(frame.camera, self.models);
            self.hybrid = Some(HybridRun::new(&config)?);
        }
        let Some(run) = self.hybrid.as_mut() else {
            return Err("no pipeline".to_string());
        };
        run.process(&frame.rgb, &frame.depth)?;
        let grid = self.settings.grid;
        let shape = GridShape {
            cells_x: u32::from(grid.cells_x),
            cells_y: u32::from(grid.cells_y),
            resolution_m: f64::from(grid.resolution_mm) / 1000.0,
        };
        let layers: Vec<(Layer, Vec<u16>)> = [
            (Layer::Hybrid, GridLayer::Hybrid),
            (Layer::Semantic, GridLayer::Semantic),
            (Layer::Roughness, GridLayer::Roughness),
            (Layer::Appearance, GridLayer::Appearance),
            (Layer::Geometry, GridLayer::Geometry),
        ]
        .into_iter()
        .map(|(l, g)| (l, run.grid(g).iter().map(|c| c.0).collect()))
        .collect();
        let overlays = if overlays {
            let (classes, levels, _, _) = run.heads();
            [
                ("semantic_overlay", Task::Semantic, classes),
                ("roughness_overlay", Task::Roughness, levels),
            ]
            .into_iter()
            .map(|(name, task, labels)| {
                let img = overlay(task, &frame.rgb, labels, frame.width, frame.height);
                Overlay {
                    name: name.to_string(),
                    width: img.width as u32,
                    height: img.height as u32,
                    rgb: img.data,
                }
            })
            .collect()
        } else {
            Vec::new()
        };
        Ok(FrameLayers {
            grid: shape,
            layers,
            overlays,
            world: None,
        })
    }
}
