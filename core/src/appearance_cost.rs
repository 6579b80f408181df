//! Appearance cost per pixel: `cost = 1 - r[class] * confidence` (paper Section 2.3), from a
//! network head's class and Q15 confidence, or from a ground-truth label (confidence 1.0).
//!
//! `r` is a [`ReductionTable`]: one Q15 reduction per class, how much a confidently seen class
//! lowers the cost. The defaults are the paper's Table 1 ([`ReductionTable::SEMANTIC`]) and
//! Table 2 ([`ReductionTable::ROUGHNESS`]). `c_A = w_S c_sem + w_R c_rough` is
//! [`crate::fusion::fuse_maps`] over the two maps this module writes.
//!
//! Arithmetic: `p = r * confidence` is exact in `u32` (Q30, at most `2^30`), and the cost is
//! the real `32768 - p / 2^15` rounded to nearest, ties up:
//! `32768 - ((p + 2^14 - 1) >> 15)`, so it is within half an LSB of `1 - r c` for the same
//! Q15 `r` and `c`, and in `[0, 32768]`.

use crate::cost::Cost;
use crate::error::{check_len, Bound, BufferKind, ConfigError, Error};

/// Most classes a reduction table holds (a head's largest class count).
pub const MAX_CLASSES: usize = crate::nn::head::MAX_CLASSES;

/// The label value meaning "no label" in ground-truth maps (AI4Mars convention).
pub const NO_LABEL: u8 = 255;

/// Q15 one (`1.0`).
const ONE: u16 = 32768;

/// Per-class cost reductions, Q15 in `[0, 32768]`, for `1..=MAX_CLASSES` classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReductionTable {
    r: [u16; MAX_CLASSES],
    len: u16,
}

/// The Q15 value nearest `thousandths / 1000`, ties up (for the default tables).
const fn q15(thousandths: u32) -> u16 {
    ((thousandths * 32768 * 2 + 1000) / 2000) as u16
}

impl ReductionTable {
    /// The paper's Table 1, semantic classes 0 soil 0.8, 1 bedrock 0.7, 2 sand 0.5, 3 big
    /// rock 0.0, each rounded to the nearest Q15 value (26214, 22938, 16384, 0).
    pub const SEMANTIC: ReductionTable = Self::const4([q15(800), q15(700), q15(500), q15(0)]);

    /// The paper's Table 2, roughness levels LV0 0.85, LV1 0.6, LV2 0.4, LV3 0.1, each rounded
    /// to the nearest Q15 value (27853, 19661, 13107, 3277).
    pub const ROUGHNESS: ReductionTable = Self::const4([q15(850), q15(600), q15(400), q15(100)]);

    const fn const4(v: [u16; 4]) -> ReductionTable {
        let mut r = [0u16; MAX_CLASSES];
        r[0] = v[0];
        r[1] = v[1];
        r[2] = v[2];
        r[3] = v[3];
        ReductionTable { r, len: 4 }
    }

    /// A table of Q15 reductions (`values[k]` for class `k`), each in `[0, 32768]`, with
    /// `1..=MAX_CLASSES` entries.
    pub fn new(values: &[u16]) -> Result<Self, ConfigError> {
        check_class_count(values.len())?;
        let mut r = [0u16; MAX_CLASSES];
        for (dst, &v) in r.iter_mut().zip(values) {
            if v > ONE {
                return Err(ConfigError::NotFinite(Bound::new(
                    "reduction (Q15)",
                    v as f64,
                    0.0,
                    ONE as f64,
                )));
            }
            *dst = v;
        }
        Ok(ReductionTable {
            r,
            len: values.len() as u16,
        })
    }

    /// A table from reals in `[0, 1]` (rounded to the nearest Q15 value, ties up); NaN,
    /// infinities and values outside `[0, 1]` are refused. Configuration time only.
    pub fn from_reals(values: &[f64]) -> Result<Self, ConfigError> {
        let mut q = [0u16; MAX_CLASSES];
        check_class_count(values.len())?;
        for (dst, &v) in q.iter_mut().zip(values) {
            if !v.is_finite() || !(0.0..=1.0).contains(&v) {
                return Err(ConfigError::NotFinite(Bound::new("reduction", v, 0.0, 1.0)));
            }
            *dst = (v * 32768.0 + 0.5) as u16;
        }
        Self::new(&q[..values.len()])
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.len as usize
    }

    /// The Q15 reduction of `class`, `None` outside the table.
    pub fn get(&self, class: u8) -> Option<u16> {
        self.values().get(class as usize).copied()
    }

    /// The reductions, class by class.
    pub fn values(&self) -> &[u16] {
        self.r.get(..self.len as usize).unwrap_or(&[])
    }
}

fn check_class_count(n: usize) -> Result<(), ConfigError> {
    if n == 0 || n > MAX_CLASSES {
        return Err(ConfigError::NotFinite(Bound::new(
            "reduction table classes",
            n as f64,
            1.0,
            MAX_CLASSES as f64,
        )));
    }
    Ok(())
}

/// Why a cost map could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum AppearanceError {
    /// A buffer's length differs from the class map's.
    Buffer(Error),
    /// A pixel's class has no entry in the table.
    Class {
        /// Pixel index.
        index: usize,
        /// The class found.
        class: u8,
        /// Classes in the table.
        classes: u16,
    },
    /// A pixel's confidence is above 1.0 (32768).
    Confidence {
        /// Pixel index.
        index: usize,
        /// The Q15 confidence found.
        value: u16,
    },
}

impl core::fmt::Display for AppearanceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AppearanceError::Buffer(e) => write!(f, "{e}"),
            AppearanceError::Class {
                index,
                class,
                classes,
            } => write!(
                f,
                "pixel {index} has class {class}, the reduction table has {classes} classes"
            ),
            AppearanceError::Confidence { index, value } => write!(
                f,
                "pixel {index} has confidence {value} (Q15), above 1.0 (32768)"
            ),
        }
    }
}

impl From<Error> for AppearanceError {
    fn from(e: Error) -> Self {
        AppearanceError::Buffer(e)
    }
}

/// `1 - r c` in Q15, rounded to nearest, ties up (see the module docs). `r` and `c` above
/// 32768 are taken as 1.0 (the map functions refuse them first).
#[inline]
pub fn cost_of(r: u16, confidence: u16) -> Cost {
    let p = r.min(ONE) as u32 * confidence.min(ONE) as u32;
    Cost(ONE - ((p + (1 << 14) - 1) >> 15) as u16)
}

/// Writes `out[i] = 1 - r[classes[i]] * confidence[i]` for every pixel.
///
/// Errors (nothing written past the first bad pixel): lengths differ, a class outside the
/// table, a confidence above 32768.
pub fn appearance_costs(
    classes: &[u8],
    confidence: &[u16],
    table: &ReductionTable,
    out: &mut [Cost],
) -> Result<(), AppearanceError> {
    check_len(BufferKind::Confidence, classes.len(), confidence.len())?;
    check_len(BufferKind::PixelCosts, classes.len(), out.len())?;
    for (index, ((o, &class), &c)) in out.iter_mut().zip(classes).zip(confidence).enumerate() {
        let r = table.get(class).ok_or(AppearanceError::Class {
            index,
            class,
            classes: table.len,
        })?;
        if c > ONE {
            return Err(AppearanceError::Confidence { index, value: c });
        }
        *o = cost_of(r, c);
    }
    Ok(())
}

/// The ground-truth cost map: `1 - r[label]` (confidence 1.0) per pixel, and
/// [`Cost::UNKNOWN`] where the label is [`NO_LABEL`].
///
/// Errors: lengths differ, a label outside the table (other than [`NO_LABEL`]).
pub fn label_costs(
    labels: &[u8],
    table: &ReductionTable,
    out: &mut [Cost],
) -> Result<(), AppearanceError> {
    check_len(BufferKind::PixelCosts, labels.len(), out.len())?;
    for (index, (o, &class)) in out.iter_mut().zip(labels).enumerate() {
        *o = if class == NO_LABEL {
            Cost::UNKNOWN
        } else {
            let r = table.get(class).ok_or(AppearanceError::Class {
                index,
                class,
                classes: table.len,
            })?;
            cost_of(r, ONE)
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_tables_are_the_papers_values_to_the_nearest_q15() {
        // 0.8 * 32768 = 26214.4, 0.7 * 32768 = 22937.6, 0.85 * 32768 = 27852.8, ...
        assert_eq!(ReductionTable::SEMANTIC.values(), &[26214, 22938, 16384, 0]);
        assert_eq!(
            ReductionTable::ROUGHNESS.values(),
            &[27853, 19661, 13107, 3277]
        );
        assert_eq!(
            ReductionTable::from_reals(&[0.8, 0.7, 0.5, 0.0]),
            Ok(ReductionTable::SEMANTIC)
        );
        assert_eq!(
            ReductionTable::from_reals(&[0.85, 0.6, 0.4, 0.1]),
            Ok(ReductionTable::ROUGHNESS)
        );
    }

    #[test]
    fn tables_are_validated() {
        assert!(ReductionTable::new(&[]).is_err());
        assert!(ReductionTable::new(&[0; MAX_CLASSES + 1]).is_err());
        assert!(ReductionTable::new(&[0; MAX_CLASSES]).is_ok());
        assert!(ReductionTable::new(&[32769]).is_err());
        assert!(ReductionTable::new(&[32768]).is_ok());
        for bad in [f64::NAN, -0.01, 1.01, f64::INFINITY] {
            assert!(ReductionTable::from_reals(&[0.5, bad]).is_err(), "{bad}");
        }
        assert!(ReductionTable::from_reals(&[0.5; MAX_CLASSES + 1]).is_err());
    }

    #[test]
    fn costs_by_hand() {
        // Full confidence: 1 - r. Soil 1 - 26214/32768 = 6554/32768.
        assert_eq!(cost_of(26214, 32768), Cost(6554));
        // Zero reduction or zero confidence: cost 1.0.
        assert_eq!(cost_of(0, 32768), Cost::ONE);
        assert_eq!(cost_of(26214, 0), Cost::ONE);
        // r = 1.0, c = 1.0: cost 0.
        assert_eq!(cost_of(32768, 32768), Cost::ZERO);
        // 0.5 * 0.5 = 0.25: cost 0.75 = 24576, exact.
        assert_eq!(cost_of(16384, 16384), Cost(24576));
        // p = 3 * 16384 = 49152 = 1.5 * 2^15: real cost 32766.5, a tie, rounds up to 32767.
        assert_eq!(cost_of(3, 16384), Cost(32767));
        // p = 1: real cost 32768 - 2^-15, nearest is 32768.
        assert_eq!(cost_of(1, 1), Cost(32768));
        // p = 16385 = 2^14 + 1: real 32767.49997, nearest 32767.
        assert_eq!(cost_of(16385, 1), Cost(32767));
        // Out of range inputs saturate at 1.0 instead of wrapping.
        assert_eq!(cost_of(u16::MAX, u16::MAX), Cost::ZERO);
        assert_eq!(cost_of(u16::MAX, 16384), Cost(16384));
    }

    #[test]
    fn maps_check_lengths_classes_and_confidence() {
        let t = ReductionTable::SEMANTIC;
        let mut out = [Cost::UNKNOWN; 3];
        appearance_costs(&[0, 3, 2], &[32768, 32768, 16384], &t, &mut out).unwrap();
        assert_eq!(out, [Cost(6554), Cost::ONE, Cost(24576)]);
        assert!(matches!(
            appearance_costs(&[0, 4, 2], &[1, 1, 1], &t, &mut out),
            Err(AppearanceError::Class {
                index: 1,
                class: 4,
                classes: 4
            })
        ));
        assert!(matches!(
            appearance_costs(&[0, 1, 2], &[1, 1, 32769], &t, &mut out),
            Err(AppearanceError::Confidence {
                index: 2,
                value: 32769
            })
        ));
        assert!(matches!(
            appearance_costs(&[0, 1], &[1, 1, 1], &t, &mut out),
            Err(AppearanceError::Buffer(_))
        ));
        assert!(matches!(
            appearance_costs(&[0, 1], &[1, 1], &t, &mut out),
            Err(AppearanceError::Buffer(_))
        ));
    }

    #[test]
    fn label_costs_mark_unlabelled_pixels_unknown() {
        let t = ReductionTable::ROUGHNESS;
        let mut out = [Cost::ZERO; 3];
        label_costs(&[0, NO_LABEL, 3], &t, &mut out).unwrap();
        // 1 - 27853/32768 = 4915/32768; 1 - 3277/32768 = 29491/32768.
        assert_eq!(out, [Cost(4915), Cost::UNKNOWN, Cost(29491)]);
        assert!(label_costs(&[7, 0, 0], &t, &mut out).is_err());
        assert!(label_costs(&[0, 0], &t, &mut out).is_err());
    }
}
