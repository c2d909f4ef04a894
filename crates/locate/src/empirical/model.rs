//! The learned model of [`super`] and its queries: the grid of one power
//! level with its parametric backbone, trilinear interpolation, range, and
//! the model.json format.

use std::collections::HashSet;

use nalgebra::{Point3, Vector4, Vector5};
use serde::{Deserialize, Serialize};

use super::{FORMAT_VERSION, MAX_CELLS, MAX_SEARCH_RANGE_M, MIN_DISTANCE_M, RANGE_P};
use crate::model::ReadModel;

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
pub(super) fn polar(p: &[f64; 3]) -> (f64, f64) {
    let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        .sqrt()
        .max(MIN_DISTANCE_M);
    (d, (p[2] / d).clamp(-1.0, 1.0))
}

pub(super) fn logistic_features(d: f64, c: f64) -> Vector5<f64> {
    Vector5::new(1.0, d.ln(), c, c * c, d)
}

pub(super) fn rssi_features(d: f64, c: f64) -> Vector4<f64> {
    Vector4::new(1.0, d.ln(), c, c * c)
}

pub(super) fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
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

    pub(super) fn index(&self, i: [usize; 3]) -> usize {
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
        // The physical ranges of docs/FORMATS.md ("Physical ranges").
        if !self.tx_power_dbm.is_finite() {
            return Err(at("tx_power_dbm is not a finite number".into()));
        }
        if !(-40.0..=50.0).contains(&self.tx_power_dbm) {
            return Err(at(format!(
                "tx_power_dbm = {} is outside -40..50 dBm",
                self.tx_power_dbm
            )));
        }
        if self.origin.iter().any(|v| !v.is_finite()) {
            return Err(at("origin has a non-finite value".into()));
        }
        if self.origin.iter().any(|v| v.abs() > 1e4) {
            return Err(at(format!(
                "origin {:?} is more than 10 km from the antenna",
                self.origin
            )));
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
        if let Some(j) = self
            .rssi_mean
            .iter()
            // Smoothed and extrapolated from the reads (up to the
            // antenna), so it may pass a measured RSSI's -120..0 dBm by
            // tens of dB; calibrate's own fits do (+3 dBm near the antenna).
            .position(|v| !v.is_nan() && !(-200.0..=50.0).contains(v))
        {
            return Err(at(format!(
                "rssi_mean[{j}] = {} is outside -200..50 dBm (null where no read is near)",
                self.rssi_mean[j]
            )));
        }
        // Fitted coefficients of logits and dB: beyond 1e4 is no fit.
        let coef_ok = |v: &f64| v.is_finite() && v.abs() <= 1e4;
        if !self.logistic.iter().all(coef_ok) {
            return Err(at(
                "logistic has a non-finite coefficient or one beyond 1e4".into(),
            ));
        }
        if self.rssi_fit.is_some_and(|c| !c.iter().all(coef_ok)) {
            return Err(at(
                "rssi_fit has a non-finite coefficient or one beyond 1e4".into(),
            ));
        }
        if !(self.rssi_sd.is_finite() && (0.0..=100.0).contains(&self.rssi_sd)) {
            return Err(at(format!(
                "rssi_sd = {} must be within 0..100 dB",
                self.rssi_sd
            )));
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
    /// A UTF-8 byte-order mark is skipped; an empty file (or only white
    /// space) says so.
    pub fn from_json(bytes: &[u8], name: &str) -> Result<Self, String> {
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        if bytes.iter().all(u8::is_ascii_whitespace) {
            return Err(format!(
                "{name}: the file is empty. Fix: write the model with `tagtwin calibrate --out {name}`, or leave --model out for the analytic model"
            ));
        }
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
        if !(self.cell_m.is_finite() && self.cell_m > 0.0 && self.cell_m <= 10.0) {
            return Err(format!("cell_m = {} must be within (0, 10] m", self.cell_m));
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
pub(super) fn level_key(tx_dbm: f64) -> i64 {
    (tx_dbm * 2.0).round() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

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
