//! Activation ranges from float runs over calibration images.
//!
//! - [`RangeMethod::MinMax`]: the smallest and largest value seen per tensor.
//! - [`RangeMethod::Percentile`]`(p)`: per tensor, the values below which `100 - p` % and
//!   `p` % of all calibration values lie, from a 4096-bin histogram over the min/max range
//!   (a second pass); clips rare outliers so the common values get a finer scale.
//!
//! Either way the range is then widened to include 0, as the int8 spec requires (real 0
//! must be exactly representable: it is the padding value and the ReLU floor).

use crate::float_run::FloatRunner;
use std::collections::HashMap;

/// How a tensor's range is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangeMethod {
    /// Minimum and maximum.
    MinMax,
    /// Lower `100 - p` and upper `p` percentile (`p` in `(50, 100]`).
    Percentile(f64),
}

/// Histogram bins of the percentile method.
pub const HISTOGRAM_BINS: usize = 4096;

/// Per ONNX value name, its `(min, max)`.
pub type Ranges = HashMap<String, (f32, f32)>;

/// Runs `runner` over `images` (HWC u8) and returns the range of each of its outputs.
pub fn calibrate(
    runner: &FloatRunner,
    images: &[Vec<u8>],
    method: RangeMethod,
) -> Result<Ranges, String> {
    if images.is_empty() {
        return Err("no calibration images".into());
    }
    let n = runner.outputs.len();
    let mut lo = vec![f32::INFINITY; n];
    let mut hi = vec![f32::NEG_INFINITY; n];
    for img in images {
        for (i, (v, _)) in runner.run(img)?.iter().enumerate() {
            for &x in v {
                if !x.is_finite() {
                    return Err(format!(
                        "the float model gives a non-finite value in '{}'",
                        runner.outputs[i]
                    ));
                }
                lo[i] = lo[i].min(x);
                hi[i] = hi[i].max(x);
            }
        }
    }
    if let RangeMethod::Percentile(p) = method {
        if !(p > 50.0 && p <= 100.0) {
            return Err(format!("percentile {p} must be in (50, 100]"));
        }
        let mut hist = vec![vec![0u64; HISTOGRAM_BINS]; n];
        let bin = |i: usize, x: f32| -> usize {
            let span = (hi[i] - lo[i]).max(f32::MIN_POSITIVE);
            (((x - lo[i]) / span) * HISTOGRAM_BINS as f32).clamp(0.0, (HISTOGRAM_BINS - 1) as f32)
                as usize
        };
        for img in images {
            for (i, (v, _)) in runner.run(img)?.iter().enumerate() {
                for &x in v {
                    hist[i][bin(i, x)] += 1;
                }
            }
        }
        for i in 0..n {
            let total: u64 = hist[i].iter().sum();
            let cut = ((1.0 - p / 100.0) * total as f64).floor() as u64;
            let width = (hi[i] - lo[i]) / HISTOGRAM_BINS as f32;
            // Lower edge: the first bin where more than `cut` values lie at or below it.
            let (mut acc, mut b_lo) = (0u64, 0usize);
            for (b, &c) in hist[i].iter().enumerate() {
                acc += c;
                if acc > cut {
                    b_lo = b;
                    break;
                }
            }
            let (mut acc, mut b_hi) = (0u64, HISTOGRAM_BINS - 1);
            for (b, &c) in hist[i].iter().enumerate().rev() {
                acc += c;
                if acc > cut {
                    b_hi = b;
                    break;
                }
            }
            let new_lo = lo[i] + b_lo as f32 * width;
            let new_hi = lo[i] + (b_hi + 1) as f32 * width;
            lo[i] = new_lo.max(lo[i]);
            hi[i] = new_hi.min(hi[i]);
        }
    }
    Ok(runner
        .outputs
        .iter()
        .enumerate()
        .map(|(i, name)| (name.clone(), (lo[i].min(0.0), hi[i].max(0.0))))
        .collect())
}
