//! Every int8 kernel of `regolith_core::nn` bit-exact against the naive references of
//! `regolith_verify::nn_reference`, over random shapes (H, W 1..=9, C 1..=16), values,
//! weights (incl. -127/127 and -128), zero points (incl. -128/127), per-channel multipliers
//! (incl. 0, 2^30, 2^31 - 1) and shifts (-31..=30), biases up to the full i32 range,
//! activation ranges (none, ReLU, random), parameters as native `i32` or little-endian
//! bytes, and dense or channel-window layouts of input and output (the elements of the
//! output buffer outside its window must be left untouched).

use std::cell::Cell;

use proptest::prelude::*;
use proptest::test_runner::TestCaseResult;
mod common;
use common::run;
use regolith_core::nn::concat::{concat_channels, copy_channels};
use regolith_core::nn::conv::{conv2d, conv2d_macs, Conv2d};
use regolith_core::nn::conv_tiled::{
    conv2d_packed, conv2d_packed_lanes, conv2d_packed_portable, PackedConv2d,
};
use regolith_core::nn::panel::{pack_conv_weights, packed_len};
use regolith_core::nn::pool::max_pool_2x2;
use regolith_core::nn::upconv::{
    transpose_conv_2x2, transpose_conv_2x2_gather, transpose_conv_2x2_lanes,
    transpose_conv_2x2_macs, transpose_conv_2x2_portable, TransposeConv2x2,
};
use regolith_core::nn::{ChannelRequant, I32s, Layout, Shape, TensorMut, TensorRef};
use regolith_verify::nn_reference::{
    concat_ref, conv2d_ref, from_window, max_pool_2x2_ref, to_window, transpose_conv_2x2_ref,
    ChannelParams, QTensor,
};

// ---------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------

fn zero_point() -> impl Strategy<Value = i32> {
    prop_oneof![6 => -128i32..=127, 1 => Just(-128), 1 => Just(127), 1 => Just(0)]
}

fn act_value() -> impl Strategy<Value = i8> {
    prop_oneof![6 => any::<i8>(), 1 => Just(-128i8), 1 => Just(127i8)]
}

fn weight() -> impl Strategy<Value = i8> {
    prop_oneof![12 => -127i8..=127, 2 => Just(-127i8), 2 => Just(127i8), 1 => Just(-128i8)]
}

fn tensor(h: usize, w: usize, c: usize) -> impl Strategy<Value = QTensor> {
    (
        prop::collection::vec(act_value(), h * w * c),
        zero_point(),
        // Occasionally a narrow value range, so that equal values (max-pool ties) occur.
        prop::bool::weighted(0.2),
    )
        .prop_map(move |(mut data, zp, narrow)| {
            if narrow {
                for v in &mut data {
                    *v = (*v as i32 % 3 + zp.clamp(-125, 125)) as i8;
                }
            }
            QTensor { h, w, c, data, zp }
        })
}

/// Extra channels around a tensor in its buffer: `(stride - c, offset)`; dense 60 %.
fn window() -> impl Strategy<Value = (usize, usize)> {
    prop_oneof![
        3 => Just((0usize, 0usize)),
        2 => (1usize..=4).prop_flat_map(|extra| (Just(extra), 0..=extra)),
    ]
}

/// How an activation clamp is drawn.
#[derive(Debug, Clone, Copy)]
enum Act {
    None,
    Relu,
    Range(i32, i32),
}

fn act() -> impl Strategy<Value = Act> {
    prop_oneof![
        2 => Just(Act::None),
        2 => Just(Act::Relu),
        1 => (-128i32..=127, -128i32..=127).prop_map(|(a, b)| Act::Range(a.min(b), a.max(b))),
    ]
}

fn act_range(a: Act, zp_out: i32) -> (i32, i32) {
    match a {
        Act::None => (-128, 127),
        Act::Relu => (zp_out, 127),
        Act::Range(lo, hi) => (lo, hi),
    }
}

/// Per-channel parameters for accumulators of `k` products. Half of the cases are "tame":
/// small biases and shifts matched to the accumulator's spread (about `sqrt(k) 128^2 / 3`),
/// so outputs spread over the int8 range and the rounding, not the clamp, decides them.
/// The other half draw from the whole valid ranges and their ends.
fn channel_params(n: usize, k: usize) -> impl Strategy<Value = (Vec<i32>, Vec<i32>, Vec<i32>)> {
    let spread = (k as f64).sqrt() * 5500.0;
    // multiplier in [0.5, 1) times 2^shift ~ 40 / spread.
    let base = (40.0 / spread).log2().round() as i32 + 1;
    let tame_bias = (spread as i32).max(1);
    let tame = (
        prop::collection::vec(-tame_bias..=tame_bias, n),
        prop::collection::vec((1i32 << 30)..=i32::MAX, n),
        prop::collection::vec((base - 1)..=(base + 1), n),
    );
    let bias = prop_oneof![
        4 => -50_000i32..50_000,
        2 => -(1i32 << 24)..(1 << 24),
        1 => any::<i32>(),
        1 => prop_oneof![Just(i32::MIN), Just(i32::MAX), Just(1 << 30), Just(-(1 << 30))],
    ];
    let mult = prop_oneof![
        6 => (1i32 << 30)..=i32::MAX,
        1 => Just(1 << 30),
        1 => Just(i32::MAX),
        1 => Just(0),
    ];
    let shift = prop_oneof![
        8 => -18i32..=-4,
        2 => -31i32..=30,
        1 => Just(-31),
        1 => Just(30),
        1 => Just(0),
    ];
    let wild = (
        prop::collection::vec(bias, n),
        prop::collection::vec(mult, n),
        prop::collection::vec(shift, n),
    );
    prop_oneof![tame, wild]
}

fn le_bytes(v: &[i32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The kernel's per-channel parameters, read natively or from little-endian bytes (as a
/// model blob holds them).
fn channel_requant<'a>(
    le: bool,
    native: (&'a [i32], &'a [i32], &'a [i32]),
    bytes: (&'a [u8], &'a [u8], &'a [u8]),
    (act_min, act_max): (i32, i32),
) -> ChannelRequant<'a> {
    let pick = |n: &'a [i32], b: &'a [u8]| if le { I32s::Le(b) } else { I32s::Native(n) };
    ChannelRequant {
        bias: pick(native.0, bytes.0),
        multipliers: pick(native.1, bytes.1),
        shifts: pick(native.2, bytes.2),
        act_min,
        act_max,
    }
}

/// Output buffer fill outside the window, recognisable and position-dependent.
fn fill(i: usize) -> i8 {
    (i.wrapping_mul(37) % 251) as i8
}

thread_local! {
    /// (outputs strictly inside the activation range, all outputs) of this test's thread.
    static SPREAD: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
}

/// Records how many reference outputs fell strictly inside `(lo, hi)`: a suite whose
/// outputs were all clamped would test the clamp and not the rounding.
fn note_spread(values: &[i8], lo: i32, hi: i32) {
    let inside = values
        .iter()
        .filter(|&&v| (v as i32) > lo && (v as i32) < hi)
        .count() as u64;
    SPREAD.with(|s| {
        let (a, b) = s.get();
        s.set((a + inside, b + values.len() as u64));
    });
}

/// Asserts that at least `min` of this thread's outputs were unclamped, and reports it.
fn assert_spread(name: &str, min: f64) {
    let (a, b) = SPREAD.with(|s| s.get());
    let f = a as f64 / b.max(1) as f64;
    println!(
        "{name}: {:.1} % of {b} outputs strictly inside the activation range",
        100.0 * f
    );
    assert!(
        f >= min,
        "{name}: only {:.1} % unclamped outputs",
        100.0 * f
    );
}

/// Checks the windowed output buffer: window equals `want`, the rest is the fill.
fn check_output(buf: &[i8], want: &QTensor, stride: usize, offset: usize) -> TestCaseResult {
    let got = from_window(buf, want.h * want.w, want.c, stride, offset);
    prop_assert_eq!(&got, &want.data, "window values");
    for (i, &v) in buf.iter().enumerate() {
        let ch = i % stride;
        if ch < offset || ch >= offset + want.c {
            prop_assert_eq!(v, fill(i), "element {} outside the window was written", i);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Convolution
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct ConvCase {
    k: usize,
    input: QTensor,
    out_c: usize,
    weights: Vec<i8>,
    params: (Vec<i32>, Vec<i32>, Vec<i32>),
    act: Act,
    out_zp: i32,
    in_win: (usize, usize),
    out_win: (usize, usize),
    le: bool,
}

fn conv_case(kernels: Vec<usize>) -> impl Strategy<Value = ConvCase> {
    conv_case_sized((1, 9), (1, 9), (1, 16), (1, 16), kernels)
}

/// [`conv_case`] with the given inclusive ranges of height, width, input and output
/// channels.
fn conv_case_sized(
    h: (usize, usize),
    w: (usize, usize),
    cin: (usize, usize),
    cout: (usize, usize),
    kernels: Vec<usize>,
) -> impl Strategy<Value = ConvCase> {
    (
        h.0..=h.1,
        w.0..=w.1,
        cin.0..=cin.1,
        cout.0..=cout.1,
        prop::sample::select(kernels),
    )
        .prop_flat_map(|(h, w, cin, cout, k)| {
            (
                tensor(h, w, cin),
                prop::collection::vec(weight(), cout * k * k * cin),
                channel_params(cout, k * k * cin),
                act(),
                zero_point(),
                window(),
                window(),
                any::<bool>(),
            )
                .prop_map(
                    move |(input, weights, params, act, out_zp, in_win, out_win, le)| ConvCase {
                        k,
                        input,
                        out_c: cout,
                        weights,
                        params,
                        act,
                        out_zp,
                        in_win,
                        out_win,
                        le,
                    },
                )
        })
}

fn run_conv(c: ConvCase) -> TestCaseResult {
    let (lo, hi) = act_range(c.act, c.out_zp);
    let (bias, mult, shift) = &c.params;
    let reference = conv2d_ref(
        &c.input,
        &c.weights,
        c.k,
        c.out_c,
        &ChannelParams {
            bias: bias.clone(),
            multiplier: mult.clone(),
            shift: shift.clone(),
            act_min: lo,
            act_max: hi,
        },
        c.out_zp,
    );
    note_spread(&reference.data, lo, hi);
    let (bb, mb, sb) = (le_bytes(bias), le_bytes(mult), le_bytes(shift));
    let requant = channel_requant(c.le, (bias, mult, shift), (&bb, &mb, &sb), (lo, hi));
    let conv = Conv2d {
        kernel_size: c.k,
        weights: &c.weights,
        requant,
    };
    let (h, w, cin) = (c.input.h, c.input.w, c.input.c);
    let in_stride = cin + c.in_win.0;
    let in_buf = to_window(&c.input, in_stride, c.in_win.1, |i| {
        (i as i8).wrapping_mul(13)
    });
    let out_stride = c.out_c + c.out_win.0;
    let mut out_buf: Vec<i8> = (0..h * w * out_stride).map(fill).collect();
    conv2d(
        &conv,
        TensorRef {
            data: &in_buf,
            layout: Layout::window(Shape::new(h, w, cin), in_stride, c.in_win.1),
            zero_point: c.input.zp,
        },
        TensorMut {
            data: &mut out_buf,
            layout: Layout::window(Shape::new(h, w, c.out_c), out_stride, c.out_win.1),
            zero_point: c.out_zp,
        },
    )
    .map_err(|e| TestCaseError::fail(format!("conv2d returned {e:?}")))?;
    check_output(&out_buf, &reference, out_stride, c.out_win.1)?;

    // The register-blocked kernel on packed weights, vector and portable tile: the same
    // bytes as the oracle `conv2d` in the whole output buffer (window and outside).
    let mut packed = vec![0i8; packed_len(c.k, cin, c.out_c).expect("packed length")];
    pack_conv_weights(&c.weights, c.k, cin, c.out_c, &mut packed)
        .map_err(|e| TestCaseError::fail(format!("pack_conv_weights returned {e:?}")))?;
    let pconv = PackedConv2d {
        kernel_size: c.k,
        weights: &packed,
        requant,
    };
    type Path =
        fn(&PackedConv2d<'_>, TensorRef<'_>, TensorMut<'_>) -> Result<(), regolith_core::Error>;
    let paths: [(&str, Path); 3] = [
        ("conv2d_packed", conv2d_packed),
        ("conv2d_packed_portable", conv2d_packed_portable),
        ("conv2d_packed_lanes", conv2d_packed_lanes),
    ];
    for (name, path) in paths {
        let mut got: Vec<i8> = (0..h * w * out_stride).map(fill).collect();
        path(
            &pconv,
            TensorRef {
                data: &in_buf,
                layout: Layout::window(Shape::new(h, w, cin), in_stride, c.in_win.1),
                zero_point: c.input.zp,
            },
            TensorMut {
                data: &mut got,
                layout: Layout::window(Shape::new(h, w, c.out_c), out_stride, c.out_win.1),
                zero_point: c.out_zp,
            },
        )
        .map_err(|e| TestCaseError::fail(format!("{name} returned {e:?}")))?;
        prop_assert!(got == out_buf, "{} differs from the oracle conv2d", name);
    }
    Ok(())
}

#[test]
fn conv2d_3x3_bit_exact() {
    run("conv2d_3x3_bit_exact", 4000, conv_case(vec![3]), run_conv);
    assert_spread("conv2d_3x3_bit_exact", 0.2);
}

#[test]
fn conv2d_1x1_bit_exact() {
    run("conv2d_1x1_bit_exact", 4000, conv_case(vec![1]), run_conv);
    assert_spread("conv2d_1x1_bit_exact", 0.2);
}

#[test]
fn conv2d_5x5_7x7_bit_exact() {
    run(
        "conv2d_5x5_7x7_bit_exact",
        600,
        conv_case(vec![5, 7]),
        run_conv,
    );
    assert_spread("conv2d_5x5_7x7_bit_exact", 0.2);
}

/// Wide rows and deep inputs: pixels with `k * k * cin` above the kernel's im2col buffer
/// (512 taps), gathered in several segments, some splitting a tap's channels.
#[test]
fn conv2d_strips_and_deep_inputs_bit_exact() {
    run(
        "conv2d_strips_and_deep_inputs_bit_exact",
        48,
        conv_case_sized((1, 4), (20, 70), (40, 120), (1, 12), vec![3, 5, 7]),
        run_conv,
    );
}

/// Runs of every length through 130 in the 16-lane dot products (chunks, the 8-element
/// block, single elements): 1x1 and 3x3 kernels with 17..=130 input channels and output
/// channel counts that are not multiples of 8.
#[test]
fn conv2d_long_runs_bit_exact() {
    run(
        "conv2d_long_runs_bit_exact",
        200,
        conv_case_sized((1, 5), (1, 7), (17, 130), (1, 20), vec![1, 3]),
        run_conv,
    );
}

/// The per-pixel im2col path: every kernel size, 1..=300 input channels (so
/// `k * k * cin` from 1 to 14,700 taps: one gather segment or many, segment boundaries
/// inside a tap and inside a kernel row), output channel counts that are not multiples of
/// 8 (the last channel's padded-dot fallback), odd widths (the single-pixel tail of the
/// pixel pairs), channel windows, extreme zero points and weights.
#[test]
fn conv2d_im2col_segments_bit_exact() {
    run(
        "conv2d_im2col_segments_bit_exact",
        96,
        conv_case_sized((1, 4), (1, 7), (1, 300), (1, 19), vec![1, 3, 5, 7]),
        run_conv,
    );
}

#[test]
fn conv2d_macs_count() {
    assert_eq!(
        conv2d_macs(Shape::new(256, 256, 8), 16, 3),
        256 * 256 * 16 * 9 * 8
    );
    let huge = Shape::new(usize::MAX, usize::MAX, usize::MAX);
    assert_eq!(conv2d_macs(huge, usize::MAX, 7), u64::MAX);
}

// ---------------------------------------------------------------------------------------
// Transposed convolution
// ---------------------------------------------------------------------------------------

fn upconv_case() -> impl Strategy<Value = ConvCase> {
    upconv_case_sized((1, 16), (1, 16))
}

/// [`upconv_case`] with the given inclusive ranges of input and output channels.
fn upconv_case_sized(cin: (usize, usize), cout: (usize, usize)) -> impl Strategy<Value = ConvCase> {
    (1usize..=9, 1usize..=9, cin.0..=cin.1, cout.0..=cout.1).prop_flat_map(|(h, w, cin, cout)| {
        (
            tensor(h, w, cin),
            prop::collection::vec(weight(), cout * 4 * cin),
            channel_params(cout, cin),
            act(),
            zero_point(),
            window(),
            window(),
            any::<bool>(),
        )
            .prop_map(
                move |(input, weights, params, act, out_zp, in_win, out_win, le)| ConvCase {
                    k: 2,
                    input,
                    out_c: cout,
                    weights,
                    params,
                    act,
                    out_zp,
                    in_win,
                    out_win,
                    le,
                },
            )
    })
}

fn run_upconv(c: ConvCase) -> TestCaseResult {
    let (lo, hi) = act_range(c.act, c.out_zp);
    let (bias, mult, shift) = &c.params;
    let reference = transpose_conv_2x2_ref(
        &c.input,
        &c.weights,
        c.out_c,
        &ChannelParams {
            bias: bias.clone(),
            multiplier: mult.clone(),
            shift: shift.clone(),
            act_min: lo,
            act_max: hi,
        },
        c.out_zp,
    );
    note_spread(&reference.data, lo, hi);
    let (bb, mb, sb) = (le_bytes(bias), le_bytes(mult), le_bytes(shift));
    let requant = channel_requant(c.le, (bias, mult, shift), (&bb, &mb, &sb), (lo, hi));
    let up = TransposeConv2x2 {
        weights: &c.weights,
        requant,
    };
    let (h, w, cin) = (c.input.h, c.input.w, c.input.c);
    let in_stride = cin + c.in_win.0;
    let in_buf = to_window(&c.input, in_stride, c.in_win.1, |i| {
        (i as i8).wrapping_mul(29)
    });
    let out_stride = c.out_c + c.out_win.0;
    type Path =
        fn(&TransposeConv2x2<'_>, TensorRef<'_>, TensorMut<'_>) -> Result<(), regolith_core::Error>;
    let paths: [(&str, Path); 4] = [
        ("transpose_conv_2x2", transpose_conv_2x2),
        ("transpose_conv_2x2_portable", transpose_conv_2x2_portable),
        ("transpose_conv_2x2_lanes", transpose_conv_2x2_lanes),
        ("transpose_conv_2x2_gather", transpose_conv_2x2_gather),
    ];
    for (name, path) in paths {
        let mut out_buf: Vec<i8> = (0..4 * h * w * out_stride).map(fill).collect();
        path(
            &up,
            TensorRef {
                data: &in_buf,
                layout: Layout::window(Shape::new(h, w, cin), in_stride, c.in_win.1),
                zero_point: c.input.zp,
            },
            TensorMut {
                data: &mut out_buf,
                layout: Layout::window(Shape::new(2 * h, 2 * w, c.out_c), out_stride, c.out_win.1),
                zero_point: c.out_zp,
            },
        )
        .map_err(|e| TestCaseError::fail(format!("{name} returned {e:?}")))?;
        check_output(&out_buf, &reference, out_stride, c.out_win.1)
            .map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
    }
    Ok(())
}

#[test]
fn transpose_conv_2x2_bit_exact() {
    run(
        "transpose_conv_2x2_bit_exact",
        4000,
        upconv_case(),
        run_upconv,
    );
    assert_spread("transpose_conv_2x2_bit_exact", 0.2);
}

/// Transposed convolutions with 17..=130 input channels (every run length of the 16-lane
/// dot product) and 1..=20 output channels.
#[test]
fn transpose_conv_2x2_deep_bit_exact() {
    run(
        "transpose_conv_2x2_deep_bit_exact",
        300,
        upconv_case_sized((17, 130), (1, 20)),
        run_upconv,
    );
}

/// Transposed convolutions wide enough that the tiled path splits a row into several strips
/// (300..=512 input channels: 2..=5 pixels a strip), and past its staged panel (513..=520:
/// the gather fallback).
#[test]
fn transpose_conv_2x2_strips_bit_exact() {
    run(
        "transpose_conv_2x2_strips_bit_exact",
        40,
        upconv_case_sized((300, 512), (1, 12)),
        run_upconv,
    );
    run(
        "transpose_conv_2x2_past_the_panel_bit_exact",
        10,
        upconv_case_sized((513, 520), (1, 10)),
        run_upconv,
    );
}

#[test]
fn transpose_conv_macs_count() {
    assert_eq!(
        transpose_conv_2x2_macs(Shape::new(32, 32, 16), 8),
        4 * 32 * 32 * 16 * 8
    );
}

// ---------------------------------------------------------------------------------------
// Max-pool
// ---------------------------------------------------------------------------------------

#[test]
fn max_pool_2x2_bit_exact() {
    let case = (2usize..=9, 2usize..=9, 1usize..=16)
        .prop_flat_map(|(h, w, c)| (tensor(h, w, c), window(), window()));
    run("max_pool_2x2_bit_exact", 4000, case, |(t, iw, ow)| {
        let reference = max_pool_2x2_ref(&t);
        let in_stride = t.c + iw.0;
        let in_buf = to_window(&t, in_stride, iw.1, |i| if i % 2 == 0 { 127 } else { -128 });
        let out_stride = t.c + ow.0;
        let mut out_buf: Vec<i8> = (0..reference.h * reference.w * out_stride)
            .map(fill)
            .collect();
        max_pool_2x2(
            TensorRef {
                data: &in_buf,
                layout: Layout::window(Shape::new(t.h, t.w, t.c), in_stride, iw.1),
                zero_point: t.zp,
            },
            TensorMut {
                data: &mut out_buf,
                layout: Layout::window(Shape::new(reference.h, reference.w, t.c), out_stride, ow.1),
                zero_point: t.zp,
            },
        )
        .map_err(|e| TestCaseError::fail(format!("max_pool_2x2 returned {e:?}")))?;
        check_output(&out_buf, &reference, out_stride, ow.1)
    });
}

// ---------------------------------------------------------------------------------------
// Concatenation
// ---------------------------------------------------------------------------------------

#[test]
fn concat_channels_bit_exact() {
    let case =
        (1usize..=9, 1usize..=9, 1usize..=16, 1usize..=16).prop_flat_map(|(h, w, ca, cb)| {
            (
                tensor(h, w, ca),
                tensor(h, w, cb),
                window(),
                window(),
                window(),
            )
        });
    run(
        "concat_channels_bit_exact",
        4000,
        case,
        |(a, mut b, wa, wb, wo)| {
            b.zp = a.zp;
            let reference = concat_ref(&a, &b);
            let (sa, sb) = (a.c + wa.0, b.c + wb.0);
            let abuf = to_window(&a, sa, wa.1, |_| 55);
            let bbuf = to_window(&b, sb, wb.1, |_| -55);
            let so = reference.c + wo.0;
            let mut out_buf: Vec<i8> = (0..a.h * a.w * so).map(fill).collect();
            concat_channels(
                TensorRef {
                    data: &abuf,
                    layout: Layout::window(Shape::new(a.h, a.w, a.c), sa, wa.1),
                    zero_point: a.zp,
                },
                TensorRef {
                    data: &bbuf,
                    layout: Layout::window(Shape::new(b.h, b.w, b.c), sb, wb.1),
                    zero_point: a.zp,
                },
                TensorMut {
                    data: &mut out_buf,
                    layout: Layout::window(Shape::new(a.h, a.w, reference.c), so, wo.1),
                    zero_point: a.zp,
                },
            )
            .map_err(|e| TestCaseError::fail(format!("concat_channels returned {e:?}")))?;
            check_output(&out_buf, &reference, so, wo.1)?;

            // The same through two copies into windows of a dense output.
            let mut dense = vec![0i8; a.h * a.w * reference.c];
            let c = reference.c;
            copy_channels(
                TensorRef {
                    data: &abuf,
                    layout: Layout::window(Shape::new(a.h, a.w, a.c), sa, wa.1),
                    zero_point: a.zp,
                },
                TensorMut {
                    data: &mut dense,
                    layout: Layout::window(Shape::new(a.h, a.w, a.c), c, 0),
                    zero_point: a.zp,
                },
            )
            .map_err(|e| TestCaseError::fail(format!("copy_channels returned {e:?}")))?;
            copy_channels(
                TensorRef {
                    data: &bbuf,
                    layout: Layout::window(Shape::new(b.h, b.w, b.c), sb, wb.1),
                    zero_point: a.zp,
                },
                TensorMut {
                    data: &mut dense,
                    layout: Layout::window(Shape::new(a.h, a.w, b.c), c, a.c),
                    zero_point: a.zp,
                },
            )
            .map_err(|e| TestCaseError::fail(format!("copy_channels returned {e:?}")))?;
            prop_assert_eq!(dense, reference.data);
            Ok(())
        },
    );
}
