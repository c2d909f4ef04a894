//! A synthetic handheld sweep in front of six markers (the shelf-markers
//! layout): noisy `T_CM`, gross outliers, observations that each filter must
//! reject, and a tracking gap. The smoothed trajectory is measured against
//! the truth.
// Helpers outside #[test] fns unwrap too; clippy.toml only covers tests.
#![allow(clippy::unwrap_used)]

use std::collections::HashSet;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use tagtwin_core::{Marker, Pose};
use tagtwin_track::{
    Estimates, FrameObservations, MarkerMap, MarkerObservation, Rejection, Track, TrackConfig,
    TrackError, WindowConfig, track, track_with_covariances,
};

const FPS: f64 = 30.0;
const GAP: (f64, f64) = (12.0, 14.0);

/// Device pose looking at `target`: x forward, z up (sim's `look_at`).
fn look_at(position: Point3<f64>, target: Point3<f64>) -> Pose {
    let fwd = (target - position).normalize();
    let left = Vector3::z().cross(&fwd).normalize();
    let up = fwd.cross(&left);
    Isometry3::from_parts(
        Translation3::from(position.coords),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[fwd, left, up]),
        )),
    )
}

/// A marker at `position` facing along `normal` (horizontal), +y up.
fn marker(id: u32, position: [f64; 3], normal: Vector3<f64>) -> Marker {
    let z = normal.normalize();
    let y = Vector3::z();
    let x = y.cross(&z);
    Marker {
        id,
        world_from_marker: Isometry3::from_parts(
            Translation3::new(position[0], position[1], position[2]),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                Matrix3::from_columns(&[x, y, z]),
            )),
        ),
        size_m: 0.1,
    }
}

/// The true device trajectory: three horizontal passes 0.75 m in front of
/// the shelf at 0.25 m/s, climbing 0.4 m between them, with a sideways
/// wobble; 24.8 s.
fn truth(t: f64) -> Pose {
    let heights = [0.5, 0.9, 1.3];
    let (xa, xb, speed) = (-0.9, 0.9, 0.25);
    let pass_t = (xb - xa) / speed;
    let climb_t = 0.4 / speed;
    let mut rem = t;
    let mut x = xa;
    let mut z = heights[0];
    for (i, &hz) in heights.iter().enumerate() {
        let dir = if i % 2 == 0 { 1.0 } else { -1.0 };
        let start = if dir > 0.0 { xa } else { xb };
        z = hz;
        if rem <= pass_t {
            x = start + dir * speed * rem;
            break;
        }
        rem -= pass_t;
        x = start + dir * (xb - xa);
        if i + 1 < heights.len() {
            if rem <= climb_t {
                z = hz + speed * rem;
                break;
            }
            rem -= climb_t;
        }
    }
    let y = -0.75 + 0.08 * (std::f64::consts::TAU * t / 5.0).sin();
    look_at(
        Point3::new(x, y, z),
        Point3::new(0.6 * x, 0.3, 0.9 + 0.5 * (z - 0.9)),
    )
}

const DURATION_S: f64 = 3.0 * 7.2 + 2.0 * 1.6;

fn device_from_camera() -> Pose {
    // Optical frame (x right, y down, z forward) in the device frame (x
    // forward, y left, z up), 4 cm ahead and 2 cm above the device origin.
    let r = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    Isometry3::from_parts(
        Translation3::new(0.04, 0.0, 0.02),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

struct Scene {
    markers: Vec<Marker>,
    frames: Vec<FrameObservations>,
    /// (frame index, marker id) of observations given a gross error.
    outliers: HashSet<(usize, u32)>,
    /// Observations injected to be rejected, by reason.
    injected: Vec<(Rejection, usize)>,
}

fn in_image(p_c: &Point3<f64>) -> bool {
    let (fx, cx, cy) = (910.0, 640.0, 360.0);
    p_c.z > 0.05 && {
        let u = fx * p_c.x / p_c.z + cx;
        let v = fx * p_c.y / p_c.z + cy;
        (0.0..1280.0).contains(&u) && (0.0..720.0).contains(&v)
    }
}

fn scene(seed: u64) -> Scene {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut markers = Vec::new();
    for (b, &z) in [0.3, 0.7, 1.1].iter().enumerate() {
        for (j, &x) in [-0.45, 0.45].iter().enumerate() {
            markers.push(marker((2 * b + j) as u32, [x, 0.0, z], -Vector3::y()));
        }
    }
    // A marker on the back panel, facing away from the device.
    let back = marker(6, [0.0, 0.4, 0.9], Vector3::y());
    markers.push(back.clone());
    let t_dc = device_from_camera();
    let unit = Normal::new(0.0, 1.0).unwrap();
    let rot_sigma = 1.0f64.to_radians();
    let mut outliers = HashSet::new();
    let mut counts = [0usize; 7];
    let mut frames = Vec::new();
    let n = (DURATION_S * FPS) as usize;
    for i in 0..=n {
        let t = i as f64 / FPS;
        let world_from_camera = truth(t) * t_dc;
        let camera_from_world = world_from_camera.inverse();
        let mut obs = Vec::new();
        let mut clean = Vec::new();
        if !(t >= GAP.0 && t < GAP.1) {
            for m in &markers[..6] {
                let t_cm = camera_from_world * m.world_from_marker;
                let centre = Point3::from(t_cm.translation.vector);
                let camera_in_marker = t_cm.inverse().translation.vector;
                if !in_image(&centre) || camera_in_marker.z <= 0.0 {
                    continue;
                }
                let range = centre.coords.norm();
                // PnP noise: 1 deg per axis in rotation, 0.4 % of the range
                // across and 1.2 % along the line of sight.
                let d_rot = Vector3::from_fn(|_, _| unit.sample(&mut rng) * rot_sigma);
                let d_t = Vector3::new(
                    0.004 * range * unit.sample(&mut rng),
                    0.004 * range * unit.sample(&mut rng),
                    0.012 * range * unit.sample(&mut rng),
                );
                let mut noisy = Isometry3::from_parts(
                    Translation3::from(t_cm.translation.vector + d_t),
                    UnitQuaternion::from_scaled_axis(d_rot) * t_cm.rotation,
                );
                let u: f64 = rng.random();
                if u < 0.04 {
                    // A gross rotation error about an in-plane axis (the
                    // planar pose ambiguity), 25-50 deg.
                    let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                    let axis = t_cm.rotation * Vector3::new(a.cos(), a.sin(), 0.0);
                    let angle = rng.random_range(25f64..50.0).to_radians();
                    noisy.rotation =
                        UnitQuaternion::from_scaled_axis(axis * angle) * noisy.rotation;
                    outliers.insert((i, m.id));
                } else if u < 0.06 {
                    // A scale error (mis-sized or mis-detected corners).
                    noisy.translation.vector *= rng.random_range(1.25..1.5);
                    outliers.insert((i, m.id));
                }
                clean.push(!outliers.contains(&(i, m.id)));
                obs.push(MarkerObservation {
                    marker_id: m.id,
                    camera_from_marker: noisy,
                    reprojection_error_px: Some(0.4),
                });
            }
        }
        // Observations that must be rejected, one reason per kind.
        // Based on an observation without a gross error, so that no earlier
        // check (behind the marker) takes precedence.
        let base = obs
            .iter()
            .zip(&clean)
            .find(|(_, c)| **c)
            .map(|(o, _)| o.clone());
        let mut inject = |r: Rejection, o: MarkerObservation, obs: &mut Vec<_>| {
            counts[Rejection::ALL.iter().position(|&x| x == r).unwrap()] += 1;
            obs.push(o);
        };
        if i % 50 == 7 {
            let o = MarkerObservation {
                marker_id: 42,
                camera_from_marker: Isometry3::translation(0.0, 0.0, 1.0),
                reprojection_error_px: None,
            };
            inject(Rejection::UnknownMarker, o, &mut obs);
        }
        if i == 333 {
            let mut p = Isometry3::translation(0.0, 0.0, 1.0);
            p.translation.vector.y = f64::NAN;
            let o = MarkerObservation {
                marker_id: 0,
                camera_from_marker: p,
                reprojection_error_px: None,
            };
            inject(Rejection::InvalidPose, o, &mut obs);
        }
        if i % 70 == 3 {
            let o = MarkerObservation {
                marker_id: 6,
                camera_from_marker: camera_from_world * back.world_from_marker,
                reprojection_error_px: None,
            };
            inject(Rejection::BehindMarker, o, &mut obs);
        }
        if let Some(b) = base {
            if i % 90 == 11 {
                let mut o = b.clone();
                o.camera_from_marker.translation.vector *= 6.0;
                inject(Rejection::TooFar, o, &mut obs);
            }
            if i % 110 == 13 {
                let mut o = b.clone();
                o.camera_from_marker.translation.vector *= 0.05;
                inject(Rejection::TooClose, o, &mut obs);
            }
            if i % 130 == 17 {
                let mut o = b.clone();
                o.reprojection_error_px = Some(12.0);
                inject(Rejection::ReprojectionError, o, &mut obs);
            }
        }
        frames.push(FrameObservations {
            time_s: t,
            markers: obs,
        });
    }
    Scene {
        markers,
        frames,
        outliers,
        injected: Rejection::ALL.iter().copied().zip(counts).collect(),
    }
}

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
}

fn pos_err(p: &Pose, t: f64) -> f64 {
    (p.translation.vector - truth(t).translation.vector).norm()
}

fn rot_err_deg(p: &Pose, t: f64) -> f64 {
    p.rotation.angle_to(&truth(t).rotation).to_degrees()
}

struct Errors {
    raw_accepted: f64,
    raw_inliers: f64,
    windows: f64,
    filtered: f64,
    smoothed: f64,
    smoothed_max: f64,
    raw_rot_deg: f64,
    smoothed_rot_deg: f64,
}

fn errors(out: &Track, s: &Scene) -> Errors {
    let acc: Vec<_> = out.accepted().collect();
    let raw_accepted: Vec<f64> = acc
        .iter()
        .map(|r| pos_err(&r.world_from_device, r.time_s))
        .collect();
    let inliers: Vec<_> = acc
        .iter()
        .filter(|r| !s.outliers.contains(&(r.frame_index, r.marker_id)))
        .collect();
    let raw_inliers: Vec<f64> = inliers
        .iter()
        .map(|r| pos_err(&r.world_from_device, r.time_s))
        .collect();
    let raw_rot: Vec<f64> = inliers
        .iter()
        .map(|r| rot_err_deg(&r.world_from_device, r.time_s))
        .collect();
    let windows: Vec<f64> = out
        .windows
        .iter()
        .map(|w| pos_err(&w.world_from_device, w.time_s))
        .collect();
    let filtered: Vec<f64> = out
        .filtered
        .iter()
        .map(|w| pos_err(&w.world_from_device, w.time_s))
        .collect();
    let smoothed: Vec<f64> = out
        .smoothed
        .iter()
        .map(|w| pos_err(&w.world_from_device, w.time_s))
        .collect();
    let smoothed_rot: Vec<f64> = out
        .smoothed
        .iter()
        .map(|w| rot_err_deg(&w.world_from_device, w.time_s))
        .collect();
    Errors {
        raw_accepted: rms(&raw_accepted),
        raw_inliers: rms(&raw_inliers),
        windows: rms(&windows),
        filtered: rms(&filtered),
        smoothed: rms(&smoothed),
        smoothed_max: smoothed.iter().copied().fold(0.0, f64::max),
        raw_rot_deg: rms(&raw_rot),
        smoothed_rot_deg: rms(&smoothed_rot),
    }
}

fn run(s: &Scene, cfg: &TrackConfig) -> Track {
    let map = MarkerMap::new(&s.markers).unwrap();
    track(&s.frames, &map, &device_from_camera(), cfg).unwrap()
}

#[test]
fn sweep_smoothed_beats_raw_and_filtered_and_ignores_outliers() {
    let s = scene(1);
    let cfg = TrackConfig::default();
    let out = run(&s, &cfg);
    let e = errors(&out, &s);
    let (seen, accepted, rejected) = out.screened.totals();
    let outliers_accepted = out
        .accepted()
        .filter(|r| s.outliers.contains(&(r.frame_index, r.marker_id)))
        .count();
    println!(
        "frames {}, observations {seen}, accepted {accepted} ({outliers_accepted} gross outliers among them), rejected: {rejected}",
        s.frames.len()
    );
    println!(
        "position RMSE: raw accepted {:.4} m, raw inliers {:.4} m, windows {:.4} m, filtered {:.4} m, smoothed {:.4} m (max {:.4} m)",
        e.raw_accepted, e.raw_inliers, e.windows, e.filtered, e.smoothed, e.smoothed_max
    );
    println!(
        "orientation RMSE: raw inliers {:.3} deg, smoothed {:.3} deg",
        e.raw_rot_deg, e.smoothed_rot_deg
    );
    // Every injected rejection is counted under its reason; natural
    // view-angle rejections come on top.
    for (r, n) in &s.injected {
        let got = rejected.get(*r);
        if *r == Rejection::ViewAngle {
            assert!(got > 0, "no natural view-angle rejection");
        } else if *r == Rejection::BehindMarker || *r == Rejection::TooFar {
            // Gross outliers may land behind the marker or beyond R_max too.
            assert!(got >= *n && got <= n + 8, "{r:?}: {got} vs {n} injected");
        } else {
            assert!(got >= *n && got <= n + 2, "{r:?}: {got} vs {n} injected");
        }
    }
    assert!(outliers_accepted > 30, "{outliers_accepted}");
    // Measured (seed 1): raw accepted 10.6 cm (gross outliers included),
    // raw inliers 2.26 cm, windows 1.08 cm, forward filter 1.43 cm, smoothed
    // 0.84 cm (max 2.5 cm); orientation 1.70 deg raw, 0.58 deg smoothed.
    // Over seeds 1-12: smoothed 0.76-1.12 cm, raw inliers 2.26-2.34 cm. The
    // bounds leave room for the RNG, not for a weaker method.
    assert!(
        e.smoothed < 0.45 * e.raw_inliers,
        "smoothed {} raw {}",
        e.smoothed,
        e.raw_inliers
    );
    assert!(e.smoothed < 0.1 * e.raw_accepted);
    assert!(e.smoothed < 0.012, "{}", e.smoothed);
    assert!(
        e.smoothed < 0.85 * e.windows,
        "RTS {} vs windows {}",
        e.smoothed,
        e.windows
    );
    assert!(
        e.smoothed < 0.75 * e.filtered,
        "RTS {} vs forward {}",
        e.smoothed,
        e.filtered
    );
    // Outliers do not pull the estimate: the worst smoothed error is a few
    // cm while the outliers are tens of cm off.
    assert!(e.smoothed_max < 0.04, "{}", e.smoothed_max);
    assert!(e.smoothed_rot_deg < 0.5 * e.raw_rot_deg);
    // The gap is reported and not bridged.
    assert_eq!(out.gaps.len(), 1, "{:?}", out.gaps);
    let g = out.gaps[0];
    assert!(g.start_s < GAP.0 && g.start_s > GAP.0 - 0.5, "{g:?}");
    assert!(g.end_s >= GAP.1 && g.end_s < GAP.1 + 0.5, "{g:?}");
    assert_eq!(
        out.trajectory.gaps(cfg.max_gap_s),
        vec![(g.start_s, g.end_s)]
    );
    assert!(
        out.trajectory
            .times_s()
            .iter()
            .all(|&t| t <= g.start_s || t >= g.end_s),
        "poses inside the gap"
    );
    // The trajectory covers only the span with estimates, at frame rate.
    let (t0, t1) = out.trajectory.span_s().unwrap();
    assert!(
        t0 > 0.0 && t0 < 0.5 && t1 < DURATION_S && t1 > DURATION_S - 0.5,
        "{t0} {t1}"
    );
    assert!(out.trajectory.len() > 600);
    assert_eq!(out.smoothed.len(), out.trajectory.len());
    assert_eq!(out.filtered.len(), out.trajectory.len());
}

#[test]
fn kmeans_is_what_rejects_the_outliers() {
    let s = scene(2);
    let with = errors(&run(&s, &TrackConfig::default()), &s);
    let mut cfg = TrackConfig::default();
    cfg.windows.k = 1; // the window mean
    let without = errors(&run(&s, &cfg), &s);
    println!(
        "smoothed RMSE with k = 3: {:.4} m (max {:.4}), with k = 1 (window mean): {:.4} m (max {:.4})",
        with.smoothed, with.smoothed_max, without.smoothed, without.smoothed_max
    );
    // Measured (seed 2): 0.80 cm (max 2.4 cm) against 2.25 cm (max 5.4 cm).
    assert!(without.smoothed > 1.8 * with.smoothed);
    assert!(without.smoothed_max > 1.8 * with.smoothed_max);
}

#[test]
fn deterministic_per_seed() {
    let s = scene(3);
    let cfg = TrackConfig::default();
    let a = run(&s, &cfg);
    let b = run(&s, &cfg);
    assert_eq!(a, b);
    let mut other = cfg;
    other.windows.seed = 99;
    let c = run(&s, &other);
    let (ea, ec) = (errors(&a, &s).smoothed, errors(&c, &s).smoothed);
    assert!((ea - ec).abs() < 0.2 * ea, "{ea} vs {ec}");
}

#[test]
fn bad_input_gives_clear_errors() {
    let s = scene(4);
    let map = MarkerMap::new(&s.markers).unwrap();
    let t_dc = device_from_camera();
    let cfg = TrackConfig::default();
    assert!(matches!(
        track(&[], &map, &t_dc, &cfg),
        Err(TrackError::NoFrames)
    ));
    // No marker in any frame.
    let empty: Vec<FrameObservations> = s
        .frames
        .iter()
        .map(|f| FrameObservations {
            time_s: f.time_s,
            markers: vec![],
        })
        .collect();
    let err = track(&empty, &map, &t_dc, &cfg).unwrap_err();
    assert!(matches!(err, TrackError::NoObservations { .. }), "{err}");
    // Every id unknown: an empty marker map.
    let err = track(&s.frames, &MarkerMap::new(&[]).unwrap(), &t_dc, &cfg).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, TrackError::AllRejected { .. }));
    assert!(msg.contains("marker id not in markers.csv"), "{msg}");
    // All rejected by range.
    let mut tight = cfg;
    tight.quality.max_range_m = 0.2;
    let msg = track(&s.frames, &map, &t_dc, &tight)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("further than max_range_m") && msg.contains("Fix"),
        "{msg}"
    );
    // A non-finite frame time.
    let mut nan = s.frames.clone();
    nan[5].time_s = f64::NAN;
    let err = track(&nan, &map, &t_dc, &cfg).unwrap_err();
    assert!(
        matches!(err, TrackError::NonFiniteTime { frame: 5, .. }),
        "{err}"
    );
    // Non-finite poses are counted, not fatal.
    let mut bad = s.frames.clone();
    for f in bad.iter_mut().take(100) {
        for o in &mut f.markers {
            o.camera_from_marker.translation.vector.x = f64::INFINITY;
        }
    }
    let out = track(&bad, &map, &t_dc, &cfg).unwrap();
    assert!(
        out.screened.diagnostics[..100]
            .iter()
            .all(|d| d.accepted == 0)
    );
    assert!(out.screened.totals().2.get(Rejection::InvalidPose) > 100);
    // Too few observations for any window.
    let mut sparse = cfg;
    sparse.windows = WindowConfig {
        min_observations: 10_000,
        ..WindowConfig::default()
    };
    let err = track(&s.frames, &map, &t_dc, &sparse).unwrap_err();
    assert!(matches!(err, TrackError::NoWindowEstimates { .. }), "{err}");
    // Invalid settings name the field.
    let mut silly = cfg;
    silly.kalman.position_sigma_m = -1.0;
    let msg = track(&s.frames, &map, &t_dc, &silly)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("kalman.position_sigma_m"), "{msg}");
    let mut silly = cfg;
    silly.max_gap_s = 0.05;
    assert!(track(&s.frames, &map, &t_dc, &silly).is_err());
    // A bad camera mounting.
    let mut t_bad = t_dc;
    t_bad.translation.vector.z = f64::NAN;
    let err = track(&s.frames, &map, &t_bad, &cfg).unwrap_err();
    assert!(matches!(err, TrackError::InvalidDeviceFromCamera));
}

#[test]
fn frames_in_any_order_and_window_output() {
    let s = scene(5);
    let cfg = TrackConfig::default();
    let a = run(&s, &cfg);
    let shuffled = Scene {
        frames: s.frames.iter().rev().cloned().collect(),
        markers: s.markers.clone(),
        outliers: HashSet::new(),
        injected: vec![],
    };
    let b = run(&shuffled, &cfg);
    assert_eq!(a.trajectory, b.trajectory);
    let mut w = cfg;
    w.output = tagtwin_track::OutputTimes::Windows;
    let c = run(&s, &w);
    assert_eq!(c.trajectory.len(), c.windows.len());
    assert!(c.smoothed.iter().all(|x| x.measured));
}

#[test]
fn config_reads_from_toml_with_defaults() {
    let cfg: TrackConfig = toml::from_str(
        "max_gap_s = 0.5\n[quality]\nmax_range_m = 2.0\nview_angle = \"optical-axis\"\n[windows]\nk = 2\n",
    )
    .unwrap();
    assert_eq!(cfg.max_gap_s, 0.5);
    assert_eq!(cfg.quality.max_range_m, 2.0);
    assert_eq!(cfg.quality.min_range_m, 0.15);
    assert_eq!(cfg.windows.k, 2);
    assert_eq!(cfg.kalman, TrackConfig::default().kalman);
    assert!(toml::from_str::<TrackConfig>("[windows]\nkk = 2\n").is_err());
    assert!(cfg.validate().is_ok());
}

/// With a covariance per frame the frames' own poses are the filter's
/// estimates (`estimates = "auto"`), one per frame with accepted
/// observations; without, the windows; `"windows"` forces them.
#[test]
fn frames_with_covariances_are_the_estimates() {
    let s = scene(3);
    let map = MarkerMap::new(&s.markers).unwrap();
    let t_dc = device_from_camera();
    let cfg = TrackConfig::default();
    let covs = vec![Some(Matrix3::identity() * 1e-4); s.frames.len()];
    let out = track_with_covariances(&s.frames, &covs, &map, &t_dc, &cfg).unwrap();
    let mut accepted: Vec<usize> = out.accepted().map(|r| r.frame_index).collect();
    accepted.dedup();
    assert_eq!(out.windows.len(), accepted.len());
    assert!(out.windows.iter().all(|w| w.start_s == w.end_s));
    let cov = out.windows[0].position_covariance_m2.unwrap();
    let n = out.windows[0].members.len() as f64;
    assert!((cov[(0, 0)] - 1e-4 / n).abs() < 1e-12, "{cov}");
    let windows = TrackConfig {
        estimates: Estimates::Windows,
        ..cfg
    };
    let out_w = track_with_covariances(&s.frames, &covs, &map, &t_dc, &windows).unwrap();
    let plain = run(&s, &cfg);
    assert_eq!(out_w.windows.len(), plain.windows.len());
    assert!(out_w.windows.len() < out.windows.len());
    assert!(
        plain
            .windows
            .iter()
            .all(|w| w.position_covariance_m2.is_none())
    );
    assert!(toml::from_str::<TrackConfig>("estimates = \"frames\"\n").is_ok());
}
