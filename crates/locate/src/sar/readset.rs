//! The reads of one tag as [`super`] works on them: grouped by channel,
//! merged per antenna position, phase scaled to a 2π period.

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
    /// Weight: consecutive reads from the same antenna position are merged
    /// into one entry (their circular mean) weighing their resultant length.
    pub(super) w: Vec<f64>,
    /// Total weight.
    pub(super) total_w: f64,
    /// Per channel: its reads.
    pub(super) ranges: Vec<Range<usize>>,
    /// Per channel: wavenumber of the scaled phase, rad/m.
    pub(super) k: Vec<f64>,
}

impl ReadSet {
    pub(super) fn len(&self) -> usize {
        self.phase.len()
    }

    /// At most `per_channel` reads of each channel, evenly spread.
    pub(super) fn subsample(&self, per_channel: usize) -> ReadSet {
        let mut out = ReadSet {
            k: self.k.clone(),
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
                out.w.push(self.w[i]);
                out.total_w += self.w[i];
            }
            out.ranges.push(start..out.len());
        }
        out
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
