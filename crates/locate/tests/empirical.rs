//! The empirical read-probability model: recovery of a known step function,
//! the simulator's calibration scenario, and the model.json format.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Point3, Vector3};
use tagtwin_core::{Antenna, Device, Epc, Read, ReadLog, TagId, Trajectory, TruthTag};
use tagtwin_locate::empirical::{
    CalibrationError, CalibrationOptions, EmpiricalModel, calibrate, calibrate_with_stats,
};
use tagtwin_locate::model::ReadModel;
use tagtwin_sim::{Segment, SegmentEnd, TagSet};

/// SplitMix64 -> uniform in [0, 1).
fn uniform(mut z: u64) -> f64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// The true step function: 0.8 within 1 m in front, 0.3 from 1 to 2 m in
/// front, 0 beyond 2 m and behind.
fn p_true(p: &[f64; 3]) -> f64 {
    let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    if p[2] <= 0.0 || d >= 2.0 {
        0.0
    } else if d < 1.0 {
        0.8
    } else {
        0.3
    }
}

const ROUND_S: f64 = 0.05;
const ROUNDS_PER_TAG: u64 = 20;

struct Synthetic {
    log: ReadLog,
    trajectory: Trajectory,
    device: Device,
    truth: Vec<TruthTag>,
}

/// A reader fixed at the world origin with `A = W`, one tag at a time at
/// the centre of every 10 cm cell of x, y in [-0.5, 0.5], z in [-1, 3.5],
/// 20 rounds each, read with probability [`p_true`] at `tx_dbm`.
fn synthetic(tx_dbm: f64) -> Synthetic {
    let nz = 45usize;
    let mut positions = Vec::new();
    for k in 0..nz {
        // Start and end in front so the first and last rounds are seen.
        let iz = (k + 15) % nz;
        for iy in 0..10 {
            for ix in 0..10 {
                positions.push([
                    -0.45 + 0.1 * ix as f64,
                    -0.45 + 0.1 * iy as f64,
                    -0.95 + 0.1 * iz as f64,
                ]);
            }
        }
    }
    let mut log = ReadLog::new();
    let mut truth = Vec::new();
    for (j, p) in positions.iter().enumerate() {
        let epc: Epc = format!("e2{j:06x}").parse().unwrap();
        let r0 = j as u64 * ROUNDS_PER_TAG;
        for r in r0..r0 + ROUNDS_PER_TAG {
            if uniform(r) < p_true(p) {
                let mut read = Read::new(r as f64 * ROUND_S, TagId(0));
                read.round = Some(r);
                read.tx_power_dbm = Some(tx_dbm);
                read.rssi_dbm = Some(-50.0 - 20.0 * p[2].abs().max(0.1).log10());
                log.push(&epc, read);
            }
        }
        let mut t = TruthTag::new(epc, Vector3::from(*p));
        t.present_s = Some([
            r0 as f64 * ROUND_S - 0.5 * ROUND_S,
            (r0 + ROUNDS_PER_TAG - 1) as f64 * ROUND_S + 0.5 * ROUND_S,
        ]);
        truth.push(t);
    }
    let end = positions.len() as f64 * ROUNDS_PER_TAG as f64 * ROUND_S;
    let times: Vec<f64> = (0..=((end + 2.0) / 0.5) as usize)
        .map(|i| -1.0 + 0.5 * i as f64)
        .collect();
    let poses = vec![Isometry3::identity(); times.len()];
    Synthetic {
        log,
        trajectory: Trajectory::new(times, poses).unwrap(),
        device: Device {
            antennas: vec![Antenna::default()],
            ..Device::default()
        },
        truth,
    }
}

fn fit(s: &Synthetic) -> EmpiricalModel {
    calibrate(
        &s.log,
        Some(&s.trajectory),
        &s.device,
        &s.truth,
        &CalibrationOptions::default(),
    )
    .unwrap()
}

#[test]
fn recovers_a_known_step_function() {
    let s = synthetic(20.0);
    let (m, stats) = calibrate_with_stats(
        &s.log,
        Some(&s.trajectory),
        &s.device,
        &s.truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert_eq!(stats.reads_outside_windows, 0);
    assert_eq!(stats.truth_tags_with_trials, s.truth.len());
    assert_eq!(m.levels.len(), 1);
    let l = &m.levels[0];
    assert!((l.tx_power_dbm - 20.0).abs() < 1e-9);
    // Every round of every tag is a trial: unseen rounds between reads are
    // interpolated, the unread ones after the last read synthesized.
    assert_eq!(l.trials, s.truth.len() as u64 * ROUNDS_PER_TAG);
    assert!(stats.synthesized_trials < ROUNDS_PER_TAG, "{stats:?}");
    assert_eq!(l.reads, s.log.reads.len() as u64);
    assert_eq!(l.dims, [10, 10, 45]);
    let p = |x: f64, y: f64, z: f64| m.p_read(&Point3::new(x, y, z), 20.0);
    let near = p(0.0, 0.0, 0.5);
    assert!((near - 0.8).abs() < 0.1, "p at 0.5 m in front = {near}");
    assert!((p(0.2, -0.2, 0.4) - 0.8).abs() < 0.1);
    assert!(p(0.0, 0.0, 3.0) < 0.05, "p at 3 m = {}", p(0.0, 0.0, 3.0));
    assert!(p(0.0, 0.0, -0.5) < 0.05, "behind = {}", p(0.0, 0.0, -0.5));
    // Outside the grid: the backbone.
    assert!(p(0.0, 0.0, 6.0) < 0.05);
    assert!(p(0.0, 0.0, -3.0) < 0.05);
    assert!(p(2.0, 0.0, 0.0) < 0.2);
    // Between: the 0.3 shell.
    let mid = p(0.0, 0.0, 1.5);
    assert!((mid - 0.3).abs() < 0.12, "p at 1.5 m = {mid}");
    // The raw counts are the data.
    assert_eq!(l.n.iter().map(|&v| u64::from(v)).sum::<u64>(), l.trials);
    assert_eq!(l.k.iter().map(|&v| u64::from(v)).sum::<u64>(), l.reads);
    // RSSI: fit plus a sane sd; none needed behind.
    let (mu, sd) = m.rssi(&Point3::new(0.0, 0.0, 0.5), 20.0).unwrap();
    let expect = -50.0 - 20.0 * 0.5f64.log10();
    assert!((mu - expect).abs() < 1.5, "rssi {mu} vs {expect}");
    assert!((1.0..3.0).contains(&sd), "sd {sd}");
    // Range: beyond 2 m, not absurd.
    let r = m.max_range_m(20.0);
    assert!((2.0..30.0).contains(&r), "max range {r}");
}

#[test]
fn without_presence_windows_every_round_is_a_non_read() {
    let mut s = synthetic(20.0);
    for t in &mut s.truth {
        t.present_s = None;
    }
    let (m, stats) = calibrate_with_stats(
        &s.log,
        Some(&s.trajectory),
        &s.device,
        &s.truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert!(stats.median_read_span_fraction.unwrap() < 0.05);
    assert_eq!(stats.truth_tags_with_window, 0);
    // The model is wrong (diluted), which the CLI warns about.
    assert!(m.p_read(&Point3::new(0.0, 0.0, 0.5), 20.0) < 0.1);
}

#[test]
fn one_level_per_power_and_errors() {
    let a = synthetic(20.0);
    let mut log = a.log.clone();
    // A second recording at 12 dBm, 1000 s later.
    let b = synthetic(12.0);
    let shift = 1000.0;
    let mut truth = a.truth.clone();
    for r in &b.log.reads {
        let mut r2 = r.clone();
        r2.time_s += shift;
        r2.round = r.round.map(|x| x + 1_000_000);
        let epc = b.log.epc(r.tag).clone();
        let epc: Epc = format!("ff{}", epc).parse().unwrap();
        log.push(&epc, r2);
    }
    for t in &b.truth {
        let mut t2 = t.clone();
        t2.epc = format!("ff{}", t.epc).parse().unwrap();
        t2.present_s = t.present_s.map(|[x, y]| [x + shift, y + shift]);
        truth.push(t2);
    }
    let end = shift + 2.0 + b.trajectory.span_s().unwrap().1;
    let times: Vec<f64> = (0..=((end + 1.0) / 0.5) as usize)
        .map(|i| -1.0 + 0.5 * i as f64)
        .collect();
    let traj = Trajectory::new(times.clone(), vec![Isometry3::identity(); times.len()]).unwrap();
    let m = calibrate(
        &log,
        Some(&traj),
        &a.device,
        &truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    let levels: Vec<f64> = m.levels.iter().map(|l| l.tx_power_dbm).collect();
    assert_eq!(levels, vec![12.0, 20.0]);
    assert!(m.check_power(12.4).is_ok());
    assert!(m.check_power(19.2).is_ok());
    let e = m.check_power(16.0).unwrap_err();
    assert!(e.contains("12.0 dBm") && e.contains("20.0 dBm"), "{e}");
    assert!(m.describe().contains("12.0 dBm"));

    // Errors.
    let opts = CalibrationOptions::default();
    assert_eq!(
        calibrate(&a.log, Some(&a.trajectory), &a.device, &[], &opts).unwrap_err(),
        CalibrationError::NoTruth
    );
    assert!(matches!(
        calibrate(&a.log, None, &a.device, &a.truth, &opts).unwrap_err(),
        CalibrationError::NoPlacedRounds { .. }
    ));
    let mut late = a.truth.clone();
    for t in &mut late {
        t.present_s = Some([1e6, 1e6 + 1.0]);
    }
    assert!(matches!(
        calibrate(&a.log, Some(&a.trajectory), &a.device, &late, &opts).unwrap_err(),
        CalibrationError::NoTrials { .. }
    ));
    let never: Vec<TruthTag> = a
        .truth
        .iter()
        .map(|t| {
            let mut t2 = t.clone();
            t2.epc = format!("00{}", t.epc).parse().unwrap();
            t2
        })
        .collect();
    assert!(matches!(
        calibrate(&a.log, Some(&a.trajectory), &a.device, &never, &opts).unwrap_err(),
        CalibrationError::NoReads { .. }
    ));
    let bad = CalibrationOptions {
        cell_m: 0.0,
        ..opts
    };
    assert!(matches!(
        calibrate(&a.log, Some(&a.trajectory), &a.device, &a.truth, &bad).unwrap_err(),
        CalibrationError::BadOptions(_)
    ));
}

#[test]
fn json_round_trip_and_corruption() {
    let s = synthetic(20.0);
    let mut m = fit(&s);
    m.source = "synthetic step".into();
    let json = m.to_json_string();
    let back = EmpiricalModel::from_json(json.as_bytes(), "model.json").unwrap();
    // NaN != NaN, so compare the bytes and the non-NaN fields.
    assert_eq!(back.to_json_string(), json);
    assert_eq!(back.levels[0].p, m.levels[0].p);
    assert_eq!(back.levels[0].logistic, m.levels[0].logistic);
    assert_eq!(back.levels[0].rssi_fit, m.levels[0].rssi_fit);
    assert_eq!(back.levels[0].rssi_sd, m.levels[0].rssi_sd);
    let nan_same = back.levels[0]
        .rssi_mean
        .iter()
        .zip(&m.levels[0].rssi_mean)
        .all(|(a, b)| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
    assert!(nan_same);
    let q = Point3::new(0.1, -0.2, 0.7);
    assert_eq!(back.p_read(&q, 20.0), m.p_read(&q, 20.0));

    // Truncated: names the file, line and column.
    let cut = &json.as_bytes()[..json.len() / 2];
    let e = EmpiricalModel::from_json(cut, "model.json").unwrap_err();
    assert!(e.starts_with("model.json:"), "{e}");
    assert!(e.contains("EOF"), "{e}");
    let line_col = e.split(':').nth(1).unwrap();
    assert!(line_col.parse::<usize>().unwrap() > 1, "{e}");

    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let corrupt = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut w = v.clone();
        f(&mut w);
        EmpiricalModel::from_json(w.to_string().as_bytes(), "model.json").unwrap_err()
    };
    let e = corrupt(&|w| w["version"] = 2.into());
    assert!(e.contains("version 2"), "{e}");
    let e = corrupt(&|w| w["levels"][0]["dims"][2] = 44.into());
    assert!(e.contains("dims") && e.contains("cells"), "{e}");
    let e = corrupt(&|w| w["levels"][0]["p"][3] = 1.5.into());
    assert!(e.contains("p[3]") && e.contains("[0, 1]"), "{e}");
    let e = corrupt(&|w| w["cell_m"] = 0.0.into());
    assert!(e.contains("cell_m"), "{e}");
    let e = corrupt(&|w| w["levels"] = serde_json::Value::Array(vec![]));
    assert!(e.contains("no power level"), "{e}");
    let e = corrupt(&|w| w["levels"][0]["k"][0] = 1000.into());
    assert!(e.contains("exceeds"), "{e}");
    v["levels"][0]["p"][0] = serde_json::Value::Null;
    let e = EmpiricalModel::from_json(v.to_string().as_bytes(), "m.json").unwrap_err();
    assert!(e.starts_with("m.json:"), "{e}");
}

/// The simulator's rack-calibration scene, every 7th cell.
#[test]
fn simulated_calibration_is_plausible() {
    let mut sc = tagtwin_sim::preset("rack-calibration", 3).unwrap();
    // The configured link (the plausibility figures below are of the
    // nominal reader; a drawn one is weaker or stronger).
    sc.config = sc.config.with_modelled_physics_only();
    let kept: Vec<usize> = (0..sc.scene.tags.len()).step_by(7).collect();
    sc.segments = kept
        .iter()
        .map(|&i| Segment {
            tags: TagSet::One(i),
            end: SegmentEnd::Rounds(20),
        })
        .collect();
    let ds = tagtwin_sim::simulate(&sc, 3, &mut |_| {}).unwrap();
    let truth: Vec<TruthTag> = ds
        .truth
        .iter()
        .filter(|t| t.present_s.is_some())
        .cloned()
        .collect();
    assert_eq!(truth.len(), kept.len());
    let (m, stats) = calibrate_with_stats(
        &ds.reads,
        Some(&ds.trajectory_true),
        &ds.device,
        &truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    // Rounds without reads get interpolated times, so a few near window
    // boundaries land in the neighbour's window.
    assert!(
        stats.reads_outside_windows * 100 < ds.reads.reads.len(),
        "{stats:?}"
    );
    assert_eq!(stats.truth_tags_with_trials, truth.len(), "{stats:?}");
    assert_eq!(m.levels.len(), 1);
    let tx = m.levels[0].tx_power_dbm;
    let p = |z: f64| m.p_read(&Point3::new(0.0, 0.0, z), tx);
    let along: Vec<f64> = [0.3, 0.6, 1.0, 1.5, 2.0, 2.5, 3.0]
        .iter()
        .map(|&z| p(z))
        .collect();
    for w in along.windows(2) {
        assert!(w[1] <= w[0] + 0.05, "p along the boresight {along:?}");
    }
    assert!(along[0] > along[6] + 0.5, "{along:?}");
    assert!(p(0.5) > 0.7, "p at 0.5 m = {}", p(0.5));
    assert!(p(3.0) < 0.05, "p at 3 m = {}", p(3.0));
    assert!(p(-0.5) < p(0.5), "back {} vs front {}", p(-0.5), p(0.5));
    let r = m.max_range_m(tx);
    assert!((2.0..30.0).contains(&r), "max range {r}");
}

/// The synthetic recording with the reader's (constant) pose given only
/// every 30 s, as a tracker reports a device that does not move.
#[test]
fn a_reader_standing_still_with_poses_30_s_apart_calibrates() {
    let mut s = synthetic(12.0);
    let end = *s.trajectory.times_s().last().unwrap();
    let times: Vec<f64> = (0..=((end + 1.0) / 30.0).ceil() as usize)
        .map(|i| -1.0 + 30.0 * i as f64)
        .collect();
    let poses = vec![Isometry3::identity(); times.len()];
    s.trajectory = Trajectory::new(times, poses).unwrap();
    let (model, stats) = calibrate_with_stats(
        &s.log,
        Some(&s.trajectory),
        &s.device,
        &s.truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert_eq!(stats.rounds_placed, stats.rounds);
    assert_eq!(stats.bridged_static_gaps, s.trajectory.len() - 1);
    let base = fit(&synthetic(12.0));
    let (a, b) = (&model.levels[0], &base.levels[0]);
    assert_eq!(
        (a.trials, a.reads, &a.n, &a.k),
        (b.trials, b.reads, &b.n, &b.k)
    );
}

/// A 30 s tracking gap across which the reader moved 1 cm: its rounds
/// stay unplaced.
#[test]
fn a_gap_across_which_the_reader_moved_still_drops_its_rounds() {
    let mut s = synthetic(12.0);
    let (times, poses): (Vec<f64>, Vec<Isometry3<f64>>) = s
        .trajectory
        .times_s()
        .iter()
        .filter(|t| !(**t > 100.0 && **t < 130.0))
        .map(|&t| {
            let x = if t >= 130.0 { 0.01 } else { 0.0 };
            (t, Isometry3::translation(x, 0.0, 0.0))
        })
        .unzip();
    s.trajectory = Trajectory::new(times, poses).unwrap();
    let (_, stats) = calibrate_with_stats(
        &s.log,
        Some(&s.trajectory),
        &s.device,
        &s.truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert_eq!(stats.bridged_static_gaps, 0);
    let unplaced = stats.rounds - stats.rounds_placed;
    assert!((590..=600).contains(&unplaced), "{unplaced}");
}
