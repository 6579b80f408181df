//! Robustness of the int8 kernels: fed random and huge sizes, broken layouts, out-of-range
//! zero points, multipliers, shifts, activation ranges, kernel sizes and exp tables, and
//! wrong buffer lengths (native and little-endian parameter storage), every kernel returns
//! `Err` exactly when something is invalid, `Ok` otherwise, and never panics.
//!
//! Run in release *and* in a debug build (`cargo test -p regolith-verify --test
//! nn_robustness`): integer overflow panics only where overflow checks are on.

use std::cell::Cell;

use proptest::prelude::*;
mod common;
use common::{len_strategy, pick_len, run, Len};
use regolith_core::nn::concat::{concat_channels, copy_channels};
use regolith_core::nn::conv::{conv2d, Conv2d};
use regolith_core::nn::head::argmax_confidence;
use regolith_core::nn::pool::max_pool_2x2;
use regolith_core::nn::upconv::{transpose_conv_2x2, TransposeConv2x2};
use regolith_core::nn::{ChannelRequant, I32s, Layout, Shape, TensorMut, TensorRef};
use regolith_core::quant::{check_activation, check_multiplier};

/// Largest buffer this suite allocates (elements).
const CAP: usize = 1 << 15;

/// The right length or a deliberate error (a small wrong one when too large).
fn pick(l: Len, right: Option<usize>) -> usize {
    pick_len(l, right, None, CAP)
}

fn len() -> impl Strategy<Value = Len> {
    len_strategy(40, 5, 40)
}

fn dim() -> impl Strategy<Value = usize> {
    prop_oneof![
        60 => 1usize..=6,
        1 => Just(0usize),
        1 => Just(usize::MAX / 4 + 1),
        1 => Just(usize::MAX),
    ]
}

fn zp() -> impl Strategy<Value = i32> {
    prop_oneof![40 => -128i32..=127, 1 => Just(128), 1 => Just(-129), 1 => any::<i32>()]
}

/// An activation tensor's description, before allocation.
#[derive(Debug, Clone, Copy)]
struct TSpec {
    h: usize,
    w: usize,
    c: usize,
    stride: usize,
    offset: usize,
    len: Len,
    zp: i32,
}

impl TSpec {
    fn layout(&self) -> Layout {
        Layout::window(Shape::new(self.h, self.w, self.c), self.stride, self.offset)
    }
    /// The buffer length the layout needs, `None` if the layout is invalid.
    fn right_len(&self) -> Option<usize> {
        if self.h == 0 || self.w == 0 || self.c == 0 {
            return None;
        }
        if self.offset.checked_add(self.c)? > self.stride {
            return None;
        }
        self.h.checked_mul(self.w)?.checked_mul(self.stride)
    }
    fn alloc(&self) -> Vec<i8> {
        let n = pick(self.len, self.right_len());
        (0..n).map(|i| (i * 7) as i8).collect()
    }
    fn valid(&self, buf: &[i8]) -> bool {
        self.right_len() == Some(buf.len()) && (-128..=127).contains(&self.zp)
    }
}

/// Layout extras: dense, a window, a window that does not fit, an overflowing offset.
fn tensor_spec(h: usize, w: usize, c: usize) -> impl Strategy<Value = TSpec> {
    (
        prop_oneof![
            24 => Just((0usize, 0usize)),
            8 => (1usize..=3).prop_flat_map(|e| (Just(e), 0..=e)),
            1 => (0usize..=2, 1usize..=3).prop_map(|(e, more)| (e, e + more)),
            1 => Just((0usize, usize::MAX)),
        ],
        len(),
        zp(),
    )
        .prop_map(move |((extra, offset), len, zp)| TSpec {
            h,
            w,
            c,
            stride: c.saturating_add(extra),
            offset,
            len,
            zp,
        })
}

/// A spec whose height and width usually match `(h, w)` (scaled by `num / den`).
fn spec_like(h: usize, w: usize, num: usize, den: usize) -> impl Strategy<Value = TSpec> {
    (prop::bool::weighted(0.95), dim(), dim(), dim()).prop_flat_map(move |(same, h2, w2, c)| {
        let (hh, ww) = if same {
            (h.saturating_mul(num) / den, w.saturating_mul(num) / den)
        } else {
            (h2, w2)
        };
        tensor_spec(hh, ww, c)
    })
}

/// Per-channel arrays: values mostly valid; storage native or little-endian.
#[derive(Debug, Clone)]
struct Params {
    bias: Vec<i32>,
    mult: Vec<i32>,
    shift: Vec<i32>,
    le: bool,
    /// Bytes to drop from the end of each little-endian array (0: none).
    trim: usize,
    act_min: i32,
    act_max: i32,
}

fn params(n: usize) -> impl Strategy<Value = Params> {
    let n = n.min(64);
    let count = prop_oneof![40 => Just(n), 1 => 0usize..=66];
    let mult = prop_oneof![
        400 => (1i32 << 30)..=i32::MAX,
        20 => Just(0),
        1 => Just((1 << 30) - 1),
        1 => Just(-1),
        1 => Just(i32::MIN),
    ];
    let shift = prop_oneof![300 => -31i32..=30, 1 => Just(31), 1 => Just(-32), 1 => any::<i32>()];
    let act = prop_oneof![
        40 => (-128i32..=127, -128i32..=127).prop_map(|(a, b)| (a.min(b), a.max(b))),
        1 => (-128i32..=127, -128i32..=127).prop_map(|(a, b)| (a.max(b), a.min(b))),
        1 => (any::<i32>(), any::<i32>()),
    ];
    (
        count.clone(),
        count.clone(),
        count,
        any::<bool>(),
        prop_oneof![40 => Just(0usize), 1 => 1usize..=3],
        act,
    )
        .prop_flat_map(move |(nb, nm, ns, le, trim, (act_min, act_max))| {
            (
                prop::collection::vec(any::<i32>(), nb),
                prop::collection::vec(mult.clone(), nm),
                prop::collection::vec(shift.clone(), ns),
            )
                .prop_map(move |(bias, mult, shift)| Params {
                    bias,
                    mult,
                    shift,
                    le,
                    trim,
                    act_min,
                    act_max,
                })
        })
}

fn le(v: &[i32], trim: usize) -> Vec<u8> {
    let mut b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    b.truncate(b.len().saturating_sub(trim));
    b
}

impl Params {
    fn valid(&self, channels: usize) -> bool {
        let n_ok = self.bias.len() == channels
            && self.mult.len() == channels
            && self.shift.len() == channels;
        n_ok && (!self.le || self.trim == 0)
            && check_activation(self.act_min, self.act_max).is_ok()
            && self
                .mult
                .iter()
                .zip(&self.shift)
                .all(|(&m, &s)| check_multiplier(m, s).is_ok())
    }
}

/// Runs `f` with a `ChannelRequant` built from `p` in its chosen storage.
fn with_requant<R>(p: &Params, f: impl FnOnce(ChannelRequant<'_>) -> R) -> R {
    let (b, m, s) = (
        le(&p.bias, p.trim),
        le(&p.mult, p.trim),
        le(&p.shift, p.trim),
    );
    let rq = if p.le {
        ChannelRequant {
            bias: I32s::Le(&b),
            multipliers: I32s::Le(&m),
            shifts: I32s::Le(&s),
            act_min: p.act_min,
            act_max: p.act_max,
        }
    } else {
        ChannelRequant {
            bias: I32s::Native(&p.bias),
            multipliers: I32s::Native(&p.mult),
            shifts: I32s::Native(&p.shift),
            act_min: p.act_min,
            act_max: p.act_max,
        }
    };
    f(rq)
}

thread_local! {
    /// (valid cases, all cases) of this test's thread.
    static MIX: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
}

fn tally(valid: bool) {
    MIX.with(|m| {
        let (a, b) = m.get();
        m.set((a + valid as u64, b + 1));
    });
}

/// Both outcomes must be well represented, or half of the property is untested.
fn assert_mix(name: &str) {
    let (a, b) = MIX.with(|m| m.get());
    println!("{name}: {a} of {b} cases valid");
    assert!(
        a * 5 >= b && (b - a) * 5 >= b,
        "{name}: {a} of {b} cases valid"
    );
}

fn kernel_size() -> impl Strategy<Value = usize> {
    prop_oneof![40 => prop::sample::select(vec![1usize, 3, 5, 7]), 1 => Just(0usize), 1 => Just(2usize), 1 => Just(9usize), 1 => any::<usize>()]
}

#[test]
fn conv2d_never_panics() {
    let case = (dim(), dim(), dim(), kernel_size()).prop_flat_map(|(h, w, c, k)| {
        (Just(k), tensor_spec(h, w, c), spec_like(h, w, 1, 1), len())
            .prop_flat_map(|(k, i, o, wl)| (Just((k, i, o, wl)), params(o.c)))
    });
    run("conv2d_never_panics", 6000, case, |((k, i, o, wl), p)| {
        let x = i.alloc();
        let mut y = o.alloc();
        let right_w =
            o.c.checked_mul(k.saturating_mul(k))
                .and_then(|n| n.checked_mul(i.c));
        let weights: Vec<i8> = vec![3; pick(wl, right_w)];
        let r = with_requant(&p, |requant| {
            conv2d(
                &Conv2d {
                    kernel_size: k,
                    weights: &weights,
                    requant,
                },
                TensorRef {
                    data: &x,
                    layout: i.layout(),
                    zero_point: i.zp,
                },
                TensorMut {
                    data: &mut y,
                    layout: o.layout(),
                    zero_point: o.zp,
                },
            )
        });
        let valid = matches!(k, 1 | 3 | 5 | 7)
            && i.valid(&x)
            && o.valid(&y)
            && (i.h, i.w) == (o.h, o.w)
            && right_w == Some(weights.len())
            && p.valid(o.c);
        tally(valid);
        prop_assert_eq!(r.is_ok(), valid, "{:?}", r);
        Ok(())
    });
    assert_mix("conv2d_never_panics");
}

#[test]
fn transpose_conv_2x2_never_panics() {
    let case = (dim(), dim(), dim()).prop_flat_map(|(h, w, c)| {
        (tensor_spec(h, w, c), spec_like(h, w, 2, 1), len())
            .prop_flat_map(|(i, o, wl)| (Just((i, o, wl)), params(o.c)))
    });
    run(
        "transpose_conv_2x2_never_panics",
        6000,
        case,
        |((i, o, wl), p)| {
            let x = i.alloc();
            let mut y = o.alloc();
            let right_w = o.c.checked_mul(4).and_then(|n| n.checked_mul(i.c));
            let weights: Vec<i8> = vec![-5; pick(wl, right_w)];
            let r = with_requant(&p, |requant| {
                transpose_conv_2x2(
                    &TransposeConv2x2 {
                        weights: &weights,
                        requant,
                    },
                    TensorRef {
                        data: &x,
                        layout: i.layout(),
                        zero_point: i.zp,
                    },
                    TensorMut {
                        data: &mut y,
                        layout: o.layout(),
                        zero_point: o.zp,
                    },
                )
            });
            let valid = i.valid(&x)
                && o.valid(&y)
                && i.h.checked_mul(2) == Some(o.h)
                && i.w.checked_mul(2) == Some(o.w)
                && right_w == Some(weights.len())
                && p.valid(o.c);
            tally(valid);
            prop_assert_eq!(r.is_ok(), valid, "{:?}", r);
            Ok(())
        },
    );
    assert_mix("transpose_conv_2x2_never_panics");
}

#[test]
fn max_pool_2x2_never_panics() {
    let case = (dim(), dim(), dim()).prop_flat_map(|(h, w, c)| {
        (
            tensor_spec(h, w, c),
            spec_like(h, w, 1, 2),
            prop::bool::weighted(0.8),
            prop::bool::weighted(0.9),
        )
    });
    run(
        "max_pool_2x2_never_panics",
        6000,
        case,
        |(i, mut o, same_zp, same_c)| {
            if same_zp {
                o.zp = i.zp;
            }
            if same_c {
                o.c = i.c;
                o.stride = o.stride.max(o.c.saturating_add(o.offset.min(3)));
            }
            let x = i.alloc();
            let mut y = o.alloc();
            let r = max_pool_2x2(
                TensorRef {
                    data: &x,
                    layout: i.layout(),
                    zero_point: i.zp,
                },
                TensorMut {
                    data: &mut y,
                    layout: o.layout(),
                    zero_point: o.zp,
                },
            );
            let valid = i.valid(&x)
                && o.valid(&y)
                && i.h >= 2
                && i.w >= 2
                && (i.h / 2, i.w / 2, i.c) == (o.h, o.w, o.c)
                && i.zp == o.zp;
            tally(valid);
            prop_assert_eq!(r.is_ok(), valid, "{:?}", r);
            Ok(())
        },
    );
    assert_mix("max_pool_2x2_never_panics");
}

#[test]
fn concat_never_panics() {
    let case = (dim(), dim(), dim()).prop_flat_map(|(h, w, ca)| {
        (
            tensor_spec(h, w, ca),
            spec_like(h, w, 1, 1),
            spec_like(h, w, 1, 1),
            prop::bool::weighted(0.7),
            prop::bool::weighted(0.8),
        )
    });
    run(
        "concat_never_panics",
        6000,
        case,
        |(a, mut b, mut o, same_c, same_zp)| {
            if same_c {
                o.c = a.c.saturating_add(b.c);
                o.stride = o.c.saturating_add(o.stride.saturating_sub(o.c).min(2));
                if o.offset != usize::MAX {
                    o.offset = o.offset.min(o.stride - o.c.min(o.stride));
                }
            }
            if same_zp {
                b.zp = a.zp;
                o.zp = a.zp;
            }
            let (x1, x2) = (a.alloc(), b.alloc());
            let mut y = o.alloc();
            let r = concat_channels(
                TensorRef {
                    data: &x1,
                    layout: a.layout(),
                    zero_point: a.zp,
                },
                TensorRef {
                    data: &x2,
                    layout: b.layout(),
                    zero_point: b.zp,
                },
                TensorMut {
                    data: &mut y,
                    layout: o.layout(),
                    zero_point: o.zp,
                },
            );
            let valid = a.valid(&x1)
                && b.valid(&x2)
                && o.valid(&y)
                && (a.h, a.w) == (o.h, o.w)
                && (b.h, b.w) == (o.h, o.w)
                && a.c.checked_add(b.c) == Some(o.c)
                && a.zp == o.zp
                && b.zp == o.zp;
            tally(valid);
            prop_assert_eq!(r.is_ok(), valid, "concat {:?}", r);

            // copy_channels: a into o's window.
            let r = copy_channels(
                TensorRef {
                    data: &x1,
                    layout: a.layout(),
                    zero_point: a.zp,
                },
                TensorMut {
                    data: &mut y,
                    layout: o.layout(),
                    zero_point: o.zp,
                },
            );
            let valid =
                a.valid(&x1) && o.valid(&y) && (a.h, a.w, a.c) == (o.h, o.w, o.c) && a.zp == o.zp;
            prop_assert_eq!(r.is_ok(), valid, "copy {:?}", r);
            Ok(())
        },
    );
    assert_mix("concat_never_panics");
}

#[test]
fn head_never_panics() {
    /// How the exp table is broken, if at all.
    #[derive(Debug, Clone, Copy)]
    enum Fault {
        None,
        Entry(usize, i32),
        Length(usize),
        ZeroFirst,
    }
    let fault = prop_oneof![
        20 => Just(Fault::None),
        1 => (0usize..256, prop_oneof![Just(-1), Just((1 << 30) + 1), Just(i32::MIN), Just(i32::MAX)])
            .prop_map(|(i, v)| Fault::Entry(i, v)),
        1 => (0usize..=300).prop_map(Fault::Length),
        1 => Just(Fault::ZeroFirst),
    ];
    let case = (
        dim(),
        dim(),
        prop_oneof![30 => 1usize..=8, 1 => Just(256usize), 1 => Just(257usize), 1 => dim()],
    )
        .prop_flat_map(move |(h, w, c)| {
            (
                tensor_spec(h, w, c),
                (
                    prop::collection::vec(0i32..=(1 << 30), 256),
                    1i32..=(1 << 30),
                    fault.clone(),
                )
                    .prop_map(|(mut t, t0, f)| {
                        t[0] = t0;
                        match f {
                            Fault::None => {}
                            Fault::Entry(i, v) => t[i] = v,
                            Fault::Length(n) => t.resize(n, 7),
                            Fault::ZeroFirst => t[0] = 0,
                        }
                        t
                    }),
                any::<bool>(),
                prop_oneof![40 => Just(0usize), 1 => 1usize..=3],
                len(),
                len(),
            )
        });
    run(
        "head_never_panics",
        6000,
        case,
        |(t, table, le_storage, trim, lc, lq)| {
            let x = t.alloc();
            let pixels = t.h.checked_mul(t.w);
            let mut classes = vec![0u8; pick(lc, pixels)];
            let mut conf = vec![0u16; pick(lq, pixels)];
            let bytes = le(&table, trim);
            let tv = if le_storage {
                I32s::Le(&bytes)
            } else {
                I32s::Native(&table)
            };
            let r = argmax_confidence(
                TensorRef {
                    data: &x,
                    layout: t.layout(),
                    zero_point: t.zp,
                },
                tv,
                &mut classes,
                &mut conf,
            );
            let table_ok = table.len() == 256
                && (!le_storage || trim == 0)
                && table[0] >= 1
                && table.iter().all(|v| (0..=(1 << 30)).contains(v));
            let valid = t.valid(&x)
                && t.c <= 256
                && table_ok
                && pixels == Some(classes.len())
                && pixels == Some(conf.len());
            tally(valid);
            prop_assert_eq!(r.is_ok(), valid, "{:?}", r);
            Ok(())
        },
    );
    assert_mix("head_never_panics");
}
