//! The reader's per-channel phase offsets, estimated jointly over a scan
//! (`sar::estimate_phase_offsets`): a simulated offset table is recovered,
//! and with it sar localizes tags read under twice per channel, which an
//! offset per channel cannot; phases that carry nothing are flagged, never
//! a confident position.
#![allow(clippy::unwrap_used)]

use std::f64::consts::TAU;

use nalgebra::Vector3;
use tagtwin_core::{AlignOptions, Flag, ReadLog, align_reads};
use tagtwin_locate::sar::{
    OffsetConfig, OffsetEstimate, PhaseSar, SarConfig, estimate_phase_offsets,
};
use tagtwin_locate::steps::Region;
use tagtwin_locate::{ScanEvidence, localize_all};

/// Wrap into (−π, π].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > std::f64::consts::PI { w - TAU } else { w }
}

/// The rack's box with a margin: the search region a user gives (the
/// fixture is known), which keeps these tests fast.
fn rack_region(ds: &tagtwin_sim::Dataset) -> Region {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for t in &ds.truth {
        lo = lo.inf(&t.position);
        hi = hi.sup(&t.position);
    }
    Region {
        min: lo.add_scalar(-0.3),
        max: hi.add_scalar(0.3),
    }
}

fn rack() -> tagtwin_sim::Dataset {
    // The preset's physics (second-order multipath, diffuse scatter, drawn
    // link constants): what a user's scan has.
    let sc = tagtwin_sim::preset("retail-rack", 2).unwrap();
    tagtwin_sim::simulate(&sc, 2, &mut |_| {}).unwrap()
}

fn small_estimate() -> OffsetConfig {
    OffsetConfig {
        bootstrap_tags: 16,
        rounds: 1,
        min_tags: 6,
        ..OffsetConfig::default()
    }
}

/// Circular errors of `est` against the simulator's table after removing
/// the one constant offsets are defined up to; and the share within 2
/// sigma.
fn table_errors(
    est: &[tagtwin_core::PhaseOffset],
    truth: &[tagtwin_core::PhaseOffset],
) -> (Vec<f64>, f64) {
    let pairs: Vec<(f64, f64)> = est
        .iter()
        .map(|e| {
            let t = truth
                .iter()
                .find(|t| t.port == e.port && t.khz() == e.khz())
                .unwrap();
            (wrap(e.offset_rad - t.offset_rad), e.sigma_rad.unwrap())
        })
        .collect();
    let (s, c) = pairs
        .iter()
        .fold((0.0, 0.0), |(s, c), (d, _)| (s + d.sin(), c + d.cos()));
    let shift = s.atan2(c);
    let errs: Vec<f64> = pairs.iter().map(|(d, _)| wrap(d - shift).abs()).collect();
    let within = pairs
        .iter()
        .zip(&errs)
        .filter(|((_, sd), e)| **e <= 2.0 * sd)
        .count() as f64
        / errs.len() as f64;
    (errs, within)
}

/// The joint offset estimate of `ds` (estimated trajectory, the rack's
/// region) with `cfg`.
fn estimate_on_rack(
    ds: &tagtwin_sim::Dataset,
    cfg: &OffsetConfig,
) -> Result<OffsetEstimate, String> {
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        &AlignOptions::default(),
    );
    let scan = ScanEvidence::new(&ds.reads, None, &ds.device, &al);
    let sar = SarConfig {
        region: Some(rack_region(ds)),
        ..SarConfig::default()
    };
    estimate_phase_offsets(&scan, &sar, cfg)
}

/// Measured on retail-rack seed 2 (50 FCC channels, full preset physics,
/// estimated trajectory, 12 tags in the fit): median error 0.09 rad, max
/// 0.48 rad, every channel within 2 of its sigma (the sigma says which
/// channels are uncertain).
#[test]
fn a_simulated_offset_table_is_recovered_up_to_one_constant() {
    let ds = rack();
    let est = estimate_on_rack(&ds, &small_estimate()).unwrap();
    assert_eq!(est.channels, 50);
    assert!(est.offsets.len() >= 45, "{} channels", est.offsets.len());
    let (mut errs, within) = table_errors(&est.offsets, &ds.phase_offsets);
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    let max = errs[errs.len() - 1];
    eprintln!(
        "offsets: {} channels, median error {median:.3} rad, max {max:.3} rad, {:.0} % within 2 sigma, {} tags used",
        errs.len(),
        100.0 * within,
        est.tags_used
    );
    assert!(median < 0.15, "median {median}");
    assert!(max < 0.6, "max {max}");
    assert!(within >= 0.8, "within 2 sigma {within}");
}

/// A first batch too small to give `min_tags` coherent tags: without
/// widening the estimate says so (an error naming the count), with it the
/// next tags in the same order are tried and the table is the one the
/// whole set gives (the test above: 16 tags).
#[test]
fn a_bootstrap_batch_with_too_few_coherent_tags_widens() {
    let ds = rack();
    let narrow = OffsetConfig {
        bootstrap_tags: 4,
        bootstrap_batches: 1,
        ..small_estimate()
    };
    let err = estimate_on_rack(&ds, &narrow).unwrap_err();
    assert!(err.contains("of 4 tags tried"), "{err}");
    let wide = OffsetConfig {
        bootstrap_batches: 4,
        ..narrow
    };
    let est = estimate_on_rack(&ds, &wide).unwrap();
    // Round 0 needed more than one batch; round 1 relocalizes them all.
    assert!(est.tags_tried > 8, "{} tags tried", est.tags_tried);
    assert!(est.tags_used >= 6, "{} tags used", est.tags_used);
    let (mut errs, _) = table_errors(&est.offsets, &ds.phase_offsets);
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    eprintln!(
        "widened: {} tried, {} used, median error {median:.3} rad",
        est.tags_tried, est.tags_used
    );
    assert!(median < 0.15, "median {median}");
}

/// Keep at most one read per (tag, channel): every tag is read under twice
/// per channel, as in a store walk.
fn thin(log: &ReadLog) -> ReadLog {
    let mut seen = std::collections::HashSet::new();
    let mut out = log.clone();
    out.reads.retain(|r| {
        let f = r.frequency_hz.map_or(0, |f| (f / 1e3).round() as i64);
        seen.insert((r.tag, r.antenna, f))
    });
    out
}

/// With under two reads per channel an offset per channel leaves nothing to
/// localize (every tag flagged, none placed); the scan's offset table (here
/// estimated from the dense scan of the same reader, as from a calibration
/// walk) brings them back. Measured: median 3D error 0.05 m.
#[test]
fn sparse_channels_localize_with_the_table_and_say_why_without() {
    let ds = rack();
    let sparse = thin(&ds.reads);
    let per_tag = sparse.reads.len() as f64 / ds.truth.len() as f64;
    assert!(per_tag <= 50.0, "{per_tag} reads per tag");
    let traj = Some(&ds.trajectory_est);
    let opts = AlignOptions::default();
    let al_dense = align_reads(&ds.reads, traj, &ds.device, &opts);
    let al_sparse = align_reads(&sparse, traj, &ds.device, &opts);
    let region = Some(rack_region(&ds));
    let base = SarConfig {
        region,
        ..SarConfig::default()
    };
    let dense = ScanEvidence::new(&ds.reads, None, &ds.device, &al_dense);
    let table = estimate_phase_offsets(&dense, &base, &small_estimate())
        .unwrap()
        .offsets;
    let scan = ScanEvidence::new(&sparse, None, &ds.device, &al_sparse);
    // The sparse scan cannot give a table itself: no tag has a channel read
    // twice; the estimate says so instead of guessing.
    let why = estimate_phase_offsets(&scan, &base, &small_estimate()).unwrap_err();
    assert!(why.contains("coherent"), "{why}");

    let per_channel = localize_all(&scan, &PhaseSar::new(base.clone()), &|| {});
    for r in &per_channel {
        assert!(r.position.is_none(), "{}: {:?}", r.epc, r.note());
        assert!(
            r.flags
                .iter()
                .any(|f| matches!(f, Flag::UnderdeterminedPhase { .. })),
            "{:?}",
            r.note()
        );
    }
    let with_table = PhaseSar::new(SarConfig {
        phase_offsets: Some(table),
        ..base
    });
    let rows = localize_all(&scan, &with_table, &|| {});
    let mut errs: Vec<f64> = ds
        .truth
        .iter()
        .map(|t| {
            let r = rows.iter().find(|r| r.epc == t.epc).unwrap();
            (r.position.unwrap() - t.position).norm()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    eprintln!("sparse rack with the table: median 3D error {median:.3} m");
    assert!(median < 0.15, "median {median}");
}

/// Reference tags bootstrap the table where no tag can: the sparse scan
/// (under two reads per channel, so no tag's phase localizes it without
/// the table), with 8 tags at their surveyed positions and the trajectory
/// in the frame they were surveyed in (the true one: a trajectory
/// centimetres off that frame, like the estimated one here, makes the
/// references' residuals meaningless, and the estimate then says so by a
/// low coherence). Measured: median table error 0.14 rad, the other 32
/// tags at a median 3D error of 0.03 m.
#[test]
fn reference_tags_bootstrap_the_table_of_a_sparse_scan() {
    let ds = rack();
    let sparse = thin(&ds.reads);
    let al = align_reads(
        &sparse,
        Some(&ds.trajectory_true),
        &ds.device,
        &AlignOptions::default(),
    );
    let scan = ScanEvidence::new(&sparse, None, &ds.device, &al);
    let base = SarConfig {
        region: Some(rack_region(&ds)),
        ..SarConfig::default()
    };
    let refs: Vec<_> = ds
        .truth
        .iter()
        .step_by(5)
        .map(|t| (t.epc.clone(), t.position))
        .collect();
    assert_eq!(refs.len(), 8);
    let est = estimate_phase_offsets(
        &scan,
        &base,
        &OffsetConfig {
            reference: refs.clone(),
            ..small_estimate()
        },
    )
    .unwrap();
    assert!(est.offsets.len() >= 45, "{} channels", est.offsets.len());
    let (mut errs, within) = table_errors(&est.offsets, &ds.phase_offsets);
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    eprintln!(
        "offsets from 8 reference tags: {} channels, median error {median:.3} rad, {:.0} % within 2 sigma",
        errs.len(),
        100.0 * within
    );
    assert!(median < 0.3, "median {median}");
    let loc = PhaseSar::new(SarConfig {
        phase_offsets: Some(est.offsets),
        ..base
    });
    let rows = localize_all(&scan, &loc, &|| {});
    let mut errs: Vec<f64> = ds
        .truth
        .iter()
        .filter(|t| !refs.iter().any(|(e, _)| *e == t.epc))
        .map(|t| {
            let r = rows.iter().find(|r| r.epc == t.epc).unwrap();
            (r.position.unwrap() - t.position).norm()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    eprintln!(
        "the other {} tags: median 3D error {median:.3} m",
        errs.len()
    );
    assert!(median < 0.1, "median {median}");
}

/// A reference list none of whose tags was read is an error, not a table
/// of nothing.
#[test]
fn reference_tags_that_were_never_read_are_an_error() {
    let ds = rack();
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_true),
        &ds.device,
        &AlignOptions::default(),
    );
    let scan = ScanEvidence::new(&ds.reads, None, &ds.device, &al);
    let cfg = OffsetConfig {
        reference: vec![(
            "ffffffffffffffffffffffff".parse().unwrap(),
            Vector3::zeros(),
        )],
        ..small_estimate()
    };
    let why = estimate_phase_offsets(&scan, &SarConfig::default(), &cfg).unwrap_err();
    assert!(why.contains("reference"), "{why}");
}
