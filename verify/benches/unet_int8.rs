//! Int8 UNet inference speed: random-weight seed-topology UNets (5 levels, 8 and 16
//! features, 256x256x3 RGB input, 4 classes) written to a blob and run by
//! `regolith_core::model::engine::run`, one frame per iteration, single thread.
//!
//! `cargo bench -p regolith-verify --bench unet_int8` prints MACs per frame (every conv
//! and transposed conv, padding taps counted) and arena bytes, then criterion's timings.
//!
//! With `UNET_ONE_FRAME=8` (or `16`) in the environment the binary runs exactly one
//! forward pass of that UNet and exits (for `bench/unet_callgrind.sh`); `UNET_REPEAT=n`
//! makes it `n` passes and prints the mean time per frame (a quick check without
//! criterion).

#[path = "../tests/model_common/mod.rs"]
mod model_common;

use criterion::{criterion_group, Criterion, Throughput};
use model_common::{unet, Rng};
use regolith_core::model::{run, Input, ModelView};
use regolith_core::nn::{conv2d_macs, transpose_conv_2x2_macs, Shape};
use regolith_quant::blob_writer::{write, GraphDesc, LayerDesc, PlanOptions};
use std::hint::black_box;

const LEVELS: usize = 5;
const SIDE: usize = 256;
const CLASSES: usize = 4;

fn shape(g: &GraphDesc, t: usize) -> Shape {
    let [h, w, c] = g.tensors[t].shape;
    Shape::new(h, w, c)
}

/// Multiply-accumulates of one frame.
pub fn macs(g: &GraphDesc) -> u64 {
    g.layers
        .iter()
        .map(|l| match l {
            LayerDesc::Conv {
                k, input, output, ..
            } => conv2d_macs(shape(g, *input), g.tensors[*output].shape[2], *k),
            LayerDesc::TransposeConv2x2 { input, output, .. } => {
                transpose_conv_2x2_macs(shape(g, *input), g.tensors[*output].shape[2])
            }
            _ => 0,
        })
        .sum()
}

/// A model, its input and output buffers, ready to run.
pub struct Frame {
    pub blob: Vec<u8>,
    pub rgb: Vec<u8>,
    pub arena: Vec<i8>,
    pub classes: Vec<u8>,
    pub conf: Vec<u16>,
    pub macs: u64,
}

pub fn frame(features: usize) -> Frame {
    let g = unet(
        LEVELS,
        features,
        SIDE,
        SIDE,
        CLASSES,
        0x5eed + features as u64,
    );
    let (blob, _) = write(&g, PlanOptions::default()).unwrap();
    let arena_len = ModelView::new_checked(&blob).unwrap().arena_len();
    let mut rng = Rng::new(7);
    let rgb = (0..SIDE * SIDE * 3).map(|_| rng.next() as u8).collect();
    Frame {
        blob,
        rgb,
        arena: vec![0i8; arena_len],
        classes: vec![0u8; SIDE * SIDE],
        conf: vec![0u16; SIDE * SIDE],
        macs: macs(&g),
    }
}

/// One forward pass.
#[inline(never)]
pub fn run_frame(
    v: &ModelView<'_>,
    rgb: &[u8],
    arena: &mut [i8],
    classes: &mut [u8],
    conf: &mut [u16],
) {
    run(v, Input::Rgb(black_box(rgb)), arena, classes, conf).unwrap();
    black_box(classes);
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("unet_int8");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(8));
    group.warm_up_time(std::time::Duration::from_secs(1));
    for features in [8usize, 16] {
        let mut f = frame(features);
        println!(
            "UNet-{features} {SIDE}x{SIDE}x3, {LEVELS} levels, {CLASSES} classes: {} MACs/frame ({:.3} GMAC), arena {} bytes",
            f.macs,
            f.macs as f64 * 1e-9,
            f.arena.len()
        );
        group.throughput(Throughput::Elements(f.macs));
        group.bench_function(format!("unet{features}_256x256"), |b| {
            let Frame {
                blob,
                rgb,
                arena,
                classes,
                conf,
                ..
            } = &mut f;
            let v = ModelView::new_checked(blob).unwrap();
            b.iter(|| run_frame(&v, rgb, arena, classes, conf))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);

fn main() {
    if let Ok(v) = std::env::var("UNET_ONE_FRAME") {
        let features: usize = v.parse().expect("UNET_ONE_FRAME: 8 or 16");
        let mut f = frame(features);
        let v = ModelView::new_checked(&f.blob).unwrap();
        let repeat: usize = std::env::var("UNET_REPEAT")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(1);
        let t = std::time::Instant::now();
        for _ in 0..repeat {
            run_frame(&v, &f.rgb, &mut f.arena, &mut f.classes, &mut f.conf);
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / repeat as f64;
        println!(
            "UNet-{features}: {ms:.1} ms/frame ({:.2} GMAC/s) over {repeat} frame(s)",
            f.macs as f64 / ms * 1e-6
        );
        println!(
            "UNet-{features}: {} MACs/frame, arena {} bytes, class[0] {}",
            f.macs,
            f.arena.len(),
            f.classes[0]
        );
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
