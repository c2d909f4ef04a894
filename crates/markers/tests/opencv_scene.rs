//! A scene drawn with OpenCV (`cv2.warpPerspective` of `generateImageMarker`
//! output, Gaussian blur; tools/dictionaries/dump.py --scene) with the true
//! corners and what `cv2.aruco.ArucoDetector` (subpixel refinement) found:
//! the same ids, corners near the truth and near OpenCV's.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use tagtwin_markers::{DetectConfig, Dictionary, GrayImage, detect};

#[test]
fn agrees_with_truth_and_opencv() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let img = GrayImage::from_rgb(&tagtwin_io::read_rgb_png_file(dir.join("scene.png")).unwrap());
    let csv = std::fs::read_to_string(dir.join("scene_corners.csv")).unwrap();
    let rows: Vec<(String, usize, Vec<f64>)> = csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("source"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[1].parse().unwrap(),
                f[2..].iter().map(|v| v.parse().unwrap()).collect(),
            )
        })
        .collect();
    let dict = Dictionary::named("DICT_4X4_50").unwrap();
    let found = detect(&img, &dict, &DetectConfig::default());
    let mut ids: Vec<usize> = found.iter().map(|d| d.id).collect();
    ids.sort_unstable();
    let mut cv_ids: Vec<usize> = rows
        .iter()
        .filter(|r| r.0 == "opencv")
        .map(|r| r.1)
        .collect();
    cv_ids.sort_unstable();
    assert_eq!(ids, cv_ids);
    for (source, id, c) in &rows {
        let d = found.iter().find(|d| d.id == *id).unwrap();
        let worst = (0..4)
            .map(|k| (d.corners[k][0] - c[2 * k]).hypot(d.corners[k][1] - c[2 * k + 1]))
            .fold(0.0, f64::max);
        println!("id {id}: worst corner distance to {source} {worst:.3} px");
        let bound = if source == "truth" { 0.3 } else { 0.6 };
        assert!(worst < bound, "{source} {id}: {worst}");
    }
}
