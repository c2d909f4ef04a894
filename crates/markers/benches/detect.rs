//! Detection + pose per frame at 960x540 (the target: at least 60
//! frames per second on this machine, one thread): a synthetic frame with
//! ten DICT_4X4_50 markers of 80-140 px on a textured background, through
//! [`detect_poses`] (detection with the lens model, sub-pixel corners,
//! planar pose of every marker). Criterion's "thrpt" is frames per second.
//!
//! Per stage (`stages/`): detection alone (sub-pixel corners included),
//! the planar pose of the ten markers, and the joint pose of the frame
//! from all ten ([`solve_joint`]).
//!
//! Per stage of the detector on one frame (`frame_stages/`): PNG decode
//! (and JPEG decode of the same frame when the scan has the JPEG copy
//! `frames_jpg/` that `tools/opencv/compare.sh` makes),
//! integral image + adaptive threshold, contours, quad fit, sub-pixel
//! corners, decoding, the whole detection, the planar pose of every
//! marker and the joint pose of the frame's mapped markers. The frame is
//! the middle one of a simulated scan when `TAGTWIN_BENCH_SCAN` names its
//! folder (`tagtwin simulate shelf-markers-hard --frames --out DIR`: the
//! camera, the map and the frames of the scan), else the synthetic frame.
//!
//! `cargo bench -p tagtwin-markers --bench detect`, and with a scan:
//! `TAGTWIN_BENCH_SCAN=/tmp/hard cargo bench -p tagtwin-markers --bench
//! detect -- frame_stages --quick`
#![allow(missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use tagtwin_core::{Camera, GrayImage, Pose};
use tagtwin_markers::{
    DetectConfig, Dictionary, Homography, JointConfig, MarkerView, detect_poses,
    detect_with_camera, estimate_pose, solve_joint, stages,
};

/// The frame, its dictionary and camera.
fn scene() -> (GrayImage, Dictionary, Camera) {
    let dict = Dictionary::named("DICT_4X4_50").expect("a predefined dictionary");
    let (w, h) = (960u32, 540u32);
    let mut img = GrayImage::new(w, h, 0);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (f64::from(x), f64::from(y));
            let v = 110.0 + 40.0 * (fx * 0.07).sin() * (fy * 0.05).cos();
            img.set(x, y, v as u8);
        }
    }
    let n = dict.marker_size() as f64 + 4.0;
    for k in 0..10u32 {
        let (cx, cy) = (
            100.0 + 180.0 * f64::from(k % 5),
            140.0 + 260.0 * f64::from(k / 5),
        );
        let s = 40.0 + 6.0 * f64::from(k);
        let quad = [
            [cx - s, cy - s],
            [cx + s, cy - 0.8 * s],
            [cx + s, cy + s],
            [cx - 0.9 * s, cy + s],
        ];
        let hm = Homography::from_4(&[[0.0, 0.0], [n, 0.0], [n, n], [0.0, n]], &quad)
            .expect("a non-degenerate quad")
            .inverse()
            .expect("an invertible homography");
        let marker = dict
            .render_marker(k as usize, 1, 1)
            .expect("id in the dictionary");
        for y in (cy - 1.2 * s) as u32..(cy + 1.2 * s) as u32 {
            for x in (cx - 1.2 * s) as u32..(cx + 1.2 * s) as u32 {
                let [u, v] = hm.apply([f64::from(x), f64::from(y)]);
                if (0.0..n).contains(&u) && (0.0..n).contains(&v) {
                    let (cu, cv) = (u as u32, v as u32);
                    let m = dict.marker_size() as u32 + 2;
                    let val = if (1..=m).contains(&cu) && (1..=m).contains(&cv) {
                        marker.get(cu - 1, cv - 1).unwrap_or(0)
                    } else {
                        255
                    };
                    img.set(x, y, val);
                }
            }
        }
    }
    let cam = Camera {
        width: w,
        height: h,
        fx: 700.0,
        fy: 700.0,
        cx: 480.0,
        cy: 270.0,
        distortion: [0.0; 5],
        device_from_camera: Pose::identity(),
        dictionary: None,
    };
    (img, dict, cam)
}

fn bench(c: &mut Criterion) {
    let (img, dict, cam) = scene();
    let mut g = c.benchmark_group("detect_poses_960x540");
    g.throughput(Throughput::Elements(1));
    for (name, windows) in [("windows_7_23", vec![7, 23]), ("window_23", vec![23])] {
        let config = DetectConfig {
            threshold_windows: windows,
            ..DetectConfig::default()
        };
        let found = detect_poses(&img, &dict, &config, &cam, |_| Some(0.1));
        assert_eq!(
            found.iter().filter(|d| d.pose.is_some()).count(),
            10,
            "{name}"
        );
        g.bench_function(name, |b| {
            b.iter(|| detect_poses(black_box(&img), &dict, &config, &cam, |_| Some(0.1)))
        });
    }
    g.finish();

    let config = DetectConfig::default();
    let mut g = c.benchmark_group("stages_960x540");
    g.throughput(Throughput::Elements(1));
    g.bench_function("detect", |b| {
        b.iter(|| detect_with_camera(black_box(&img), &dict, &config, &cam))
    });
    let found = detect_with_camera(&img, &dict, &config, &cam);
    g.bench_function("pose_per_marker", |b| {
        b.iter(|| {
            found
                .iter()
                .filter_map(|d| estimate_pose(black_box(&d.corners), 0.1, &cam))
                .count()
        })
    });
    // The markers where their own poses put them (camera at the origin of
    // W), so the joint pose has ten consistent markers.
    let views: Vec<MarkerView> = found
        .iter()
        .filter_map(|d| {
            let p = estimate_pose(&d.corners, 0.1, &cam)?;
            let mut solutions = vec![(p.camera_from_marker, p.reprojection_error_px)];
            solutions.extend(p.alternative);
            Some(MarkerView {
                id: d.id as u32,
                corners: d.corners,
                size_m: 0.1,
                world_from_marker: p.camera_from_marker,
                solutions,
                map_sigma_px: 0.0,
            })
        })
        .collect();
    let jc = JointConfig::default();
    assert!(solve_joint(&views, &cam, &jc, &[]).is_some());
    g.bench_function("joint_pose_10_markers", |b| {
        b.iter(|| solve_joint(black_box(&views), &cam, &jc, &[]))
    });
    g.finish();
}

/// The middle frame of the scan in `TAGTWIN_BENCH_SCAN` (its path, image,
/// camera and map), if set.
fn scan_frame() -> Option<(
    std::path::PathBuf,
    GrayImage,
    Camera,
    Vec<tagtwin_core::Marker>,
)> {
    let dir = std::path::PathBuf::from(std::env::var_os("TAGTWIN_BENCH_SCAN")?);
    let load = || -> Result<_, tagtwin_io::IoError> {
        let camera = tagtwin_io::read_camera_file(dir.join("camera.toml"))?;
        let markers = tagtwin_io::read_markers_file(dir.join("markers.csv"))?;
        let frames = tagtwin_io::read_frames_dir(dir.join("frames"))?;
        let path = dir.join("frames").join(&frames[frames.len() / 2].file);
        let img = tagtwin_io::read_gray_image_file(&path)?;
        Ok((path, img, camera, markers))
    };
    match load() {
        Ok(x) => Some(x),
        Err(e) => {
            eprintln!("TAGTWIN_BENCH_SCAN: {e}; using the synthetic frame");
            None
        }
    }
}

fn frame_stages(c: &mut Criterion) {
    let (path, img, cam, markers) = match scan_frame() {
        Some((p, i, c, m)) => (Some(p), i, c, m),
        None => {
            let (img, _, cam) = scene();
            (None, img, cam, Vec::new())
        }
    };
    let dict = Dictionary::named(cam.dictionary.as_deref().unwrap_or("DICT_4X4_50"))
        .expect("a predefined dictionary");
    let config = DetectConfig::default();
    let mut g = c.benchmark_group(format!("frame_stages_{}x{}", img.width, img.height));
    g.throughput(Throughput::Elements(1));
    if let Some(p) = &path {
        g.bench_function("png_decode", |b| {
            b.iter(|| tagtwin_io::read_gray_image_file(black_box(p)))
        });
        // The same frame as JPEG, where tools/opencv/compare.sh made the
        // scan's JPEG copy (frames_jpg/, beside frames/).
        let jpg = p
            .parent()
            .and_then(|f| f.parent())
            .zip(p.file_stem())
            .map(|(scan, stem)| scan.join("frames_jpg").join(stem).with_extension("jpg"));
        if let Some(j) = jpg.filter(|j| j.is_file()) {
            g.bench_function("jpeg_decode", |b| {
                b.iter(|| tagtwin_io::read_gray_image_file(black_box(&j)))
            });
        }
    }
    g.bench_function("threshold", |b| {
        b.iter(|| stages::threshold_masks(black_box(&img), &config))
    });
    let masks = stages::threshold_masks(&img, &config);
    g.bench_function("contours", |b| {
        b.iter(|| stages::contours(&img, black_box(&masks), &config))
    });
    let contours = stages::contours(&img, &masks, &config);
    g.bench_function("quad_fit", |b| {
        b.iter(|| stages::quads(black_box(&contours), &config))
    });
    let quads = stages::quads(&contours, &config);
    g.bench_function("refine_corners", |b| {
        b.iter(|| stages::refine(&img, &dict, &config, Some(&cam), black_box(&quads)))
    });
    let refined = stages::refine(&img, &dict, &config, Some(&cam), &quads);
    g.bench_function("decode", |b| {
        b.iter(|| stages::decode(&img, &dict, &config, Some(&cam), black_box(&refined)))
    });
    let decoded = stages::decode(&img, &dict, &config, Some(&cam), &refined);
    eprintln!(
        "frame {}: {} masks, {} contours, {} quads, {} refined, {} decoded",
        path.as_ref()
            .map_or("synthetic".into(), |p| p.display().to_string()),
        masks.len(),
        contours.len(),
        quads.len(),
        refined.len(),
        decoded.len()
    );
    g.bench_function("detect_whole", |b| {
        b.iter(|| detect_with_camera(black_box(&img), &dict, &config, &cam))
    });
    let found = detect_with_camera(&img, &dict, &config, &cam);
    let side = |id: usize| {
        markers
            .iter()
            .find(|m| m.id as usize == id)
            .map_or(0.1, |m| m.size_m)
    };
    g.bench_function("pose_per_marker", |b| {
        b.iter(|| {
            found
                .iter()
                .filter_map(|d| estimate_pose(black_box(&d.corners), side(d.id), &cam))
                .count()
        })
    });
    // The mapped markers (or, for the synthetic frame, all of them where
    // their own poses put them).
    let views: Vec<MarkerView> = found
        .iter()
        .filter_map(|d| {
            let m = markers.iter().find(|m| m.id as usize == d.id);
            if !markers.is_empty() && m.is_none() {
                return None;
            }
            let p = estimate_pose(&d.corners, side(d.id), &cam)?;
            let mut solutions = vec![(p.camera_from_marker, p.reprojection_error_px)];
            solutions.extend(p.alternative);
            Some(MarkerView {
                id: d.id as u32,
                corners: d.corners,
                size_m: side(d.id),
                world_from_marker: m.map_or(p.camera_from_marker, |m| m.world_from_marker),
                solutions,
                map_sigma_px: 0.0,
            })
        })
        .collect();
    let jc = JointConfig::default();
    if solve_joint(&views, &cam, &jc, &[]).is_some() {
        g.bench_function(format!("joint_pose_{}_markers", views.len()), |b| {
            b.iter(|| solve_joint(black_box(&views), &cam, &jc, &[]))
        });
    }
    g.finish();
}

criterion_group!(benches, bench, frame_stages);
criterion_main!(benches);
