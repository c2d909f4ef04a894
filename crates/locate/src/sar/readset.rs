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
    /// Append entry `i` of `src` (its time when `src` has times), adding
    /// its weight to the total; the caller closes the channel's range.
    fn push_from(&mut self, src: &ReadSet, i: usize) {
        self.pos.push(src.pos[i]);
        self.bore.push(src.bore[i]);
        self.phase.push(src.phase[i]);
        if let Some(t) = src.t.get(i) {
            self.t.push(*t);
        }
        self.w.push(src.w[i]);
        self.total_w += src.w[i];
    }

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
                out.push_from(self, i);
            }
            out.ranges.push(start..out.len());
        }
        out
    }

    /// Short looks of the surrogate stage of [`super::CoarseSearch::Pyramid`]:
    /// runs of consecutive entries of one channel (time order) whose antenna
    /// positions stay within `span_m` of the run's first, each its own
    /// offset group, so that the hologram of the looks, `Σ_l |Σ_{i∈l} ..|`,
    /// varies over the angle a look subtends (a look of span `b` at range
    /// `R` resolves about `λ R / 2b`) instead of over the fringes of the
    /// whole aperture. A look of one entry is left out (its magnitude is
    /// the same everywhere); at most `per_look` entries of a look are kept
    /// (its first and last among them, evenly spread), and at most
    /// `max_entries` in all (looks evenly spread over the channels).
    pub(super) fn looks(&self, span_m: f64, per_look: usize, max_entries: usize) -> ReadSet {
        let mut looks: Vec<(usize, Vec<usize>)> = Vec::new();
        for (f, r) in self.ranges.iter().enumerate() {
            let mut i = r.start;
            while i < r.end {
                let mut j = i + 1;
                while j < r.end && (self.pos[j] - self.pos[i]).norm() <= span_m {
                    j += 1;
                }
                if j - i >= 2 {
                    let n = j - i;
                    let m = n.min(per_look.max(2));
                    let pick: Vec<usize> = (0..m).map(|q| i + q * (n - 1) / (m - 1)).collect();
                    looks.push((f, pick));
                }
                i = j;
            }
        }
        let total: usize = looks.iter().map(|(_, l)| l.len()).sum();
        let keep = if total > max_entries.max(2) {
            // Evenly spread looks, each whole.
            let mean = total as f64 / looks.len().max(1) as f64;
            ((max_entries as f64 / mean).floor() as usize).clamp(1, looks.len())
        } else {
            looks.len()
        };
        let mut out = ReadSet::default();
        let n = looks.len();
        for q in 0..keep {
            let (f, pick) = &looks[q * n / keep];
            let start = out.len();
            for &i in pick {
                out.push_from(self, i);
            }
            out.ranges.push(start..out.len());
            out.k.push(self.k[*f]);
            out.group.push(out.group.len());
        }
        out.n_groups = out.group.len();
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Two channels: 10 entries 5 cm apart along x, then one lone entry
    /// 1 m further.
    fn line() -> ReadSet {
        let mut set = ReadSet::default();
        for f in 0..2u8 {
            let start = set.len();
            for i in 0..11 {
                let x = if i < 10 { 0.05 * f64::from(i) } else { 1.5 };
                set.pos.push(Vector3::new(x, f64::from(f), 0.0));
                set.bore.push(Vector3::y());
                set.phase.push(0.1 * f64::from(i));
                set.t.push(f64::from(i));
                set.w.push(1.0);
                set.total_w += 1.0;
            }
            set.ranges.push(start..set.len());
            set.k.push(40.0 + f64::from(f));
            set.group.push(usize::from(f));
        }
        set.n_groups = 2;
        set
    }

    #[test]
    fn looks_split_channels_into_short_runs() {
        let set = line();
        // Within 0.16 m of a look's first entry: 0-15 cm, 20-35 cm, 40-45
        // cm per channel; the lone entry is no look.
        let looks = set.looks(0.16, 8, 1000);
        assert_eq!(looks.n_groups, 6);
        let sizes: Vec<usize> = looks.ranges.iter().map(|r| r.len()).collect();
        assert_eq!(sizes, [4, 4, 2, 4, 4, 2]);
        assert_eq!(looks.k, [40.0, 40.0, 40.0, 41.0, 41.0, 41.0]);
        assert_eq!(looks.group, [0, 1, 2, 3, 4, 5]);
        assert!((looks.total_w - 20.0).abs() < 1e-12);
        // At most 2 per look: the first and the last of each.
        let two = set.looks(0.16, 2, 1000);
        assert_eq!(two.len(), 12);
        assert_eq!(two.pos[1].x, set.pos[3].x);
        // At most 8 entries: two whole looks of 4, evenly spread.
        let few = set.looks(0.16, 8, 8);
        assert!(few.len() <= 8 && few.n_groups == 2, "{}", few.len());
    }
}
