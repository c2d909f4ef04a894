//! Issue 7: the cost of the simulated 3D map (`mapping::build_map`) on the
//! presets, with the default [`MapConfig`] and every thread the machine
//! has (as `tagtwin simulate` runs it). `cargo bench -p tagtwin-sim --bench
//! map` (target: the store's map adds at most about 2 s to `tagtwin
//! simulate store` on 2 cores).
//!
//! Each case prints its key frames, depth hits and points once, so the time
//! is that of a known amount of work.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_sim::mapping::{self, MapConfig};
use tagtwin_sim::{Scenario, preset};

/// The scan's end: the sum of its timed segments.
fn end_s(sc: &Scenario) -> f64 {
    sc.segments
        .iter()
        .map(|s| match s.end {
            tagtwin_sim::SegmentEnd::Duration(d) => d,
            tagtwin_sim::SegmentEnd::Rounds(_) => 0.0,
        })
        .sum()
}

fn map(c: &mut Criterion) {
    let mut g = c.benchmark_group("map");
    g.sample_size(10);
    for name in ["retail-rack", "shelf-markers", "rack-calibration", "store"] {
        let sc = preset(name, 1).expect("a preset");
        let cfg = MapConfig::default();
        let end = end_s(&sc);
        let t = std::time::Instant::now();
        let (cloud, st) =
            mapping::build_map(&sc.scene, &sc.motion, sc.camera.as_ref(), end, &cfg, 1);
        println!(
            "{name}: {} key frames, {} hits, {} points (cap voxel {:?}) in {:.3} s",
            st.frames,
            st.hits,
            cloud.len(),
            st.cap_voxel_m,
            t.elapsed().as_secs_f64()
        );
        g.bench_function(name, |b| {
            b.iter(|| {
                black_box(mapping::build_map(
                    &sc.scene,
                    &sc.motion,
                    sc.camera.as_ref(),
                    end,
                    &cfg,
                    1,
                ))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, map);
criterion_main!(benches);
