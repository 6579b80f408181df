//! The classification head: per pixel, the class with the largest int8 logit (the first
//! one on ties) and its softmax probability, in integers only.
//!
//! Softmax of the winning class `m` is `1 / sum_c exp(s (x_c - x_m))` for logits `x` at
//! scale `s`. The differences `d = x_m - x_c` are integers in `[0, 255]`, so
//! `exp(-s d)` takes at most 256 values: the model carries them as a table computed
//! offline (in float, by the model tool; never on the target), `table[d]` in Q30.
//!
//! Confidence, u16 Q15 (`32768` = 1.0, as [`crate::cost::Cost`]):
//! `round(2^15 * table[0] / S)` with `S = sum_c table[x_m - x_c]`, rounded half up, in u64
//! (exact: `S < 2^39` for 256 classes). It is at most 32768 since `S >= table[0]`.
//!
//! Accuracy against the real softmax with `table[d] = round(2^30 exp(-s d))`: each entry
//! is within `2^-31` of the real value and `table[0] = 2^30` exactly, so the confidence is
//! within `0.5 + (C - 1) 2^-16` LSB of `32768 p` (C classes).

use crate::error::{check_len, BufferKind, ConfigError, Error, ExpTableFault};
use crate::nn::tensor::{I32s, TensorRef};

/// Entries in the exp table: one per difference `0..=255`.
pub const EXP_TABLE_LEN: usize = 256;
/// 1.0 in the table's Q30 format (the value of `table[0]` for a true exp table).
pub const EXP_ONE: i32 = 1 << 30;
/// Confidence 1.0 (Q15).
pub const CONFIDENCE_ONE: u16 = 1 << 15;
/// Most classes a head can have (class indices are `u8`).
pub const MAX_CLASSES: usize = 256;

/// Checks a head's exp table: 256 entries, `table[0]` in `[1, 2^30]`, every entry in
/// `[0, 2^30]`. (Models are checked at load; each call re-checks, 256 reads.)
pub fn check_exp_table(table: I32s<'_>) -> Result<(), Error> {
    table.check(BufferKind::ExpTable, EXP_TABLE_LEN)?;
    if table.get(0) < 1 {
        return Err(ConfigError::ExpTable {
            index: 0,
            fault: ExpTableFault::FirstNotPositive,
        }
        .into());
    }
    for d in 0..EXP_TABLE_LEN {
        let v = table.get(d);
        if !(0..=EXP_ONE).contains(&v) {
            return Err(ConfigError::ExpTable {
                index: d,
                fault: ExpTableFault::Entry,
            }
            .into());
        }
    }
    Ok(())
}

/// Class and confidence of one pixel's logits (`1..=256` of them), for a checked table.
#[inline]
pub fn classify_pixel(logits: &[i8], table: I32s<'_>) -> (u8, u16) {
    let mut best = i8::MIN;
    let mut class = 0usize;
    for (c, &v) in logits.iter().enumerate() {
        // Strictly greater: the first index wins ties.
        if v > best || c == 0 {
            best = v;
            class = c;
        }
    }
    let mut sum = 0u64;
    for &v in logits {
        // best >= v, so the difference is in [0, 255]. Negative entries (only in an
        // unchecked table) count as 0 so the sum stays below 2^39.
        sum += table.get((best as i32 - v as i32) as usize).max(0) as u64;
    }
    (class as u8, confidence(table.get(0).max(0) as u64, sum))
}

/// `round(2^15 t0 / sum)` (half up), at most [`CONFIDENCE_ONE`]. `sum >= t0 >= 1` for a
/// checked table; `max(1)` keeps an unchecked one total.
#[inline(always)]
fn confidence(t0: u64, sum: u64) -> u16 {
    let sum = sum.max(1);
    let conf = ((t0 << 15) + sum / 2) / sum;
    conf.min(CONFIDENCE_ONE as u64) as u16
}

/// Per-pixel class (`classes`, `H * W`) and confidence (`confidence`, `H * W`, Q15) of
/// `logits` (`H x W x C`, `1 <= C <= 256`, may be a channel window). The logits' zero point
/// cancels in the differences and is only range-checked.
pub fn argmax_confidence(
    logits: TensorRef<'_>,
    exp_table: I32s<'_>,
    classes: &mut [u8],
    confidence: &mut [u16],
) -> Result<(), Error> {
    logits.check(BufferKind::NnInput)?;
    let s = logits.shape();
    if s.channels > MAX_CLASSES {
        return Err(ConfigError::ExpTable {
            index: s.channels,
            fault: ExpTableFault::Classes,
        }
        .into());
    }
    check_exp_table(exp_table)?;
    let pixels = s.height * s.width; // cannot overflow: the layout's length was checked
    check_len(BufferKind::Classes, pixels, classes.len())?;
    check_len(BufferKind::Confidence, pixels, confidence.len())?;
    let runs = logits.layout.pixel_runs(logits.data);
    let out = classes.iter_mut().zip(confidence.iter_mut());
    if s.channels == FIXED_CLASSES {
        // The checked table as plain values (1 KiB of stack), read once.
        let mut t = [0i32; EXP_TABLE_LEN];
        for (d, e) in t.iter_mut().enumerate() {
            *e = exp_table.get(d);
        }
        for ((cl, cf), px) in out.zip(runs) {
            if let Ok(px) = <&[i8; FIXED_CLASSES]>::try_from(px) {
                (*cl, *cf) = classify_fixed(px, &t);
            }
        }
    } else {
        for ((cl, cf), px) in out.zip(runs) {
            (*cl, *cf) = classify_pixel(px, exp_table);
        }
    }
    Ok(())
}

/// The class count with its own unrolled path ([`classify_fixed`]): the paper's heads
/// (four terrain classes, four roughness levels).
const FIXED_CLASSES: usize = 4;

/// [`classify_pixel`] for `N` logits and a checked table (every entry in `[0, 2^30]`,
/// `table[0] >= 1`) as plain values: the same result, with a fixed trip count and table
/// indices that are `u8` by construction. UNet-8's head (QEMU plugin, x86-64-v3 build):
/// 9.8 M -> 3.9 M instructions per frame.
#[inline(always)]
fn classify_fixed<const N: usize>(logits: &[i8; N], table: &[i32; EXP_TABLE_LEN]) -> (u8, u16) {
    let mut best = logits[0];
    let mut class = 0u8;
    for (c, &v) in logits.iter().enumerate().skip(1) {
        // Strictly greater: the first index wins ties.
        if v > best {
            best = v;
            class = c as u8;
        }
    }
    let mut sum = 0u64;
    for &v in logits {
        // best >= v: the difference is in [0, 255], exactly its `u8`.
        sum += table[(best as i16 - v as i16) as u8 as usize] as u64;
    }
    (class, confidence(table[0] as u64, sum))
}

/// Table reads and additions of one call: `H * W * C` (saturating).
pub fn argmax_confidence_ops(logits: crate::nn::Shape) -> u64 {
    (logits.height as u64)
        .saturating_mul(logits.width as u64)
        .saturating_mul(logits.channels as u64)
}
