//! What the pipeline is configured with, and its validation at construction.

use super::error::{Mismatch, ModelSlot, PipelineError};
use super::memory::Sizes;
use crate::appearance_cost::ReductionTable;
use crate::class_veto::ClassVeto;
use crate::error::{Bound, ConfigError, Error};
use crate::fusion::{UnknownPolicy, Weights};
use crate::geometry::GeometryConfig;
use crate::model::blob::INPUT_RGB_U8;
use crate::model::{HeadTask, ModelView};
use crate::source_veto::Veto;

/// Default `(w_S, w_R)` of `c_A = w_S c_sem + w_R c_rough`, Q15: 0.7 / 0.3. The paper gives
/// roughness the lower weight without numbers (the authors' code has 0.5 / 0.5); the shipped
/// roughness head is the weaker one (its cost error against the ground truth is about twice
/// the semantic head's on the validation split), while roughness still carries the texture
/// hazards semantics misses, so it keeps a 30 % say. The README ("Hybrid map") gives the
/// measured errors per weight.
pub const APPEARANCE_WEIGHTS: Weights = Weights::from_q15(22938);

/// Default `(w_A, w_G)` of `c_H = w_A c_A + w_G c_G`, Q15: 0.5 / 0.5 as the authors' code.
pub const HYBRID_WEIGHTS: Weights = Weights::EQUAL;

/// Default CRC re-check period in frames: every frame (its cost is stated in the README).
pub const INTEGRITY_PERIOD: u32 = 1;

/// The appearance networks: one multitask model with a semantic and a roughness head, or
/// two single-task models. Each is a model blob (`regolith-quant` output) in memory or flash.
#[derive(Debug, Clone, Copy)]
pub enum Models<'m> {
    /// One blob with two heads, one semantic and one roughness (either order).
    Multitask(&'m [u8]),
    /// Two single-head blobs; a head whose task is unspecified takes the slot it is given.
    TwoNets {
        /// The semantic model (soil, bedrock, sand, big rock).
        semantic: &'m [u8],
        /// The roughness model (LV0..LV3).
        roughness: &'m [u8],
    },
}

/// Everything the hybrid pipeline needs before the first frame.
#[derive(Debug, Clone, Copy)]
pub struct PipelineConfig<'m> {
    /// Camera (working resolution = the networks' input size), normals, Equation 1
    /// thresholds, grid and aggregation.
    pub geometry: GeometryConfig,
    /// Table 1: cost reduction per semantic class.
    pub semantic: ReductionTable,
    /// Table 2: cost reduction per roughness level.
    pub roughness: ReductionTable,
    /// `(w_S, w_R)`.
    pub appearance_weights: Weights,
    /// `(w_A, w_G)`.
    pub hybrid_weights: Weights,
    /// c_H of a cell only one side has seen.
    pub one_sided: UnknownPolicy,
    /// The networks.
    pub models: Models<'m>,
    /// Re-check the blobs' CRC every this many frames, `1..`.
    pub integrity_period: u32,
    /// Forbid cells of the appearance and hybrid maps by the semantic head's class and
    /// confidence ([`crate::class_veto`]); `None` (the default) is the paper's map.
    pub class_veto: Option<ClassVeto>,
    /// Forbid (or price up) cells of the appearance and hybrid maps where the semantic
    /// grid c_sem alone reaches a cost ([`crate::source_veto`]: c_sem at or above the
    /// threshold lifts c_A and c_H to the floor); `None` (the default) is the paper's map.
    /// At 0.9, lethal, it keeps the cells the head calls big rock (Table 1's reduction 0,
    /// so c_sem 1.0) forbidden, which the weighted sum with a low c_G would dilute.
    pub semantic_veto: Option<Veto>,
}

impl<'m> PipelineConfig<'m> {
    /// The paper's defaults (Tables 1-2, the weights above, strict one-sided rule, CRC every
    /// frame, no class or semantic veto) around a geometry configuration and the models.
    pub fn new(geometry: GeometryConfig, models: Models<'m>) -> Self {
        PipelineConfig {
            geometry,
            semantic: ReductionTable::SEMANTIC,
            roughness: ReductionTable::ROUGHNESS,
            appearance_weights: APPEARANCE_WEIGHTS,
            hybrid_weights: HYBRID_WEIGHTS,
            one_sided: UnknownPolicy::Strict,
            models,
            integrity_period: INTEGRITY_PERIOD,
            class_veto: None,
            semantic_veto: None,
        }
    }
}

/// The networks as validated views.
#[derive(Debug, Clone, Copy)]
pub(super) enum Nets<'m> {
    /// One model; `semantic_first` says which half of its outputs is the semantic head's.
    Multitask {
        view: ModelView<'m>,
        semantic_first: bool,
    },
    TwoNets {
        semantic: ModelView<'m>,
        roughness: ModelView<'m>,
    },
}

/// A validated, ready pipeline. Holds views of the model blobs (no copy) and the frame
/// counter of the integrity check.
#[derive(Debug, Clone)]
pub struct Pipeline<'m> {
    pub(super) geometry: GeometryConfig,
    pub(super) semantic: ReductionTable,
    pub(super) roughness: ReductionTable,
    pub(super) appearance_weights: Weights,
    pub(super) hybrid_weights: Weights,
    pub(super) one_sided: UnknownPolicy,
    pub(super) nets: Nets<'m>,
    pub(super) integrity_period: u32,
    pub(super) class_veto: Option<ClassVeto>,
    pub(super) semantic_veto: Option<Veto>,
    /// Frames until the next CRC check (0: check on the next frame).
    pub(super) until_check: u32,
    pub(super) sizes: Sizes,
}

impl<'m> Pipeline<'m> {
    /// Validates `config` and the model blobs (one CRC pass over each) and states every
    /// buffer size. Errors name what is wrong; nothing here runs per frame.
    pub fn new(config: &PipelineConfig<'m>) -> Result<Self, PipelineError> {
        config.geometry.validate()?;
        if config.integrity_period == 0 {
            let b = Bound::new("integrity period (frames)", 0.0, 1.0, u32::MAX as f64);
            return Err(Error::Config(ConfigError::Integrity(b)).into());
        }
        if let Some(v) = config.class_veto {
            let classes = config.semantic.classes();
            if v.class() as usize >= classes {
                let e = ConfigError::ClassVeto {
                    class: v.class(),
                    classes: classes as u16,
                };
                return Err(Error::Config(e).into());
            }
        }
        let w = config.geometry.camera.intrinsics.width;
        let h = config.geometry.camera.intrinsics.height;
        let nets = match config.models {
            Models::Multitask(bytes) => {
                let view = load(ModelSlot::Multitask, bytes, w, h)?;
                let tasks = [view.head(0), view.head(1)];
                let (sem, rough) = match (view.head_count(), tasks) {
                    (2, [Some(a), Some(b)])
                        if a.task == HeadTask::Semantic && b.task == HeadTask::Roughness =>
                    {
                        (a, b)
                    }
                    (2, [Some(a), Some(b)])
                        if a.task == HeadTask::Roughness && b.task == HeadTask::Semantic =>
                    {
                        (b, a)
                    }
                    (n, _) => {
                        return Err(PipelineError::Mismatch {
                            slot: ModelSlot::Multitask,
                            what: Mismatch::Heads { count: n as u16 },
                        })
                    }
                };
                check_table(ModelSlot::Semantic, &config.semantic, sem.classes)?;
                check_table(ModelSlot::Roughness, &config.roughness, rough.classes)?;
                Nets::Multitask {
                    view,
                    semantic_first: tasks[0].map(|t| t.task) == Some(HeadTask::Semantic),
                }
            }
            Models::TwoNets {
                semantic,
                roughness,
            } => {
                let s = load(ModelSlot::Semantic, semantic, w, h)?;
                let r = load(ModelSlot::Roughness, roughness, w, h)?;
                single_head(
                    ModelSlot::Semantic,
                    &s,
                    HeadTask::Semantic,
                    &config.semantic,
                )?;
                single_head(
                    ModelSlot::Roughness,
                    &r,
                    HeadTask::Roughness,
                    &config.roughness,
                )?;
                Nets::TwoNets {
                    semantic: s,
                    roughness: r,
                }
            }
        };
        let arena = match nets {
            Nets::Multitask { view, .. } => view.arena_len(),
            // The two networks run one after the other in the same arena.
            Nets::TwoNets {
                semantic,
                roughness,
            } => semantic.arena_len().max(roughness.arena_len()),
        };
        let sizes = Sizes::of(&config.geometry, arena)?;
        Ok(Pipeline {
            geometry: config.geometry,
            semantic: config.semantic,
            roughness: config.roughness,
            appearance_weights: config.appearance_weights,
            hybrid_weights: config.hybrid_weights,
            one_sided: config.one_sided,
            nets,
            integrity_period: config.integrity_period,
            class_veto: config.class_veto,
            semantic_veto: config.semantic_veto,
            until_check: 0,
            sizes,
        })
    }

    /// Element counts of every buffer [`Pipeline::process`] takes.
    pub fn sizes(&self) -> Sizes {
        self.sizes
    }

    /// The class veto, if any.
    pub fn class_veto(&self) -> Option<ClassVeto> {
        self.class_veto
    }

    /// The semantic veto, if any.
    pub fn semantic_veto(&self) -> Option<Veto> {
        self.semantic_veto
    }

    /// The geometry configuration (camera, grid, ...).
    pub fn geometry(&self) -> &GeometryConfig {
        &self.geometry
    }

    /// Model blobs the pipeline runs (one or two) and their slots.
    pub fn models(&self) -> [Option<(ModelSlot, ModelView<'m>)>; 2] {
        match self.nets {
            Nets::Multitask { view, .. } => [Some((ModelSlot::Multitask, view)), None],
            Nets::TwoNets {
                semantic,
                roughness,
            } => [
                Some((ModelSlot::Semantic, semantic)),
                Some((ModelSlot::Roughness, roughness)),
            ],
        }
    }
}

/// Validates one blob and checks it takes RGB at the camera's size and writes a class map
/// of the same size.
fn load<'m>(
    slot: ModelSlot,
    bytes: &'m [u8],
    w: u16,
    h: u16,
) -> Result<ModelView<'m>, PipelineError> {
    let view =
        ModelView::new_checked(bytes).map_err(|error| PipelineError::Model { slot, error })?;
    let mismatch = |what| PipelineError::Mismatch { slot, what };
    if view.input_mode() != INPUT_RGB_U8 {
        return Err(mismatch(Mismatch::InputMode {
            mode: view.input_mode(),
        }));
    }
    let shape = |t: u16| view.tensor(t).map(|t| t.shape());
    let (input, output) = match (shape(view.input()), shape(view.output())) {
        (Some(i), Some(o)) => (i, o),
        _ => {
            let error = crate::model::ModelError::InputOutput;
            return Err(PipelineError::Model { slot, error });
        }
    };
    let want = (h as usize, w as usize);
    if (input.height, input.width, input.channels) != (want.0, want.1, 3) {
        return Err(mismatch(Mismatch::Input {
            height: input.height as u32,
            width: input.width as u32,
            channels: input.channels as u32,
            camera: (w as u32, h as u32),
        }));
    }
    if (output.height, output.width) != want {
        return Err(mismatch(Mismatch::Output {
            height: output.height as u32,
            width: output.width as u32,
            camera: (w as u32, h as u32),
        }));
    }
    Ok(view)
}

fn single_head(
    slot: ModelSlot,
    view: &ModelView<'_>,
    task: HeadTask,
    table: &ReductionTable,
) -> Result<(), PipelineError> {
    match (view.head_count(), view.head(0)) {
        (1, Some(head)) if head.task == task || head.task == HeadTask::Unspecified => {
            check_table(slot, table, head.classes)
        }
        (1, Some(head)) => Err(PipelineError::Mismatch {
            slot,
            what: Mismatch::Task { found: head.task },
        }),
        (n, _) => Err(PipelineError::Mismatch {
            slot,
            what: Mismatch::Heads { count: n as u16 },
        }),
    }
}

fn check_table(
    slot: ModelSlot,
    table: &ReductionTable,
    classes: usize,
) -> Result<(), PipelineError> {
    if table.classes() == classes {
        Ok(())
    } else {
        Err(PipelineError::Mismatch {
            slot,
            what: Mismatch::Classes {
                table: table.classes() as u16,
                head: classes as u16,
            },
        })
    }
}
