//! `tagtwin demo`: the whole pipeline on the built-in retail-rack scene.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use tagtwin_core::{AlignOptions, align_reads};

use super::Loaded;
use super::localize::{BayesArgs, Efficiency, Method, localize};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::empirical::{CalibrationOptions, calibrate_with_stats};
use tagtwin_locate::model::ReadModel;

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
    let analytic = AnalyticModel::from_device(&loaded.device);
    let mut bayes = BayesArgs {
        model: None,
        region: None,
        use_rssi: false,
        particles: a.particles,
        seed: a.seed,
        grid_cell_m: 0.2,
        grid_fine_m: 0.1,
        round_s: None,
        fallback_round_s: 0.1,
        efficiency: Efficiency::Auto,
        temper: 0.02,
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
        let (mut rows, secs, _setup, eta) = localize(&loaded, m, &bayes, used)?;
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
    tagtwin_io::write_tags_file(a.out.join("tags.csv"), &rows_all)?;
    let ev = tagtwin_report::evaluate(&truth, &rows_all);
    tagtwin_io::write_json_file(a.out.join("eval.json"), &ev)?;
    let plots = tagtwin_report::plot_error_cdf(&ev, &a.out.join("error_cdf.png"))?;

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
    outln!("");
    outln!(
        "outputs in {}: tags.csv, eval.json, {}",
        a.out.display(),
        plots
            .iter()
            .filter_map(|p| p.file_name())
            .map(|f| f.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join(", ")
    );
    outln!("total {:.2} s", t0.elapsed().as_secs_f64());
    Ok(())
}
