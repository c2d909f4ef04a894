//! End-to-end tests of `tagtwin localize --method auto` on phase and
//! phase-less logs.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;

use common::*;

// phase: --method auto
// ---------------------------------------------------------------------------

/// A 4 s walk around a 0.3 m square in the z = 0 plane, antenna boresight
/// +z (the default antenna): a planar aperture for phase.
const SQUARE_TRAJ: &str = "# timestamp tx ty tz qx qy qz qw\n\
0 0 0 0 0 0 0 1\n\
1 0.3 0 0 0 0 0 1\n\
2 0.3 0.3 0 0 0 0 1\n\
3 0 0.3 0 0 0 0 1\n\
4 0 0 0 0 0 0 1\n";

/// The antenna position of [`SQUARE_TRAJ`] at `t` (its linear interpolation).
fn square_at(t: f64) -> [f64; 3] {
    let corners = [[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.0, 0.3], [0.0, 0.0]];
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (corners[i], corners[i + 1]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), 0.0]
}

const PHASE_HEADER: &str = "time_s,epc,rssi_dbm,phase_rad,frequency_hz\n";

/// reads.csv rows of one tag at `pos`, read at `times` along
/// [`SQUARE_TRAJ`]: with the exact phase of a 2 pi, positive-sign reader at
/// 915 MHz, or with an empty phase cell.
fn tag_rows(epc: &str, pos: [f64; 3], times: &[f64], phase: bool) -> String {
    let lambda = 299_792_458.0 / 915e6;
    let mut s = String::new();
    for &t in times {
        let p = square_at(t);
        let d =
            ((pos[0] - p[0]).powi(2) + (pos[1] - p[1]).powi(2) + (pos[2] - p[2]).powi(2)).sqrt();
        let ph = if phase {
            format!(
                "{:.6}",
                (4.0 * std::f64::consts::PI * d / lambda).rem_euclid(std::f64::consts::TAU)
            )
        } else {
            String::new()
        };
        s.push_str(&format!("{t:.3},{epc},-60,{ph},915000000\n"));
    }
    s
}

/// `n` read times evenly over `[t0, t1]`.
fn times(t0: f64, t1: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| t0 + (t1 - t0) * i as f64 / (n - 1).max(1) as f64)
        .collect()
}

/// `localize --method auto` on `reads` (with [`SQUARE_TRAJ`]) and `extra`
/// flags; the rows.
fn auto_on(s: &Small, reads: &str, extra: &[&str]) -> (Run, Vec<tagtwin_core::TagEstimate>) {
    s.write("square.tum", SQUARE_TRAJ);
    s.write("reads.csv", reads);
    let mut args = vec!["--method", "auto"];
    args.extend_from_slice(extra);
    let r = s.localize("reads.csv", Some("square.tum"), "device.toml", &args);
    assert!(r.ok, "{}", r.describe());
    let text = fs::read_to_string(s.path("out").join("tags.csv")).unwrap();
    assert!(!text.to_lowercase().contains("nan"), "{text}");
    let rows = tagtwin_io::read_tags_file(s.path("out").join("tags.csv")).unwrap();
    (r, rows)
}

const TAG_A: [f64; 3] = [0.15, 0.15, 0.8];
const TAG_B: [f64; 3] = [0.0, 0.3, 0.6];

#[test]
fn auto_with_phase_uses_sar() {
    let s = Small::new();
    let all = times(0.02, 3.98, 80);
    let reads = format!(
        "{PHASE_HEADER}{}{}",
        tag_rows("3034aa0a", TAG_A, &all, true),
        tag_rows("3034aa0b", TAG_B, &all, true)
    );
    let (r, rows) = auto_on(&s, &reads, &[]);
    r.stdout_has(&[
        "localized 2 of 2 tags with auto",
        "auto: 2 tag(s) by sar (0 of them after sar failed)",
    ]);
    assert!(
        !r.stdout.contains("model:"),
        "pf did not run\n{}",
        r.describe()
    );
    assert_eq!(rows.len(), 2);
    for (row, (epc, truth)) in rows.iter().zip([("3034aa0a", TAG_A), ("3034aa0b", TAG_B)]) {
        assert_eq!(row.epc.to_string(), epc, "rows in tag order");
        assert_eq!(row.method, "sar", "{row:?}");
        let p = row.position.expect("sar position");
        let err =
            ((p.x - truth[0]).powi(2) + (p.y - truth[1]).powi(2) + (p.z - truth[2]).powi(2)).sqrt();
        assert!(err < 0.1, "{epc}: {err:.3} m from the truth: {row:?}");
    }
}

#[test]
fn auto_without_phase_uses_the_centroid_by_default() {
    let s = Small::new();
    let (r, rows) = auto_on(&s, GOOD_READS, &[]);
    r.stdout_has(&[
        "localized 2 of 2 tags with auto",
        "auto: 2 tag(s) by centroid (0 of them after sar failed)",
    ]);
    assert!(!r.stdout.contains("model:"), "{}", r.describe());
    for row in &rows {
        assert_eq!(row.method, "centroid", "{row:?}");
        assert!(row.position.is_some() && row.sigma.is_some(), "{row:?}");
    }
}

#[test]
fn auto_without_phase_uses_pf_when_asked() {
    let s = Small::new();
    let (r, rows) = auto_on(&s, GOOD_READS, &["--auto-fallback", "pf"]);
    r.stdout_has(&[
        "localized 2 of 2 tags with auto",
        "auto: 2 tag(s) by pf (0 of them after sar failed)",
        "model:",
    ]);
    assert_eq!(rows.len(), 2);
    for row in &rows {
        assert_eq!(row.method, "pf", "{row:?}");
        assert!(row.position.is_some(), "{row:?}");
        assert!(
            !row.note().as_deref().unwrap_or("").contains("auto:"),
            "no phase at all needs no auto note: {row:?}"
        );
    }
}

#[test]
fn auto_on_a_mixed_log_uses_both_in_tag_order() {
    let s = Small::new();
    let all = times(0.02, 3.98, 80);
    // a sar, c no phase, e phase from one spot (sar must fail), d too few
    // phase reads, b sar. Rows come in tag order: first appearance in the
    // reads' canonical order (time, antenna, EPC), not the file's.
    let reads = format!(
        "{PHASE_HEADER}{}{}{}{}{}",
        tag_rows("3034aa0a", TAG_A, &all, true),
        tag_rows("3034aa0c", [0.2, 0.1, 0.7], &times(0.5, 3.5, 12), false),
        tag_rows("3034aa0e", [0.1, 0.2, 0.9], &times(0.5, 0.59, 10), true),
        tag_rows("3034aa0d", [0.1, 0.0, 0.5], &times(1.0, 3.0, 3), true),
        tag_rows("3034aa0b", TAG_B, &all, true),
    );
    let (r, rows) = auto_on(&s, &reads, &["--auto-fallback", "pf"]);
    r.stdout_has(&[
        "localized 5 of 5 tags with auto",
        "2 tag(s) by sar",
        "3 tag(s) by pf",
        "(1 of them after sar failed)",
        "model:",
    ]);
    let got: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r.epc.to_string(), r.method.clone()))
        .collect();
    let want: Vec<(String, String)> = [
        ("3034aa0a", "sar"),
        ("3034aa0b", "sar"),
        ("3034aa0c", "pf"),
        ("3034aa0e", "pf"),
        ("3034aa0d", "pf"),
    ]
    .iter()
    .map(|(e, m)| ((*e).to_string(), (*m).to_string()))
    .collect();
    assert_eq!(got, want, "{}", r.describe());
    let note = |i: usize| rows[i].note().clone().unwrap_or_default();
    assert!(!note(2).contains("auto:"), "{:?}", rows[2]);
    assert!(
        note(3).starts_with("auto: sar failed: "),
        "sar's reason is kept: {:?}",
        rows[3]
    );
    assert!(
        note(4).starts_with("auto: only 3 read(s) with phase"),
        "{:?}",
        rows[4]
    );
    assert!(rows.iter().all(|r| r.position.is_some()), "{rows:?}");
}

/// `--reference-tags` estimate the offsets, so they refuse a fixed source;
/// a file of no tag, or of tags never read, is an error naming it.
#[test]
fn reference_tags_need_the_estimate_and_a_tag_that_was_read() {
    let s = Small::new();
    s.write("square.tum", SQUARE_TRAJ);
    s.write(
        "reads.csv",
        format!(
            "{PHASE_HEADER}{}",
            tag_rows("aa01", TAG_A, &times(0.0, 4.0, 40), true)
        ),
    );
    s.write("refs.csv", "epc,x,y,z\nbb02,0,0,1\n");
    s.write("empty.csv", "epc,x,y,z\n");
    let refs = s.path("refs.csv").display().to_string();
    let empty = s.path("empty.csv").display().to_string();
    let run = |extra: &[&str]| {
        let mut args = vec!["--method", "auto"];
        args.extend_from_slice(extra);
        s.localize("reads.csv", Some("square.tum"), "device.toml", &args)
    };
    let r = run(&["--reference-tags", &refs, "--phase-offsets", "per-channel"]);
    assert!(!r.ok, "{}", r.describe());
    r.stderr_has(&["--reference-tags", "--phase-offsets estimate"]);
    let r = run(&["--reference-tags", &empty]);
    assert!(!r.ok, "{}", r.describe());
    r.stderr_has(&["empty.csv", "no tag"]);
    // Never read: the estimate fails and says why; sar keeps one offset
    // per channel (a single channel here) and still localizes the tag.
    let r = run(&["--reference-tags", &refs]);
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&["reference tags was read"]);
}
