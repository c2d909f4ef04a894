//! The size: a 1-million-point map with 10 000 tags in 40 zones
//! becomes a twin (build: downsample + zone filing; then the GLB and the
//! HTML page). `cargo bench -p tagtwin-twin --bench twin`.

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_twin::{Twin, TwinInput, TwinOptions};

fn bench(c: &mut Criterion) {
    let (cloud, tags, zones) = tagtwin_twin::synthetic::store(1_000_000, 10_000);
    let input = TwinInput {
        title: "store",
        cloud: Some(&cloud),
        tags: &tags,
        trajectory: None,
        truth: &[],
        zones: &zones,
    };
    let opts = TwinOptions::default();
    let twin = Twin::build(&input, &opts).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "1M points -> {} (voxel {:.3} m), {} tags; glb {:.1} MB, html {:.1} MB",
        twin.cloud.len(),
        twin.voxel_m.unwrap_or(0.0),
        twin.tags.len(),
        twin.glb().len() as f64 / 1e6,
        twin.html().len() as f64 / 1e6
    );
    let mut g = c.benchmark_group("twin_1M_points_10k_tags");
    g.sample_size(10);
    g.bench_function("build", |b| b.iter(|| Twin::build(&input, &opts)));
    g.bench_function("glb", |b| b.iter(|| twin.glb()));
    g.bench_function("html", |b| b.iter(|| twin.html()));
    g.bench_function("all", |b| {
        b.iter(|| {
            let t = Twin::build(&input, &opts).unwrap_or_else(|e| panic!("{e}"));
            (t.glb().len(), t.html().len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
