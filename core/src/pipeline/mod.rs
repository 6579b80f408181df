//! The paper's whole architecture in one call: RGB + depth in, the robot-centric cost grids
//! of both halves and their fusion out.
//!
//! ```text
//! rgb  --int8 UNet(s)--> class, level, confidence (per pixel)
//!      --Tables 1-2----> c_sem, c_rough = 1 - r[class] x confidence      (per pixel, Q15)
//!      --w_S, w_R------> c_A = w_S c_sem + w_R c_rough                    (per pixel, Q15)
//! depth --backproject--> points --normals--> slope --Equation 1--> c_G   (per pixel, Q15)
//! points --grid--------> pixel -> cell table
//! every per-pixel cost --the same table, mean or max--> its grid
//! grids c_A, c_G --w_A, w_G, one-sided rule--> c_H                         (per cell, Q15)
//! class, confidence --class veto (optional)--> share --lethal--> c_A, c_H (per cell)
//! c_sem grid --semantic veto (optional)--> floor --> c_A, c_H             (per cell)
//! ```
//!
//! Configured once ([`PipelineConfig`] -> [`Pipeline::new`], which validates everything the
//! frame path relies on: the camera, grid, thresholds, tables and weights, and each model
//! blob's CRC, tables, arena plan, input and output shapes, heads and their tasks); then
//! [`Pipeline::process`] per frame on caller memory whose sizes [`Pipeline::sizes`] gives
//! before the first frame ([`Pipeline::memory`] in bytes). The call allocates nothing, has
//! no recursion, and every loop is bounded by the frame, grid or model size.
//!
//! Why c_A is formed per pixel and then projected: the paper combines the two appearance
//! maps in the image plane and projects the result (Section 2.2); with mean aggregation this
//! equals fusing the two projected grids up to rounding, with max aggregation it does not,
//! and the per-pixel form is the one the paper describes. The c_sem and c_rough grids are
//! projected too, so each layer can be inspected on the map.
//!
//! Which cells are known: appearance is known for every pixel the network saw, so an
//! appearance grid cell is known where any valid point lands; a geometry cell is known
//! where a point with a known normal lands. A cell seen by one side only follows
//! [`PipelineConfig::one_sided`] ([`UnknownPolicy`]): `Strict` (the default) leaves c_H
//! unknown there, `UseKnown` takes the known side's cost alone. Never 0 (free).
//!
//! The class veto ([`PipelineConfig::class_veto`], [`crate::class_veto`]; off by default,
//! which is the paper's map): cells where at least a share of the pixels are one semantic
//! class at a least confidence cost 1.0 in c_A and c_H; c_sem, c_rough and c_G are untouched.
//! The semantic veto ([`PipelineConfig::semantic_veto`], [`crate::source_veto`]; off by
//! default): cells whose c_sem reaches a threshold cost at least a floor in c_A and c_H.
//!
//! Weights integrity: every [`PipelineConfig::integrity_period`] frames (1 = every frame,
//! the first frame included) the CRC-32 of each model blob is recomputed before the network
//! runs; a mismatch is [`PipelineError::Integrity`] and no output is written.

mod config;
mod error;
mod memory;
mod process;

pub use crate::fusion::UnknownPolicy;
pub use config::{
    Models, Pipeline, PipelineConfig, APPEARANCE_WEIGHTS, HYBRID_WEIGHTS, INTEGRITY_PERIOD,
};
pub use error::{Mismatch, ModelSlot, PipelineError};
pub use memory::{MemoryPlan, Sizes};
pub use process::{FrameIn, FrameReport, GridLayer, Outputs, Scratch, Stage, GRID_LAYERS};
