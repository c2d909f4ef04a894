//! `tagtwin calibrate`: learn the empirical read-probability model from a
//! calibration recording (a fixed reader, one tag at a time in every cell)
//! and write model.json, optionally with heatmap slices.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use tagtwin_locate::empirical::{
    CalibrationOptions, CalibrationStats, EmpiricalModel, PowerLevelModel, calibrate_with_stats,
};
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::rounds::RoundSource;
use tagtwin_report::{Extent, HeatmapLabels, plot_heatmap};

/// Flags of `calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Calibration reader log (reads.csv).
    #[arg(long)]
    pub reads: PathBuf,
    /// Device trajectory (TUM); not needed when reads carry antenna_x/y/z.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Device file (device.toml).
    #[arg(long)]
    pub device: PathBuf,
    /// Truth: the calibration tags' positions and presence windows
    /// (truth.csv with present_from/present_to).
    #[arg(long)]
    pub truth: PathBuf,
    /// Output model (model.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Grid cell edge, metres.
    #[arg(long, default_value_t = 0.1)]
    pub cell_m: f64,
    /// Use time bins of this width (s) as rounds, even when the log has a
    /// round column.
    #[arg(long)]
    pub round_s: Option<f64>,
    /// Time-bin width (s) for logs without a round column.
    #[arg(long, default_value_t = 0.1)]
    pub fallback_round_s: f64,
    /// Weight of the parametric prior per cell, in pseudo-trials.
    #[arg(long, default_value_t = 4.0)]
    pub prior_strength: f64,
    /// Standard deviation of the cell-pooling kernel, in cells (0 = none).
    #[arg(long, default_value_t = 1.0)]
    pub smoothing_cells: f64,
    /// A pose gap longer than this (s) leaves the rounds inside it unplaced.
    #[arg(long, default_value_t = 1.0)]
    pub max_gap_s: f64,
    /// Write slices of the model as PNG + SVG: the y–z plane (x = 0) to
    /// this file, the x–z plane (y = 0) beside it with `_xz`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

fn positive(name: &str, v: f64, unit: &str) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("--{name} must be a positive number of {unit}, got {v}");
    }
    Ok(())
}

impl Args {
    fn options(&self) -> Result<CalibrationOptions> {
        positive("cell-m", self.cell_m, "metres")?;
        positive("prior-strength", self.prior_strength, "pseudo-trials")?;
        positive("fallback-round-s", self.fallback_round_s, "seconds")?;
        positive("max-gap-s", self.max_gap_s, "seconds")?;
        if let Some(w) = self.round_s {
            positive("round-s", w, "seconds")?;
        }
        if !(self.smoothing_cells.is_finite() && self.smoothing_cells >= 0.0) {
            bail!(
                "--smoothing-cells must be 0 or more cells, got {}",
                self.smoothing_cells
            );
        }
        if self.smoothing_cells > 10.0 {
            bail!(
                "--smoothing-cells {} would pool over {} cells each way; use at most 10",
                self.smoothing_cells,
                (2.0 * self.smoothing_cells).ceil()
            );
        }
        let opts = CalibrationOptions {
            cell_m: self.cell_m,
            prior_strength: self.prior_strength,
            smoothing_sigma_cells: self.smoothing_cells,
            round_source: match self.round_s {
                Some(w) => RoundSource::TimeBins(w),
                None => RoundSource::Column {
                    fallback_round_s: self.fallback_round_s,
                },
            },
            max_gap_s: self.max_gap_s,
        };
        opts.validate().map_err(anyhow::Error::msg)?;
        Ok(opts)
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// `model.png` -> `model_<suffix>.png`.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(|| "model".into(), |s| s.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map_or_else(|| "png".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}{suffix}.{ext}"))
}

/// Run `calibrate`.
pub fn run(a: Args) -> Result<()> {
    let opts = a.options()?;
    let inputs = [
        ("--reads", Some(a.reads.as_path())),
        ("--trajectory", a.trajectory.as_deref()),
        ("--device", Some(a.device.as_path())),
        ("--truth", Some(a.truth.as_path())),
    ];
    super::refuse_out_over_inputs(&a.out, &inputs)?;
    if let Some(p) = &a.plot {
        super::refuse_out_over_inputs(p, &inputs)?;
    }
    super::prepare_out_file(&a.out)?;
    if let Some(p) = &a.plot {
        super::prepare_out_file(p)?;
    }
    let t0 = Instant::now();
    let log = tagtwin_io::read_reads_file(&a.reads)?;
    let trajectory = a
        .trajectory
        .as_deref()
        .map(tagtwin_io::read_tum_file)
        .transpose()?;
    let device = tagtwin_io::read_device_file(&a.device)?;
    let truth = tagtwin_io::read_truth_file(&a.truth)?;
    let t_load = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let (mut model, stats) =
        calibrate_with_stats(&log, trajectory.as_ref(), &device, &truth, &opts)
            .with_context(|| format!("calibrating from {}", a.reads.display()))?;
    let t_fit = t1.elapsed().as_secs_f64();
    model.source = format!(
        "{}, {}{}",
        file_name(&a.reads),
        file_name(&a.truth),
        a.trajectory
            .as_deref()
            .map(|p| format!(", {}", file_name(p)))
            .unwrap_or_default()
    );
    let json = model.to_json_string();
    // What we write must load back.
    EmpiricalModel::from_json(json.as_bytes(), &a.out.display().to_string())
        .map_err(anyhow::Error::msg)
        .context("the model failed its own validation (a bug)")?;
    tagtwin_io::write_atomic(&a.out, |w| {
        w.write_all(json.as_bytes())?;
        w.write_all(b"\n")
    })?;

    print_summary(&model, &stats, &log, t_load, t_fit);
    outln!("wrote {}", a.out.display());
    if let Some(p) = &a.plot {
        for f in plot_model(&model, p)? {
            outln!("wrote {}", f.display());
        }
    }
    Ok(())
}

fn print_summary(
    model: &EmpiricalModel,
    stats: &CalibrationStats,
    log: &tagtwin_core::ReadLog,
    t_load: f64,
    t_fit: f64,
) {
    outln!(
        "calibrated from {} reads, {} rounds ({} placed{}), {} truth tags ({} with trials, {} never read) in {:.2} s (+ {:.2} s loading)",
        log.reads.len(),
        stats.rounds,
        stats.rounds_placed,
        if stats.from_time_bins {
            ", from time bins"
        } else {
            ""
        },
        stats.truth_tags,
        stats.truth_tags_with_trials,
        stats.truth_tags_not_in_log,
        t_fit,
        t_load
    );
    if stats.bridged_static_gaps > 0 {
        outln!(
            "  bridged {} pose gap(s) longer than --max-gap-s where the device stood still (their ends agree within {} m and {} deg)",
            stats.bridged_static_gaps,
            tagtwin_core::AlignOptions::default().static_position_m,
            tagtwin_core::AlignOptions::default().static_rotation_deg
        );
    }
    if stats.synthesized_trials > 0 {
        outln!(
            "  {} non-read trials added for presence windows before the first / after the last read of the log",
            stats.synthesized_trials
        );
    }
    for l in &model.levels {
        let cells = l.n.len();
        outln!(
            "level {:.1} dBm: {} trials, {} reads ({:.1} %), {} of {} cells with data ({} x {} x {} of {:.0} cm from ({:.2}, {:.2}, {:.2}) m in A)",
            l.tx_power_dbm,
            l.trials,
            l.reads,
            100.0 * l.reads as f64 / l.trials.max(1) as f64,
            l.cells_with_data(),
            cells,
            l.dims[0],
            l.dims[1],
            l.dims[2],
            model.cell_m * 100.0,
            l.origin[0],
            l.origin[1],
            l.origin[2]
        );
        let b = l.logistic;
        outln!(
            "  backbone p = σ({:.3} {:+.3} ln d {:+.3} cos θ {:+.3} cos² θ {:+.3} d)",
            b[0],
            b[1],
            b[2],
            b[3],
            b[4]
        );
        let dist = |p: f64| {
            model
                .boresight_distance_at(l.tx_power_dbm, p)
                .map_or_else(|| "never".to_string(), |d| format!("{d:.2} m"))
        };
        let at = |z: f64| model.p_read(&Point3::new(0.0, 0.0, z), l.tx_power_dbm);
        outln!(
            "  boresight: p = 0.5 out to {}, p = 0.1 out to {}; p(0.5 m) = {:.2}, p(1 m) = {:.2}, p(2 m) = {:.2}, p(0.5 m behind) = {:.2}",
            dist(0.5),
            dist(0.1),
            at(0.5),
            at(1.0),
            at(2.0),
            at(-0.5)
        );
        outln!(
            "  max range (p >= 1e-3): {:.2} m",
            model.max_range_m(l.tx_power_dbm)
        );
        match l.rssi_fit {
            Some(c) => outln!(
                "  RSSI = {:.1} {:+.2} ln d {:+.2} cos θ {:+.2} cos² θ dBm, sd {:.2} dB",
                c[0],
                c[1],
                c[2],
                c[3],
                l.rssi_sd
            ),
            None => outln!("  no RSSI model (fewer than 8 reads with RSSI)"),
        }
    }
    if stats.from_time_bins {
        outln!(
            "warning: the log has no round column (or --round-s forced time bins), so rounds are time bins; a bin that does not match the reader's real round length over- or under-counts non-reads. Check the reader's round period and pass it as --round-s, or export the round column"
        );
    }
    let partial = stats
        .median_read_span_fraction
        .is_some_and(|f| f < 0.5 && stats.truth_tags > 1);
    if stats.truth_tags_with_window == 0 && partial {
        outln!(
            "warning: the truth has no presence windows, but the tags were each read over only {:.1} % of the log (median), as if placed one after another; every round of the whole log then counts as a non-read for every tag, and the model is far too pessimistic. Check the truth file: add present_from/present_to (read clock, s) for each calibration tag",
            100.0 * stats.median_read_span_fraction.unwrap_or(0.0)
        );
    }
    if stats.reads_outside_windows > 0 {
        let share = stats.reads_outside_windows as f64 / log.reads.len().max(1) as f64;
        outln!(
            "{}{} reads of truth tags fell in rounds outside their presence window (not counted){}",
            if share > 0.01 { "warning: " } else { "  " },
            stats.reads_outside_windows,
            if share > 0.01 {
                "; check that present_from/present_to use the read clock"
            } else {
                " — rounds without reads near window edges"
            }
        );
    }
}

/// Sample the model on the cell-centre lattice of the plane through the
/// antenna origin and write the two heatmaps.
fn plot_model(model: &EmpiricalModel, path: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let several = model.levels.len() > 1;
    for l in &model.levels {
        let tag = if several {
            format!("_{:.1}dBm", l.tx_power_dbm).replace('.', "p")
        } else {
            String::new()
        };
        for (across, name, suffix) in [(1usize, "y", ""), (0, "x", "_xz")] {
            let file = with_suffix(path, &format!("{tag}{suffix}"));
            written.extend(plot_slice(model, l, across, name, &file)?);
        }
    }
    Ok(written)
}

/// One slice: z (boresight) horizontal, axis `across` (0 = x, 1 = y)
/// vertical, the third axis at 0.
fn plot_slice(
    model: &EmpiricalModel,
    l: &PowerLevelModel,
    across: usize,
    across_name: &str,
    file: &Path,
) -> Result<Vec<PathBuf>> {
    let cell = model.cell_m;
    let (nx, ny) = (l.dims[2], l.dims[across]);
    let mut values = Vec::with_capacity(nx * ny);
    for row in 0..ny {
        for col in 0..nx {
            let mut p = [0.0; 3];
            p[2] = l.origin[2] + (col as f64 + 0.5) * cell;
            p[across] = l.origin[across] + (row as f64 + 0.5) * cell;
            values.push(l.p_at(cell, &p));
        }
    }
    let extent = Extent {
        x_min: l.origin[2],
        x_max: l.origin[2] + nx as f64 * cell,
        y_min: l.origin[across],
        y_max: l.origin[across] + ny as f64 * cell,
    };
    let other = if across == 1 { "x" } else { "y" };
    let title = format!(
        "read probability per round, {:.1} dBm ({other} = 0)",
        l.tx_power_dbm
    );
    let y_label = format!("{across_name} (m, antenna frame)");
    let files = plot_heatmap(
        &values,
        nx,
        ny,
        extent,
        &title,
        HeatmapLabels {
            x: "z = boresight (m)",
            y: &y_label,
            value: "p(read)",
        },
        file,
    )
    .with_context(|| format!("plotting {}", file.display()))?;
    Ok(files)
}
