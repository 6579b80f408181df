//! Camera model: pinhole intrinsics and the camera-to-`base_link` transform.
//!
//! Conventions:
//! - Pixel `(u, v)` (column, row) has its centre at integer coordinates `(u, v)`, as in
//!   ROS `sensor_msgs/CameraInfo` and Open3D.
//! - The camera frame is the optical frame (REP-103 `*_optical`): x right, y down, z along
//!   the optical axis. Depth is REP-118 planar depth: the optical-frame z in millimetres.
//! - `base_link`: x forward, y left, z up (REP-103). `p_base = R * p_optical + t`.
//!
//! Formats: focal lengths and principal point in Q16 pixels (`i32`); rotation entries in
//! Q30 (`i32`, `2^30` = 1.0); translation in integer millimetres. The fixed-point values
//! *are* the configuration: references and tests read them back as exact reals.

use core::num::{NonZeroU16, NonZeroU64, NonZeroUsize};

use crate::backproject::MAX_COORD_MM;
use crate::error::{Bound, ConfigError, RotationFault};

/// Largest accepted image width or height, in pixels.
pub const MAX_DIMENSION: u16 = 4096;

/// One in Q16.
const Q16: i64 = 1 << 16;
/// One in Q30.
const Q30: i64 = 1 << 30;

/// Pinhole intrinsics for an image of `width` x `height` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u16,
    /// Image height in pixels.
    pub height: u16,
    /// Horizontal focal length, Q16 pixels.
    pub fx_q16: i32,
    /// Vertical focal length, Q16 pixels.
    pub fy_q16: i32,
    /// Principal point column, Q16 pixels.
    pub cx_q16: i32,
    /// Principal point row, Q16 pixels.
    pub cy_q16: i32,
}

impl Intrinsics {
    /// Rounds real-valued intrinsics to Q16 and validates them. Configuration time only.
    pub fn from_f64(
        width: u16,
        height: u16,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Intrinsics, ConfigError> {
        let q = |field: &'static str, x: f64| -> Result<i32, ConfigError> {
            if !x.is_finite() || x.abs() > 32_000.0 {
                return Err(ConfigError::Intrinsics(Bound::new(
                    field, x, -32_000.0, 32_000.0,
                )));
            }
            let s = x * 65536.0;
            Ok(if s >= 0.0 { s + 0.5 } else { s - 0.5 } as i32)
        };
        let i = Intrinsics {
            width,
            height,
            fx_q16: q("fx (px)", fx)?,
            fy_q16: q("fy (px)", fy)?,
            cx_q16: q("cx (px)", cx)?,
            cy_q16: q("cy (px)", cy)?,
        };
        i.validate()?;
        Ok(i)
    }

    /// Checks sizes and ranges: `1 <= width, height <= MAX_DIMENSION`, focal lengths at
    /// least 1 pixel, principal point within one image size of the image.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let max = MAX_DIMENSION as f64;
        for (field, v) in [
            ("image width (px)", self.width),
            ("image height (px)", self.height),
        ] {
            if v == 0 || v > MAX_DIMENSION {
                return Err(ConfigError::ImageSize(Bound::new(
                    field, v as f64, 1.0, max,
                )));
            }
        }
        let px = |q: i64| q as f64 / Q16 as f64;
        let (w, h) = (self.width as i64 * Q16, self.height as i64 * Q16);
        let checks = [
            ("fx (px)", self.fx_q16 as i64, Q16, i32::MAX as i64),
            ("fy (px)", self.fy_q16 as i64, Q16, i32::MAX as i64),
            ("cx (px)", self.cx_q16 as i64, -w, 2 * w),
            ("cy (px)", self.cy_q16 as i64, -h, 2 * h),
        ];
        for (field, v, lo, hi) in checks {
            if v < lo || v > hi {
                return Err(ConfigError::Intrinsics(Bound::new(
                    field,
                    px(v),
                    px(lo),
                    px(hi),
                )));
            }
        }
        Ok(())
    }

    /// [`Intrinsics::validate`], returning what the per-frame arithmetic divides and chunks
    /// by as types that prove it non-zero (so no division or chunking there can fault).
    pub(crate) fn validated(&self) -> Result<ProvenIntrinsics, ConfigError> {
        self.validate()?;
        let focal = |field: &'static str, q: i32| {
            u64::try_from(q)
                .ok()
                .and_then(NonZeroU64::new)
                .ok_or_else(|| {
                    let px = q as f64 / Q16 as f64;
                    ConfigError::Intrinsics(Bound::new(
                        field,
                        px,
                        1.0,
                        i32::MAX as f64 / Q16 as f64,
                    ))
                })
        };
        let width = NonZeroUsize::new(self.width as usize).ok_or_else(|| {
            ConfigError::ImageSize(Bound::new(
                "image width (px)",
                0.0,
                1.0,
                MAX_DIMENSION as f64,
            ))
        })?;
        Ok(ProvenIntrinsics {
            width,
            fx_q16: focal("fx (px)", self.fx_q16)?,
            fy_q16: focal("fy (px)", self.fy_q16)?,
        })
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The intrinsics of the image downscaled by the integer factor `k` (block averaging):
    /// `f' = f / k`, `c' = (c - (k - 1) / 2) / k` (a block's centre), each rounded to
    /// nearest in Q16. `k` must divide both dimensions.
    pub fn downscaled(&self, k: u16) -> Result<Intrinsics, ConfigError> {
        let Some(kz) = NonZeroU16::new(k) else {
            return Err(ConfigError::Downscale(Bound::new(
                "downscale factor",
                0.0,
                1.0,
                self.width.min(self.height) as f64,
            )));
        };
        if self.width % kz != 0 || self.height % kz != 0 {
            return Err(ConfigError::DownscaleDivides {
                k: k as u32,
                width: self.width as u32,
                height: self.height as u32,
            });
        }
        let k64 = NonZeroU64::from(kz);
        let off = (k as i64 - 1) * (Q16 / 2);
        let d = |x: i32| crate::fixed::div_round(x as i64, k64) as i32;
        let c = |x: i32| crate::fixed::div_round(x as i64 - off, k64) as i32;
        let i = Intrinsics {
            width: self.width / kz,
            height: self.height / kz,
            fx_q16: d(self.fx_q16),
            fy_q16: d(self.fy_q16),
            cx_q16: c(self.cx_q16),
            cy_q16: c(self.cy_q16),
        };
        i.validate()?;
        Ok(i)
    }
}

/// The values of validated [`Intrinsics`] that the per-frame code divides or chunks by.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ProvenIntrinsics {
    /// Image width, px.
    pub(crate) width: NonZeroUsize,
    /// Focal length along x, Q16 px (validated at least 1 px).
    pub(crate) fx_q16: NonZeroU64,
    /// Focal length along y, Q16 px (validated at least 1 px).
    pub(crate) fy_q16: NonZeroU64,
}

/// Rigid transform from the camera optical frame into `base_link`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Extrinsics {
    /// Rotation, row-major, Q30.
    pub rotation_q30: [[i32; 3]; 3],
    /// Camera origin in `base_link`, millimetres.
    pub translation_mm: [i32; 3],
}

impl Extrinsics {
    /// Rounds a real rotation matrix and a translation in metres, then validates.
    /// Configuration time only.
    pub fn from_f64(rotation: [[f64; 3]; 3], translation_m: [f64; 3]) -> Result<Self, ConfigError> {
        let mut r = [[0i32; 3]; 3];
        for (row_out, row_in) in r.iter_mut().zip(rotation.iter()) {
            for (o, &x) in row_out.iter_mut().zip(row_in.iter()) {
                if !x.is_finite() || x.abs() > 1.000_001 {
                    return Err(ConfigError::Rotation {
                        fault: RotationFault::Entry,
                    });
                }
                let s = x * Q30 as f64;
                *o = if s >= 0.0 { s + 0.5 } else { s - 0.5 } as i32;
            }
        }
        let mut t = [0i32; 3];
        for (o, &x) in t.iter_mut().zip(translation_m.iter()) {
            let max_m = MAX_COORD_MM as f64 / 1000.0;
            if !x.is_finite() || (x * 1000.0).abs() > MAX_COORD_MM as f64 {
                return Err(ConfigError::Translation(Bound::new(
                    "translation (m)",
                    x,
                    -max_m,
                    max_m,
                )));
            }
            let s = x * 1000.0;
            *o = if s >= 0.0 { s + 0.5 } else { s - 0.5 } as i32;
        }
        let e = Extrinsics {
            rotation_q30: r,
            translation_mm: t,
        };
        e.validate()?;
        Ok(e)
    }

    /// A mast camera at `height_m` above the ground origin and `forward_m` ahead of it,
    /// looking along +x and pitched down by `tilt_deg`. Uses `micromath` (f32) once.
    pub fn mast(height_m: f32, forward_m: f32, tilt_deg: f32) -> Result<Self, ConfigError> {
        if !tilt_deg.is_finite() || !(-90.0..=90.0).contains(&tilt_deg) {
            return Err(ConfigError::NotFinite(Bound::new(
                "tilt (deg)",
                tilt_deg as f64,
                -90.0,
                90.0,
            )));
        }
        let t = tilt_deg * (core::f32::consts::PI / 180.0);
        let (s, c) = (
            micromath::F32Ext::sin(t) as f64,
            micromath::F32Ext::cos(t) as f64,
        );
        // micromath's sine and cosine are approximations whose squares need not sum to 1
        // within the orthonormality tolerance; scaling both onto the unit circle makes the
        // rotation orthonormal to f64 rounding (the angle keeps micromath's accuracy).
        let norm = micromath::F32Ext::sqrt((s * s + c * c) as f32) as f64;
        let (s, c) = (s / norm, c / norm);
        // Columns: optical x -> -y (right), optical y -> down, optical z -> forward-down.
        let rot = [[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]];
        Self::from_f64(rot, [forward_m as f64, 0.0, height_m as f64])
    }

    /// Checks that the rotation is orthonormal within `2^-20` per entry of `R R^T` and has
    /// determinant +1, and that the translation is within [`MAX_COORD_MM`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.rotation_q30;
        // Entries of a rotation are within [-1, 1]; this also keeps the sums below in i64.
        if r.iter().flatten().any(|&x| x.unsigned_abs() > 1 << 30) {
            return Err(ConfigError::Rotation {
                fault: RotationFault::Entry,
            });
        }
        const TOL: i64 = 1 << 40; // 2^-20 in Q60
        for i in 0..3 {
            for j in 0..3 {
                let dot: i64 = r[i]
                    .iter()
                    .zip(&r[j])
                    .map(|(&a, &b)| a as i64 * b as i64)
                    .sum();
                let want = if i == j { 1i64 << 60 } else { 0 };
                if (dot - want).abs() > TOL {
                    return Err(ConfigError::Rotation {
                        fault: RotationFault::NotOrthonormal,
                    });
                }
            }
        }
        // Orthonormal rows: det is +-1; its sign from a Q15 copy is exact enough.
        let m = |i: usize, j: usize| (r[i][j] >> 15) as i64;
        let det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1))
            - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
            + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
        if det <= 0 {
            return Err(ConfigError::Rotation {
                fault: RotationFault::Reflection,
            });
        }
        for &t in &self.translation_mm {
            if t.unsigned_abs() > MAX_COORD_MM as u32 {
                let max = MAX_COORD_MM as f64;
                return Err(ConfigError::Translation(Bound::new(
                    "translation (mm)",
                    t as f64,
                    -max,
                    max,
                )));
            }
        }
        Ok(())
    }
}

/// Intrinsics plus extrinsics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Camera {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Optical frame to `base_link`.
    pub extrinsics: Extrinsics,
}

impl Camera {
    /// Validates both parts.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.intrinsics.validate()?;
        self.extrinsics.validate()
    }
}
