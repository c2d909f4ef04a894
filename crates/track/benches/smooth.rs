//! The tracker after detection, per frame: screening, the per-frame
//! estimates and the Kalman filter + RTS smoother
//! ([`track_with_covariances`], as `track --frames` runs it), and the
//! paper's windows with their k-means ([`track`] without covariances), on
//! a 44 s sweep at 10 Hz (437 frames, one pose per frame, the size of a
//! `shelf-markers-hard` scan). Criterion's "thrpt" is frames per second.
//!
//! `cargo bench -p tagtwin-track --bench smooth -- --quick`
#![allow(missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};
use std::hint::black_box;
use tagtwin_core::{FrameObservations, Marker, MarkerObservation, Pose};
use tagtwin_track::{MarkerMap, TrackConfig, track, track_with_covariances};

/// 437 frames of a camera 1.5 m in front of marker 0 (at the origin),
/// sweeping ±0.8 m along x with a little noise.
fn scan() -> (Vec<FrameObservations>, Vec<Option<Matrix3<f64>>>, MarkerMap) {
    let marker = Marker {
        id: 0,
        world_from_marker: Pose::identity(),
        size_m: 0.1,
    };
    let map = MarkerMap::new(&[marker]).expect("one valid marker");
    // The camera looks along -z of the marker: a half turn about x.
    let facing = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let frames: Vec<FrameObservations> = (0..437)
        .map(|k| {
            let t = k as f64 * 0.1;
            let jitter = 0.002 * ((k * 7919) % 13) as f64 / 13.0;
            let x = 0.8 * (t * 0.3).sin() + jitter;
            let marker_from_camera =
                Pose::from_parts(Translation3::new(x, 0.05, 1.5 - jitter), facing);
            FrameObservations {
                time_s: t,
                markers: vec![MarkerObservation {
                    marker_id: 0,
                    camera_from_marker: marker_from_camera.inverse(),
                    reprojection_error_px: Some(0.2),
                }],
            }
        })
        .collect();
    let covs = vec![Some(Matrix3::from_diagonal(&Vector3::new(1e-5, 1e-5, 4e-5))); frames.len()];
    (frames, covs, map)
}

fn bench(c: &mut Criterion) {
    let (frames, covs, map) = scan();
    let cfg = TrackConfig::default();
    let id = Pose::identity();
    let n = track_with_covariances(&frames, &covs, &map, &id, &cfg)
        .expect("the sweep is tracked")
        .smoothed
        .len();
    assert!(n >= 400, "{n} smoothed states");
    let mut g = c.benchmark_group("track_437_frames");
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("frame_estimates_kalman_rts", |b| {
        b.iter(|| track_with_covariances(black_box(&frames), &covs, &map, &id, &cfg))
    });
    g.bench_function("windows_kmeans_kalman_rts", |b| {
        b.iter(|| track(black_box(&frames), &map, &id, &cfg))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
