//! A dense lookup table of a [`ReadModel`] in the antenna frame, for the
//! filters' inner loop: `ln p`, `ln (1 - p)` and the RSSI Gaussian per cell.
//!
//! `p` is clamped to `[p_floor, p_ceil]`: a read where the model says it is
//! impossible (a multipath reflection, a mislabelled round) then costs a
//! bounded `ln p_floor` instead of ruling the position out, and a missed
//! read where it is certain costs `ln (1 - p_ceil)`. This is the robust
//! mixture `p' = p_floor + (p_ceil - p_floor) p`, in effect.

use nalgebra::Point3;
use rayon::prelude::*;

use crate::model::ReadModel;

/// Lookup table of one transmit-power level.
#[derive(Clone, Debug)]
pub struct Lut {
    origin: f32,
    inv_cell: f32,
    n: usize,
    /// Per cell: `[ln p, ln(1-p), rssi mean, 1/sd^2, ln sd]`.
    cells: Vec<[f32; 5]>,
    far: [f32; 5],
}

/// How to build the tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LutOptions {
    /// Cell size, m.
    pub cell_m: f64,
    /// Smallest probability used.
    pub p_floor: f64,
    /// Largest probability used.
    pub p_ceil: f64,
    /// Multiplies the model's probability before clamping (read
    /// efficiency of a crowded scan against a one-tag calibration).
    pub efficiency: f64,
    /// Cap on the table's half-size, m.
    pub max_half_size_m: f64,
}

impl Default for LutOptions {
    fn default() -> Self {
        LutOptions {
            cell_m: 0.05,
            p_floor: 0.01,
            p_ceil: 0.99,
            efficiency: 1.0,
            max_half_size_m: 6.0,
        }
    }
}

impl Lut {
    /// Tabulate `model` at `tx_power_dbm` over the cube `[-R, R]^3`, R the
    /// model's range (capped); outside it `p = p_floor`.
    pub fn build(model: &dyn ReadModel, tx_power_dbm: f64, opts: &LutOptions) -> Self {
        let half = model
            .max_range_m(tx_power_dbm)
            .clamp(0.2, opts.max_half_size_m);
        let cell = opts.cell_m.max(half / 120.0);
        let n = ((2.0 * half / cell).ceil() as usize).max(2);
        let origin = -half;
        let entry = |p: f64, rssi: Option<(f64, f64)>| -> [f32; 5] {
            let p = (p * opts.efficiency).clamp(opts.p_floor, opts.p_ceil);
            let (mu, sd) = rssi.unwrap_or((-70.0, 1e3));
            let sd = sd.max(0.5);
            [
                p.ln() as f32,
                (1.0 - p).ln() as f32,
                mu as f32,
                (1.0 / (sd * sd)) as f32,
                sd.ln() as f32,
            ]
        };
        let cells: Vec<[f32; 5]> = (0..n * n * n)
            .into_par_iter()
            .map(|i| {
                let (ix, iy, iz) = (i % n, (i / n) % n, i / (n * n));
                let c = |k: usize| origin + (k as f64 + 0.5) * cell;
                let p = Point3::new(c(ix), c(iy), c(iz));
                entry(model.p_read(&p, tx_power_dbm), model.rssi(&p, tx_power_dbm))
            })
            .collect();
        Lut {
            origin: origin as f32,
            inv_cell: (1.0 / cell) as f32,
            n,
            cells,
            far: entry(0.0, None),
        }
    }

    /// The cell entry at `p_a` (nearest cell), or the far entry.
    #[inline]
    pub fn at(&self, p_a: [f32; 3]) -> &[f32; 5] {
        let f = |v: f32| ((v - self.origin) * self.inv_cell).floor();
        let (x, y, z) = (f(p_a[0]), f(p_a[1]), f(p_a[2]));
        let n = self.n as f32;
        if x < 0.0 || y < 0.0 || z < 0.0 || x >= n || y >= n || z >= n {
            return &self.far;
        }
        let (x, y, z) = (x as usize, y as usize, z as usize);
        &self.cells[x + self.n * (y + self.n * z)]
    }
}
