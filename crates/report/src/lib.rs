//! # tagtwin-report
//!
//! What tagtwin tells its user about data and results, as values, text and
//! plots:
//!
//! - [`evaluate`] compares tag estimates (tags.csv) with ground truth
//!   (truth.csv): per-tag 3D and horizontal errors, the tags that could not
//!   be compared, error statistics per method (mean, median, p90, max, RMSE)
//!   and a sigma-coverage calibration check. [`Evaluation::table`] renders
//!   it as text; it serializes to JSON with serde.
//! - [`inspect()`] describes a reader log before localization: counts, time
//!   span and read rate, antenna ports, channels, the phase period, RSSI,
//!   power, rounds, how the reads fall on the trajectory and what the
//!   alignment dropped, with warnings. [`Inspection::table`] renders it.
//! - [`evaluate_trajectories`] compares an estimated trajectory with a
//!   reference the way the `evo` tool does: timestamp association, Umeyama
//!   alignment (SE(3) or Sim(3)), APE and RPE (translation part) with evo's
//!   statistics. [`TrajEvaluation::table`] renders it.
//! - [`plot_error_cdf`], [`plot_read_rate`], [`plot_heatmap`] and
//!   [`plot_trajectories`] write a PNG and an SVG twin, with an embedded
//!   font (no system fonts needed).
//!
//! Apart from the plot functions, which write the files they are given,
//! nothing here touches files.
//!
//! ```
//! use nalgebra::Vector3;
//! use tagtwin_core::{Epc, TagEstimate, TruthTag};
//! use tagtwin_report::evaluate;
//!
//! let epc = |s: &str| s.parse::<Epc>().unwrap();
//! let truth = vec![
//!     TruthTag::new(epc("01"), Vector3::new(0.0, 0.0, 0.0)),
//!     TruthTag::new(epc("02"), Vector3::new(1.0, 0.0, 0.0)),
//! ];
//! let at = |e: &str, x: f64, y: f64, z: f64| TagEstimate {
//!     epc: epc(e),
//!     position: Some(Vector3::new(x, y, z)),
//!     sigma: None,
//!     n_reads: 12,
//!     method: "phase".into(),
//!     flags: Vec::new(),
//! };
//! // Tag 01 is 0.3 m off in x and 0.4 m in z; tag 02 is 0.1 m off in y.
//! let estimates = vec![at("01", 0.3, 0.0, 0.4), at("02", 1.0, 0.1, 0.0)];
//!
//! let ev = evaluate(&truth, &estimates);
//! assert!((ev.tags[0].error_3d_m - 0.5).abs() < 1e-12);
//! assert!((ev.tags[0].error_2d_m - 0.3).abs() < 1e-12);
//! let all = ev.overall().unwrap().error_3d.unwrap();
//! assert!((all.mean_m - 0.3).abs() < 1e-12);
//! assert!((all.max_m - 0.5).abs() < 1e-12);
//! println!("{}", ev.table());
//! ```

pub mod eval;
pub mod inspect;
pub mod plot;
pub mod rate;
mod text;
pub mod traj;

pub use eval::{
    ALL_METHODS, EXPECTED_COVERAGE_3D, ErrorStats, Evaluation, LeftOut, LeftOutReason,
    MethodSummary, SigmaCoverage, SummaryScope, TagError, Unlocalized, evaluate, median,
    percentile,
};
pub use inspect::{
    AlignmentSummary, ChannelShare, DropReason, GAP_THRESHOLD_S, Gap, Inspection, PhasePeriod,
    PhaseSummary, PortShare, ReadRate, RoundsSummary, Spread, TrajectorySummary, inspect,
};
pub use plot::{
    Extent, HeatmapLabels, PlotError, PositionSeries, plot_error_cdf, plot_heatmap,
    plot_position_stages, plot_read_rate, plot_track_stages, plot_trajectories,
};
pub use rate::Rate;
pub use traj::{
    AlignMode, Alignment, Association, AssociationSummary, DEFAULT_MAX_DIFF_S,
    DEFAULT_REL_DELTA_TOL, MIN_POSES_FOR_ALIGNMENT, PairsFrom, PoseErrorStats, RpeConfig, RpeDelta,
    RpePairs, RpeResult, StageAte, TrajEvalConfig, TrajEvalError, TrajEvaluation, ape_translation,
    associate, evaluate_trajectories, rotation_rmse_deg, rpe_pairs, rpe_translation,
    stage_ate_scattered, stage_ate_table, stage_ate_trajectory, track_stage_ates, track_summary,
    umeyama,
};
