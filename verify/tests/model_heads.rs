//! Multi-head models: a blob with two Heads on channel windows of one output gives, per head
//! and pixel, the reference argmax and integer confidence of that head's window with that
//! head's exp table (verify's references, not the core's head), within the documented bound
//! of the f64 softmax; and every bad arrangement of heads is refused with a typed error.

mod model_common;

use model_common::{centre_logits, run_by_hand_all, unet, Rng};
use proptest::prelude::*;
use regolith_core::error::{BufferKind, Error};
use regolith_core::model::blob::{LayerFault, ModelError, ModelView, HEADER_LEN};
use regolith_core::model::layout::{layer, HeadRepr};
use regolith_core::model::{run, HeadFault, HeadInfo, HeadTask, Input};
use regolith_quant::blob_writer::{fix_crc, write, GraphDesc, LayerDesc, PlanOptions, TensorDesc};
use regolith_verify::nn_reference::{argmax_ref, confidence_int_ref, exp_table_q30, softmax_f64};

/// A head on the logits tensor `input` with the Q30 table of `scale`.
fn head_layer(input: usize, scale: f64, task: HeadTask, first: u16, classes: u16) -> LayerDesc {
    LayerDesc::Head {
        input,
        exp_table: exp_table_q30(scale),
        head: HeadRepr {
            task,
            first_channel: first,
            classes,
        },
    }
}

/// A random UNet with `channels` logits, centred on `rgb`, its Head replaced by `heads`.
fn with_heads(
    levels: usize,
    h: usize,
    w: usize,
    channels: usize,
    seed: u64,
    rgb: &[u8],
    heads: &[(f64, HeadTask, u16, u16)],
) -> GraphDesc {
    let mut g = unet(levels, 2, h, w, channels, seed);
    centre_logits(&mut g, rgb);
    g.layers.pop();
    for &(scale, task, first, classes) in heads {
        g.layers
            .push(head_layer(g.output, scale, task, first, classes));
    }
    g
}

fn rgb(h: usize, w: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng::new(seed ^ 0x5eed);
    (0..h * w * 3).map(|_| rng.next() as u8).collect()
}

fn load_err(g: &GraphDesc) -> ModelError {
    let (b, _) = write(g, PlanOptions::default()).unwrap();
    ModelView::new_checked(&b).unwrap_err()
}

fn heads_fault(layer: u16, fault: HeadFault) -> ModelError {
    ModelError::Layer {
        layer,
        fault: LayerFault::Heads(fault),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn each_head_is_the_reference_head_on_its_window(
        seed in any::<u64>(), levels in 1usize..=2, hh in 1usize..=4, ww in 1usize..=4,
        c0 in 1usize..=5, c1 in 1usize..=5, s0 in 0.01f64..0.2, s1 in 0.01f64..0.2,
        tasks in prop_oneof![
            Just((HeadTask::Semantic, HeadTask::Roughness)),
            Just((HeadTask::Roughness, HeadTask::Semantic)),
            Just((HeadTask::Unspecified, HeadTask::Unspecified)),
            Just((HeadTask::Semantic, HeadTask::Unspecified)),
        ],
    ) {
        let (h, w) = (2 * hh, 2 * ww);
        let c = c0 + c1;
        let x = rgb(h, w, seed);
        let heads = [(s0, tasks.0, 0, c0 as u16), (s1, tasks.1, c0 as u16, c1 as u16)];
        let g = with_heads(levels, h, w, c, seed, &x, &heads);
        let (b, _) = write(&g, PlanOptions::default()).unwrap();
        let v = ModelView::new_checked(&b).unwrap();
        prop_assert_eq!(v.head_count(), 2);
        prop_assert_eq!(v.head(0), Some(HeadInfo { task: tasks.0, first_channel: 0, classes: c0 }));
        prop_assert_eq!(v.head(1), Some(HeadInfo { task: tasks.1, first_channel: c0, classes: c1 }));
        prop_assert_eq!(v.head(2), None);

        let p = h * w;
        let mut arena = vec![0x55i8; v.arena_len()];
        let (mut classes, mut conf) = (vec![0xAAu8; 2 * p], vec![0xAAAAu16; 2 * p]);
        run(&v, Input::Rgb(&x), &mut arena, &mut classes, &mut conf).unwrap();
        // The logits by direct kernel calls on separate buffers.
        let (_, _, bufs) = run_by_hand_all(&g, &x);
        let logits = &bufs[g.output];
        for (i, &(scale, _, first, n)) in heads.iter().enumerate() {
            let table = exp_table_q30(scale);
            let (first, n) = (first as usize, n as usize);
            for px in 0..p {
                let win = &logits[px * c + first..px * c + first + n];
                let (got_c, got_q) = (classes[i * p + px], conf[i * p + px]);
                prop_assert_eq!(got_c as usize, argmax_ref(win), "head {} pixel {}", i, px);
                prop_assert_eq!(got_q, confidence_int_ref(win, &table), "head {} pixel {}", i, px);
                let pr = softmax_f64(win, scale)[argmax_ref(win)];
                let bound = 0.5 + (n as f64 - 1.0) / 65536.0 + 1e-9;
                prop_assert!((got_q as f64 - 32768.0 * pr).abs() <= bound);
            }
        }
        // Too short for two heads: the typed buffer error, before anything runs.
        let r = run(&v, Input::Rgb(&x), &mut arena, &mut classes, &mut conf[..p]);
        prop_assert_eq!(
            r,
            Err(ModelError::Run(Error::BufferLength {
                buffer: BufferKind::Confidence,
                expected: 2 * p,
                actual: p,
            }))
        );
        let mut long = vec![0u8; 2 * p + 1];
        let r = run(&v, Input::Rgb(&x), &mut arena, &mut long, &mut conf);
        prop_assert_eq!(
            r,
            Err(ModelError::Run(Error::BufferLength {
                buffer: BufferKind::Classes,
                expected: 2 * p,
                actual: 2 * p + 1,
            }))
        );
    }

    #[test]
    fn one_head_may_read_any_window(
        seed in any::<u64>(), first in 0usize..4, n in 1usize..=4, scale in 0.01f64..0.2,
    ) {
        let c = 8;
        let n = n.min(c - first);
        let x = rgb(8, 8, seed);
        let g = with_heads(2, 8, 8, c, seed, &x, &[(scale, HeadTask::Semantic, first as u16, n as u16)]);
        let (b, _) = write(&g, PlanOptions::default()).unwrap();
        let v = ModelView::new_checked(&b).unwrap();
        prop_assert_eq!(v.head(0), Some(HeadInfo { task: HeadTask::Semantic, first_channel: first, classes: n }));
        let mut arena = vec![0i8; v.arena_len()];
        let (mut classes, mut conf) = (vec![0u8; 64], vec![0u16; 64]);
        run(&v, Input::Rgb(&x), &mut arena, &mut classes, &mut conf).unwrap();
        let (_, _, bufs) = run_by_hand_all(&g, &x);
        let table = exp_table_q30(scale);
        for px in 0..64 {
            let win = &bufs[g.output][px * c + first..px * c + first + n];
            prop_assert_eq!(classes[px] as usize, argmax_ref(win));
            prop_assert_eq!(conf[px], confidence_int_ref(win, &table));
        }
    }
}

#[test]
fn the_zero_window_is_all_channels_and_matches_a_stated_full_window() {
    let x = rgb(8, 8, 9);
    let u = HeadTask::Unspecified;
    let a = with_heads(2, 8, 8, 6, 9, &x, &[(0.05, u, 0, 0)]);
    let b = with_heads(2, 8, 8, 6, 9, &x, &[(0.05, u, 0, 6)]);
    let run_one = |g: &GraphDesc| {
        let (blob, _) = write(g, PlanOptions::default()).unwrap();
        let v = ModelView::new_checked(&blob).unwrap();
        assert_eq!(
            v.head(0),
            Some(HeadInfo {
                task: u,
                first_channel: 0,
                classes: 6
            })
        );
        let mut arena = vec![0i8; v.arena_len()];
        let (mut c, mut q) = (vec![0u8; 64], vec![0u16; 64]);
        run(&v, Input::Rgb(&x), &mut arena, &mut c, &mut q).unwrap();
        (c, q)
    };
    assert_eq!(run_one(&a), run_one(&b));
}

#[test]
fn bad_head_arrangements_are_refused_with_typed_errors() {
    let x = rgb(8, 8, 3);
    let (s, r, u) = (
        HeadTask::Semantic,
        HeadTask::Roughness,
        HeadTask::Unspecified,
    );
    let g = |heads: &[(HeadTask, u16, u16)]| {
        let h: Vec<_> = heads.iter().map(|&(t, f, n)| (0.05, t, f, n)).collect();
        with_heads(2, 8, 8, 8, 3, &x, &h)
    };
    // The UNet's layers before the heads.
    let l0 = (g(&[(s, 0, 8)]).layers.len() - 1) as u16;
    let cases: [(&str, GraphDesc, ModelError); 9] = [
        (
            "overlapping windows",
            g(&[(s, 0, 5), (r, 4, 4)]),
            heads_fault(l0 + 1, HeadFault::Overlap),
        ),
        (
            "windows out of channel order",
            g(&[(s, 4, 4), (r, 0, 4)]),
            heads_fault(l0 + 1, HeadFault::Order),
        ),
        (
            "three heads",
            g(&[(s, 0, 3), (r, 3, 3), (u, 6, 2)]),
            heads_fault(l0 + 2, HeadFault::TooMany),
        ),
        (
            "a window past the channels",
            g(&[(s, 0, 4), (r, 4, 5)]),
            heads_fault(l0 + 1, HeadFault::Outside),
        ),
        (
            "a single window past the channels",
            g(&[(s, 6, 3)]),
            heads_fault(l0, HeadFault::Outside),
        ),
        (
            "a repeated task",
            g(&[(s, 0, 4), (s, 4, 4)]),
            heads_fault(l0 + 1, HeadFault::RepeatedTask(s)),
        ),
        (
            "a gap between windows",
            g(&[(s, 0, 3), (r, 4, 4)]),
            heads_fault(l0 + 1, HeadFault::Gap),
        ),
        (
            "windows short of the last channel",
            g(&[(s, 0, 4), (r, 4, 3)]),
            heads_fault(l0 + 1, HeadFault::Gap),
        ),
        (
            "an empty window",
            g(&[(s, 2, 0)]),
            heads_fault(l0, HeadFault::Empty),
        ),
    ];
    for (what, graph, want) in cases {
        let e = load_err(&graph);
        assert_eq!(e, want, "{what}");
        let msg = e.to_string();
        assert!(msg.starts_with("model layer "), "{what}: {msg}");
    }
    // Adjacent and in order but not starting at channel 0.
    let e = load_err(&g(&[(s, 1, 3), (r, 4, 4)]));
    assert_eq!(e, heads_fault(l0, HeadFault::Gap), "{e}");
    // The zero window (all channels) next to another head overlaps it.
    let e = load_err(&g(&[(s, 0, 0), (r, 4, 4)]));
    assert_eq!(e, heads_fault(l0 + 1, HeadFault::Overlap));
}

#[test]
fn heads_must_be_last_and_read_the_output() {
    let x = rgb(8, 8, 4);
    let (s, r) = (HeadTask::Semantic, HeadTask::Roughness);
    let mut g = with_heads(2, 8, 8, 8, 4, &x, &[(0.05, s, 0, 4), (0.05, r, 4, 4)]);
    let n = g.layers.len();
    // A layer after the heads (a max-pool of the logits).
    let mut m = g.clone();
    let zero_point = m.tensors[m.output].zero_point;
    m.tensors.push(TensorDesc {
        shape: [4, 4, 8],
        zero_point,
    });
    let pooled = m.tensors.len() - 1;
    m.layers.push(LayerDesc::MaxPool2x2 {
        input: m.output,
        output: pooled,
    });
    // (read by a third head, so that the writer has every tensor read)
    m.layers
        .push(head_layer(pooled, 0.05, HeadTask::Unspecified, 0, 0));
    assert_eq!(
        load_err(&m),
        ModelError::Layer {
            layer: n as u16,
            fault: LayerFault::Head
        }
    );
    // A Head reading a tensor other than the output.
    if let LayerDesc::Head { input, head, .. } = &mut g.layers[n - 1] {
        *input = 1;
        *head = HeadRepr::default();
    }
    assert_eq!(
        load_err(&g),
        ModelError::Layer {
            layer: (n - 1) as u16,
            fault: LayerFault::Head
        }
    );
}

#[test]
fn an_unknown_task_code_is_refused() {
    let x = rgb(8, 8, 5);
    let g = with_heads(
        2,
        8,
        8,
        8,
        5,
        &x,
        &[
            (0.05, HeadTask::Semantic, 0, 4),
            (0.05, HeadTask::Roughness, 4, 4),
        ],
    );
    let (b, _) = write(&g, PlanOptions::default()).unwrap();
    let last = g.layers.len() - 1;
    let at = HEADER_LEN
        + regolith_core::model::blob::TENSOR_ENTRY_LEN * g.tensors.len()
        + layer::LEN * last
        + layer::field::HEAD_TASK.start;
    for code in [3u32, 0x100, u32::MAX] {
        let mut m = b.clone();
        m[at..at + 4].copy_from_slice(&code.to_le_bytes());
        fix_crc(&mut m);
        assert_eq!(
            ModelView::new_checked(&m).unwrap_err(),
            heads_fault(last as u16, HeadFault::Task(code))
        );
    }
}
