//! `localize` at scale: gzip input, the end-of-run summary, and EPC shards
//! whose outputs concatenate into the unsharded tags.csv.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;
use std::path::Path;

use common::*;

/// A 4 s walk around a 0.3 m square in the z = 0 plane (boresight +z).
const SQUARE_TRAJ: &str = "# timestamp tx ty tz qx qy qz qw\n\
0 0 0 0 0 0 0 1\n\
1 0.3 0 0 0 0 0 1\n\
2 0.3 0.3 0 0 0 0 1\n\
3 0 0.3 0 0 0 0 1\n\
4 0 0 0 0 0 0 1\n";

fn square_at(t: f64) -> [f64; 3] {
    let corners = [[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.0, 0.3], [0.0, 0.0]];
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (corners[i], corners[i + 1]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), 0.0]
}

/// Reads of `n_tags` tags above the square, interleaved in time: the even
/// tags with the exact phase of a 2 pi reader (sar), the odd ones without
/// (pf), RSSI falling with distance.
fn mixed_reads(n_tags: usize, reads_per_tag: usize) -> String {
    let lambda = 299_792_458.0 / 915e6;
    let mut s = String::from("time_s,epc,rssi_dbm,phase_rad,frequency_hz\n");
    for k in 0..reads_per_tag {
        let t = 0.02 + 3.96 * k as f64 / (reads_per_tag - 1) as f64;
        let p = square_at(t);
        for i in 0..n_tags {
            let pos = [
                0.05 + 0.2 * (i % 3) as f64,
                0.05 + 0.1 * (i % 4) as f64,
                0.5 + 0.05 * i as f64,
            ];
            let d = ((pos[0] - p[0]).powi(2) + (pos[1] - p[1]).powi(2) + (pos[2] - p[2]).powi(2))
                .sqrt();
            let phase = if i % 2 == 0 {
                format!(
                    "{:.6}",
                    (4.0 * std::f64::consts::PI * d / lambda).rem_euclid(std::f64::consts::TAU)
                )
            } else {
                String::new()
            };
            let rssi = -40.0 - 20.0 * d.log10() * 2.0;
            s.push_str(&format!("{t:.4},3034{i:08x},{rssi:.1},{phase},915000000\n"));
        }
    }
    s
}

fn square() -> Small {
    let s = Small::new();
    s.write("square.tum", SQUARE_TRAJ);
    s
}

/// `localize` on `reads` with the square walk into `out`, extra flags.
fn run_into(s: &Small, reads: &str, out: &Path, extra: &[&str]) -> Run {
    let mut args: Vec<String> = vec![
        "localize".into(),
        "--reads".into(),
        s.path(reads).display().to_string(),
        "--trajectory".into(),
        s.path("square.tum").display().to_string(),
        "--device".into(),
        s.path("device.toml").display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|x| x.to_string()));
    tagtwin(&args)
}

/// Header and data lines of a CSV file.
fn lines(path: &Path) -> (String, Vec<String>) {
    let text = fs::read_to_string(path).unwrap();
    let mut it = text.lines();
    let head = it.next().unwrap_or_default().to_string();
    (head, it.map(str::to_string).collect())
}

#[test]
fn shards_concatenate_into_the_unsharded_tags_csv() {
    let s = square();
    s.write("reads.csv", mixed_reads(12, 60));
    for method in ["centroid", "pf", "auto"] {
        let flags: Vec<&str> = match method {
            "centroid" => vec!["--method", "centroid"],
            // auto's pf fallback: the shards share the scan-level efficiency.
            "auto" => vec![
                "--method",
                "auto",
                "--efficiency",
                "0.9",
                "--auto-fallback",
                "pf",
                "--phase-offsets",
                "per-channel",
            ],
            m => vec!["--method", m, "--efficiency", "0.9"],
        };
        let whole = s.path(&format!("{method}-whole.csv"));
        let r = run_into(&s, "reads.csv", &whole, &flags);
        assert!(r.ok, "{}", r.describe());
        let (head, mut want) = lines(&whole);
        assert_eq!(want.len(), 12);
        // One shard of one is the unsharded run, byte for byte.
        let one = s.path(&format!("{method}-1of1.csv"));
        let mut f1 = flags.clone();
        f1.extend(["--epc-shard", "1/1"]);
        assert!(run_into(&s, "reads.csv", &one, &f1).ok);
        assert_eq!(
            fs::read(&one).unwrap(),
            fs::read(&whole).unwrap(),
            "{method}"
        );
        // Three shards: each its own tags, together every row once.
        let mut got = Vec::new();
        let mut non_empty = 0;
        for k in 1..=3 {
            let part = s.path(&format!("{method}-{k}of3.csv"));
            let spec = format!("{k}/3");
            let mut fk = flags.clone();
            fk.extend(["--epc-shard", spec.as_str()]);
            let r = run_into(&s, "reads.csv", &part, &fk);
            assert!(r.ok, "{}", r.describe());
            r.stdout_has(&[&format!("summary: shard {k}/3: ")]);
            let (h, rows) = lines(&part);
            assert_eq!(h, head, "every shard writes the same header");
            non_empty += usize::from(!rows.is_empty());
            got.extend(rows);
        }
        assert!(non_empty >= 2, "{method}: the hash spreads 12 tags");
        got.sort();
        want.sort();
        assert_eq!(got, want, "{method}: shards sorted vs unsharded sorted");
        if method == "auto" {
            let methods: Vec<&str> = want.iter().map(|l| l.split(',').nth(8).unwrap()).collect();
            assert!(
                methods.contains(&"sar") && methods.contains(&"pf"),
                "{methods:?}"
            );
        }
    }
}

#[test]
fn bad_shard_specs_fail_before_any_work() {
    let s = square();
    // The reads are not even a CSV: the spec must be refused first.
    s.write("reads.csv", "this is not a reads file\n");
    for spec in ["3/2", "0/0", "a/b", "1/0", "0/4", "1/2/3", ""] {
        let out = s.path("out").join("tags.csv");
        let r = run_into(
            &s,
            "reads.csv",
            &out,
            &["--method", "centroid", "--epc-shard", spec],
        );
        assert!(!r.ok, "{spec}: {}", r.describe());
        assert!(r.stderr.starts_with("error: "), "{}", r.describe());
        assert!(r.stderr.contains("--epc-shard"), "{}", r.describe());
        assert!(
            !r.stderr.contains("reads.csv"),
            "no work done: {}",
            r.describe()
        );
        assert!(!out.exists());
    }
    let out = s.path("out").join("tags.csv");
    let r = run_into(&s, "reads.csv", &out, &["--epc-shard", "3/2"]);
    assert!(r.stderr.contains("numbered 1 to 2"), "{}", r.describe());
    let r = run_into(&s, "reads.csv", &out, &["--epc-shard", "1/0"]);
    assert!(r.stderr.contains("at least 1"), "{}", r.describe());
    // A scan-level quantity estimated from the shard alone is refused: the
    // read efficiency (pf, grid, auto with the pf fallback) ...
    for method in [&["pf"][..], &["grid"], &["auto", "--auto-fallback", "pf"]] {
        let mut flags = vec!["--epc-shard", "1/2", "--method"];
        flags.extend(method);
        flags.extend(["--phase-offsets", "per-channel"]);
        let r = run_into(&s, "reads.csv", &out, &flags);
        assert_eq!(r.code, Some(1), "{}", r.describe());
        r.stderr_has(&["--efficiency auto", "compute it once", "--efficiency X"]);
        assert!(!r.stderr.contains("reads.csv"), "{}", r.describe());
        assert!(!out.exists());
    }
    // ... and the reader's phase offsets (sar, auto), when device.toml has
    // no table.
    for method in ["sar", "auto"] {
        let r = run_into(
            &s,
            "reads.csv",
            &out,
            &["--method", method, "--epc-shard", "1/2"],
        );
        assert_eq!(r.code, Some(1), "{}", r.describe());
        r.stderr_has(&["--phase-offsets estimate", "phase_offsets.toml"]);
        assert!(!r.stderr.contains("reads.csv"), "{}", r.describe());
        assert!(!out.exists());
    }
    // auto with its default centroid fallback needs no efficiency.
    let r = run_into(
        &s,
        "reads.csv",
        &out,
        &[
            "--method",
            "auto",
            "--epc-shard",
            "1/2",
            "--phase-offsets",
            "per-channel",
        ],
    );
    assert!(!r.stderr.contains("--efficiency"), "{}", r.describe());
    assert_no_tmp(&s.path("out"));
}

#[test]
fn gz_reads_give_the_same_tags_and_a_cut_gz_fails_naming_file_and_line() {
    let s = square();
    let log = tagtwin_io::read_reads(mixed_reads(6, 40).as_bytes(), "mixed").unwrap();
    tagtwin_io::write_reads_file(s.path("reads.csv"), &log).unwrap();
    tagtwin_io::write_reads_file(s.path("reads.csv.gz"), &log).unwrap();
    let text = fs::read_to_string(s.path("reads.csv")).unwrap();
    let full = fs::read(s.path("reads.csv.gz")).unwrap();
    let plain = s.path("plain.csv");
    let gz = s.path("gz.csv");
    let r = run_into(&s, "reads.csv", &plain, &["--method", "centroid"]);
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&[
        "summary: 6 tags; 6 localized, 0 skipped",
        "methods: 6 centroid",
        "time: ",
    ]);
    assert!(run_into(&s, "reads.csv.gz", &gz, &["--method", "centroid"]).ok);
    assert_eq!(fs::read(&plain).unwrap(), fs::read(&gz).unwrap());
    // Cut short: a clear error with the file and where the data stops, and
    // nothing written.
    s.write("cut.csv.gz", &full[..full.len() * 2 / 3]);
    let out = s.path("out").join("tags.csv");
    let r = run_into(&s, "cut.csv.gz", &out, &["--method", "centroid"]);
    assert_eq!(r.code, Some(1), "{}", r.describe());
    r.stderr_has(&["cut.csv.gz:", "cut short", "gzip -t"]);
    let line: usize = r
        .stderr
        .split("cut.csv.gz:")
        .nth(1)
        .and_then(|x| x.split(':').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no line in {}", r.stderr));
    assert!(line > 1 && line <= text.lines().count(), "{line}");
    assert!(!out.exists());
    assert_no_tmp(&s.path("out"));
}

#[test]
fn the_summary_counts_skipped_tags_by_reason_and_methods() {
    let s = square();
    // Two tags read inside the walk, one only after it ends.
    let mut text = mixed_reads(2, 30);
    text.push_str("9.5,3034ffff0001,-60,,915000000\n");
    s.write("reads.csv", &text);
    let out = s.path("tags.csv");
    let r = run_into(
        &s,
        "reads.csv",
        &out,
        &["--method", "auto", "--efficiency", "0.9"],
    );
    assert!(r.ok, "{}", r.describe());
    r.stdout_has(&[
        "summary: 3 tags; 2 localized, 1 skipped",
        "  skipped: 1 ",
        "  methods: ",
        "1 sar",
        "  time: files ",
        "read ",
        "align ",
        "sar ",
        "write ",
        "total ",
    ]);
}
