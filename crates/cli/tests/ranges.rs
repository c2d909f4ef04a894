//! End-to-end tests of issue 19 §1: numbers outside their physical range
//! are refused where they enter, at `file:line:col`, and
//! `--skip-bad-rows` keeps the tag, noting the rows it left out.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;

use common::*;

/// The tag rows of tags.csv, by EPC: (n_reads, note).
fn rows(path: &std::path::Path) -> Vec<(String, usize, String)> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (ce, cn, cnote) = (col("epc"), col("n_reads"), col("note"));
    lines
        .map(|l| {
            // The note is the last column and may be quoted with commas.
            let cells: Vec<&str> = l.splitn(head.len(), ',').collect();
            (
                cells[ce].to_string(),
                cells[cn].parse().unwrap(),
                cells[cnote].trim_matches('"').to_string(),
            )
        })
        .collect()
}

#[test]
fn nan_gain_in_device_toml_is_an_error_at_its_line_and_column() {
    let s = Small::new();
    s.write("reads.csv", GOOD_READS);
    s.write(
        "device.toml",
        "[reader]\ntx_power_dbm = 30.0\n\n[[antenna]]\nport = 1\ngain_dbi = nan\n",
    );
    let r = s.localize_fails("reads.csv", Some("trajectory.tum"), "device.toml");
    r.stderr_has(&[
        "device.toml:6:12: gain_dbi: NaN is not a finite number (an antenna gain must be within -40..40 dBi)",
    ]);
    s.write("device.toml", "[reader]\ntx_power_dbm = 1e308\n");
    let r = s.localize_fails("reads.csv", Some("trajectory.tum"), "device.toml");
    r.stderr_has(&[
        "device.toml:2:16: tx_power_dbm: 1e308 dBm is outside the range of a transmit power, -40..50 dBm",
    ]);
}

#[test]
fn a_bad_row_is_refused_with_its_line_or_skipped_and_noted() {
    let s = Small::new();
    let reads = "time_s,epc,rssi_dbm,frequency_hz\n\
                 0.5,3034aa01,-60,915e6\n\
                 1.0,3034aa01,-61,0\n\
                 1.5,3034aa01,-62,915e6\n\
                 2.0,3034aa02,1e308,915e6\n\
                 2.5,3034aa02,-55,915e6\n\
                 2.7,3034aa02,-56,915e6\n";
    s.write("reads.csv", reads);
    let r = s.localize_fails("reads.csv", Some("trajectory.tum"), "device.toml");
    r.stderr_has(&[
        "reads.csv:3:18 (column 'frequency_hz'): 0 Hz is outside the range of a carrier frequency",
    ]);

    let r = s.localize(
        "reads.csv",
        Some("trajectory.tum"),
        "device.toml",
        &["--method", "centroid", "--skip-bad-rows"],
    );
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&[
        "localized 2 of 2 tags",
        "4 reads placed",
        "skipped 2 bad row(s) of",
        "2 of 2 tag(s), 0 without a readable EPC",
        "reads.csv:3:18 (column 'frequency_hz')",
        "reads.csv:5:14 (column 'rssi_dbm'): 1e308 dBm is outside the range of an RSSI, -120..0 dBm",
        "2 bad rows skipped",
    ]);
    let got = rows(&s.path("out/tags.csv"));
    assert_eq!(got.len(), 2, "{got:?}");
    for (epc, n, note) in &got {
        assert_eq!(*n, 2, "{epc}: the two good reads are used");
        assert!(
            note.contains("1 row(s) of reads.csv skipped for a bad value"),
            "{epc}: {note}"
        );
    }
}

#[test]
fn a_marker_at_1e308_is_refused_before_track_writes_a_pose() {
    let s = Small::new();
    s.write(
        "markers.csv",
        "id,x,y,z,qx,qy,qz,qw,size_m\n0,1e308,0,1.5,0,0,0,1,0.15\n",
    );
    s.write(
        "camera.toml",
        "width = 640\nheight = 480\nfx = 500.0\nfy = 500.0\ncx = 320.0\ncy = 240.0\n",
    );
    s.write(
        "obs.csv",
        "time_s,marker_id,tx,ty,tz,qx,qy,qz,qw\n0.1,0,0,0,1.5,0,0,0,1\n",
    );
    let r = fails([
        "track".as_ref(),
        "--camera".as_ref(),
        s.path("camera.toml").as_os_str(),
        "--markers".as_ref(),
        s.path("markers.csv").as_os_str(),
        "--observations".as_ref(),
        s.path("obs.csv").as_os_str(),
        "--out".as_ref(),
        s.path("out.tum").as_os_str(),
    ]);
    r.stderr_has(&["markers.csv:2:3 (column 'x'): 1e308 m is outside the range of a coordinate"]);
    assert!(!s.path("out.tum").exists());
}

#[test]
fn eval_leaves_a_repeated_row_out_and_refuses_a_negative_sigma() {
    let s = Small::new();
    s.write("truth.csv", "epc,x,y,z\naa01,0,0,0\naa02,1,0,0\n");
    s.write(
        "tags.csv",
        "epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note\n\
         aa01,0.1,0,0,0.1,0.1,0.1,5,pf,\n\
         aa02,1.2,0,0,0.1,0.1,0.1,5,pf,\n\
         aa01,0.3,0,0,0.1,0.1,0.1,5,pf,\n",
    );
    let (r, ev) = eval_json(&s.path("truth.csv"), &s.path("tags.csv"));
    assert!(r.ok, "{}", r.describe());
    let all = ev["summary"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(all["n_compared"], 2, "{all}");
    assert_eq!(ev["duplicates"].as_array().unwrap().len(), 1, "{ev}");
    let mean = all["error_3d"]["mean_m"].as_f64().unwrap();
    assert!(
        (mean - 0.15).abs() < 1e-9,
        "{mean}: the first aa01 row counts"
    );

    s.write(
        "tags.csv",
        "epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note\naa01,0.1,0,0,-0.1,0.1,0.1,5,pf,\n",
    );
    let r = fails([
        "eval".as_ref(),
        "--truth".as_ref(),
        s.path("truth.csv").as_os_str(),
        "--tags".as_ref(),
        s.path("tags.csv").as_os_str(),
    ]);
    r.stderr_has(&[
        "tags.csv:2:14 (column 'sigma_x'): -0.1 m is outside the range of a position sigma",
    ]);
}

#[test]
fn n_reads_counts_a_repeated_row_the_same_for_every_method() {
    let s = Small::new();
    // The first row twice: pf merges it (one reply per round), the
    // centroid uses both; n_reads says 3 for both.
    s.write(
        "reads.csv",
        "time_s,epc,rssi_dbm\n0.5,3034aa01,-60\n0.5,3034aa01,-60\n1.5,3034aa01,-62\n2.5,3034aa02,-55\n",
    );
    let mut counts = Vec::new();
    for m in ["pf", "centroid"] {
        let r = s.localize(
            "reads.csv",
            Some("trajectory.tum"),
            "device.toml",
            &["--method", m],
        );
        assert!(r.ok, "{}", r.describe());
        let got = rows(&s.path("out/tags.csv"));
        counts.push(
            got.iter()
                .map(|(e, n, _)| (e.clone(), *n))
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(counts[0], counts[1]);
    assert_eq!(counts[0][0], ("3034aa01".to_string(), 3));
}
