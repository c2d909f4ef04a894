//! The physics the estimators do not model: link constants drawn per scan,
//! Fresnel reflection, second-order bounces and diffuse scatter.
#![allow(clippy::unwrap_used)]

use nalgebra::Point3;
use tagtwin_rf::{LinkBudget, Reflector};
use tagtwin_sim::*;

fn drawn() -> LinkConstants {
    LinkConstants {
        draw: LinkDraw::Drawn,
        ..LinkConstants::default()
    }
}

#[test]
fn drawn_link_constants_lie_within_their_ranges() {
    let lc = drawn();
    let r = lc.ranges;
    let nominal = LinkBudget::default();
    let inside = |v: f64, [lo, hi]: [f64; 2]| (lo..=hi).contains(&v);
    for seed in 0..200 {
        let t = lc.resolve(&nominal, 2.0, seed);
        assert_eq!(t.draw, LinkDraw::Drawn);
        assert!(inside(t.link.chip_sensitivity_dbm, r.chip_sensitivity_dbm));
        assert!(inside(
            t.link.reader_sensitivity_dbm,
            r.reader_sensitivity_dbm
        ));
        assert!(inside(t.link.polarization_loss_db, r.polarization_loss_db));
        assert!(inside(t.link.backscatter_loss_db, r.backscatter_loss_db));
        assert!(inside(t.extra_loss_db, r.extra_loss_db));
        assert!(inside(t.tx_power_offset_db, r.tx_power_offset_db));
        assert!(inside(t.fading_sigma_db / 2.0, r.fading_sigma_scale));
        assert!((t.link.cable_loss_db - nominal.cable_loss_db - t.extra_loss_db).abs() < 1e-12);
        assert!((t.link.tx_power_dbm - nominal.tx_power_dbm - t.tx_power_offset_db).abs() < 1e-12);
        // What is not drawn stays as configured.
        assert_eq!(t.link.reader_antenna, nominal.reader_antenna);
        assert_eq!(t.link.tag_antenna, nominal.tag_antenna);
    }
}

#[test]
fn drawn_link_constants_are_keyed_by_the_seed() {
    let lc = drawn();
    let nominal = LinkBudget::default();
    assert_eq!(lc.resolve(&nominal, 2.0, 7), lc.resolve(&nominal, 2.0, 7));
    let a = lc.resolve(&nominal, 2.0, 7);
    let b = lc.resolve(&nominal, 2.0, 8);
    assert_ne!(a.link.chip_sensitivity_dbm, b.link.chip_sensitivity_dbm);
    assert_ne!(a.link.reader_sensitivity_dbm, b.link.reader_sensitivity_dbm);
    assert_ne!(a.fading_sigma_db, b.fading_sigma_db);
    // Spread over the range, not stuck at one end.
    let chips: Vec<f64> = (0..500)
        .map(|s| lc.resolve(&nominal, 2.0, s).link.chip_sensitivity_dbm)
        .collect();
    let mean = chips.iter().sum::<f64>() / chips.len() as f64;
    assert!((mean - (-19.0)).abs() < 0.4, "mean chip sensitivity {mean}");
    // Nominal is exactly the configuration.
    let n = LinkConstants::default().resolve(&nominal, 2.0, 7);
    assert_eq!(n.link, nominal);
    assert_eq!(n.fading_sigma_db, 2.0);
    // No fading configured, none drawn.
    assert_eq!(lc.resolve(&nominal, 0.0, 7).fading_sigma_db, 0.0);
}

#[test]
fn presets_draw_and_write_the_truth_into_the_dataset() {
    let mut sc = preset("retail-rack", 3).unwrap();
    assert_eq!(sc.config.link_constants.draw, LinkDraw::Drawn);
    assert_eq!(sc.config.reflection.model, ReflectionModel::Fresnel);
    assert_eq!(sc.config.multipath_order, MultipathOrder::Second);
    assert_eq!(sc.config.diffuse.model, DiffuseModel::Rician);
    sc.segments[0].end = SegmentEnd::Duration(5.0);
    sc.config.map.enabled = false;
    let a = simulate(&sc, 3, &mut |_| {}).unwrap();
    let b = simulate(&sc, 4, &mut |_| {}).unwrap();
    let expect = sc
        .config
        .link_constants
        .resolve(&sc.config.link, sc.config.fading_sigma_db, 3);
    assert_eq!(a.link, expect);
    assert_ne!(a.link, b.link);
    // The reads report the set power, not the drawn true one.
    assert!(a.link.tx_power_offset_db != 0.0);
    assert!(
        a.reads
            .reads
            .iter()
            .all(|r| r.tx_power_dbm == Some(sc.config.link.tx_power_dbm))
    );
    // The truth serialises (scene.json's `link`).
    let j = serde_json::to_value(a.link).unwrap();
    assert!(j["link"]["chip_sensitivity_dbm"].is_f64());
}

#[test]
fn diffuse_power_is_one_over_k() {
    for k_db in [6.0, 10.0, 15.0] {
        let cfg = Diffuse {
            model: DiffuseModel::Rician,
            k_factor_db: k_db,
            ..Diffuse::default()
        };
        let (mut p, mut n) = (0.0, 0);
        for tag in 0..40u32 {
            for i in 0..500 {
                // A walk over many coherence cells and channels.
                let a = Point3::new(0.053 * i as f64, 0.031 * (i % 40) as f64, 1.0);
                let f = 902.75e6 + 0.5e6 * (i % 50) as f64;
                p += engine::diffuse_component(&cfg, 11, tag, f, &a).norm_sqr();
                n += 1;
            }
        }
        let ratio = p / n as f64;
        let expect = 10f64.powf(-k_db / 10.0);
        assert!(
            (ratio / expect - 1.0).abs() < 0.05,
            "K {k_db} dB: diffuse/direct power {ratio}, expected {expect}"
        );
    }
    let off = Diffuse::default();
    assert_eq!(
        engine::diffuse_component(&off, 1, 0, 915e6, &Point3::origin()).norm(),
        0.0
    );
}

/// A fixed antenna and a few tags between two facing walls and over a
/// floor, noise off.
fn walls_scenario() -> Scenario {
    let mut sc = preset("retail-rack", 1).unwrap();
    sc.scene.reflectors = vec![
        Reflector::floor(0.0, -0.4),
        Reflector {
            name: "wall-e".into(),
            origin: [2.5, 0.0, 1.5],
            normal: [-1.0, 0.0, 0.0],
            u: [0.0, 0.0, 1.0],
            half_extent: None,
            coefficient: -0.6,
            transmission_loss_db: 0.0,
        },
        Reflector {
            name: "wall-w".into(),
            origin: [-2.5, 0.0, 1.5],
            normal: [1.0, 0.0, 0.0],
            u: [0.0, 0.0, 1.0],
            half_extent: None,
            coefficient: -0.6,
            transmission_loss_db: 0.0,
        },
    ];
    sc.scene.tags.truncate(8);
    sc.segments[0].end = SegmentEnd::Duration(10.0);
    let c = &mut sc.config;
    c.map.enabled = false;
    c.link_constants.draw = LinkDraw::Nominal;
    c.reflection.model = ReflectionModel::Constant;
    c.multipath_order = MultipathOrder::First;
    c.diffuse.model = DiffuseModel::Off;
    c.fading_sigma_db = 0.0;
    c.rssi_noise_db = 0.0;
    c.rssi_step_db = 0.0;
    c.phase_noise_rad = 0.0;
    c.phase_bits = 24;
    c.gen2.decode_failure_prob = 0.0;
    c.link.tx_power_dbm = 30.0;
    sc
}

#[test]
fn the_extended_path_reduces_to_the_first_order_model() {
    // Second order with only a floor has no pairs: the extended code path
    // (complex paths) must give the estimators' first-order reads.
    let mut sc = walls_scenario();
    sc.scene.reflectors.truncate(1);
    let first = simulate(&sc, 1, &mut |_| {}).unwrap();
    sc.config.multipath_order = MultipathOrder::Second;
    let second = simulate(&sc, 1, &mut |_| {}).unwrap();
    assert!(!first.reads.reads.is_empty());
    assert_eq!(first.reads.reads.len(), second.reads.reads.len());
    for (a, b) in first.reads.reads.iter().zip(&second.reads.reads) {
        assert!((a.rssi_dbm.unwrap() - b.rssi_dbm.unwrap()).abs() < 1e-9);
        let d = (a.phase_rad.unwrap() - b.phase_rad.unwrap()).rem_euclid(std::f64::consts::TAU);
        assert!(d.min(std::f64::consts::TAU - d) < 1e-6);
    }
}

#[test]
fn fresnel_and_second_order_change_the_reads() {
    let sc = walls_scenario();
    let base = simulate(&sc, 1, &mut |_| {}).unwrap();
    for which in ["fresnel", "second", "diffuse"] {
        let mut s = sc.clone();
        match which {
            "fresnel" => s.config.reflection.model = ReflectionModel::Fresnel,
            "second" => s.config.multipath_order = MultipathOrder::Second,
            _ => s.config.diffuse.model = DiffuseModel::Rician,
        }
        let ds = simulate(&s, 1, &mut |_| {}).unwrap();
        let rssi = |d: &Dataset| -> Vec<f64> {
            d.reads.reads.iter().map(|r| r.rssi_dbm.unwrap()).collect()
        };
        let (a, b) = (rssi(&base), rssi(&ds));
        let n = a.len().min(b.len());
        let diff = a[..n]
            .iter()
            .zip(&b[..n])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(diff > 0.1, "{which}: largest RSSI change {diff} dB");
        // And still deterministic.
        let again = simulate(&s, 1, &mut |_| {}).unwrap();
        assert_eq!(rssi(&ds), rssi(&again), "{which}");
    }
}
