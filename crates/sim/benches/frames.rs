//! Issue 5: the cost of one camera image of `shelf-markers`
//! (`camera_images::ImageRenderer::render`, 1280 x 720, one thread: the CLI
//! renders frames in parallel), with the default `[frames]` settings and
//! without supersampling and motion blur. `cargo bench -p tagtwin-sim
//! --bench frames` (target: at most about 80 ms per frame in release).
//!
//! Also issue 5's detection speed on rendered frames: `detect_poses`
//! (detection through the lens model + planar pose of every marker) on
//! shelf-markers frames rendered at 960 x 540 (the camera's intrinsics
//! scaled by 0.75), one thread; criterion's "thrpt" is frames per second
//! (target: at least 60).
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use tagtwin_markers::{DetectConfig, Dictionary, detect_poses};
use tagtwin_sim::camera_images::{FrameRenderConfig, ImageRenderer};
use tagtwin_sim::preset;

fn frames(c: &mut Criterion) {
    let sc = preset("shelf-markers", 1).expect("a preset");
    let mut g = c.benchmark_group("frames");
    g.sample_size(20);
    let t = std::time::Instant::now();
    let renderer = ImageRenderer::new(&sc, &FrameRenderConfig::default(), 1).expect("renderer");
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
        let r = ImageRenderer::new(&sc, &cfg, 1).expect("renderer");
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

fn detect_rendered(c: &mut Criterion) {
    let mut sc = preset("shelf-markers", 1).expect("a preset");
    let cam = sc.camera.as_mut().expect("shelf-markers has a camera");
    let s = 0.75;
    (cam.width, cam.height) = (960, 540);
    (cam.fx, cam.fy, cam.cx, cam.cy) = (cam.fx * s, cam.fy * s, cam.cx * s, cam.cy * s);
    let camera = cam.clone();
    let r = ImageRenderer::new(&sc, &FrameRenderConfig::default(), 1).expect("renderer");
    let dict = Dictionary::named(camera.dictionary.as_deref().unwrap_or("DICT_4X4_50"))
        .expect("a predefined dictionary");
    let size = |id: usize| {
        r.markers()
            .iter()
            .find(|m| m.id as usize == id)
            .map(|m| m.size_m)
    };
    let config = DetectConfig::default();
    let frames: Vec<_> = (0..40)
        .filter_map(|k| {
            let t = 0.5 + 1.2 * f64::from(k);
            r.render(k as usize, t, |t| Some(sc.motion.pose(t)))
        })
        .collect();
    let posed: usize = frames
        .iter()
        .map(|f| {
            detect_poses(f, &dict, &config, &camera, size)
                .iter()
                .filter(|d| d.pose.is_some())
                .count()
        })
        .sum();
    println!(
        "{} rendered 960x540 frames, {posed} markers posed ({:.1} per frame)",
        frames.len(),
        posed as f64 / frames.len() as f64
    );
    let mut g = c.benchmark_group("detect_poses_rendered_960x540");
    g.throughput(Throughput::Elements(1));
    let mut k = 0usize;
    g.bench_function("default", |b| {
        b.iter(|| {
            k += 1;
            let f = &frames[k % frames.len()];
            black_box(detect_poses(f, &dict, &config, &camera, size))
        })
    });
    g.finish();
}

criterion_group!(benches, frames, detect_rendered);
criterion_main!(benches);
