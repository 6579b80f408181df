//! Typed errors. Every public entry point validates its inputs and returns one of these
//! instead of panicking.

/// A real configuration value, stored as its `f64` bits so that errors stay `Eq` and
/// `Copy`; prints as the number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Real(u64);

impl Real {
    /// Wraps `x`.
    pub fn new(x: f64) -> Self {
        Real(x.to_bits())
    }

    /// The value.
    pub fn get(self) -> f64 {
        f64::from_bits(self.0)
    }
}

impl From<f64> for Real {
    fn from(x: f64) -> Self {
        Real::new(x)
    }
}

impl core::fmt::Display for Real {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}", self.get())
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Real {
    fn format(&self, f: defmt::Formatter<'_>) {
        defmt::write!(f, "{=f64}", self.get())
    }
}

/// A named value outside its allowed closed range `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Bound {
    /// The field, as the configuration names it (with its unit).
    pub field: &'static str,
    /// The value given (NaN and infinities included).
    pub value: Real,
    /// Smallest allowed value.
    pub min: Real,
    /// Largest allowed value.
    pub max: Real,
}

impl Bound {
    /// `field = value`, allowed `[min, max]`.
    pub fn new(field: &'static str, value: f64, min: f64, max: f64) -> Self {
        Bound {
            field,
            value: Real::new(value),
            min: Real::new(min),
            max: Real::new(max),
        }
    }
}

impl core::fmt::Display for Bound {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} = {} is outside the allowed range [{}, {}]",
            self.field, self.value, self.min, self.max
        )
    }
}

/// Which configuration value was rejected, with the value and what is allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ConfigError {
    /// Image width or height is zero or above [`crate::camera::MAX_DIMENSION`].
    ImageSize(Bound),
    /// A focal length is below 1 pixel, or a principal point is outside the allowed range
    /// (within one image size of the image).
    Intrinsics(Bound),
    /// The rotation is not orthonormal with determinant +1 (within tolerance).
    Rotation {
        /// Which property fails.
        fault: RotationFault,
    },
    /// The translation is beyond [`crate::backproject::MAX_COORD_MM`].
    Translation(Bound),
    /// A value given in degrees, metres or a ratio is not finite or out of range.
    NotFinite(Bound),
    /// The normal-estimation window radius or minimum neighbour count is out of range.
    NormalWindow(Bound),
    /// The slope-cost thresholds do not satisfy `0 < t_soft < t <= 90 deg`.
    SlopeThresholds {
        /// `t_soft` in degrees.
        t_soft_deg: Real,
        /// `t` in degrees.
        t_deg: Real,
    },
    /// The grid size or resolution is zero or too large.
    Grid(Bound),
    /// Fusion weights do not sum to exactly 1.0 (32768 in Q15).
    Weights {
        /// The first weight, Q15 (or the real weight times 32768 when given as a real).
        first: Real,
        /// The second weight, Q15.
        second: Real,
    },
    /// The downscale factor is zero or too large.
    Downscale(Bound),
    /// The hybrid pipeline's CRC re-check period is zero.
    Integrity(Bound),
    /// The class veto's class is not a class of the semantic table.
    ClassVeto {
        /// The veto's class.
        class: u8,
        /// Classes of the semantic table.
        classes: u16,
    },
    /// The downscale factor does not divide the image size.
    DownscaleDivides {
        /// The factor.
        k: u32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A tensor dimension is zero, a size overflows `usize`, or the shapes of a kernel's
    /// tensors do not fit together (see [`crate::nn`]).
    TensorShape,
    /// A tensor layout's channel window does not fit its pixel stride
    /// (`offset + channels > stride`).
    TensorLayout {
        /// First channel of the window.
        offset: usize,
        /// Channels of the window.
        channels: usize,
        /// Channels per pixel of the buffer.
        stride: usize,
    },
    /// A zero point is outside `[-128, 127]` (the value).
    ZeroPoint(i32),
    /// Tensors that must share quantization (max-pool, concatenation) have different zero
    /// points.
    QuantMismatch {
        /// The input's zero point.
        input: i32,
        /// The output's zero point.
        output: i32,
    },
    /// A requantization multiplier is not 0 or in `[2^30, 2^31)`, or a shift is outside
    /// `[-31, 30]` (see [`crate::quant`]).
    Requant {
        /// The multiplier.
        multiplier: i32,
        /// The shift.
        shift: i32,
    },
    /// The fused activation range is not `-128 <= min <= max <= 127`.
    Activation {
        /// Lower clamp.
        min: i32,
        /// Upper clamp.
        max: i32,
    },
    /// The convolution kernel size is not supported (odd, `1..=7`; the value).
    KernelSize(usize),
    /// The exp table of the classification head is invalid (entry 0 not positive, or an
    /// entry outside `[0, 2^30]`), or the class count is outside `1..=256`.
    ExpTable {
        /// The offending entry's index (or the class count, for [`ExpTableFault::Classes`]).
        index: usize,
        /// What is wrong.
        fault: ExpTableFault,
    },
}

/// What is wrong with a rotation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RotationFault {
    /// An entry is not finite or above 1 in magnitude.
    Entry,
    /// `R R^T` differs from the identity by more than `2^-20` in an entry.
    NotOrthonormal,
    /// The determinant is -1 (a reflection).
    Reflection,
}

/// What is wrong with a head's exp table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ExpTableFault {
    /// Entry 0 is not in `[1, 2^30]`.
    FirstNotPositive,
    /// An entry is outside `[0, 2^30]`.
    Entry,
    /// The class count is above 256.
    Classes,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::ImageSize(b)
            | ConfigError::Intrinsics(b)
            | ConfigError::Translation(b)
            | ConfigError::NotFinite(b)
            | ConfigError::NormalWindow(b)
            | ConfigError::Grid(b)
            | ConfigError::Downscale(b)
            | ConfigError::Integrity(b) => write!(f, "{b}"),
            ConfigError::Rotation { fault } => match fault {
                RotationFault::Entry => {
                    write!(f, "rotation: an entry is not finite or not within [-1, 1]")
                }
                RotationFault::NotOrthonormal => write!(
                    f,
                    "rotation: not orthonormal (R R^T differs from I by more than 2^-20)"
                ),
                RotationFault::Reflection => {
                    write!(f, "rotation: determinant is -1, must be +1 (a reflection)")
                }
            },
            ConfigError::SlopeThresholds { t_soft_deg, t_deg } => write!(
                f,
                "slope thresholds t_soft = {t_soft_deg} deg, t = {t_deg} deg: need 0 < t_soft < t <= 90 deg"
            ),
            ConfigError::Weights { first, second } => write!(
                f,
                "fusion weights {first} + {second} (Q15) must sum to exactly 32768 (1.0), each in [0, 32768]"
            ),
            ConfigError::DownscaleDivides { k, width, height } => write!(
                f,
                "downscale factor {k} does not divide the image size {width} x {height}"
            ),
            ConfigError::TensorShape => write!(
                f,
                "tensor shapes: a zero dimension, a size overflowing usize, or shapes the kernel does not accept"
            ),
            ConfigError::TensorLayout {
                offset,
                channels,
                stride,
            } => write!(
                f,
                "tensor layout: channel window {offset} + {channels} exceeds the pixel stride {stride}"
            ),
            ConfigError::ZeroPoint(z) => write!(f, "zero point {z} is outside [-128, 127]"),
            ConfigError::QuantMismatch { input, output } => write!(
                f,
                "zero points differ: input {input}, output {output} (max-pool and concatenation need one)"
            ),
            ConfigError::Requant { multiplier, shift } => write!(
                f,
                "requantization multiplier {multiplier}, shift {shift}: need multiplier 0 or in [2^30, 2^31), shift in [-31, 30]"
            ),
            ConfigError::Activation { min, max } => write!(
                f,
                "activation range [{min}, {max}]: need -128 <= min <= max <= 127"
            ),
            ConfigError::ClassVeto { class, classes } => write!(
                f,
                "class veto class {class} is not one of the semantic table's {classes} classes"
            ),
            ConfigError::KernelSize(k) => write!(
                f,
                "convolution kernel size {k}: need odd, 1..={}",
                crate::nn::conv::MAX_KERNEL_SIZE
            ),
            ConfigError::ExpTable { index, fault } => match fault {
                ExpTableFault::FirstNotPositive => {
                    write!(f, "head exp table entry 0 must be in [1, 2^30]")
                }
                ExpTableFault::Entry => {
                    write!(f, "head exp table entry {index} is outside [0, 2^30]")
                }
                ExpTableFault::Classes => write!(
                    f,
                    "head class count {index} is outside 1..={}",
                    crate::nn::head::MAX_CLASSES
                ),
            },
        }
    }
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

impl core::fmt::Display for BufferKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = match self {
            BufferKind::Depth => "depth image",
            BufferKind::Rgb => "RGB image",
            BufferKind::Downscaled => "downscaled image",
            BufferKind::Points => "points",
            BufferKind::Normals => "normals",
            BufferKind::Slopes => "slopes",
            BufferKind::PixelCosts => "pixel costs",
            BufferKind::PixelCells => "pixel-to-cell table",
            BufferKind::Cells => "grid cells",
            BufferKind::Scratch => "scratch",
            BufferKind::Fusion => "fusion map",
            BufferKind::NnInput => "network input activations",
            BufferKind::NnInput2 => "network second input activations",
            BufferKind::NnOutput => "network output activations",
            BufferKind::Weights => "weights",
            BufferKind::Bias => "bias",
            BufferKind::Multipliers => "requantization multipliers",
            BufferKind::Shifts => "requantization shifts",
            BufferKind::ExpTable => "exp table",
            BufferKind::Classes => "class output",
            BufferKind::Confidence => "confidence output",
        };
        f.write_str(name)
    }
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::Config(c) => write!(f, "invalid configuration: {c}"),
            Error::BufferLength {
                buffer,
                expected,
                actual,
            } => {
                let least = if matches!(buffer, BufferKind::Scratch) {
                    "at least "
                } else {
                    ""
                };
                write!(
                    f,
                    "{buffer} buffer has {actual} elements, {least}{expected} required"
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::fmt::Write;

    /// A fixed-capacity `fmt::Write` sink (no alloc in the core's tests either).
    struct Buf {
        b: [u8; 256],
        n: usize,
    }

    impl Write for Buf {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            let end = self.n + s.len();
            self.b
                .get_mut(self.n..end)
                .ok_or(core::fmt::Error)?
                .copy_from_slice(s.as_bytes());
            self.n = end;
            Ok(())
        }
    }

    fn text(e: &dyn core::fmt::Display) -> Buf {
        let mut b = Buf { b: [0; 256], n: 0 };
        write!(b, "{e}").unwrap();
        b
    }

    fn says(e: &dyn core::fmt::Display, want: &str) {
        let b = text(e);
        let got = core::str::from_utf8(&b.b[..b.n]).unwrap();
        assert_eq!(got, want);
    }

    #[test]
    fn messages_name_the_field_the_value_and_the_range() {
        let radius = crate::normals::NormalConfig {
            radius_px: 0,
            ..crate::normals::NormalConfig::FIXED_5X5
        };
        says(
            &radius.validate().unwrap_err(),
            "normal window radius (px) = 0 is outside the allowed range [1, 7]",
        );
        says(
            &Error::from(crate::fusion::Weights::new(1, 2).unwrap_err()),
            "invalid configuration: fusion weights 1 + 2 (Q15) must sum to exactly 32768 (1.0), each in [0, 32768]",
        );
        says(
            &crate::angle::Angle::from_degrees(f64::NAN).unwrap_err(),
            "angle (deg) = NaN is outside the allowed range [0, 360]",
        );
        says(
            &Error::BufferLength {
                buffer: BufferKind::Scratch,
                expected: 10,
                actual: 3,
            },
            "scratch buffer has 3 elements, at least 10 required",
        );
        says(
            &crate::quant::check_multiplier(5, 0).unwrap_err(),
            "requantization multiplier 5, shift 0: need multiplier 0 or in [2^30, 2^31), shift in [-31, 30]",
        );
    }
}
