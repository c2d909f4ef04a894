//! Point clouds in `W` (PLY), and their voxel downsampling.
//!
//! Voxels are the cubes `lo + [i v, (i + 1) v) x [j v, (j + 1) v) x [k v,
//! (k + 1) v)` of a grid anchored at the minimum corner `lo` of the finite
//! points' bounding box; a downsampled cloud has one point per occupied
//! voxel, the mean position (and mean colour) of the points in it, in
//! ascending voxel order `(i, j, k)`, so the output does not depend on the
//! order of the input. Points with a non-finite coordinate are dropped.

/// Points with optional per-point colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Positions in `W`, metres.
    pub points: Vec<[f32; 3]>,
    /// RGB per point, when the source has colour (same length as `points`).
    pub colours: Option<Vec<[u8; 3]>>,
}

/// Voxel counts within this fraction below the target stop the search of
/// [`PointCloud::downsample_to`].
const TARGET_LOW: f64 = 0.93;

/// Occupied-voxel counts evaluated by [`PointCloud::downsample_to`] at most.
const MAX_EVALUATIONS: usize = 12;

/// Bits per axis of a packed voxel key.
const KEY_BITS: u32 = 21;

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The colours, when present and as many as the points.
    fn valid_colours(&self) -> Option<&[[u8; 3]]> {
        self.colours
            .as_deref()
            .filter(|c| c.len() == self.points.len())
    }

    /// One point per occupied voxel of side `voxel_m`: the mean position and
    /// the mean colour (rounded) of its points, in ascending voxel order;
    /// points with a non-finite coordinate are dropped. A `voxel_m` that is
    /// not a positive finite number keeps every finite point as it is.
    /// Colours are kept only when there is one per point.
    ///
    /// ```
    /// use tagtwin_core::PointCloud;
    /// // The grid starts at the bounding box's corner (0, 0, 0).
    /// let c = PointCloud {
    ///     points: vec![[0.0, 0.0, 0.0], [0.3, 0.2, 0.0], [1.2, 0.1, 0.0]],
    ///     colours: None,
    /// };
    /// let d = c.voxel_downsample(0.5);
    /// assert_eq!(d.points, vec![[0.15, 0.1, 0.0], [1.2, 0.1, 0.0]]);
    /// ```
    pub fn voxel_downsample(&self, voxel_m: f64) -> PointCloud {
        let colours = self.valid_colours();
        let finite = finite_indices(&self.points);
        if !(voxel_m.is_finite() && voxel_m > 0.0) {
            return PointCloud {
                points: finite.iter().map(|&i| self.points[i]).collect(),
                colours: colours.map(|c| finite.iter().map(|&i| c[i]).collect()),
            };
        }
        let Some(grid) = Grid::new(&self.points, &finite, voxel_m) else {
            return PointCloud {
                points: Vec::new(),
                colours: colours.map(|_| Vec::new()),
            };
        };
        if grid.fits_packed() {
            let keys = finite
                .iter()
                .map(|&i| (grid.packed(&self.points[i]), i))
                .collect();
            average(&self.points, colours, keys)
        } else {
            let keys = finite
                .iter()
                .map(|&i| (grid.index(&self.points[i]), i))
                .collect();
            average(&self.points, colours, keys)
        }
    }

    /// The cloud reduced to at most `max_points` points by
    /// [`voxel_downsample`](Self::voxel_downsample), and the voxel side
    /// used; `None` (and the finite points unchanged) when there are no more
    /// than `max_points` finite points. `max_points == 0` gives an empty
    /// cloud and `None`.
    ///
    /// The voxel side is searched for: a first guess that fills the
    /// bounding box with `max_points` cubes, then steps in `log(voxel)` that
    /// assume a surface (`count ~ 1/v^2`) until the count is bracketed, then
    /// secant steps on `log(count)` against `log(voxel)` kept inside the
    /// bracket (log-space bisection when they fall out), until a count is
    /// within 7 % below `max_points` or 12 counts have been made. The result
    /// is the largest count found that is not above `max_points` (twice the
    /// bounding box's extent, one voxel, is always within it). Each count
    /// is one sort of the packed voxel keys.
    pub fn downsample_to(&self, max_points: usize) -> (PointCloud, Option<f64>) {
        let finite = finite_indices(&self.points);
        if max_points == 0 {
            return (
                PointCloud {
                    points: Vec::new(),
                    colours: self.valid_colours().map(|_| Vec::new()),
                },
                None,
            );
        }
        if finite.len() <= max_points {
            return (self.voxel_downsample(f64::NAN), None);
        }
        let (lo, hi) = bounds(&self.points, &finite);
        let dims = [0, 1, 2].map(|a| hi[a] - lo[a]);
        let extent = dims.iter().copied().fold(0.0, f64::max);
        if extent <= 0.0 {
            // Every point at one place.
            return (self.voxel_downsample(1.0), Some(1.0));
        }
        let target = max_points as f64;
        let aim = (TARGET_LOW + 1.0) / 2.0 * target;
        let count = |v: f64| count_voxels(&self.points, &finite, v);
        // (side, count, counted): the best side within the limit so far.
        let mut good = (2.0 * extent, 1usize, false);
        let mut bad: Option<(f64, usize)> = None;
        let spanned: Vec<f64> = dims.iter().copied().filter(|d| *d > 0.0).collect();
        let vol: f64 = spanned.iter().product();
        let mut v = (vol / target).powf(1.0 / spanned.len() as f64).min(extent);
        for _ in 0..MAX_EVALUATIONS {
            let c = count(v);
            if c <= max_points {
                if c > good.1 || !good.2 {
                    good = (v, c, true);
                }
                if c as f64 >= TARGET_LOW * target {
                    break;
                }
            } else if bad.is_none_or(|(bv, _)| v > bv) {
                bad = Some((v, c));
            }
            let (gv, gc, counted) = good;
            v = match bad {
                None => gv * (gc as f64 / aim).sqrt().clamp(0.1, 0.97),
                Some((bv, bc)) => {
                    let guess = if counted && gc > 1 {
                        let slope = (bc as f64 / gc as f64).ln() / (bv / gv).ln();
                        bv * (aim / bc as f64).powf(1.0 / slope)
                    } else {
                        bv * (bc as f64 / aim).sqrt()
                    };
                    let (a, b) = (bv.min(gv), bv.max(gv));
                    if b / a < 1.0 + 1e-6 {
                        break;
                    }
                    let margin = (b / a).powf(0.05);
                    if guess.is_finite() && guess > a * margin && guess < b / margin {
                        guess
                    } else {
                        (a * b).sqrt()
                    }
                }
            };
        }
        let v = good.0;
        (self.voxel_downsample(v), Some(v))
    }
}

/// Indices of the points whose coordinates are all finite.
fn finite_indices(points: &[[f32; 3]]) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| points[i].iter().all(|v| v.is_finite()))
        .collect()
}

/// Bounding box of the finite points, f64.
fn bounds(points: &[[f32; 3]], finite: &[usize]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in finite {
        for a in 0..3 {
            let v = f64::from(points[i][a]);
            lo[a] = lo[a].min(v);
            hi[a] = hi[a].max(v);
        }
    }
    (lo, hi)
}

/// The voxel grid of side `1 / inv` anchored at the bounding box's
/// minimum corner `lo`; `span` is the largest index per axis.
struct Grid {
    inv: f64,
    lo: [f64; 3],
    span: [u64; 3],
}

impl Grid {
    fn new(points: &[[f32; 3]], finite: &[usize], voxel_m: f64) -> Option<Grid> {
        if finite.is_empty() {
            return None;
        }
        let (lo, hi) = bounds(points, finite);
        let inv = 1.0 / voxel_m;
        let span = [0, 1, 2].map(|a| ((hi[a] - lo[a]) * inv).floor() as u64);
        Some(Grid { inv, lo, span })
    }

    /// Voxel index per axis (`x - lo >= 0` for the points the grid was
    /// made from; the float-to-integer cast saturates).
    fn index(&self, p: &[f32; 3]) -> [u64; 3] {
        [0, 1, 2].map(|a| ((f64::from(p[a]) - self.lo[a]) * self.inv).floor() as u64)
    }

    fn fits_packed(&self) -> bool {
        self.span.iter().all(|s| *s < 1 << KEY_BITS)
    }

    fn packed(&self, p: &[f32; 3]) -> u64 {
        let k = self.index(p);
        (k[0] << (2 * KEY_BITS)) | (k[1] << KEY_BITS) | k[2]
    }
}

/// Occupied voxels of side `voxel_m` among the finite points.
fn count_voxels(points: &[[f32; 3]], finite: &[usize], voxel_m: f64) -> usize {
    let Some(grid) = Grid::new(points, finite, voxel_m) else {
        return 0;
    };
    fn distinct<K: Ord>(mut keys: Vec<K>) -> usize {
        keys.sort_unstable();
        keys.dedup();
        keys.len()
    }
    if grid.fits_packed() {
        distinct(finite.iter().map(|&i| grid.packed(&points[i])).collect())
    } else {
        distinct(finite.iter().map(|&i| grid.index(&points[i])).collect())
    }
}

/// Sort `(voxel key, point index)` and average each run of equal keys.
fn average<K: Ord + Copy>(
    points: &[[f32; 3]],
    colours: Option<&[[u8; 3]]>,
    mut keys: Vec<(K, usize)>,
) -> PointCloud {
    keys.sort_unstable();
    let mut out_p = Vec::new();
    let mut out_c = colours.map(|_| Vec::new());
    let mut start = 0;
    while start < keys.len() {
        let mut end = start + 1;
        while end < keys.len() && keys[end].0 == keys[start].0 {
            end += 1;
        }
        let run = &keys[start..end];
        let n = run.len() as f64;
        let mut sum = [0.0f64; 3];
        for &(_, i) in run {
            for a in 0..3 {
                sum[a] += f64::from(points[i][a]);
            }
        }
        out_p.push(sum.map(|s| (s / n) as f32));
        if let (Some(c), Some(oc)) = (colours, out_c.as_mut()) {
            let mut rgb = [0u64; 3];
            for &(_, i) in run {
                for a in 0..3 {
                    rgb[a] += u64::from(c[i][a]);
                }
            }
            let m = run.len() as u64;
            oc.push(rgb.map(|s| ((s + m / 2) / m) as u8));
        }
        start = end;
    }
    PointCloud {
        points: out_p,
        colours: out_c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(points: Vec<[f32; 3]>) -> PointCloud {
        PointCloud {
            points,
            colours: None,
        }
    }

    /// A dense surface: a 10 m x 10 m floor and two 10 m x 3 m walls,
    /// sampled on a jittered 5 mm lattice (a cheap hash for the jitter).
    fn surface(n_side: usize) -> PointCloud {
        let h = |i: u64| {
            let mut z = i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 31)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            ((z >> 40) as f64 / (1u64 << 24) as f64) - 0.5
        };
        let mut points = Vec::new();
        let step = 10.0 / n_side as f64;
        for i in 0..n_side {
            for j in 0..n_side {
                let k = (i * n_side + j) as u64;
                let (x, y) = (i as f64 * step, j as f64 * step);
                points.push([
                    (x + step * h(3 * k)) as f32,
                    (y + step * h(3 * k + 1)) as f32,
                    (0.002 * h(3 * k + 2)) as f32,
                ]);
            }
        }
        for i in 0..n_side {
            for j in 0..(n_side * 3 / 10) {
                let (x, z) = (i as f64 * step, j as f64 * step);
                points.push([x as f32, 0.0, z as f32]);
                points.push([0.0, x as f32, z as f32]);
            }
        }
        cloud(points)
    }

    #[test]
    fn voxel_means_hand_computed() {
        // The grid starts at the box corner (-0.1, 0, 0). Voxel 0.5 along
        // x: -0.1 and 0.1 are in [-0.1, 0.4), 0.6 and 0.7 in [0.4, 0.9);
        // (0.1, 0.6, 0.2) is one up in y (0.6 >= 0.5).
        let c = cloud(vec![
            [0.6, 0.4, 0.2],
            [0.1, 0.1, 0.1],
            [-0.1, 0.0, 0.0],
            [0.7, 0.2, 0.1],
            [0.1, 0.6, 0.2],
        ]);
        let d = c.voxel_downsample(0.5);
        assert_eq!(d.len(), 3);
        let want = [[0.0, 0.05, 0.05], [0.1, 0.6, 0.2], [0.65, 0.3, 0.15]];
        for (p, w) in d.points.iter().zip(want) {
            for a in 0..3 {
                assert!((f64::from(p[a]) - w[a]).abs() < 1e-6, "{p:?} vs {w:?}");
            }
        }
        assert!(d.colours.is_none());
    }

    #[test]
    fn colours_are_averaged_and_rounded() {
        let c = PointCloud {
            points: vec![
                [0.0, 0.0, 0.0],
                [0.01, 0.0, 0.0],
                [0.02, 0.0, 0.0],
                [5.0, 5.0, 5.0],
            ],
            colours: Some(vec![[10, 0, 255], [20, 1, 255], [31, 1, 0], [7, 8, 9]]),
        };
        let d = c.voxel_downsample(0.1);
        assert_eq!(d.len(), 2);
        // (10 + 20 + 31) / 3 = 20.33 -> 20; (0 + 1 + 1) / 3 = 0.67 -> 1;
        // (255 + 255 + 0) / 3 = 170.
        assert_eq!(d.colours, Some(vec![[20, 1, 170], [7, 8, 9]]));
        assert!((d.points[0][0] - 0.01).abs() < 1e-7);
    }

    #[test]
    fn empty_and_non_finite() {
        assert!(PointCloud::default().voxel_downsample(0.1).is_empty());
        let (d, v) = PointCloud::default().downsample_to(10);
        assert!(d.is_empty() && v.is_none());
        let c = PointCloud {
            points: vec![
                [f32::NAN, 0.0, 0.0],
                [0.0, f32::INFINITY, 0.0],
                [1.0, 1.0, 1.0],
                [1.01, 1.0, 1.0],
            ],
            colours: Some(vec![[1, 1, 1], [2, 2, 2], [3, 3, 3], [5, 5, 5]]),
        };
        let d = c.voxel_downsample(0.1);
        assert_eq!(d.len(), 1);
        assert_eq!(d.colours, Some(vec![[4, 4, 4]]));
        // Only NaN: nothing left.
        assert!(cloud(vec![[f32::NAN; 3]]).voxel_downsample(0.1).is_empty());
        // Under the limit: the finite points, unchanged, and no voxel.
        let (d, v) = c.downsample_to(5);
        assert_eq!(v, None);
        assert_eq!(d.points, vec![[1.0, 1.0, 1.0], [1.01, 1.0, 1.0]]);
        // A bad voxel size keeps the finite points.
        assert_eq!(c.voxel_downsample(0.0).len(), 2);
        assert_eq!(c.voxel_downsample(f64::NAN).len(), 2);
        // Zero points allowed.
        let (d, v) = c.downsample_to(0);
        assert!(d.is_empty() && v.is_none());
    }

    #[test]
    fn far_apart_points_use_the_wide_keys() {
        // 1 mm voxels over 10 km: more than 2^21 voxels per axis.
        let c = cloud(vec![
            [0.0, 0.0, 0.0],
            [0.0002, 0.0, 0.0],
            [10_000.0, 0.0, 0.0],
        ]);
        let d = c.voxel_downsample(0.001);
        assert_eq!(d.len(), 2);
        assert!((d.points[0][0] - 0.0001).abs() < 1e-9);
        assert_eq!(d.points[1][0], 10_000.0);
        assert_eq!(count_voxels(&c.points, &[0, 1, 2], 0.001), 2);
    }

    #[test]
    fn max_points_respected_and_close() {
        let c = surface(400);
        assert!(c.len() > 250_000);
        for max in [1000, 20_000, 100_000] {
            let (d, v) = c.downsample_to(max);
            let v = v.expect("downsampled");
            assert!(d.len() <= max, "{} > {max}", d.len());
            assert!(
                d.len() as f64 >= 0.7 * max as f64,
                "{} points for max {max} (voxel {v})",
                d.len()
            );
            assert_eq!(d.len(), c.voxel_downsample(v).len());
        }
        // Tiny limits still hold.
        for max in [1, 2, 7, 9] {
            let (d, _) = c.downsample_to(max);
            assert!(d.len() <= max && !d.is_empty(), "{} for {max}", d.len());
        }
    }

    #[test]
    fn deterministic_and_order_independent() {
        let c = surface(120);
        let a = c.downsample_to(5000);
        let b = c.downsample_to(5000);
        assert_eq!(a, b);
        let mut rev = c.clone();
        rev.points.reverse();
        let v = a.1.expect("downsampled");
        let (x, y) = (c.voxel_downsample(v), rev.voxel_downsample(v));
        assert_eq!(x.len(), y.len());
        for (p, q) in x.points.iter().zip(&y.points) {
            for k in 0..3 {
                assert!((p[k] - q[k]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn same_point_many_times() {
        let c = cloud(vec![[1.0, 2.0, 3.0]; 100]);
        let (d, v) = c.downsample_to(10);
        assert_eq!(d.points, vec![[1.0, 2.0, 3.0]]);
        assert!(v.is_some());
    }
}
