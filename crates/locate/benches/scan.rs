//! The scan-level stages around the estimators at store scale: 1,000,000
//! reads of 10,000 tags over 600 s, grouped per tag (the index of read ids
//! the pipeline uses, and the cloned groups it replaced) and turned into
//! the round table (reads and non-reads) the Bayesian filters use.
//!
//! `cargo bench -p tagtwin-locate --bench scan -- --warm-up-time 1 --measurement-time 5`
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{
    AlignOptions, Antenna, Device, Epc, Read, ReadLog, TagId, Trajectory, align_reads,
};
use tagtwin_locate::rounds::{RoundSource, round_table};
use tagtwin_locate::{TagIndex, group_by_tag};

const N_READS: usize = 1_000_000;
const N_TAGS: u64 = 10_000;
const SPAN_S: f64 = 600.0;

/// Deterministic pseudo-random reads (xorshift), ~190 reads per round as in
/// the simulated store.
fn log() -> ReadLog {
    let mut log = ReadLog::new();
    let epcs: Vec<Epc> = (0..N_TAGS)
        .map(|i| format!("3034abcd{i:016x}").parse().unwrap())
        .collect();
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for i in 0..N_READS {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut r = Read::new(SPAN_S * i as f64 / N_READS as f64, TagId(0));
        r.rssi_dbm = Some(-40.0 - ((x >> 24) % 400) as f64 / 10.0);
        r.phase_rad = Some(((x >> 34) % 4096) as f64 * std::f64::consts::TAU / 4096.0);
        r.frequency_hz = Some(902.75e6 + 0.5e6 * ((x >> 50) % 50) as f64);
        r.tx_power_dbm = Some(24.0);
        r.round = Some(i as u64 / 190);
        log.push(&epcs[(x % N_TAGS) as usize], r);
    }
    log
}

fn trajectory() -> Trajectory {
    let n = (SPAN_S * 30.0) as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / 30.0).collect();
    let poses = times
        .iter()
        .map(|t| {
            Isometry3::from_parts(
                Translation3::new(t.cos(), t.sin(), 0.1 * t),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1 * t),
            )
        })
        .collect();
    Trajectory::new(times, poses).unwrap()
}

fn bench(c: &mut Criterion) {
    let log = log();
    let traj = trajectory();
    let device = Device {
        antennas: vec![Antenna::default()],
        ..Device::default()
    };
    let opts = AlignOptions::default();
    let alignment = align_reads(&log, Some(&traj), &device, &opts);
    assert_eq!(alignment.reads.len(), N_READS);
    let mut g = c.benchmark_group("scan_1M");
    g.sample_size(10);
    g.bench_function("group_index", |b| {
        b.iter(|| TagIndex::build(black_box(&log), &alignment))
    });
    g.bench_function("group_cloned_poses", |b| {
        b.iter(|| group_by_tag(black_box(&log), &alignment))
    });
    g.bench_function("round_table", |b| {
        b.iter(|| {
            round_table(
                black_box(&log),
                Some(&traj),
                &device,
                RoundSource::default(),
                &opts,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
