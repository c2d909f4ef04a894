//! The reads of one tag as [`super`] works on them: grouped by channel,
//! merged per antenna position, phase scaled to a 2π period, and the
//! channels grouped by the unknown phase offset they share.

use std::ops::Range;

use nalgebra::Vector3;

/// Reads of one tag grouped by channel, in contiguous arrays.
#[derive(Clone, Debug, Default)]
pub(super) struct ReadSet {
    /// Antenna phase centre per read, world frame, m.
    pub(super) pos: Vec<Vector3<f64>>,
    /// Antenna boresight per read (unit, world frame).
    pub(super) bore: Vec<Vector3<f64>>,
    /// Phase scaled to a 2π period, rad.
    pub(super) phase: Vec<f64>,
    /// Read time per entry (the first read of a merged run), s; empty when
    /// a set is built without times (then residuals are ordered per
    /// channel only).
    pub(super) t: Vec<f64>,
    /// Weight: consecutive reads from the same antenna position are merged
    /// into one entry (their circular mean) weighing their resultant length.
    pub(super) w: Vec<f64>,
    /// Total weight.
    pub(super) total_w: f64,
    /// Per channel: its reads.
    pub(super) ranges: Vec<Range<usize>>,
    /// Per channel: wavenumber of the scaled phase, rad/m.
    pub(super) k: Vec<f64>,
    /// Per channel: its offset group. The channels of a group share one
    /// unknown phase offset and are contiguous: by default every channel is
    /// its own group (an offset per channel); once the reader's offsets are
    /// known and subtracted, the known channels share one group (the tag's
    /// own constant).
    pub(super) group: Vec<usize>,
    /// Number of offset groups (`group` takes values `0..n_groups`).
    pub(super) n_groups: usize,
}

impl ReadSet {
    pub(super) fn len(&self) -> usize {
        self.phase.len()
    }

    /// At most `per_channel` reads of each channel, evenly spread.
    pub(super) fn subsample(&self, per_channel: usize) -> ReadSet {
        let mut out = ReadSet {
            k: self.k.clone(),
            group: self.group.clone(),
            n_groups: self.n_groups,
            ..ReadSet::default()
        };
        for r in &self.ranges {
            let n = r.len();
            let m = n.min(per_channel.max(1));
            let start = out.len();
            for j in 0..m {
                let i = r.start + j * n / m;
                out.pos.push(self.pos[i]);
                out.bore.push(self.bore[i]);
                out.phase.push(self.phase[i]);
                if let Some(t) = self.t.get(i) {
                    out.t.push(*t);
                }
                out.w.push(self.w[i]);
                out.total_w += self.w[i];
            }
            out.ranges.push(start..out.len());
        }
        out
    }

    /// The channels of every group, `(group, channels)`, in order.
    pub(super) fn groups(&self) -> impl Iterator<Item = (usize, Range<usize>)> + '_ {
        let mut start = 0;
        std::iter::from_fn(move || {
            if start >= self.group.len() {
                return None;
            }
            let g = self.group[start];
            let mut end = start + 1;
            while end < self.group.len() && self.group[end] == g {
                end += 1;
            }
            let out = (g, start..end);
            start = end;
            Some(out)
        })
    }

    /// The weighted resultant length a group would have by chance (phases
    /// uniform and independent), summed over groups and scaled like
    /// [`ReadSet::hologram`]: what `H` is for phases that carry no
    /// information. A group of one entry is always coherent (1); for more,
    /// the Rayleigh mean `sqrt(π/4 · Σ w²)`, at most `Σ w`.
    pub(super) fn chance_coherence(&self) -> f64 {
        let mut total = 0.0;
        for (_, chans) in self.groups() {
            let (mut sw, mut sw2, mut n) = (0.0, 0.0, 0usize);
            for f in chans {
                for i in self.ranges[f].clone() {
                    sw += self.w[i];
                    sw2 += self.w[i] * self.w[i];
                    n += 1;
                }
            }
            total += if n <= 1 {
                sw
            } else {
                (std::f64::consts::FRAC_PI_4 * sw2).sqrt().min(sw)
            };
        }
        total / self.total_w.max(1e-300)
    }

    /// Mean cosine between the boresight and the direction to `x`.
    pub(super) fn frontness(&self, x: &Vector3<f64>) -> f64 {
        let mut sum = 0.0;
        for (p, b) in self.pos.iter().zip(&self.bore) {
            let v = x - p;
            let n = v.norm();
            if n > 0.0 {
                sum += b.dot(&v) / n;
            }
        }
        sum / self.len().max(1) as f64
    }
}
