//! Issue 14, "Scale": the coarse hologram search of `sar` (step 4 of the
//! module doc) evaluated the fast way ([`CoarseSearch::Batched`], the
//! default) gives every tag the same answer as the point-by-point
//! reference ([`CoarseSearch::Exhaustive`]): the same winning peak (the
//! refined position within 1 mm, so the same lobe), the same sigma and the
//! same flags. Scenes: retail-rack (2π phase, 50 FCC channels, a walk
//! around the rack) and shelf-markers (π phase, 4 ETSI channels, passes in
//! front of a shelf), seed 1 of each (76 tags), with the presets' physics and the
//! estimated trajectory (as `tagtwin bench` runs them), and with
//! [`SarConfig::global_search`] on, so every tag goes through the local and
//! the global lobe search (with the default, most of these tags do anyway:
//! their closed-form result is not coherent enough to be trusted).
#![allow(clippy::unwrap_used)]

use std::sync::OnceLock;

use tagtwin_core::{AlignOptions, TagEstimate, align_reads};
use tagtwin_locate::sar::{CoarseSearch, PhaseSar, SarConfig};
use tagtwin_locate::{ScanEvidence, localize_all};

/// Seed 1 of `scenario` (retail-rack or shelf-markers), simulated once
/// for every test of this file (the rack takes 10-15 s).
fn dataset(scenario: &str) -> &'static tagtwin_sim::Dataset {
    static RACK: OnceLock<tagtwin_sim::Dataset> = OnceLock::new();
    static SHELF: OnceLock<tagtwin_sim::Dataset> = OnceLock::new();
    let cell = if scenario == "retail-rack" {
        &RACK
    } else {
        &SHELF
    };
    cell.get_or_init(|| {
        let mut sc = tagtwin_sim::preset(scenario, 1).unwrap();
        sc.config.map.enabled = false;
        tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap()
    })
}

/// `sar` on every tag of the scan, the coarse grids evaluated by `search`.
fn rows(ds: &tagtwin_sim::Dataset, search: CoarseSearch) -> Vec<TagEstimate> {
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        &AlignOptions::default(),
    );
    let m = PhaseSar::new(SarConfig {
        coarse_search: search,
        global_search: true,
        ..SarConfig::default()
    });
    localize_all(
        &ScanEvidence::new(&ds.reads, None, &ds.device, &al),
        &m,
        &|| {},
    )
}

#[test]
fn batched_search_finds_the_peak_of_the_exhaustive_search_on_every_tag() {
    let mut tags = 0;
    let mut worst: f64 = 0.0;
    let seed = 1;
    for scenario in ["retail-rack", "shelf-markers"] {
        let ds = dataset(scenario);
        let reference = rows(ds, CoarseSearch::Exhaustive);
        let fast = rows(ds, CoarseSearch::Batched);
        assert_eq!(reference.len(), fast.len());
        assert!(
            reference.len() >= 30,
            "{scenario}/{seed}: {} rows",
            reference.len()
        );
        for (r, f) in reference.iter().zip(&fast) {
            let what = format!("{scenario}/{seed} {}", r.epc);
            assert_eq!(r.epc, f.epc, "{what}");
            match (r.position, f.position) {
                (Some(a), Some(b)) => {
                    let d = (a - b).norm();
                    worst = worst.max(d);
                    assert!(d < 1e-3, "{what}: {a:?} vs {b:?} ({d:.2e} m)");
                }
                (None, None) => {}
                (a, b) => panic!("{what}: {a:?} vs {b:?}"),
            }
            match (r.sigma, f.sigma) {
                (Some(a), Some(b)) => {
                    assert!((a - b).norm() <= 1e-3 * a.norm().max(1e-3), "{what}");
                }
                (None, None) => {}
                (a, b) => panic!("{what}: sigma {a:?} vs {b:?}"),
            }
            let kinds = |e: &TagEstimate| {
                e.flags
                    .iter()
                    .map(std::mem::discriminant)
                    .collect::<Vec<_>>()
            };
            assert_eq!(kinds(r), kinds(f), "{what}: {:?} vs {:?}", r.flags, f.flags);
            tags += 1;
        }
    }
    eprintln!("{tags} tags: the same peak, largest difference {worst:.2e} m");
}

/// sar with the global search on the first `limit` tags of `ds`, the whole
/// region's grid capped at `max_points` (8 M: every point at λ/8, the
/// exhaustive search the pyramid stands in for).
fn first_rows(
    ds: &tagtwin_sim::Dataset,
    search: CoarseSearch,
    max_points: usize,
    limit: usize,
) -> Vec<TagEstimate> {
    use rayon::prelude::*;
    use tagtwin_locate::Localizer;
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        &AlignOptions::default(),
    );
    let scan = ScanEvidence::new(&ds.reads, None, &ds.device, &al);
    let m = PhaseSar::new(SarConfig {
        coarse_search: search,
        global_search: true,
        max_coarse_points: max_points,
        ..SarConfig::default()
    });
    (0..scan.n_tags().min(limit))
        .into_par_iter()
        .map(|i| m.localize(&scan.tag(i), &scan))
        .collect()
}

/// The pyramid (surrogate of short looks, then λ/8 in 8 boxes) against
/// the exhaustive λ/8 grid over the whole region: the same refined peak
/// (within 1 mm) on most tags, and on more of them than the default grid
/// (whose cell grows to 15 cm to stay under 60,000 points). Measured
/// (release, 2026-12-25, global search on every tag): same peak as the
/// λ/8 grid on 32/40, 35/40, 33/36, 31/36 tags of retail-rack seeds 1, 2
/// and shelf-markers seeds 1, 2, against 28, 29, 26, 27 for the default
/// grid. Here shelf-markers seed 1 and the first 12 tags of retail-rack
/// seed 1 (the λ/8 grid costs about a second per rack tag).
#[test]
fn pyramid_finds_the_peak_of_the_lambda_8_grid_on_most_tags() {
    let (mut n, mut pyramid, mut grid) = (0, 0, 0);
    let (mut err_pyr, mut err_grid) = (0.0, 0.0);
    for (scenario, limit) in [("shelf-markers", 36), ("retail-rack", 12)] {
        let ds = dataset(scenario);
        let exhaustive = first_rows(ds, CoarseSearch::Batched, 8_000_000, limit);
        let default = first_rows(ds, CoarseSearch::Batched, 60_000, limit);
        let pyr = first_rows(ds, CoarseSearch::Pyramid, 60_000, limit);
        for ((e, d), p) in exhaustive.iter().zip(&default).zip(&pyr) {
            let (Some(e0), Some(d0), Some(p0)) = (e.position, d.position, p.position) else {
                panic!("{scenario} {}: unlocalized", e.epc);
            };
            let t = ds.truth.iter().find(|t| t.epc == e.epc).unwrap().position;
            n += 1;
            pyramid += usize::from((e0 - p0).norm() < 1e-3);
            grid += usize::from((e0 - d0).norm() < 1e-3);
            err_pyr += (p0 - t).norm();
            err_grid += (d0 - t).norm();
        }
    }
    let nf = n as f64;
    eprintln!(
        "{n} tags: the λ/8 grid's peak found by the pyramid on {pyramid}, by the default grid on {grid}; mean error {:.3} vs {:.3} m",
        err_pyr / nf,
        err_grid / nf
    );
    assert_eq!(n, 48);
    // Measured 44 of 48 (92 %) and 36 (75 %).
    assert!(pyramid * 100 >= 80 * n, "pyramid {pyramid} of {n}");
    assert!(pyramid >= grid + 3, "pyramid {pyramid}, grid {grid} of {n}");
}
