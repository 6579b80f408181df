//! Float network + activation ranges -> int8 [`GraphDesc`], per the TensorFlow Lite int8
//! quantization specification.
//!
//! - Activations: asymmetric per tensor, `real = s (q - zp)`, `q` in `[-128, 127]`, the
//!   range widened to include 0, `s = (max - min) / 255`, `zp = round(-128 - min / s)`
//!   clamped to `[-128, 127]`.
//! - Model input: `x / 255` for u8 `x`, exactly `s = 1/255, zp = -128` (input mode RGB).
//! - Weights: symmetric per output channel, `s_w[c] = max |w[c]| / 127`,
//!   `q = round(w / s_w)` in `[-127, 127]` (an all-zero channel gets `s_w = 1`).
//! - Bias: int32, `round(b / (s_in s_w[c]))`, zero point 0.
//! - Requantization: `M = s_in s_w[c] / s_out` as a Q31 multiplier in `[2^30, 2^31)` and a
//!   shift (TFLite's `QuantizeMultiplier`: frexp, round, renormalise a rounded-up 2^31;
//!   a multiplier below `2^-32` becomes 0).
//! - Fused ReLU: the clamp is `[max(-128, zp_out), 127]` (real 0 is `zp_out`).
//! - Shared parameters where the spec requires them: a max-pool's input and output, and a
//!   concatenation's inputs and output, have the same scale and zero point (TFLite's
//!   restrictions for MAX_POOL_2D and CONCATENATION), so these ops move int8 values
//!   without requantizing. Tensors linked that way form one group, quantized over the
//!   union of the members' calibrated ranges. TRANSPOSE_CONV has no such restriction.
//! - Accumulator bound: each output channel's worst case `255 sum |q_w| + |bias|` must fit
//!   in int32, so a well-formed model never wraps (checked; the quantizer refuses otherwise).
//! - Head: the exp table `round(2^30 exp(-s_logits d))`, `d = 0..=255`, in f64.

use crate::blob_writer::{ConvParams, GraphDesc, LayerDesc, TensorDesc};
use crate::calibrate::Ranges;
use crate::heads;
use crate::onnx_import::{FloatLayer, FloatNet, FloatOp};
use regolith_core::model::{HeadInfo, HeadTask};

/// Quantization parameters and provenance of one tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorQuant {
    /// ONNX value name.
    pub name: String,
    /// Scale.
    pub scale: f64,
    /// Zero point.
    pub zero_point: i32,
    /// Height, width, channels.
    pub shape: [usize; 3],
    /// Calibrated range of this tensor alone (before grouping).
    pub range: (f32, f32),
}

/// What the report says of one layer.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerQuant {
    /// Op name (`conv3x3`, `conv1x1`, `upconv2x2`, `maxpool2x2`, `concat`, `head`).
    pub op: String,
    /// ONNX node names fused into it.
    pub nodes: Vec<String>,
    /// Input tensor ids.
    pub inputs: Vec<usize>,
    /// Output tensor id (the logits for the head).
    pub output: usize,
    /// Multiply-accumulates per frame.
    pub macs: u64,
    /// Bytes of int8 weights.
    pub weight_bytes: usize,
    /// Bytes of bias, multipliers and shifts (or the exp table).
    pub param_bytes: usize,
    /// Smallest and largest weight scale (convolutions).
    pub weight_scale: Option<(f64, f64)>,
}

/// The quantized network.
#[derive(Debug, Clone)]
pub struct Quantized {
    /// The graph the blob writer serialises.
    pub graph: GraphDesc,
    /// Per tensor id.
    pub tensors: Vec<TensorQuant>,
    /// Per layer of `graph` (the head last).
    pub layers: Vec<LayerQuant>,
}

/// Real multiplier -> (Q31 multiplier, shift), TFLite's `QuantizeMultiplier`.
pub fn quantize_multiplier(m: f64) -> Result<(i32, i32), String> {
    if !(m.is_finite() && m >= 0.0) {
        return Err(format!(
            "multiplier {m} is not a finite non-negative number"
        ));
    }
    if m == 0.0 {
        return Ok((0, 0));
    }
    // frexp: m = f 2^e, f in [0.5, 1).
    let mut e = m.log2().floor() as i32 + 1;
    let mut f = m / 2f64.powi(e);
    while f >= 1.0 {
        f /= 2.0;
        e += 1;
    }
    while f < 0.5 {
        f *= 2.0;
        e -= 1;
    }
    let mut q = (f * 2f64.powi(31)).round() as i64;
    if q == 1 << 31 {
        q /= 2;
        e += 1;
    }
    if e < regolith_core::quant::SHIFT_MIN {
        return Ok((0, 0));
    }
    if e > regolith_core::quant::SHIFT_MAX {
        return Err(format!("multiplier {m} is too large (shift {e})"));
    }
    Ok((q as i32, e))
}

/// The head's exp table for logits at scale `s`: `round(2^30 exp(-s d))`, `d = 0..=255`.
pub fn exp_table(s: f64) -> Vec<i32> {
    (0..256)
        .map(|d| ((1u64 << 30) as f64 * (-s * d as f64).exp()).round() as i32)
        .collect()
}

/// Asymmetric int8 parameters for the real range `[lo, hi]` (widened to include 0).
pub fn activation_params(lo: f32, hi: f32) -> (f64, i32) {
    let (lo, hi) = ((lo as f64).min(0.0), (hi as f64).max(0.0));
    let span = (hi - lo).max(1e-8);
    let scale = span / 255.0;
    let zp = (-128.0 - lo / scale).round().clamp(-128.0, 127.0) as i32;
    (scale, zp)
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Most height, width or channels of a tensor (the blob stores them as u16).
pub const MAX_DIMENSION: usize = u16::MAX as usize;

/// Tensor names and shapes (id 0 = the input, then one per layer output) and each
/// layer's `(input ids, output id)`.
struct Tensors {
    names: Vec<String>,
    shapes: Vec<[usize; 3]>,
    layer_io: Vec<(Vec<usize>, usize)>,
}

/// The output shape of layer `l` on input shapes `s` (and `t` for Concat), every
/// dimension in `1..=MAX_DIMENSION`.
fn layer_shape(l: &FloatLayer, s: [usize; 3], t: Option<[usize; 3]>) -> Result<[usize; 3], String> {
    let channels_match = |cin: usize| {
        if s[2] == cin {
            Ok(())
        } else {
            Err(format!(
                "{}: {} input channels, weights for {cin}",
                l.output, s[2]
            ))
        }
    };
    let shape = match &l.op {
        FloatOp::Conv { cout, cin, .. } => {
            channels_match(*cin)?;
            [s[0], s[1], *cout]
        }
        FloatOp::TransposeConv2x2 { cout, cin, .. } => {
            channels_match(*cin)?;
            // Refused below when above MAX_DIMENSION; s is at most MAX_DIMENSION.
            [2 * s[0], 2 * s[1], *cout]
        }
        FloatOp::MaxPool2x2 => {
            if !s[0].is_multiple_of(2) || !s[1].is_multiple_of(2) {
                return Err(format!(
                    "{}: max-pool of an odd size {}x{}",
                    l.output, s[0], s[1]
                ));
            }
            [s[0] / 2, s[1] / 2, s[2]]
        }
        FloatOp::Concat => {
            let t = t.ok_or_else(|| format!("{}: concatenation needs two inputs", l.output))?;
            if t[0] != s[0] || t[1] != s[1] {
                return Err(format!(
                    "{}: concatenation of {:?} and {:?}",
                    l.output, s, t
                ));
            }
            [s[0], s[1], s[2] + t[2]]
        }
    };
    check_shape(&l.output, shape)?;
    Ok(shape)
}

fn check_shape(name: &str, shape: [usize; 3]) -> Result<(), String> {
    if shape.iter().all(|&d| (1..=MAX_DIMENSION).contains(&d)) {
        Ok(())
    } else {
        Err(format!(
            "'{name}': shape {shape:?} (height, width, channels): each must be in 1..={MAX_DIMENSION}"
        ))
    }
}

/// Names, shapes and layer wiring of `net` for an `h x w` input.
fn tensors(net: &FloatNet, h: usize, w: usize) -> Result<Tensors, String> {
    let mut t = Tensors {
        names: vec![net.input.clone()],
        shapes: vec![[h, w, net.input_channels]],
        layer_io: Vec::new(),
    };
    check_shape(&net.input, t.shapes[0])?;
    for l in &net.layers {
        let ins: Vec<usize> = l
            .inputs
            .iter()
            .map(|n| {
                t.names
                    .iter()
                    .position(|x| x == n)
                    .ok_or_else(|| format!("value '{n}' is not known"))
            })
            .collect::<Result<_, _>>()?;
        let want = if matches!(l.op, FloatOp::Concat) {
            2
        } else {
            1
        };
        if ins.len() != want {
            return Err(format!(
                "{}: {} inputs, {want} expected",
                l.output,
                ins.len()
            ));
        }
        let shape = layer_shape(l, t.shapes[ins[0]], ins.get(1).map(|&i| t.shapes[i]))?;
        t.names.push(l.output.clone());
        t.shapes.push(shape);
        t.layer_io.push((ins, t.names.len() - 1));
    }
    Ok(t)
}

/// For each tensor, the representative of its group: tensors a max-pool or concatenation
/// links share quantization parameters (union-find).
fn share_groups(net: &FloatNet, t: &Tensors) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..t.names.len()).collect();
    for (l, (ins, out)) in net.layers.iter().zip(&t.layer_io) {
        if matches!(l.op, FloatOp::MaxPool2x2 | FloatOp::Concat) {
            for &i in ins {
                let (a, b) = (find(&mut parent, i), find(&mut parent, *out));
                parent[a] = b;
            }
        }
    }
    (0..t.names.len()).map(|x| find(&mut parent, x)).collect()
}

/// Scale and zero point of every tensor: the input's fixed ones, and for the others the
/// union of their group's calibrated ranges.
fn tensor_quants(
    t: &Tensors,
    group: &[usize],
    ranges: &Ranges,
) -> Result<Vec<TensorQuant>, String> {
    let n = t.names.len();
    let mut group_range = vec![(0f32, 0f32); n];
    let mut own = vec![(0f32, 0f32); n];
    for i in 1..n {
        let r = *ranges
            .get(&t.names[i])
            .ok_or_else(|| format!("no calibrated range for '{}'", t.names[i]))?;
        own[i] = r;
        let g = group[i];
        if g == group[0] {
            return Err(format!(
                "'{}' would have to share the fixed input quantization",
                t.names[i]
            ));
        }
        group_range[g] = (group_range[g].0.min(r.0), group_range[g].1.max(r.1));
    }
    let mut tensors = Vec::with_capacity(n);
    tensors.push(TensorQuant {
        name: t.names[0].clone(),
        scale: 1.0 / 255.0,
        zero_point: -128,
        shape: t.shapes[0],
        range: (0.0, 1.0),
    });
    for i in 1..n {
        let (scale, zero_point) =
            activation_params(group_range[group[i]].0, group_range[group[i]].1);
        tensors.push(TensorQuant {
            name: t.names[i].clone(),
            scale,
            zero_point,
            shape: t.shapes[i],
            range: own[i],
        });
    }
    Ok(tensors)
}

/// Multiply-accumulates of a layer with `positions` output (or input) pixels, `taps`
/// weights per output channel and `cout` channels (checked).
fn macs(positions: usize, taps: usize, cout: usize) -> Result<u64, String> {
    (positions as u64)
        .checked_mul(taps as u64)
        .and_then(|m| m.checked_mul(cout as u64))
        .ok_or_else(|| "multiply-accumulate count overflows u64".into())
}

/// The int8 layer and its report row for float layer `l`.
fn quantize_layer(
    l: &FloatLayer,
    ins: &[usize],
    out: usize,
    tensors: &[TensorQuant],
) -> Result<(LayerDesc, LayerQuant), String> {
    let (inp, o) = (&tensors[ins[0]], &tensors[out]);
    let mut row = LayerQuant {
        op: String::new(),
        nodes: l.nodes.clone(),
        inputs: ins.to_vec(),
        output: out,
        macs: 0,
        weight_bytes: 0,
        param_bytes: 0,
        weight_scale: None,
    };
    let node = l.nodes.first().map(String::as_str).unwrap_or("?");
    let desc = match &l.op {
        FloatOp::Conv {
            k,
            cout,
            cin,
            weights,
            bias,
            relu,
        } => {
            let taps = k.checked_mul(*k).and_then(|kk| kk.checked_mul(*cin));
            let taps = taps.ok_or_else(|| format!("{node}: weight count overflows"))?;
            let (params, ws) = conv_params(weights, bias, *cout, taps, inp.scale, o, *relu)
                .map_err(|e| format!("{node}: {e}"))?;
            row.op = format!("conv{k}x{k}");
            row.macs = macs(o.shape[0] * o.shape[1], taps, *cout)?;
            conv_report(&mut row, &params, ws);
            LayerDesc::Conv {
                k: *k,
                input: ins[0],
                output: out,
                params,
            }
        }
        FloatOp::TransposeConv2x2 {
            cout,
            cin,
            weights,
            bias,
            relu,
        } => {
            let taps = cin
                .checked_mul(4)
                .ok_or_else(|| format!("{node}: weight count overflows"))?;
            let (params, ws) = conv_params(weights, bias, *cout, taps, inp.scale, o, *relu)
                .map_err(|e| format!("{node}: {e}"))?;
            row.op = "upconv2x2".into();
            row.macs = macs(inp.shape[0] * inp.shape[1], taps, *cout)?;
            conv_report(&mut row, &params, ws);
            LayerDesc::TransposeConv2x2 {
                input: ins[0],
                output: out,
                params,
            }
        }
        FloatOp::MaxPool2x2 => {
            row.op = "maxpool2x2".into();
            LayerDesc::MaxPool2x2 {
                input: ins[0],
                output: out,
            }
        }
        FloatOp::Concat => {
            row.op = "concat".into();
            LayerDesc::Concat {
                inputs: [ins[0], ins[1]],
                output: out,
            }
        }
    };
    Ok((desc, row))
}

/// A convolution's report figures: weight bytes, 3 x 4 parameter bytes per output
/// channel (bias, multiplier, shift) and its weight-scale range.
fn conv_report(row: &mut LayerQuant, p: &ConvParams, ws: (f64, f64)) {
    row.weight_bytes = p.weights.len();
    row.param_bytes = 12 * p.bias.len();
    row.weight_scale = Some(ws);
}

/// The head on window `w` of the logits tensor (of `channels` channels), and its report row.
fn head(
    net: &FloatNet,
    logits: usize,
    channels: usize,
    s: f64,
    w: &HeadInfo,
) -> Result<(LayerDesc, LayerQuant), String> {
    let exp_table = exp_table(s);
    let row = LayerQuant {
        op: match w.task {
            HeadTask::Unspecified => "head".into(),
            t => format!("head:{t}"),
        },
        nodes: if net.softmax {
            vec!["Softmax".into()]
        } else {
            vec![]
        },
        inputs: vec![logits],
        output: logits,
        macs: 0,
        weight_bytes: 0,
        param_bytes: 4 * exp_table.len(),
        weight_scale: None,
    };
    Ok((
        LayerDesc::Head {
            input: logits,
            exp_table,
            head: heads::repr(w, channels)?,
        },
        row,
    ))
}

/// Quantizes `net` for an `h x w` input with the calibrated `ranges`.
pub fn quantize(net: &FloatNet, h: usize, w: usize, ranges: &Ranges) -> Result<Quantized, String> {
    let t = tensors(net, h, w)?;
    let group = share_groups(net, &t);
    let tensors = tensor_quants(&t, &group, ranges)?;
    let mut layers = Vec::new();
    let mut report = Vec::new();
    for (l, (ins, out)) in net.layers.iter().zip(&t.layer_io) {
        let (desc, row) = quantize_layer(l, ins, *out, &tensors)?;
        layers.push(desc);
        report.push(row);
    }
    let logits = t.names.len() - 1;
    let channels = tensors[logits].shape[2];
    for w in heads::windows(&net.heads, channels)? {
        let (desc, row) = head(net, logits, channels, tensors[logits].scale, &w)?;
        layers.push(desc);
        report.push(row);
    }
    let graph = GraphDesc {
        tensors: tensors
            .iter()
            .map(|t| TensorDesc {
                shape: t.shape,
                zero_point: t.zero_point,
            })
            .collect(),
        layers,
        input: 0,
        output: logits,
        input_mode: regolith_core::model::blob::INPUT_RGB_U8,
    };
    Ok(Quantized {
        graph,
        tensors,
        layers: report,
    })
}

/// Per-channel weights, bias and requantization of one convolution.
fn conv_params(
    weights: &[f32],
    bias: &[f32],
    cout: usize,
    per_out: usize,
    s_in: f64,
    out: &TensorQuant,
    relu: bool,
) -> Result<(ConvParams, (f64, f64)), String> {
    let mut p = ConvParams {
        weights: Vec::with_capacity(weights.len()),
        bias: Vec::with_capacity(cout),
        multipliers: Vec::with_capacity(cout),
        shifts: Vec::with_capacity(cout),
        act_min: if relu { out.zero_point.max(-128) } else { -128 },
        act_max: 127,
    };
    if cout.checked_mul(per_out) != Some(weights.len()) || bias.len() != cout {
        return Err(format!(
            "{} weights and {} biases for {cout} output channels of {per_out} weights",
            weights.len(),
            bias.len()
        ));
    }
    let (mut ws_lo, mut ws_hi) = (f64::INFINITY, 0f64);
    for (c, wc) in weights.chunks_exact(per_out.max(1)).enumerate().take(cout) {
        let amax = wc.iter().fold(0f64, |m, &x| m.max((x as f64).abs()));
        let s_w = if amax > 0.0 { amax / 127.0 } else { 1.0 };
        ws_lo = ws_lo.min(s_w);
        ws_hi = ws_hi.max(s_w);
        let mut abs_sum = 0i64;
        for &x in wc {
            let q = (x as f64 / s_w).round().clamp(-127.0, 127.0) as i8;
            abs_sum += (q as i64).abs();
            p.weights.push(q);
        }
        let bq = (bias[c] as f64 / (s_in * s_w)).round();
        if bq.abs() >= 2f64.powi(31) {
            return Err(format!(
                "channel {c}: bias {} does not fit in int32 at scale {}",
                bias[c],
                s_in * s_w
            ));
        }
        let bq = bq as i64;
        if 255 * abs_sum + bq.abs() > i32::MAX as i64 {
            return Err(format!("channel {c}: the int32 accumulator could overflow"));
        }
        p.bias.push(bq as i32);
        let (m, sh) = quantize_multiplier(s_in * s_w / out.scale)?;
        p.multipliers.push(m);
        p.shifts.push(sh);
    }
    Ok((p, (ws_lo, ws_hi)))
}
