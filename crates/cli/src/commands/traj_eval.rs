//! `tagtwin traj-eval`: APE and RPE of an estimated trajectory against a
//! reference, as `evo_ape` / `evo_rpe` compute them.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tagtwin_report::{AlignMode, PairsFrom, RpeConfig, RpeDelta, RpePairs, TrajEvalConfig};

/// `--align` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlignArg {
    /// Compare the poses as they are (evo's default).
    None,
    /// Umeyama rotation + translation (`evo_ape -a`).
    Se3,
    /// Umeyama rotation + translation + scale (`evo_ape -as`).
    Sim3,
}

/// `--rpe-pairs` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairsArg {
    /// Non-overlapping consecutive pairs (evo's default).
    Consecutive,
    /// Every pose with a partner at the delta (`evo_rpe --all_pairs`).
    All,
}

/// `--rpe-pairs-from` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairsFromArg {
    /// The aligned estimate's path chooses the pairs (evo's default).
    Estimate,
    /// The reference's path (`evo_rpe --pairs_from_reference`).
    Reference,
}

/// Flags of `traj-eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Reference (ground-truth) trajectory: TUM, EuRoC CSV or KITTI poses,
    /// told apart by content.
    #[arg(long)]
    pub truth: PathBuf,
    /// Estimated trajectory: TUM, EuRoC CSV or KITTI poses.
    #[arg(long)]
    pub est: PathBuf,
    /// Times file of a KITTI `--truth` (one time in seconds a line; without
    /// it a KITTI file's poses are 1 s apart from 0).
    #[arg(long)]
    pub truth_times: Option<PathBuf>,
    /// Times file of a KITTI `--est`.
    #[arg(long)]
    pub est_times: Option<PathBuf>,
    /// Alignment of the estimate onto the reference before the errors.
    #[arg(long, value_enum, default_value = "none")]
    pub align: AlignArg,
    /// RPE pair spacing: metres of path (`1m`) or frames (`10f`); evo's
    /// default is one frame.
    #[arg(long, default_value = "1f", value_parser = parse_delta)]
    pub rpe_delta: RpeDelta,
    /// Consecutive pairs or all pairs for the RPE.
    #[arg(long, value_enum, default_value = "consecutive")]
    pub rpe_pairs: PairsArg,
    /// Relative tolerance of a delta in metres with `--rpe-pairs all`.
    #[arg(long, default_value_t = tagtwin_report::DEFAULT_REL_DELTA_TOL)]
    pub rpe_delta_tol: f64,
    /// The trajectory whose path chooses the RPE pairs.
    #[arg(long, value_enum, default_value = "estimate")]
    pub rpe_pairs_from: PairsFromArg,
    /// Largest time difference of associated poses, seconds.
    #[arg(long, default_value_t = tagtwin_report::DEFAULT_MAX_DIFF_S, allow_negative_numbers = true)]
    pub max_diff_s: f64,
    /// Added to the estimate's timestamps before associating, seconds.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub t_offset_s: f64,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write a plot of both trajectories (top view) and the APE over time
    /// (PNG, plus an SVG beside it).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Read a TUM file as the public benchmark files are: a line that repeats
/// the previous timestamp (TUM RGB-D fr2/desk's ground truth has one) is
/// skipped with a warning on stderr, the first pose kept, as evo's
/// association uses it.
fn read_lenient(path: &std::path::Path) -> Result<tagtwin_core::Trajectory> {
    let opts = tagtwin_io::TumReadOptions {
        repeated: tagtwin_io::RepeatedStamps::KeepFirst,
    };
    let (traj, quirks) = tagtwin_io::read_tum_file_with(path, &opts)?;
    if let Some(first) = quirks.repeated.first() {
        let n = quirks.repeated.len();
        eprintln!(
            "warning: {}: {n} line{} repeat{} the previous timestamp (first: line {} repeats line {}'s {} s); kept the first pose of each timestamp, as evo's association does",
            path.display(),
            if n == 1 { "" } else { "s" },
            if n == 1 { "s" } else { "" },
            first.line,
            first.kept_line,
            first.time_s,
        );
    }
    Ok(traj)
}

/// A trajectory file by its content (TUM, EuRoC or KITTI with `times`);
/// a TUM file is read as evo reads it (repeated timestamps kept once).
fn read_traj(
    path: &std::path::Path,
    times: Option<&std::path::Path>,
) -> Result<tagtwin_core::Trajectory> {
    let text = std::fs::read(path)
        .ok()
        .map(|b| String::from_utf8_lossy(&b).into_owned());
    let tum = text.as_deref().is_none_or(|t| {
        tagtwin_rosbag::euroc::detect(t) == Some(tagtwin_rosbag::euroc::TrajFormat::Tum)
    });
    if tum {
        return read_lenient(path);
    }
    Ok(tagtwin_rosbag::euroc::read_any(path, times)?.1)
}

fn parse_delta(s: &str) -> Result<RpeDelta, String> {
    s.parse()
}

/// Run `traj-eval`.
pub fn run(a: Args) -> Result<()> {
    if let Some(p) = &a.plot {
        super::prepare_out_file(p)?;
    }
    let truth = read_traj(&a.truth, a.truth_times.as_deref())?;
    let est = read_traj(&a.est, a.est_times.as_deref())?;
    let cfg = TrajEvalConfig {
        max_diff_s: a.max_diff_s,
        offset_s: a.t_offset_s,
        align: match a.align {
            AlignArg::None => AlignMode::None,
            AlignArg::Se3 => AlignMode::Se3,
            AlignArg::Sim3 => AlignMode::Sim3,
        },
        rpe: Some(RpeConfig {
            delta: a.rpe_delta,
            pairs: match a.rpe_pairs {
                PairsArg::Consecutive => RpePairs::Consecutive,
                PairsArg::All => RpePairs::All,
            },
            rel_delta_tol: a.rpe_delta_tol,
            pairs_from: match a.rpe_pairs_from {
                PairsFromArg::Estimate => PairsFrom::Estimate,
                PairsFromArg::Reference => PairsFrom::Reference,
            },
        }),
    };
    let ev = tagtwin_report::evaluate_trajectories(&truth, &est, &cfg).with_context(|| {
        format!(
            "evaluating {} against {}",
            a.est.display(),
            a.truth.display()
        )
    })?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&ev)?);
    } else {
        super::print_block(&ev.table());
    }
    if let Some(p) = &a.plot {
        for f in tagtwin_report::plot_trajectories(&ev, p)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
