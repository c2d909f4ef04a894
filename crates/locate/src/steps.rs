//! Per-tag evidence for the Bayesian filters: the rounds near a tag, each a
//! read or a non-read (with the RSSI of reads), merged into steps of
//! nearly the same antenna pose (binomial counts), and the search region.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use tagtwin_core::TagId;

use crate::rounds::RoundTable;

/// An axis-aligned search box in `W`; an axis with zero extent is fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Minimum corner, m.
    pub min: Vector3<f64>,
    /// Maximum corner, m.
    pub max: Vector3<f64>,
}

impl Region {
    /// A region from `[xmin, ymin, zmin, xmax, ymax, zmax]`.
    pub fn from_array(a: [f64; 6]) -> Self {
        Region {
            min: Vector3::new(a[0], a[1], a[2]),
            max: Vector3::new(a[3], a[4], a[5]),
        }
    }

    /// Intersection, or `None` when empty.
    pub fn intersect(&self, o: &Region) -> Option<Region> {
        let min = self.min.sup(&o.min);
        let max = self.max.inf(&o.max);
        (min.x <= max.x && min.y <= max.y && min.z <= max.z).then_some(Region { min, max })
    }

    /// Distance from `p` to the box (0 inside).
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        let d = (self.min - p).sup(&(p - self.max)).sup(&Vector3::zeros());
        d.norm()
    }

    /// Clamp a point into the box.
    pub fn clamp(&self, p: &Vector3<f64>) -> Vector3<f64> {
        p.sup(&self.min).inf(&self.max)
    }

    /// Extent per axis.
    pub fn size(&self) -> Vector3<f64> {
        self.max - self.min
    }
}

/// Rounds of one antenna pose bin, as binomial counts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Rotation rows and translation of `T_AW` (world to antenna), f32 for
    /// the hot loop: `p_a = R · p_w + t`.
    pub r: [[f32; 3]; 3],
    /// Translation of `T_AW`.
    pub t: [f32; 3],
    /// Rounds (trials).
    pub n: u32,
    /// Reads (successes).
    pub k: u32,
    /// Reads with RSSI.
    pub n_rssi: u32,
    /// Sum of RSSI of those reads, dBm.
    pub s1: f64,
    /// Sum of squared RSSI.
    pub s2: f64,
    /// Index of the transmit-power level (lookup table) of these rounds.
    pub level: u16,
    /// Antenna position in `W` (of the first round), m.
    pub pos: [f32; 3],
    /// Power of this step's likelihood (tempering), 1 = plain Bayes.
    pub weight: f32,
}

impl Step {
    /// A step of `n` rounds with `k` reads at antenna pose `T_WA`.
    pub fn with_counts(world_from_antenna: &Isometry3<f64>, level: u16, n: u32, k: u32) -> Self {
        let mut s = Step::new(world_from_antenna, level);
        s.n = n;
        s.k = k.min(n);
        s
    }

    fn new(world_from_antenna: &Isometry3<f64>, level: u16) -> Self {
        let inv = world_from_antenna.inverse();
        let m = inv.rotation.to_rotation_matrix();
        let m = m.matrix();
        let t = inv.translation.vector;
        Step {
            r: [
                [m[(0, 0)] as f32, m[(0, 1)] as f32, m[(0, 2)] as f32],
                [m[(1, 0)] as f32, m[(1, 1)] as f32, m[(1, 2)] as f32],
                [m[(2, 0)] as f32, m[(2, 1)] as f32, m[(2, 2)] as f32],
            ],
            t: [t.x as f32, t.y as f32, t.z as f32],
            n: 0,
            k: 0,
            n_rssi: 0,
            s1: 0.0,
            s2: 0.0,
            level,
            pos: to_f32(&Point3::from(world_from_antenna.translation.vector)),
            weight: 1.0,
        }
    }

    /// The tag position `p_w` in this step's antenna frame.
    #[inline]
    pub fn to_antenna(&self, p: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + self.t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + self.t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + self.t[2],
        ]
    }
}

/// Quantized antenna position, boresight and power level: rounds with the
/// same key are one step.
type PoseKey = (i64, i64, i64, i64, i64, i64, u16);

/// How rounds are merged into steps: rounds whose antenna positions fall
/// in the same cube and whose boresights agree to about the angle are one
/// step, at their mean pose. The default 20 cm / 20 deg cuts the steps of
/// the simulated rack walk four-fold against 10 cm / 10 deg with the mean
/// error unchanged (0.34 m): a tag's read probability changes over tens of
/// centimetres, not over the 1 cm the reader moves per round.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOptions {
    /// Antenna positions within the same cube of this side are merged, m.
    pub merge_position_m: f64,
    /// Boresights within about this angle are merged, degrees.
    pub merge_angle_deg: f64,
}

impl Default for StepOptions {
    fn default() -> Self {
        StepOptions {
            merge_position_m: 0.2,
            merge_angle_deg: 20.0,
        }
    }
}

/// Per-tag evidence.
#[derive(Clone, Debug, Default)]
pub struct TagSteps {
    /// Steps, in order of their first round.
    pub steps: Vec<Step>,
    /// Reads in all steps.
    pub reads: u32,
    /// Rounds in all steps.
    pub rounds: u32,
}

/// Rounds grouped by antenna pose, once for all tags: every tag of a scan
/// sees the same rounds, only its reads differ.
#[derive(Clone, Debug, Default)]
pub struct PoseBins {
    /// Bin of each round (`u32::MAX`: no pose or no table level).
    pub round_bin: Vec<u32>,
    /// One step per bin at the bin's mean antenna pose, with `n` = its
    /// rounds and no reads.
    pub bins: Vec<Step>,
}

/// Group the rounds of `table` into pose bins (`opts`); `level_of` maps a
/// round's transmit power to a lookup-table level.
pub fn pose_bins(
    table: &RoundTable,
    opts: &StepOptions,
    level_of: &dyn Fn(f64) -> Option<u16>,
) -> PoseBins {
    let qp = opts.merge_position_m.max(1e-6);
    let qa = opts.merge_angle_deg.to_radians().max(1e-6);
    let mut index: HashMap<PoseKey, usize> = HashMap::new();
    // Per bin: position sum, quaternion sum (hemisphere of the first), count, level.
    let mut acc: Vec<(Vector3<f64>, nalgebra::Vector4<f64>, u32, u16)> = Vec::new();
    let mut round_bin = vec![u32::MAX; table.rounds.len()];
    for (ri, round) in table.rounds.iter().enumerate() {
        let Some(wa) = round.world_from_antenna else {
            continue;
        };
        let Some(level) = level_of(round.tx_power_dbm) else {
            continue;
        };
        let pos = wa.translation.vector;
        let b = wa.rotation * Vector3::z();
        let key = (
            (pos.x / qp).round() as i64,
            (pos.y / qp).round() as i64,
            (pos.z / qp).round() as i64,
            (b.x / qa).round() as i64,
            (b.y / qa).round() as i64,
            (b.z / qa).round() as i64,
            level,
        );
        let bi = *index.entry(key).or_insert_with(|| {
            acc.push((Vector3::zeros(), nalgebra::Vector4::zeros(), 0, level));
            acc.len() - 1
        });
        let a = &mut acc[bi];
        let mut q = wa.rotation.into_inner().coords;
        if a.2 > 0 && q.dot(&a.1) < 0.0 {
            q = -q;
        }
        a.0 += pos;
        a.1 += q;
        a.2 += 1;
        round_bin[ri] = bi as u32;
    }
    let bins = acc
        .iter()
        .map(|(ps, qs, n, level)| {
            let q = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::from(*qs));
            let t = nalgebra::Translation3::from(ps / f64::from(*n));
            Step::with_counts(&Isometry3::from_parts(t, q), *level, *n, 0)
        })
        .collect();
    PoseBins { round_bin, bins }
}

/// The evidence of `tag`: the pose bins whose antenna is within `range_m`
/// of `region` (farther rounds cannot have read it), with the tag's reads.
pub fn tag_steps(
    bins: &PoseBins,
    table: &RoundTable,
    tag: TagId,
    region: &Region,
    range_m: f64,
) -> TagSteps {
    let mut k = vec![0u32; bins.bins.len()];
    let mut rssi: Vec<(u32, f64, f64)> = vec![(0, 0.0, 0.0); bins.bins.len()];
    for (ri, r) in table
        .reads_of_tag
        .get(tag.0 as usize)
        .map_or(&[][..], |v| &v[..])
    {
        let Some(&b) = bins.round_bin.get(*ri as usize) else {
            continue;
        };
        if b == u32::MAX {
            continue;
        }
        k[b as usize] += 1;
        if let Some(v) = r {
            let e = &mut rssi[b as usize];
            e.0 += 1;
            e.1 += v;
            e.2 += v * v;
        }
    }
    let mut out = TagSteps::default();
    for (i, bin) in bins.bins.iter().enumerate() {
        let p = Vector3::new(
            f64::from(bin.pos[0]),
            f64::from(bin.pos[1]),
            f64::from(bin.pos[2]),
        );
        if region.distance(&p) > range_m {
            continue;
        }
        let mut s = *bin;
        s.k = k[i];
        (s.n_rssi, s.s1, s.s2) = rssi[i];
        out.rounds += s.n;
        out.reads += s.k;
        out.steps.push(s);
    }
    out
}

/// The default search region of a tag: the robust intersection of the
/// boxes `antenna ± range` of the rounds that read it (the 10th and 90th
/// percentiles of the bounds, so a few long-range multipath reads do not
/// empty it), grown by `margin_m`, intersected with `limit`. `None` when the
/// tag was never read.
pub fn default_region(
    table: &RoundTable,
    tag: TagId,
    range_m: f64,
    margin_m: f64,
    limit: Option<&Region>,
) -> Option<Region> {
    let reads = table.reads_of_tag.get(tag.0 as usize)?;
    let pts: Vec<Vector3<f64>> = reads
        .iter()
        .filter_map(|(ri, _)| table.rounds.get(*ri as usize)?.world_from_antenna)
        .map(|wa| wa.translation.vector)
        .collect();
    if pts.is_empty() {
        return None;
    }
    let mut min = Vector3::zeros();
    let mut max = Vector3::zeros();
    for ax in 0..3 {
        let mut v: Vec<f64> = pts.iter().map(|p| p[ax]).collect();
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        // Lower bound: max over reads of (a - R); robustly, a high percentile.
        min[ax] = q(0.9) - range_m - margin_m;
        max[ax] = q(0.1) + range_m + margin_m;
        if min[ax] > max[ax] {
            let c = 0.5 * (min[ax] + max[ax]);
            min[ax] = c - margin_m;
            max[ax] = c + margin_m;
        }
    }
    let r = Region { min, max };
    match limit {
        Some(l) => r.intersect(l),
        None => Some(r),
    }
}

/// Point in `W` as f32.
#[inline]
pub fn to_f32(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Shrink a region with the *strong* steps (read in at least half of two or
/// more rounds): a tag read that reliably is within `strong_range_m` (the
/// distance where the model's boresight probability falls to 0.1) of the
/// antenna. The box is the robust intersection (10th/90th percentiles) of
/// `antenna ± strong_range_m` over strong steps, grown by `margin_m` and
/// kept inside `region`. With fewer than three strong steps the region is
/// returned unchanged.
pub fn shrink_region(
    steps: &[Step],
    region: &Region,
    strong_range_m: f64,
    margin_m: f64,
) -> Region {
    let strong: Vec<[f32; 3]> = steps
        .iter()
        .filter(|s| s.n >= 2 && 2 * s.k >= s.n)
        .map(|s| s.pos)
        .collect();
    if strong.len() < 3 {
        return *region;
    }
    let mut min = Vector3::zeros();
    let mut max = Vector3::zeros();
    for ax in 0..3 {
        let mut v: Vec<f64> = strong.iter().map(|p| f64::from(p[ax])).collect();
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        min[ax] = q(0.9) - strong_range_m - margin_m;
        max[ax] = q(0.1) + strong_range_m + margin_m;
    }
    Region { min, max }.intersect(region).unwrap_or(*region)
}
