//! Runs a validated model ([`ModelView`]) in one caller-provided arena.
//!
//! Memory: `arena` is `&mut [i8]` of exactly [`ModelView::arena_len`] elements:
//! `[0, activation_len)` holds the tensors at their planned offsets, and the remaining
//! [`ModelView::staging_len`] bytes receive each convolution's weights before it runs.
//! Why the arena is `i8` and why weights are staged: the nn kernels take `&[i8]`, and safe
//! Rust cannot view `&[u8]` as `&[i8]` (nor the reverse), so an `i8` arena lets the kernels
//! use it directly, while the blob's weight bytes (`&[u8]`) must be copied once per layer.
//! That copy is one pass over all weights per frame (e.g. 0.49 M bytes for a UNet-8),
//! negligible next to the multiply-accumulates (each weight is used `H * W` times).
//! Biases, multipliers, shifts and the exp table are read in place ([`crate::nn::I32s::Le`]).
//!
//! Each layer borrows its output buffer mutably and its input(s) immutably from the
//! activation region with `split_at_mut`; the validated plan guarantees they do not
//! overlap (see [`crate::model::blob`], "the arena rule"). A view whose bytes changed after
//! validation (an upset) cannot make this panic: every slice is taken with checked ranges
//! and every kernel re-checks its shapes; such a run returns an error or wrong numbers,
//! which is what [`ModelView::verify_crc`] before each frame is for.
//!
//! Input quantization ([`Input::Rgb`], model input mode [`INPUT_RGB_U8`]): the network's
//! real input is `x / 255` for a u8 channel value `x` (the paper's scaling), quantized with
//! scale `1/255` and zero point `-128`: `q = round(x / 255 / (1/255)) - 128 = x - 128`,
//! exact, with no rounding. The input tensor is dense HWC with the model's channel count.

use crate::error::{check_len, BufferKind, Error};
use crate::model::blob::{ModelError, ModelView, Op, INPUT_RGB_U8};
use crate::nn::concat::copy_channels;
use crate::nn::conv::{conv2d, Conv2d};
use crate::nn::head::argmax_confidence;
use crate::nn::pool::max_pool_2x2;
use crate::nn::requant::ChannelRequant;
use crate::nn::tensor::{Layout, TensorMut};
use crate::nn::upconv::{transpose_conv_2x2, TransposeConv2x2};

/// The network input.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// RGB (or any channel count the model has) u8 pixels, HWC, for a model with input
    /// mode [`INPUT_RGB_U8`]: quantized as `q = x - 128`.
    Rgb(&'a [u8]),
    /// The int8 input tensor itself, dense HWC at the model's input zero point.
    Int8(&'a [i8]),
}

fn run_err(e: Error) -> ModelError {
    ModelError::Run(e)
}

fn len_err(buffer: BufferKind, expected: usize, actual: usize) -> ModelError {
    ModelError::Run(Error::BufferLength {
        buffer,
        expected,
        actual,
    })
}

/// The output range `out` mutably and the input range `inp` immutably, if both lie in
/// `act` and do not overlap.
fn split<'b>(
    act: &'b mut [i8],
    out: (usize, usize),
    inp: (usize, usize),
) -> Option<(&'b mut [i8], &'b [i8])> {
    let (oo, ol) = out;
    let (io, il) = inp;
    let oe = oo.checked_add(ol)?;
    let ie = io.checked_add(il)?;
    if oe > act.len() || ie > act.len() {
        return None;
    }
    let (left, rest) = act.split_at_mut(oo);
    let (o, right) = rest.split_at_mut(ol);
    let (left, right): (&'b [i8], &'b [i8]) = (left, right);
    if ie <= oo {
        Some((o, left.get(io..ie)?))
    } else if io >= oe {
        Some((o, right.get(io - oe..ie - oe)?))
    } else {
        None
    }
}

/// Runs every layer of `view` on `input`, writing per-pixel classes and Q15 confidences
/// (`H * W` each, for the logits' `H x W`).
///
/// Errors: wrong buffer lengths ([`ModelError::Run`] with the buffer named), an input kind
/// the model does not take, and, only for a view whose bytes changed after validation,
/// whatever the re-checks find. Nothing panics.
pub fn run(
    view: &ModelView<'_>,
    input: Input<'_>,
    arena: &mut [i8],
    classes: &mut [u8],
    confidence: &mut [u16],
) -> Result<(), ModelError> {
    check_len(BufferKind::Scratch, view.arena_len(), arena.len()).map_err(run_err)?;
    let (act, staging) = arena.split_at_mut(view.activation_len().min(arena.len()));

    // The input tensor.
    let it = view.input();
    let (off, len) = view.footprint(it).ok_or(ModelError::InputOutput)?;
    let dst = act
        .get_mut(off..off.saturating_add(len))
        .ok_or(ModelError::InputOutput)?;
    match input {
        Input::Rgb(rgb) => {
            if view.input_mode() != INPUT_RGB_U8 {
                return Err(ModelError::InputOutput);
            }
            check_len(BufferKind::Rgb, len, rgb.len()).map_err(run_err)?;
            for (q, &x) in dst.iter_mut().zip(rgb) {
                // x - 128 in [-128, 127]: flipping the top bit is exactly that.
                *q = (x ^ 0x80) as i8;
            }
        }
        Input::Int8(x) => {
            check_len(BufferKind::NnInput, len, x.len()).map_err(run_err)?;
            dst.copy_from_slice(x);
        }
    }

    for i in 0..view.layer_count() {
        let l = view.layer(i)?;
        let bad = ModelError::Layer {
            layer: i as u16,
            fault: crate::model::blob::LayerFault::TensorId,
        };
        let a = view.tensor(l.inputs[0]).ok_or(bad)?;
        let a_fp = view.footprint(l.inputs[0]).ok_or(bad)?;
        if let Op::Head = l.op {
            let data = act.get(a_fp.0..a_fp.0.saturating_add(a_fp.1)).ok_or(bad)?;
            argmax_confidence(a.view(data), l.exp_table, classes, confidence).map_err(run_err)?;
            continue;
        }
        let o = view.tensor(l.output).ok_or(bad)?;
        let o_fp = view.footprint(l.output).ok_or(bad)?;
        let overlap = ModelError::Overlap {
            a: l.output,
            b: l.inputs[0],
        };
        match l.op {
            Op::Conv { .. } | Op::TransposeConv2x2 => {
                let n = l.weights.len();
                let have = staging.len();
                let w = staging
                    .get_mut(..n)
                    .ok_or(len_err(BufferKind::Weights, n, have))?;
                for (d, &s) in w.iter_mut().zip(l.weights) {
                    *d = s as i8;
                }
                let w: &[i8] = w;
                let (od, id) = split(act, o_fp, a_fp).ok_or(overlap)?;
                let (x, y) = (a.view(id), o.view_mut(od));
                let requant = ChannelRequant {
                    bias: l.bias,
                    multipliers: l.multipliers,
                    shifts: l.shifts,
                    act_min: l.act_min,
                    act_max: l.act_max,
                };
                match l.op {
                    Op::Conv { k } => conv2d(
                        &Conv2d {
                            kernel_size: k,
                            weights: w,
                            requant,
                        },
                        x,
                        y,
                    ),
                    _ => transpose_conv_2x2(
                        &TransposeConv2x2 {
                            weights: w,
                            requant,
                        },
                        x,
                        y,
                    ),
                }
                .map_err(run_err)?;
            }
            Op::MaxPool2x2 => {
                let (od, id) = split(act, o_fp, a_fp).ok_or(overlap)?;
                max_pool_2x2(a.view(id), o.view_mut(od)).map_err(run_err)?;
            }
            Op::Concat => {
                let mut at = 0usize;
                for &xi in &l.inputs {
                    let x = view.tensor(xi).ok_or(bad)?;
                    let c = x.shape().channels;
                    if x.parent != Some(l.output) {
                        // Not written in place: copy into the output's channel window.
                        let x_fp = view.footprint(xi).ok_or(bad)?;
                        let (od, id) = split(act, o_fp, x_fp)
                            .ok_or(ModelError::Overlap { a: l.output, b: xi })?;
                        let src = x.view(id);
                        let dst = TensorMut {
                            data: od,
                            layout: Layout::window(
                                x.shape(),
                                o.layout.stride,
                                o.layout.offset.saturating_add(at),
                            ),
                            zero_point: o.zero_point,
                        };
                        copy_channels(src, dst).map_err(run_err)?;
                    }
                    at = at.saturating_add(c);
                }
            }
            Op::Head => {}
        }
    }
    Ok(())
}
