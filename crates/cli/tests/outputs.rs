//! Outputs of issue 19: multi-file outputs published whole (a run killed at
//! any point leaves wholly the old or wholly the new folder), `--out` never
//! destroys an input nor replaces a link or a device, `-` is stdout,
//! SIGINT stops cleanly, negative numbers reach the range checks, caps.

#![allow(clippy::unwrap_used)]

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 4 x 4 m floor, ASCII PLY (big enough that writing the twin takes a
/// while to kill it in).
fn floor_ply(z: f64) -> String {
    let n = 81 * 81;
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    );
    for i in 0..81 {
        for j in 0..81 {
            s.push_str(&format!(
                "{} {} {z}\n",
                f64::from(i) * 0.05,
                f64::from(j) * 0.05
            ));
        }
    }
    s
}

fn tags_csv(x: f64) -> String {
    let mut s = String::from("epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note\n");
    for k in 0..50 {
        s.push_str(&format!(
            "3034{k:020x},{x},{},0.5,0.05,0.05,0.05,10,pf,\n",
            f64::from(k) * 0.05
        ));
    }
    s
}

/// Every file of a folder (recursively) with its bytes.
fn snapshot(dir: &Path) -> Snapshot {
    let mut m = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                m.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    fs::read(&p).unwrap(),
                );
            }
        }
    }
    m
}

fn twin_args(d: &Path, run: &str, out: &Path) -> Vec<String> {
    vec![
        "twin".into(),
        "--cloud".into(),
        s(&d.join(format!("{run}.ply"))).into(),
        "--tags".into(),
        s(&d.join(format!("{run}.csv"))).into(),
        "--title".into(),
        run.into(),
        "--out".into(),
        s(out).into(),
    ]
}

/// Kill the run of `new_args` (writing `out`, a folder holding the run of
/// `old_args`) at spread points of its run time (before, during and after
/// the swap): the folder must be wholly the old run or wholly the new each
/// time, compared byte for byte with references in `refs`. Returns the
/// two references and how often each was seen.
fn kill_at_spread_points(
    old_args: &dyn Fn(&Path) -> Vec<String>,
    new_args: &dyn Fn(&Path) -> Vec<String>,
    refs: &Path,
    out: &Path,
) -> (Snapshot, Snapshot, u32, u32) {
    let (ref_old, ref_new) = (refs.join("ref-old"), refs.join("ref-new"));
    ok(old_args(&ref_old));
    let t0 = Instant::now();
    ok(new_args(&ref_new));
    let full = t0.elapsed();
    let (old, new) = (snapshot(&ref_old), snapshot(&ref_new));
    assert_ne!(old, new);
    let (mut saw_old, mut saw_new) = (0, 0);
    // Kill points spread over the measured run time, then later ones until
    // a run got through (a loaded machine runs slower than the reference).
    let points = (0..8u32)
        .map(|k| full * k / 6)
        .chain([2u32, 3, 5, 8, 13].into_iter().map(|m| full * m));
    for (k, delay) in points.enumerate() {
        if k >= 8 && saw_new > 0 {
            break;
        }
        ok(old_args(out));
        let mut child = Command::new(env!("CARGO_BIN_EXE_tagtwin"))
            .args(new_args(out))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let _ = child.kill();
        let _ = child.wait();
        let now = snapshot(out);
        assert!(
            now == old || now == new,
            "kill point {k} ({delay:?} of {full:?}): a mix of two runs"
        );
        if now == old {
            saw_old += 1;
        } else {
            saw_new += 1;
        }
    }
    (old, new, saw_old, saw_new)
}

type Snapshot = BTreeMap<PathBuf, Vec<u8>>;

/// Kill `twin` at spread points of its run: the folder is always wholly
/// the old run or wholly the new, and the next run cleans what the killed
/// one left.
#[test]
fn killed_twin_leaves_wholly_old_or_wholly_new() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::write(d.join("old.ply"), floor_ply(0.0)).unwrap();
    fs::write(d.join("old.csv"), tags_csv(1.0)).unwrap();
    fs::write(d.join("new.ply"), floor_ply(0.1)).unwrap();
    fs::write(d.join("new.csv"), tags_csv(2.0)).unwrap();
    let work = d.join("work");
    fs::create_dir(&work).unwrap();
    let out = work.join("twin");
    let (_, new, saw_old, saw_new) = kill_at_spread_points(
        &|o| twin_args(d, "old", o),
        &|o| twin_args(d, "new", o),
        d,
        &out,
    );
    assert!(saw_old > 0 && saw_new > 0, "old {saw_old}, new {saw_new}");
    // The next run cleans the killed runs' staging folders.
    ok(twin_args(d, "new", &out));
    let left: Vec<_> = fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["twin"]);
    assert_eq!(snapshot(&out), new);
}

/// The same for `simulate`: shelf-markers with seed 1 in the folder, a run
/// with seed 2 killed at spread points of its run (simulating, writing
/// reads.csv, the trajectories, cloud.ply, scene.json, the marker files,
/// the swap). shelf-markers writes every file retail-rack does and more,
/// in a tenth of the time.
#[test]
fn killed_simulate_leaves_wholly_old_or_wholly_new() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = |seed: &'static str| {
        move |o: &Path| -> Vec<String> {
            ["simulate", "shelf-markers", "--seed", seed, "--out", s(o)]
                .iter()
                .map(|a| a.to_string())
                .collect()
        }
    };
    let work = d.join("work");
    fs::create_dir(&work).unwrap();
    let out = work.join("sm");
    let (_, new, saw_old, saw_new) = kill_at_spread_points(&sim("1"), &sim("2"), d, &out);
    assert!(saw_old > 0 && saw_new > 0, "old {saw_old}, new {saw_new}");
    ok(sim("2")(&out));
    let left: Vec<_> = fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["sm"]);
    assert_eq!(snapshot(&out), new);
}

/// A failed twin run creates no output folder.
#[test]
fn failed_twin_leaves_no_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::write(
        d.join("bad.ply"),
        "ply\nformat ascii 1.0\nelement vertex 5\n",
    )
    .unwrap();
    fs::write(d.join("bad.csv"), tags_csv(1.0)).unwrap();
    let out = d.join("twin");
    fails(twin_args(d, "bad", &out));
    assert!(!out.exists());
}

fn localize_files(d: &Path) -> (PathBuf, PathBuf) {
    let reads = d.join("reads.csv");
    let mut s = String::from("time_s,epc,antenna,rssi_dbm,antenna_x,antenna_y,antenna_z\n");
    for k in 0..40 {
        let t = f64::from(k) * 0.1;
        s.push_str(&format!("{t},3034aa,1,-60,{},0,0.5\n", f64::from(k) * 0.05));
    }
    fs::write(&reads, s).unwrap();
    let device = d.join("device.toml");
    fs::write(&device, "[[antenna]]\nport = 1\n").unwrap();
    (reads, device)
}

#[test]
fn out_over_an_input_is_refused_and_dash_is_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (reads, device) = localize_files(d);
    let before = fs::read(&reads).unwrap();
    let r = fails([
        "localize",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--method",
        "centroid",
        "--out",
        s(&reads),
    ]);
    r.stderr_has(&["is the --reads input", "Fix: give another --out path"]);
    assert_eq!(fs::read(&reads).unwrap(), before);
    // Through a link to it, too.
    #[cfg(unix)]
    {
        let link = d.join("link.csv");
        std::os::unix::fs::symlink(&reads, &link).unwrap();
        let args = ["localize", "--reads", s(&reads), "--device", s(&device)];
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--method", "centroid", "--out", s(&link)]);
        fails(a).stderr_has(&["is the --reads input"]);
        // A link to another file is written through, and stays a link.
        let real = d.join("real.csv");
        let link2 = d.join("tags-link.csv");
        std::os::unix::fs::symlink(&real, &link2).unwrap();
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--method", "centroid", "--out", s(&link2)]);
        ok(a);
        assert!(
            fs::symlink_metadata(&link2)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(fs::read_to_string(&real).unwrap().starts_with("epc,x,y,z"));
    }
    // `-`: the table on stdout, the messages on stderr.
    let r = ok([
        "localize",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--method",
        "centroid",
        "--out",
        "-",
    ]);
    assert!(r.stdout.starts_with("epc,x,y,z"), "{}", r.describe());
    assert_eq!(r.stdout.lines().count(), 2, "{}", r.describe());
    r.stderr_has(&["localized 1 of 1 tags"]);
    // A trailing slash names a folder, not a file.
    let r = fails([
        "localize",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--out",
        &format!("{}/", d.join("tags").display()),
    ]);
    r.stderr_has(&["ends in '/'"]);
}

#[test]
fn negative_numbers_reach_the_range_checks_and_caps_say_the_size() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (reads, device) = localize_files(d);
    let out = d.join("tags.csv");
    let base = [
        "localize",
        "--reads",
        s(&reads),
        "--device",
        s(&device),
        "--out",
        s(&out),
    ];
    let with = |extra: &[&'static str]| -> Vec<String> {
        base.iter().chain(extra).map(|a| a.to_string()).collect()
    };
    fails(with(&["--method", "grid", "--grid-cell-m", "-0.2"]))
        .stderr_has(&["--grid-cell-m must be a positive number, got -0.2"]);
    fails(with(&["--method", "grid", "--grid-fine-m", "0.0001"]))
        .stderr_has(&["--grid-fine-m 0.0001 gives 1.0e12 cells (cap 1.0e7); raise --grid-fine-m"]);
    fails(with(&["--particles", "100000000"]))
        .stderr_has(&["--particles 100000000 gives 1.0e8 particles (cap 1.0e6)"]);
    assert!(!out.exists());
}

/// Counts past their caps are refused before anything is rendered, with
/// the size they give and the flag to change.
#[test]
fn simulated_frames_are_capped() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sm");
    let args = |max: &'static str| {
        let o = s(&out).to_string();
        vec![
            "simulate".to_string(),
            "shelf-markers".into(),
            "--frames".into(),
            "--max-frames".into(),
            max.into(),
            "--out".into(),
            o,
        ]
    };
    fails(args("3"))
        .stderr_has(&["frames (cap 3); lower [frames] rate_hz in --config or raise --max-frames"]);
    assert!(!out.exists());
}

/// SIGINT while reading a large log: exit 130, no temporary file left.
#[cfg(unix)]
#[test]
fn sigint_stops_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (reads, device) = localize_files(d);
    let out = d.join("tags.csv");
    // A FIFO as the reads: the run blocks reading it until interrupted.
    let fifo = d.join("fifo.csv");
    let st = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(st.success());
    let _ = reads;
    let child = Command::new(env!("CARGO_BIN_EXE_tagtwin"))
        .args([
            "localize",
            "--reads",
            s(&fifo),
            "--device",
            s(&device),
            "--out",
            s(&out),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let r = child.wait_with_output().unwrap();
    assert_eq!(
        r.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let left: Vec<_> = fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    assert!(!out.exists());
}

/// A tag read once gets an honest sigma and a flag; reads dropped in a
/// trajectory gap reach their tag's note.
#[test]
fn one_read_and_gap_drops_show_in_the_notes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut traj = String::new();
    for k in 0..=10 {
        let t = f64::from(k) * 0.1;
        traj.push_str(&format!("{t} {t} 0 1 0 0 0 1\n"));
    }
    for k in 30..=40 {
        let t = f64::from(k) * 0.1;
        traj.push_str(&format!("{t} {t} 0 1 0 0 0 1\n"));
    }
    fs::write(d.join("traj.tum"), traj).unwrap();
    fs::write(d.join("device.toml"), "[[antenna]]\nport = 1\n").unwrap();
    let mut reads = String::from("time_s,epc,antenna,rssi_dbm\n");
    for k in 0..10 {
        reads.push_str(&format!("{},3034aa,1,-55\n", 0.05 + f64::from(k) * 0.09));
    }
    reads.push_str("1.5,3034aa,1,-55\n2.0,3034aa,1,-55\n0.5,3034bb,1,-40\n");
    fs::write(d.join("reads.csv"), reads).unwrap();
    let out = d.join("tags.csv");
    ok([
        "localize",
        "--reads",
        s(&d.join("reads.csv")),
        "--trajectory",
        s(&d.join("traj.tum")),
        "--device",
        s(&d.join("device.toml")),
        "--method",
        "centroid",
        "--out",
        s(&out),
    ]);
    let text = fs::read_to_string(&out).unwrap();
    let row = |epc: &str| -> Vec<String> {
        let line = text.lines().find(|l| l.starts_with(epc)).unwrap();
        line.split(',').map(str::to_string).collect()
    };
    let a = row("3034aa");
    assert!(
        a[9].contains("2 read(s) dropped in a trajectory gap"),
        "{text}"
    );
    let b = row("3034bb");
    assert!(b[9].contains("only 1 read(s): weak estimate"), "{text}");
    for sigma in &b[4..7] {
        assert!(sigma.parse::<f64>().unwrap() >= 0.57, "{text}");
    }
}
