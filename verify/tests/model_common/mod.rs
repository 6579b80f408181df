//! Shared by the model suites: a deterministic PRNG, a random-weight UNet graph builder
//! and the same UNet composed by hand from direct `regolith_core::nn` calls on `Vec`s
//! (`regolith_quant::trace`, which the quantizer also uses for its report).

#![allow(dead_code)]

use regolith_quant::blob_writer::{ConvParams, GraphDesc, LayerDesc, TensorDesc};
use regolith_sim::rng::SplitMix64;

/// The workspace's SplitMix64 with an integer range helper.
pub struct Rng(pub SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(SplitMix64::new(seed))
    }

    pub fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % ((hi - lo + 1) as u64)) as i64
    }
}

/// A UNet: `levels` resolutions (`levels - 1` pools), `features` at the top, 3 input
/// channels (RGB mode, zero point -128), `classes` logits, a 1x1 head conv and the Head.
pub fn unet(
    levels: usize,
    features: usize,
    h: usize,
    w: usize,
    classes: usize,
    seed: u64,
) -> GraphDesc {
    let mut rng = Rng::new(seed);
    let mut tensors = vec![TensorDesc {
        shape: [h, w, 3],
        zero_point: -128,
    }];
    let mut layers = Vec::new();
    let new_t = |tensors: &mut Vec<TensorDesc>, shape: [usize; 3], zp: i32| {
        tensors.push(TensorDesc {
            shape,
            zero_point: zp,
        });
        tensors.len() - 1
    };
    let params = |rng: &mut Rng, k: usize, cin: usize, cout: usize, relu_zp: Option<i32>| {
        let n = cout * k * k * cin;
        ConvParams {
            weights: (0..n).map(|_| rng.range(-127, 127) as i8).collect(),
            bias: (0..cout).map(|_| rng.range(-3000, 3000) as i32).collect(),
            multipliers: (0..cout)
                .map(|_| rng.range(1 << 30, (1i64 << 31) - 1) as i32)
                .collect(),
            // The accumulator's spread is ~ 4400 sqrt(k^2 cin); scale it to ~ 30 LSB so
            // that activations neither saturate nor collapse (a random net stays varied).
            shifts: {
                let m = 0.0068 / ((k * k * cin) as f64).sqrt();
                let s = m.log2().floor() as i64 + 1;
                (0..cout).map(|_| rng.range(s - 1, s) as i32).collect()
            },
            act_min: relu_zp.unwrap_or(-128),
            act_max: 127,
        }
    };
    let mut cur = 0usize;
    let (mut ch, mut hh, mut ww) = (3usize, h, w);
    let mut skips = Vec::new();
    for lvl in 0..levels {
        let f = features << lvl;
        if lvl > 0 {
            let zp = tensors[cur].zero_point;
            let p = new_t(&mut tensors, [hh / 2, ww / 2, ch], zp);
            layers.push(LayerDesc::MaxPool2x2 {
                input: cur,
                output: p,
            });
            cur = p;
            hh /= 2;
            ww /= 2;
        }
        for j in 0..2 {
            let zp = rng.range(-128, 20) as i32;
            let o = new_t(&mut tensors, [hh, ww, f], zp);
            let pr = params(&mut rng, 3, ch, f, Some(zp));
            layers.push(LayerDesc::Conv {
                k: 3,
                input: cur,
                output: o,
                params: pr,
            });
            cur = o;
            ch = f;
            let _ = j;
        }
        if lvl + 1 < levels {
            skips.push(cur);
        }
    }
    for lvl in (0..levels - 1).rev() {
        let f = features << lvl;
        let skip = skips[lvl];
        let zp = tensors[skip].zero_point;
        hh *= 2;
        ww *= 2;
        let u = new_t(&mut tensors, [hh, ww, f], zp);
        let pr = params(&mut rng, 2, ch, f, Some(zp));
        layers.push(LayerDesc::TransposeConv2x2 {
            input: cur,
            output: u,
            params: pr,
        });
        let c = new_t(&mut tensors, [hh, ww, 2 * f], zp);
        layers.push(LayerDesc::Concat {
            inputs: [skip, u],
            output: c,
        });
        cur = c;
        ch = 2 * f;
        for _ in 0..2 {
            let zp = rng.range(-128, 20) as i32;
            let o = new_t(&mut tensors, [hh, ww, f], zp);
            let pr = params(&mut rng, 3, ch, f, Some(zp));
            layers.push(LayerDesc::Conv {
                k: 3,
                input: cur,
                output: o,
                params: pr,
            });
            cur = o;
            ch = f;
        }
    }
    let zp = rng.range(-20, 20) as i32;
    let logits = new_t(&mut tensors, [h, w, classes], zp);
    let pr = params(&mut rng, 1, ch, classes, None);
    layers.push(LayerDesc::Conv {
        k: 1,
        input: cur,
        output: logits,
        params: pr,
    });
    layers.push(LayerDesc::Head {
        input: logits,
        exp_table: exp_table(0.05),
        head: Default::default(),
    });
    GraphDesc {
        tensors,
        layers,
        input: 0,
        output: logits,
        input_mode: 1,
    }
}

/// `round(2^30 exp(-s d))` (the model tool's offline table).
pub fn exp_table(scale: f64) -> Vec<i32> {
    regolith_quant::quantize::exp_table(scale)
}

/// The graph run layer by layer with direct nn calls, each tensor in its own dense `Vec`.
pub fn run_by_hand(g: &GraphDesc, rgb: &[u8]) -> (Vec<u8>, Vec<u16>) {
    let (c, q, _) = run_by_hand_all(g, rgb);
    (c, q)
}

/// Centres every convolution's output channels over `rgb` (bias = minus the mean
/// accumulator, estimated from the per-channel input means), layer by layer, so that a
/// random network keeps about half its ReLUs alive and its argmax varies from pixel to
/// pixel. Test-fixture tuning only.
pub fn centre_logits(g: &mut GraphDesc, rgb: &[u8]) {
    for li in 0..g.layers.len() {
        let (_, _, bufs) = run_by_hand_all(g, rgb);
        let (input, taps, div) = match &g.layers[li] {
            LayerDesc::Conv { k, input, .. } => (*input, *k * *k, 1.0),
            // Each output pixel of the transposed conv takes one of the 4 taps.
            LayerDesc::TransposeConv2x2 { input, .. } => (*input, 4, 4.0),
            _ => continue,
        };
        let zp = g.tensors[input].zero_point as f64;
        let cin = g.tensors[input].shape[2];
        let x = &bufs[input];
        let pixels = (x.len() / cin) as f64;
        let mean: Vec<f64> = (0..cin)
            .map(|i| {
                x.iter()
                    .skip(i)
                    .step_by(cin)
                    .map(|&v| v as f64 - zp)
                    .sum::<f64>()
                    / pixels
            })
            .collect();
        let per_out = taps * cin;
        let params = match &mut g.layers[li] {
            LayerDesc::Conv { params, .. } | LayerDesc::TransposeConv2x2 { params, .. } => params,
            _ => continue,
        };
        for (o, b) in params.bias.iter_mut().enumerate() {
            let w = &params.weights[o * per_out..(o + 1) * per_out];
            let m: f64 = w
                .iter()
                .enumerate()
                .map(|(j, &wv)| wv as f64 * mean[j % cin])
                .sum::<f64>()
                / div;
            *b = -m.round() as i32;
        }
    }
}

/// [`run_by_hand`], also returning every tensor.
pub fn run_by_hand_all(g: &GraphDesc, rgb: &[u8]) -> (Vec<u8>, Vec<u16>, Vec<Vec<i8>>) {
    let t = regolith_quant::trace::run_all(g, rgb).unwrap();
    (t.classes, t.confidence, t.tensors)
}
