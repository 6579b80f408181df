//! Flight models: the versioned blob holding a quantized network's graph, quantization
//! parameters and arena plan ([`blob`]), and the engine that runs it in a caller-provided
//! arena ([`engine`]).
//!
//! The blob is viewed zero-copy from `&[u8]` (from `include_bytes!` or a flash address)
//! through [`ModelView::new_checked`], which validates everything the engine relies on;
//! the engine then needs no memory beyond the caller's arena and a small bounded stack.

pub mod blob;
pub mod engine;
pub mod heads;
pub mod layout;
mod ops;

pub use blob::{LayerFault, LayerInfo, ModelError, ModelView, Op, TensorFault, TensorInfo};
pub use engine::{run, Input};
pub use heads::{HeadFault, HeadInfo, HeadTask, MAX_HEADS};
