//! Where the error of `tagtwin track --frames` comes from, stage by stage,
//! on simulated marker scans (`tagtwin simulate shelf-markers-hard
//! --frames --out DIR`): an **oracle** study, the simulator's truth
//! (`frames/trajectory_true.tum`) is read only to measure each stage,
//! never to set anything.
//!
//! 1. **Corners**: every detected corner of a mapped marker against the
//!    true marker corner projected through the camera model, by the
//!    marker's shortest side in pixels and by the motion blur in pixels
//!    (the corner's image motion over `--exposure-s`), against the corner
//!    sigma the joint pose assumes; and the correlation of a corner's error
//!    from one frame to the next.
//! 2. **PnP**: the frame poses (`markers::resolve_frames`) against the
//!    truth, with the normalised squared error `eᵀ Σ⁻¹ e` of the camera
//!    centre (3 on average when the covariance is right); the same frames
//!    solved from the true corners plus Gaussian noise of the assumed
//!    sigma (what the PnP gives when the corner model holds).
//! 3. **Fusion**: `track_with_sigmas` as `track --frames` runs it, the ATE
//!    of the raw, window and smoothed poses, the time covered.
//!
//! Every `--config FILE` (a `track --config` file: `[quality]`, `[windows]`,
//! `[kalman]`, `[detect.frame_pose]`, ...) is one more variant of steps 2-3
//! (the detection itself runs once per scan with the first variant's
//! `[detect]` settings); the last table has each variant's mean ± sd over
//! the scans.
//!
//! ```sh
//! cargo run --release -p tagtwin-track --example frames_study -- \
//!   /tmp/hard1 /tmp/hard2 --config a.toml --config b.toml
//! ```
#![allow(clippy::unwrap_used)]

use std::error::Error;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Point3, Vector2, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Deserialize;
use tagtwin_core::{Camera, Frame, Marker, Pose, Trajectory};
use tagtwin_markers::{
    DetectConfig, Dictionary, JointConfig, MarkerView, PosedDetection, detect_all,
    frames_from_detections, mapped_views, resolve_frames,
};
use tagtwin_track::{MarkerMap, TrackConfig, track_with_covariances};

type Res<T> = Result<T, Box<dyn Error>>;

struct Variant {
    name: String,
    track: TrackConfig,
    detect: DetectConfig,
}

fn load_variant(path: &Path) -> Res<Variant> {
    use toml::de::{DeTable, Deserializer, ValueDeserializer};
    let text = std::fs::read_to_string(path)?;
    let mut root = DeTable::parse(&text)?;
    let detect = root
        .get_mut()
        .remove("detect")
        .map(|v| DetectConfig::deserialize(ValueDeserializer::from(v)))
        .transpose()?
        .unwrap_or_default();
    let track = TrackConfig::deserialize(Deserializer::from(root))?;
    Ok(Variant {
        name: path
            .file_stem()
            .map_or("?".into(), |s| s.to_string_lossy().into()),
        track,
        detect,
    })
}

struct Scan {
    dir: PathBuf,
    camera: Camera,
    markers: Vec<Marker>,
    frames: Vec<Frame>,
    truth: Trajectory,
    found: Vec<Vec<PosedDetection>>,
    reports: Vec<tagtwin_markers::FrameReport>,
}

impl Scan {
    fn load(dir: &Path, detect: &DetectConfig) -> Res<Scan> {
        let camera = tagtwin_io::read_camera_file(dir.join("camera.toml"))?;
        let markers = tagtwin_io::read_markers_file(dir.join("markers.csv"))?;
        let fdir = dir.join("frames");
        let frames = tagtwin_io::read_frames_dir(&fdir)?;
        let truth = tagtwin_io::read_tum_file(fdir.join("trajectory_true.tum"))?;
        let dict = Dictionary::named(camera.dictionary.as_deref().unwrap_or("DICT_4X4_50"))?;
        let t0 = Instant::now();
        let (found, reports) = detect_all(
            &fdir,
            &frames,
            |p: &Path| tagtwin_io::read_gray_image_file(p).map_err(|e| e.to_string()),
            &camera,
            &dict,
            &markers,
            detect,
            &|| {},
        );
        eprintln!(
            "{}: {} frames detected in {:.1} s",
            dir.display(),
            frames.len(),
            t0.elapsed().as_secs_f64()
        );
        Ok(Scan {
            dir: dir.to_path_buf(),
            camera,
            markers,
            frames,
            truth,
            found,
            reports,
        })
    }

    /// True `T_CW` at `t`.
    fn camera_from_world(&self, t: f64) -> Option<Pose> {
        let wd = self.truth.interpolate(t)?;
        Some((wd * self.camera.device_from_camera).inverse())
    }

    /// True device position at `t`.
    fn device_at(&self, t: f64) -> Option<Vector3<f64>> {
        self.truth.interpolate(t).map(|p| p.translation.vector)
    }
}

fn object(v: &MarkerView) -> [Point3<f64>; 4] {
    let h = v.size_m / 2.0;
    [[-h, h], [h, h], [h, -h], [-h, -h]].map(|[x, y]| v.world_from_marker * Point3::new(x, y, 0.0))
}

fn true_corners(cam: &Camera, cw: &Pose, v: &MarkerView) -> Option<[[f64; 2]; 4]> {
    let mut out = [[0.0; 2]; 4];
    for (o, c) in out.iter_mut().zip(object(v)) {
        let p = cam.project(&(cw * c))?;
        *o = [p.x, p.y];
    }
    Some(out)
}

#[derive(Default, Clone)]
struct Bin {
    n: usize,
    sq: f64,
    model_sq: f64,
    along: f64,
}

fn corners(scan: &Scan, exposure_s: f64, jc: &JointConfig) {
    let views = mapped_views(&scan.frames, &scan.found, &scan.markers);
    let side_edges = [0.0, 20.0, 30.0, 45.0, 70.0, f64::INFINITY];
    let blur_edges = [0.0, 1.0, 2.0, 4.0, 8.0, f64::INFINITY];
    let mut by_side = vec![Bin::default(); side_edges.len() - 1];
    let mut by_blur = vec![Bin::default(); blur_edges.len() - 1];
    // Per (marker, corner): the previous frame's error, for the lag-1
    // correlation.
    let mut prev: std::collections::HashMap<(u32, usize), (usize, Vector2<f64>)> =
        Default::default();
    let (mut c_num, mut c_a, mut c_b) = (0.0, 0.0, 0.0);
    for (fi, (t, vs)) in views.iter().enumerate() {
        let (Some(cw), Some(cw0), Some(cw1)) = (
            scan.camera_from_world(*t),
            scan.camera_from_world(t - exposure_s / 2.0),
            scan.camera_from_world(t + exposure_s / 2.0),
        ) else {
            continue;
        };
        for v in vs {
            let (Some(tc), Some(a), Some(b)) = (
                true_corners(&scan.camera, &cw, v),
                true_corners(&scan.camera, &cw0, v),
                true_corners(&scan.camera, &cw1, v),
            ) else {
                continue;
            };
            let side = v.shortest_side_px();
            let sigma = v.corner_sigma_px(jc);
            for k in 0..4 {
                let e = Vector2::new(v.corners[k][0] - tc[k][0], v.corners[k][1] - tc[k][1]);
                let m = Vector2::new(b[k][0] - a[k][0], b[k][1] - a[k][1]);
                let blur = m.norm();
                let along = if blur > 1e-9 { e.dot(&m) / blur } else { 0.0 };
                let put = |bins: &mut [Bin], edges: &[f64], x: f64| {
                    if let Some(i) = edges.windows(2).position(|w| x >= w[0] && x < w[1]) {
                        bins[i].n += 1;
                        bins[i].sq += e.norm_squared() / 2.0;
                        bins[i].model_sq += sigma * sigma;
                        bins[i].along += along;
                    }
                };
                put(&mut by_side, &side_edges, side);
                put(&mut by_blur, &blur_edges, blur);
                if let Some((pf, pe)) = prev.get(&(v.id, k))
                    && *pf + 1 == fi
                {
                    c_num += pe.dot(&e);
                    c_a += pe.norm_squared();
                    c_b += e.norm_squared();
                }
                prev.insert((v.id, k), (fi, e));
            }
        }
    }
    let print = |title: &str, bins: &[Bin], edges: &[f64]| {
        println!("  {title:<14} corners  rms/axis px  assumed sigma px  mean along blur px");
        for (b, w) in bins.iter().zip(edges.windows(2)) {
            if b.n == 0 {
                continue;
            }
            let n = b.n as f64;
            println!(
                "  {:>5.0}-{:<7.0} {:>8}  {:>11.3}  {:>16.3}  {:>18.3}",
                w[0],
                w[1],
                b.n,
                (b.sq / n).sqrt(),
                (b.model_sq / n).sqrt(),
                b.along / n
            );
        }
    };
    println!("corners of mapped markers vs the truth projected:");
    print("side px", &by_side, &side_edges);
    print("blur px", &by_blur, &blur_edges);
    println!(
        "  lag-1 correlation of a corner's error (consecutive frames): {:.2}",
        c_num / (c_a * c_b).sqrt().max(1e-12)
    );
}

#[derive(Clone, Copy, Default)]
struct Row {
    pnp_rmse: f64,
    pnp_max: f64,
    nees_mean: f64,
    nees_median: f64,
    sim_rmse: f64,
    raw_rmse: f64,
    smoothed_rmse: f64,
    smoothed_max: f64,
    covered: f64,
    err_lag1: f64,
    psd: f64,
}

fn stats(e: &[f64]) -> (f64, f64) {
    if e.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let rmse = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    (rmse, e.iter().copied().fold(0.0, f64::max))
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn run(scan: &Scan, var: &Variant, verbose: bool) -> Res<Row> {
    let jc = &var.detect.frame_pose;
    let views = mapped_views(&scan.frames, &scan.found, &scan.markers);
    let resolved = resolve_frames(&views, &scan.camera, jc);
    let mut errs = Vec::new();
    let mut nees = Vec::new();
    let mut by_n: Vec<(usize, f64, f64)> = Vec::new();
    let mut series: Vec<Option<Vector3<f64>>> = Vec::new();
    for ((t, vs), r) in views.iter().zip(&resolved) {
        let (Some(p), Some(cw)) = (&r.pose, scan.camera_from_world(*t)) else {
            series.push(None);
            continue;
        };
        let e = p.world_from_camera().translation.vector - cw.inverse().translation.vector;
        let cov = p.position_covariance_m2();
        let q = cov
            .try_inverse()
            .map_or(f64::NAN, |ci| (e.transpose() * ci * e)[0]);
        if verbose && std::env::var_os("STUDY_SERIES").is_some() {
            let rot = p
                .world_from_camera()
                .rotation
                .angle_to(&cw.inverse().rotation)
                .to_degrees();
            let ids: Vec<String> = p.used.iter().map(|i| i.to_string()).collect();
            let side = vs
                .iter()
                .map(|v| v.shortest_side_px())
                .fold(f64::INFINITY, f64::min);
            println!(
                "series {t:.2} {} {:<20} err {:.4} ({:+.3} {:+.3} {:+.3}) rot {rot:.2} sig {:.4} nees {q:.2} rms {:.3} side {side:.0}",
                ids.join(","),
                r.outcome.name(),
                e.norm(),
                e.x,
                e.y,
                e.z,
                p.position_sigma_m().max(),
                p.rms_px
            );
        }
        errs.push(e.norm());
        nees.push(q);
        by_n.push((p.used.len(), e.norm(), cov.trace().sqrt()));
        series.push(Some(e));
    }
    let (pnp_rmse, pnp_max) = stats(&errs);
    let finite: Vec<f64> = nees.iter().copied().filter(|x| x.is_finite()).collect();
    let nees_mean = finite.iter().sum::<f64>() / finite.len().max(1) as f64;
    let (mut lag_num, mut lag_den) = (0.0, 0.0);
    for w in series.windows(2) {
        if let (Some(a), Some(b)) = (w[0], w[1]) {
            lag_num += a.dot(&b);
            lag_den += 0.5 * (a.norm_squared() + b.norm_squared());
        }
    }
    // The same frames from the true corners with the assumed noise.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut sim_errs = Vec::new();
    let noisy: Vec<(f64, Vec<MarkerView>)> = views
        .iter()
        .map(|(t, vs)| {
            let cw = scan.camera_from_world(*t);
            let vs = vs
                .iter()
                .filter_map(|v| {
                    let tc = true_corners(&scan.camera, cw.as_ref()?, v)?;
                    let n = Normal::new(0.0, v.corner_sigma_px(jc)).ok()?;
                    let mut v = v.clone();
                    for (c, t) in v.corners.iter_mut().zip(tc) {
                        *c = [t[0] + n.sample(&mut rng), t[1] + n.sample(&mut rng)];
                    }
                    Some(v)
                })
                .collect();
            (*t, vs)
        })
        .collect();
    for ((t, _), r) in noisy.iter().zip(resolve_frames(&noisy, &scan.camera, jc)) {
        if let (Some(p), Some(cw)) = (&r.pose, scan.camera_from_world(*t)) {
            sim_errs.push(
                (p.world_from_camera().translation.vector - cw.inverse().translation.vector).norm(),
            );
        }
    }
    let (sim_rmse, _) = stats(&sim_errs);
    if verbose {
        println!("  frame poses by markers used: n  frames  rmse m  max m  mean sigma m");
        for n in 1..=6 {
            let e: Vec<f64> = by_n.iter().filter(|x| x.0 == n).map(|x| x.1).collect();
            let s: Vec<f64> = by_n.iter().filter(|x| x.0 == n).map(|x| x.2).collect();
            if e.is_empty() {
                continue;
            }
            let (r, m) = stats(&e);
            println!(
                "  {:>30} {:>7} {:>7.4} {:>6.3} {:>12.4}",
                n,
                e.len(),
                r,
                m,
                s.iter().sum::<f64>() / s.len() as f64
            );
        }
    }
    // Fusion, as `track --frames` runs it.
    let d = frames_from_detections(
        &scan.dir,
        &scan.frames,
        scan.found.clone(),
        scan.reports.clone(),
        &scan.camera,
        &scan.markers,
        &var.detect,
    )?;
    let map = MarkerMap::new(&scan.markers)?;
    let tr = track_with_covariances(
        &d.observations,
        &d.frame_position_covariance_m2,
        &map,
        &scan.camera.device_from_camera,
        &var.track,
    )?;
    let raw: Vec<f64> = tr
        .accepted()
        .filter_map(|r| {
            Some((r.world_from_device.translation.vector - scan.device_at(r.time_s)?).norm())
        })
        .collect();
    let sm: Vec<f64> = tr
        .smoothed
        .iter()
        .filter_map(|s| {
            Some((s.world_from_device.translation.vector - scan.device_at(s.time_s)?).norm())
        })
        .collect();
    let times = tr.trajectory.times_s();
    let tt = scan.truth.times_s();
    let span = tt[tt.len() - 1] - tt[0];
    let covered: f64 = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|dt| *dt <= 1.0)
        .sum::<f64>()
        / span;
    let (raw_rmse, _) = stats(&raw);
    let (smoothed_rmse, smoothed_max) = stats(&sm);
    Ok(Row {
        pnp_rmse,
        pnp_max,
        nees_mean,
        nees_median: median(finite),
        sim_rmse,
        raw_rmse,
        smoothed_rmse,
        smoothed_max,
        covered,
        err_lag1: lag_num / lag_den.max(1e-12),
        psd: var.track.kalman.position_psd_m2_s3,
    })
}

fn main() -> Res<()> {
    let mut dirs = Vec::new();
    let mut variants = Vec::new();
    let mut exposure_s = 0.012;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--config" => variants.push(load_variant(Path::new(
                &args.next().ok_or("--config FILE")?,
            ))?),
            "--exposure-s" => exposure_s = args.next().ok_or("--exposure-s S")?.parse()?,
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    if dirs.is_empty() {
        return Err(
            "usage: frames_study DIR... [--config track.toml]... [--exposure-s 0.012]".into(),
        );
    }
    if variants.is_empty() {
        variants.push(Variant {
            name: "default".into(),
            track: TrackConfig::default(),
            detect: DetectConfig::default(),
        });
    }
    let mut rows: Vec<Vec<Row>> = vec![Vec::new(); variants.len()];
    for dir in &dirs {
        let scan = Scan::load(dir, &variants[0].detect)?;
        println!("== {}", dir.display());
        corners(&scan, exposure_s, &variants[0].detect.frame_pose);
        println!(
            "  {:<16} {:>8} {:>7} {:>7} {:>7} {:>8} {:>7} {:>9} {:>8} {:>8} {:>6}",
            "variant",
            "pnp rmse",
            "max",
            "nees",
            "median",
            "err lag1",
            "sim",
            "raw",
            "smoothed",
            "max",
            "cover"
        );
        println!("  (q m²/s³ after the cover)");
        for (i, v) in variants.iter().enumerate() {
            let r = run(&scan, v, i == 0)?;
            println!(
                "  {:<16} {:>8.4} {:>7.3} {:>7.1} {:>7.2} {:>8.2} {:>7.4} {:>9.4} {:>8.4} {:>8.4} {:>5.1}% {:.3}",
                v.name,
                r.pnp_rmse,
                r.pnp_max,
                r.nees_mean,
                r.nees_median,
                r.err_lag1,
                r.sim_rmse,
                r.raw_rmse,
                r.smoothed_rmse,
                r.smoothed_max,
                100.0 * r.covered,
                r.psd
            );
            rows[i].push(r);
        }
    }
    println!("== mean ± sd over {} scans", dirs.len());
    let ms = |x: Vec<f64>| {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let sd = if x.len() > 1 {
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        format!("{m:.4} ± {sd:.4}")
    };
    for (v, rs) in variants.iter().zip(&rows) {
        println!(
            "  {:<16} frame poses {} m, smoothed {} m, max {} m, covered {}",
            v.name,
            ms(rs.iter().map(|r| r.pnp_rmse).collect()),
            ms(rs.iter().map(|r| r.smoothed_rmse).collect()),
            ms(rs.iter().map(|r| r.smoothed_max).collect()),
            ms(rs.iter().map(|r| r.covered).collect()),
        );
    }
    Ok(())
}
