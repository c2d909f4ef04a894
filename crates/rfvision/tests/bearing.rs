//! Bearing estimation (eq. 6) through the public API.

#![allow(clippy::unwrap_used)]

use nalgebra::Point3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use tagtwin_core::{Device, Epc, Read, ReadLog, TagId};
use tagtwin_rfvision::VisionError;
use tagtwin_rfvision::angles::{bearing_of, direction_of};
use tagtwin_rfvision::bearing::{
    BearingOptions, BearingStatus, estimate_bearing, estimate_bearings,
};
use tagtwin_rfvision::fit::Gaussian;
use tagtwin_rfvision::synthetic::{Link, ScanPattern, SyntheticTag, pan_tilt_antenna, scan_log};

fn epc(s: &str) -> Epc {
    s.parse().unwrap()
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

fn device(rest_azimuths_deg: &[f64]) -> Device {
    Device {
        antennas: rest_azimuths_deg
            .iter()
            .enumerate()
            .map(|(i, a)| pan_tilt_antenna(i as u32 + 1, [0.0, 0.0, 1.0], deg(*a)))
            .collect(),
        ..Device::default()
    }
}

/// Reads of `epc` on `port` at `tilt`: eq. 6 of pan plus `noise(pan)`.
fn push_curve(
    log: &mut ReadLog,
    e: &Epc,
    port: u32,
    pans_deg: impl Iterator<Item = f64>,
    tilt: f64,
    g: &Gaussian,
    mut noise: impl FnMut() -> f64,
) {
    for p in pans_deg {
        let mut r = Read::new(0.0, TagId(0));
        r.antenna = port;
        r.pan_rad = Some(deg(p));
        r.tilt_rad = Some(tilt);
        r.rssi_dbm = Some(g.eval(deg(p)) + noise());
        log.push(e, r);
    }
}

fn pans(from: i32, to: i32, step: usize) -> impl Iterator<Item = f64> {
    (from..=to).step_by(step).map(f64::from)
}

const TRUTH: Gaussian = Gaussian {
    alpha: 20.0,
    mu: 0.4,
    sigma: 0.15,
    beta: -75.0,
};

#[test]
fn noise_free_eq6_is_recovered_exactly() {
    let dev = device(&[0.0]);
    let mut log = ReadLog::new();
    let e = epc("a1");
    push_curve(&mut log, &e, 1, pans(-90, 90, 3), 0.0, &TRUTH, || 0.0);
    let b = estimate_bearing(&log, &dev, &e, &BearingOptions::default()).unwrap();
    assert!(b.status.is_trusted(), "{:?}", b.note);
    let fit = b.antennas[0].fit.as_ref().unwrap().params;
    assert!((fit.mu - TRUTH.mu).abs() < 1e-6);
    for (a, t) in [
        (fit.alpha, TRUTH.alpha),
        (fit.sigma, TRUTH.sigma),
        (fit.beta, TRUTH.beta),
    ] {
        assert!(((a - t) / t).abs() < 1e-6, "{a} vs {t}");
    }
    // Usual rest pose: azimuth = pan; one tilt row: no elevation.
    assert!((b.azimuth_rad.unwrap() - TRUTH.mu).abs() < 1e-6);
    assert_eq!(b.elevation_rad, None);
    assert_eq!(b.n_reads, 61);
    assert!(b.note.is_none());
}

/// 2 dB noise over 200 seeds: every bearing within 3 degrees, 95 % within
/// two reported sigmas (calibration of the Jacobian uncertainty).
#[test]
fn noisy_bearings_are_within_their_sigma() {
    let dev = device(&[0.0]);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let (mut inside, trials) = (0, 200);
    for _ in 0..trials {
        let mut log = ReadLog::new();
        let e = epc("a2");
        push_curve(&mut log, &e, 1, pans(-90, 90, 2), 0.0, &TRUTH, || {
            noise.sample(&mut rng)
        });
        let b = estimate_bearing(&log, &dev, &e, &BearingOptions::default()).unwrap();
        assert!(b.status.is_trusted(), "{:?}", b.note);
        let err = (b.azimuth_rad.unwrap() - TRUTH.mu).abs();
        assert!(err < deg(3.0), "error {} deg", err.to_degrees());
        if err < 2.0 * b.sigma_rad.unwrap() {
            inside += 1;
        }
    }
    let share = f64::from(inside) / f64::from(trials);
    assert!((0.91..=0.99).contains(&share), "{share}");
}

#[test]
fn untrustworthy_fits_are_flagged() {
    let dev = device(&[0.0]);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut log = ReadLog::new();
    // Flat: no peak, just noise.
    let flat = Gaussian {
        alpha: 0.0,
        ..TRUTH
    };
    push_curve(
        &mut log,
        &epc("f1"),
        1,
        pans(-90, 90, 3),
        0.0,
        &flat,
        || noise.sample(&mut rng),
    );
    // Peak beyond the scan's end.
    let edge = Gaussian {
        mu: deg(105.0),
        ..TRUTH
    };
    push_curve(
        &mut log,
        &epc("f2"),
        1,
        pans(-90, 90, 3),
        0.0,
        &edge,
        || noise.sample(&mut rng),
    );
    // Three distinct pans only.
    push_curve(
        &mut log,
        &epc("f3"),
        1,
        pans(20, 26, 3),
        0.0,
        &TRUTH,
        || 0.0,
    );
    // Reads without RSSI.
    let mut r = Read::new(0.0, TagId(0));
    r.pan_rad = Some(0.1);
    log.push(&epc("f4"), r);
    let est = estimate_bearings(&log, &dev, &BearingOptions::default()).unwrap();
    assert_eq!(est.len(), 4);
    assert!(
        matches!(est[0].status, BearingStatus::Flat { .. }),
        "{:?}",
        est[0].status
    );
    assert!(
        matches!(est[1].status, BearingStatus::PeakAtEdge { .. }),
        "{:?}",
        est[1].status
    );
    assert_eq!(
        est[2].status,
        BearingStatus::TooFewBearings {
            distinct: 3,
            needed: 5
        }
    );
    assert_eq!(est[3].status, BearingStatus::NoReads);
    for b in &est {
        assert!(b.azimuth_rad.is_none() && b.sigma_rad.is_none());
        assert!(b.note.is_some());
    }
    assert!(est[1].note.as_deref().unwrap().contains("scan edge"));
    assert!(matches!(
        estimate_bearing(&log, &dev, &epc("0bad"), &BearingOptions::default()),
        Err(VisionError::EpcNotInScan(_))
    ));
}

/// Two antennas, the second at rest along +y: its pans are 90 degrees off,
/// yet both give the same bearing in `D`; combined by inverse variance.
/// One antenna without reads (the paper's Fig. 8) leaves a caveat. Antennas
/// 30 degrees apart disagree.
#[test]
fn antennas_combine_and_disagreement_is_flagged() {
    let dev = device(&[0.0, 90.0]);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut log = ReadLog::new();
    let e = epc("c1");
    push_curve(&mut log, &e, 1, pans(-90, 90, 2), 0.0, &TRUTH, || {
        noise.sample(&mut rng)
    });
    let on2 = Gaussian {
        mu: TRUTH.mu - deg(90.0),
        ..TRUTH
    };
    push_curve(&mut log, &e, 2, pans(-90, 90, 2), 0.0, &on2, || {
        noise.sample(&mut rng)
    });
    // A tag only port 1 hears.
    push_curve(
        &mut log,
        &epc("c2"),
        1,
        pans(-90, 90, 2),
        0.0,
        &TRUTH,
        || 0.0,
    );
    // A tag the antennas place 30 degrees apart.
    let off = Gaussian {
        mu: on2.mu + deg(30.0),
        ..TRUTH
    };
    push_curve(
        &mut log,
        &epc("c3"),
        1,
        pans(-90, 90, 2),
        0.0,
        &TRUTH,
        || 0.0,
    );
    push_curve(&mut log, &epc("c3"), 2, pans(-90, 90, 2), 0.0, &off, || 0.0);

    let est = estimate_bearings(&log, &dev, &BearingOptions::default()).unwrap();
    let b = &est[0];
    assert!(b.status.is_trusted(), "{:?}", b.note);
    let (a1, a2) = (&b.antennas[0], &b.antennas[1]);
    let (s1, s2) = (a1.azimuth_sigma_rad.unwrap(), a2.azimuth_sigma_rad.unwrap());
    assert!((a1.azimuth_rad.unwrap() - TRUTH.mu).abs() < 4.0 * s1);
    assert!((a2.azimuth_rad.unwrap() - TRUTH.mu).abs() < 4.0 * s2);
    let w = |s: f64| 1.0 / (s * s);
    let expect =
        (a1.azimuth_rad.unwrap() * w(s1) + a2.azimuth_rad.unwrap() * w(s2)) / (w(s1) + w(s2));
    assert!((b.azimuth_rad.unwrap() - expect).abs() < 1e-12);
    assert!(b.sigma_rad.unwrap() < s1.min(s2));
    assert_eq!(b.n_reads, 182);

    let b = &est[1];
    assert!(b.status.is_trusted());
    assert_eq!(b.antennas[1].status, BearingStatus::NoReads);
    assert!(b.note.as_deref().unwrap().starts_with("port 2: no reads"));

    let b = &est[2];
    assert!(
        matches!(b.status, BearingStatus::AntennasDisagree { .. }),
        "{:?}",
        b.status
    );
    assert!(b.azimuth_rad.is_none());
    assert!(b.note.as_deref().unwrap().contains("antennas disagree"));
}

/// A raster scan through the patch pattern with tilt rows: the azimuth and
/// the elevation of the tag (fitted over the row peaks) within a degree.
#[test]
fn tilt_rows_give_the_elevation() {
    let origin = [0.0, 0.0, 1.0];
    let dev = Device {
        antennas: vec![pan_tilt_antenna(1, origin, 0.0)],
        ..Device::default()
    };
    let (az, el) = (deg(-17.0), deg(9.0));
    let p = Point3::from(origin) + direction_of(az, el) * 2.5;
    let tags = [SyntheticTag {
        epc: epc("d1"),
        position_in_device: [p.x, p.y, p.z],
    }];
    let pattern = ScanPattern::raster_deg((-80.0, 80.0, 4.0), (-30.0, 30.0, 5.0));
    let log = scan_log(&dev, &tags, &pattern, &Link::default());
    let b = estimate_bearing(&log, &dev, &epc("d1"), &BearingOptions::default()).unwrap();
    assert!(b.status.is_trusted(), "{:?}", b.note);
    assert!(
        (b.azimuth_rad.unwrap() - az).abs() < deg(1.0),
        "{}",
        b.azimuth_rad.unwrap().to_degrees()
    );
    assert!(
        (b.elevation_rad.unwrap() - el).abs() < deg(1.0),
        "{}",
        b.elevation_rad.unwrap().to_degrees()
    );
    assert!(b.elevation_sigma_rad.is_some());
    let (eaz, _) = bearing_of(&(p - Point3::from(origin))).unwrap();
    assert!((eaz - az).abs() < 1e-12);
}

/// A full turn of pan: the peak near 180 degrees straddles the wrap, and
/// there is no scan edge.
#[test]
fn full_turn_scans_wrap() {
    let dev = device(&[0.0]);
    let mut log = ReadLog::new();
    let e = epc("e1");
    let g = Gaussian {
        mu: deg(178.0),
        ..TRUTH
    };
    // Pans in [-180, 180): eq. 6 evaluated on the pan nearest the peak.
    for p in (-180..180).step_by(5) {
        let pr = deg(f64::from(p));
        let near = g.mu + (pr - g.mu + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let mut r = Read::new(0.0, TagId(0));
        r.pan_rad = Some(pr);
        r.tilt_rad = Some(0.0);
        r.rssi_dbm = Some(g.eval(near));
        log.push(&e, r);
    }
    let b = estimate_bearing(&log, &dev, &e, &BearingOptions::default()).unwrap();
    assert!(b.status.is_trusted(), "{:?}", b.note);
    let d = (b.azimuth_rad.unwrap() - g.mu).rem_euclid(std::f64::consts::TAU);
    assert!(
        d.min(std::f64::consts::TAU - d) < 1e-6,
        "{}",
        b.azimuth_rad.unwrap().to_degrees()
    );
}

#[test]
fn a_scan_without_pan_tilt_is_an_error() {
    let dev = device(&[0.0]);
    let mut log = ReadLog::new();
    let mut r = Read::new(0.0, TagId(0));
    r.rssi_dbm = Some(-50.0);
    log.push(&epc("a0"), r);
    assert_eq!(
        estimate_bearings(&log, &dev, &BearingOptions::default()).unwrap_err(),
        VisionError::NoPanTilt
    );
}
