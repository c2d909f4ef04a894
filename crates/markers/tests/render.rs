//! `render_marker` against PNGs written by `cv2.aruco.generateImageMarker`
//! (tools/dictionaries/dump.py --fixtures).
#![allow(clippy::unwrap_used)]

use std::path::Path;
use tagtwin_markers::Dictionary;

#[test]
fn render_matches_opencv_fixtures() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        if !stem.starts_with("DICT_") || path.extension().is_none_or(|e| e != "png") {
            continue;
        }
        // DICT_<name>_id<id>_ppc<ppc>_b<border>
        let parts: Vec<&str> = stem.rsplitn(4, '_').collect();
        let border: u32 = parts[0].trim_start_matches('b').parse().unwrap();
        let ppc: u32 = parts[1].trim_start_matches("ppc").parse().unwrap();
        let id: usize = parts[2].trim_start_matches("id").parse().unwrap();
        let dict = Dictionary::named(parts[3]).unwrap();
        let cv = tagtwin_io::read_rgb_png_file(&path).unwrap();
        let ours = dict.render_marker(id, ppc, border).unwrap();
        assert_eq!((ours.width, ours.height), (cv.width, cv.height), "{stem}");
        for y in 0..cv.height {
            for x in 0..cv.width {
                assert_eq!(
                    ours.get(x, y).unwrap(),
                    cv.get(x, y).unwrap()[0],
                    "{stem} at ({x}, {y})"
                );
            }
        }
        // The rendered bits decode back to the id.
        let bits = dict.marker_bits(id).unwrap();
        assert_eq!(dict.decode(&bits).unwrap().unwrap().id, id);
        checked += 1;
    }
    assert!(checked >= 4);
}
