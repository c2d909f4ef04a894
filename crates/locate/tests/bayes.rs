//! The particle filter and the grid filter against each other and against
//! noise-free truth, and their handling of thin or bad evidence.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use tagtwin_core::{Antenna, Device, Epc, Read, ReadLog, TagId, Trajectory};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::bayes::{BayesMethod, GridConfig, PfConfig, grid_filter, particle_filter};
use tagtwin_locate::bayes_driver::{BayesOptions, localize_bayes, localize_tag, prepare};
use tagtwin_locate::lut::{Lut, LutOptions};
use tagtwin_locate::model::ReadModel;
use tagtwin_locate::rounds::{RoundSource, round_table};
use tagtwin_locate::steps::{Region, Step};

fn device() -> Device {
    Device {
        antennas: vec![Antenna {
            gain_dbi: 4.0,
            beamwidth_deg: 80.0,
            ..Antenna::default()
        }],
        reader: tagtwin_core::ReaderConfig {
            tx_power_dbm: 12.0,
            ..Default::default()
        },
    }
}

/// Antenna poses on rings around `c`, looking at it, at several heights.
fn poses_around(c: Vector3<f64>) -> Vec<Isometry3<f64>> {
    let mut out = vec![];
    for ring in 0..3 {
        let r = 0.8 + 0.3 * ring as f64;
        for i in 0..36 {
            let a = i as f64 * std::f64::consts::TAU / 36.0;
            let p = c + Vector3::new(r * a.cos(), r * a.sin(), -0.4 + 0.4 * ring as f64);
            let fwd = (c - p).normalize();
            // Antenna frame: +z along fwd.
            let rot = UnitQuaternion::rotation_between(&Vector3::z(), &fwd).unwrap();
            out.push(Isometry3::from_parts(Translation3::from(p), rot));
        }
    }
    out
}

/// Steps with the *expected* counts of the model at `truth` (noise-free).
fn expected_steps(model: &dyn ReadModel, truth: Vector3<f64>, n: u32) -> Vec<Step> {
    poses_around(truth)
        .iter()
        .map(|wa| {
            let pa = wa.inverse() * Point3::from(truth);
            let p = model.p_read(&pa, 12.0);
            Step::with_counts(wa, 0, n, (p * n as f64).round() as u32)
        })
        .collect()
}

fn lut(model: &dyn ReadModel) -> Vec<Lut> {
    vec![Lut::build(
        model,
        12.0,
        &LutOptions {
            cell_m: 0.02,
            p_floor: 1e-3,
            p_ceil: 1.0 - 1e-3,
            ..LutOptions::default()
        },
    )]
}

#[test]
fn noise_free_counts_recover_the_truth() {
    let model = AnalyticModel::from_device(&device());
    let truth = Vector3::new(0.3, -0.2, 1.1);
    let steps = expected_steps(&model, truth, 200);
    let luts = lut(&model);
    let region = Region {
        min: truth - Vector3::repeat(0.6),
        max: truth + Vector3::repeat(0.6),
    };
    let g = grid_filter(
        &steps,
        &luts,
        &region,
        &GridConfig {
            coarse_m: 0.04,
            fine_m: 0.01,
        },
        false,
    );
    assert!(
        (g.mean - truth).norm() < 0.03,
        "grid {:?} vs {truth:?}",
        g.mean
    );
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
    let p = particle_filter(
        &steps,
        &luts,
        &region,
        &PfConfig {
            particles: 4000,
            ..PfConfig::default()
        },
        false,
        &mut rng,
    );
    assert!(
        (p.mean - truth).norm() < 0.03,
        "pf {:?} vs {truth:?}",
        p.mean
    );
}

#[test]
fn particle_filter_agrees_with_the_grid_on_the_same_likelihood() {
    let model = AnalyticModel::from_device(&device());
    let truth = Vector3::new(-0.1, 0.4, 0.9);
    // Few rounds per step: a broad posterior, where the two must agree on
    // its mean, not just on its peak.
    let steps = expected_steps(&model, truth + Vector3::new(0.05, -0.05, 0.03), 3);
    let luts = lut(&model);
    let region = Region {
        min: truth - Vector3::repeat(0.8),
        max: truth + Vector3::repeat(0.8),
    };
    let g = grid_filter(
        &steps,
        &luts,
        &region,
        &GridConfig {
            coarse_m: 0.02,
            fine_m: 0.02,
        },
        false,
    );
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
    let p = particle_filter(
        &steps,
        &luts,
        &region,
        &PfConfig {
            particles: 20_000,
            ..PfConfig::default()
        },
        false,
        &mut rng,
    );
    let gs = g.cov.diagonal().map(f64::sqrt);
    assert!(
        (p.mean - g.mean).norm() < 0.03,
        "pf {:?} vs grid {:?} (grid sigma {gs:?})",
        p.mean,
        g.mean
    );
}

fn synthetic_log() -> (ReadLog, Trajectory) {
    // A device walking past along x at y = -1, antenna (device frame) facing +y.
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
    let poses = times
        .iter()
        .map(|t| Isometry3::from_parts(Translation3::new(-1.0 + 0.2 * t, -1.0, 1.0), rot))
        .collect();
    let traj = Trajectory::new(times, poses).unwrap();
    let mut log = ReadLog::new();
    let read_often: Epc = "aa01".parse().unwrap();
    let read_once: Epc = "aa02".parse().unwrap();
    for round in 0..100u64 {
        let t = round as f64 * 0.1 + 0.05;
        let mut r = Read::new(t, TagId(0));
        r.round = Some(round);
        if (30..70).contains(&round) {
            log.push(&read_often, r.clone());
        }
        if round == 50 {
            log.push(&read_once, r);
        }
    }
    (log, traj)
}

/// The synthetic walk with its device (antenna at the device origin) and
/// its round table.
fn synthetic_scan() -> (ReadLog, Device, tagtwin_locate::rounds::RoundTable) {
    let (log, traj) = synthetic_log();
    let mut dev = device();
    dev.antennas[0].device_from_antenna = Isometry3::identity();
    let table = round_table(
        &log,
        Some(&traj),
        &dev,
        RoundSource::default(),
        &Default::default(),
    );
    (log, dev, table)
}

#[test]
fn thin_and_bad_evidence_get_notes_not_nans() {
    let (log, dev, table) = synthetic_scan();
    let model = AnalyticModel::from_device(&dev);
    let opts = BayesOptions::new(BayesMethod::Grid(GridConfig::default()));
    let prep = prepare(&model, &table, &opts);
    let often = localize_tag(&log.epcs[0], TagId(0), &table, &prep, &opts);
    let p = often.position.unwrap();
    assert!(p.iter().all(|v| v.is_finite()) && often.note().is_none());
    // In front of the walk (y > -1), near its middle.
    assert!(p.y > -1.0 && (p.x - 0.0).abs() < 0.6, "{p:?}");
    let once = localize_tag(&log.epcs[1], TagId(1), &table, &prep, &opts);
    assert!(once.position.is_some());
    assert!(
        once.note().as_deref().unwrap().contains("only 1 read"),
        "{:?}",
        once.note()
    );
    // A region far from every read position.
    let mut far = opts;
    far.region = Some(Region::from_array([50.0, 50.0, 0.0, 51.0, 51.0, 1.0]));
    let r = localize_tag(&log.epcs[0], TagId(0), &table, &prep, &far);
    assert!(r.position.is_none() && r.note().unwrap().contains("--region"));
    // A zero-extent axis is held fixed.
    let mut flat = opts;
    flat.region = Some(Region::from_array([-3.0, -3.0, 1.25, 3.0, 3.0, 1.25]));
    let r = localize_tag(&log.epcs[0], TagId(0), &table, &prep, &flat);
    assert!((r.position.unwrap().z - 1.25).abs() < 1e-9);
    // NaN poses: a trajectory cannot hold them, and a log with no placed
    // round leaves every tag unlocalized with a note.
    let empty = round_table(
        &log,
        None,
        &dev,
        RoundSource::default(),
        &Default::default(),
    );
    let prep = prepare(&model, &empty, &opts);
    let r = localize_tag(&log.epcs[0], TagId(0), &empty, &prep, &opts);
    assert!(r.position.is_none() && r.note().is_some());
}

#[test]
fn same_seed_same_tags_whatever_the_thread_count() {
    let (log, dev, table) = synthetic_scan();
    let model = AnalyticModel::from_device(&dev);
    let opts = BayesOptions::new(BayesMethod::Pf(PfConfig::default()));
    let prep = prepare(&model, &table, &opts);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| localize_bayes(&log, &table, &prep, &opts, &|| {}))
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn a_grid_past_its_cell_cap_runs_coarser_and_says_so() {
    let model = AnalyticModel::from_device(&device());
    let truth = Vector3::new(0.3, -0.2, 1.1);
    let steps = expected_steps(&model, truth, 200);
    let luts = lut(&model);
    let region = Region {
        min: truth - Vector3::repeat(0.6),
        max: truth + Vector3::repeat(0.6),
    };
    let run = |cell_m: f64| {
        let cfg = GridConfig {
            coarse_m: cell_m,
            fine_m: cell_m,
        };
        grid_filter(&steps[..1], &luts, &region, &cfg, false)
    };
    assert_eq!(run(0.04).coarsened_m, None);
    // 1.2 m / 4 mm = 300 cells per axis, 2.7e7 cells: over the 1e7 cap.
    let (asked, used) = run(0.004).coarsened_m.unwrap();
    assert_eq!(asked, 0.004);
    let cells = tagtwin_locate::caps::grid_cells([1.2; 3], used);
    assert!(
        used > asked && cells <= 1e7 && cells > 1e7 / 1.25f64.powi(3),
        "{used} m gives {cells} cells"
    );
}
