//! Status codes, the error detail the caller may ask for, and their static messages.

use core::fmt::Write;
use regolith_core::error::{BufferKind, Error};
use regolith_core::pipeline::{ModelSlot, PipelineError};

/// What a call did: `REGOLITH_STATUS_OK` or why not. One code per family of the core's
/// `PipelineError`, plus the pointer-boundary refusals of this interface.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegolithStatus {
    /// Success.
    Ok = 0,
    /// A required pointer is null (`RegolithErrorDetail::buffer` names it).
    NullPointer = 1,
    /// A pointer is not aligned for its element type (`buffer` names it).
    Misaligned = 2,
    /// Two buffers share memory, or a buffer overlaps a model blob or the pipeline storage
    /// (`buffer` names one of them).
    Overlap = 3,
    /// The `RegolithPipeline` was not initialised by `regolith_pipeline_init` (or was
    /// released).
    NotInitialised = 4,
    /// A field of `RegolithConfig` has no meaning: an enum value outside its constants, or a
    /// class count above `REGOLITH_MAX_CLASSES`.
    ConfigField = 5,
    /// A configuration value is out of its documented range (camera, grid, thresholds,
    /// weights, normal window, integrity period).
    Config = 6,
    /// A buffer has the wrong length (`buffer`, `expected`, `actual`, in elements; scratch in
    /// bytes), or extends past the end of the address space.
    BufferLength = 7,
    /// A model blob failed validation at construction, or the network failed on a frame.
    Model = 8,
    /// A valid model blob does not fit the camera, the tables or its slot.
    Mismatch = 9,
    /// The per-frame CRC re-check failed: the weights changed since construction
    /// (`stored_crc`, `computed_crc`). No output was written.
    Integrity = 10,
    /// A network output is outside its reduction table (only a blob altered after
    /// validation does this).
    Appearance = 11,
}

/// Which buffer or argument a status concerns.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegolithBufferKind {
    /// None, or not a buffer.
    None = 0,
    /// `RegolithFrame::rgb`.
    Rgb = 1,
    /// `RegolithFrame::depth`.
    Depth = 2,
    /// `RegolithBuffers::scratch`.
    Scratch = 3,
    /// `RegolithBuffers::labels`.
    Labels = 4,
    /// `RegolithBuffers::confidence`.
    Confidence = 5,
    /// `RegolithBuffers::pixel_slope_cost`.
    PixelSlopeCost = 6,
    /// `RegolithBuffers::pixel_cells`.
    PixelCells = 7,
    /// `RegolithBuffers::grids`.
    Grids = 8,
    /// The config argument.
    Config = 9,
    /// The pipeline storage argument.
    Pipeline = 10,
    /// The frame argument.
    Frame = 11,
    /// The buffers argument.
    Buffers = 12,
    /// The report or sizes output argument.
    Output = 13,
    /// A model blob (`RegolithErrorDetail::model` says which).
    Model = 14,
    /// A buffer internal to the core (never expected through this interface).
    Other = 15,
}

/// Which model a status concerns.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegolithModelSlot {
    /// None.
    None = 0,
    /// The multitask model.
    Multitask = 1,
    /// The semantic model or head.
    Semantic = 2,
    /// The roughness model or head.
    Roughness = 3,
}

/// Bytes of `RegolithErrorDetail::message`, the terminating NUL included.
pub const REGOLITH_MESSAGE_LEN: usize = 192;

/// Everything known about a failed call. Optional: pass NULL where a function takes one
/// and only the status is wanted.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RegolithErrorDetail {
    /// The status the call returned.
    pub status: RegolithStatus,
    /// The buffer or argument concerned, if any.
    pub buffer: RegolithBufferKind,
    /// The model concerned, if any.
    pub model: RegolithModelSlot,
    /// `REGOLITH_STATUS_BUFFER_LENGTH`: the length required (elements; scratch bytes).
    pub expected: usize,
    /// `REGOLITH_STATUS_BUFFER_LENGTH`: the length given.
    pub actual: usize,
    /// `REGOLITH_STATUS_INTEGRITY`: the CRC-32 the blob states.
    pub stored_crc: u32,
    /// `REGOLITH_STATUS_INTEGRITY`: the CRC-32 of the blob's bytes now.
    pub computed_crc: u32,
    /// The message in words (the core's own for core errors), NUL-terminated, truncated to
    /// fit.
    pub message: [core::ffi::c_char; REGOLITH_MESSAGE_LEN],
}

impl RegolithErrorDetail {
    pub(crate) const OK: RegolithErrorDetail = RegolithErrorDetail {
        status: RegolithStatus::Ok,
        buffer: RegolithBufferKind::None,
        model: RegolithModelSlot::None,
        expected: 0,
        actual: 0,
        stored_crc: 0,
        computed_crc: 0,
        message: [0; REGOLITH_MESSAGE_LEN],
    };
}

/// A status with its detail, as the internal functions return it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fault {
    pub status: RegolithStatus,
    pub buffer: RegolithBufferKind,
    pub core: Option<PipelineError>,
    pub text: &'static str,
}

impl Fault {
    /// A refusal at the boundary, with its message.
    pub(crate) const fn at(
        status: RegolithStatus,
        buffer: RegolithBufferKind,
        text: &'static str,
    ) -> Fault {
        Fault {
            status,
            buffer,
            core: None,
            text,
        }
    }

    /// The scratch block is shorter than the layout needs.
    pub(crate) fn scratch(expected: usize, actual: usize) -> Fault {
        Fault::from(PipelineError::Core(Error::BufferLength {
            buffer: BufferKind::Scratch,
            expected,
            actual,
        }))
    }

    /// The detail the caller sees.
    pub(crate) fn detail(&self) -> RegolithErrorDetail {
        let mut d = RegolithErrorDetail::OK;
        d.status = self.status;
        d.buffer = self.buffer;
        let mut text = Text {
            buf: &mut d.message,
            len: 0,
        };
        match self.core {
            Some(e) => {
                // Truncation is the only failure, and a truncated message is still useful.
                let _ = write!(text, "{e}");
                match e {
                    PipelineError::Core(Error::BufferLength {
                        expected, actual, ..
                    }) => {
                        d.expected = expected;
                        d.actual = actual;
                    }
                    PipelineError::Model { slot, .. }
                    | PipelineError::Mismatch { slot, .. }
                    | PipelineError::Appearance { slot, .. } => d.model = slot_of(slot),
                    PipelineError::Integrity {
                        slot,
                        stored,
                        computed,
                    } => {
                        d.model = slot_of(slot);
                        d.stored_crc = stored;
                        d.computed_crc = computed;
                    }
                    PipelineError::Core(Error::Config(_)) => {}
                }
            }
            None => {
                let _ = text.write_str(self.text);
            }
        }
        d
    }
}

impl From<PipelineError> for Fault {
    fn from(e: PipelineError) -> Fault {
        let (status, buffer) = match e {
            PipelineError::Core(Error::Config(_)) => {
                (RegolithStatus::Config, RegolithBufferKind::None)
            }
            PipelineError::Core(Error::BufferLength { buffer, .. }) => {
                (RegolithStatus::BufferLength, buffer_of(buffer))
            }
            PipelineError::Model { .. } => (RegolithStatus::Model, RegolithBufferKind::Model),
            PipelineError::Mismatch { .. } => (RegolithStatus::Mismatch, RegolithBufferKind::Model),
            PipelineError::Integrity { .. } => {
                (RegolithStatus::Integrity, RegolithBufferKind::Model)
            }
            PipelineError::Appearance { .. } => {
                (RegolithStatus::Appearance, RegolithBufferKind::Model)
            }
        };
        Fault {
            status,
            buffer,
            core: Some(e),
            text: "",
        }
    }
}

fn slot_of(s: ModelSlot) -> RegolithModelSlot {
    match s {
        ModelSlot::Multitask => RegolithModelSlot::Multitask,
        ModelSlot::Semantic => RegolithModelSlot::Semantic,
        ModelSlot::Roughness => RegolithModelSlot::Roughness,
    }
}

fn buffer_of(b: BufferKind) -> RegolithBufferKind {
    match b {
        BufferKind::Rgb => RegolithBufferKind::Rgb,
        BufferKind::Depth => RegolithBufferKind::Depth,
        BufferKind::Scratch => RegolithBufferKind::Scratch,
        BufferKind::Classes => RegolithBufferKind::Labels,
        BufferKind::Confidence => RegolithBufferKind::Confidence,
        BufferKind::PixelCosts => RegolithBufferKind::PixelSlopeCost,
        BufferKind::PixelCells => RegolithBufferKind::PixelCells,
        BufferKind::Cells => RegolithBufferKind::Grids,
        _ => RegolithBufferKind::Other,
    }
}

/// A NUL-terminated text sink over a fixed buffer; keeps the last byte for the NUL.
struct Text<'a> {
    buf: &'a mut [core::ffi::c_char; REGOLITH_MESSAGE_LEN],
    len: usize,
}

impl Write for Text<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for &b in s.as_bytes() {
            match self.buf.get_mut(self.len) {
                Some(slot) if self.len + 1 < REGOLITH_MESSAGE_LEN => {
                    *slot = b as core::ffi::c_char;
                    self.len += 1;
                }
                _ => return Err(core::fmt::Error),
            }
        }
        Ok(())
    }
}

/// Writes `fault`'s detail to `detail` if given, and returns its status.
///
/// # Safety
/// `detail` is null or valid for writing one `RegolithErrorDetail`.
pub(crate) unsafe fn report(
    result: Result<(), Fault>,
    detail: *mut RegolithErrorDetail,
) -> RegolithStatus {
    let d = match result {
        Ok(()) => RegolithErrorDetail::OK,
        Err(f) => f.detail(),
    };
    if !detail.is_null() && detail.is_aligned() {
        // SAFETY: non-null and aligned (checked); the caller promises it is valid for one
        // write; `write` does not read the old (possibly uninitialised) value.
        unsafe { detail.write(d) };
    }
    d.status
}

/// A static, NUL-terminated description of a status code (any value: an unknown code gets
/// "unknown status code"). Never NULL.
#[no_mangle]
pub extern "C" fn regolith_error_message(status: u32) -> *const core::ffi::c_char {
    let s: &'static core::ffi::CStr = match status {
        0 => c"ok",
        1 => c"a required pointer is null",
        2 => c"a pointer is not aligned for its element type",
        3 => c"two buffers overlap, or a buffer overlaps a model blob or the pipeline storage",
        4 => c"the pipeline storage was not initialised by regolith_pipeline_init",
        5 => c"a config field has no meaning (enum value or class count)",
        6 => c"a configuration value is out of range",
        7 => c"a buffer has the wrong length",
        8 => c"a model blob is invalid, or the network failed",
        9 => c"a model blob does not fit the camera, the tables or its slot",
        10 => c"weights integrity check failed: the model blob changed since initialisation",
        11 => c"a network output is outside its reduction table",
        _ => c"unknown status code",
    };
    s.as_ptr()
}
