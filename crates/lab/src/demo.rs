//! `tagtwin demo`: the whole pipeline on the built-in retail-rack scene,
//! the phase localizer (`sar`) on retail-rack and shelf-markers against the
//! targets of issue 4, the digital twin of the rack, a [`crate::bench`]
//! over two seeds and the RF Vision evaluation ([`crate::rf_vision`]).
//!
//! Every localization goes through [`crate::bench::localize`], as `tagtwin
//! localize` and `tagtwin bench` run it; the rows are scored with
//! [`tagtwin_report::evaluate`]. [`run`] writes everything into the output
//! folder (datasets, tags, model.json, evaluations, plots, the twin, the
//! bench, the RF Vision montage) through tagtwin-io and tagtwin-report, and
//! hands each finished section of the report to the caller as text.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tagtwin_core::{TagEstimate, Trajectory, TruthTag};
use tagtwin_locate::Method;
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::pipeline::Progress;
use tagtwin_report::Evaluation;
use tagtwin_sim::{Dataset, Scenario};
use tagtwin_twin::{Twin, TwinInput, TwinOptions};

use crate::bench::{self, BenchError, BenchMethod, BenchReport, Knobs, ModelSource};
use crate::dataset::{self, DatasetError};
use crate::rf_vision::{self, EvalReport, Montage, RfVisionError, RfVisionEval};

/// Seeds of the demo's bench section.
pub const BENCH_SEEDS: u64 = 2;

/// What the demo runs.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoConfig {
    /// Output folder.
    pub out: PathBuf,
    /// Seed of every simulation and of the particle filter.
    pub seed: u64,
    /// Particles of the particle filter.
    pub particles: usize,
    /// Render shelf-markers' camera frames and track the handheld from the
    /// markers detected in them, instead of from the simulated detections.
    pub frames: bool,
}

/// Why the demo stopped.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Simulating, calibrating or benching.
    #[error(transparent)]
    Bench(#[from] BenchError),
    /// The simulator refused a scene.
    #[error(transparent)]
    Sim(#[from] tagtwin_sim::SimError),
    /// Writing a dataset or its frames.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] tagtwin_io::IoError),
    /// The camera frames cannot be rendered.
    #[error(transparent)]
    Image(#[from] tagtwin_sim::ImageError),
    /// The marker dictionary.
    #[error(transparent)]
    Marker(#[from] tagtwin_markers::MarkerError),
    /// No rendered frame could be used.
    #[error(transparent)]
    Frames(#[from] tagtwin_markers::FramesError),
    /// The tracker found no trajectory.
    #[error(transparent)]
    Track(#[from] tagtwin_track::TrackError),
    /// The tracked trajectory cannot be compared with the truth.
    #[error(transparent)]
    TrajEval(#[from] tagtwin_report::TrajEvalError),
    /// A plot.
    #[error(transparent)]
    Plot(#[from] tagtwin_report::PlotError),
    /// The digital twin.
    #[error("{0}. Fix: see `tagtwin twin --help`")]
    Twin(#[from] tagtwin_twin::TwinError),
    /// The RF Vision evaluation.
    #[error(transparent)]
    RfVision(#[from] RfVisionError),
}

/// One row of the rack table: a method, its time and read efficiency.
#[derive(Clone, Debug, PartialEq)]
pub struct RackRun {
    /// The method column of its rows (`pf/analytic` for pf on the analytic
    /// model).
    pub name: String,
    /// Wall time of the per-tag work per tag, s.
    pub per_tag_s: f64,
    /// The read efficiency the Bayesian methods used.
    pub efficiency: f64,
}

/// One row of the phase section: sar on a scene along one set of poses.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseRun {
    /// Scenario name.
    pub scene: &'static str,
    /// Which poses placed the reads: "estimated" (the simulator's noisy
    /// trajectory), "true", "tracked" (from the marker detections by the
    /// tracker), with "+refl" when the reflectors were modelled.
    pub poses: &'static str,
    /// Whether the row reads the simulator's truth (its true trajectory or
    /// its true reflector planes): shown, never judged.
    pub oracle: bool,
    /// Rows (tags in the log).
    pub rows: usize,
    /// Rows with a position.
    pub localized: usize,
    /// Rows with a note.
    pub noted: usize,
    /// Mean 3D error, m.
    pub mean_m: Option<f64>,
    /// Median 3D error, m.
    pub median_m: Option<f64>,
    /// Wall time of the per-tag work, s.
    pub secs: f64,
    /// Issue 4's target for the mean 3D error, m.
    pub target_m: f64,
}

/// Whether a phase row meets its target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Mean 3D error within the target.
    Pass,
    /// Not within it (or nothing localized).
    Miss,
    /// An oracle row: never judged.
    NotJudged,
}

impl PhaseRun {
    /// Score `rows` (sar's) against `truth`.
    pub fn new(
        scene: &'static str,
        poses: &'static str,
        oracle: bool,
        rows: &[TagEstimate],
        secs: f64,
        truth: &[TruthTag],
        target_m: f64,
    ) -> Self {
        let ev = tagtwin_report::evaluate(truth, rows);
        let e3 = ev.method("sar").and_then(|s| s.error_3d.as_ref());
        PhaseRun {
            scene,
            poses,
            oracle,
            rows: rows.len(),
            localized: rows.iter().filter(|r| r.position.is_some()).count(),
            noted: rows.iter().filter(|r| !r.flags.is_empty()).count(),
            mean_m: e3.map(|e| e.mean_m),
            median_m: e3.map(|e| e.median_m),
            secs,
            target_m,
        }
    }

    /// Against the target; oracle rows are never judged.
    pub fn verdict(&self) -> Verdict {
        match self.mean_m {
            _ if self.oracle => Verdict::NotJudged,
            Some(m) if m <= self.target_m => Verdict::Pass,
            _ => Verdict::Miss,
        }
    }
}

/// What the demo found (everything it printed, as values).
#[derive(Debug)]
pub struct DemoReport {
    /// The rack's methods, in table order.
    pub rack: Vec<RackRun>,
    /// The rack's rows of every method (sar's on estimated poses included)
    /// against the truth (eval.json).
    pub rack_eval: Evaluation,
    /// The phase section.
    pub phase: Vec<PhaseRun>,
    /// Rack tags the twin filed on their true shelf, of the inventory's.
    pub filed_on_true_shelf: (usize, usize),
    /// The bench section.
    pub bench: BenchReport,
    /// The RF Vision section.
    pub rf_vision: EvalReport,
}

/// Run the demo into `cfg.out` (created). `say` gets every finished
/// section of the report as text (no trailing newline), in order.
pub fn run(
    cfg: &DemoConfig,
    progress: &dyn Progress,
    say: &mut dyn FnMut(&str),
) -> Result<DemoReport, DemoError> {
    let out = cfg.out.as_path();
    let data = out.join("data");
    tagtwin_io::create_dir_all(out)?;
    tagtwin_io::create_dir_all(&data)?;
    let knobs = Knobs {
        bayes: bench::BayesKnobs {
            particles: Some(cfg.particles),
            ..bench::BayesKnobs::default()
        },
        ..Knobs::default()
    };
    let t0 = Instant::now();
    let (rack_sc, rack) = simulate("retail-rack", cfg.seed, progress)?;
    dataset::write(&rack, &rack_sc, cfg.seed, &data, None)?;
    say(&format!(
        "simulated retail-rack (seed {}): {} tags, {} reads, {:.0} s walk ({:.2} s) -> {}",
        cfg.seed,
        rack.stats.tags,
        rack.stats.reads,
        rack.stats.duration_s,
        t0.elapsed().as_secs_f64(),
        data.display()
    ));
    // The observation model, calibrated as the paper does: the same reader
    // fixed, a tag in every 10 cm cell, 20 rounds each.
    let tc = Instant::now();
    let cal = bench::calibration_recording(cfg.seed)?;
    let model = bench::calibrate(&cal, cfg.seed)?;
    tagtwin_io::write_atomic(&out.join("model.json"), |w| {
        w.write_all(model.to_json_string().as_bytes())
    })?;
    say(&format!(
        "calibrated the read model from rack-calibration ({} tags, {} reads) in {:.2} s -> {}",
        cal.truth.len(),
        cal.reads.reads.len(),
        tc.elapsed().as_secs_f64(),
        out.join("model.json").display()
    ));
    // The phase scene (issue 4): a handheld with optical markers in front of
    // shelves, phase modulo pi, 4 ETSI channels.
    let ts = Instant::now();
    let shelf_data = out.join("data-shelf-markers");
    tagtwin_io::create_dir_all(&shelf_data)?;
    let (shelf_sc, shelf) = simulate("shelf-markers", cfg.seed, progress)?;
    dataset::write(&shelf, &shelf_sc, cfg.seed, &shelf_data, None)?;
    say(&format!(
        "simulated shelf-markers (seed {}): {} tags, {} reads, {:.0} s sweep ({:.2} s) -> {}",
        cfg.seed,
        shelf.stats.tags,
        shelf.stats.reads,
        shelf.stats.duration_s,
        ts.elapsed().as_secs_f64(),
        shelf_data.display()
    ));
    // The handheld's trajectory from its marker detections, as `tagtwin
    // track` computes it.
    let shelf_tracked = match &shelf.camera {
        Some(camera) if cfg.frames => Some(track_rendered_frames(
            &shelf_sc,
            &shelf,
            camera,
            cfg.seed,
            &shelf_data,
            progress,
            say,
        )?),
        Some(camera) if !shelf.observations.is_empty() => {
            let map = tagtwin_track::MarkerMap::new(&shelf.markers)?;
            let tr = tagtwin_track::track(
                &shelf.observations,
                &map,
                &camera.device_from_camera,
                &tagtwin_track::TrackConfig::default(),
            )?;
            Some(tr.trajectory)
        }
        _ => None,
    };

    // Every method on the rack, on the *estimated* trajectory, as a user
    // would.
    let runs = [
        (Method::Pf, false, ModelSource::Calibrated),
        (Method::Grid, false, ModelSource::Calibrated),
        (Method::Pf, true, ModelSource::Calibrated),
        (Method::Grid, true, ModelSource::Calibrated),
        (Method::Pf, false, ModelSource::Analytic),
        (Method::Centroid, false, ModelSource::Analytic),
    ];
    let mut rows_all = Vec::new();
    let mut timing = Vec::new();
    for (m, use_rssi, source) in runs {
        let method = BenchMethod {
            use_rssi,
            model: source,
            ..BenchMethod::plain(m)
        };
        let (run, _) = bench::localize(
            &rack,
            &rack.trajectory_est,
            &method,
            &knobs,
            Some(&model),
            cfg.seed,
            progress,
        );
        let mut rows = run.rows;
        if source == ModelSource::Analytic && m != Method::Centroid {
            for r in &mut rows {
                r.method.push_str("/analytic");
            }
        }
        let name = rows
            .first()
            .map_or_else(|| format!("{m:?}"), |r| r.method.clone());
        tagtwin_io::write_tags_file(
            out.join(format!("tags_{}.csv", name.replace(['+', '/'], "_"))),
            &rows,
        )?;
        timing.push(RackRun {
            name,
            per_tag_s: run.timings.tags_s / rows.len().max(1) as f64,
            efficiency: run.efficiency,
        });
        rows_all.extend(rows);
    }

    // Phase: sar on both scenes, on the estimated trajectory (as a user
    // would) and on the true one (the estimator's own floor), and on
    // shelf-markers with its planes modelled (`--reflectors`). The
    // retail-rack rows on the estimated trajectory join tags.csv, eval.json
    // and the error CDF; shelf-markers (another scene, another truth) gets
    // files of its own.
    let sar = |ds: &Dataset, poses: &Trajectory, reflectors: bool| {
        let method = BenchMethod {
            true_reflectors: reflectors,
            ..BenchMethod::plain(Method::Sar)
        };
        let (run, _) = bench::localize(ds, poses, &method, &knobs, None, cfg.seed, progress);
        (run.rows, run.timings.tags_s)
    };
    let (rack_sar, rack_secs) = sar(&rack, &rack.trajectory_est, false);
    tagtwin_io::write_tags_file(out.join("tags_sar.csv"), &rack_sar)?;
    let (rack_sar_true, rack_true_secs) = sar(&rack, &rack.trajectory_true, false);
    let (shelf_sar, shelf_secs) = sar(&shelf, &shelf.trajectory_est, false);
    tagtwin_io::write_tags_file(out.join("tags_sar_shelf-markers.csv"), &shelf_sar)?;
    let (shelf_sar_true, shelf_true_secs) = sar(&shelf, &shelf.trajectory_true, false);
    let (shelf_refl, shelf_refl_secs) = sar(&shelf, &shelf.trajectory_est, true);
    tagtwin_io::write_tags_file(
        out.join("tags_sar_shelf-markers_reflectors.csv"),
        &shelf_refl,
    )?;
    let (shelf_refl_true, shelf_refl_true_secs) = sar(&shelf, &shelf.trajectory_true, true);
    let tracked = shelf_tracked.map(|t| (sar(&shelf, &t, false), sar(&shelf, &t, true)));
    let shelf_ev = tagtwin_report::evaluate(&shelf.truth, &shelf_sar);
    tagtwin_io::write_json_file(out.join("eval_shelf-markers.json"), &shelf_ev)?;
    let mut shelf_plots = Vec::new();
    if !shelf_ev.tags.is_empty() {
        shelf_plots.extend(tagtwin_report::plot_error_cdf(
            &shelf_ev,
            &out.join("error_cdf_shelf-markers.png"),
        )?);
    }
    let (rack_truth, shelf_truth) = (&rack.truth, &shelf.truth);
    let mut phase = vec![
        PhaseRun::new(
            "retail-rack",
            "estimated",
            false,
            &rack_sar,
            rack_secs,
            rack_truth,
            0.03,
        ),
        PhaseRun::new(
            "retail-rack",
            "true",
            true,
            &rack_sar_true,
            rack_true_secs,
            rack_truth,
            0.03,
        ),
        PhaseRun::new(
            "shelf-markers",
            "estimated",
            false,
            &shelf_sar,
            shelf_secs,
            shelf_truth,
            0.10,
        ),
        PhaseRun::new(
            "shelf-markers",
            "true",
            true,
            &shelf_sar_true,
            shelf_true_secs,
            shelf_truth,
            0.10,
        ),
        PhaseRun::new(
            "shelf-markers",
            "est+refl",
            true,
            &shelf_refl,
            shelf_refl_secs,
            shelf_truth,
            0.10,
        ),
        PhaseRun::new(
            "shelf-markers",
            "true+refl",
            true,
            &shelf_refl_true,
            shelf_refl_true_secs,
            shelf_truth,
            0.10,
        ),
    ];
    if let Some(((rows, secs), (rrows, rsecs))) = &tracked {
        phase.push(PhaseRun::new(
            "shelf-markers",
            "tracked",
            false,
            rows,
            *secs,
            shelf_truth,
            0.10,
        ));
        phase.push(PhaseRun::new(
            "shelf-markers",
            "trk+refl",
            true,
            rrows,
            *rsecs,
            shelf_truth,
            0.10,
        ));
    }

    // The digital twin of the rack, with the sar estimates (the most
    // accurate here) placed in the simulated depth-camera map, built from
    // the dataset folder as `tagtwin twin --dataset` builds it.
    tagtwin_io::write_tags_file(data.join("tags.csv"), &rack_sar)?;
    let twin_dir = out.join("twin");
    let tw = Instant::now();
    let twin = twin_of_dataset(&data)?;
    tagtwin_io::write_twin(&twin_dir, &twin.glb(), &twin.html(), &twin.inventory)?;
    let twin_secs = tw.elapsed().as_secs_f64();
    // Shelf-level inventory against the truth: the shelf each tag is on.
    let on_shelf: HashMap<String, &str> = rack
        .scene
        .tags
        .iter()
        .map(|t| (t.epc.clone(), t.fixture.as_str()))
        .collect();
    let filed = twin
        .inventory
        .iter()
        .filter(|i| i.zone.as_deref() == on_shelf.get(&i.epc.to_string()).copied())
        .count();
    rows_all.extend(rack_sar);

    tagtwin_io::write_tags_file(out.join("tags.csv"), &rows_all)?;
    let ev = tagtwin_report::evaluate(rack_truth, &rows_all);
    tagtwin_io::write_json_file(out.join("eval.json"), &ev)?;
    let mut plots = tagtwin_report::plot_error_cdf(&ev, &out.join("error_cdf.png"))?;
    plots.append(&mut shelf_plots);

    say(&format!(
        "\nmodel: {}\n{}",
        model.describe(),
        rack_table(&timing, &ev)
    ));
    say(&phase_table(
        &phase,
        if cfg.frames {
            "the markers it detects in the rendered camera frames"
        } else {
            "the simulated marker detections"
        },
    ));
    say(&format!(
        "\noutputs in {}: tags.csv (every method, sar included), eval.json, tags_sar_shelf-markers.csv, eval_shelf-markers.json, {}",
        out.display(),
        plots
            .iter()
            .filter_map(|p| p.file_name())
            .map(|f| f.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    say(&format!(
        "\ndigital twin of retail-rack (sar estimates, {twin_secs:.2} s):\n{}\ninventory: {filed} of {} tags filed on their true shelf (zones: the rack's 5 shelf levels)",
        twin.summary(&twin_dir),
        twin.inventory.len()
    ));

    // Over seeds and scenes, as `tagtwin bench` measures: what a user gets
    // (estimated poses, the device file's nominal model), mean ± sd.
    let tb = Instant::now();
    let bench_cfg = bench::BenchConfig {
        scenarios: vec!["retail-rack".into(), "shelf-markers".into()],
        methods: ["centroid", "sar", "auto", "sar@true-poses"]
            .iter()
            .map(|m| BenchMethod::parse(m))
            .collect::<Result<_, _>>()?,
        seeds: (cfg.seed..cfg.seed + BENCH_SEEDS).collect(),
        knobs: Knobs::default(),
    };
    let bench = bench::run(&bench_cfg, &mut |_, _, _| {})?;
    let bench_dir = out.join("bench");
    tagtwin_io::create_dir_all(&bench_dir)?;
    tagtwin_io::write_json_file(bench_dir.join("bench.json"), &bench)?;
    tagtwin_report::plot_error_cdf(&bench.pooled(), &bench_dir.join("error_cdf.png"))?;
    say(&format!(
        "\nbench (`tagtwin bench`, {} seeds from {}, {:.1} s): every method as a user runs it, mean ± sd over the seeds:\n{}",
        BENCH_SEEDS,
        cfg.seed,
        tb.elapsed().as_secs_f64(),
        bench.table()
    ));

    // RF Vision (Deyle et al.): the paper's 18 trials and a randomized set,
    // with and without the RSSI image, and bearings; the Fig. 6 montage.
    let rf_cfg = RfVisionEval {
        scenes: 20,
        bearing_scenes: 10,
        train_scenes: 20,
        seed: 1000,
        margin_m: 0.02,
        montage: Montage::Render,
    };
    let (rf, montage) = rf_vision::evaluate(&rf_cfg, progress)?;
    let rf_dir = out.join("rf-vision");
    tagtwin_io::create_dir_all(&rf_dir)?;
    if let Some(m) = &montage {
        tagtwin_io::write_rgb_png_file(rf_dir.join("montage.png"), m)?;
    }
    tagtwin_io::write_json_file(rf_dir.join("eval.json"), &rf)?;
    say(&format!(
        "\nRF vision (pan-tilt-scene, Deyle et al.): the requested object in 3D, and the bearing to it:\n{}\n(montage of the first paper trial, as the paper's Fig. 6: {}; the full evaluation, 210 randomized trials: `tagtwin fuse eval`)",
        rf.table(),
        rf_dir.join("montage.png").display()
    ));
    say(&format!("total {:.2} s", t0.elapsed().as_secs_f64()));
    Ok(DemoReport {
        rack: timing,
        rack_eval: ev,
        phase,
        filed_on_true_shelf: (filed, twin.inventory.len()),
        bench,
        rf_vision: rf,
    })
}

/// A preset simulated whole (with its depth map, for the twin), the
/// simulator's progress as the stage "simulating" in thousandths.
fn simulate(
    name: &str,
    seed: u64,
    progress: &dyn Progress,
) -> Result<(Scenario, Dataset), DemoError> {
    let sc = bench::scenario(name, seed)?;
    progress.start("simulating", 1000);
    let mut done = 0;
    let ds = tagtwin_sim::simulate(&sc, seed, &mut |f| {
        let now = (f * 1000.0) as usize;
        while done < now.min(1000) {
            progress.inc();
            done += 1;
        }
    });
    progress.finish();
    Ok((sc, ds?))
}

/// The twin of a dataset folder with the defaults of `tagtwin twin
/// --dataset DIR` (titled by the folder's name).
fn twin_of_dataset(dir: &Path) -> Result<Twin, DemoError> {
    let files = tagtwin_io::read_twin_sources(&tagtwin_io::TwinSources::in_dataset(dir))?;
    let title = dir
        .file_name()
        .map_or_else(|| "tagtwin".into(), |n| n.to_string_lossy().into_owned());
    let input = TwinInput {
        title: &title,
        cloud: files.cloud.as_ref(),
        tags: &files.tags,
        trajectory: files.trajectory.as_ref(),
        truth: &files.truth,
        zones: &files.zones,
    };
    Ok(Twin::build(&input, &TwinOptions::default())?)
}

/// Render shelf-markers' frames into `data/frames`, detect and pose the
/// markers in them and track the handheld (`track --frames`), saying the
/// smoothed trajectory's ATE against issue 5's 1 cm.
fn track_rendered_frames(
    sc: &Scenario,
    ds: &Dataset,
    camera: &tagtwin_core::Camera,
    seed: u64,
    data: &Path,
    progress: &dyn Progress,
    say: &mut dyn FnMut(&str),
) -> Result<Trajectory, DemoError> {
    let t0 = Instant::now();
    let renderer = tagtwin_sim::ImageRenderer::new(sc, &sc.config.frames, seed)?;
    let dir = data.join(dataset::FRAMES_DIR);
    let n = dataset::write_frames(ds, &renderer, &dir, progress)?;
    let t_render = t0.elapsed().as_secs_f64();
    let dict = tagtwin_markers::Dictionary::named(
        camera
            .dictionary
            .as_deref()
            .unwrap_or(tagtwin_sim::camera_images::DEFAULT_DICTIONARY),
    )?;
    let frames = tagtwin_io::read_frames_dir(&dir)?;
    progress.start("frames", frames.len());
    let detected = tagtwin_markers::detect_frames(
        &dir,
        &frames,
        |p: &Path| tagtwin_io::read_gray_image_file(p).map_err(|e| e.to_string()),
        camera,
        &dict,
        &ds.markers,
        &tagtwin_markers::DetectConfig::default(),
        &|| progress.inc(),
    );
    progress.finish();
    let detected = detected?;
    let map = tagtwin_track::MarkerMap::new(&ds.markers)?;
    let tr = tagtwin_track::track_with_covariances(
        &detected.observations,
        &detected.frame_position_covariance_m2,
        &map,
        &camera.device_from_camera,
        &tagtwin_track::TrackConfig::default(),
    )?;
    let cfg = tagtwin_report::TrajEvalConfig {
        align: tagtwin_report::AlignMode::None,
        rpe: None,
        ..tagtwin_report::TrajEvalConfig::default()
    };
    let ev = tagtwin_report::evaluate_trajectories(&ds.trajectory_true, &tr.trajectory, &cfg)?;
    let rmse = ev.ape_translation_m.rmse;
    say(&format!(
        "tracked shelf-markers from {n} rendered frames ({} markers detected; render {t_render:.1} s, detect + track {:.1} s): smoothed ATE RMSE {:.4} m, target <= 0.01 m: {}",
        detected.markers_detected(),
        t0.elapsed().as_secs_f64() - t_render,
        rmse,
        if rmse <= 0.01 { "PASS" } else { "MISS" }
    ));
    Ok(tr.trajectory)
}

/// The rack table: per method the errors of `ev`, the share within two
/// sigma, the read efficiency and the time per tag; then Turner et al.'s
/// Table I comparison of pf and grid.
pub fn rack_table(runs: &[RackRun], ev: &Evaluation) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "{:<13} {:>5} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>6} {:>10}",
        "method",
        "tags",
        "mean3D",
        "median3D",
        "p90_3D",
        "max3D",
        "mean2D",
        "in2sig",
        "eta",
        "ms/tag"
    );
    for run in runs {
        if let Some(m) = ev.method(&run.name) {
            let (e3, e2) = (m.error_3d.as_ref(), m.error_2d.as_ref());
            let cov = m.coverage.as_ref().map_or(f64::NAN, |c| 100.0 * c.within_2);
            let _ = write!(
                s,
                "\n{:<13} {:>5} {:>8.3}m {:>8.3}m {:>8.3}m {:>8.3}m {:>8.3}m {:>6.0}% {:>6.2} {:>10.3}",
                run.name,
                m.n_compared,
                e3.map_or(f64::NAN, |e| e.mean_m),
                e3.map_or(f64::NAN, |e| e.median_m),
                e3.map_or(f64::NAN, |e| e.p90_m),
                e3.map_or(f64::NAN, |e| e.max_m),
                e2.map_or(f64::NAN, |e| e.mean_m),
                cov,
                run.efficiency,
                run.per_tag_s * 1e3
            );
        }
    }
    s.push_str(
        "\n(in2sig: share of tags within 2 sigma, a Gaussian gives 74%; eta: read efficiency vs the model; ms/tag: wall time on all cores, both passes)",
    );
    let t = |n: &str| runs.iter().find(|r| r.name == n).map(|r| r.per_tag_s);
    if let (Some(pf), Some(grid)) = (t("pf"), t("grid")) {
        let _ = write!(
            s,
            "\n\nTurner et al. Table I: pf {:.3} ms/tag vs grid {:.3} ms/tag: pf is {:.1}x faster (paper: 0.954 s vs 2.49 s, 2.6x)",
            pf * 1e3,
            grid * 1e3,
            grid / pf
        );
    }
    s
}

/// The phase section (starting with an empty line): sar per scene and
/// poses against issue 4's targets; `tracked_from` says where the tracked
/// trajectory came from.
pub fn phase_table(runs: &[PhaseRun], tracked_from: &str) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "\nphase (sar) against the targets of issue 4:\n{:<13} {:<18} {:>5} {:>9} {:>9} {:>9} {:>10}  {}",
        "scene", "poses", "tags", "localized", "mean3D", "median3D", "ms/tag", "target (mean3D)"
    );
    for run in runs {
        let verdict = match run.verdict() {
            Verdict::Pass => "PASS",
            Verdict::Miss => "MISS",
            Verdict::NotJudged => "not judged (oracle)",
        };
        let m = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}m"));
        let _ = write!(
            s,
            "\n{:<13} {:<18} {:>5} {:>9} {:>9} {:>9} {:>10.3}  <= {:.2} m: {verdict}",
            run.scene,
            if run.oracle {
                format!("{} (oracle)", run.poses)
            } else {
                run.poses.to_string()
            },
            run.rows,
            run.localized,
            m(run.mean_m),
            m(run.median_m),
            1e3 * run.secs / run.rows.max(1) as f64,
            run.target_m
        );
    }
    let noted: Vec<String> = runs
        .iter()
        .filter(|r| r.noted > 0)
        .map(|r| format!("{} ({} poses) {}", r.scene, r.poses, r.noted))
        .collect();
    if !noted.is_empty() {
        let _ = write!(
            s,
            "\n(tags with a note, see the note column of the tags_sar files: {})",
            noted.join(", ")
        );
    }
    let _ = write!(
        s,
        "\n(retail-rack: 2 pi phase, FCC hopping, two loops around the rack, estimated poses 1 cm white + 0.4 cm/sqrt(s) drift; shelf-markers: phase modulo pi, 4 ETSI channels, one-sided sweep, shelf multipath, tracked = the trajectory `tagtwin track` gets from {tracked_from}, +refl = with the shelf's boards, back panel, floor and wall modelled (`localize --reflectors scene.json`); (oracle) rows read the simulator's truth, its true trajectory or its true planes, and are not judged; paper: 0.38 m; ms/tag: wall time on all cores)"
    );
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn run(oracle: bool, mean_m: Option<f64>) -> PhaseRun {
        PhaseRun {
            scene: "shelf-markers",
            poses: "estimated",
            oracle,
            rows: 4,
            localized: 3,
            noted: 1,
            mean_m,
            median_m: mean_m,
            secs: 0.002,
            target_m: 0.10,
        }
    }

    #[test]
    fn oracle_rows_are_never_judged_and_misses_include_nothing_localized() {
        assert_eq!(run(false, Some(0.05)).verdict(), Verdict::Pass);
        assert_eq!(run(false, Some(0.10)).verdict(), Verdict::Pass);
        assert_eq!(run(false, Some(0.11)).verdict(), Verdict::Miss);
        assert_eq!(run(false, None).verdict(), Verdict::Miss);
        assert_eq!(run(true, Some(0.01)).verdict(), Verdict::NotJudged);
        let t = phase_table(&[run(true, Some(0.01)), run(false, None)], "x");
        let lines: Vec<&str> = t.lines().collect();
        let words = |l: &str| l.split_whitespace().collect::<Vec<_>>().join(" ");
        assert_eq!(lines[0], "");
        assert_eq!(
            words(lines[3]),
            "shelf-markers estimated (oracle) 4 3 0.010m 0.010m 0.500 <= 0.10 m: not judged (oracle)",
            "{t}"
        );
        assert_eq!(
            words(lines[4]),
            "shelf-markers estimated 4 3 - - 0.500 <= 0.10 m: MISS",
            "{t}"
        );
        assert!(
            lines[5]
                .contains("shelf-markers (estimated poses) 1, shelf-markers (estimated poses) 1"),
            "{t}"
        );
    }

    #[test]
    fn the_rack_table_has_a_row_per_method_evaluated_and_the_speed_ratio() {
        let epc = |i: u32| -> tagtwin_core::Epc { format!("3034{i:04x}").parse().unwrap() };
        let truth: Vec<TruthTag> = (0..3)
            .map(|i| TruthTag::new(epc(i), nalgebra::Vector3::new(f64::from(i), 0.0, 0.0)))
            .collect();
        let rows: Vec<TagEstimate> = ["pf", "grid"]
            .iter()
            .flat_map(|m| {
                (0..3).map(move |i| TagEstimate {
                    epc: epc(i),
                    position: Some(nalgebra::Vector3::new(f64::from(i), 0.1, 0.0)),
                    sigma: Some(nalgebra::Vector3::repeat(0.1)),
                    n_reads: 5,
                    method: (*m).to_string(),
                    flags: Vec::new(),
                })
            })
            .collect();
        let ev = tagtwin_report::evaluate(&truth, &rows);
        let runs = [
            RackRun {
                name: "pf".into(),
                per_tag_s: 0.001,
                efficiency: 0.5,
            },
            RackRun {
                name: "grid".into(),
                per_tag_s: 0.004,
                efficiency: 0.25,
            },
            RackRun {
                name: "centroid".into(),
                per_tag_s: 0.0,
                efficiency: 1.0,
            },
        ];
        let t = rack_table(&runs, &ev);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 6, "{t}");
        let words = |l: &str| l.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(
            words(lines[1]).starts_with("pf 3 0.100m 0.100m 0.100m 0.100m 0.100m"),
            "{t}"
        );
        assert!(words(lines[2]).ends_with(" 0.25 4.000"), "{t}");
        assert_eq!(
            lines[5],
            "Turner et al. Table I: pf 1.000 ms/tag vs grid 4.000 ms/tag: pf is 4.0x faster (paper: 0.954 s vs 2.49 s, 2.6x)"
        );
    }
}
