//! Issue 5: the cost of one camera frame of `shelf-markers`
//! (`frames::FrameRenderer::render`, 1280 x 720, one thread: the CLI
//! renders frames in parallel), with the default `[frames]` settings and
//! without supersampling and motion blur. `cargo bench -p tagtwin-sim
//! --bench frames` (target: at most about 80 ms per frame in release).
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_sim::frames::{FrameRenderConfig, FrameRenderer};
use tagtwin_sim::preset;

fn frames(c: &mut Criterion) {
    let sc = preset("shelf-markers", 1).expect("a preset");
    let mut g = c.benchmark_group("frames");
    g.sample_size(20);
    let t = std::time::Instant::now();
    let renderer = FrameRenderer::new(&sc, &FrameRenderConfig::default(), 1).expect("renderer");
    println!("renderer set up in {:.3} s", t.elapsed().as_secs_f64());
    for (name, cfg) in [
        ("default", FrameRenderConfig::default()),
        (
            "one-sample",
            FrameRenderConfig {
                supersampling: 1,
                exposure_s: 0.0,
                ..FrameRenderConfig::default()
            },
        ),
    ] {
        let r = FrameRenderer::new(&sc, &cfg, 1).expect("renderer");
        // Frames across the sweep: the cost depends on what is in view.
        let times = [6.0, 14.5, 24.8, 33.0, 41.2];
        let mut k = 0usize;
        g.bench_function(name, |b| {
            b.iter(|| {
                let t = times[k % times.len()];
                k += 1;
                black_box(r.render(k, t, |t| Some(sc.motion.pose(t))))
            })
        });
    }
    drop(renderer);
    g.finish();
}

criterion_group!(benches, frames);
criterion_main!(benches);
