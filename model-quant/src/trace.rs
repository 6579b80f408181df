//! The int8 network run layer by layer with direct `regolith_core::nn` calls, every tensor
//! in its own dense `Vec` (no arena, no windows, no staging): the quantizer's view of each
//! intermediate tensor (for the report's SQNR), and an engine-independent composition the
//! tests compare [`regolith_core::model::engine::run`] against.

use crate::blob_writer::{ConvParams, GraphDesc, LayerDesc};
use regolith_core::error::{ConfigError, Error};
use regolith_core::model::HeadInfo;
use regolith_core::nn::{
    argmax_confidence, concat_channels, conv2d, max_pool_2x2, transpose_conv_2x2, ChannelRequant,
    Conv2d, I32s, Shape, TensorMut, TensorRef, TransposeConv2x2,
};

/// Everything one run computes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Trace {
    /// Class per pixel of the logits, per head (head-major, as the engine writes them).
    pub classes: Vec<u8>,
    /// Q15 confidence per pixel, per head.
    pub confidence: Vec<u16>,
    /// Every tensor, by id, dense HWC.
    pub tensors: Vec<Vec<i8>>,
}

fn requant(p: &ConvParams) -> ChannelRequant<'_> {
    ChannelRequant {
        bias: I32s::Native(&p.bias),
        multipliers: I32s::Native(&p.multipliers),
        shifts: I32s::Native(&p.shifts),
        act_min: p.act_min,
        act_max: p.act_max,
    }
}

/// Runs `g` on RGB u8 `rgb` (HWC, the model's input mode RGB), one dense `Vec` per tensor:
/// returns per-pixel classes, Q15 confidences and every tensor (by id).
pub fn run_all(g: &GraphDesc, rgb: &[u8]) -> Result<Trace, Error> {
    let shape = |t: usize| {
        let [h, w, c] = g.tensors[t].shape;
        Shape::new(h, w, c)
    };
    let zp = |t: usize| g.tensors[t].zero_point;
    let mut bufs: Vec<Vec<i8>> = g
        .tensors
        .iter()
        .map(|t| vec![0i8; t.shape[0] * t.shape[1] * t.shape[2]])
        .collect();
    if rgb.len() != bufs[g.input].len() {
        return Err(ConfigError::TensorShape.into());
    }
    bufs[g.input] = rgb.iter().map(|&x| (x as i32 - 128) as i8).collect();
    let (h, w) = (g.tensors[g.output].shape[0], g.tensors[g.output].shape[1]);
    let mut classes = Vec::new();
    let mut conf = Vec::new();
    for l in &g.layers {
        match l {
            LayerDesc::Conv {
                k,
                input,
                output,
                params,
            } => {
                let mut out = vec![0i8; bufs[*output].len()];
                let c = Conv2d {
                    kernel_size: *k,
                    weights: &params.weights,
                    requant: requant(params),
                };
                conv2d(
                    &c,
                    TensorRef::dense(&bufs[*input], shape(*input), zp(*input)),
                    TensorMut::dense(&mut out, shape(*output), zp(*output)),
                )?;
                bufs[*output] = out;
            }
            LayerDesc::TransposeConv2x2 {
                input,
                output,
                params,
            } => {
                let mut out = vec![0i8; bufs[*output].len()];
                let c = TransposeConv2x2 {
                    weights: &params.weights,
                    requant: requant(params),
                };
                transpose_conv_2x2(
                    &c,
                    TensorRef::dense(&bufs[*input], shape(*input), zp(*input)),
                    TensorMut::dense(&mut out, shape(*output), zp(*output)),
                )?;
                bufs[*output] = out;
            }
            LayerDesc::MaxPool2x2 { input, output } => {
                let mut out = vec![0i8; bufs[*output].len()];
                max_pool_2x2(
                    TensorRef::dense(&bufs[*input], shape(*input), zp(*input)),
                    TensorMut::dense(&mut out, shape(*output), zp(*output)),
                )?;
                bufs[*output] = out;
            }
            LayerDesc::Concat { inputs, output } => {
                let mut out = vec![0i8; bufs[*output].len()];
                concat_channels(
                    TensorRef::dense(&bufs[inputs[0]], shape(inputs[0]), zp(inputs[0])),
                    TensorRef::dense(&bufs[inputs[1]], shape(inputs[1]), zp(inputs[1])),
                    TensorMut::dense(&mut out, shape(*output), zp(*output)),
                )?;
                bufs[*output] = out;
            }
            LayerDesc::Head {
                input,
                exp_table,
                head,
            } => {
                // The head's window copied out dense, so this does not rely on the
                // kernels' window layouts.
                let c = shape(*input).channels;
                let win = HeadInfo::resolve(head.task, head.first_channel, head.classes, c);
                if win.classes == 0 || win.end() > c {
                    return Err(ConfigError::TensorShape.into());
                }
                let logits: Vec<i8> = bufs[*input]
                    .chunks(c)
                    .flat_map(|px| px[win.first_channel..win.end()].iter().copied())
                    .collect();
                let mut cl = vec![0u8; h * w];
                let mut cf = vec![0u16; h * w];
                argmax_confidence(
                    TensorRef::dense(&logits, Shape::new(h, w, win.classes), zp(*input)),
                    I32s::Native(exp_table),
                    &mut cl,
                    &mut cf,
                )?;
                classes.extend(cl);
                conf.extend(cf);
            }
        }
    }
    Ok(Trace {
        classes,
        confidence: conf,
        tensors: bufs,
    })
}
