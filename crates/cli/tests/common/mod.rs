//! Running the `tagtwin` binary from the integration tests: one runner
//! shared by every test file (`mod common;`).

#![allow(dead_code, clippy::unwrap_used)]

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The result of one run of the binary.
pub struct Run {
    pub ok: bool,
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub cmd: String,
}

impl Run {
    pub fn from(cmd: String, out: Output) -> Self {
        Run {
            ok: out.status.success(),
            code: out.status.code(),
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            cmd,
        }
    }

    pub fn describe(&self) -> String {
        format!(
            "command: {}\nexit: {:?}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            self.cmd, self.code, self.stdout, self.stderr
        )
    }

    /// Assert the stderr contains every one of `parts`.
    pub fn stderr_has(&self, parts: &[&str]) -> &Self {
        for p in parts {
            assert!(
                self.stderr.contains(p),
                "stderr lacks {p:?}\n{}",
                self.describe()
            );
        }
        self
    }

    /// Assert the stdout contains every one of `parts`.
    pub fn stdout_has(&self, parts: &[&str]) -> &Self {
        for p in parts {
            assert!(
                self.stdout.contains(p),
                "stdout lacks {p:?}\n{}",
                self.describe()
            );
        }
        self
    }
}

/// Run `tagtwin` with `args`; a panic message on either stream fails the test.
pub fn tagtwin<I, S>(args: I) -> Run
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let args: Vec<_> = args
        .into_iter()
        .map(|a| a.as_ref().to_os_string())
        .collect();
    let cmd = format!(
        "tagtwin {}",
        args.iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join(" ")
    );
    let mut c = Command::new(env!("CARGO_BIN_EXE_tagtwin"));
    c.args(&args);
    let out = c.output().unwrap();
    let run = Run::from(cmd, out);
    assert!(
        !run.stderr.contains("panicked"),
        "the binary panicked\n{}",
        run.describe()
    );
    assert!(
        !run.stdout.contains("panicked"),
        "the binary panicked\n{}",
        run.describe()
    );
    run
}

/// Run and require success.
pub fn ok<I, S>(args: I) -> Run
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let r = tagtwin(args);
    assert!(r.ok, "expected success\n{}", r.describe());
    r
}

/// Run and require a clean failure: exit code 1 with an `error:` message
/// (and, by `tagtwin`, no panic).
pub fn fails<I, S>(args: I) -> Run
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let r = tagtwin(args);
    assert!(!r.ok, "expected failure\n{}", r.describe());
    assert_eq!(r.code, Some(1), "expected exit code 1\n{}", r.describe());
    assert!(
        r.stderr.starts_with("error: "),
        "stderr should start with 'error: '\n{}",
        r.describe()
    );
    r
}

pub fn write(dir: &Path, name: &str, content: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, content).unwrap();
    p
}

/// Names of the entries of `dir`, sorted.
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// No temporary file of an atomic write (`.<name>.tmp-…`) is left in `dir`.
pub fn assert_no_tmp(dir: &Path) {
    if !dir.exists() {
        return;
    }
    let stray: Vec<String> = entries(dir)
        .into_iter()
        .filter(|n| n.starts_with('.') && n.contains("tmp"))
        .collect();
    assert!(
        stray.is_empty(),
        "stray temporary files in {}: {stray:?}",
        dir.display()
    );
}

/// Number of data lines (non-blank lines after the header) of a CSV file.
pub fn data_lines(path: &Path) -> usize {
    let text = fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .count()
}

pub fn parse_json(r: &Run) -> Value {
    serde_json::from_str(&r.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON: {e}\n{}", r.describe()))
}

/// `(rmse, max)` of a stage row of the ATE table (`smoothed  1471  0.0081m ...`).
pub fn ate(stdout: &str, stage: &str) -> (f64, f64) {
    let line = stdout
        .lines()
        .find(|l| l.split_whitespace().next() == Some(stage))
        .unwrap_or_else(|| panic!("no '{stage}' row in\n{stdout}"));
    let v: Vec<f64> = line
        .split_whitespace()
        .skip(2)
        .take(4)
        .map(|c| c.trim_end_matches('m').parse().unwrap())
        .collect();
    (v[0], v[3])
}

/// The pooled mean 3D error of `eval --json`.
pub fn mean_3d(dir: &Path, tags: &Path) -> f64 {
    let r = ok([
        "eval",
        "--truth",
        dir.join("truth.csv").to_str().unwrap(),
        "--tags",
        tags.to_str().unwrap(),
        "--json",
    ]);
    let ev: Value = serde_json::from_str(&r.stdout).unwrap();
    let summary = ev["summary"].as_array().unwrap();
    let all = summary
        .iter()
        .find(|s| s["method"] == "all")
        .unwrap_or_else(|| summary.last().unwrap());
    all["error_3d"]["mean_m"].as_f64().unwrap()
}

// ---------------------------------------------------------------------------
// Shared by the end-to-end tests (simulate, bad_input, real_data, extras,
// models, method_auto).
// ---------------------------------------------------------------------------

/// `tagtwin eval --truth truth --tags tags --json`, which must succeed,
/// and its parsed output.
pub fn eval_json(truth: &Path, tags: &Path) -> (Run, Value) {
    let r = ok([
        OsStr::new("eval"),
        OsStr::new("--truth"),
        truth.as_os_str(),
        OsStr::new("--tags"),
        tags.as_os_str(),
        OsStr::new("--json"),
    ]);
    let ev = parse_json(&r);
    (r, ev)
}

/// The pooled ("all") summary's mean 3D error of an `eval --json` output.
pub fn overall_mean_3d(ev: &Value) -> f64 {
    let summary = ev["summary"].as_array().expect("summary array");
    let all = summary
        .iter()
        .find(|s| s["method"] == "all")
        .unwrap_or_else(|| summary.last().expect("non-empty summary"));
    all["error_3d"]["mean_m"].as_f64().expect("error_3d.mean_m")
}

pub const DATASET_FILES: [&str; 7] = [
    "reads.csv",
    "trajectory.tum",
    "trajectory_true.tum",
    "truth.csv",
    "device.toml",
    "markers.csv",
    "scene.json",
];

/// A small hand-written dataset: a 4 s straight walk, a device with one
/// antenna, and readers' files written by each test.
pub struct Small {
    /// The folder the files are in.
    pub dir: tempfile::TempDir,
}

pub const TRAJ: &str = "# timestamp tx ty tz qx qy qz qw\n\
0 0 0 0 0 0 0 1\n\
1 0.1 0 0 0 0 0 1\n\
2 0.2 0 0 0 0 0 1\n\
3 0.3 0 0 0 0 0 1\n";

pub const DEVICE: &str = "[reader]\ntime_offset_s = 0.0\n\n[[antenna]]\nport = 1\n";

pub const GOOD_READS: &str = "time_s,epc,rssi_dbm\n\
0.5,3034aa01,-60\n\
1.5,3034aa01,-62\n\
2.5,3034aa02,-55\n";

impl Small {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "trajectory.tum", TRAJ);
        write(dir.path(), "device.toml", DEVICE);
        Small { dir }
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    pub fn write(&self, name: &str, content: impl AsRef<[u8]>) -> PathBuf {
        write(self.dir.path(), name, content)
    }

    /// `localize` with the given reads, trajectory and device file names
    /// (trajectory optional), into `out/tags.csv`, plus extra flags.
    pub fn localize(&self, reads: &str, traj: Option<&str>, device: &str, extra: &[&str]) -> Run {
        let mut args: Vec<PathBuf> = vec!["localize".into(), "--reads".into(), self.path(reads)];
        if let Some(t) = traj {
            args.push("--trajectory".into());
            args.push(self.path(t));
        }
        args.extend(["--device".into(), self.path(device)]);
        args.extend(["--out".into(), self.path("out").join("tags.csv")]);
        args.extend(extra.iter().map(PathBuf::from));
        tagtwin(&args)
    }

    /// `localize` that must fail cleanly and write nothing.
    pub fn localize_fails(&self, reads: &str, traj: Option<&str>, device: &str) -> Run {
        let r = self.localize(reads, traj, device, &[]);
        assert!(!r.ok, "expected failure\n{}", r.describe());
        assert_eq!(r.code, Some(1), "expected exit code 1\n{}", r.describe());
        assert!(
            r.stderr.starts_with("error: "),
            "no 'error: ' message\n{}",
            r.describe()
        );
        let out = self.path("out").join("tags.csv");
        assert!(
            !out.exists(),
            "{} was written by a failed run\n{}",
            out.display(),
            r.describe()
        );
        assert_no_tmp(self.dir.path());
        assert_no_tmp(&self.path("out"));
        r
    }

    /// Reads `content` as reads.csv must be rejected; returns the run.
    pub fn bad_reads(&self, content: impl AsRef<[u8]>) -> Run {
        self.write("reads.csv", content);
        self.localize_fails("reads.csv", Some("trajectory.tum"), "device.toml")
    }
}

pub fn simulate_into(dir: &Path, seed: u64) -> Run {
    let r = tagtwin([
        OsStr::new("simulate"),
        OsStr::new("retail-rack"),
        OsStr::new("--out"),
        dir.as_os_str(),
        OsStr::new("--seed"),
        OsStr::new(&seed.to_string()),
    ]);
    assert!(r.ok, "simulate failed\n{}", r.describe());
    r
}

/// A `simulate --config` file that turns off the physics the estimators do
/// not model (the presets draw the link constants per scan and add Fresnel
/// reflection, second-order bounces and diffuse scatter): for tests of one
/// mechanism under the physics the estimator assumes. What the unmodelled
/// physics costs is measured by `tagtwin bench` and the demo, not here.
pub fn modelled_physics(dir: &Path) -> PathBuf {
    write(
        dir,
        "modelled-physics.toml",
        "multipath_order = \"first\"\n[link_constants]\ndraw = \"nominal\"\n[reflection]\nmodel = \"constant\"\n[diffuse]\nmodel = \"off\"\n",
    )
}

/// Say that a test's shared data is absent and skip it, or fail when
/// `TAGTWIN_REQUIRE_DATA=1` (CI sets it: there the data must be present).
pub fn skip_missing_data(why: &str) {
    if std::env::var_os("TAGTWIN_REQUIRE_DATA").is_some_and(|v| v == "1") {
        panic!("{why}: TAGTWIN_REQUIRE_DATA=1 requires the shared data (set TAGTWIN_SHARED_DATA)");
    }
    println!("skipping: {why}");
}
