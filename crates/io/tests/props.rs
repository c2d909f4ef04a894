//! Parsers never panic, and their positions stay inside the input.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use tagtwin_io::IoError;

fn n_lines(b: &[u8]) -> usize {
    b.iter().filter(|&&c| c == b'\n').count() + 1
}

fn check_pos(r: Result<(), IoError>, input: &[u8]) -> Result<(), TestCaseError> {
    if let Err(IoError::Bad { line, col, .. }) = r {
        prop_assert!(line >= 1 && col >= 1, "line {line} col {col}");
        prop_assert!(
            line <= n_lines(input),
            "line {line} > {} lines",
            n_lines(input)
        );
    }
    Ok(())
}

fn csvish() -> impl Strategy<Value = String> {
    let header = prop::sample::select(vec![
        "time_s,epc\n",
        "epc,time_s,rssi_dbm,antenna\n",
        "time_s,epc,antenna_x,antenna_y,antenna_z,round\n",
        "\u{feff}time_s, epc ,phase_rad\r\n",
        "",
    ]);
    (header, "[0-9a-fA-F.,\"\r\n eE+\\-NaI]{0,200}").prop_map(|(h, b)| format!("{h}{b}"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn reads_bytes_never_panic(b in prop::collection::vec(any::<u8>(), 0..400)) {
        let r = tagtwin_io::read_reads(b.as_slice(), "r.csv").map(|_| ());
        check_pos(r, &b)?;
    }

    #[test]
    fn reads_csvish_never_panic(s in csvish()) {
        let r = tagtwin_io::read_reads(s.as_bytes(), "r.csv").map(|_| ());
        check_pos(r, s.as_bytes())?;
    }

    #[test]
    fn truth_never_panics(s in "(epc,x,y,z\n)?[0-9a-f.,\" \n\r-]{0,200}") {
        let r = tagtwin_io::read_truth(s.as_bytes(), "t.csv").map(|_| ());
        check_pos(r, s.as_bytes())?;
    }

    #[test]
    fn tum_never_panics(s in "[0-9 .#\n\r\te-]{0,300}", b in prop::collection::vec(any::<u8>(), 0..100)) {
        let r = tagtwin_io::read_tum(s.as_bytes(), "t.txt").map(|_| ());
        check_pos(r, s.as_bytes())?;
        let _ = tagtwin_io::read_tum(b.as_slice(), "t.txt");
    }

    #[test]
    fn ply_never_panics(body in prop::collection::vec(any::<u8>(), 0..300), n in 0usize..1_000_000_000_000, ascii in any::<bool>(), tail in "[a-z0-9 \n]{0,60}") {
        let fmt = if ascii { "ascii" } else { "binary_big_endian" };
        let mut b = format!("ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty double y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 2\nproperty list uchar int vertex_indices\n{tail}end_header\n").into_bytes();
        b.extend_from_slice(&body);
        let _ = tagtwin_io::read_ply(b.as_slice(), "c.ply");
        let _ = tagtwin_io::read_ply(body.as_slice(), "c.ply");
    }

    #[test]
    fn camera_frames_never_panic(
        flips in prop::collection::vec((0usize..4096, any::<u8>()), 0..6),
        cut in 0usize..4096,
        png in any::<bool>(),
    ) {
        // A valid frame (the JPEG fixture, or a greyscale PNG), damaged:
        // bytes replaced and the tail cut. Decoding may fail, never panic,
        // and an image that decodes has one byte per pixel.
        let mut bytes = if png {
            let mut img = tagtwin_core::GrayImage::new(24, 16, 0);
            for (k, v) in img.data.iter_mut().enumerate() {
                *v = (k * 37 % 251) as u8;
            }
            let mut b = Vec::new();
            tagtwin_io::write_gray_png(&mut b, &img).unwrap();
            b
        } else {
            include_bytes!("fixtures/frame_16x8.jpg").to_vec()
        };
        let n = bytes.len();
        for (at, v) in flips {
            bytes[at % n] = v;
        }
        bytes.truncate(cut.max(1).min(n));
        if let Ok(img) = tagtwin_io::parse_gray_image(&bytes, "f.png") {
            prop_assert_eq!(img.data.len(), img.width as usize * img.height as usize);
        }
    }

    #[test]
    fn camera_toml_never_panics(s in "[a-z_ =0-9.\\-\\[\\],\n\"]{0,300}") {
        let _ = tagtwin_io::read_camera(s.as_bytes(), "camera.toml");
    }

    /// Any text, and any cut or edit of a valid reflectors.json, gives a
    /// result or an error, never a panic (positions are looked up in text
    /// that may hold unbalanced brackets and unterminated strings).
    #[test]
    fn reflectors_json_never_panics(
        s in "[{}\\[\\],:\"a-z0-9 .\n-]{0,200}",
        cut in 0usize..400,
        edit in "[{}\\[\\],:\"0-9. -]{0,4}",
    ) {
        let _ = tagtwin_io::parse_reflectors(s.as_bytes(), "r.json");
        let good = "{\"reflectors\": [\n  {\"name\": \"b\", \"origin\": [0, 0.2, 0.3], \"normal\": [0, 0, 1], \"u\": [1, 0, 0],\n   \"half_extent\": [0.7, 0.2], \"coefficient\": -0.6, \"transmission_loss_db\": 6}\n]}\n";
        let at = cut.min(good.len());
        let mut t = good[..at].to_string();
        t.push_str(&edit);
        t.push_str(&good[at..]);
        let _ = tagtwin_io::parse_reflectors(t.as_bytes(), "r.json");
        let _ = tagtwin_io::parse_reflectors(&good.as_bytes()[..at], "r.json");
    }
}
