//! Issue 14, "Scale": the coarse hologram search of `sar` (step 4 of the
//! module doc) on one rack-like tag, single-threaded, evaluated point by
//! point ([`CoarseSearch::Exhaustive`], the reference), in blocks
//! ([`CoarseSearch::Batched`], the default) and in two stages
//! ([`CoarseSearch::Pyramid`], opt-in).
//! `cargo bench -p tagtwin-locate --bench hologram`.
//!
//! The tag: the retail-rack tag with the most reads (seed 1, the preset's
//! physics: 50 FCC channels hopping, multipath, a 360° walk of two laps
//! around the rack), placed with the estimated trajectory as `localize`
//! places it. Its closed-form result is not coherent, so `sar` searches the
//! box of 0.5 m around it and the whole default region (the antenna box
//! grown by 1.5 m, about 6 x 5.5 x 4.2 m, a grid of about 40,000 points at
//! 15 cm, the cell grown from λ/8 to stay under
//! [`SarConfig::max_coarse_points`]) with about 490 coarse reads, then
//! refines the best peaks with all reads. Cases:
//! - `default_exhaustive`, `default_batched`: the default settings; the
//!   time per tag is the whole `localize` (search, refinement, sigma).
//! - `search_exhaustive`, `search_batched`: the search alone, as near as
//!   the public settings allow: [`SarConfig::max_iterations`] 0 (every
//!   refinement returns its start) and [`SarConfig::global_search`] on;
//!   what is left besides the two grids is unwrapping, the closed-form
//!   start and the sigma, well under a millisecond.
//!
//! The setup prints the reads, channels and both answers once (they are
//! the same: `tests/sar_search.rs` checks that on the 76 tags of seed 1 of retail-rack and shelf-markers).
//!
//! Measured on the 2-core development machine while it was shared (load
//! 4-8, so wall times are inflated about twofold), ms per tag, criterion's
//! median: `default_exhaustive` 750, `default_batched` 258,
//! `search_exhaustive` 706, `search_batched` 116; the same four as CPU time
//! of the thread (from `/proc/thread-self/schedstat`, 8 runs each): 467,
//! 127, 407, 67. The tag: 1706 reads on 50 channels, a global grid of
//! about 42,500 points at 15 cm with 488 coarse reads.
//!
//! With the kernel dispatched at run time (`pulp`, AVX-512 on this
//! machine, 2026-12-25, load 1.5, wall medians, same answers):
//! `default_batched` 171.8 -> 150.6 ms, `search_batched` 57.5 -> 35.3 ms
//! (AVX2 alone: 144.9 and 38.3 ms); the rest of `default_batched` is the
//! refinement with every read in `f64`.
//!
//! Grids evaluated in fixed blocks of 64 arbitrary points instead of row
//! by row (the rows' runtime-length loops vectorized worse, and short rows
//! left lanes empty), 2026-12-25, load 1.5: `search_batched` 34 -> 19.8
//! ms, same answer. `default_pyramid`, `search_pyramid`:
//! [`CoarseSearch::Pyramid`] (opt-in): 118.5 and 10.8 ms, the same answer
//! here (the search stages themselves: looks' grid 0.6 ms, 8 boxes at λ/8
//! 5.3 ms, polish 0.3 ms; the other 4.5 ms of `search_*` is the closed
//! form, sigma, lobe probes and false-alarm test with all 1706 reads).
#![allow(missing_docs)]

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_core::{AlignOptions, align_reads};
use tagtwin_locate::sar::{CoarseSearch, PhaseSar, SarConfig};
use tagtwin_locate::{Localizer, ScanEvidence, group_by_tag};

fn hologram(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut sc = tagtwin_sim::preset("retail-rack", 1).expect("the retail-rack preset");
    sc.config.map.enabled = false;
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).expect("retail-rack simulates");
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        &AlignOptions::default(),
    );
    let groups = group_by_tag(&ds.reads, &al);
    let obs = groups
        .into_iter()
        .max_by_key(|g| g.reads.len())
        .expect("a tag with reads");
    let truth = ds
        .truth
        .iter()
        .find(|t| &t.epc == obs.epc)
        .expect("the tag's truth")
        .position;
    let channels: std::collections::BTreeSet<(u32, i64)> = obs
        .reads
        .iter()
        .filter_map(|(r, _)| Some((r.antenna, (r.frequency_hz? / 1e3).round() as i64)))
        .collect();
    let log = Default::default();
    let none = Default::default();
    let scan = ScanEvidence::new(&log, None, &ds.device, &none);
    let mut g = c.benchmark_group("sar_coarse_search_rack_tag");
    g.sample_size(10);
    for (name, search, search_only) in [
        ("default_exhaustive", CoarseSearch::Exhaustive, false),
        ("default_batched", CoarseSearch::Batched, false),
        ("search_exhaustive", CoarseSearch::Exhaustive, true),
        ("search_batched", CoarseSearch::Batched, true),
        ("default_pyramid", CoarseSearch::Pyramid, false),
        ("search_pyramid", CoarseSearch::Pyramid, true),
    ] {
        let mut cfg = SarConfig {
            coarse_search: search,
            ..SarConfig::default()
        };
        if search_only {
            cfg.max_iterations = 0;
            cfg.global_search = true;
        }
        let m = PhaseSar::new(cfg);
        let t0 = Instant::now();
        let est = pool.install(|| m.localize(&obs, &scan));
        let once_ms = t0.elapsed().as_secs_f64() * 1e3;
        eprintln!(
            "{name}: {} reads, {} channels; position {:?}, error {}; first run {once_ms:.1} ms",
            obs.reads.len(),
            channels.len(),
            est.position.map(|p| [p.x, p.y, p.z]),
            est.position.map_or_else(
                || "unlocalized".into(),
                |p| format!("{:.1} mm", (p - truth).norm() * 1e3)
            ),
        );
        g.bench_function(name, |b| {
            b.iter(|| pool.install(|| m.localize(&obs, &scan)))
        });
    }
    g.finish();
}

criterion_group!(benches, hologram);
criterion_main!(benches);
