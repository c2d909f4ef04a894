//! Tests of [`super`].
#![allow(clippy::unwrap_used)]

use super::*;

#[test]
fn settings_read_what_is_settable_and_validate_ranges() {
    let c: DetectConfig = serde_json::from_str(r#"{"min_side_px": 10.0}"#).unwrap();
    let d = DetectConfig::default();
    assert_eq!(c.min_side_px, 10.0);
    assert_eq!(
        (c.polygon_accuracy_rate, c.edge_search_px),
        (d.polygon_accuracy_rate, d.edge_search_px)
    );
    assert!(c.validate().is_ok());
    for fixed in ["edge_search_px", "polygon_accuracy_rate", "min_sid_px"] {
        let json = format!("{{\"{fixed}\": 1.0}}");
        assert!(
            serde_json::from_str::<DetectConfig>(&json).is_err(),
            "{fixed}"
        );
    }
    let bad = DetectConfig {
        min_side_px: -1.0,
        ..DetectConfig::default()
    };
    assert_eq!(
        bad.validate().unwrap_err(),
        "detect.min_side_px = -1 is outside [0, 1000000]"
    );
    let bad = DetectConfig {
        max_perimeter_rate: 0.01,
        ..DetectConfig::default()
    };
    assert!(bad.validate().unwrap_err().contains("must exceed"));
    let bad = DetectConfig {
        threshold_windows: vec![1],
        ..DetectConfig::default()
    };
    assert!(bad.validate().is_err());
}

// The detector's threshold and contours before they were made fast
// (issue 18 item 6), kept as the reference the fast ones must equal.
/// Dark pixels: below the local `win x win` mean (clipped at the borders)
/// minus `offset`.
fn ref_threshold(img: &GrayImage, integral: &[u32], win: u32, offset: f64) -> Vec<bool> {
    let (w, h) = (img.width as usize, img.height as usize);
    let r = (win / 2) as usize;
    let mut out = vec![false; w * h];
    for y in 0..h {
        let y0 = y.saturating_sub(r);
        let y1 = (y + r + 1).min(h);
        for x in 0..w {
            let x0 = x.saturating_sub(r);
            let x1 = (x + r + 1).min(w);
            let sum = integral[y1 * (w + 1) + x1] + integral[y0 * (w + 1) + x0]
                - integral[y0 * (w + 1) + x1]
                - integral[y1 * (w + 1) + x0];
            let n = ((y1 - y0) * (x1 - x0)) as f64;
            out[y * w + x] = f64::from(img.data[y * w + x]) < f64::from(sum) / n - offset;
        }
    }
    out
}
fn ref_outer_contours(dark: &[bool], w: usize, h: usize, min_extent: f64) -> Vec<Vec<[i32; 2]>> {
    let mut label = vec![0u32; w * h];
    let mut next = 0u32;
    let mut stack = Vec::new();
    let mut contours = Vec::new();
    for start in 0..w * h {
        if !dark[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (w, 0, h, 0);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            xmin = xmin.min(x);
            xmax = xmax.max(x);
            ymin = ymin.min(y);
            ymax = ymax.max(y);
            for (dx, dy) in DIRS {
                let (nx, ny) = (x as isize + dx, y as isize + dy);
                if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if dark[j] && label[j] == 0 {
                    label[j] = next;
                    stack.push(j);
                }
            }
        }
        let extent = (xmax - xmin).max(ymax - ymin) as f64;
        // Components touching the image border cannot be whole markers.
        if extent < min_extent || xmin == 0 || ymin == 0 || xmax == w - 1 || ymax == h - 1 {
            continue;
        }
        contours.push(ref_trace(&label, w, h, start, next));
    }
    contours
}
fn ref_trace(label: &[u32], w: usize, h: usize, start: usize, lab: u32) -> Vec<[i32; 2]> {
    trace_where(w, h, start, |i| label[i] == lab)
}

/// A textured, noisy, unevenly lit image with markers, the same for
/// every run.
fn busy_image(w: u32, h: u32) -> GrayImage {
    let dict = Dictionary::named("DICT_4X4_50").unwrap();
    let mut img = GrayImage::new(w, h, 0);
    let mut state = 12345u64;
    for y in 0..h {
        for x in 0..w {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((state >> 33) % 31) as f64 - 15.0;
            let (fx, fy) = (f64::from(x), f64::from(y));
            let v = 120.0 + 50.0 * (fx * 0.09).sin() * (fy * 0.04).cos() + 0.1 * fx + noise;
            img.set(x, y, v.clamp(0.0, 255.0) as u8);
        }
    }
    for k in 0..6u32 {
        let m = dict.render_marker(k as usize, 6 + k, 1).unwrap();
        let (ox, oy) = (20 + 70 * k, 15 + 11 * k);
        for y in 0..m.height {
            for x in 0..m.width {
                if ox + x < w && oy + y < h {
                    img.set(ox + x, oy + y, m.get(x, y).unwrap());
                }
            }
        }
    }
    img
}

#[test]
fn fast_threshold_and_contours_equal_the_reference() {
    let mut traced = 0;
    for (w, h) in [(480, 160), (21, 9), (5, 40)] {
        let img = busy_image(w, h);
        let integral = integral_image(&img);
        for win in [3, 7, 23, 51] {
            for offset in [7.0, 0.0, 4.5] {
                let fast = threshold(&img, &integral, win, offset);
                let slow = ref_threshold(&img, &integral, win, offset);
                let as_bool: Vec<bool> = fast.iter().map(|&v| v != 0).collect();
                assert!(as_bool == slow, "{w}x{h} window {win} offset {offset}");
                for min_extent in [0.0, 10.0] {
                    let (wu, hu) = (w as usize, h as usize);
                    let contours = outer_contours(&fast, wu, hu, min_extent);
                    assert_eq!(
                        contours,
                        ref_outer_contours(&slow, wu, hu, min_extent),
                        "{w}x{h} window {win} offset {offset}"
                    );
                    traced += contours.len();
                }
            }
        }
    }
    assert!(traced > 1000, "{traced} contours compared");
    // The markers are still found.
    let img = busy_image(480, 160);
    let dict = Dictionary::named("DICT_4X4_50").unwrap();
    let ids: Vec<usize> = detect(&img, &dict, &DetectConfig::default())
        .iter()
        .map(|d| d.id)
        .collect();
    assert!(ids.len() >= 5, "{ids:?}");
}
