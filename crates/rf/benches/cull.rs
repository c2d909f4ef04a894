//! Issue 19, "Bounded work": the cost of the image-source rays of a store
//! scene with `N` planes, with and without plane culling
//! ([`tagtwin_rf::cull`]).
//! `cargo bench -p tagtwin-rf --bench cull`
//!
//! One hologram evaluation of `localize --reflectors` computes the rays of
//! every read for one tag position. Here: 1,000 antenna positions of an
//! aisle sweep (2 m along x, swaying ±15 cm in height) and 8 tag positions
//! in the 0.6 m box a search covers, so 8,000 ray sets per iteration:
//! - `full/N`: [`rays_into`] over every plane (the cost before culling);
//! - `culled/N`: [`cull_into`] once per antenna position for the box,
//!   then [`rays_into_culled`] (the culling's own time included).
//!
//! The scene: rows of shelf bays 2.4 m apart on both sides of the aisle,
//! 1.2 m bays with five two-sided boards (6 dB through them), a back panel
//! and a divider each, over a floor; bays are added outward from the tag
//! until there are `N` planes. The setup checks that both give the same
//! rays and prints the planes kept per antenna position.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use tagtwin_rf::{Aabb, Reflector, cull_into, rays_into, rays_into_culled};

/// Store shelving with `n` planes, nearest bays first.
fn store(n: usize) -> Vec<Reflector> {
    let panel = |o: [f64; 3], normal: [f64; 3], u: [f64; 3], half: [f64; 2], loss: f64| Reflector {
        name: String::new(),
        origin: o,
        normal,
        u,
        half_extent: Some(half),
        coefficient: -0.8,
        transmission_loss_db: loss,
    };
    let mut out = vec![Reflector::floor(0.0, -0.4)];
    for k in 0usize.. {
        // Bays 0, -1, 1, -2, 2, ... along x, in the three nearest rows.
        let i = if k % 2 == 0 {
            (k / 2) as f64
        } else {
            -((k / 2 + 1) as f64)
        };
        for row in [0.0, -1.0, 1.0, -2.0, 2.0] {
            let (x, y) = (1.2 * i, 1.2 + 2.4 * row);
            for z in [0.3, 0.7, 1.1, 1.5, 1.9] {
                for nz in [1.0, -1.0] {
                    out.push(panel(
                        [x, y + 0.2, z],
                        [0.0, 0.0, nz],
                        [1.0, 0.0, 0.0],
                        [0.6, 0.2],
                        6.0,
                    ));
                }
            }
            out.push(panel(
                [x, y + 0.4, 1.1],
                [0.0, -1.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.6, 1.1],
                0.0,
            ));
            out.push(panel(
                [x + 0.6, y + 0.2, 1.1],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.2, 1.1],
                3.0,
            ));
            if out.len() >= n {
                out.truncate(n);
                return out;
            }
        }
    }
    out
}

fn cull(c: &mut Criterion) {
    let antennas: Vec<Point3<f64>> = (0..1000)
        .map(|i| {
            let t = i as f64 / 999.0;
            Point3::new(-1.0 + 2.0 * t, 0.0, 1.0 + 0.15 * (12.0 * t).sin())
        })
        .collect();
    let centre = Point3::new(0.1, 1.05, 0.95);
    let tags_box = Aabb::around(&centre, 0.3);
    let tags: Vec<Point3<f64>> = (0..8)
        .map(|k| {
            centre
                + Vector3::new(0.25, 0.25, 0.25).component_mul(&Vector3::new(
                    if k & 1 == 0 { -1.0 } else { 1.0 },
                    if k & 2 == 0 { -1.0 } else { 1.0 },
                    if k & 4 == 0 { -1.0 } else { 1.0 },
                ))
        })
        .collect();
    let mut g = c.benchmark_group("rays_1000_antennas_8_tags");
    g.sample_size(10);
    for n in [15, 150, 1000, 3000] {
        let refl = store(n);
        // Check and count once.
        let (mut sp, mut bl, mut a, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut kept, mut rays) = (0usize, 0usize);
        for p in &antennas {
            cull_into(p, &tags_box, &refl, &mut sp, &mut bl);
            kept += sp.len() + bl.len();
            for x in &tags {
                rays_into(p, x, &refl, &mut a);
                rays_into_culled(p, x, &refl, &sp, &bl, &mut b);
                assert_eq!(a, b, "culled rays differ at {p:?} -> {x:?}");
                rays += a.len();
            }
        }
        eprintln!(
            "rays/{n}: {:.1} of {n} planes kept per antenna position, {:.2} rays per ray set, identical rays",
            kept as f64 / antennas.len() as f64,
            rays as f64 / (antennas.len() * tags.len()) as f64
        );
        if n <= 1000 {
            g.bench_with_input(BenchmarkId::new("full", n), &refl, |bch, refl| {
                let mut out = Vec::new();
                bch.iter(|| {
                    let mut s = 0.0;
                    for p in &antennas {
                        for x in &tags {
                            rays_into(p, x, refl, &mut out);
                            s += out.len() as f64;
                        }
                    }
                    s
                });
            });
        }
        g.bench_with_input(BenchmarkId::new("culled", n), &refl, |bch, refl| {
            let (mut out, mut sp, mut bl) = (Vec::new(), Vec::new(), Vec::new());
            bch.iter(|| {
                let mut s = 0.0;
                for p in &antennas {
                    cull_into(p, &tags_box, refl, &mut sp, &mut bl);
                    for x in &tags {
                        rays_into_culled(p, x, refl, &sp, &bl, &mut out);
                        s += out.len() as f64;
                    }
                }
                s
            });
        });
    }
    g.finish();
}

criterion_group!(benches, cull);
criterion_main!(benches);
