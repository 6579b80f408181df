//! Naive references of the int8 kernels in `regolith_core::nn` and of the requantization
//! primitives in `regolith_core::quant`, written from the TFLite int8 specification and
//! sharing no code with the core.
//!
//! - Primitives: exact 128-bit models of their mathematical definitions (not of gemmlowp's
//!   bit tricks): `SaturatingRoundingDoublingHighMul(a, b) = sat(round_half_up(2ab / 2^32))`,
//!   `RoundingDivideByPOT(x, e) = round_half_away(x / 2^e)`.
//! - Kernels: plain nested loops over dense HWC tensors, i64 accumulation, requantization
//!   spelled out. Where TFLite computes in int32 (accumulator, left shift, zero-point
//!   addition) the value is reduced modulo 2^32 as Regolith documents.
//! - The head: argmax, the integer confidence formula, and the real softmax in f64; and
//!   the offline exp table builder.

/// A dense HWC int8 tensor with its zero point.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QTensor {
    /// Rows.
    pub h: usize,
    /// Columns.
    pub w: usize,
    /// Channels.
    pub c: usize,
    /// `h * w * c` values, element `(y, x, ch)` at `(y * w + x) * c + ch`.
    pub data: Vec<i8>,
    /// Zero point.
    pub zp: i32,
}

impl QTensor {
    /// Element `(y, x, ch)`.
    pub fn at(&self, y: usize, x: usize, ch: usize) -> i8 {
        self.data[(y * self.w + x) * self.c + ch]
    }
}

/// Per-output-channel parameters: bias, Q31 multiplier, shift; the activation clamp.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelParams {
    /// Bias per channel.
    pub bias: Vec<i32>,
    /// Multiplier per channel.
    pub multiplier: Vec<i32>,
    /// Shift per channel (positive = left).
    pub shift: Vec<i32>,
    /// Lower clamp.
    pub act_min: i32,
    /// Upper clamp.
    pub act_max: i32,
}

// ---------------------------------------------------------------------------------------
// Primitives, exact in i128
// ---------------------------------------------------------------------------------------

/// `floor(n / d)` for `d > 0`.
fn floor_div(n: i128, d: i128) -> i128 {
    n.div_euclid(d)
}

/// Reduces to int32 modulo 2^32 (two's complement).
pub fn wrap_i32(v: i128) -> i32 {
    (v.rem_euclid(1i128 << 32) as u32) as i32
}

/// `SaturatingRoundingDoublingHighMul`: the high 32 bits of `2 a b`, rounded to nearest
/// with ties toward +infinity, saturated to the int32 range.
pub fn srdhm_exact(a: i32, b: i32) -> i32 {
    let two_ab = 2 * a as i128 * b as i128;
    let q = floor_div(two_ab + (1i128 << 31), 1i128 << 32);
    q.clamp(i32::MIN as i128, i32::MAX as i128) as i32
}

/// `RoundingDivideByPOT`: `x / 2^e` rounded to nearest, ties away from zero, for `e >= 0`;
/// `e < 0` is taken as 0 (Regolith's documented extension).
pub fn rdbpot_exact(x: i32, e: i32) -> i32 {
    if e <= 0 {
        return x;
    }
    let e = e.min(100) as u32;
    let d = 1i128 << e;
    let n = x as i128;
    let q = floor_div(2 * n.abs() + d, 2 * d);
    (if n < 0 { -q } else { q }) as i32
}

/// `MultiplyByQuantizedMultiplier(x, m, shift)` from its definition:
/// `RDBPOT(SRDHM(wrap32(x * 2^max(shift,0)), m), max(-shift, 0))`.
pub fn mbqm_exact(x: i32, m: i32, shift: i32) -> i32 {
    let left = shift.clamp(0, 64) as u32;
    let right = if shift < 0 {
        (-(shift as i64)).min(100) as i32
    } else {
        0
    };
    let shifted = wrap_i32(x as i128 * (1i128 << left));
    rdbpot_exact(srdhm_exact(shifted, m), right)
}

/// TFLite's output stage on an exact accumulator (bias included): int32 accumulator
/// (mod 2^32), multiplier, `+ zp` (mod 2^32), clamp.
pub fn requantize_ref(acc: i64, m: i32, shift: i32, zp: i32, lo: i32, hi: i32) -> i8 {
    let acc32 = wrap_i32(acc as i128);
    let scaled = mbqm_exact(acc32, m, shift);
    let with_zp = wrap_i32(scaled as i128 + zp as i128);
    with_zp.max(lo).min(hi) as i8
}

// ---------------------------------------------------------------------------------------
// Kernels
// ---------------------------------------------------------------------------------------

/// Convolution `k x k`, stride 1, padding `(k - 1) / 2` with the input zero point;
/// `weights[o][ky][kx][i]`.
pub fn conv2d_ref(
    input: &QTensor,
    weights: &[i8],
    k: usize,
    out_c: usize,
    p: &ChannelParams,
    out_zp: i32,
) -> QTensor {
    let pad = (k / 2) as i64;
    let mut data = Vec::with_capacity(input.h * input.w * out_c);
    for oy in 0..input.h {
        for ox in 0..input.w {
            for o in 0..out_c {
                let mut acc: i64 = 0;
                for ky in 0..k {
                    for kx in 0..k {
                        let iy = oy as i64 + ky as i64 - pad;
                        let ix = ox as i64 + kx as i64 - pad;
                        for i in 0..input.c {
                            // Outside the image the input is the zero point: (q - zp) = 0.
                            let q =
                                if iy < 0 || ix < 0 || iy >= input.h as i64 || ix >= input.w as i64
                                {
                                    input.zp as i64
                                } else {
                                    input.at(iy as usize, ix as usize, i) as i64
                                };
                            let wv = weights[((o * k + ky) * k + kx) * input.c + i] as i64;
                            acc += (q - input.zp as i64) * wv;
                        }
                    }
                }
                acc += p.bias[o] as i64;
                data.push(requantize_ref(
                    acc,
                    p.multiplier[o],
                    p.shift[o],
                    out_zp,
                    p.act_min,
                    p.act_max,
                ));
            }
        }
    }
    QTensor {
        h: input.h,
        w: input.w,
        c: out_c,
        data,
        zp: out_zp,
    }
}

/// Transposed convolution 2x2 stride 2, written as the scatter of the definition: every
/// input pixel adds `w[o][ky][kx][i] (q - zp)` into output `(2y + ky, 2x + kx, o)`.
pub fn transpose_conv_2x2_ref(
    input: &QTensor,
    weights: &[i8],
    out_c: usize,
    p: &ChannelParams,
    out_zp: i32,
) -> QTensor {
    let (oh, ow) = (2 * input.h, 2 * input.w);
    let mut acc = vec![0i64; oh * ow * out_c];
    for y in 0..input.h {
        for x in 0..input.w {
            for i in 0..input.c {
                let q = input.at(y, x, i) as i64 - input.zp as i64;
                for ky in 0..2 {
                    for kx in 0..2 {
                        for o in 0..out_c {
                            let wv = weights[((o * 2 + ky) * 2 + kx) * input.c + i] as i64;
                            acc[((2 * y + ky) * ow + 2 * x + kx) * out_c + o] += q * wv;
                        }
                    }
                }
            }
        }
    }
    let data = acc
        .iter()
        .enumerate()
        .map(|(j, &a)| {
            let o = j % out_c;
            requantize_ref(
                a + p.bias[o] as i64,
                p.multiplier[o],
                p.shift[o],
                out_zp,
                p.act_min,
                p.act_max,
            )
        })
        .collect();
    QTensor {
        h: oh,
        w: ow,
        c: out_c,
        data,
        zp: out_zp,
    }
}

/// Max-pool 2x2 stride 2, floor of odd sizes.
pub fn max_pool_2x2_ref(input: &QTensor) -> QTensor {
    let (oh, ow) = (input.h / 2, input.w / 2);
    let mut data = Vec::new();
    for oy in 0..oh {
        for ox in 0..ow {
            for ch in 0..input.c {
                let mut m = i8::MIN;
                for dy in 0..2 {
                    for dx in 0..2 {
                        m = m.max(input.at(2 * oy + dy, 2 * ox + dx, ch));
                    }
                }
                data.push(m);
            }
        }
    }
    QTensor {
        h: oh,
        w: ow,
        c: input.c,
        data,
        zp: input.zp,
    }
}

/// `[a | b]` along channels.
pub fn concat_ref(a: &QTensor, b: &QTensor) -> QTensor {
    let mut data = Vec::new();
    for y in 0..a.h {
        for x in 0..a.w {
            for ch in 0..a.c {
                data.push(a.at(y, x, ch));
            }
            for ch in 0..b.c {
                data.push(b.at(y, x, ch));
            }
        }
    }
    QTensor {
        h: a.h,
        w: a.w,
        c: a.c + b.c,
        data,
        zp: a.zp,
    }
}

// ---------------------------------------------------------------------------------------
// Head
// ---------------------------------------------------------------------------------------

/// The exp table for logits at `scale`: `round(2^30 exp(-scale d))`, `d = 0..=255`.
pub fn exp_table_q30(scale: f64) -> Vec<i32> {
    (0..256)
        .map(|d| ((-(scale * d as f64)).exp() * (1u64 << 30) as f64).round() as i32)
        .collect()
}

/// Index of the largest logit, the first on ties.
pub fn argmax_ref(logits: &[i8]) -> usize {
    let mut best = 0;
    for (i, &v) in logits.iter().enumerate() {
        if v > logits[best] {
            best = i;
        }
    }
    best
}

/// The integer confidence formula: `round_half_up(2^15 table[0] / sum_c table[x_m - x_c])`
/// computed in u128.
pub fn confidence_int_ref(logits: &[i8], table: &[i32]) -> u16 {
    let m = logits[argmax_ref(logits)];
    let sum: u128 = logits
        .iter()
        .map(|&v| table[(m as i32 - v as i32) as usize] as u128)
        .sum();
    let num = (table[0] as u128) << 15;
    floor_div((2 * num + sum) as i128, (2 * sum) as i128) as u16
}

/// Real softmax of the dequantized logits `scale * (x - zp)` (the zero point cancels).
pub fn softmax_f64(logits: &[i8], scale: f64) -> Vec<f64> {
    let m = logits.iter().copied().max().unwrap_or(0) as f64;
    let e: Vec<f64> = logits
        .iter()
        .map(|&v| (scale * (v as f64 - m)).exp())
        .collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|x| x / s).collect()
}

// ---------------------------------------------------------------------------------------
// Layout helpers for the suites
// ---------------------------------------------------------------------------------------

/// Places a dense tensor's values into channels `offset..offset + c` of a buffer with
/// `stride` channels per pixel; the other channels hold `fill(index)`.
pub fn to_window(
    t: &QTensor,
    stride: usize,
    offset: usize,
    mut fill: impl FnMut(usize) -> i8,
) -> Vec<i8> {
    let mut buf: Vec<i8> = (0..t.h * t.w * stride).map(&mut fill).collect();
    for p in 0..t.h * t.w {
        for ch in 0..t.c {
            buf[p * stride + offset + ch] = t.data[p * t.c + ch];
        }
    }
    buf
}

/// The dense values of channels `offset..offset + c` of a windowed buffer.
pub fn from_window(buf: &[i8], pixels: usize, c: usize, stride: usize, offset: usize) -> Vec<i8> {
    let mut out = Vec::with_capacity(pixels * c);
    for p in 0..pixels {
        out.extend_from_slice(&buf[p * stride + offset..p * stride + offset + c]);
    }
    out
}
