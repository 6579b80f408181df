//! Typed errors. Every public entry point validates its inputs and returns one of these
//! instead of panicking.

/// Which configuration value was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ConfigError {
    /// Image width or height is zero or above [`crate::camera::MAX_DIMENSION`].
    ImageSize,
    /// A focal length is not positive, or a principal point is outside the allowed range.
    Intrinsics,
    /// The rotation is not orthonormal with determinant +1 (within tolerance).
    Rotation,
    /// The translation is beyond [`crate::backproject::MAX_COORD_MM`].
    Translation,
    /// A value given in degrees, metres or a ratio is not finite or out of range.
    NotFinite,
    /// The normal-estimation window radius or minimum neighbour count is out of range.
    NormalWindow,
    /// The slope-cost thresholds do not satisfy `0 < t_soft < t <= 90 deg`.
    SlopeThresholds,
    /// The grid size or resolution is zero or too large.
    Grid,
    /// Fusion weights do not sum to exactly 1.0 (32768 in Q15).
    Weights,
    /// The downscale factor is zero, too large, or does not divide the image size.
    Downscale,
    /// A tensor dimension is zero, a size overflows `usize`, or the shapes of a kernel's
    /// tensors do not fit together (see [`crate::nn`]).
    TensorShape,
    /// A tensor layout's channel window does not fit its pixel stride
    /// (`offset + channels > stride`).
    TensorLayout,
    /// A zero point is outside `[-128, 127]`.
    ZeroPoint,
    /// Tensors that must share quantization (max-pool, concatenation) have different zero
    /// points.
    QuantMismatch,
    /// A requantization multiplier is not 0 or in `[2^30, 2^31)`, or a shift is outside
    /// `[-31, 30]` (see [`crate::quant`]).
    Requant,
    /// The fused activation range is not `-128 <= min <= max <= 127`.
    Activation,
    /// The convolution kernel size is not supported (odd, `1..=7`).
    KernelSize,
    /// The exp table of the classification head is invalid (entry 0 not positive, or an
    /// entry outside `[0, 2^30]`), or the class count is outside `1..=256`.
    ExpTable,
}

/// Which caller-provided buffer has the wrong size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BufferKind {
    /// Input depth image.
    Depth,
    /// Input RGB image.
    Rgb,
    /// Output image of a downscale.
    Downscaled,
    /// Back-projected points.
    Points,
    /// Normals.
    Normals,
    /// Per-pixel slope angles.
    Slopes,
    /// Per-pixel costs.
    PixelCosts,
    /// Pixel-to-cell correspondence.
    PixelCells,
    /// Grid cells (cost, sum or count).
    Cells,
    /// A stage's scratch buffer.
    Scratch,
    /// Fusion input or output.
    Fusion,
    /// An int8 kernel's (first) input activations.
    NnInput,
    /// An int8 kernel's second input activations (concatenation).
    NnInput2,
    /// An int8 kernel's output activations.
    NnOutput,
    /// Convolution weights (int8).
    Weights,
    /// Per-channel int32 bias.
    Bias,
    /// Per-channel requantization multipliers.
    Multipliers,
    /// Per-channel requantization shifts.
    Shifts,
    /// The head's exp table.
    ExpTable,
    /// The head's per-pixel class output.
    Classes,
    /// The head's per-pixel confidence output.
    Confidence,
}

/// The error type of every fallible core function.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Error {
    /// A configuration value is out of its documented range.
    Config(ConfigError),
    /// A buffer's length differs from what the configuration requires.
    BufferLength {
        /// The buffer concerned.
        buffer: BufferKind,
        /// The length the configuration requires (in elements).
        expected: usize,
        /// The length given.
        actual: usize,
    },
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

/// Checks that `actual == expected`, naming the buffer otherwise.
pub(crate) fn check_len(buffer: BufferKind, expected: usize, actual: usize) -> Result<(), Error> {
    if expected == actual {
        Ok(())
    } else {
        Err(Error::BufferLength {
            buffer,
            expected,
            actual,
        })
    }
}

/// Checks that `actual >= needed` (scratch may be larger than needed).
pub(crate) fn check_scratch(needed: usize, actual: usize) -> Result<(), Error> {
    if actual >= needed {
        Ok(())
    } else {
        Err(Error::BufferLength {
            buffer: BufferKind::Scratch,
            expected: needed,
            actual,
        })
    }
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::Config(c) => write!(f, "invalid configuration: {:?}", c),
            Error::BufferLength {
                buffer,
                expected,
                actual,
            } => write!(
                f,
                "buffer {:?} has length {} but {} is required",
                buffer, actual, expected
            ),
        }
    }
}
