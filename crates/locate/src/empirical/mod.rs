//! The empirical read-probability model learned from a calibration
//! recording (Turner et al., section II-A): the reader is held fixed, one
//! tag at a time is placed at the centre of every cell of a 10 cm grid
//! around it in a random orientation, and every inventory round is a trial
//! — a success when that tag was read in it.
//!
//! [`calibrate`] turns such a recording into an [`EmpiricalModel`], one
//! [`PowerLevelModel`] per transmit power found in the log (rounded to
//! 0.5 dB). Each trial is placed in the antenna frame `A`
//! (`p_A = T_WA⁻¹ · p_W`, +z boresight) and counted in a 3D grid of
//! `cell_m` cells covering the trials.
//!
//! # Smoothing
//!
//! Every calibration cell holds *one* tag in *one* random orientation, so
//! its raw read frequency `k / n` mixes the range/direction dependence we
//! want with that tag's polarization luck, and cells far out have few
//! reads. Three steps turn counts into a usable probability:
//!
//! 1. **Parametric backbone.** A logistic regression
//!    `p = σ(β · [1, ln d, cos θ, cos² θ, d])` (`d = |p_A|` clamped to
//!    ≥ 0.05 m, `cos θ = z / d`, θ off boresight) fitted to *all* trials of
//!    the level by maximum likelihood (Newton/IRLS with step halving and a
//!    small ridge, [`LOGISTIC_RIDGE`], on the non-intercept terms). It is
//!    what thin or empty cells fall back to, and what the model answers
//!    outside the grid and in the back hemisphere (`cos θ < 0`).
//! 2. **Kernel pooling.** The counts `n`, `k` are smoothed with a
//!    separable Gaussian kernel of `smoothing_sigma_cells` (truncated at 2
//!    σ, weights summing to one), pooling neighbouring cells — and so
//!    neighbouring orientations. Because the kernel is normalized, a cell
//!    keeps about as many effective trials as its neighbours had: pooling
//!    averages, it does not inflate the evidence. Cells at the edge of the
//!    data get fewer effective trials.
//! 3. **Empirical-Bayes shrinkage.** Each cell's probability is the
//!    posterior mean under a `Beta(κ p_fit, κ (1 − p_fit))` prior centred
//!    on the backbone at the cell centre: `p = (k_s + κ p_fit) / (n_s + κ)`
//!    with `κ = prior_strength` pseudo-trials. A cell without data is the
//!    backbone.
//!
//! RSSI: a linear least-squares fit `μ = c · [1, ln d, cos θ, cos² θ]` over
//! all reads with a pooled residual standard deviation (floor 1 dB); per
//! cell, the smoothed residuals are shrunk toward the fit the same way,
//! `mean = μ(cell) + r_s / (m_s + κ)`.
//!
//! # Queries
//!
//! [`EmpiricalModel`] implements [`ReadModel`](crate::model::ReadModel): the level nearest the
//! requested power (callers check mismatches with
//! [`EmpiricalModel::check_power`] first), trilinear interpolation of the
//! cell-centred values inside the grid (clamped to the outermost cell
//! centres near the faces), the backbone outside.
//!
//! ```
//! use nalgebra::Point3;
//! use tagtwin_locate::empirical::{EmpiricalModel, PowerLevelModel};
//! use tagtwin_locate::model::ReadModel;
//! let model = EmpiricalModel {
//!     version: 1,
//!     cell_m: 0.1,
//!     source: "hand-made".into(),
//!     levels: vec![PowerLevelModel::backbone_only(12.0, [2.0, -2.0, 1.0, 0.0, -1.0], 0.1)],
//! };
//! let near = model.p_read(&Point3::new(0.0, 0.0, 0.5), 12.0);
//! let far = model.p_read(&Point3::new(0.0, 0.0, 5.0), 12.0);
//! assert!(near > far);
//! assert!(model.check_power(20.0).is_err());
//! ```

mod calibrate;
mod fit;
mod model;

pub use calibrate::{
    CalibrationError, CalibrationOptions, CalibrationStats, calibrate, calibrate_with_stats,
};
pub use model::{EmpiricalModel, PowerLevelModel};

/// The model.json format version written by this crate.
pub const FORMAT_VERSION: u32 = 1;

/// Ridge (L2) penalty on the non-intercept logistic coefficients; keeps the
/// fit finite when the data separate (e.g. nothing read beyond some range).
pub const LOGISTIC_RIDGE: f64 = 1e-2;

/// Distances are clamped to at least this (m) in the parametric features.
pub const MIN_DISTANCE_M: f64 = 0.05;

/// `max_range_m` is the largest distance at which `p_read` reaches this.
pub const RANGE_P: f64 = 1e-3;

/// `max_range_m` searches the backbone up to this distance, m.
pub const MAX_SEARCH_RANGE_M: f64 = 30.0;

/// Presence windows are widened by this on both sides (time-stamp
/// rounding), seconds.
pub const WINDOW_SLACK_S: f64 = 1e-6;

/// Largest grid a level may have (cells); larger means the truth positions
/// and the trajectory disagree wildly, or the cell is tiny.
pub const MAX_CELLS: usize = 20_000_000;
