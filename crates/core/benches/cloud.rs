//! Issue 7, "Speed": voxel downsampling of a 1-million-point map, single
//! threaded (the twin of a 1M-point cloud and 10k tags must be built in
//! under 5 s in all). `cargo bench -p tagtwin-core --bench cloud`.
//!
//! The cloud is a synthetic scan of a 20 m x 15 m room: the floor, four
//! 3 m walls and 60 box-shaped shelf units (their sides and tops), sampled
//! uniformly at random over the total area (a hash, no RNG crate) with
//! 5 mm of noise along each surface's normal and a colour per surface, then
//! shuffled, as a SLAM map export comes in no particular order.
//!
//! Cases:
//! - `voxel_downsample_2cm`: one pass at 2 cm voxels.
//! - `downsample_to_300k`: the voxel-size search and the final pass to at
//!   most 300 000 points (the default a browser gets).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tagtwin_core::PointCloud;

/// A uniform in [0, 1) from a counter (SplitMix64).
fn u(i: u64) -> f64 {
    let mut z = i
        .wrapping_add(0x9E37_79B9_7F4A_7C15)
        .wrapping_mul(0x2545_F491_4F6C_DD1D);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// An axis-aligned rectangle: origin, two edge vectors, normal axis, colour.
struct Rect {
    o: [f64; 3],
    a: [f64; 3],
    b: [f64; 3],
    n: usize,
    rgb: [u8; 3],
}

fn rects() -> Vec<Rect> {
    let mut r = vec![
        Rect {
            o: [0.0, 0.0, 0.0],
            a: [20.0, 0.0, 0.0],
            b: [0.0, 15.0, 0.0],
            n: 2,
            rgb: [128, 128, 128],
        },
        Rect {
            o: [0.0, 0.0, 0.0],
            a: [20.0, 0.0, 0.0],
            b: [0.0, 0.0, 3.0],
            n: 1,
            rgb: [225, 222, 212],
        },
        Rect {
            o: [0.0, 15.0, 0.0],
            a: [20.0, 0.0, 0.0],
            b: [0.0, 0.0, 3.0],
            n: 1,
            rgb: [225, 222, 212],
        },
        Rect {
            o: [0.0, 0.0, 0.0],
            a: [0.0, 15.0, 0.0],
            b: [0.0, 0.0, 3.0],
            n: 0,
            rgb: [225, 222, 212],
        },
        Rect {
            o: [20.0, 0.0, 0.0],
            a: [0.0, 15.0, 0.0],
            b: [0.0, 0.0, 3.0],
            n: 0,
            rgb: [225, 222, 212],
        },
    ];
    for i in 0..10 {
        for j in 0..6 {
            let (x, y) = (1.0 + 1.8 * i as f64, 1.0 + 2.3 * j as f64);
            let (w, d, h) = (1.2, 0.5, 1.8);
            let c = [72, 96, 140];
            r.push(Rect {
                o: [x, y, 0.0],
                a: [0.0, d, 0.0],
                b: [0.0, 0.0, h],
                n: 0,
                rgb: c,
            });
            r.push(Rect {
                o: [x + w, y, 0.0],
                a: [0.0, d, 0.0],
                b: [0.0, 0.0, h],
                n: 0,
                rgb: c,
            });
            r.push(Rect {
                o: [x, y, h],
                a: [w, 0.0, 0.0],
                b: [0.0, d, 0.0],
                n: 2,
                rgb: c,
            });
            for k in 0..4 {
                let z = 0.1 + 0.4 * k as f64;
                r.push(Rect {
                    o: [x, y, z],
                    a: [w, 0.0, 0.0],
                    b: [0.0, d, 0.0],
                    n: 2,
                    rgb: [165, 125, 85],
                });
            }
        }
    }
    r
}

fn synthetic(n: usize) -> PointCloud {
    let rs = rects();
    let area = |r: &Rect| {
        let cross = [
            r.a[1] * r.b[2] - r.a[2] * r.b[1],
            r.a[2] * r.b[0] - r.a[0] * r.b[2],
            r.a[0] * r.b[1] - r.a[1] * r.b[0],
        ];
        cross.iter().map(|c| c * c).sum::<f64>().sqrt()
    };
    let total: f64 = rs.iter().map(area).sum();
    let mut points = Vec::with_capacity(n);
    let mut colours = Vec::with_capacity(n);
    for r in &rs {
        let k = ((area(r) / total) * n as f64).round() as usize;
        for _ in 0..k {
            let i = points.len() as u64 * 4;
            let (s, t) = (u(i), u(i + 1));
            let noise = 0.005 * (u(i + 2) + u(i + 3) - 1.0) * 1.7;
            let p = [0, 1, 2].map(|a| {
                let along_normal = if a == r.n { noise } else { 0.0 };
                (r.o[a] + s * r.a[a] + t * r.b[a] + along_normal) as f32
            });
            points.push(p);
            colours.push(r.rgb);
        }
    }
    // Shuffle (Fisher-Yates on the hash).
    for i in (1..points.len()).rev() {
        let j = (u(0xABCD_0000 + i as u64) * (i + 1) as f64) as usize;
        points.swap(i, j);
        colours.swap(i, j);
    }
    PointCloud {
        points,
        colours: Some(colours),
    }
}

fn cloud(c: &mut Criterion) {
    let cl = synthetic(1_000_000);
    let t = std::time::Instant::now();
    let (d, v) = cl.downsample_to(300_000);
    println!(
        "{} points -> {} at voxel {:.4} m in {:.3} s (2 cm: {} points)",
        cl.len(),
        d.len(),
        v.unwrap_or(0.0),
        t.elapsed().as_secs_f64(),
        cl.voxel_downsample(0.02).len()
    );
    let mut g = c.benchmark_group("cloud_1m");
    g.sample_size(10);
    g.bench_function("voxel_downsample_2cm", |b| {
        b.iter(|| black_box(cl.voxel_downsample(0.02)))
    });
    g.bench_function("downsample_to_300k", |b| {
        b.iter(|| black_box(cl.downsample_to(300_000)))
    });
    g.finish();
}

criterion_group!(benches, cloud);
criterion_main!(benches);
