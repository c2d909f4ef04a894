//! Issue 19, "Bounded work": `localize --method sar --reflectors` on one
//! tag against the number of planes, with and without plane culling
//! ([`SarConfig::cull_reflectors`], `tagtwin_rf::cull`).
//! `cargo bench -p tagtwin-locate --bench reflectors`
//!
//! One tag 1.05 m from an aisle sweep of 1,500 reads (2 m along x, swaying
//! ±15 cm in height, 16 carriers, phase of the direct path with 0.1 rad of
//! noise), single-threaded, an isotropic tag model (`--tag-pattern
//! isotropic`; the axis fit multiplies both cases by about 2.5), and every
//! plane of the scene given to the model (`reflector_reach_m` of 1 km, so
//! the count is that of the scene, not of the planes within 2 m): rows of
//! shelf bays both sides of the aisle (five two-sided boards with a 6 dB
//! loss, a back panel and a divider per 1.2 m bay) over a floor, nearest
//! bays first.
//! - `full/N`: every plane for every read (the cost before culling; run up
//!   to 150 planes, beyond it a sample takes minutes);
//! - `culled/N`: the default.
//!
//! The setup checks that both give the same position (to 1e-12 m) where
//! both run. The phase is that of the direct path while the model has the
//! planes, so the estimate moves by about 0.1 m: a bench of the time, not
//! of the accuracy (that is `retail_rack_reflectors` in the `sar` bench).
#![allow(missing_docs)]

use std::f64::consts::TAU;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{Device, Epc, PhaseSign, Read, TagId, wavelength_m};
use tagtwin_locate::sar::{PhaseSar, SarConfig};
use tagtwin_locate::{Localizer, ScanEvidence, TagEvidence};
use tagtwin_rf::{Reflector, phase};
use tagtwin_sim::noise;

/// Store shelving with `n` planes, nearest bays first (the scene of the
/// `tagtwin-rf` `cull` bench).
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

fn reflectors(c: &mut Criterion) {
    let tag = Vector3::new(0.1, 1.05, 0.95);
    let freqs: Vec<f64> = (0..16).map(|i| 902.75e6 + 1.5e6 * f64::from(i)).collect();
    let (mut reads, mut poses) = (Vec::new(), Vec::new());
    for i in 0..1500u64 {
        let t = i as f64 * 0.01;
        let p = Vector3::new(
            -1.0 + 2.0 * t / 15.0,
            0.0,
            1.0 + 0.15 * (TAU * t / 7.5).sin(),
        );
        let rot = UnitQuaternion::face_towards(&(tag - p), &Vector3::z());
        let ch = ((t / 0.2) as usize * 7) % 16;
        let raw = phase::round_trip_phase_rad((tag - p).norm(), wavelength_m(freqs[ch]))
            + 0.1 * noise::normal(noise::key(1, &[0x9a, i]));
        let mut r = Read::new(t, TagId(0));
        r.phase_rad = Some(phase::wrap(raw, TAU));
        r.frequency_hz = Some(freqs[ch]);
        r.rssi_dbm = Some(-55.0);
        r.round = Some(i);
        reads.push(r);
        poses.push(Isometry3::from_parts(Translation3::from(p), rot));
    }
    let epc: Epc = "3034000000000000000000b4".parse().expect("a valid hex EPC");
    let obs = TagEvidence {
        id: TagId(0),
        epc: &epc,
        reads: reads.iter().zip(&poses).map(|(r, p)| (r, *p)).collect(),
    };
    let mut device = Device::default();
    device.reader.phase_sign = PhaseSign::Positive;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let run = |m: &PhaseSar| {
        pool.install(|| {
            m.localize(
                &obs,
                &ScanEvidence::new(&Default::default(), None, &device, &Default::default()),
            )
        })
    };
    let sar = |n: usize, cull: bool| {
        PhaseSar::new(SarConfig {
            reflectors: store(n),
            reflector_reach_m: 1e3,
            fit_tag_axis: false,
            cull_reflectors: cull,
            ..SarConfig::default()
        })
    };
    let mut g = c.benchmark_group("sar_reflectors_one_tag_1500_reads");
    g.sample_size(10);
    for n in [15, 150, 1000, 3000] {
        let culled = sar(n, true);
        let est = run(&culled);
        let x = est.position.expect("the tag is localized");
        if n <= 150 {
            let full = run(&sar(n, false)).position.expect("the tag is localized");
            assert!((full - x).norm() <= 1e-12, "{n} planes: {full:?} vs {x:?}");
            g.bench_with_input(BenchmarkId::new("full", n), &n, |b, &n| {
                let m = sar(n, false);
                b.iter(|| run(&m));
            });
        }
        eprintln!(
            "reflectors/{n}: error {:.1} mm, note {:?}",
            (x - tag).norm() * 1e3,
            est.note()
        );
        g.bench_with_input(BenchmarkId::new("culled", n), &culled, |b, m| {
            b.iter(|| run(m));
        });
    }
    g.finish();
}

criterion_group!(benches, reflectors);
criterion_main!(benches);
