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
//! [`EmpiricalModel`] implements [`ReadModel`]: the level nearest the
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

use std::collections::{BTreeMap, HashMap, HashSet};

use nalgebra::{Isometry3, Matrix4, Matrix5, Point3, Vector4, Vector5};
use serde::{Deserialize, Serialize};
use tagtwin_core::{AlignOptions, Device, ReadLog, Trajectory, TruthTag};

use crate::model::ReadModel;
use crate::rounds::{RoundSource, round_table};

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

/// Settings of [`calibrate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationOptions {
    /// Grid cell edge, metres (the paper's 10 cm).
    pub cell_m: f64,
    /// κ: weight of the parametric prior in pseudo-trials.
    pub prior_strength: f64,
    /// Standard deviation of the pooling kernel, in cells (0 = none).
    pub smoothing_sigma_cells: f64,
    /// How inventory rounds are found.
    pub round_source: RoundSource,
    /// Rounds in a trajectory gap longer than this (s) have no pose.
    pub max_gap_s: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            cell_m: 0.1,
            prior_strength: 4.0,
            smoothing_sigma_cells: 1.0,
            round_source: RoundSource::default(),
            max_gap_s: 1.0,
        }
    }
}

impl CalibrationOptions {
    /// Check every field; the message names the field and its valid range.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.cell_m.is_finite() && self.cell_m > 0.0) {
            return Err(format!("cell_m must be > 0 m, got {}", self.cell_m));
        }
        if !(self.prior_strength.is_finite() && self.prior_strength > 0.0) {
            return Err(format!(
                "prior_strength must be > 0 pseudo-trials, got {}",
                self.prior_strength
            ));
        }
        if !(self.smoothing_sigma_cells.is_finite() && self.smoothing_sigma_cells >= 0.0) {
            return Err(format!(
                "smoothing_sigma_cells must be >= 0, got {}",
                self.smoothing_sigma_cells
            ));
        }
        if !(self.max_gap_s.is_finite() && self.max_gap_s > 0.0) {
            return Err(format!("max_gap_s must be > 0 s, got {}", self.max_gap_s));
        }
        let w = match self.round_source {
            RoundSource::Column { fallback_round_s } => fallback_round_s,
            RoundSource::TimeBins(w) => w,
        };
        if !(w.is_finite() && w > 0.0) {
            return Err(format!("the round time-bin width must be > 0 s, got {w}"));
        }
        Ok(())
    }
}

/// Why a calibration could not be computed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibrationError {
    /// An option is out of range.
    #[error("invalid calibration option: {0}")]
    BadOptions(String),
    /// The truth lists no tag.
    #[error(
        "the truth file lists no tag; a calibration needs the position of every calibration tag"
    )]
    NoTruth,
    /// The log has no inventory round (no read).
    #[error("the log has no inventory round (no reads with a finite time)")]
    NoRounds,
    /// No round could be placed in the world.
    #[error(
        "none of the {rounds} rounds has a known antenna pose: pass a trajectory when the reads carry no antenna_x/y/z, check that it covers the log (same clock, [reader] time_offset_s) and that the device file lists the antenna ports the log uses"
    )]
    NoPlacedRounds {
        /// Rounds found.
        rounds: usize,
    },
    /// No placed round falls inside any truth tag's presence window.
    #[error(
        "no placed round falls inside the presence window of any of the {truth_tags} truth tags: check that present_from/present_to in the truth file use the read clock"
    )]
    NoTrials {
        /// Tags in the truth.
        truth_tags: usize,
    },
    /// Trials but not one success at a power level.
    #[error(
        "at {tx_power_dbm} dBm there are {trials} trials but no truth tag was ever read: check that the truth EPCs are the ones in the log"
    )]
    NoReads {
        /// The level.
        tx_power_dbm: f64,
        /// Its trials.
        trials: usize,
    },
    /// The trials span too many cells.
    #[error(
        "at {tx_power_dbm} dBm the trials span {dims:?} cells of {cell_m} m (more than {max}): check the truth positions against the trajectory, or use a larger cell"
    )]
    GridTooLarge {
        /// The level.
        tx_power_dbm: f64,
        /// Grid size.
        dims: [usize; 3],
        /// Cell edge.
        cell_m: f64,
        /// The limit.
        max: usize,
    },
}

/// What [`calibrate_with_stats`] saw, for the user to check the inputs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CalibrationStats {
    /// Inventory rounds found.
    pub rounds: usize,
    /// Rounds with a known antenna pose.
    pub rounds_placed: usize,
    /// Rounds came from time bins (the log has no round column, or bins
    /// were forced).
    pub from_time_bins: bool,
    /// Tags in the truth.
    pub truth_tags: usize,
    /// Truth tags with a presence window.
    pub truth_tags_with_window: usize,
    /// Truth tags whose EPC never appears in the log.
    pub truth_tags_not_in_log: usize,
    /// Truth tags with at least one trial.
    pub truth_tags_with_trials: usize,
    /// Reads of truth tags in placed rounds outside their presence window
    /// (should be 0: a larger number means the windows are wrong).
    pub reads_outside_windows: usize,
    /// Non-read trials synthesized for presence windows reaching before the
    /// first or after the last round of the log (see [`calibrate_with_stats`]).
    pub synthesized_trials: u64,
    /// Median over read truth tags of (last read − first read) / log span:
    /// near 1 when every tag was present throughout, small when tags were
    /// placed one after another.
    pub median_read_span_fraction: Option<f64>,
}

/// The model of one transmit power level. Arrays are over the grid cells,
/// x fastest: index `ix + nx · (iy + ny · iz)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLevelModel {
    /// Transmit power, dBm (mean of the level's rounds).
    pub tx_power_dbm: f64,
    /// Grid min corner in `A`, metres.
    pub origin: [f64; 3],
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Smoothed per-round read probability per cell.
    pub p: Vec<f32>,
    /// Raw trials per cell.
    pub n: Vec<u32>,
    /// Raw reads per cell.
    pub k: Vec<u32>,
    /// Smoothed mean RSSI per cell, dBm; NaN (null in JSON) where no read
    /// is near.
    #[serde(with = "nan_as_null")]
    pub rssi_mean: Vec<f32>,
    /// Backbone coefficients β of `σ(β · [1, ln d, cos θ, cos² θ, d])`.
    pub logistic: [f64; 5],
    /// RSSI fit `c` of `c · [1, ln d, cos θ, cos² θ]`, dBm; None when the
    /// log had too few RSSI values.
    pub rssi_fit: Option<[f64; 4]>,
    /// Pooled RSSI residual standard deviation, dB.
    pub rssi_sd: f64,
    /// Trials at this level.
    pub trials: u64,
    /// Successes at this level.
    pub reads: u64,
}

/// A learned read-probability model (model.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmpiricalModel {
    /// Format version ([`FORMAT_VERSION`]).
    pub version: u32,
    /// Grid cell edge, metres.
    pub cell_m: f64,
    /// Where it came from (free text, e.g. the calibration files).
    pub source: String,
    /// One model per transmit power, ascending.
    pub levels: Vec<PowerLevelModel>,
}

/// NaN <-> null for `Vec<f32>` (JSON has no NaN).
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
        let o: Vec<Option<f32>> = v.iter().map(|x| x.is_finite().then_some(*x)).collect();
        o.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
        let o: Vec<Option<f32>> = Vec::deserialize(d)?;
        Ok(o.into_iter().map(|x| x.unwrap_or(f32::NAN)).collect())
    }
}

/// `(d, cos θ)` of an antenna-frame point, `d` clamped to
/// [`MIN_DISTANCE_M`].
fn polar(p: &[f64; 3]) -> (f64, f64) {
    let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        .sqrt()
        .max(MIN_DISTANCE_M);
    (d, (p[2] / d).clamp(-1.0, 1.0))
}

fn logistic_features(d: f64, c: f64) -> Vector5<f64> {
    Vector5::new(1.0, d.ln(), c, c * c, d)
}

fn rssi_features(d: f64, c: f64) -> Vector4<f64> {
    Vector4::new(1.0, d.ln(), c, c * c)
}

fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// `ln(1 + e^x)` without overflow.
fn softplus(x: f64) -> f64 {
    if x > 30.0 { x } else { x.exp().ln_1p() }
}

impl PowerLevelModel {
    /// A level without data: one cell of `cell_m` at the antenna origin's
    /// corner holding the backbone at its centre, so the backbone holds
    /// everywhere (to within that cell).
    pub fn backbone_only(tx_power_dbm: f64, logistic: [f64; 5], cell_m: f64) -> Self {
        let c = 0.5 * cell_m;
        let (d, cos) = polar(&[c, c, c]);
        PowerLevelModel {
            tx_power_dbm,
            origin: [0.0; 3],
            dims: [1, 1, 1],
            p: vec![sigmoid(Vector5::from(logistic).dot(&logistic_features(d, cos))) as f32],
            n: vec![0],
            k: vec![0],
            rssi_mean: vec![f32::NAN],
            logistic,
            rssi_fit: None,
            rssi_sd: 0.0,
            trials: 0,
            reads: 0,
        }
    }

    /// The backbone probability at `p_a`.
    pub fn p_backbone(&self, p_a: &[f64; 3]) -> f64 {
        let (d, c) = polar(p_a);
        sigmoid(Vector5::from(self.logistic).dot(&logistic_features(d, c)))
    }

    /// The RSSI fit at `p_a`, dBm.
    pub fn rssi_backbone(&self, p_a: &[f64; 3]) -> Option<f64> {
        let c = self.rssi_fit?;
        let (d, cs) = polar(p_a);
        Some(Vector4::from(c).dot(&rssi_features(d, cs)))
    }

    /// Centre of cell `(ix, iy, iz)` in `A`.
    pub fn cell_centre(&self, cell_m: f64, i: [usize; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| self.origin[a] + (i[a] as f64 + 0.5) * cell_m)
    }

    fn index(&self, i: [usize; 3]) -> usize {
        i[0] + self.dims[0] * (i[1] + self.dims[1] * i[2])
    }

    /// Trilinear interpolation corners of `p_a`: `(cell, weight)`, or None
    /// outside the grid.
    fn corners(&self, cell_m: f64, p_a: &[f64; 3]) -> Option<[([usize; 3], f64); 8]> {
        let mut lo = [0usize; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            let rel = (p_a[a] - self.origin[a]) / cell_m;
            let nd = self.dims[a] as f64;
            if !(rel >= 0.0 && rel <= nd) {
                return None;
            }
            let u = (rel - 0.5).clamp(0.0, nd - 1.0);
            let i0 = (u.floor() as usize).min(self.dims[a].saturating_sub(2));
            lo[a] = i0;
            f[a] = if self.dims[a] == 1 {
                0.0
            } else {
                (u - i0 as f64).clamp(0.0, 1.0)
            };
        }
        let mut out = [([0usize; 3], 0.0); 8];
        for (c, o) in out.iter_mut().enumerate() {
            let mut idx = [0usize; 3];
            let mut w = 1.0;
            for a in 0..3 {
                let up = (c >> a) & 1 == 1;
                idx[a] = (lo[a] + usize::from(up)).min(self.dims[a] - 1);
                w *= if up { f[a] } else { 1.0 - f[a] };
            }
            *o = (idx, w);
        }
        Some(out)
    }

    /// Read probability at `p_a` (grid, or backbone outside).
    pub fn p_at(&self, cell_m: f64, p_a: &[f64; 3]) -> f64 {
        match self.corners(cell_m, p_a) {
            Some(cs) => cs
                .iter()
                .map(|(i, w)| w * f64::from(self.p[self.index(*i)]))
                .sum::<f64>()
                .clamp(0.0, 1.0),
            None => self.p_backbone(p_a),
        }
    }

    /// Mean RSSI at `p_a`, dBm (grid where a read is near, else the fit).
    pub fn rssi_at(&self, cell_m: f64, p_a: &[f64; 3]) -> Option<f64> {
        let fit = self.rssi_backbone(p_a)?;
        match self.corners(cell_m, p_a) {
            Some(cs) => Some(
                cs.iter()
                    .map(|(i, w)| {
                        let v = self.rssi_mean[self.index(*i)];
                        let v = if v.is_finite() {
                            f64::from(v)
                        } else {
                            self.rssi_backbone(&self.cell_centre(cell_m, *i))
                                .unwrap_or(fit)
                        };
                        w * v
                    })
                    .sum(),
            ),
            None => Some(fit),
        }
    }

    /// The largest distance at which the backbone reaches [`RANGE_P`] in
    /// any direction (searched to [`MAX_SEARCH_RANGE_M`]), or the farthest
    /// grid corner of a cell with `p ≥ RANGE_P`, whichever is larger.
    pub fn max_range_m(&self, cell_m: f64) -> f64 {
        let beta = Vector5::from(self.logistic);
        let step = 0.01;
        let n_d = (MAX_SEARCH_RANGE_M / step).round() as usize;
        let mut best: f64 = 0.0;
        for ic in 0..=80 {
            let c = -1.0 + ic as f64 / 40.0;
            for j in (0..=n_d).rev() {
                let d = (j as f64 * step).max(MIN_DISTANCE_M);
                if d <= best {
                    break;
                }
                if sigmoid(beta.dot(&logistic_features(d, c))) >= RANGE_P {
                    best = d;
                    break;
                }
            }
        }
        let [nx, ny, nz] = self.dims;
        for iz in 0..nz {
            for iy in 0..ny {
                for ix in 0..nx {
                    if f64::from(self.p[self.index([ix, iy, iz])]) < RANGE_P {
                        continue;
                    }
                    let c = self.cell_centre(cell_m, [ix, iy, iz]);
                    let far: f64 = (0..3)
                        .map(|a| (c[a].abs() + 0.5 * cell_m).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    best = best.max(far);
                }
            }
        }
        best.max(MIN_DISTANCE_M)
    }

    /// Cells with at least one trial.
    pub fn cells_with_data(&self) -> usize {
        self.n.iter().filter(|&&n| n > 0).count()
    }

    fn validate(&self, i: usize) -> Result<(), String> {
        let at = |m: String| format!("levels[{i}]: {m}");
        if !self.tx_power_dbm.is_finite() {
            return Err(at("tx_power_dbm is not a finite number".into()));
        }
        if self.origin.iter().any(|v| !v.is_finite()) {
            return Err(at("origin has a non-finite value".into()));
        }
        if self.dims.contains(&0) {
            return Err(at(format!("dims {:?} has a zero", self.dims)));
        }
        let cells = self
            .dims
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
            .filter(|&c| c <= MAX_CELLS)
            .ok_or_else(|| at(format!("dims {:?} is too large", self.dims)))?;
        for (name, len) in [
            ("p", self.p.len()),
            ("n", self.n.len()),
            ("k", self.k.len()),
            ("rssi_mean", self.rssi_mean.len()),
        ] {
            if len != cells {
                return Err(at(format!(
                    "{name} has {len} values but dims {:?} make {cells} cells",
                    self.dims
                )));
            }
        }
        if let Some(j) = self
            .p
            .iter()
            .position(|v| !(v.is_finite() && (0.0..=1.0).contains(v)))
        {
            return Err(at(format!(
                "p[{j}] = {} is not a probability in [0, 1]",
                self.p[j]
            )));
        }
        if let Some(j) = (0..cells).find(|&j| self.k[j] > self.n[j]) {
            return Err(at(format!(
                "k[{j}] = {} reads exceeds n[{j}] = {} trials",
                self.k[j], self.n[j]
            )));
        }
        if let Some(j) = self.rssi_mean.iter().position(|v| v.is_infinite()) {
            return Err(at(format!("rssi_mean[{j}] is infinite")));
        }
        if self.logistic.iter().any(|v| !v.is_finite()) {
            return Err(at("logistic has a non-finite coefficient".into()));
        }
        if self
            .rssi_fit
            .is_some_and(|c| c.iter().any(|v| !v.is_finite()))
        {
            return Err(at("rssi_fit has a non-finite coefficient".into()));
        }
        if !(self.rssi_sd.is_finite() && self.rssi_sd >= 0.0) {
            return Err(at(format!("rssi_sd = {} must be >= 0", self.rssi_sd)));
        }
        if self.reads > self.trials {
            return Err(at(format!(
                "reads = {} exceeds trials = {}",
                self.reads, self.trials
            )));
        }
        Ok(())
    }
}

impl EmpiricalModel {
    /// The level nearest `tx_power_dbm` (None only for a model with no
    /// level, which [`EmpiricalModel::from_json`] rejects).
    pub fn level(&self, tx_power_dbm: f64) -> Option<&PowerLevelModel> {
        self.levels.iter().min_by(|a, b| {
            (a.tx_power_dbm - tx_power_dbm)
                .abs()
                .total_cmp(&(b.tx_power_dbm - tx_power_dbm).abs())
        })
    }

    /// Ok when the model has a level within 1 dB of `tx_dbm`; else a
    /// message listing the levels it has.
    pub fn check_power(&self, tx_dbm: f64) -> Result<(), String> {
        if self
            .level(tx_dbm)
            .is_some_and(|l| (l.tx_power_dbm - tx_dbm).abs() <= 1.0)
        {
            return Ok(());
        }
        let have: Vec<String> = self
            .levels
            .iter()
            .map(|l| format!("{:.1} dBm", l.tx_power_dbm))
            .collect();
        Err(format!(
            "the model has no level within 1 dB of {tx_dbm:.1} dBm (it has: {}). A read-probability model only holds at the power it was calibrated at. Fix: calibrate at {tx_dbm:.1} dBm, or use a log recorded at a power the model has",
            if have.is_empty() {
                "none".to_string()
            } else {
                have.join(", ")
            }
        ))
    }

    /// Parse and validate a model.json; `name` is used in messages. Syntax
    /// errors carry `name:line:column`.
    pub fn from_json(bytes: &[u8], name: &str) -> Result<Self, String> {
        let m: EmpiricalModel = serde_json::from_slice(bytes).map_err(|e| {
            let s = e.to_string();
            let msg = s.rsplit_once(" at line ").map_or(s.as_str(), |x| x.0);
            format!(
                "{name}:{}:{}: not a valid model file: {msg}",
                e.line(),
                e.column()
            )
        })?;
        m.validate().map_err(|e| format!("{name}: {e}"))?;
        Ok(m)
    }

    /// Check the invariants `from_json` relies on.
    pub fn validate(&self) -> Result<(), String> {
        if self.version != FORMAT_VERSION {
            return Err(format!(
                "model format version {} is not supported (this build reads version {FORMAT_VERSION}). Fix: recalibrate with this tagtwin",
                self.version
            ));
        }
        if !(self.cell_m.is_finite() && self.cell_m > 0.0) {
            return Err(format!("cell_m = {} must be > 0", self.cell_m));
        }
        if self.levels.is_empty() {
            return Err("the model has no power level".into());
        }
        let mut seen = HashSet::new();
        for (i, l) in self.levels.iter().enumerate() {
            l.validate(i)?;
            if !seen.insert(level_key(l.tx_power_dbm)) {
                return Err(format!(
                    "levels[{i}]: a second level at {} dBm",
                    l.tx_power_dbm
                ));
            }
        }
        Ok(())
    }

    /// Pretty JSON (what `tagtwin calibrate` writes).
    pub fn to_json_string(&self) -> String {
        // Serializing plain structs of numbers and strings cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The farthest distance along the boresight (`(0, 0, d)`, searched in
    /// 1 cm steps up to `max_range_m`) at which `p_read ≥ p`.
    pub fn boresight_distance_at(&self, tx_power_dbm: f64, p: f64) -> Option<f64> {
        let l = self.level(tx_power_dbm)?;
        let max = l.max_range_m(self.cell_m);
        let n = (max / 0.01).ceil() as usize;
        (1..=n)
            .rev()
            .map(|j| j as f64 * 0.01)
            .find(|&d| l.p_at(self.cell_m, &[0.0, 0.0, d]) >= p)
    }
}

impl ReadModel for EmpiricalModel {
    fn p_read(&self, p_a: &Point3<f64>, tx_power_dbm: f64) -> f64 {
        self.level(tx_power_dbm)
            .map_or(0.0, |l| l.p_at(self.cell_m, &[p_a.x, p_a.y, p_a.z]))
    }

    fn rssi(&self, p_a: &Point3<f64>, tx_power_dbm: f64) -> Option<(f64, f64)> {
        let l = self.level(tx_power_dbm)?;
        let m = l.rssi_at(self.cell_m, &[p_a.x, p_a.y, p_a.z])?;
        Some((m, l.rssi_sd.max(1.0)))
    }

    fn max_range_m(&self, tx_power_dbm: f64) -> f64 {
        self.level(tx_power_dbm)
            .map_or(MIN_DISTANCE_M, |l| l.max_range_m(self.cell_m))
    }

    fn describe(&self) -> String {
        let levels: Vec<String> = self
            .levels
            .iter()
            .map(|l| format!("{:.1} dBm", l.tx_power_dbm))
            .collect();
        format!(
            "empirical ({}, {:.0} cm, {})",
            self.source,
            self.cell_m * 100.0,
            levels.join(", ")
        )
    }
}

/// Power levels are told apart at 0.5 dB.
fn level_key(tx_dbm: f64) -> i64 {
    (tx_dbm * 2.0).round() as i64
}

/// Trials of one power level that fell in one grid cell.
#[derive(Clone, Copy, Debug, Default)]
struct CellAcc {
    /// Trials.
    n: u64,
    /// Successes.
    k: u64,
    /// Sum of the trials' positions in `A`.
    pos_sum: [f64; 3],
    /// Reads with an RSSI.
    rssi_n: u64,
    /// Sum of their RSSI, dBm.
    rssi_sum: f64,
    /// Sum of their positions in `A`.
    rssi_pos_sum: [f64; 3],
}

/// Everything accumulated for one power level.
#[derive(Debug, Default)]
struct LevelAcc {
    /// Σ tx over trials (for the level's mean power).
    tx_sum: f64,
    /// Cells by integer index `floor(p_A / cell)`.
    cells: HashMap<[i64; 3], CellAcc>,
    /// RSSI normal equations `Σ f fᵀ`, `Σ f v`, `Σ v²`, count.
    ata: Matrix4<f64>,
    atb: Vector4<f64>,
    btb: f64,
    m: u64,
}

/// Consecutive placed rounds (time order) with the same antenna pose and
/// power: a static reader gives one run, so a tag present for a window
/// costs one step whatever its number of rounds.
struct Run {
    /// First and one-past-last position in time order.
    start: usize,
    end: usize,
    pose: Isometry3<f64>,
    tx: f64,
}

/// `acc += w · q`.
fn add_scaled(acc: &mut [f64; 3], q: &[f64; 3], w: f64) {
    for (a, v) in acc.iter_mut().zip(q) {
        *a += w * v;
    }
}

fn same_pose(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    (a.translation.vector - b.translation.vector).norm() < 1e-9
        && a.rotation.angle_to(&b.rotation) < 1e-9
}

/// Learn the read-probability model from a calibration recording; see
/// [`calibrate_with_stats`].
pub fn calibrate(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: &Device,
    truth: &[TruthTag],
    opts: &CalibrationOptions,
) -> Result<EmpiricalModel, CalibrationError> {
    calibrate_with_stats(log, trajectory, device, truth, opts).map(|x| x.0)
}

/// Learn the read-probability model from a calibration recording, and say
/// what was seen. For each truth tag and each round with a known antenna
/// pose inside its presence window: a trial at `p_A = T_WA⁻¹ · p_W`, a
/// success when the tag was read in that round. One level per transmit
/// power (0.5 dB bins). Rounds the log cannot show — before its first and
/// after its last read — are synthesized as non-reads where a presence
/// window reaches into them, at the log's mean round period with the pose
/// of the nearest placed round (right for the paper's fixed reader; an
/// approximation for a moving one). Trials are accumulated per grid cell as they are
/// counted, so memory grows with the cells, not the trials (a log whose
/// truth lacks presence windows has rounds × tags of them). The model's
/// `source` is empty: the caller names it.
pub fn calibrate_with_stats(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: &Device,
    truth: &[TruthTag],
    opts: &CalibrationOptions,
) -> Result<(EmpiricalModel, CalibrationStats), CalibrationError> {
    opts.validate().map_err(CalibrationError::BadOptions)?;
    if truth.is_empty() {
        return Err(CalibrationError::NoTruth);
    }
    let table = round_table(
        log,
        trajectory,
        device,
        opts.round_source,
        &AlignOptions {
            max_gap_s: opts.max_gap_s,
        },
    );
    let rounds = &table.rounds;
    if rounds.is_empty() {
        return Err(CalibrationError::NoRounds);
    }
    let mut stats = CalibrationStats {
        rounds: rounds.len(),
        rounds_placed: rounds
            .iter()
            .filter(|r| r.world_from_antenna.is_some())
            .count(),
        from_time_bins: table.from_time_bins,
        truth_tags: truth.len(),
        truth_tags_with_window: truth.iter().filter(|t| t.present_s.is_some()).count(),
        ..CalibrationStats::default()
    };
    if stats.rounds_placed == 0 {
        return Err(CalibrationError::NoPlacedRounds {
            rounds: rounds.len(),
        });
    }
    stats.median_read_span_fraction = read_span_fraction(log, truth);

    // Rounds in time order (for the presence windows), then runs.
    let mut by_time: Vec<usize> = (0..rounds.len()).collect();
    by_time.sort_by(|&a, &b| rounds[a].time_s.total_cmp(&rounds[b].time_s));
    let times: Vec<f64> = by_time.iter().map(|&i| rounds[i].time_s).collect();
    let mut time_pos = vec![0usize; rounds.len()];
    for (pos, &ri) in by_time.iter().enumerate() {
        time_pos[ri] = pos;
    }
    let mut runs: Vec<Run> = Vec::new();
    for (pos, &ri) in by_time.iter().enumerate() {
        let r = &rounds[ri];
        let Some(pose) = r.world_from_antenna.filter(|_| r.tx_power_dbm.is_finite()) else {
            continue;
        };
        if let Some(last) = runs.last_mut()
            && last.end == pos
            && same_pose(&last.pose, &pose)
            && (last.tx - r.tx_power_dbm).abs() < 1e-6
        {
            last.end = pos + 1;
            continue;
        }
        runs.push(Run {
            start: pos,
            end: pos + 1,
            pose,
            tx: r.tx_power_dbm,
        });
    }

    // Rounds before the first and after the last read of the log are not
    // in the table (nothing marks them). In a recording that places one tag
    // after another, the tags at its ends may never be read: their windows
    // reach past the known rounds, and those rounds are synthesized (at the
    // log's mean round period, with the pose and power of the nearest run)
    // so that they count as the non-reads they are.
    let period = if times.len() > 1 {
        (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64
    } else {
        0.0
    };
    // Only when some window overlaps the known rounds: windows that all
    // miss the log mean another clock, not a recording's unread ends.
    let known = runs
        .first()
        .zip(runs.last())
        .map(|(f, l)| (times[f.start], times[l.end - 1]));
    let synthesize = period > 0.0
        && known.is_some_and(|(t0, t1)| {
            truth
                .iter()
                .filter_map(|t| t.present_s)
                .any(|[a, b]| b >= t0 && a <= t1)
        });
    let cell = opts.cell_m;
    let mut levels: BTreeMap<i64, LevelAcc> = BTreeMap::new();
    let add_non_reads = |levels: &mut BTreeMap<i64, LevelAcc>, run: &Run, q: [f64; 3], n: u64| {
        let lv = levels.entry(level_key(run.tx)).or_default();
        lv.tx_sum += run.tx * n as f64;
        let c = lv
            .cells
            .entry(q.map(|v| (v / cell).floor() as i64))
            .or_default();
        c.n += n;
        add_scaled(&mut c.pos_sum, &q, n as f64);
    };
    for t in truth {
        // The tag's reads as (position in time order, RSSI), placed only.
        let mut reads: Vec<(usize, Option<f64>)> = match log.id_of(&t.epc) {
            Some(id) => table.reads_of_tag[id.0 as usize]
                .iter()
                .filter(|(ri, _)| {
                    let r = &rounds[*ri as usize];
                    r.world_from_antenna.is_some() && r.tx_power_dbm.is_finite()
                })
                .map(|(ri, v)| (time_pos[*ri as usize], *v))
                .collect(),
            None => {
                stats.truth_tags_not_in_log += 1;
                Vec::new()
            }
        };
        reads.sort_unstable_by_key(|x| x.0);
        // Windows are widened by 1 µs: readers time-stamp in microseconds.
        let window = t
            .present_s
            .map(|[a, b]| [a - WINDOW_SLACK_S, b + WINDOW_SLACK_S]);
        let (lo, hi) = match window {
            Some([a, b]) => (
                times.partition_point(|&x| x < a),
                times.partition_point(|&x| x <= b),
            ),
            None => (0, times.len()),
        };
        let p_w = Point3::from(t.position);
        let mut k_total = 0usize;
        let mut any = false;
        if let (Some([a, b]), Some(first_run), Some(last_run)) = (window, runs.first(), runs.last())
            && synthesize
        {
            let (t_first, t_last) = (times[first_run.start], times[last_run.end - 1]);
            let head = ((b.min(t_first) - a) / period - 0.5).round().max(0.0) as u64;
            let tail = ((b - a.max(t_last)) / period - 0.5).round().max(0.0) as u64;
            for (run, n) in [(first_run, head), (last_run, tail)] {
                if n > 0 {
                    let q = run.pose.inverse_transform_point(&p_w);
                    add_non_reads(&mut levels, run, [q.x, q.y, q.z], n);
                    stats.synthesized_trials += n;
                    any = true;
                }
            }
        }
        let first = runs.partition_point(|r| r.end <= lo);
        for run in runs[first..].iter().take_while(|r| r.start < hi) {
            let (a, b) = (run.start.max(lo), run.end.min(hi));
            if a >= b {
                continue;
            }
            let i0 = reads.partition_point(|x| x.0 < a);
            let i1 = reads.partition_point(|x| x.0 < b);
            let hits = &reads[i0..i1];
            let n = (b - a) as u64;
            let k = hits.len() as u64;
            k_total += hits.len();
            any = true;
            let q = run.pose.inverse_transform_point(&p_w);
            let q = [q.x, q.y, q.z];
            let lv = levels.entry(level_key(run.tx)).or_default();
            lv.tx_sum += run.tx * n as f64;
            let key = q.map(|v| (v / cell).floor() as i64);
            let c = lv.cells.entry(key).or_default();
            c.n += n;
            c.k += k;
            add_scaled(&mut c.pos_sum, &q, n as f64);
            let (d, cs) = polar(&q);
            let f = rssi_features(d, cs);
            for v in hits.iter().filter_map(|h| h.1).filter(|v| v.is_finite()) {
                c.rssi_n += 1;
                c.rssi_sum += v;
                add_scaled(&mut c.rssi_pos_sum, &q, 1.0);
                lv.ata += f * f.transpose();
                lv.atb += f * v;
                lv.btb += v * v;
                lv.m += 1;
            }
        }
        stats.truth_tags_with_trials += usize::from(any);
        stats.reads_outside_windows += reads.len().saturating_sub(k_total);
    }
    if levels.is_empty() {
        return Err(CalibrationError::NoTrials {
            truth_tags: truth.len(),
        });
    }
    let levels = levels
        .into_values()
        .map(|acc| fit_level(acc, opts))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((
        EmpiricalModel {
            version: FORMAT_VERSION,
            cell_m: opts.cell_m,
            source: String::new(),
            levels,
        },
        stats,
    ))
}

/// Median over read truth tags of their read time span over the log's.
fn read_span_fraction(log: &ReadLog, truth: &[TruthTag]) -> Option<f64> {
    let (t0, t1) = log.time_span()?;
    if t1 <= t0 {
        return None;
    }
    let mut span: Vec<Option<(f64, f64)>> = vec![None; log.epcs.len()];
    for r in &log.reads {
        let s = &mut span[r.tag.0 as usize];
        *s = Some(s.map_or((r.time_s, r.time_s), |(a, b)| {
            (a.min(r.time_s), b.max(r.time_s))
        }));
    }
    let mut f: Vec<f64> = truth
        .iter()
        .filter_map(|t| log.id_of(&t.epc))
        .filter_map(|id| span[id.0 as usize])
        .map(|(a, b)| (b - a) / (t1 - t0))
        .collect();
    if f.is_empty() {
        return None;
    }
    f.sort_by(f64::total_cmp);
    Some(f[f.len() / 2])
}

/// Maximum-likelihood binomial logistic fit (`k` successes of `n` trials
/// at features `x`) with a ridge on the non-intercept terms: Newton steps
/// on the penalized log-likelihood, halved until it improves.
fn fit_logistic(data: &[(Vector5<f64>, f64, f64)]) -> [f64; 5] {
    let n: f64 = data.iter().map(|d| d.1).sum();
    let k: f64 = data.iter().map(|d| d.2).sum();
    let p0 = ((k + 0.5) / (n + 1.0)).clamp(1e-6, 1.0 - 1e-6);
    let mut beta = Vector5::new((p0 / (1.0 - p0)).ln(), 0.0, 0.0, 0.0, 0.0);
    let penalty = |b: &Vector5<f64>| 0.5 * LOGISTIC_RIDGE * b.rows(1, 4).norm_squared();
    let objective = |b: &Vector5<f64>| -> f64 {
        data.iter()
            .map(|(x, n, k)| {
                let eta = b.dot(x);
                k * eta - n * softplus(eta)
            })
            .sum::<f64>()
            - penalty(b)
    };
    let mut ll = objective(&beta);
    for _ in 0..100 {
        let mut grad = Vector5::zeros();
        let mut hess = Matrix5::zeros();
        for (x, n, k) in data {
            let mu = sigmoid(beta.dot(x));
            grad += x * (k - n * mu);
            let w = (n * mu * (1.0 - mu)).max(1e-12);
            hess += x * x.transpose() * w;
        }
        for j in 1..5 {
            grad[j] -= LOGISTIC_RIDGE * beta[j];
            hess[(j, j)] += LOGISTIC_RIDGE;
        }
        hess[(0, 0)] += 1e-9;
        let Some(step) = hess.cholesky().map(|c| c.solve(&grad)) else {
            break;
        };
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let cand = beta + step * t;
            let l = objective(&cand);
            if l.is_finite() && l >= ll {
                let gain = l - ll;
                beta = cand;
                ll = l;
                improved = gain > 1e-12 * (1.0 + ll.abs());
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    beta.into()
}

/// Separable Gaussian smoothing of a grid (x fastest), kernel normalized
/// over its full support; cells outside the grid count as zero.
fn smooth(values: &[f64], dims: [usize; 3], kernel: &[f64]) -> Vec<f64> {
    let r = kernel.len() / 2;
    if r == 0 {
        return values.to_vec();
    }
    let mut cur = values.to_vec();
    let stride = [1, dims[0], dims[0] * dims[1]];
    for axis in 0..3 {
        let mut next = vec![0.0; cur.len()];
        let len = dims[axis];
        for (idx, out) in next.iter_mut().enumerate() {
            let i = (idx / stride[axis]) % len;
            let mut s = 0.0;
            for (j, w) in kernel.iter().enumerate() {
                let Some(ii) = (i + j).checked_sub(r).filter(|&ii| ii < len) else {
                    continue;
                };
                s += w * cur[idx - i * stride[axis] + ii * stride[axis]];
            }
            *out = s;
        }
        cur = next;
    }
    cur
}

fn gaussian_kernel(sigma_cells: f64) -> Vec<f64> {
    if sigma_cells <= 0.0 {
        return vec![1.0];
    }
    let r = (2.0 * sigma_cells).ceil() as i64;
    let w: Vec<f64> = (-r..=r)
        .map(|i| (-0.5 * (i as f64 / sigma_cells).powi(2)).exp())
        .collect();
    let s: f64 = w.iter().sum();
    w.into_iter().map(|v| v / s).collect()
}

/// Fit one power level from its accumulated cells.
fn fit_level(
    acc: LevelAcc,
    opts: &CalibrationOptions,
) -> Result<PowerLevelModel, CalibrationError> {
    let trials: u64 = acc.cells.values().map(|c| c.n).sum();
    let n_reads: u64 = acc.cells.values().map(|c| c.k).sum();
    let tx = acc.tx_sum / trials.max(1) as f64;
    let tx_shown = (tx * 10.0).round() / 10.0;
    if n_reads == 0 {
        return Err(CalibrationError::NoReads {
            tx_power_dbm: tx_shown,
            trials: trials as usize,
        });
    }
    let cell = opts.cell_m;
    let kappa = opts.prior_strength;
    let mean_pos = |sum: &[f64; 3], n: u64| sum.map(|s| s / n.max(1) as f64);

    // (a) Backbone, on the cells at their trials' mean position.
    let data: Vec<(Vector5<f64>, f64, f64)> = acc
        .cells
        .values()
        .filter(|c| c.n > 0)
        .map(|c| {
            let (d, cs) = polar(&mean_pos(&c.pos_sum, c.n));
            (logistic_features(d, cs), c.n as f64, c.k as f64)
        })
        .collect();
    let logistic = fit_logistic(&data);

    // RSSI fit: least squares with a tiny ridge.
    let (rssi_fit, rssi_sd) = if acc.m >= 8 {
        let mut ata = acc.ata;
        for j in 0..4 {
            ata[(j, j)] += 1e-9 * (1.0 + ata[(j, j)]);
        }
        match ata.cholesky().map(|c| c.solve(&acc.atb)) {
            Some(c) if c.iter().all(|v| v.is_finite()) => {
                // RSS = Σv² − 2 cᵀ Aᵀb + cᵀ AᵀA c.
                let rss = (acc.btb - 2.0 * c.dot(&acc.atb) + c.dot(&(acc.ata * c))).max(0.0);
                let sd = (rss / (acc.m - 4) as f64).sqrt().max(1.0);
                (Some([c[0], c[1], c[2], c[3]]), sd)
            }
            _ => (None, 0.0),
        }
    } else {
        (None, 0.0)
    };

    // Grid over the cells with trials.
    let mut lo = [i64::MAX; 3];
    let mut hi = [i64::MIN; 3];
    for key in acc.cells.keys() {
        for a in 0..3 {
            lo[a] = lo[a].min(key[a]);
            hi[a] = hi[a].max(key[a]);
        }
    }
    let dims = [0, 1, 2].map(|a| usize::try_from(hi[a] - lo[a] + 1).unwrap_or(usize::MAX));
    let cells = dims
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|&c| c <= MAX_CELLS)
        .ok_or(CalibrationError::GridTooLarge {
            tx_power_dbm: tx_shown,
            dims,
            cell_m: cell,
            max: MAX_CELLS,
        })?;
    let mut level = PowerLevelModel {
        tx_power_dbm: tx,
        origin: [0, 1, 2].map(|a| lo[a] as f64 * cell),
        dims,
        p: vec![0.0; cells],
        n: vec![0; cells],
        k: vec![0; cells],
        rssi_mean: vec![f32::NAN; cells],
        logistic,
        rssi_fit,
        rssi_sd,
        trials,
        reads: n_reads,
    };
    let mut resid_sum = vec![0.0; cells];
    let mut resid_n = vec![0.0; cells];
    for (key, c) in &acc.cells {
        let i = [0, 1, 2].map(|a| (key[a] - lo[a]) as usize);
        let j = level.index(i);
        level.n[j] = u32::try_from(c.n).unwrap_or(u32::MAX);
        level.k[j] = u32::try_from(c.k).unwrap_or(u32::MAX).min(level.n[j]);
        if c.rssi_n > 0
            && let Some(fit) = level.rssi_backbone(&mean_pos(&c.rssi_pos_sum, c.rssi_n))
        {
            resid_sum[j] = c.rssi_sum - c.rssi_n as f64 * fit;
            resid_n[j] = c.rssi_n as f64;
        }
    }

    // (b) Pooling, (c) shrinkage.
    let kernel = gaussian_kernel(opts.smoothing_sigma_cells);
    let n_f: Vec<f64> = level.n.iter().map(|&v| f64::from(v)).collect();
    let k_f: Vec<f64> = level.k.iter().map(|&v| f64::from(v)).collect();
    let n_s = smooth(&n_f, dims, &kernel);
    let k_s = smooth(&k_f, dims, &kernel);
    let r_s = smooth(&resid_sum, dims, &kernel);
    let m_s = smooth(&resid_n, dims, &kernel);
    for iz in 0..dims[2] {
        for iy in 0..dims[1] {
            for ix in 0..dims[0] {
                let i = [ix, iy, iz];
                let j = level.index(i);
                let c = level.cell_centre(cell, i);
                let p_fit = level.p_backbone(&c);
                let p = (k_s[j] + kappa * p_fit) / (n_s[j] + kappa);
                level.p[j] = p.clamp(0.0, 1.0) as f32;
                if m_s[j] > 1e-9
                    && let Some(fit) = level.rssi_backbone(&c)
                {
                    level.rssi_mean[j] = (fit + r_s[j] / (m_s[j] + kappa)) as f32;
                }
            }
        }
    }
    Ok(level)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_preserves_mass_inside() {
        let dims = [7, 7, 7];
        let mut v = vec![0.0; 343];
        v[3 + 7 * (3 + 7 * 3)] = 1.0;
        let s = smooth(&v, dims, &gaussian_kernel(1.0));
        let total: f64 = s.iter().sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        assert!(s[3 + 7 * (3 + 7 * 3)] > s[4 + 7 * (3 + 7 * 3)]);
    }

    #[test]
    fn logistic_recovers_coefficients() {
        // p = σ(1 - 2 d) on a deterministic design with exact frequencies.
        let data: Vec<_> = (0..40)
            .map(|i| {
                let d = 0.1 + 0.05 * i as f64;
                let n = 1000.0;
                let k = (sigmoid(1.0 - 2.0 * d) * n).round();
                (logistic_features(d, 1.0), n, k)
            })
            .collect();
        let b = fit_logistic(&data);
        let pred = |d: f64| sigmoid(Vector5::from(b).dot(&logistic_features(d, 1.0)));
        for d in [0.2, 0.7, 1.5] {
            assert!((pred(d) - sigmoid(1.0 - 2.0 * d)).abs() < 0.01, "{d}");
        }
    }

    #[test]
    fn interpolation_hits_cell_centres() {
        let mut l = PowerLevelModel::backbone_only(12.0, [0.0; 5], 1.0);
        l.dims = [2, 1, 1];
        l.p = vec![0.2, 0.6];
        l.n = vec![0, 0];
        l.k = vec![0, 0];
        l.rssi_mean = vec![f32::NAN; 2];
        let at = |x: f64| l.p_at(1.0, &[x, 0.5, 0.5]);
        assert!((at(0.5) - 0.2).abs() < 1e-6);
        assert!((at(1.0) - 0.4).abs() < 1e-6);
        assert!((at(1.5) - 0.6).abs() < 1e-6);
        assert!((at(0.1) - 0.2).abs() < 1e-6, "clamped near the face");
        assert!((at(3.0) - 0.5).abs() < 1e-6, "backbone outside: σ(0)");
    }
}
