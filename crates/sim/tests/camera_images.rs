//! The camera images of `shelf-markers` (issue 5): deterministic, exactly
//! consistent with the camera model (markers detected where
//! `camera.project` puts their true corners), and still detectable with the
//! default blur, noise, uneven light and exposure changes.
#![allow(clippy::unwrap_used)]

use nalgebra::Point3;
use rayon::prelude::*;
use tagtwin_core::{Camera, GrayImage, Marker, Pose};
use tagtwin_markers::{DetectConfig, Dictionary, detect_with_camera};
use tagtwin_sim::camera_images::{FrameRenderConfig, ImageRenderer, image_times};
use tagtwin_sim::observe::in_view;
use tagtwin_sim::{Scenario, SimConfig, preset};

fn scenario() -> Scenario {
    preset("shelf-markers", 1).unwrap()
}

/// Write `img` when `TAGTWIN_DUMP_FRAMES` names a folder (for looking at
/// the frames), and return its PNG size in bytes.
fn png(img: &GrayImage, name: &str) -> usize {
    let mut bytes = Vec::new();
    tagtwin_io::write_gray_png(&mut bytes, img).unwrap();
    if let Ok(dir) = std::env::var("TAGTWIN_DUMP_FRAMES") {
        std::fs::write(std::path::Path::new(&dir).join(name), &bytes).unwrap();
    }
    bytes.len()
}

/// The true image corners of every marker in view (mean side at least
/// `min_side_px`) from the device at `world_from_device`.
fn visible_corners(
    cam: &Camera,
    markers: &[Marker],
    world_from_device: &Pose,
    min_side_px: f64,
) -> Vec<(u32, [[f64; 2]; 4])> {
    let camera_from_world = (world_from_device * cam.device_from_camera).inverse();
    markers
        .iter()
        .filter_map(|m| {
            let t_cm = camera_from_world * m.world_from_marker;
            if !in_view(cam, m, &t_cm, min_side_px) {
                return None;
            }
            let px = m.corners_in_marker().map(|c| {
                let p = cam.project(&(t_cm * Point3::from(c))).unwrap();
                [p.x, p.y]
            });
            Some((m.id, px))
        })
        .collect()
}

/// Per visible marker: its id and the largest corner error, px (`None`:
/// missed).
type Seen = Vec<(u32, Option<f64>)>;

/// Per visible marker: detected with the right id, and the largest corner
/// error, px (`None`: missed); and the detections that are no marker of the
/// scene where it is (false positives).
fn corner_errors(
    img: &GrayImage,
    cam: &Camera,
    markers: &[Marker],
    world_from_device: &Pose,
    min_side_px: f64,
) -> (Seen, usize) {
    let dict = Dictionary::named("DICT_4X4_50").unwrap();
    let found = detect_with_camera(img, &dict, &DetectConfig::default(), cam);
    let camera_from_world = (world_from_device * cam.device_from_camera).inverse();
    let false_positives = found
        .iter()
        .filter(|d| {
            let Some(m) = markers.iter().find(|m| m.id as usize == d.id) else {
                return true;
            };
            let t_cm = camera_from_world * m.world_from_marker;
            !m.corners_in_marker().iter().zip(&d.corners).all(|(c, q)| {
                cam.project(&(t_cm * Point3::from(*c)))
                    .is_some_and(|p| (p.x - q[0]).hypot(p.y - q[1]) < 3.0)
            })
        })
        .count();
    let errs = visible_corners(cam, markers, world_from_device, min_side_px)
        .into_iter()
        .map(|(id, truth)| {
            let err = found.iter().filter(|d| d.id == id as usize).map(|d| {
                (0..4)
                    .map(|k| {
                        let (a, b) = (d.corners[k], truth[k]);
                        (a[0] - b[0]).hypot(a[1] - b[1])
                    })
                    .fold(0.0, f64::max)
            });
            (id, err.reduce(f64::min))
        })
        .collect();
    (errs, false_positives)
}

#[test]
fn same_seed_same_image_other_frame_other_noise() {
    let sc = scenario();
    let cfg = FrameRenderConfig::default();
    let a = ImageRenderer::new(&sc, &cfg, 7).unwrap();
    let b = ImageRenderer::new(&sc, &cfg, 7).unwrap();
    let pose = |t: f64| Some(sc.motion.pose(t));
    let t = 12.0;
    let img = a.render(3, t, pose).unwrap();
    assert_eq!(img, b.render(3, t, pose).unwrap());
    // The same instant as another frame: only the noise differs.
    let other = a.render(4, t, pose).unwrap();
    let diff: Vec<f64> = img
        .data
        .iter()
        .zip(&other.data)
        .map(|(x, y)| f64::from(*x) - f64::from(*y))
        .collect();
    let changed = diff.iter().filter(|d| **d != 0.0).count() as f64 / diff.len() as f64;
    let mean = diff.iter().sum::<f64>() / diff.len() as f64;
    let sd = (diff.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / diff.len() as f64).sqrt();
    println!("other frame index: {changed:.3} of the pixels differ, sd {sd:.2} levels");
    // Two independent noises of about 2-2.8 levels: sd of the difference
    // about 3-4, most pixels changed, no bias.
    assert!(changed > 0.6, "{changed}");
    assert!((2.5..5.0).contains(&sd), "{sd}");
    assert!(mean.abs() < 0.05, "{mean}");
    // Another seed: other products, paper and noise.
    let c = ImageRenderer::new(&sc, &cfg, 8).unwrap();
    assert_ne!(img, c.render(3, t, pose).unwrap());
    // No pose, no frame.
    assert!(a.render(0, t, |_| None).is_none());
    println!("PNG: {} bytes", png(&img, "default-12s.png"));
}

#[test]
fn ideal_frames_put_the_corners_where_the_camera_model_does() {
    let sc = scenario();
    let r = ImageRenderer::new(&sc, &FrameRenderConfig::ideal(4), 1).unwrap();
    let cam = r.camera().clone();
    let mut worst: f64 = 0.0;
    let mut seen = 0;
    // A pass at each height, one climbing, one on the way back.
    for t in [3.0, 9.2, 17.0, 22.6, 30.0] {
        let pose = sc.motion.pose(t);
        let img = r.render(0, t, |t| Some(sc.motion.pose(t))).unwrap();
        png(&img, &format!("ideal-{t}.png"));
        let (errs, false_positives) = corner_errors(&img, &cam, r.markers(), &pose, 30.0);
        println!("t = {t} s: {errs:?}, {false_positives} false positives");
        assert_eq!(false_positives, 0, "at {t} s");
        assert!(!errs.is_empty(), "no marker in view at {t} s");
        for (id, e) in errs {
            let e = e.unwrap_or_else(|| panic!("marker {id} in view at {t} s not detected"));
            worst = worst.max(e);
            seen += 1;
        }
    }
    println!("{seen} markers, largest corner error {worst:.3} px");
    assert!(worst <= 0.3, "largest corner error {worst} px");
}

#[test]
fn default_frames_along_the_sweep_are_detected() {
    let sc = scenario();
    let cfg = FrameRenderConfig::default();
    let r = ImageRenderer::new(&sc, &cfg, 1).unwrap();
    let cam = r.camera().clone();
    let traj = {
        let (ts, ps): (Vec<f64>, Vec<Pose>) = (0..=496)
            .map(|i| (i as f64 * 0.1, sc.motion.pose(i as f64 * 0.1)))
            .unzip();
        tagtwin_core::Trajectory::new(ts, ps).unwrap()
    };
    let times = image_times(&traj, &cfg);
    assert_eq!(times.len(), 497);
    // 20 frames spread over the scan.
    let picks: Vec<(usize, f64)> = (0..20)
        .map(|j| {
            let k = 5 + j * (times.len() - 10) / 20;
            (k, times[k])
        })
        .collect();
    let results: Vec<(Seen, usize)> = picks
        .par_iter()
        .map(|&(k, t)| {
            let img = r.render(k, t, |t| traj.interpolate(t)).unwrap();
            if k == picks[10].0 {
                println!("PNG of frame {k}: {} bytes", png(&img, "default-mid.png"));
            }
            corner_errors(&img, &cam, r.markers(), &sc.motion.pose(t), 30.0)
        })
        .collect();
    let all: Vec<&(u32, Option<f64>)> = results.iter().flat_map(|r| &r.0).collect();
    let false_positives: usize = results.iter().map(|r| r.1).sum();
    let mut errs: Vec<f64> = all.iter().filter_map(|(_, e)| *e).collect();
    errs.sort_by(f64::total_cmp);
    let rate = errs.len() as f64 / all.len() as f64;
    let median = errs[errs.len() / 2];
    let worst = errs.last().copied().unwrap_or(0.0);
    println!(
        "{} of {} markers in view detected ({:.1} %), corner error median {median:.3} px, largest {worst:.3} px, {false_positives} false positives in 20 frames",
        errs.len(),
        all.len(),
        100.0 * rate
    );
    // About 1.4 markers of 30 px or more are in view per frame.
    assert!(all.len() >= 20, "only {} markers in view", all.len());
    assert!(false_positives <= 1, "{false_positives} false positives");
    assert!(rate >= 0.9, "detection rate {rate}");
    assert!(median <= 1.0, "median corner error {median} px");
}

#[test]
fn frame_settings_are_validated() {
    let good = FrameRenderConfig::default();
    assert!(good.validate().is_ok());
    let bad = [
        FrameRenderConfig {
            rate_hz: 0.0,
            ..good
        },
        FrameRenderConfig {
            rate_hz: f64::NAN,
            ..good
        },
        FrameRenderConfig {
            supersampling: 0,
            ..good
        },
        FrameRenderConfig {
            supersampling: 9,
            ..good
        },
        FrameRenderConfig {
            exposure_s: -0.001,
            ..good
        },
        FrameRenderConfig {
            defocus_sigma_px: f64::INFINITY,
            ..good
        },
        FrameRenderConfig {
            noise_sigma: -1.0,
            ..good
        },
        FrameRenderConfig {
            exposure_variation: 1.0,
            ..good
        },
        FrameRenderConfig {
            vignetting: 0.95,
            ..good
        },
        FrameRenderConfig {
            light_gradient: 1.5,
            ..good
        },
    ];
    for b in &bad {
        let e = b.validate().unwrap_err();
        assert!(e.starts_with("frames."), "{e}");
    }
    // Through SimConfig and the renderer too.
    let sim = SimConfig {
        frames: bad[2],
        ..SimConfig::default()
    };
    assert!(sim.validate().unwrap_err().contains("frames.supersampling"));
    let e = ImageRenderer::new(&scenario(), &bad[0], 1).unwrap_err();
    assert!(e.to_string().contains("frames.rate_hz"), "{e}");
    // A scenario without a camera has no frames.
    let e = ImageRenderer::new(&preset("retail-rack", 1).unwrap(), &good, 1).unwrap_err();
    assert!(e.to_string().contains("no camera"), "{e}");
}
