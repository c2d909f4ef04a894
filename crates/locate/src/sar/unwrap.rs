//! Step 1 of [`super`]: split every channel into runs along which the
//! phase unwraps, each giving range changes with the offset gone.

use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::Range;

use super::{ReadSet, wrap};

/// A run of reads on one channel along which the phase unwraps safely:
/// between consecutive reads the antenna moves less than a quarter of a
/// phase cycle's worth of range (`k |Δp| < π/2`).
pub(super) struct Segment {
    /// Reads of the run (indices into the read set).
    pub(super) range: Range<usize>,
    /// Range change since the run's first read, m, from the unwrapped phase.
    pub(super) du: Vec<f64>,
}

/// How much of a tag's phase unwraps.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct UnwrapStats {
    /// Reads inside usable runs.
    pub(super) unwrapped: usize,
    /// Usable runs.
    runs: usize,
}

/// Split every channel into unwrappable runs (module doc, step 1). A run is
/// usable with at least 3 reads and an antenna path of at least an eighth
/// of a wavelength.
pub(super) fn unwrap_runs(set: &ReadSet, s: f64) -> (Vec<Segment>, UnwrapStats) {
    let mut out = Vec::new();
    let mut stats = UnwrapStats::default();
    for (f, r) in set.ranges.iter().enumerate() {
        let k = set.k[f];
        // Wavenumber of the range (not the scaled phase) for the length test.
        let min_path = PI / (4.0 * k);
        let mut flush = |run: Range<usize>, psi: &[f64], out: &mut Vec<Segment>| {
            if run.len() < 3 {
                return;
            }
            let p0 = set.pos[run.start];
            let path = run
                .clone()
                .map(|i| (set.pos[i] - p0).norm())
                .fold(0.0, f64::max);
            if path < min_path {
                return;
            }
            stats.unwrapped += run.len();
            stats.runs += 1;
            out.push(Segment {
                range: run,
                du: psi.iter().map(|v| (v - psi[0]) / (s * k)).collect(),
            });
        };
        let mut run_start = r.start;
        let mut psi: Vec<f64> = Vec::new();
        for i in r.clone() {
            if i > run_start {
                let step = k * (set.pos[i] - set.pos[i - 1]).norm();
                if step >= FRAC_PI_2 {
                    flush(run_start..i, &psi, &mut out);
                    run_start = i;
                    psi.clear();
                }
            }
            match psi.last() {
                None => psi.push(set.phase[i]),
                Some(&prev) => {
                    let last = set.phase[i - 1];
                    psi.push(prev + wrap(set.phase[i] - last));
                }
            }
        }
        flush(run_start..r.end, &psi, &mut out);
    }
    (out, stats)
}
