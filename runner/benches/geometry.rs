//! Criterion benchmark of the core's geometry path on the built-in 256x256 sample frame,
//! single thread. `bench/geometry_vs_open3d.sh` runs it against Open3D in the same run.

use criterion::{criterion_group, criterion_main, Criterion};
use regolith_core::downscale::DepthRule;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::GridConfig;
use regolith_core::normals::NormalConfig;
use regolith_core::slope_cost::SlopeCostParams;
use regolith_runner::frame_input::{downscale, sample_frame};
use regolith_runner::geometry_run::GeometryRun;
use regolith_sim::scene::SceneOptions;
use std::hint::black_box;

fn geometry(c: &mut Criterion) {
    let (frame, _) = sample_frame(1024, 4, &SceneOptions::default()).expect("sample frame");
    let frame = downscale(frame, 4, &DepthRule::DEFAULT).expect("downscale");
    let config = GeometryConfig {
        camera: frame.camera,
        normals: NormalConfig::DEFAULT,
        slope_cost: SlopeCostParams::DEFAULT,
        grid: GridConfig::DEFAULT,
    };
    let mut run = GeometryRun::new(config).expect("config");
    c.bench_function("geometry_path_256x256", |b| {
        b.iter(|| black_box(run.process(black_box(&frame.depth)).expect("frame")))
    });
    let noisy = SceneOptions {
        noise_mm_at_1m: 1.0,
        seed: 7,
    };
    let (frame, _) = sample_frame(1024, 4, &noisy).expect("sample frame");
    let frame = downscale(frame, 4, &DepthRule::DEFAULT).expect("downscale");
    c.bench_function("geometry_path_256x256_noisy", |b| {
        b.iter(|| black_box(run.process(black_box(&frame.depth)).expect("frame")))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = geometry
}
criterion_main!(benches);
