//! Issue 15, "Speed": `refine` (the RF bundle adjustment) on the simulated
//! retail-rack walk (40 tags, 120 s, the preset's physics).
//! `cargo bench -p tagtwin-locate --bench refine` (target: under 5 s on 2
//! cores for the whole refinement).
//!
//! Cases:
//! - `sar_start`: the point-source start (joint channel offsets, sar on
//!   every tag), what `localize --method sar` does.
//! - `adjust_rig`: one adjustment of lever arm, clock, offsets and tags
//!   from that start (no trajectory correction).
//! - `adjust_all`: one adjustment of every block, with the trajectory
//!   correction (knots every 0.5 s: 723 more unknowns).
//! - `run_all`: the whole `refine::run` (two rounds of start and
//!   adjustment), what `tagtwin refine` runs.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_locate::refine::{RefineConfig, parse_blocks, refine, run, sar_start};

fn bench(c: &mut Criterion) {
    let sc = tagtwin_sim::preset("retail-rack", 1).expect("preset");
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).expect("simulate");
    let (log, traj, dev) = (&ds.reads, &ds.trajectory_est, &ds.device);
    let all = RefineConfig::default();
    let rig = RefineConfig {
        solve: Some(parse_blocks("lever,clock,offsets,tags").expect("blocks")),
        ..RefineConfig::default()
    };
    let start = sar_start(log, traj, dev, &all).expect("start");
    let mut g = c.benchmark_group("refine_retail_rack");
    g.sample_size(10);
    g.bench_function("sar_start", |b| {
        b.iter(|| sar_start(log, traj, dev, &all).expect("start"))
    });
    g.bench_function("adjust_rig", |b| {
        b.iter(|| refine(log, traj, dev, &start, &rig).expect("refine"))
    });
    g.bench_function("adjust_all", |b| {
        b.iter(|| refine(log, traj, dev, &start, &all).expect("refine"))
    });
    g.bench_function("run_all", |b| {
        b.iter(|| run(log, traj, dev, &all).expect("run"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
