//! Why the pipeline could not be built or could not process a frame.

use crate::appearance_cost::AppearanceError;
use crate::error::Error;
use crate::model::{HeadTask, ModelError};

/// Which model a fault concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ModelSlot {
    /// The multitask model.
    Multitask,
    /// The semantic model (or the multitask model's semantic head).
    Semantic,
    /// The roughness model (or the multitask model's roughness head).
    Roughness,
}

impl ModelSlot {
    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            ModelSlot::Multitask => "multitask model",
            ModelSlot::Semantic => "semantic model",
            ModelSlot::Roughness => "roughness model",
        }
    }
}

/// How a valid model blob does not fit the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Mismatch {
    /// The model does not take u8 RGB input.
    InputMode {
        /// Its input mode.
        mode: u16,
    },
    /// The input tensor is not the camera's height x width x 3.
    Input {
        /// Input height.
        height: u32,
        /// Input width.
        width: u32,
        /// Input channels.
        channels: u32,
        /// The camera's width and height.
        camera: (u32, u32),
    },
    /// The output is not the camera's height x width.
    Output {
        /// Output height.
        height: u32,
        /// Output width.
        width: u32,
        /// The camera's width and height.
        camera: (u32, u32),
    },
    /// Wrong number of heads (multitask: one semantic and one roughness; single: one).
    Heads {
        /// Heads found.
        count: u16,
    },
    /// A single-task model's head states the other task.
    Task {
        /// The task stated.
        found: HeadTask,
    },
    /// The reduction table's classes differ from the head's.
    Classes {
        /// Classes in the table.
        table: u16,
        /// Classes of the head.
        head: u16,
    },
}

/// The pipeline's error: configuration and buffers, model validation, model fit, the
/// per-frame integrity check and the network's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PipelineError {
    /// A configuration value or a buffer length is wrong.
    Core(Error),
    /// A model blob failed validation at construction, or a run failed.
    Model {
        /// Which model.
        slot: ModelSlot,
        /// What is wrong.
        error: ModelError,
    },
    /// A valid blob does not fit the camera, the tables or the slot.
    Mismatch {
        /// Which model.
        slot: ModelSlot,
        /// What does not fit.
        what: Mismatch,
    },
    /// The per-frame CRC re-check failed: the weights changed since construction.
    Integrity {
        /// Which model.
        slot: ModelSlot,
        /// CRC stored in the blob header.
        stored: u32,
        /// CRC of the bytes now.
        computed: u32,
    },
    /// A network output is outside its table (only a blob altered after validation does
    /// this).
    Appearance {
        /// Which head.
        slot: ModelSlot,
        /// What was found.
        error: AppearanceError,
    },
}

impl From<Error> for PipelineError {
    fn from(e: Error) -> Self {
        PipelineError::Core(e)
    }
}

impl core::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Mismatch::InputMode { mode } => {
                write!(f, "takes input mode {mode}, the pipeline gives u8 RGB (mode 1)")
            }
            Mismatch::Input {
                height,
                width,
                channels,
                camera,
            } => write!(
                f,
                "takes {width}x{height}x{channels} input, the camera gives {}x{}x3",
                camera.0, camera.1
            ),
            Mismatch::Output {
                height,
                width,
                camera,
            } => write!(
                f,
                "writes a {width}x{height} class map, the camera is {}x{}",
                camera.0, camera.1
            ),
            Mismatch::Heads { count } => write!(
                f,
                "has {count} heads (a multitask model needs one semantic and one roughness head, a single-task model one head)"
            ),
            Mismatch::Task { found } => write!(f, "has a {} head", found.name()),
            Mismatch::Classes { table, head } => write!(
                f,
                "head has {head} classes, its reduction table {table}"
            ),
        }
    }
}

impl core::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PipelineError::Core(e) => write!(f, "{e}"),
            PipelineError::Model { slot, error } => write!(f, "{}: {error}", slot.name()),
            PipelineError::Mismatch { slot, what } => write!(f, "{} {what}", slot.name()),
            PipelineError::Integrity {
                slot,
                stored,
                computed,
            } => write!(
                f,
                "{}: weights integrity check failed, CRC-32 {computed:#010x} but the blob states {stored:#010x}",
                slot.name()
            ),
            PipelineError::Appearance { slot, error } => write!(f, "{}: {error}", slot.name()),
        }
    }
}
