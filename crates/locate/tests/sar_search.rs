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

use tagtwin_core::{AlignOptions, TagEstimate, align_reads};
use tagtwin_locate::sar::{CoarseSearch, PhaseSar, SarConfig};
use tagtwin_locate::{ScanEvidence, localize_all};

/// `sar` on every tag of `scenario` with `seed`, the coarse grids evaluated
/// by `search`.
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
        let mut sc = tagtwin_sim::preset(scenario, seed).unwrap();
        sc.config.map.enabled = false;
        let ds = tagtwin_sim::simulate(&sc, seed, &mut |_| {}).unwrap();
        let reference = rows(&ds, CoarseSearch::Exhaustive);
        let fast = rows(&ds, CoarseSearch::Batched);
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
