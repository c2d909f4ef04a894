//! `localize --reflectors`: sar with the shelf's planes modelled, end to
//! end on `shelf-markers` (true poses), and its bad input.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;
use std::path::Path;

use common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Keep every third tag of reads.csv (the others are simulated, so the
/// reads per tag and the multipath are those of the full scene).
fn every_third_tag(dir: &Path) {
    let text = fs::read_to_string(dir.join("reads.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let epc_col = header.split(',').position(|c| c == "epc").unwrap();
    let mut out = String::from(header);
    out.push('\n');
    for l in lines {
        let epc = l.split(',').nth(epc_col).unwrap();
        let last = u32::from_str_radix(&epc[epc.len() - 2..], 16).unwrap();
        if last % 3 == 0 {
            out.push_str(l);
            out.push('\n');
        }
    }
    fs::write(dir.join("reads.csv"), out).unwrap();
}

#[test]
fn reflectors_halve_the_multipath_error_on_shelf_markers() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("sm");
    // Under the physics sar models (the presets' unmodelled physics off):
    // this test is about the mechanism, the bench measures the rest.
    let physics = modelled_physics(tmp.path());
    ok([
        "simulate",
        "shelf-markers",
        "--out",
        s(&d),
        "--seed",
        "1",
        "--config",
        s(&physics),
    ]);
    every_third_tag(&d);
    let (reads, poses, device) = (
        d.join("reads.csv"),
        d.join("trajectory_true.tum"),
        d.join("device.toml"),
    );
    let run = |extra: &[&str], out: &Path| {
        let mut args = vec![
            "localize",
            "--reads",
            s(&reads),
            "--trajectory",
            s(&poses),
            "--device",
            s(&device),
            "--method",
            "sar",
            "--region",
            "-0.8,-0.1,0.2,0.8,0.5,1.9",
            "--out",
            s(out),
        ];
        args.extend_from_slice(extra);
        ok(args);
        mean_3d(&d, out)
    };
    let point = run(&[], &d.join("point.csv"));
    let scene_json = d.join("scene.json");
    let modelled = run(&["--reflectors", s(&scene_json)], &d.join("refl.csv"));
    eprintln!("12 tags: point source {point:.3} m, with reflectors {modelled:.3} m");
    // Measured when written: 0.128 -> 0.050 m. Issue 4's target for
    // shelf-markers is 0.10 m.
    assert!(modelled <= 0.10, "{modelled} m");
    assert!(modelled < 0.6 * point, "{modelled} m vs {point} m");
    // The isotropic-tag model (no axis fit) still meets the target
    // (0.061 m when written).
    let iso = run(
        &["--reflectors", s(&scene_json), "--tag-pattern", "isotropic"],
        &d.join("iso.csv"),
    );
    assert!(iso <= 0.10, "{iso} m");
    let tags = fs::read_to_string(d.join("refl.csv")).unwrap();
    assert_eq!(
        tags.matches("multipath of 9 reflectors modelled").count(),
        12,
        "{tags}"
    );
}

#[test]
fn bad_reflectors_input_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let reads = write(
        dir,
        "reads.csv",
        "epc,time_s,phase_rad,antenna_x,antenna_y,antenna_z\n3034aa,0,1.0,0,0,0\n3034aa,1,1.5,0.1,0,0\n",
    );
    let device = write(
        dir,
        "device.toml",
        "[reader]\nphase_period_rad = 6.283185307179586\n\n[[antenna]]\nport = 1\n",
    );
    let out = dir.join("tags.csv");
    let localize_with = |refl: &Path, method: &str, extra: &[&str]| {
        let mut args = vec![
            "localize",
            "--reads",
            s(&reads),
            "--device",
            s(&device),
            "--method",
            method,
            "--out",
            s(&out),
            "--reflectors",
            s(refl),
        ];
        args.extend_from_slice(extra);
        fails(args)
    };
    let localize = |refl: &Path, method: &str| localize_with(refl, method, &[]);
    let good = write(
        dir,
        "good.json",
        r#"{"reflectors": [{"origin": [0, 0, 0], "normal": [0, 0, 1], "coefficient": -0.4}]}"#,
    );
    localize(&good, "pf").stderr_has(&["--reflectors", "sar and auto", "pf"]);
    localize(&dir.join("none.json"), "sar").stderr_has(&["none.json", "no such file"]);
    let bad = write(
        dir,
        "bad.json",
        "{\"reflectors\": [\n  {\"origin\": [0, 0, 0], \"normal\": [0, 0, 1], \"coefficient\": -0.4},\n  {\"origin\": [0, 1, 0], \"normal\": [0, -1, 0], \"coefficient\": 2}\n]}\n",
    );
    localize(&bad, "sar").stderr_has(&[
        "bad.json:3:",
        "reflectors[1].coefficient",
        "outside [-1, 1]",
    ]);
    let broken = write(
        dir,
        "broken.json",
        "{\"reflectors\": [\n  {\"origin\": [0, 0, 0],\n",
    );
    localize(&broken, "sar").stderr_has(&["broken.json:3:", "not a reflectors file"]);
    localize_with(&good, "sar", &["--reflector-search-m", "3"])
        .stderr_has(&["--reflector-search-m must be within 0.01..1 m"]);
    assert!(!out.exists(), "a failed localize wrote {}", out.display());
}
