//! Issue 4, "Speed": time of the phase localizer (`sar`) on ONE tag with
//! about 3,000 reads with phase, single-threaded.
//! `cargo bench -p tagtwin-locate --bench sar` (target: under 5 ms per tag).
//!
//! The reads are a synthetic handheld sweep built directly (no simulator):
//! the antenna passes 2 m along x in front of a tag 1 m away, swaying up
//! and down by ±15 cm twice (a 2-D aperture, so all three axes are
//! observable) with 2 cm of hand wobble in range, aimed at the shelf: a
//! path of about 2.6 m in 15 s. 200 reads per second with jittered spacing
//! (one tag in the field, as a handheld reader reports it).
//! The reader hops every 0.2 s over 16 carriers spread across the FCC band
//! in a fresh random order per cycle; every carrier has its own phase
//! offset. Phase: `4π d/λ + c_f`, 0.1 rad noise, wrapped to the period and
//! quantized to 12 bits. The estimator gets the true antenna poses, and
//! runs inside a one-thread rayon pool (single-threaded whatever it does
//! inside; the pool adds a few microseconds per call).
//!
//! Cases:
//! - `free_3d`: no region (the default one: the antenna box grown by 1.5 m).
//! - `region_1m`: [`SarConfig::region`] a 1 m box around the tag.
//! - `pi_free_3d`, `pi_region_1m`: the same with phase reported modulo π.
//!
//! - `retail_rack_multipath`: the retail-rack tag with the most reads from
//!   the simulator (FCC hopping over 50 channels, multipath from the floor,
//!   shelves and walls, true poses), with the default settings (the lobe
//!   search runs only when the closed-form result is not coherent).
//! - `retail_rack_global`: the same tag with [`SarConfig::global_search`]:
//!   the cost of the lobe search near the start and over the whole default
//!   region, which a tag with an incoherent fit (strong multipath, or phase
//!   too sparse to unwrap) pays.
//! - `retail_rack_reflectors`: the same tag with the scene's reflectors
//!   modelled ([`SarConfig::reflectors`], `localize --reflectors`): the
//!   cost of the image-source search around the point-source estimate.
//!
//! Each case prints its read and channel counts and the error of the
//! estimate once in its setup, so the time is that of a correct answer.
#![allow(missing_docs)]

use std::f64::consts::{PI, TAU};
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{Device, Epc, PhaseSign, Read, TagId, wavelength_m};
use tagtwin_locate::sar::{PhaseSar, SarConfig};
use tagtwin_locate::steps::Region;
use tagtwin_locate::{Localizer, ScanEvidence, TagEvidence};
use tagtwin_rf::phase;
use tagtwin_sim::noise;

/// Reads in the sweep.
const N_READS: usize = 3000;
/// Mean spacing of reads, s (200 reads/s).
const READ_DT_S: f64 = 0.005;
/// Time on one carrier, s.
const DWELL_S: f64 = 0.2;
/// Carriers hopped over.
const N_CHANNELS: usize = 16;
/// Phase noise, rad (one sigma).
const PHASE_NOISE_RAD: f64 = 0.1;

/// One tag's reads and the antenna pose of each.
struct Sweep {
    reads: Vec<Read>,
    poses: Vec<Isometry3<f64>>,
    tag: Vector3<f64>,
    channels: usize,
    duration_s: f64,
    path_m: f64,
}

/// The synthetic handheld sweep with phase wrapped to `period`.
fn sweep(seed: u64, period: f64) -> Sweep {
    let tag = Vector3::new(0.12, 1.0, 1.05);
    let freqs: Vec<f64> = (0..N_CHANNELS)
        .map(|i| 902.75e6 + 1.5e6 * i as f64)
        .collect();
    let offsets: Vec<f64> = (0..N_CHANNELS)
        .map(|i| noise::uniform(noise::key(seed, &[0xc4a, i as u64])) * TAU)
        .collect();
    // Random hop order: a fresh permutation of the carriers per cycle.
    let channel_at = |t: f64| {
        let idx = (t / DWELL_S).floor() as u64;
        let (cycle, pos) = (idx / N_CHANNELS as u64, (idx % N_CHANNELS as u64) as usize);
        let mut perm: Vec<(u64, usize)> = (0..N_CHANNELS)
            .map(|i| (noise::key(seed, &[0x409, cycle, i as u64]), i))
            .collect();
        perm.sort_unstable();
        perm[pos].1
    };
    let duration = N_READS as f64 * READ_DT_S;
    let antenna_at = |t: f64| {
        let s = t / duration;
        let p = Vector3::new(
            -1.0 + 2.0 * s,
            0.02 * (TAU * t / 3.0).sin(),
            1.0 + 0.15 * (TAU * t / 7.5).sin(),
        );
        // Aimed at the shelf, boresight (+z of the antenna) towards +y.
        let aim = Vector3::new(0.6 * p.x, 1.0, 1.0) - p;
        let rot = UnitQuaternion::face_towards(&aim, &Vector3::z());
        Isometry3::from_parts(Translation3::from(p), rot)
    };
    let mut t = 0.0;
    let mut reads = Vec::with_capacity(N_READS);
    let mut poses = Vec::with_capacity(N_READS);
    let mut path_m = 0.0;
    let mut last: Option<Vector3<f64>> = None;
    let mut used = [false; N_CHANNELS];
    for i in 0..N_READS {
        t += READ_DT_S * (0.5 + noise::uniform(noise::key(seed, &[0xd7, i as u64])));
        let pose = antenna_at(t);
        let p = pose.translation.vector;
        if let Some(q) = last {
            path_m += (p - q).norm();
        }
        last = Some(p);
        let ch = channel_at(t);
        used[ch] = true;
        let d = (tag - p).norm();
        let raw = phase::round_trip_phase_rad(d, wavelength_m(freqs[ch]))
            + offsets[ch]
            + PHASE_NOISE_RAD * noise::normal(noise::key(seed, &[0x9a, i as u64]));
        let mut r = Read::new(t, TagId(0));
        r.phase_rad = Some(phase::quantize(phase::wrap(raw, period), period, 12));
        r.frequency_hz = Some(freqs[ch]);
        r.rssi_dbm = Some(-55.0);
        r.round = Some(i as u64);
        reads.push(r);
        poses.push(pose);
    }
    Sweep {
        reads,
        poses,
        tag,
        channels: used.iter().filter(|u| **u).count(),
        duration_s: t,
        path_m,
    }
}

fn sar(c: &mut Criterion) {
    let epc: Epc = "3034000000000000000000b4".parse().expect("a valid hex EPC");
    // One thread, whatever the estimator does inside.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut g = c.benchmark_group("sar_one_tag_3000_reads");
    g.sample_size(10);
    for (name, period, with_region) in [
        ("free_3d", TAU, false),
        ("region_1m", TAU, true),
        ("pi_free_3d", PI, false),
        ("pi_region_1m", PI, true),
    ] {
        let sw = sweep(1, period);
        let mut device = Device::default();
        device.reader.phase_period_rad = period;
        device.reader.phase_sign = PhaseSign::Positive;
        let region = with_region.then(|| {
            let (lo, hi) = (sw.tag.add_scalar(-0.5), sw.tag.add_scalar(0.5));
            Region::from_array([lo.x, lo.y, lo.z, hi.x, hi.y, hi.z])
        });
        let m = PhaseSar::new(SarConfig {
            region,
            ..Default::default()
        });
        let obs = TagEvidence {
            id: tagtwin_core::TagId(0),
            epc: &epc,
            reads: sw
                .reads
                .iter()
                .zip(&sw.poses)
                .map(|(r, p)| (r, *p))
                .collect(),
        };
        let range = sw
            .poses
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
                let d = (sw.tag - p.translation.vector).norm();
                (lo.min(d), hi.max(d))
            });
        let t0 = Instant::now();
        let est = pool.install(|| {
            m.localize(
                &obs,
                &ScanEvidence::new(&Default::default(), None, &device, &Default::default()),
            )
        });
        let once_ms = t0.elapsed().as_secs_f64() * 1e3;
        let err = est.position.map_or_else(
            || "unlocalized".to_string(),
            |p| format!("{:.2} mm", (p - sw.tag).norm() * 1e3),
        );
        let sigma = est.sigma.map_or_else(
            || "none".to_string(),
            |s| format!("[{:.2}, {:.2}, {:.2}] mm", s.x * 1e3, s.y * 1e3, s.z * 1e3),
        );
        eprintln!(
            "sar/{name}: {} reads, {} channels, period {:.4} rad, {:.1} s, antenna path {:.2} m, \
             range {:.2}-{:.2} m; error {err}, sigma {}, note {:?}; first run {once_ms:.1} ms",
            obs.reads.len(),
            sw.channels,
            period,
            sw.duration_s,
            sw.path_m,
            range.0,
            range.1,
            sigma,
            est.note(),
        );
        g.bench_function(name, |b| {
            b.iter(|| {
                pool.install(|| {
                    m.localize(
                        &obs,
                        &ScanEvidence::new(&Default::default(), None, &device, &Default::default()),
                    )
                })
            });
        });
    }
    // A multipath-rich tag from the simulator.
    let sc = tagtwin_sim::preset("retail-rack", 1).expect("the retail-rack preset");
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).expect("retail-rack simulates");
    let al = tagtwin_core::align_reads(
        &ds.reads,
        Some(&ds.trajectory_true),
        &ds.device,
        &tagtwin_core::AlignOptions::default(),
    );
    let groups = tagtwin_locate::group_by_tag(&ds.reads, &al);
    let (obs, truth) = groups
        .into_iter()
        .max_by_key(|g| g.reads.len())
        .and_then(|g| {
            let t = ds.truth.iter().find(|t| &t.epc == g.epc)?.position;
            Some((g, t))
        })
        .expect("a tag with reads and truth");
    let m = PhaseSar::default();
    let t0 = Instant::now();
    let est = pool.install(|| {
        m.localize(
            &obs,
            &ScanEvidence::new(&Default::default(), None, &ds.device, &Default::default()),
        )
    });
    eprintln!(
        "sar/retail_rack_multipath: {} reads, error {}, note {:?}; first run {:.1} ms",
        obs.reads.len(),
        est.position.map_or_else(
            || "unlocalized".into(),
            |p| format!("{:.1} mm", (p - truth).norm() * 1e3)
        ),
        est.note(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    g.bench_function("retail_rack_multipath", |b| {
        b.iter(|| {
            pool.install(|| {
                m.localize(
                    &obs,
                    &ScanEvidence::new(&Default::default(), None, &ds.device, &Default::default()),
                )
            })
        });
    });
    let m = PhaseSar::new(SarConfig {
        global_search: true,
        ..SarConfig::default()
    });
    let est = pool.install(|| {
        m.localize(
            &obs,
            &ScanEvidence::new(&Default::default(), None, &ds.device, &Default::default()),
        )
    });
    eprintln!(
        "sar/retail_rack_global: error {}",
        est.position.map_or_else(
            || "unlocalized".into(),
            |p| format!("{:.1} mm", (p - truth).norm() * 1e3)
        ),
    );
    g.bench_function("retail_rack_global", |b| {
        b.iter(|| {
            pool.install(|| {
                m.localize(
                    &obs,
                    &ScanEvidence::new(&Default::default(), None, &ds.device, &Default::default()),
                )
            })
        });
    });
    // The same tag with the scene's reflectors modelled (`--reflectors`).
    let m = PhaseSar::new(SarConfig {
        reflectors: ds.scene.reflectors.clone(),
        ..SarConfig::default()
    });
    let est = pool.install(|| {
        m.localize(
            &obs,
            &ScanEvidence::new(&Default::default(), None, &ds.device, &Default::default()),
        )
    });
    eprintln!(
        "sar/retail_rack_reflectors: error {}, note {:?}",
        est.position.map_or_else(
            || "unlocalized".into(),
            |p| format!("{:.1} mm", (p - truth).norm() * 1e3)
        ),
        est.note()
    );
    g.bench_function("retail_rack_reflectors", |b| {
        b.iter(|| {
            pool.install(|| {
                m.localize(
                    &obs,
                    &ScanEvidence::new(&Default::default(), None, &ds.device, &Default::default()),
                )
            })
        });
    });
    g.finish();
}

criterion_group!(benches, sar);
criterion_main!(benches);
