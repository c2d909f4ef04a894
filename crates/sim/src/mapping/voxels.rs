//! Hits summed per voxel in exact integers, so the cloud does not
//! depend on how the work was split: packed voxel keys, sorted runs and
//! their merges.

use super::DepthPoint;

/// Bits per axis of a packed voxel key.
pub(crate) const KEY_BITS: u32 = 21;

/// One voxel's sums: position in grid quanta from the grid's corner,
/// colour, count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Acc {
    key: u64,
    sum: [u64; 3],
    rgb: [u32; 3],
    n: u32,
}

impl Acc {
    /// The mean colour, rounded.
    pub(super) fn colour(&self) -> [u8; 3] {
        self.rgb.map(|s| ((s + self.n / 2) / self.n) as u8)
    }
}

/// One depth point, compact for sorting: its voxel key, its position in
/// grid quanta from the grid's corner, its colour.
#[derive(Clone, Copy, Debug)]
pub(super) struct Rec {
    key: u64,
    pos: [u32; 3],
    rgb: [u8; 3],
}

/// The packed voxel grid over the geometry's bounds: cubes of `1 / inv`
/// from the corner `lo` (below every point that can be cast), positions
/// kept in whole quanta of `quantum_m` from `lo` (exact integer sums, so
/// their order does not matter).
pub(super) struct VoxelGrid {
    pub(super) inv: f64,
    pub(super) lo: [f64; 3],
    pub(super) quantum_m: f64,
}

impl VoxelGrid {
    pub(super) fn record(&self, p: &DepthPoint) -> Rec {
        let mask = (1u64 << KEY_BITS) - 1;
        let rel = [0, 1, 2].map(|a| (p.in_world[a] - self.lo[a]).max(0.0));
        // Non-negative, so truncation is the floor (and the casts saturate).
        let k = rel.map(|r| ((r * self.inv) as u64).min(mask));
        Rec {
            key: (k[0] << (2 * KEY_BITS)) | (k[1] << KEY_BITS) | k[2],
            pos: rel.map(|r| (r / self.quantum_m + 0.5) as u32),
            rgb: p.colour,
        }
    }

    /// Voxel sums of the records, sorted by key.
    pub(super) fn collapse(recs: &mut [Rec]) -> Vec<Acc> {
        recs.sort_unstable_by_key(|r| r.key);
        let mut out: Vec<Acc> = Vec::with_capacity(recs.len() / 2);
        for r in recs.iter() {
            let a = Acc {
                key: r.key,
                sum: r.pos.map(u64::from),
                rgb: r.rgb.map(u32::from),
                n: 1,
            };
            match out.last_mut() {
                Some(last) if last.key == r.key => add(last, &a),
                _ => out.push(a),
            }
        }
        out
    }

    /// The mean position of a voxel, `W`.
    pub(super) fn mean(&self, a: &Acc) -> [f32; 3] {
        let n = f64::from(a.n);
        [0, 1, 2].map(|k| (self.lo[k] + a.sum[k] as f64 / n * self.quantum_m) as f32)
    }
}

/// Sorted voxel lists merged like a binary counter: a new list is merged
/// with the top of the stack while that is no longer than it, so the sizes
/// down the stack at least double and every voxel is copied about
/// `log2(lists)` times. Emptied lists are kept as spare buffers.
#[derive(Default)]
pub(super) struct VoxelStack {
    levels: Vec<Vec<Acc>>,
    spare: Vec<Vec<Acc>>,
}

impl VoxelStack {
    pub(super) fn push(&mut self, mut v: Vec<Acc>) {
        while let Some(top) = self.levels.last() {
            if top.len() > v.len() {
                break;
            }
            let top = self.levels.pop().unwrap_or_default();
            v = self.merged(top, v);
        }
        self.levels.push(v);
    }

    pub(super) fn finish(mut self) -> Vec<Acc> {
        let mut out = self.levels.pop().unwrap_or_default();
        while let Some(v) = self.levels.pop() {
            out = self.merged(v, out);
        }
        out
    }

    /// `a` and `b` merged into the roomiest spare buffer, summing equal
    /// keys; both become spares.
    fn merged(&mut self, a: Vec<Acc>, b: Vec<Acc>) -> Vec<Acc> {
        let roomiest = (0..self.spare.len()).max_by_key(|&i| self.spare[i].capacity());
        let mut out = roomiest.map_or_else(Vec::new, |i| self.spare.swap_remove(i));
        merge_into(&a, &b, &mut out);
        self.spare.extend([a, b]);
        if self.spare.len() > 3
            && let Some(k) = (0..self.spare.len()).min_by_key(|&k| self.spare[k].capacity())
        {
            self.spare.swap_remove(k);
        }
        out
    }
}

/// `a` and `b` (sorted by key) merged into `out`, summing equal keys.
pub(super) fn merge_into(a: &[Acc], b: &[Acc], out: &mut Vec<Acc>) {
    out.clear();
    out.reserve(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].key.cmp(&b[j].key) {
            std::cmp::Ordering::Less => {
                out.push(a[i]);
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                out.push(b[j]);
                j += 1;
            }
            std::cmp::Ordering::Equal => {
                let mut s = a[i];
                add(&mut s, &b[j]);
                out.push(s);
                i += 1;
                j += 1;
            }
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
}

fn add(into: &mut Acc, a: &Acc) {
    for k in 0..3 {
        into.sum[k] += a.sum[k];
        into.rgb[k] += a.rgb[k];
    }
    into.n += a.n;
}
