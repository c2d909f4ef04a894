//! Parse a 1,000,000-row reads.csv (plain, and gzip-compressed: both
//! stream in), and parse + align it to a 30 Hz trajectory.
//!
//! `cargo bench -p tagtwin-io --bench read_align -- --warm-up-time 1 --measurement-time 5 --sample-size 10`
#![allow(clippy::unwrap_used)]

use std::fmt::Write as _;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{AlignOptions, Antenna, Device, Trajectory, align_reads};
use tagtwin_io::reads::parse_reads;

const N_READS: usize = 1_000_000;
const N_TAGS: usize = 1000;
const SPAN_S: f64 = 600.0;

/// A reads.csv with deterministic pseudo-random content (xorshift).
fn reads_csv() -> String {
    let mut s = String::with_capacity(N_READS * 80);
    s.push_str("time_s,epc,antenna,rssi_dbm,phase_rad,frequency_hz,round\n");
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for i in 0..N_READS {
        let t = SPAN_S * i as f64 / N_READS as f64;
        let r = next();
        let tag = r % N_TAGS as u64;
        let ant = 1 + (r >> 20) % 4;
        let rssi = -40.0 - ((r >> 24) % 400) as f64 / 10.0;
        let phase = ((r >> 34) % 4096) as f64 * std::f64::consts::TAU / 4096.0;
        let freq = 902.75e6 + 0.5e6 * ((r >> 50) % 50) as f64;
        let _ = writeln!(
            s,
            "{t},3034abcd{tag:016x},{ant},{rssi},{phase},{freq},{}",
            i / 500
        );
    }
    s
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
    let csv = reads_csv();
    let traj = trajectory();
    let device = Device {
        antennas: (1..=4)
            .map(|port| Antenna {
                port,
                ..Antenna::default()
            })
            .collect(),
        ..Device::default()
    };
    let opts = AlignOptions::default();
    let mut g = c.benchmark_group("reads_1M");
    g.sample_size(10);
    g.bench_function("parse", |b| {
        b.iter(|| parse_reads(black_box(csv.as_bytes()), "bench.csv").unwrap())
    });
    let gz = {
        use std::io::Write as _;
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(csv.as_bytes()).unwrap();
        e.finish().unwrap()
    };
    g.bench_function("parse_gz", |b| {
        b.iter(|| parse_reads(black_box(&gz), "bench.csv.gz").unwrap())
    });
    g.bench_function("parse_align", |b| {
        b.iter(|| {
            let log = parse_reads(black_box(csv.as_bytes()), "bench.csv").unwrap();
            let a = align_reads(&log, Some(&traj), &device, &opts);
            assert_eq!(a.reads.len(), N_READS);
            a
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
