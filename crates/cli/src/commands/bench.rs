//! `tagtwin bench`: scenarios x methods x seeds through the lab's bench.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use tagtwin_lab::bench::{self, BenchConfig, BenchMethod, Knobs};

use crate::progress;

/// Flags of `bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario presets, comma-separated (`tagtwin simulate --list`).
    #[arg(long, value_delimiter = ',', default_value = "retail-rack")]
    pub scenario: Vec<String>,
    /// Methods, comma-separated: pf, grid, centroid, sar, auto; `+rssi`
    /// (pf, grid), `/calibrated` (pf, grid, auto: the model calibrated
    /// from the simulated rack-calibration of the same reader; default the
    /// analytic model of the device file); oracle rows: `@true-poses` (the
    /// simulator's true trajectory), `+true-reflectors` (the scene's
    /// planes, sar and auto).
    #[arg(long, value_delimiter = ',', default_value = "centroid,pf,sar,auto")]
    pub method: Vec<String>,
    /// Seeds per scenario (seeds first-seed .. first-seed + N - 1).
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Knobs applied to every run (TOML: `pose_sigma_m`, `[bayes]
    /// particles, temper, grid_cell_m, efficiency`, `[sar] min_reads,
    /// low_coherence, reflector_search_m`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder: bench.json, bench.txt (the table), error_cdf.png/svg.
    #[arg(long, default_value = "tagtwin-bench")]
    pub out: PathBuf,
}

/// Run `bench`.
pub fn run(a: Args) -> Result<()> {
    if a.seeds == 0 || a.seeds > 1000 {
        bail!("--seeds must be within 1..1000, got {}", a.seeds);
    }
    let methods = a
        .method
        .iter()
        .map(|m| BenchMethod::parse(m))
        .collect::<Result<Vec<_>, _>>()?;
    for s in &a.scenario {
        if tagtwin_sim::preset(s, a.first_seed).is_none() {
            bail!(
                "unknown scenario '{s}'. Fix: one of {}",
                tagtwin_sim::PRESETS
                    .iter()
                    .map(|p| p.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let knobs = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("{}: cannot read the knobs file", p.display()))?;
            Knobs::parse(&text, &p.display().to_string())?
        }
        None => Knobs::default(),
    };
    super::prepare_out_dir(&a.out)?;
    let cfg = BenchConfig {
        scenarios: a.scenario.clone(),
        methods,
        seeds: (a.first_seed..a.first_seed.saturating_add(a.seeds)).collect(),
        knobs,
    };
    let total = cfg.scenarios.len() * cfg.seeds.len() * cfg.methods.len();
    let pb = progress::bar(total as u64, "bench");
    let t0 = Instant::now();
    let report = bench::run(&cfg, &mut |done, _, what| {
        pb.set_position(done as u64);
        pb.set_message(what.to_string());
    })?;
    pb.finish_and_clear();
    let table = report.table();
    tagtwin_io::write_json_file(a.out.join("bench.json"), &report)?;
    tagtwin_io::write_atomic(&a.out.join("bench.txt"), |w| {
        w.write_all(table.as_bytes())?;
        w.write_all(b"\n")
    })?;
    let plots = tagtwin_report::plot_error_cdf(&report.pooled(), &a.out.join("error_cdf.png"))?;
    outln!("{table}");
    outln!(
        "{} runs in {:.1} s; wrote {}, {} and {}",
        total,
        t0.elapsed().as_secs_f64(),
        a.out.join("bench.json").display(),
        a.out.join("bench.txt").display(),
        plots
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
