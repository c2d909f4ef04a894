//! Every method of `localize` on a store subset (issue 14): the `store`
//! preset (seed 1, its full physics: drawn link constants, second-order
//! multipath, diffuse scatter, 50 FCC channels) with only the tags of the
//! first gondola column kept (x < 0.6 m, about 500 tags, each read from one
//! aisle walk; one read in 8 kept, see below), localized along the
//! estimated trajectory through the same
//! `pipeline::run` as `tagtwin localize`, analytic read model, defaults.
//! One iteration is the whole subset; divide by the tag count printed at
//! the start for the time per tag.
//!
//! `cargo bench -p tagtwin-locate --bench store -- --warm-up-time 1 --measurement-time 20`
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_core::{AlignOptions, align_reads};
use tagtwin_locate::ScanEvidence;
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::pipeline::{self, Method, NoProgress, PipelineConfig};

fn store(c: &mut Criterion) {
    let mut sc = tagtwin_sim::preset("store", 1).unwrap();
    sc.scene.tags.retain(|t| t.position[0] < 0.6);
    // The radio only: no map, images or marker observations.
    sc.config.map.enabled = false;
    sc.config.images.enabled = false;
    sc.config.marker_observations.enabled = false;
    let mut ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap();
    // With a twentieth of the tags in the field the Gen2 rounds are
    // shorter and each tag is read about 8x as often as in the whole
    // store; keep one read in 8 (a fixed xorshift draw, as replies lost to
    // collisions) for the whole store's 25-30 reads per tag.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    ds.reads.reads.retain(|_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x.is_multiple_of(8)
    });
    let align = AlignOptions::default();
    let al = align_reads(&ds.reads, Some(&ds.trajectory_est), &ds.device, &align);
    let scan = ScanEvidence::new(&ds.reads, Some(&ds.trajectory_est), &ds.device, &al)
        .with_align_options(align);
    let model = AnalyticModel::from_device(&ds.device);
    let model: &dyn ReadModel = &model;
    eprintln!(
        "store subset: {} tags, {} reads",
        ds.truth.len(),
        ds.reads.reads.len()
    );
    let mut g = c.benchmark_group("store_subset");
    g.sample_size(10);
    for method in [Method::Centroid, Method::Sar, Method::Auto, Method::Pf] {
        let cfg = PipelineConfig::with_method(method);
        g.bench_function(method.name(), |b| {
            b.iter(|| pipeline::run(&scan, model, &cfg, &NoProgress))
        });
    }
    g.finish();
}

criterion_group!(benches, store);
criterion_main!(benches);
