//! The phase localizer (`sar`): noise-free simulated phase is recovered
//! exactly (hopping, pi ambiguity, either sign, auto sign), and bad input
//! gives notes, never NaN.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{AlignOptions, Device, Epc, PhaseSign, Read, TagEstimate, TagId, align_reads};
use tagtwin_locate::sar::PhaseSar;
use tagtwin_locate::{Localizer, ScanEvidence, TagEvidence, localize_all};

/// Noise-free `shelf-markers` with the given sign; errors per tag (m).
fn shelf_errors(sim_sign: i8, device_sign: PhaseSign) -> (Vec<f64>, Vec<TagEstimate>) {
    let mut sc = tagtwin_sim::preset("shelf-markers", 1).unwrap();
    sc.config.multipath = false;
    sc.config.phase_noise_rad = 0.0;
    sc.config.phase_bits = 24;
    sc.config.fading_sigma_db = 0.0;
    sc.config.phase_sign = sim_sign;
    let mut ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap();
    assert!((ds.device.reader.phase_period_rad - std::f64::consts::PI).abs() < 1e-12);
    ds.device.reader.phase_sign = device_sign;
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_true),
        &ds.device,
        &AlignOptions::default(),
    );
    // The shelf and a margin: the search region a user would give, which
    // keeps the coarse hologram small.
    let m = PhaseSar::new(tagtwin_locate::sar::SarConfig {
        region: Some(tagtwin_locate::steps::Region::from_array([
            -0.8, -0.1, 0.2, 0.8, 0.5, 1.9,
        ])),
        ..Default::default()
    });
    let rows = localize_all(
        &ScanEvidence::new(&ds.reads, None, &ds.device, &al),
        &m,
        &|| {},
    );
    let errs = ds
        .truth
        .iter()
        .map(|t| {
            let r = rows.iter().find(|r| r.epc == t.epc).unwrap();
            assert_eq!(r.method, "sar");
            let p = r
                .position
                .unwrap_or_else(|| panic!("{:?} unlocalized: {:?}", t.epc, r.note()));
            (p - t.position).norm()
        })
        .collect();
    (errs, rows)
}

fn check(errs: &[f64], what: &str) {
    let mut s = errs.to_vec();
    s.sort_by(f64::total_cmp);
    let median = s[s.len() / 2];
    let max = s[s.len() - 1];
    eprintln!(
        "{what}: {} tags, median {:.3e} m, max {:.3e} m",
        s.len(),
        median,
        max
    );
    assert!(max < 1e-3, "{what}: max error {max} m (median {median} m)");
}

#[test]
fn noise_free_pi_ambiguous_hopping_phase_is_recovered_positive_sign() {
    let (errs, rows) = shelf_errors(1, PhaseSign::Positive);
    check(&errs, "positive");
    for r in &rows {
        let s = r.sigma.unwrap();
        assert!(s.iter().all(|v| v.is_finite() && *v < 1e-3), "{s:?}");
    }
}

#[test]
fn noise_free_pi_ambiguous_hopping_phase_is_recovered_negative_sign() {
    let (errs, _) = shelf_errors(-1, PhaseSign::Negative);
    check(&errs, "negative");
}

#[test]
fn auto_sign_picks_the_sign_of_the_data() {
    let (errs, rows) = shelf_errors(-1, PhaseSign::Auto);
    check(&errs, "auto");
    for r in &rows {
        let note = r.note().unwrap_or_default();
        assert!(note.contains("chose negative"), "{note}");
    }
}

/// A synthetic tag: reads at `positions` with exact phase (2π period, one
/// channel), antenna looking along +y.
fn synthetic(positions: &[Vector3<f64>], tag: Vector3<f64>) -> Vec<Read> {
    let lambda = tagtwin_core::wavelength_m(915e6);
    positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut r = Read::new(i as f64, TagId(0));
            let d = (tag - p).norm();
            r.phase_rad = Some(
                (4.0 * std::f64::consts::PI * d / lambda + 0.3).rem_euclid(std::f64::consts::TAU),
            );
            r.frequency_hz = Some(915e6);
            r
        })
        .collect()
}

fn run(reads: &[Read], positions: &[Vector3<f64>], device: &Device, m: &PhaseSar) -> TagEstimate {
    let epc: Epc = "3034000000000000000000aa".parse().unwrap();
    let rot = UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0);
    let obs = TagEvidence {
        id: tagtwin_core::TagId(0),
        epc: &epc,
        reads: reads
            .iter()
            .zip(positions)
            .map(|(r, p)| (r, Isometry3::from_parts(Translation3::from(*p), rot)))
            .collect(),
    };
    let est = m.localize(
        &obs,
        &ScanEvidence::new(&Default::default(), None, device, &Default::default()),
    );
    if let Some(p) = est.position {
        assert!(p.iter().all(|v| v.is_finite()));
    }
    if let Some(s) = est.sigma {
        assert!(s.iter().all(|v| v.is_finite()));
    }
    est
}

fn rail(n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|i| Vector3::new(i as f64 / (n - 1) as f64, 0.0, 0.0))
        .collect()
}

#[test]
fn no_phase_gives_a_note() {
    let pos = rail(50);
    let mut reads = synthetic(&pos, Vector3::new(0.5, 0.7, 0.0));
    reads.iter_mut().for_each(|r| r.phase_rad = None);
    let e = run(&reads, &pos, &Device::default(), &PhaseSar::default());
    assert!(e.position.is_none());
    assert_eq!(e.note().as_deref(), Some("no phase"));
}

#[test]
fn three_reads_give_a_note() {
    let pos = rail(3);
    let reads = synthetic(&pos, Vector3::new(0.5, 0.7, 0.0));
    let e = run(&reads, &pos, &Device::default(), &PhaseSar::default());
    assert!(e.position.is_none());
    assert!(e.note().unwrap().contains("only 3 reads with phase"));
}

#[test]
fn phases_outside_the_period_give_a_note() {
    let pos = rail(50);
    let reads = synthetic(&pos, Vector3::new(0.5, 0.7, 0.0));
    let mut device = Device::default();
    device.reader.phase_period_rad = std::f64::consts::PI;
    // Half of these phases exceed pi.
    let e = run(&reads, &pos, &device, &PhaseSar::default());
    assert!(e.position.is_none());
    let note = e.note().unwrap();
    assert!(
        note.contains("outside the declared period") && note.contains("3.1416"),
        "{note}"
    );
}

#[test]
fn one_spot_gives_a_note() {
    let pos: Vec<Vector3<f64>> = (0..50)
        .map(|i| Vector3::new(0.001 * (i % 5) as f64, 0.0, 0.0))
        .collect();
    let reads = synthetic(&pos, Vector3::new(0.5, 0.7, 0.0));
    let e = run(&reads, &pos, &Device::default(), &PhaseSar::default());
    assert!(e.position.is_none());
    assert!(e.note().unwrap().contains("one spot"));
}

#[test]
fn straight_rail_with_a_fixed_axis_recovers_the_tag_and_without_says_so() {
    let pos = rail(60);
    let tag = Vector3::new(0.4, 0.7, 0.0);
    let reads = synthetic(&pos, tag);
    let mut m = PhaseSar::default();
    m.config.region = Some(tagtwin_locate::steps::Region::from_array([
        0.0, 0.3, 0.0, 1.0, 1.2, 0.0,
    ]));
    let e = run(&reads, &pos, &Device::default(), &m);
    let p = e.position.unwrap();
    assert!((p - tag).norm() < 1e-4, "{p:?}");
    assert!(e.note().is_none(), "{:?}", e.note());

    let e = run(&reads, &pos, &Device::default(), &PhaseSar::default());
    assert!(e.note().unwrap().contains("straight-line aperture"));
    let p = e.position.unwrap();
    // Right distance from the rail and right place along it.
    assert!((p.x - tag.x).abs() < 1e-3, "{p:?}");
    assert!(((p.y * p.y + p.z * p.z).sqrt() - 0.7).abs() < 1e-3, "{p:?}");
}

#[test]
fn sparse_reads_say_unwrapping_is_unreliable_and_still_localize() {
    // 6 cm between reads: k |Δp| = 2.3 rad > π/2, so nothing unwraps.
    let pos: Vec<Vector3<f64>> = (0..40)
        .map(|i| Vector3::new(0.06 * f64::from(i) - 1.2, 0.0, 0.02 * f64::from(i % 7)))
        .collect();
    let tag = Vector3::new(0.1, 0.8, 0.05);
    let reads = synthetic(&pos, tag);
    let mut m = PhaseSar::default();
    m.config.region = Some(tagtwin_locate::steps::Region::from_array([
        -1.0, 0.3, -0.3, 1.0, 1.3, 0.4,
    ]));
    let e = run(&reads, &pos, &Device::default(), &m);
    let note = e.note().unwrap_or_default();
    assert!(note.contains("unwrapping unreliable"), "{note}");
    let p = e.position.unwrap();
    assert!((p - tag).norm() < 1e-3, "{p:?}");
}

/// Phases that carry nothing (uniform, independent) must not give a
/// confident position: the peak the global search finds is no higher than
/// noise gives somewhere in the region, so the row says so and its sigma
/// covers the region. The same geometry with true phase stays significant.
#[test]
fn random_phases_are_not_significant_and_get_a_wide_sigma() {
    let pos: Vec<Vector3<f64>> = (0..30)
        .map(|i| Vector3::new(0.07 * f64::from(i) - 1.0, 0.0, 0.03 * f64::from(i % 5)))
        .collect();
    let tag = Vector3::new(0.1, 0.8, 0.05);
    let mut reads = synthetic(&pos, tag);
    let mut m = PhaseSar::default();
    m.config.region = Some(tagtwin_locate::steps::Region::from_array([
        -1.0, 0.3, -0.3, 1.0, 1.3, 0.4,
    ]));
    let truth = run(&reads, &pos, &Device::default(), &m);
    assert!(
        !truth
            .flags
            .iter()
            .any(|f| matches!(f, tagtwin_core::Flag::PhaseNotSignificant { .. })),
        "{:?}",
        truth.note()
    );
    // A fixed linear congruential sequence: uniform phases.
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    for r in &mut reads {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        r.phase_rad = Some((state >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU);
    }
    let e = run(&reads, &pos, &Device::default(), &m);
    let fa = e.flags.iter().find_map(|f| match f {
        tagtwin_core::Flag::PhaseNotSignificant { false_alarm } => Some(*false_alarm),
        _ => None,
    });
    assert!(fa.is_some_and(|p| p > 0.01), "{:?}", e.note());
    let s = e.sigma.unwrap();
    // The region is 2 x 1 x 0.7 m: a uniform spread of size / sqrt(12).
    assert!(s.x >= 0.5 && s.y >= 0.25 && s.z >= 0.2, "{s:?}");
}

#[test]
fn stop_and_go_reads_are_merged_and_recovered() {
    // 30 stops 3 cm apart on a bent path, 20 identical reads at each.
    let stops: Vec<Vector3<f64>> = (0..30)
        .map(|i| {
            let t = f64::from(i) * 0.03;
            Vector3::new(t, 0.0, 0.2 * (t * 3.0).sin())
        })
        .collect();
    let pos: Vec<Vector3<f64>> = stops
        .iter()
        .flat_map(|p| std::iter::repeat_n(*p, 20))
        .collect();
    let tag = Vector3::new(0.45, 0.6, 0.1);
    let reads = synthetic(&pos, tag);
    let e = run(&reads, &pos, &Device::default(), &PhaseSar::default());
    assert_eq!(e.n_reads, 600);
    let p = e.position.unwrap();
    assert!((p - tag).norm() < 1e-3, "{p:?} note {:?}", e.note());
}

/// Mean 3D error of sar on a simulated preset, on the true or the
/// estimated poses, and the share of tags within 2 sigma (3-D Mahalanobis
/// distance with the per-axis sigmas; a Gaussian gives 74 %).
fn preset_errors(name: &str, true_poses: bool) -> (f64, f64) {
    // Under the physics sar models: these targets are the estimator's own
    // floor; what the presets' unmodelled physics costs is in `tagtwin bench`.
    let mut sc = tagtwin_sim::preset(name, 1).unwrap();
    sc.config = sc.config.with_modelled_physics_only();
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap();
    let traj = if true_poses {
        &ds.trajectory_true
    } else {
        &ds.trajectory_est
    };
    let al = align_reads(&ds.reads, Some(traj), &ds.device, &AlignOptions::default());
    let rows = localize_all(
        &ScanEvidence::new(&ds.reads, None, &ds.device, &al),
        &PhaseSar::default(),
        &|| {},
    );
    let mut within = 0;
    let errs: Vec<f64> = ds
        .truth
        .iter()
        .map(|t| {
            let r = rows.iter().find(|r| r.epc == t.epc).unwrap();
            let p = r.position.unwrap();
            assert!(p.iter().all(|v| v.is_finite()));
            let s = r.sigma.unwrap();
            let d = p - t.position;
            let m2: f64 = (0..3).map(|a| (d[a] / s[a].max(1e-12)).powi(2)).sum();
            if m2.sqrt() <= 2.0 {
                within += 1;
            }
            d.norm()
        })
        .collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let coverage = f64::from(within) / errs.len() as f64;
    eprintln!(
        "{name} (true poses: {true_poses}): mean 3D error {mean:.4} m, {:.0} % within 2 sigma",
        100.0 * coverage
    );
    (mean, coverage)
}

/// Issue 4's target on retail-rack (2π phase, 50 FCC channels, multipath
/// from the floor, shelves and walls): a mean 3D error of at most 3 cm.
/// Measured 0.025 m on the true poses, 82 % of tags within 2 sigma. On
/// the estimated poses (1 cm white noise and a 0.4 cm/√s drift, 4.6 cm
/// mean pose error) it was 0.047 m: bounded by the tracking, so that bound
/// is the pose error.
#[test]
fn retail_rack_sar_meets_three_cm_on_true_poses() {
    let (on_true, coverage) = preset_errors("retail-rack", true);
    assert!(on_true <= 0.03, "true poses: {on_true:.4} m > 0.03 m");
    assert!(
        coverage >= 0.6,
        "true poses: only {:.0} % of tags within 2 sigma (a Gaussian gives 74 %)",
        100.0 * coverage
    );
    let (on_est, _) = preset_errors("retail-rack", false);
    assert!(on_est <= 0.06, "estimated poses: {on_est:.4} m > 0.06 m");
}

/// `shelf-markers` with its multipath but noise-free phase (no noise, no
/// fading, 24-bit phase), aligned on the true poses; `isotropic_tags`
/// floors the tags' dipole pattern at 0 dB, which makes it isotropic.
fn noise_free_multipath_shelf(
    isotropic_tags: bool,
) -> (tagtwin_sim::Dataset, tagtwin_core::Alignment) {
    let mut sc = tagtwin_sim::preset("shelf-markers", 1).unwrap();
    // Noise-free, and the multipath the reflector model describes (first
    // order, constant coefficients, the configured link).
    sc.config = sc.config.with_modelled_physics_only();
    sc.config.phase_noise_rad = 0.0;
    sc.config.phase_bits = 24;
    sc.config.fading_sigma_db = 0.0;
    if isotropic_tags {
        sc.config.link.tag_antenna.null_floor_db = 0.0;
    }
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap();
    let al = align_reads(
        &ds.reads,
        Some(&ds.trajectory_true),
        &ds.device,
        &AlignOptions::default(),
    );
    (ds, al)
}

/// Noise-free `shelf-markers` *with* its multipath (boards, back panel,
/// floor, wall) and an isotropic tag antenna, so that the reflector model
/// of `SarConfig::reflectors` is the simulator's physics exactly.
/// Point-source sar is pulled off by the reflections (0.118 m mean when
/// written); given the scene's reflectors, sar recovers the tags to under
/// 1 mm (35 of 36 when written: one start lies in the wrong basin, 6.9 cm
/// off) and the mean error drops to 1.9 mm.
#[test]
fn known_reflectors_remove_the_multipath_bias_of_noise_free_phase() {
    let (ds, al) = noise_free_multipath_shelf(true);
    let base = tagtwin_locate::sar::SarConfig {
        region: Some(tagtwin_locate::steps::Region::from_array([
            -0.8, -0.1, 0.2, 0.8, 0.5, 1.9,
        ])),
        ..Default::default()
    };
    let point = localize_all(
        &ScanEvidence::new(&ds.reads, None, &ds.device, &al),
        &PhaseSar::new(base.clone()),
        &|| {},
    );
    let scene = PhaseSar::new(tagtwin_locate::sar::SarConfig {
        reflectors: ds.scene.reflectors.clone(),
        ..base
    });
    let modelled = localize_all(
        &ScanEvidence::new(&ds.reads, None, &ds.device, &al),
        &scene,
        &|| {},
    );
    let error = |rows: &[TagEstimate], t: &tagtwin_core::TruthTag| {
        rows.iter()
            .find(|r| r.epc == t.epc)
            .and_then(|r| r.position)
            .map(|p| (p - t.position).norm())
            .unwrap()
    };
    let n = ds.truth.len() as f64;
    let mean_point = ds.truth.iter().map(|t| error(&point, t)).sum::<f64>() / n;
    let scene_errs: Vec<f64> = ds.truth.iter().map(|t| error(&modelled, t)).collect();
    let mean_scene = scene_errs.iter().sum::<f64>() / n;
    let recovered = scene_errs.iter().filter(|e| **e < 1e-3).count();
    eprintln!(
        "point source {mean_point:.4} m, reflectors {mean_scene:.4} m; {recovered} of {n} tags within 1 mm"
    );
    assert!(
        mean_point > 0.05,
        "multipath should bias the point source: {mean_point}"
    );
    assert!(
        recovered as f64 >= 0.9 * n,
        "{recovered} of {n} tags within 1 mm"
    );
    assert!(mean_scene < 0.01, "{mean_scene} m");
    for r in &modelled {
        let note = r.note().unwrap_or_default();
        assert!(
            note.contains("multipath of 9 reflectors modelled"),
            "{note}"
        );
    }
}

/// The same scan with the simulator's dipole tags (random axes): the
/// isotropic-tag model leaves a bias that fitting each tag's dipole axis
/// removes in part (noise-free, when written: point source 0.132 m,
/// isotropic tag 0.075 m, fitted axis 0.063 m).
#[test]
fn fitting_the_tag_axis_beats_an_isotropic_tag_on_dipole_tags() {
    let (ds, al) = noise_free_multipath_shelf(false);
    let cfg = |reflectors: bool, fit_tag_axis: bool| tagtwin_locate::sar::SarConfig {
        region: Some(tagtwin_locate::steps::Region::from_array([
            -0.8, -0.1, 0.2, 0.8, 0.5, 1.9,
        ])),
        reflectors: if reflectors {
            ds.scene.reflectors.clone()
        } else {
            Vec::new()
        },
        fit_tag_axis,
        ..Default::default()
    };
    let mean = |c| {
        let rows = localize_all(
            &ScanEvidence::new(&ds.reads, None, &ds.device, &al),
            &PhaseSar::new(c),
            &|| {},
        );
        ds.truth
            .iter()
            .map(|t| {
                let r = rows.iter().find(|r| r.epc == t.epc).unwrap();
                (r.position.unwrap() - t.position).norm()
            })
            .sum::<f64>()
            / ds.truth.len() as f64
    };
    let point = mean(cfg(false, false));
    let iso = mean(cfg(true, false));
    let dipole = mean(cfg(true, true));
    eprintln!(
        "point source {point:.4} m, isotropic tag {iso:.4} m, fitted dipole axis {dipole:.4} m"
    );
    assert!(iso < 0.7 * point, "{iso} vs {point}");
    assert!(dipole < 0.9 * iso, "{dipole} vs {iso}");
}
