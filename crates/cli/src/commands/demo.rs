//! `tagtwin demo`: the whole pipeline on the built-in retail-rack scene,
//! plus the phase localizer (`sar`) on retail-rack and shelf-markers against
//! the targets of issue 4.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use tagtwin_core::{AlignOptions, align_reads};

use super::Loaded;
use super::localize::{BayesArgs, Efficiency, TagPattern, localize};
use tagtwin_locate::Method;
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::empirical::{CalibrationOptions, calibrate_with_stats};
use tagtwin_locate::model::ReadModel;

/// Seeds of the demo's bench section.
const DEMO_BENCH_SEEDS: u64 = 2;

/// Flags of `demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "tagtwin-demo")]
    pub out: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Particles of the particle filter.
    #[arg(long, default_value_t = 256)]
    pub particles: usize,
    /// Also render shelf-markers' camera frames (10 Hz, about 35 s on 2
    /// cores) and track the handheld from the markers detected in them, for
    /// the "tracked" sar row, instead of from the simulated detections.
    #[arg(long)]
    pub frames: bool,
}

/// Render shelf-markers' frames into `data/frames`, detect and pose the
/// markers in them and track the handheld (`track --frames`), printing the
/// smoothed trajectory's ATE against issue 5's 1 cm.
fn track_rendered_frames(
    sc: &tagtwin_sim::Scenario,
    ds: &tagtwin_sim::Dataset,
    camera: &tagtwin_core::Camera,
    seed: u64,
    data: &std::path::Path,
) -> Result<tagtwin_core::Trajectory> {
    let t0 = Instant::now();
    let renderer = tagtwin_sim::ImageRenderer::new(sc, &sc.config.frames, seed)?;
    let dir = data.join(super::simulate::FRAMES_DIR);
    let n = super::simulate::write_frames(ds, &renderer, &dir)?;
    let t_render = t0.elapsed().as_secs_f64();
    let dict = super::frames_detect::dictionary(None, camera, std::path::Path::new("camera.toml"))?;
    let detected = super::frames_detect::detect_frames(
        &dir,
        camera,
        &dict,
        &ds.markers,
        &tagtwin_markers::DetectConfig::default(),
    )?;
    let map = tagtwin_track::MarkerMap::new(&ds.markers)?;
    let tr = tagtwin_track::track(
        &detected.observations,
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
    let markers: usize = detected.reports.iter().map(|r| r.detected).sum();
    outln!(
        "tracked shelf-markers from {n} rendered frames ({markers} markers detected; render {t_render:.1} s, detect + track {:.1} s): smoothed ATE RMSE {:.4} m, target <= 0.01 m: {}",
        t0.elapsed().as_secs_f64() - t_render,
        rmse,
        if rmse <= 0.01 { "PASS" } else { "MISS" }
    );
    Ok(tr.trajectory)
}

/// Run `demo`.
pub fn run(a: Args) -> Result<()> {
    super::prepare_out_dir(&a.out)?;
    let data = a.out.join("data");
    super::prepare_out_dir(&data)?;
    let t0 = Instant::now();
    let sc = super::simulate::scenario("retail-rack", a.seed)?;
    let ds = super::simulate::run_scenario(&sc, a.seed)?;
    super::simulate::write_dataset(&ds, &sc, a.seed, &data)?;
    outln!(
        "simulated retail-rack (seed {}): {} tags, {} reads, {:.0} s walk ({:.2} s) -> {}",
        a.seed,
        ds.stats.tags,
        ds.stats.reads,
        ds.stats.duration_s,
        t0.elapsed().as_secs_f64(),
        data.display()
    );
    let truth = ds.truth.clone();
    let rack_true_poses = ds.trajectory_true.clone();
    // Localize on the *estimated* trajectory, as a user would.
    let alignment = align_reads(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        &AlignOptions::default(),
    );
    let loaded = Loaded {
        log: ds.reads,
        trajectory: Some(ds.trajectory_est),
        device: ds.device,
        alignment,
        align: AlignOptions::default(),
    };
    // The observation model, calibrated as the paper does: the same reader
    // fixed, a tag in every 10 cm cell, 20 rounds each.
    let tc = Instant::now();
    let cal_sc = super::simulate::scenario("rack-calibration", a.seed)?;
    let cal = super::simulate::run_scenario(&cal_sc, a.seed)?;
    let (mut model, _) = calibrate_with_stats(
        &cal.reads,
        Some(&cal.trajectory_true),
        &cal.device,
        &cal.truth,
        &CalibrationOptions::default(),
    )?;
    model.source = format!("simulated rack-calibration, seed {}", a.seed);
    tagtwin_io::write_atomic(&a.out.join("model.json"), |w| {
        w.write_all(model.to_json_string().as_bytes())
    })?;
    outln!(
        "calibrated the read model from rack-calibration ({} tags, {} reads) in {:.2} s -> {}",
        cal.truth.len(),
        cal.reads.reads.len(),
        tc.elapsed().as_secs_f64(),
        a.out.join("model.json").display()
    );
    // The phase scene (issue 4): a handheld with optical markers in front of
    // shelves, phase modulo pi, 4 ETSI channels.
    let ts = Instant::now();
    let shelf_data = a.out.join("data-shelf-markers");
    super::prepare_out_dir(&shelf_data)?;
    let shelf_sc = super::simulate::scenario("shelf-markers", a.seed)?;
    let shelf_ds = super::simulate::run_scenario(&shelf_sc, a.seed)?;
    super::simulate::write_dataset(&shelf_ds, &shelf_sc, a.seed, &shelf_data)?;
    outln!(
        "simulated shelf-markers (seed {}): {} tags, {} reads, {:.0} s sweep ({:.2} s) -> {}",
        a.seed,
        shelf_ds.stats.tags,
        shelf_ds.stats.reads,
        shelf_ds.stats.duration_s,
        ts.elapsed().as_secs_f64(),
        shelf_data.display()
    );
    let shelf_truth = shelf_ds.truth.clone();
    let shelf_true_poses = shelf_ds.trajectory_true.clone();
    // The scene's planes, as `localize --reflectors scene.json` reads them.
    let shelf_reflectors = shelf_ds.scene.reflectors.clone();
    // The handheld's trajectory from its (simulated) marker detections, as
    // `tagtwin track` computes it.
    let shelf_tracked = match &shelf_ds.camera {
        Some(camera) if a.frames => Some(track_rendered_frames(
            &shelf_sc,
            &shelf_ds,
            camera,
            a.seed,
            &shelf_data,
        )?),
        Some(camera) if !shelf_ds.observations.is_empty() => {
            let map = tagtwin_track::MarkerMap::new(&shelf_ds.markers)?;
            let tr = tagtwin_track::track(
                &shelf_ds.observations,
                &map,
                &camera.device_from_camera,
                &tagtwin_track::TrackConfig::default(),
            )?;
            Some(tr.trajectory)
        }
        _ => None,
    };
    let shelf = Loaded {
        alignment: align_reads(
            &shelf_ds.reads,
            Some(&shelf_ds.trajectory_est),
            &shelf_ds.device,
            &AlignOptions::default(),
        ),
        log: shelf_ds.reads,
        trajectory: Some(shelf_ds.trajectory_est),
        device: shelf_ds.device,
        align: AlignOptions::default(),
    };
    let analytic = AnalyticModel::from_device(&loaded.device);
    let mut bayes = BayesArgs {
        model: None,
        region: None,
        reflectors: None,
        reflector_list: Vec::new(),
        tag_pattern: TagPattern::Dipole,
        reflector_search_m: 0.2,
        use_rssi: false,
        particles: a.particles,
        seed: a.seed,
        grid_cell_m: 0.2,
        grid_fine_m: 0.1,
        round_s: None,
        fallback_round_s: 0.1,
        efficiency: Efficiency::Auto,
        temper: 0.02,
        phase_offsets: "estimate".into(),
        phase_offset_source: Default::default(),
        auto_fallback: super::localize::FallbackArg::Centroid,
    };
    let runs = [
        (Method::Pf, false, true),
        (Method::Grid, false, true),
        (Method::Pf, true, true),
        (Method::Grid, true, true),
        (Method::Pf, false, false),
        (Method::Centroid, false, false),
    ];
    let mut rows_all = Vec::new();
    let mut timing = Vec::new();
    for (m, rssi, calibrated) in runs {
        bayes.use_rssi = rssi;
        let used: &dyn ReadModel = if calibrated { &model } else { &analytic };
        let run = localize(&loaded, m, &bayes, used, 0.0);
        let (mut rows, secs, eta) = (run.rows, run.timings.tags_s, run.efficiency);
        if !calibrated && m != Method::Centroid {
            for r in &mut rows {
                r.method.push_str("/analytic");
            }
        }
        let name = rows
            .first()
            .map_or_else(|| format!("{m:?}"), |r| r.method.clone());
        tagtwin_io::write_tags_file(
            a.out
                .join(format!("tags_{}.csv", name.replace(['+', '/'], "_"))),
            &rows,
        )?;
        timing.push((name, secs / rows.len().max(1) as f64, eta));
        rows_all.extend(rows);
    }
    // Phase: sar on both scenes, on the estimated trajectory (as a user
    // would) and on the true one (the estimator's own floor). The
    // retail-rack rows on the estimated trajectory join tags.csv, eval.json
    // and the error CDF; shelf-markers (another scene, another truth) gets
    // files of its own.
    bayes.use_rssi = false;
    let (rack_sar, rack_secs) = sar(&loaded, &bayes, &analytic);
    tagtwin_io::write_tags_file(a.out.join("tags_sar.csv"), &rack_sar)?;
    let rack_true = with_poses(&loaded, rack_true_poses);
    let (rack_sar_true, rack_true_secs) = sar(&rack_true, &bayes, &analytic);
    let (shelf_sar, shelf_secs) = sar(&shelf, &bayes, &analytic);
    tagtwin_io::write_tags_file(a.out.join("tags_sar_shelf-markers.csv"), &shelf_sar)?;
    let shelf_true = with_poses(&shelf, shelf_true_poses);
    let (shelf_sar_true, shelf_true_secs) = sar(&shelf_true, &bayes, &analytic);
    // The same with the shelf's reflectors modelled (`--reflectors`).
    let mut with_reflectors = bayes.clone();
    with_reflectors.reflector_list = shelf_reflectors;
    let (shelf_refl, shelf_refl_secs) = sar(&shelf, &with_reflectors, &analytic);
    tagtwin_io::write_tags_file(
        a.out.join("tags_sar_shelf-markers_reflectors.csv"),
        &shelf_refl,
    )?;
    let (shelf_refl_true, shelf_refl_true_secs) = sar(&shelf_true, &with_reflectors, &analytic);
    let tracked = match shelf_tracked {
        Some(t) => {
            let l = with_poses(&shelf, t);
            let (rows, secs) = sar(&l, &bayes, &analytic);
            let (rrows, rsecs) = sar(&l, &with_reflectors, &analytic);
            Some((rows, secs, rrows, rsecs))
        }
        None => None,
    };
    let shelf_ev = tagtwin_report::evaluate(&shelf_truth, &shelf_sar);
    tagtwin_io::write_json_file(a.out.join("eval_shelf-markers.json"), &shelf_ev)?;
    let mut plots = Vec::new();
    if !shelf_ev.tags.is_empty() {
        plots.extend(tagtwin_report::plot_error_cdf(
            &shelf_ev,
            &a.out.join("error_cdf_shelf-markers.png"),
        )?);
    }
    let mut phase_runs = vec![
        PhaseRun::new(
            "retail-rack",
            "estimated",
            false,
            &rack_sar,
            rack_secs,
            &truth,
            0.03,
        ),
        PhaseRun::new(
            "retail-rack",
            "true",
            true,
            &rack_sar_true,
            rack_true_secs,
            &truth,
            0.03,
        ),
        PhaseRun::new(
            "shelf-markers",
            "estimated",
            false,
            &shelf_sar,
            shelf_secs,
            &shelf_truth,
            0.10,
        ),
        PhaseRun::new(
            "shelf-markers",
            "true",
            true,
            &shelf_sar_true,
            shelf_true_secs,
            &shelf_truth,
            0.10,
        ),
        PhaseRun::new(
            "shelf-markers",
            "est+refl",
            true,
            &shelf_refl,
            shelf_refl_secs,
            &shelf_truth,
            0.10,
        ),
        PhaseRun::new(
            "shelf-markers",
            "true+refl",
            true,
            &shelf_refl_true,
            shelf_refl_true_secs,
            &shelf_truth,
            0.10,
        ),
    ];
    if let Some((rows, secs, rrows, rsecs)) = &tracked {
        phase_runs.push(PhaseRun::new(
            "shelf-markers",
            "tracked",
            false,
            rows,
            *secs,
            &shelf_truth,
            0.10,
        ));
        phase_runs.push(PhaseRun::new(
            "shelf-markers",
            "trk+refl",
            true,
            rrows,
            *rsecs,
            &shelf_truth,
            0.10,
        ));
    }
    // The digital twin of the rack, with the sar estimates (the most
    // accurate here) placed in the simulated depth-camera map.
    tagtwin_io::write_tags_file(data.join("tags.csv"), &rack_sar)?;
    let twin_dir = a.out.join("twin");
    let tw = Instant::now();
    let twin = super::twin::make(&super::twin::Args::for_dataset(&data, &twin_dir))?;
    super::twin::write_twin(&twin, &twin_dir)?;
    let twin_secs = tw.elapsed().as_secs_f64();
    // Shelf-level inventory against the truth: the shelf each tag is on.
    let on_shelf: std::collections::HashMap<String, &str> = ds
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

    tagtwin_io::write_tags_file(a.out.join("tags.csv"), &rows_all)?;
    let ev = tagtwin_report::evaluate(&truth, &rows_all);
    tagtwin_io::write_json_file(a.out.join("eval.json"), &ev)?;
    let mut main_plots = tagtwin_report::plot_error_cdf(&ev, &a.out.join("error_cdf.png"))?;
    main_plots.append(&mut plots);
    let plots = main_plots;

    outln!("");
    outln!(
        "model: {}",
        tagtwin_locate::model::ReadModel::describe(&model)
    );
    outln!(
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
    for (name, per_tag, eta) in &timing {
        if let Some(s) = ev.method(name) {
            let (e3, e2) = (s.error_3d.as_ref(), s.error_2d.as_ref());
            let cov = s.coverage.as_ref().map_or(f64::NAN, |c| 100.0 * c.within_2);
            outln!(
                "{:<13} {:>5} {:>8.3}m {:>8.3}m {:>8.3}m {:>8.3}m {:>8.3}m {:>6.0}% {:>6.2} {:>10.3}",
                name,
                s.n_compared,
                e3.map_or(f64::NAN, |e| e.mean_m),
                e3.map_or(f64::NAN, |e| e.median_m),
                e3.map_or(f64::NAN, |e| e.p90_m),
                e3.map_or(f64::NAN, |e| e.max_m),
                e2.map_or(f64::NAN, |e| e.mean_m),
                cov,
                eta,
                per_tag * 1e3
            );
        }
    }
    outln!(
        "(in2sig: share of tags within 2 sigma, a Gaussian gives 74%; eta: read efficiency vs the model; ms/tag: wall time on all cores, both passes)"
    );
    let t = |n: &str| timing.iter().find(|x| x.0 == n).map(|x| x.1);
    if let (Some(pf), Some(grid)) = (t("pf"), t("grid")) {
        outln!("");
        outln!(
            "Turner et al. Table I: pf {:.3} ms/tag vs grid {:.3} ms/tag: pf is {:.1}x faster (paper: 0.954 s vs 2.49 s, 2.6x)",
            pf * 1e3,
            grid * 1e3,
            grid / pf
        );
    }
    print_phase(
        &phase_runs,
        if a.frames {
            "the markers it detects in the rendered camera frames"
        } else {
            "the simulated marker detections"
        },
    );
    outln!("");
    outln!(
        "outputs in {}: tags.csv (every method, sar included), eval.json, tags_sar_shelf-markers.csv, eval_shelf-markers.json, {}",
        a.out.display(),
        plots
            .iter()
            .filter_map(|p| p.file_name())
            .map(|f| f.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join(", ")
    );
    outln!("");
    outln!("digital twin of retail-rack (sar estimates, {twin_secs:.2} s):");
    super::print_block(&super::twin::summary(&twin, &twin_dir));
    outln!(
        "inventory: {filed} of {} tags filed on their true shelf (zones: the rack's 5 shelf levels)",
        twin.inventory.len()
    );
    // Over seeds and scenes, as `tagtwin bench` measures: what a user gets
    // (estimated poses, the device file's nominal model), mean ± sd.
    let tb = Instant::now();
    let bench_cfg = tagtwin_lab::bench::BenchConfig {
        scenarios: vec!["retail-rack".into(), "shelf-markers".into()],
        methods: ["centroid", "sar", "auto", "sar@true-poses"]
            .iter()
            .map(|m| tagtwin_lab::bench::BenchMethod::parse(m))
            .collect::<Result<_, _>>()?,
        seeds: (a.seed..a.seed + DEMO_BENCH_SEEDS).collect(),
        knobs: tagtwin_lab::bench::Knobs::default(),
    };
    let bench = tagtwin_lab::bench::run(&bench_cfg, &mut |_, _, _| {})?;
    let bench_dir = a.out.join("bench");
    super::prepare_out_dir(&bench_dir)?;
    tagtwin_io::write_json_file(bench_dir.join("bench.json"), &bench)?;
    tagtwin_report::plot_error_cdf(&bench.pooled(), &bench_dir.join("error_cdf.png"))?;
    outln!("");
    outln!(
        "bench (`tagtwin bench`, {} seeds from {}, {:.1} s): every method as a user runs it, mean ± sd over the seeds:",
        DEMO_BENCH_SEEDS,
        a.seed,
        tb.elapsed().as_secs_f64()
    );
    super::print_block(&bench.table());
    // RF Vision (Deyle et al.): the paper's 18 trials and a randomized set,
    // with and without the RSSI image, and bearings; the Fig. 6 montage.
    let eval_args = super::fuse::EvalArgs {
        scenes: 20,
        bearing_scenes: 10,
        train_scenes: 20,
        seed: 1000,
        margin: 0.02,
        montage: None,
        json: false,
    };
    let (rf, montage) = super::fuse::evaluate(&eval_args)?;
    let rf_dir = a.out.join("rf-vision");
    super::prepare_out_dir(&rf_dir)?;
    if let Some(m) = &montage {
        tagtwin_io::write_rgb_png_file(rf_dir.join("montage.png"), m)?;
    }
    tagtwin_io::write_json_file(rf_dir.join("eval.json"), &rf)?;
    outln!("");
    outln!(
        "RF vision (pan-tilt-scene, Deyle et al.): the requested object in 3D, and the bearing to it:"
    );
    super::print_block(&rf.table());
    outln!(
        "(montage of the first paper trial, as the paper's Fig. 6: {}; the full evaluation, 210 randomized trials: `tagtwin fuse eval`)",
        rf_dir.join("montage.png").display()
    );
    outln!("total {:.2} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// `sar` on a loaded scan: the rows and the wall time of the per-tag work.
fn sar(l: &Loaded, b: &BayesArgs, model: &dyn ReadModel) -> (Vec<tagtwin_core::TagEstimate>, f64) {
    let run = localize(l, Method::Sar, b, model, 0.0);
    (run.rows, run.timings.tags_s)
}

/// The same log and device with the reads placed along other poses.
fn with_poses(l: &Loaded, poses: tagtwin_core::Trajectory) -> Loaded {
    Loaded {
        alignment: align_reads(&l.log, Some(&poses), &l.device, &AlignOptions::default()),
        log: l.log.clone(),
        trajectory: Some(poses),
        device: l.device.clone(),
        align: l.align,
    }
}

/// One row of the demo's phase section: a scene on one set of poses.
struct PhaseRun {
    /// Scenario name.
    scene: &'static str,
    /// Which poses placed the reads: "estimated" (the simulator's noisy
    /// trajectory), "true", or "tracked" (from the marker detections by
    /// the tracker).
    poses: &'static str,
    /// Whether the row reads the simulator's truth (its true trajectory or
    /// its true reflector planes): shown, never judged.
    oracle: bool,
    /// Rows (tags in the log).
    rows: usize,
    /// Rows with a position.
    localized: usize,
    /// Rows with a note.
    noted: usize,
    /// Mean and median 3D error, m.
    mean_m: Option<f64>,
    median_m: Option<f64>,
    /// Wall time of the per-tag work, s.
    secs: f64,
    /// Issue 4's target for the mean 3D error, m.
    target_m: f64,
}

impl PhaseRun {
    fn new(
        scene: &'static str,
        poses: &'static str,
        oracle: bool,
        rows: &[tagtwin_core::TagEstimate],
        secs: f64,
        truth: &[tagtwin_core::TruthTag],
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
}

/// The phase section: sar per scene and poses, against issue 4's targets.
fn print_phase(runs: &[PhaseRun], tracked_from: &str) {
    outln!("");
    outln!("phase (sar) against the targets of issue 4:");
    outln!(
        "{:<13} {:<18} {:>5} {:>9} {:>9} {:>9} {:>10}  {}",
        "scene",
        "poses",
        "tags",
        "localized",
        "mean3D",
        "median3D",
        "ms/tag",
        "target (mean3D)"
    );
    for run in runs {
        // Oracle rows read the simulator's truth (its true trajectory or
        // its true reflector planes): they show what sar could do, and are
        // never judged against the target.
        let verdict = match run.mean_m {
            _ if run.oracle => "not judged (oracle)",
            Some(m) if m <= run.target_m => "PASS",
            _ => "MISS",
        };
        let m = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}m"));
        outln!(
            "{:<13} {:<18} {:>5} {:>9} {:>9} {:>9} {:>10.3}  <= {:.2} m: {verdict}",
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
        outln!(
            "(tags with a note, see the note column of the tags_sar files: {})",
            noted.join(", ")
        );
    }
    outln!(
        "(retail-rack: 2 pi phase, FCC hopping, two loops around the rack, estimated poses 1 cm white + 0.4 cm/sqrt(s) drift; shelf-markers: phase modulo pi, 4 ETSI channels, one-sided sweep, shelf multipath, tracked = the trajectory `tagtwin track` gets from {tracked_from}, +refl = with the shelf's boards, back panel, floor and wall modelled (`localize --reflectors scene.json`); (oracle) rows read the simulator's truth, its true trajectory or its true planes, and are not judged; paper: 0.38 m; ms/tag: wall time on all cores)"
    );
}
