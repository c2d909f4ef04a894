//! `tagtwin bench`: every method on every scenario over several seeds,
//! scored against the simulator's truth, as mean ± sd over the seeds.
//!
//! A row is a (scenario, method) pair. For each seed the scenario is
//! simulated afresh (tags, orientations, the drawn link constants, the
//! trajectory's noise all change with the seed), the method is run through
//! [`tagtwin_locate::pipeline::run`] exactly as `tagtwin localize` runs it,
//! and the rows are scored with [`tagtwin_report::evaluate`]:
//! mean, p90 and max 3D error, the share of tags inside their own 95 %
//! ellipsoid, the overconfident share (error > 0.5 m with sigma < 5 cm) and
//! the wall time per tag.
//!
//! **Oracle rows.** A method run on what a user never has, the simulator's
//! true trajectory or its true reflector planes, is an oracle: it says what
//! the estimator could do, not what it does. Such rows carry `oracle` in
//! their name ([`BenchMethod::name`]) and are never judged against a target
//! ([`BenchMethod::is_oracle`]). Everything else sees only what a user's
//! files hold: the reads, the *estimated* trajectory, the device file, and
//! for the Bayesian methods either the analytic model of the device file
//! (nominal link constants, not the scan's drawn ones) or a model calibrated
//! from a simulated calibration recording of the same reader.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use tagtwin_core::{AlignOptions, align_reads};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::empirical::{CalibrationOptions, EmpiricalModel, calibrate_with_stats};
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::pipeline::{self, NoProgress, PipelineConfig};
use tagtwin_locate::{Method, ScanEvidence};

/// Which read-probability model the Bayesian methods use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelSource {
    /// The analytic link-budget model of the device file (nominal
    /// constants).
    Analytic,
    /// Calibrated from the simulated `rack-calibration` recording of the
    /// same reader (same seed, so the same drawn hardware), as Turner et
    /// al. calibrate theirs.
    Calibrated,
}

/// One method of a bench, with what it is given.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchMethod {
    /// The pipeline method.
    pub method: Method,
    /// Use RSSI (pf, grid).
    pub use_rssi: bool,
    /// The model of the Bayesian methods.
    pub model: ModelSource,
    /// Oracle: the reads placed along the simulator's true trajectory.
    pub true_poses: bool,
    /// Oracle: the scene's true reflector planes given to sar.
    pub true_reflectors: bool,
}

/// A bench error.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A method name that is not one of [`BenchMethod::parse`]'s.
    #[error(
        "unknown method '{0}': expected pf, grid, centroid, sar or auto, optionally with +rssi (pf, grid), /analytic or /calibrated (pf, grid, auto), @true-poses or +true-reflectors (sar, auto; oracle rows)"
    )]
    Method(String),
    /// A scenario name that is not a preset.
    #[error("unknown scenario '{0}': one of {1}")]
    Scenario(String, String),
    /// A scenario without truth or reads to score.
    #[error("scenario '{0}' has no tags to localize (pan-tilt scans are scored by `fuse eval`)")]
    NotLocalizable(String),
    /// The simulator refused.
    #[error("simulating {0} (seed {1}): {2}")]
    Sim(String, u64, String),
    /// Calibration failed.
    #[error("calibrating the read model for {0} (seed {1}): {2}")]
    Calibrate(String, u64, String),
    /// The knobs file.
    #[error("{0}")]
    Knobs(String),
}

impl BenchMethod {
    /// A method as the pipeline runs it for a user: estimated poses, no
    /// reflectors, the analytic model for the Bayesian methods.
    pub fn plain(method: Method) -> Self {
        BenchMethod {
            method,
            use_rssi: false,
            model: ModelSource::Analytic,
            true_poses: false,
            true_reflectors: false,
        }
    }

    /// Parse `pf`, `pf+rssi`, `pf/calibrated`, `sar@true-poses`,
    /// `sar+true-reflectors`, ... (see [`BenchError::Method`]).
    pub fn parse(s: &str) -> Result<Self, BenchError> {
        let bad = || BenchError::Method(s.to_string());
        let mut rest = s.trim();
        let mut m = BenchMethod::plain(Method::Auto);
        let take = |suffix: &str, rest: &mut &str| -> bool {
            if let Some(r) = rest.strip_suffix(suffix) {
                *rest = r;
                true
            } else {
                false
            }
        };
        // Suffixes in any order.
        loop {
            if take("@true-poses", &mut rest) {
                m.true_poses = true;
            } else if take("+true-reflectors", &mut rest) {
                m.true_reflectors = true;
            } else if take("/calibrated", &mut rest) {
                m.model = ModelSource::Calibrated;
            } else if take("/analytic", &mut rest) {
                m.model = ModelSource::Analytic;
            } else if take("+rssi", &mut rest) {
                m.use_rssi = true;
            } else {
                break;
            }
        }
        m.method = Method::ALL
            .into_iter()
            .find(|x| x.name() == rest)
            .ok_or_else(bad)?;
        let bayes = matches!(m.method, Method::Pf | Method::Grid);
        if (m.use_rssi && !bayes)
            || (m.model == ModelSource::Calibrated && !m.method.uses_model())
            || (m.true_reflectors && !matches!(m.method, Method::Sar | Method::Auto))
        {
            return Err(bad());
        }
        Ok(m)
    }

    /// Whether the row reads simulator truth beyond the reads.
    pub fn is_oracle(&self) -> bool {
        self.true_poses || self.true_reflectors
    }

    /// The row's name: the method, what it is given, and `(oracle)` when it
    /// reads the simulator's truth.
    pub fn name(&self) -> String {
        let mut n = self.method.name().to_string();
        if self.use_rssi {
            n.push_str("+rssi");
        }
        if self.method.uses_model() && self.model == ModelSource::Calibrated {
            n.push_str("/calibrated");
        }
        if self.true_reflectors {
            n.push_str("+true-reflectors");
        }
        if self.true_poses {
            n.push_str("@true-poses");
        }
        if self.is_oracle() {
            n.push_str(" (oracle)");
        }
        n
    }
}

/// Knobs of a bench (`--config knobs.toml`): the pipeline's settings a
/// user with another rig would change. Every field is optional.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Knobs {
    /// The Bayesian methods.
    #[serde(default)]
    pub bayes: BayesKnobs,
    /// The phase method.
    #[serde(default)]
    pub sar: SarKnobs,
    /// The trajectory's own uncertainty added to every sigma, m.
    pub pose_sigma_m: Option<f64>,
}

/// `[bayes]` of the knobs file.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BayesKnobs {
    /// Particles (pf).
    pub particles: Option<usize>,
    /// Power of the likelihood, (0, 1].
    pub temper: Option<f64>,
    /// Grid cell (grid), m.
    pub grid_cell_m: Option<f64>,
    /// Fixed read efficiency in (0, 1] instead of estimating it.
    pub efficiency: Option<f64>,
}

/// `[sar]` of the knobs file.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SarKnobs {
    /// Reads with phase sar needs.
    pub min_reads: Option<usize>,
    /// Coherence under which a fit is flagged (and `auto` falls back).
    pub low_coherence: Option<f64>,
    /// Half size of the reflector search box, m.
    pub reflector_search_m: Option<f64>,
}

impl Knobs {
    /// Parse a knobs file's text; `name` is used in errors, which give the
    /// line and column.
    pub fn parse(text: &str, name: &str) -> Result<Self, BenchError> {
        let k: Knobs = toml::from_str(text).map_err(|e| {
            let at = e.span().map_or_else(String::new, |sp| {
                let before = &text[..sp.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                format!(":{line}:{col}")
            });
            BenchError::Knobs(format!("{name}{at}: {}", e.message()))
        })?;
        k.check(name)?;
        Ok(k)
    }

    fn check(&self, name: &str) -> Result<(), BenchError> {
        let bad = |what: &str, v: f64, range: &str| {
            Err(BenchError::Knobs(format!(
                "{name}: {what} = {v} is outside {range}"
            )))
        };
        if let Some(p) = self.bayes.particles
            && !(1..=1_000_000).contains(&p)
        {
            return bad("bayes.particles", p as f64, "1..1000000");
        }
        for (what, v) in [
            ("bayes.temper", self.bayes.temper),
            ("bayes.efficiency", self.bayes.efficiency),
        ] {
            if let Some(v) = v
                && !(v > 0.0 && v <= 1.0)
            {
                return bad(what, v, "(0, 1]");
            }
        }
        if let Some(v) = self.bayes.grid_cell_m
            && !(v.is_finite() && v > 0.0 && v <= 5.0)
        {
            return bad("bayes.grid_cell_m", v, "(0, 5] m");
        }
        if let Some(v) = self.sar.low_coherence
            && !(0.0..=1.0).contains(&v)
        {
            return bad("sar.low_coherence", v, "[0, 1]");
        }
        if let Some(v) = self.sar.reflector_search_m
            && !(v.is_finite() && (0.01..=1.0).contains(&v))
        {
            return bad("sar.reflector_search_m", v, "0.01..1 m");
        }
        if let Some(v) = self.pose_sigma_m
            && !(v.is_finite() && (0.0..=10.0).contains(&v))
        {
            return bad("pose_sigma_m", v, "0..10 m");
        }
        if self.sar.min_reads == Some(0) {
            return bad("sar.min_reads", 0.0, "1..");
        }
        Ok(())
    }

    /// The pipeline's settings with these knobs applied.
    pub fn apply(&self, cfg: &mut PipelineConfig) {
        let b = &self.bayes;
        if let Some(v) = b.particles {
            cfg.bayes.particles = v;
        }
        if let Some(v) = b.temper {
            cfg.bayes.temper = v;
        }
        if let Some(v) = b.grid_cell_m {
            cfg.bayes.grid_cell_m = v;
            cfg.bayes.grid_fine_m = cfg.bayes.grid_fine_m.min(v);
        }
        if let Some(v) = b.efficiency {
            cfg.bayes.efficiency = pipeline::Efficiency::Fixed(v);
        }
        if let Some(v) = self.sar.min_reads {
            cfg.sar.min_reads = v;
        }
        if let Some(v) = self.sar.low_coherence {
            cfg.sar.low_coherence = v;
        }
        if let Some(v) = self.sar.reflector_search_m {
            cfg.sar.reflector_search_m = v;
        }
        if let Some(v) = self.pose_sigma_m {
            cfg.pose_sigma_m = v;
        }
    }
}

/// What to bench.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Preset names.
    pub scenarios: Vec<String>,
    /// Methods.
    pub methods: Vec<BenchMethod>,
    /// Seeds; each simulates every scenario afresh.
    pub seeds: Vec<u64>,
    /// Knobs applied to every run.
    pub knobs: Knobs,
}

/// The scores of one (scenario, method, seed) run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunScore {
    /// The seed.
    pub seed: u64,
    /// Tags in the truth.
    pub tags: usize,
    /// Tags with a position.
    pub localized: usize,
    /// Mean 3D error, m.
    pub mean_3d_m: f64,
    /// Median 3D error, m.
    pub median_3d_m: f64,
    /// 90th percentile of the 3D error, m.
    pub p90_3d_m: f64,
    /// Largest 3D error, m.
    pub max_3d_m: f64,
    /// Share of tags inside their own 95 % ellipsoid (of those with sigmas).
    pub inside_95: f64,
    /// Share of tags off by more than 0.5 m with a sigma under 5 cm.
    pub overconfident: f64,
    /// Wall time of the per-tag work (every pass), ms per tag.
    pub ms_per_tag: f64,
    /// The read efficiency the Bayesian methods used (1 when none ran).
    pub efficiency: f64,
}

/// Mean and sample standard deviation over the seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one seed).
    pub sd: f64,
}

impl MeanSd {
    /// Of these values (NaN values are skipped; NaN when none is left).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return MeanSd {
                mean: f64::NAN,
                sd: f64::NAN,
            };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        MeanSd { mean, sd }
    }
}

/// One (scenario, method) row: every seed's scores and their mean ± sd.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchRow {
    /// Preset name.
    pub scenario: String,
    /// The row's name ([`BenchMethod::name`]).
    pub name: String,
    /// The method and what it was given.
    pub method: BenchMethod,
    /// Whether the row reads simulator truth beyond the reads.
    pub oracle: bool,
    /// One score per seed.
    pub runs: Vec<RunScore>,
    /// Mean 3D error, m.
    pub mean_3d_m: MeanSd,
    /// 90th percentile, m.
    pub p90_3d_m: MeanSd,
    /// Maximum, m.
    pub max_3d_m: MeanSd,
    /// Share inside the tag's own 95 % ellipsoid.
    pub inside_95: MeanSd,
    /// Overconfident share.
    pub overconfident: MeanSd,
    /// ms per tag.
    pub ms_per_tag: MeanSd,
    /// Tags localized per seed over tags in the truth.
    pub localized_share: MeanSd,
    /// Every seed's per-tag errors (for the error CDF; not in bench.json).
    #[serde(skip)]
    pub errors: Vec<tagtwin_report::TagError>,
}

/// A whole bench (bench.json).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchReport {
    /// The seeds run.
    pub seeds: Vec<u64>,
    /// One row per (scenario, method), scenarios in the order asked.
    pub rows: Vec<BenchRow>,
}

/// The preset `scenario` with `seed`, or an error listing the presets.
pub fn scenario(scenario: &str, seed: u64) -> Result<tagtwin_sim::Scenario, BenchError> {
    tagtwin_sim::preset(scenario, seed).ok_or_else(|| {
        BenchError::Scenario(
            scenario.to_string(),
            tagtwin_sim::PRESETS
                .iter()
                .map(|p| p.name)
                .collect::<Vec<_>>()
                .join(", "),
        )
    })
}

/// Simulate `scenario` with `seed` as the bench sees it (no depth map:
/// the localizers do not read it).
pub fn simulate(scenario: &str, seed: u64) -> Result<tagtwin_sim::Dataset, BenchError> {
    let mut sc = self::scenario(scenario, seed)?;
    if !sc.pan_tilt.is_empty() {
        return Err(BenchError::NotLocalizable(scenario.to_string()));
    }
    sc.config.map.enabled = false;
    let ds = tagtwin_sim::simulate(&sc, seed, &mut |_| {})
        .map_err(|e| BenchError::Sim(scenario.to_string(), seed, e.to_string()))?;
    if ds.truth.is_empty() || ds.reads.reads.is_empty() {
        return Err(BenchError::NotLocalizable(scenario.to_string()));
    }
    Ok(ds)
}

/// The simulated `rack-calibration` recording with `seed` (the same drawn
/// reader and tags as a scan with that seed), without the depth map.
pub fn calibration_recording(seed: u64) -> Result<tagtwin_sim::Dataset, BenchError> {
    let mut sc = tagtwin_sim::preset("rack-calibration", seed).ok_or_else(|| {
        BenchError::Calibrate("rack-calibration".into(), seed, "no preset".into())
    })?;
    sc.config.map.enabled = false;
    tagtwin_sim::simulate(&sc, seed, &mut |_| {})
        .map_err(|e| BenchError::Sim("rack-calibration".into(), seed, e.to_string()))
}

/// The read model calibrated from a [`calibration_recording`] with `seed`,
/// as Turner et al. calibrate theirs (the true poses of the fixed reader,
/// the true tag positions).
pub fn calibrate(cal: &tagtwin_sim::Dataset, seed: u64) -> Result<EmpiricalModel, BenchError> {
    let (mut model, _) = calibrate_with_stats(
        &cal.reads,
        Some(&cal.trajectory_true),
        &cal.device,
        &cal.truth,
        &CalibrationOptions::default(),
    )
    .map_err(|e| BenchError::Calibrate("rack-calibration".into(), seed, e.to_string()))?;
    model.source = format!("simulated rack-calibration, seed {seed}");
    Ok(model)
}

/// The read model calibrated from the simulated `rack-calibration`
/// recording with `seed` ([`calibration_recording`], [`calibrate`]).
pub fn calibrated_model(seed: u64) -> Result<EmpiricalModel, BenchError> {
    calibrate(&calibration_recording(seed)?, seed)
}

/// Localize `ds` with `method`, the reads placed along `poses` (the
/// estimated trajectory, the true one, or another, e.g. a tracker's), as
/// `tagtwin localize` does; the pipeline's result and the wall time, s.
/// `method.true_poses` is not looked at: the caller chose the poses.
pub fn localize(
    ds: &tagtwin_sim::Dataset,
    poses: &tagtwin_core::Trajectory,
    method: &BenchMethod,
    knobs: &Knobs,
    calibrated: Option<&EmpiricalModel>,
    seed: u64,
    progress: &dyn pipeline::Progress,
) -> (pipeline::Localized, f64) {
    let align = AlignOptions::default();
    let al = align_reads(&ds.reads, Some(poses), &ds.device, &align);
    let scan = ScanEvidence::new(&ds.reads, Some(poses), &ds.device, &al).with_align_options(align);
    let mut cfg = PipelineConfig::with_method(method.method);
    cfg.bayes.use_rssi = method.use_rssi;
    cfg.bayes.seed = seed;
    if method.true_reflectors {
        cfg.sar.reflectors = ds.scene.reflectors.clone();
    }
    knobs.apply(&mut cfg);
    let analytic = AnalyticModel::from_device(&ds.device);
    let model: &dyn ReadModel = match (method.model, calibrated) {
        (ModelSource::Calibrated, Some(m)) => m,
        _ => &analytic,
    };
    let t0 = Instant::now();
    let out = pipeline::run(&scan, model, &cfg, progress);
    (out, t0.elapsed().as_secs_f64())
}

/// Run `method` on one simulated dataset; the rows (methods named as the
/// pipeline names them) and the run's score.
pub fn run_one(
    ds: &tagtwin_sim::Dataset,
    method: &BenchMethod,
    knobs: &Knobs,
    calibrated: Option<&EmpiricalModel>,
    seed: u64,
) -> (
    Vec<tagtwin_core::TagEstimate>,
    RunScore,
    Vec<tagtwin_report::TagError>,
) {
    let poses = if method.true_poses {
        &ds.trajectory_true
    } else {
        &ds.trajectory_est
    };
    let (out, wall) = localize(ds, poses, method, knobs, calibrated, seed, &NoProgress);
    let (score, errors) = score(&ds.truth, &out.rows, seed, wall, out.efficiency);
    (out.rows, score, errors)
}

/// Score rows against the truth (every method of the rows together).
pub fn score(
    truth: &[tagtwin_core::TruthTag],
    rows: &[tagtwin_core::TagEstimate],
    seed: u64,
    wall_s: f64,
    efficiency: f64,
) -> (RunScore, Vec<tagtwin_report::TagError>) {
    let ev = tagtwin_report::evaluate(truth, rows);
    let all = ev.overall();
    let e3 = all.and_then(|s| s.error_3d.as_ref());
    let nan = f64::NAN;
    let score = RunScore {
        seed,
        tags: truth.len(),
        localized: rows.iter().filter(|r| r.position.is_some()).count(),
        mean_3d_m: e3.map_or(nan, |e| e.mean_m),
        median_3d_m: e3.map_or(nan, |e| e.median_m),
        p90_3d_m: e3.map_or(nan, |e| e.p90_m),
        max_3d_m: e3.map_or(nan, |e| e.max_m),
        inside_95: all
            .and_then(|s| s.coverage.as_ref())
            .map_or(nan, |c| c.within_95_ellipsoid),
        overconfident: all.map_or(nan, |s| s.overconfident),
        ms_per_tag: 1e3 * wall_s / rows.len().max(1) as f64,
        efficiency,
    };
    (score, ev.tags)
}

/// A row from its runs.
pub fn row(
    scenario: &str,
    method: &BenchMethod,
    runs: Vec<RunScore>,
    errors: Vec<tagtwin_report::TagError>,
) -> BenchRow {
    let m = |f: &dyn Fn(&RunScore) -> f64| MeanSd::of(runs.iter().map(f));
    BenchRow {
        scenario: scenario.to_string(),
        name: method.name(),
        method: method.clone(),
        oracle: method.is_oracle(),
        mean_3d_m: m(&|r| r.mean_3d_m),
        p90_3d_m: m(&|r| r.p90_3d_m),
        max_3d_m: m(&|r| r.max_3d_m),
        inside_95: m(&|r| r.inside_95),
        overconfident: m(&|r| r.overconfident),
        ms_per_tag: m(&|r| r.ms_per_tag),
        localized_share: m(&|r| r.localized as f64 / r.tags.max(1) as f64),
        runs,
        errors,
    }
}

/// Run the whole bench; `progress(done, total, what)` after each run.
pub fn run(
    cfg: &BenchConfig,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<BenchReport, BenchError> {
    let total = cfg.scenarios.len() * cfg.seeds.len() * cfg.methods.len();
    let mut done = 0;
    let mut rows = Vec::new();
    let needs_cal = cfg
        .methods
        .iter()
        .any(|m| m.model == ModelSource::Calibrated && m.method.uses_model());
    for scenario in &cfg.scenarios {
        let mut runs: Vec<Vec<RunScore>> = vec![Vec::new(); cfg.methods.len()];
        let mut errors: Vec<Vec<tagtwin_report::TagError>> = vec![Vec::new(); cfg.methods.len()];
        for &seed in &cfg.seeds {
            let ds = simulate(scenario, seed)?;
            let cal = needs_cal.then(|| calibrated_model(seed)).transpose()?;
            for (i, m) in cfg.methods.iter().enumerate() {
                let (_, s, e) = run_one(&ds, m, &cfg.knobs, cal.as_ref(), seed);
                runs[i].push(s);
                errors[i].extend(e);
                done += 1;
                progress(done, total, &format!("{scenario} seed {seed} {}", m.name()));
            }
        }
        for ((m, r), e) in cfg.methods.iter().zip(runs).zip(errors) {
            rows.push(row(scenario, m, r, e));
        }
    }
    Ok(BenchReport {
        seeds: cfg.seeds.clone(),
        rows,
    })
}

impl BenchReport {
    /// The table: per scenario and method, mean ± sd over the seeds.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<14} {:<34} {:>15} {:>15} {:>15} {:>11} {:>11} {:>13}",
            "scenario", "method", "mean3D m", "p90 m", "max m", "in95 %", "overconf %", "ms/tag"
        );
        let pm = |v: MeanSd, k: f64, p: usize| {
            if v.mean.is_finite() {
                format!("{:.p$}±{:.p$}", v.mean * k, v.sd * k)
            } else {
                "-".to_string()
            }
        };
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<14} {:<34} {:>15} {:>15} {:>15} {:>11} {:>11} {:>13}",
                r.scenario,
                r.name,
                pm(r.mean_3d_m, 1.0, 3),
                pm(r.p90_3d_m, 1.0, 3),
                pm(r.max_3d_m, 1.0, 3),
                pm(r.inside_95, 100.0, 0),
                pm(r.overconfident, 100.0, 1),
                pm(r.ms_per_tag, 1.0, 2),
            );
        }
        let _ = write!(
            s,
            "(mean ± sd over {} seed(s); in95: share of tags inside their own 95 % ellipsoid, honest sigmas give 95; overconf: error > 0.5 m with sigma < 5 cm; ms/tag: wall time on all cores; `(oracle)` rows read the simulator's truth and are never judged against a target)",
            self.seeds.len()
        );
        s
    }

    /// Every row's per-tag errors over all seeds as one evaluation, each
    /// row a "method" named `scenario method` (for the error CDF plot).
    pub fn pooled(&self) -> tagtwin_report::Evaluation {
        let mut tags = Vec::new();
        let mut summary = Vec::new();
        for r in &self.rows {
            let label = format!("{} {}", r.scenario, r.name);
            let e3: Vec<f64> = r.errors.iter().map(|t| t.error_3d_m).collect();
            let e2: Vec<f64> = r.errors.iter().map(|t| t.error_2d_m).collect();
            let m: Vec<f64> = r.errors.iter().filter_map(|t| t.mahalanobis).collect();
            summary.push(tagtwin_report::MethodSummary {
                method: label.clone(),
                n_compared: r.errors.len(),
                n_unlocalized: 0,
                error_3d: tagtwin_report::ErrorStats::of(&e3),
                error_2d: tagtwin_report::ErrorStats::of(&e2),
                coverage: tagtwin_report::SigmaCoverage::of(&m),
                overconfident: r.overconfident.mean,
            });
            tags.extend(r.errors.iter().cloned().map(|mut t| {
                t.method = label.clone();
                t
            }));
        }
        let all: Vec<f64> = tags.iter().map(|t| t.error_3d_m).collect();
        summary.push(tagtwin_report::MethodSummary {
            method: tagtwin_report::ALL_METHODS.to_string(),
            n_compared: tags.len(),
            n_unlocalized: 0,
            error_3d: tagtwin_report::ErrorStats::of(&all),
            error_2d: None,
            coverage: None,
            overconfident: 0.0,
        });
        tagtwin_report::Evaluation {
            tags,
            missing: Vec::new(),
            unlocalized: Vec::new(),
            extra: Vec::new(),
            duplicates: Vec::new(),
            summary,
            scopes: Vec::new(),
        }
    }

    /// The row of `scenario` and row name `name`.
    pub fn row(&self, scenario: &str, name: &str) -> Option<&BenchRow> {
        self.rows
            .iter()
            .find(|r| r.scenario == scenario && r.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_parse_and_say_oracle() {
        let m = BenchMethod::parse("sar@true-poses").unwrap();
        assert!(m.is_oracle() && m.name() == "sar@true-poses (oracle)");
        let m = BenchMethod::parse("sar+true-reflectors@true-poses").unwrap();
        assert_eq!(m.name(), "sar+true-reflectors@true-poses (oracle)");
        let m = BenchMethod::parse("pf+rssi/calibrated").unwrap();
        assert!(!m.is_oracle() && m.use_rssi && m.model == ModelSource::Calibrated);
        assert_eq!(m.name(), "pf+rssi/calibrated");
        for bad in [
            "sar+rssi",
            "centroid/calibrated",
            "pf+true-reflectors",
            "hologram",
            "",
        ] {
            assert!(BenchMethod::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn mean_sd_is_the_sample_sd_and_skips_nan() {
        let v = MeanSd::of([1.0, 2.0, 3.0, f64::NAN]);
        assert!((v.mean - 2.0).abs() < 1e-12 && (v.sd - 1.0).abs() < 1e-12);
        assert_eq!(MeanSd::of([4.0]).sd, 0.0);
        assert!(MeanSd::of([]).mean.is_nan());
    }

    #[test]
    fn knobs_errors_give_line_and_column() {
        let e = Knobs::parse("[bayes]\nparticles = 10\nbogus = 1\n", "k.toml").unwrap_err();
        assert!(e.to_string().starts_with("k.toml:3:1:"), "{e}");
        let e = Knobs::parse("[bayes]\ntemper = 2.0\n", "k.toml").unwrap_err();
        assert!(e.to_string().contains("bayes.temper = 2"), "{e}");
        let k = Knobs::parse("pose_sigma_m = 0.02\n[sar]\nmin_reads = 12\n", "k.toml").unwrap();
        let mut cfg = PipelineConfig::default();
        k.apply(&mut cfg);
        assert_eq!((cfg.pose_sigma_m, cfg.sar.min_reads), (0.02, 12));
    }
}
