//! Determinism and order independence (issue 19, section 4): `calibrate`
//! gives the same model.json byte for byte on every run and thread count;
//! `localize` gives the same tags.csv for the same set of reads in any row
//! order.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;
use std::path::Path;
use std::process::Command;

use common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Run the binary with `RAYON_NUM_THREADS=threads`; require success.
fn run_with_threads(threads: usize, args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_tagtwin"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn calibrate_is_byte_identical_across_runs_and_threads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cal = d.join("cal");
    ok([
        "simulate",
        "rack-calibration",
        "--out",
        s(&cal),
        "--seed",
        "7",
    ]);
    let mut models = Vec::new();
    for (k, threads) in [1, 1, 2, 2].into_iter().enumerate() {
        let out = d.join(format!("model-{k}.json"));
        run_with_threads(
            threads,
            &[
                "calibrate",
                "--reads",
                s(&cal.join("reads.csv")),
                "--trajectory",
                s(&cal.join("trajectory_true.tum")),
                "--device",
                s(&cal.join("device.toml")),
                "--truth",
                s(&cal.join("truth.csv")),
                "--out",
                s(&out),
            ],
        );
        models.push(fs::read(&out).unwrap());
    }
    for (k, m) in models.iter().enumerate() {
        assert!(m == &models[0], "model {k} differs from model 0");
    }
}

#[test]
fn pf_output_is_a_function_of_the_set_of_reads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rack = d.join("rack");
    let cfg = modelled_physics(d);
    ok([
        "simulate",
        "retail-rack",
        "--out",
        s(&rack),
        "--seed",
        "7",
        "--config",
        s(&cfg),
    ]);
    // The same rows in another order: a fixed permutation (stride 7919).
    let text = fs::read_to_string(rack.join("reads.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    let n = rows.len();
    assert!(n > 1000 && !n.is_multiple_of(7919));
    let mut shuffled = String::from(header);
    shuffled.push('\n');
    for i in 0..n {
        shuffled.push_str(rows[(i * 7919) % n]);
        shuffled.push('\n');
    }
    fs::write(d.join("shuffled.csv"), shuffled).unwrap();
    let mut outs = Vec::new();
    for (k, reads) in [rack.join("reads.csv"), d.join("shuffled.csv")]
        .iter()
        .enumerate()
    {
        let out = d.join(format!("tags-{k}.csv"));
        ok([
            "localize",
            "--reads",
            s(reads),
            "--trajectory",
            s(&rack.join("trajectory.tum")),
            "--device",
            s(&rack.join("device.toml")),
            "--method",
            "pf",
            "--out",
            s(&out),
        ]);
        outs.push(fs::read_to_string(&out).unwrap());
    }
    assert_eq!(outs[0], outs[1]);
    assert!(outs[0].lines().count() > 10);
}
