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

/// Lookup table of one transmit-power level, over the box of the antenna
/// frame where the clamped probability is above the floor (outside it
/// every cell would equal the far entry).
#[derive(Clone, Debug)]
pub struct Lut {
    origin: [f32; 3],
    inv_cell: f32,
    dims: [usize; 3],
    /// Per cell: `p` as one byte, 256 steps in logit between the floor and
    /// the ceiling (the hot path: a table of a few hundred kB stays in L2).
    bin: Vec<u8>,
    /// `[ln p, ln(1-p)]` of each code.
    decode: [[f32; 2]; 256],
    /// Per cell: `[rssi mean, 1/sd^2, ln sd]`.
    rssi: Vec<[f32; 3]>,
    far_rssi: [f32; 3],
}

fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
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
    /// Tabulate `model` at `tx_power_dbm`: a coarse scan of the cube
    /// `[-R, R]^3` (R the model's range, capped) finds the box where the
    /// probability exceeds the floor; that box is tabulated at `cell_m`.
    pub fn build(model: &dyn ReadModel, tx_power_dbm: f64, opts: &LutOptions) -> Self {
        let half = model
            .max_range_m(tx_power_dbm)
            .clamp(0.2, opts.max_half_size_m);
        let (l0, l1) = (
            logit(opts.p_floor),
            logit(opts.p_ceil.max(opts.p_floor * 1.0001)),
        );
        let entry = |p: f64, rssi: Option<(f64, f64)>| -> (u8, [f32; 3]) {
            let p = (p * opts.efficiency).clamp(opts.p_floor, opts.p_ceil);
            let code = ((logit(p) - l0) / (l1 - l0) * 255.0)
                .round()
                .clamp(0.0, 255.0) as u8;
            let (mu, sd) = rssi.unwrap_or((-70.0, 1e3));
            let sd = sd.max(0.5);
            (code, [mu as f32, (1.0 / (sd * sd)) as f32, sd.ln() as f32])
        };
        let mut decode = [[0f32; 2]; 256];
        for (c, d) in decode.iter_mut().enumerate() {
            let lg = l0 + (l1 - l0) * c as f64 / 255.0;
            let p = 1.0 / (1.0 + (-lg).exp());
            *d = [p.ln() as f32, (1.0 - p).ln() as f32];
        }
        // Coarse scan for the support.
        let cc = (4.0 * opts.cell_m).max(half / 40.0);
        let nc = ((2.0 * half / cc).ceil() as usize).max(2);
        let above: Vec<Option<[f64; 3]>> = (0..nc * nc * nc)
            .into_par_iter()
            .map(|i| {
                let c = |k: usize| -half + (k as f64 + 0.5) * cc;
                let p = [c(i % nc), c((i / nc) % nc), c(i / (nc * nc))];
                let v =
                    model.p_read(&Point3::new(p[0], p[1], p[2]), tx_power_dbm) * opts.efficiency;
                (v > opts.p_floor).then_some(p)
            })
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in above.iter().flatten() {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] - cc);
                hi[k] = hi[k].max(p[k] + cc);
            }
        }
        if lo[0] > hi[0] {
            // Nothing above the floor: a one-cell table.
            lo = [0.0; 3];
            hi = [opts.cell_m; 3];
        }
        // At most about 160 cells along an axis (4 M cells): a long-range
        // reader gets coarser cells rather than a table of gigabytes.
        let widest = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        let cell = opts.cell_m.max(1e-3).max(widest / 160.0);
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell).ceil() as usize).max(1));
        let total = dims[0] * dims[1] * dims[2];
        let cells: Vec<(u8, [f32; 3])> = (0..total)
            .into_par_iter()
            .map(|i| {
                let (ix, iy, iz) = (
                    i % dims[0],
                    (i / dims[0]) % dims[1],
                    i / (dims[0] * dims[1]),
                );
                let c = |k: usize, j: usize| lo[k] + (j as f64 + 0.5) * cell;
                let p = Point3::new(c(0, ix), c(1, iy), c(2, iz));
                entry(model.p_read(&p, tx_power_dbm), model.rssi(&p, tx_power_dbm))
            })
            .collect();
        let (_, far_rssi) = entry(0.0, None);
        Lut {
            origin: lo.map(|v| v as f32),
            inv_cell: (1.0 / cell) as f32,
            dims,
            bin: cells.iter().map(|c| c.0).collect(),
            decode,
            rssi: cells.iter().map(|c| c.1).collect(),
            far_rssi,
        }
    }

    /// The index of the cell holding `p_a`, or `None` outside the table.
    #[inline]
    pub fn index(&self, p_a: [f32; 3]) -> Option<usize> {
        let x = (p_a[0] - self.origin[0]) * self.inv_cell;
        let y = (p_a[1] - self.origin[1]) * self.inv_cell;
        let z = (p_a[2] - self.origin[2]) * self.inv_cell;
        // Truncating casts: negative and NaN inputs fail the bounds test.
        let (xi, yi, zi) = (x as i32, y as i32, z as i32);
        if x < 0.0
            || y < 0.0
            || z < 0.0
            || xi >= self.dims[0] as i32
            || yi >= self.dims[1] as i32
            || zi >= self.dims[2] as i32
        {
            return None;
        }
        Some(xi as usize + self.dims[0] * (yi as usize + self.dims[1] * zi as usize))
    }

    /// `[ln p, ln(1-p)]` of a cell (`None`: outside, the floor).
    #[inline]
    pub fn bin_at(&self, i: Option<usize>) -> [f32; 2] {
        match i {
            Some(i) => self.decode[self.bin[i] as usize],
            None => self.decode[0],
        }
    }

    /// `[rssi mean, 1/sd^2, ln sd]` at `p_a`.
    #[inline]
    pub fn rssi_at(&self, i: Option<usize>) -> [f32; 3] {
        match i {
            Some(i) => self.rssi[i],
            None => self.far_rssi,
        }
    }

    /// The box of the antenna frame the table covers (outside: the floor).
    pub fn extent(&self) -> ([f64; 3], [f64; 3]) {
        let lo = self.origin.map(f64::from);
        let c = 1.0 / f64::from(self.inv_cell);
        (lo, [0, 1, 2].map(|k| lo[k] + self.dims[k] as f64 * c))
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.bin.len()
    }

    /// True when the table is empty (never: at least one cell).
    pub fn is_empty(&self) -> bool {
        self.bin.is_empty()
    }
}
