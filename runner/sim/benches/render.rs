//! Criterion benchmarks of the simulator: rendering one 1024x1024 frame (throughput in rays: the
//! primary rays plus the shadow rays the frame casts, so criterion's `Melem/s` is Mrays/s), on
//! the default rayon pool and on one thread, and one full dataset frame (render 1024, roughness
//! at 1024, downscale to 256, true slope, writing the PNG / npy / JSON files).
//!
//! `cargo bench -p regolith-runner --bench render`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use regolith_sim::dataset::{
    frame_setup, frame_spec, produce_frame, scene_world_params, DatasetOptions, Split,
};
use regolith_sim::{render, World};
use std::hint::black_box;

fn benches_render(c: &mut Criterion) {
    let opts = DatasetOptions::default();
    let spec = frame_spec(opts.seed, opts.frames_per_scene, 0);
    let world = World::generate(&scene_world_params(spec.scene_seed, opts.world_size_m));
    let setup = frame_setup(&world, &spec, &opts);
    let probe = render(&world, &setup.camera, &setup.lighting, &setup.render);
    let rays = probe.stats.primary_rays + probe.stats.shadow_rays;
    eprintln!(
        "frame 0 of seed {}: {} primary + {} shadow rays = {rays} rays, {} traversal steps; {} rayon threads",
        opts.seed,
        probe.stats.primary_rays,
        probe.stats.shadow_rays,
        probe.stats.steps,
        rayon::current_num_threads()
    );

    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    g.warm_up_time(std::time::Duration::from_secs(2));
    g.throughput(Throughput::Elements(rays));
    g.bench_function("frame_1024x1024_all_threads", |b| {
        b.iter(|| {
            black_box(render(
                &world,
                &setup.camera,
                &setup.lighting,
                &setup.render,
            ))
        })
    });
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    g.bench_function("frame_1024x1024_1_thread", |b| {
        b.iter(|| {
            one.install(|| {
                black_box(render(
                    &world,
                    &setup.camera,
                    &setup.lighting,
                    &setup.render,
                ))
            })
        })
    });
    g.finish();

    let dir = std::env::temp_dir().join(format!("regolith-bench-render-{}", std::process::id()));
    for sub in ["rgb", "depth", "semantic", "roughness", "slope", "meta"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let mut g = c.benchmark_group("dataset");
    g.sample_size(10);
    g.warm_up_time(std::time::Duration::from_secs(2));
    g.throughput(Throughput::Elements(1));
    g.bench_function("full_frame_1024_to_256_with_files", |b| {
        b.iter(|| {
            black_box(produce_frame(&dir, &world, &spec, Split::Train, &opts, false).unwrap())
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, benches_render);
criterion_main!(benches);
