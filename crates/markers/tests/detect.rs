//! Detection on synthetic images: markers drawn by `render_marker`, warped
//! by homographies onto a textured background, with uneven light, blur and
//! noise; the truth corners are where the homography puts the marker's
//! outer corners.
#![allow(clippy::unwrap_used)]

use std::time::Instant;
use tagtwin_markers::{DetectConfig, Dictionary, GrayImage, Homography, detect};

/// xorshift64*: deterministic noise without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let u = self.next().max(1e-12);
        let v = self.next();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn background(x: f64, y: f64) -> f64 {
    110.0 + 40.0 * (x * 0.07).sin() * (y * 0.05).cos() + 25.0 * ((x + 2.0 * y) * 0.013).sin()
}

struct Placed {
    id: usize,
    corners: [[f64; 2]; 4],
}

/// Draw markers (with a one-cell white quiet zone) into a `w x h` image
/// at the image quads `quads` (corners of the quiet-zone square, clockwise
/// from the marker's top left).
fn scene(
    dict: &Dictionary,
    w: u32,
    h: u32,
    markers: &[(usize, [[f64; 2]; 4])],
    noise: f64,
    blur_passes: usize,
    rng: &mut Rng,
) -> (GrayImage, Vec<Placed>) {
    let n = dict.marker_size() as f64;
    let canvas = n + 4.0; // quiet zone + border + bits + border + quiet zone
    let sq = [[0.0, 0.0], [canvas, 0.0], [canvas, canvas], [0.0, canvas]];
    let mut value: Vec<f64> = (0..w * h)
        .map(|k| background(f64::from(k % w), f64::from(k / w)))
        .collect();
    let mut truth = Vec::new();
    for (id, quad) in markers {
        let hm = Homography::from_4(&sq, quad).unwrap();
        let inv = hm.inverse().unwrap();
        let img = dict.render_marker(*id, 1, 1).unwrap();
        let xs = quad.iter().map(|p| p[0]);
        let ys = quad.iter().map(|p| p[1]);
        let (x0, x1) = (
            xs.clone().fold(f64::MAX, f64::min),
            xs.fold(f64::MIN, f64::max),
        );
        let (y0, y1) = (
            ys.clone().fold(f64::MAX, f64::min),
            ys.fold(f64::MIN, f64::max),
        );
        for py in (y0.floor() as u32).saturating_sub(1)..=((y1.ceil() as u32) + 1).min(h - 1) {
            for px in (x0.floor() as u32).saturating_sub(1)..=((x1.ceil() as u32) + 1).min(w - 1) {
                let mut acc = 0.0;
                let mut inside = 0;
                for j in 0..4 {
                    for i in 0..4 {
                        let x = f64::from(px) - 0.5 + (f64::from(i) + 0.5) / 4.0;
                        let y = f64::from(py) - 0.5 + (f64::from(j) + 0.5) / 4.0;
                        let [u, v] = inv.apply([x, y]);
                        if (0.0..canvas).contains(&u) && (0.0..canvas).contains(&v) {
                            inside += 1;
                            let (cu, cv) = (u as u32, v as u32);
                            let on_marker = (1..=n as u32 + 2).contains(&cu)
                                && (1..=n as u32 + 2).contains(&cv);
                            acc += if on_marker {
                                f64::from(img.get(cu - 1, cv - 1).unwrap()) * 0.8 + 20.0
                            } else {
                                220.0
                            };
                        } else {
                            acc += background(x, y);
                        }
                    }
                }
                if inside > 0 {
                    value[(py * w + px) as usize] = acc / 16.0;
                }
            }
        }
        let c = [
            [1.0, 1.0],
            [canvas - 1.0, 1.0],
            [canvas - 1.0, canvas - 1.0],
            [1.0, canvas - 1.0],
        ];
        truth.push(Placed {
            id: *id,
            corners: c.map(|p| hm.apply(p)),
        });
    }
    // Blur [1 2 1]^2 / 16 (`blur_passes` times), uneven light, noise.
    let (wu, hu) = (w as usize, h as usize);
    for _ in 1..blur_passes {
        let mut next = value.clone();
        for y in 0..hu {
            for x in 0..wu {
                let mut s = 0.0;
                for j in 0..3 {
                    for i in 0..3 {
                        let (xx, yy) = ((x + i).clamp(1, wu) - 1, (y + j).clamp(1, hu) - 1);
                        s += [1.0, 2.0, 1.0][i] * [1.0, 2.0, 1.0][j] * value[yy * wu + xx];
                    }
                }
                next[y * wu + x] = s / 16.0;
            }
        }
        value = next;
    }
    let at = |v: &[f64], x: isize, y: isize| {
        v[(y.clamp(0, hu as isize - 1) as usize) * wu + x.clamp(0, wu as isize - 1) as usize]
    };
    let k = [1.0, 2.0, 1.0];
    let mut out = GrayImage::new(w, h, 0);
    for y in 0..hu as isize {
        for x in 0..wu as isize {
            let mut s = 0.0;
            for (j, kj) in k.iter().enumerate() {
                for (i, ki) in k.iter().enumerate() {
                    s += kj * ki * at(&value, x + i as isize - 1, y + j as isize - 1);
                }
            }
            let light = 0.65 + 0.35 * x as f64 / wu as f64;
            let v = s / 16.0 * light + noise * rng.gauss();
            out.set(x as u32, y as u32, v.round().clamp(0.0, 255.0) as u8);
        }
    }
    (out, truth)
}

fn quad(cx: f64, cy: f64, side: f64, angle: f64, skew: [f64; 8]) -> [[f64; 2]; 4] {
    let (s, c) = angle.sin_cos();
    let half = side / 2.0;
    let base = [[-half, -half], [half, -half], [half, half], [-half, half]];
    std::array::from_fn(|i| {
        let [x, y] = base[i];
        [
            cx + c * x - s * y + skew[2 * i] * side,
            cy + s * x + c * y + skew[2 * i + 1] * side,
        ]
    })
}

fn check(dict_name: &str, seed: u64, noise: f64, blur_passes: usize, max_error_px: f64) {
    let dict = Dictionary::named(dict_name).unwrap();
    let mut rng = Rng(seed);
    let (w, h) = (960, 540);
    let mut markers = Vec::new();
    let mut id = 3;
    for row in 0..2 {
        for col in 0..5 {
            let side = 60.0 + 20.0 * f64::from(col) + 10.0 * f64::from(row);
            let cx = 100.0 + 180.0 * f64::from(col);
            let cy = 140.0 + 260.0 * f64::from(row);
            let skew: [f64; 8] = std::array::from_fn(|_| 0.12 * (rng.next() - 0.5));
            let angle = std::f64::consts::TAU * rng.next();
            markers.push((id % dict.len(), quad(cx, cy, side, angle, skew)));
            id += 7;
        }
    }
    let (img, truth) = scene(&dict, w, h, &markers, noise, blur_passes, &mut rng);
    let t0 = Instant::now();
    let found = detect(&img, &dict, &DetectConfig::default());
    let elapsed = t0.elapsed();
    let mut worst: f64 = 0.0;
    for t in &truth {
        let d = found
            .iter()
            .find(|d| d.id == t.id)
            .unwrap_or_else(|| panic!("{dict_name}: marker {} not found; found {:?}", t.id, found));
        for k in 0..4 {
            let e = (d.corners[k][0] - t.corners[k][0]).hypot(d.corners[k][1] - t.corners[k][1]);
            worst = worst.max(e);
            if e > 0.3 {
                println!(
                    "  id {} corner {k}: error {e:.3} ({:?} vs {:?})",
                    t.id, d.corners[k], t.corners[k]
                );
            }
        }
    }
    println!(
        "{dict_name} (noise {noise}, blur x{blur_passes}): {}/{} detected, worst corner error {worst:.3} px, {:.1} ms (960x540)",
        truth.len(),
        found.len(),
        elapsed.as_secs_f64() * 1e3
    );
    assert_eq!(found.len(), truth.len(), "false positives: {found:?}");
    assert!(
        worst < max_error_px,
        "{dict_name}: worst corner error {worst} px"
    );
}

#[test]
fn detects_4x4_markers_with_subpixel_corners() {
    check("DICT_4X4_50", 11, 3.0, 1, 0.5);
}

#[test]
fn detects_6x6_markers_with_subpixel_corners() {
    check("DICT_6X6_250", 12, 3.0, 1, 0.5);
}

#[test]
fn detects_apriltag_36h11_markers() {
    check("DICT_APRILTAG_36h11", 13, 3.0, 1, 0.5);
}

#[test]
fn heavy_blur_and_noise() {
    check("DICT_4X4_50", 21, 0.5, 4, 0.5);
    check("DICT_4X4_50", 21, 8.0, 1, 0.5);
    check("DICT_5X5_100", 22, 8.0, 4, 0.5);
}

#[test]
fn no_false_positive_on_noise() {
    let mut rng = Rng(99);
    let (w, h) = (640, 480);
    let mut img = GrayImage::new(w, h, 0);
    for y in 0..h {
        for x in 0..w {
            let v = background(f64::from(x), f64::from(y)) + 40.0 * rng.gauss();
            img.set(x, y, v.round().clamp(0.0, 255.0) as u8);
        }
    }
    for name in ["DICT_4X4_50", "DICT_6X6_250", "DICT_APRILTAG_36h11"] {
        let dict = Dictionary::named(name).unwrap();
        let found = detect(&img, &dict, &DetectConfig::default());
        assert!(found.is_empty(), "{name}: {found:?}");
    }
}
