//! Step 0 and the lobe search of step 4 of [`super`]: the hologram `H(x)`,
//! the per-group offsets it maximises out, and its peaks on a grid (every
//! grid point evaluated point by point, or in blocks by [`super::batch`],
//! as [`CoarseSearch`] says).

use std::f64::consts::TAU;

use nalgebra::Vector3;

use super::batch::Kernel;
use super::{CoarseSearch, ReadSet};
use crate::steps::Region;

impl ReadSet {
    /// `H(x)` of the module doc with sign `s`.
    pub(super) fn hologram(&self, s: f64, x: &Vector3<f64>) -> f64 {
        self.hologram_with(s, x, f64::sin_cos)
    }

    /// [`ReadSet::hologram`] with a polynomial `sin_cos` (error ~5e-5), for
    /// the coarse stages.
    pub(super) fn hologram_fast(&self, s: f64, x: &Vector3<f64>) -> f64 {
        self.hologram_with(s, x, fast_sin_cos)
    }

    /// `Σ_g |Σ_{i∈g} w_i exp(j(phi'_i − s k_f d_i(x)))| / Σ w` over the
    /// offset groups `g` (contiguous runs of channels).
    #[inline]
    fn hologram_with<F: Fn(f64) -> (f64, f64)>(&self, s: f64, x: &Vector3<f64>, sc: F) -> f64 {
        let mut total = 0.0;
        let (mut re, mut im) = (0.0f64, 0.0f64);
        for (f, (r, k)) in self.ranges.iter().zip(&self.k).enumerate() {
            if f > 0 && self.group[f] != self.group[f - 1] {
                total += re.hypot(im);
                (re, im) = (0.0, 0.0);
            }
            let sk = s * k;
            for i in r.clone() {
                let d = (x - self.pos[i]).norm();
                let (sn, cs) = sc(self.phase[i] - sk * d);
                re += self.w[i] * cs;
                im += self.w[i] * sn;
            }
        }
        total += re.hypot(im);
        total / self.total_w.max(1e-300)
    }

    /// Per offset group, the phase of the coherent sum at `x` (the offsets
    /// `c_g`).
    pub(super) fn offsets(&self, s: f64, x: &Vector3<f64>) -> Vec<f64> {
        let mut acc = vec![(0.0f64, 0.0f64); self.n_groups];
        for (f, (r, k)) in self.ranges.iter().zip(&self.k).enumerate() {
            let a = &mut acc[self.group[f]];
            for i in r.clone() {
                let d = (x - self.pos[i]).norm();
                let (sn, cs) = (self.phase[i] - s * k * d).sin_cos();
                a.0 += self.w[i] * cs;
                a.1 += self.w[i] * sn;
            }
        }
        acc.iter().map(|(re, im)| im.atan2(*re)).collect()
    }
}

/// `(sin a, cos a)` to about 5e-5: reduce to `[−π, π]`, Taylor series at
/// `a / 2`, double angle.
fn fast_sin_cos(a: f64) -> (f64, f64) {
    // Round to nearest by the 1.5·2^52 trick (plain adds, which vectorize
    // on baseline x86-64, where `f64::round` is a libm call); exact for
    // |a| < 2^50 rad.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let turns = (a * (1.0 / TAU) + MAGIC) - MAGIC;
    let t = a - TAU * turns;
    let h = 0.5 * t;
    let h2 = h * h;
    let sh = h * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0 * (1.0 - h2 / 72.0))));
    let ch = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0)));
    (2.0 * sh * ch, 1.0 - 2.0 * sh * sh)
}

/// A regular grid over a box: points per axis and spacing.
pub(super) struct Grid {
    min: Vector3<f64>,
    step: Vector3<f64>,
    n: [usize; 3],
}

impl Grid {
    pub(super) fn new(region: &Region, cell: f64) -> Grid {
        let size = region.size();
        let mut n = [1usize; 3];
        let mut step = Vector3::zeros();
        for a in 0..3 {
            if size[a] > 1e-9 {
                n[a] = (size[a] / cell).ceil() as usize + 1;
                step[a] = size[a] / (n[a] - 1) as f64;
            }
        }
        Grid {
            min: region.min,
            step,
            n,
        }
    }

    pub(super) fn count(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    fn point(&self, i: [usize; 3]) -> Vector3<f64> {
        Vector3::new(
            self.min.x + self.step.x * i[0] as f64,
            self.min.y + self.step.y * i[1] as f64,
            self.min.z + self.step.z * i[2] as f64,
        )
    }

    fn index(&self, i: [usize; 3]) -> usize {
        (i[2] * self.n[1] + i[1]) * self.n[0] + i[0]
    }
}

/// The hologram at every point of `grid`, in [`Grid::index`] order.
fn grid_values(set: &ReadSet, s: f64, grid: &Grid, search: CoarseSearch) -> Vec<f64> {
    let mut h = vec![0.0; grid.count()];
    match search {
        CoarseSearch::Exhaustive => {
            for iz in 0..grid.n[2] {
                for iy in 0..grid.n[1] {
                    for ix in 0..grid.n[0] {
                        let i = [ix, iy, iz];
                        h[grid.index(i)] = set.hologram_fast(s, &grid.point(i));
                    }
                }
            }
        }
        CoarseSearch::Batched | CoarseSearch::Pyramid => {
            // Blocks of points in index order (faster than row by row: the
            // fixed-size blocks vectorize fully, and short rows of a small
            // grid would leave lanes empty).
            let kernel = Kernel::new(set, s, grid.min);
            let mut points = Vec::with_capacity(h.len());
            for iz in 0..grid.n[2] {
                for iy in 0..grid.n[1] {
                    for ix in 0..grid.n[0] {
                        points.push(grid.point([ix, iy, iz]));
                    }
                }
            }
            h = kernel.eval_points(&points);
        }
    }
    h
}

/// Evaluate the hologram on a grid; local maxima (face neighbours), best
/// first, at most `keep`.
fn grid_peaks(
    set: &ReadSet,
    s: f64,
    grid: &Grid,
    keep: usize,
    search: CoarseSearch,
) -> Vec<(f64, Vector3<f64>)> {
    let h = grid_values(set, s, grid, search);
    let mut peaks = Vec::new();
    for iz in 0..grid.n[2] {
        for iy in 0..grid.n[1] {
            for ix in 0..grid.n[0] {
                let i = [ix, iy, iz];
                let v = h[grid.index(i)];
                let mut is_max = true;
                for a in 0..3 {
                    for delta in [-1i64, 1] {
                        let j = i[a] as i64 + delta;
                        if j < 0 || j >= grid.n[a] as i64 {
                            continue;
                        }
                        let mut nb = i;
                        nb[a] = j as usize;
                        if h[grid.index(nb)] > v {
                            is_max = false;
                        }
                    }
                }
                if is_max {
                    peaks.push((v, grid.point(i)));
                }
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    peaks.truncate(keep);
    peaks
}

/// The points of a local grid of `2 half + 1` points per free axis around
/// `c`, kept inside `region`, in the order [`local_best`] scans them.
fn local_points(c: &Vector3<f64>, step: f64, half: i64, region: &Region) -> Vec<Vector3<f64>> {
    let size = region.size();
    let free = [size.x > 1e-9, size.y > 1e-9, size.z > 1e-9];
    let r = |a: usize| if free[a] { -half..=half } else { 0..=0 };
    let mut points = Vec::new();
    for dz in r(2) {
        for dy in r(1) {
            for dx in r(0) {
                points.push(
                    region.clamp(&(c + Vector3::new(dx as f64, dy as f64, dz as f64) * step)),
                );
            }
        }
    }
    points
}

/// Hologram peaks over `region` (module doc, step 4): local maxima of a
/// grid at `cell`, each refined on a local grid a quarter of the cell
/// (the best of `5` points per free axis around it, the first in scan
/// order on a tie), best first, at most `keep`.
pub(super) fn hologram_peaks(
    coarse: &ReadSet,
    s: f64,
    region: &Region,
    cell: f64,
    keep: usize,
    search: CoarseSearch,
) -> Vec<(f64, Vector3<f64>)> {
    let grid = Grid::new(region, cell);
    let peaks = grid_peaks(coarse, s, &grid, keep.max(1), search);
    polish_peaks(coarse, s, region, cell, &peaks, search)
}

/// Each of `peaks` (grid points at `cell`) moved to the best point of a
/// local grid a quarter of the cell around it (5 points per free axis,
/// the first in scan order on a tie), best first.
fn polish_peaks(
    coarse: &ReadSet,
    s: f64,
    region: &Region,
    cell: f64,
    peaks: &[(f64, Vector3<f64>)],
    search: CoarseSearch,
) -> Vec<(f64, Vector3<f64>)> {
    let local: Vec<Vec<Vector3<f64>>> = peaks
        .iter()
        .map(|(_, p)| local_points(p, cell / 4.0, 2, region))
        .collect();
    let values: Vec<Vec<f64>> = match search {
        CoarseSearch::Exhaustive => local
            .iter()
            .map(|pts| pts.iter().map(|p| coarse.hologram_fast(s, p)).collect())
            .collect(),
        CoarseSearch::Batched | CoarseSearch::Pyramid => {
            let kernel = Kernel::new(coarse, s, region.min);
            let all: Vec<Vector3<f64>> = local.iter().flatten().copied().collect();
            let h = kernel.eval_points(&all);
            let mut at = 0;
            local
                .iter()
                .map(|pts| {
                    at += pts.len();
                    h[at - pts.len()..at].to_vec()
                })
                .collect()
        }
    };
    let mut mid: Vec<(f64, Vector3<f64>)> = peaks
        .iter()
        .zip(local.iter().zip(&values))
        .map(|((_, c), (pts, hs))| {
            let mut best = (f64::NEG_INFINITY, *c);
            for (p, v) in pts.iter().zip(hs) {
                if *v > best.0 {
                    best = (*v, *p);
                }
            }
            best
        })
        .collect();
    mid.sort_by(|a, b| b.0.total_cmp(&a.0));
    mid
}

/// How [`pyramid_peaks`] narrows the search.
#[derive(Clone, Copy, Debug)]
pub(super) struct Pyramid {
    /// Span of a look, m.
    pub(super) look_m: f64,
    /// Entries kept per look.
    pub(super) per_look: usize,
    /// Entries of the looks in all.
    pub(super) max_entries: usize,
    /// Cell of the looks' grid, m.
    pub(super) cell_m: f64,
    /// Boxes (the best local maxima of the looks' grid) searched at the
    /// fine cell.
    pub(super) boxes: usize,
    /// Half size of a box, m.
    pub(super) box_m: f64,
}

/// [`hologram_peaks`] over a large `region` at the fine `cell` in two
/// stages ([`CoarseSearch::Pyramid`]): the hologram of short looks (see
/// [`ReadSet::looks`]), smooth on the scale of a look's beam, on a grid at
/// `p.cell_m`; then the hologram of `coarse` at `cell` only in a box of
/// `p.box_m` around each of its best `p.boxes` local maxima. `None` when
/// the reads have under 8 looks of two entries, or when the two stages
/// would evaluate as many points as the region's grid at `cell` has (a
/// small region): then the caller searches the whole grid.
pub(super) fn pyramid_peaks(
    full: &ReadSet,
    coarse: &ReadSet,
    s: f64,
    region: &Region,
    cell: f64,
    keep: usize,
    p: &Pyramid,
) -> Option<Vec<(f64, Vector3<f64>)>> {
    let surrogate = Grid::new(region, p.cell_m);
    let per_box = ((2.0 * p.box_m / cell).ceil() + 1.0).powi(3);
    let whole = Grid::new(region, cell).count() as f64;
    if per_box * p.boxes as f64 + surrogate.count() as f64 >= whole {
        return None;
    }
    let looks = full.looks(p.look_m, p.per_look, p.max_entries);
    if looks.n_groups < 8 {
        return None;
    }
    let seeds = grid_peaks(&looks, s, &surrogate, p.boxes, CoarseSearch::Batched);
    let mut peaks: Vec<(f64, Vector3<f64>)> = Vec::new();
    let half = Vector3::repeat(p.box_m);
    for (_, c) in &seeds {
        let area = Region {
            min: c - half,
            max: c + half,
        };
        if let Some(area) = area.intersect(region) {
            let grid = Grid::new(&area, cell);
            peaks.extend(grid_peaks(
                coarse,
                s,
                &grid,
                keep.max(1),
                CoarseSearch::Batched,
            ));
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    // Boxes overlap: one peak per point.
    let mut best: Vec<(f64, Vector3<f64>)> = Vec::new();
    for (h, x) in peaks {
        if best.len() < keep.max(1) && !best.iter().any(|(_, y)| (x - y).norm() < cell / 2.0) {
            best.push((h, x));
        }
    }
    Some(polish_peaks(
        coarse,
        s,
        region,
        cell,
        &best,
        CoarseSearch::Batched,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_sin_cos_is_close() {
        for i in -2000..2000 {
            let a = f64::from(i) * 0.01;
            let (s, c) = fast_sin_cos(a);
            assert!(
                (s - a.sin()).abs() < 1e-4 && (c - a.cos()).abs() < 1e-4,
                "{a}"
            );
        }
    }
}
