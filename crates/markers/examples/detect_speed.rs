//! Times detection + pose on a 960x540 synthetic frame with ten markers.
//!
//! `cargo run --release -p tagtwin-markers --example detect_speed`

use std::time::Instant;
use tagtwin_core::{Camera, Pose};
use tagtwin_markers::{DetectConfig, Dictionary, GrayImage, Homography, detect, estimate_pose};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dict = Dictionary::named("DICT_4X4_50")?;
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
            .ok_or("degenerate quad")?
            .inverse()
            .ok_or("singular")?;
        let marker = dict.render_marker(k as usize, 1, 1)?;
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
    let runs = 50;
    for windows in [vec![7], vec![23], DetectConfig::default().threshold_windows] {
        let config = DetectConfig {
            threshold_windows: windows.clone(),
            ..DetectConfig::default()
        };
        let t0 = Instant::now();
        let mut found = Vec::new();
        for _ in 0..runs {
            found = detect(&img, &dict, &config);
        }
        let t_detect = t0.elapsed().as_secs_f64() / f64::from(runs);
        let t1 = Instant::now();
        let mut posed = 0;
        for _ in 0..runs {
            posed = found
                .iter()
                .filter(|d| estimate_pose(&d.corners, 0.1, &cam).is_some())
                .count();
        }
        let t_pose = t1.elapsed().as_secs_f64() / f64::from(runs);
        println!(
            "960x540, threshold windows {windows:?}: {} markers detected, {posed} posed; detection {:.2} ms + pose {:.2} ms = {:.0} frames/s on one thread",
            found.len(),
            t_detect * 1e3,
            t_pose * 1e3,
            1.0 / (t_detect + t_pose)
        );
    }
    Ok(())
}
