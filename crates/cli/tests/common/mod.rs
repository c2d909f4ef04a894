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
