//! The classification head (`regolith_core::nn::head`): per-pixel argmax (first index wins
//! ties) and Q15 softmax confidence from an offline exp table.
//!
//! - class equals the reference argmax, ties included (narrow logit ranges force them);
//! - confidence equals the direct integer formula `round_half_up(2^15 t[0] / sum t[d])`
//!   (computed in u128) exactly, and lies within `0.5 + (C - 1) 2^-16` LSB (plus 1e-6 for
//!   the f64 evaluation) of `32768 p` from the f64 softmax, for scales from 1e-3 to 2 and
//!   1..=16 classes (and up to 256 in a smaller run);
//! - the table given as native `i32` or as little-endian bytes gives the same bits;
//! - logits in a channel window.

use proptest::prelude::*;
use proptest::test_runner::TestCaseResult;
mod common;
use common::run;
use regolith_core::nn::head::{argmax_confidence, classify_pixel, CONFIDENCE_ONE};
use regolith_core::nn::{I32s, Layout, Shape, TensorRef};
use regolith_verify::nn_reference::{argmax_ref, confidence_int_ref, exp_table_q30, softmax_f64};

#[derive(Debug, Clone)]
struct HeadCase {
    h: usize,
    w: usize,
    c: usize,
    logits: Vec<i8>,
    scale: f64,
    zp: i32,
    extra: usize,
    offset: usize,
    le: bool,
}

fn head_case(max_c: usize) -> impl Strategy<Value = HeadCase> {
    (1usize..=9, 1usize..=9, 1usize..=max_c).prop_flat_map(|(h, w, c)| {
        let value = prop_oneof![
            4 => any::<i8>(),
            1 => Just(-128i8),
            1 => Just(127i8),
        ];
        (
            prop::collection::vec(value, h * w * c),
            prop::bool::weighted(0.25),
            -3.0f64..0.3, // log10 of the scale: 1e-3 ..= 2
            -128i32..=127,
            prop_oneof![2 => Just((0usize, 0usize)), 1 => (1usize..=3).prop_flat_map(|e| (Just(e), 0..=e))],
            any::<bool>(),
        )
            .prop_map(move |(mut logits, narrow, ls, zp, (extra, offset), le)| {
                if narrow {
                    // Few distinct values: ties for the maximum.
                    for v in &mut logits {
                        *v = (*v as i32 % 2) as i8;
                    }
                }
                HeadCase { h, w, c, logits, scale: 10f64.powf(ls), zp, extra, offset, le }
            })
    })
}

fn check_head(k: HeadCase) -> TestCaseResult {
    let table = exp_table_q30(k.scale);
    let bytes: Vec<u8> = table.iter().flat_map(|v| v.to_le_bytes()).collect();
    let t = if k.le {
        I32s::Le(&bytes)
    } else {
        I32s::Native(&table)
    };
    let stride = k.c + k.extra;
    let pixels = k.h * k.w;
    let mut buf = vec![99i8; pixels * stride];
    for p in 0..pixels {
        buf[p * stride + k.offset..p * stride + k.offset + k.c]
            .copy_from_slice(&k.logits[p * k.c..(p + 1) * k.c]);
    }
    let mut classes = vec![0u8; pixels];
    let mut conf = vec![0u16; pixels];
    argmax_confidence(
        TensorRef {
            data: &buf,
            layout: Layout::window(Shape::new(k.h, k.w, k.c), stride, k.offset),
            zero_point: k.zp,
        },
        t,
        &mut classes,
        &mut conf,
    )
    .map_err(|e| TestCaseError::fail(format!("argmax_confidence returned {e:?}")))?;
    let tol = 0.5 + (k.c as f64 - 1.0) / 65536.0 + 1e-6;
    for p in 0..pixels {
        let l = &k.logits[p * k.c..(p + 1) * k.c];
        let want = argmax_ref(l);
        prop_assert_eq!(classes[p] as usize, want, "pixel {} logits {:?}", p, l);
        prop_assert_eq!(conf[p], confidence_int_ref(l, &table), "pixel {}", p);
        prop_assert!(conf[p] <= CONFIDENCE_ONE);
        let prob = softmax_f64(l, k.scale)[want];
        let err = (conf[p] as f64 - 32768.0 * prob).abs();
        prop_assert!(
            err <= tol,
            "pixel {}: conf {} vs 32768 p = {} (err {} > {})",
            p,
            conf[p],
            32768.0 * prob,
            err,
            tol
        );
    }
    Ok(())
}

#[test]
fn head_matches_reference_and_softmax() {
    run(
        "head_matches_reference_and_softmax",
        4000,
        head_case(16),
        check_head,
    );
}

#[test]
fn head_many_classes() {
    run("head_many_classes", 400, head_case(256), check_head);
}

#[test]
fn head_fixed_cases() {
    let table = exp_table_q30(0.1);
    let t = I32s::Native(&table);
    // One class: certainty.
    assert_eq!(classify_pixel(&[-7], t), (0, 32768));
    // All equal: the first class, 1 / C.
    assert_eq!(classify_pixel(&[5, 5, 5, 5], t), (0, 8192));
    // A tie for the maximum after a smaller value: the first of the tied.
    assert_eq!(classify_pixel(&[1, 9, 9], t).0, 1);
    // Extreme spread: the others' table entries (exp(-25.5)) are below 2^-30 here.
    assert_eq!(classify_pixel(&[127, -128, -128], t), (0, 32768));
    assert_eq!(classify_pixel(&[-128, 127], t).0, 1);
}
