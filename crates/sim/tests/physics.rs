//! The simulator against closed forms: Friis, phase slope, range cut-off,
//! per-channel offsets, Gen2 round lengths, determinism.
#![allow(clippy::unwrap_used)]

use std::f64::consts::TAU;

use nalgebra::{Isometry3, Point3, Vector3};
use tagtwin_core::{Trajectory, wavelength_m};
use tagtwin_rf::{ChannelPlan, Reflector};
use tagtwin_sim::scene::forward_antenna;
use tagtwin_sim::*;

/// Antenna at the origin looking along +x (device frame = antenna rest pose
/// turned back), tags given, multipath and all noise off.
fn bench_scenario(tags: Vec<[f64; 3]>, rounds: u32) -> Scenario {
    let mut config = SimConfig {
        multipath: false,
        fading_sigma_db: 0.0,
        rssi_noise_db: 0.0,
        rssi_step_db: 0.0,
        phase_noise_rad: 0.0,
        phase_bits: 24,
        channel_plan: ChannelPlan::Custom(vec![915e6]),
        ..SimConfig::default()
    };
    config.gen2.decode_failure_prob = 0.0;
    config.gen2.frames_per_round = 15;
    let scene = Scene {
        fixtures: vec![],
        reflectors: vec![Reflector::floor(-10.0, -0.5)],
        tags: tags
            .iter()
            .enumerate()
            .map(|(i, p)| SimTag {
                epc: format!("{i:024x}"),
                position: *p,
                // Broadside to the +x boresight: the dipole's peak faces the reader.
                axis: [0.0, 0.0, 1.0],
                fixture: "bench".into(),
            })
            .collect(),
        markers: vec![],
        floor: [-1.0, -1.0, 1.0, 1.0],
        objects: vec![],
        zones: vec![],
    };
    Scenario {
        name: "bench".into(),
        description: "test bench".into(),
        scene,
        device_from_antenna: forward_antenna([0.0, 0.0, 0.0]),
        camera: None,
        motion: Motion::Static(Isometry3::identity()),
        segments: vec![Segment {
            tags: TagSet::All,
            end: SegmentEnd::Rounds(rounds),
        }],
        pan_tilt: vec![],
        config,
    }
}

#[test]
fn free_space_rssi_is_friis_within_0_1_db() {
    let ds_dist = [0.5, 1.0, 2.0, 3.5];
    for d in ds_dist {
        let sc = bench_scenario(vec![[d, 0.0, 0.0]], 5);
        let ds = simulate(&sc, 1, &mut |_| {}).unwrap();
        assert!(!ds.reads.reads.is_empty(), "no reads at {d} m");
        let lambda = wavelength_m(915e6);
        let expect = sc
            .config
            .link
            .received_power_dbm_free_space(d, lambda, 0.0, 0.0);
        for r in &ds.reads.reads {
            let got = r.rssi_dbm.unwrap();
            assert!(
                (got - expect).abs() < 0.1,
                "at {d} m: rssi {got} vs Friis {expect}"
            );
        }
    }
}

#[test]
fn phase_slope_is_four_pi_over_lambda() {
    // The device walks away along the boresight at 0.1 m/s, 1 m to 2 m.
    let mut sc = bench_scenario(vec![[3.0, 0.0, 0.0]], 0);
    let dur = 10.0;
    let n = 1001;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * dur / (n - 1) as f64).collect();
    let poses = times
        .iter()
        .map(|t| Isometry3::translation(1.0 - 0.1 * t, 0.0, 0.0))
        .collect();
    sc.motion = Motion::Path(Trajectory::new(times, poses).unwrap());
    sc.segments = vec![Segment {
        tags: TagSet::All,
        end: SegmentEnd::Duration(dur),
    }];
    let ds = simulate(&sc, 3, &mut |_| {}).unwrap();
    let reads = &ds.reads.reads;
    assert!(reads.len() > 200, "{} reads", reads.len());
    // Unwrap along time and fit phase against distance.
    let mut prev = reads[0].phase_rad.unwrap();
    let mut acc = prev;
    let mut xs = vec![];
    let mut ys = vec![];
    for r in reads {
        let p = r.phase_rad.unwrap();
        let mut dp = p - prev;
        dp -= TAU * (dp / TAU).round();
        acc += dp;
        prev = p;
        let dist = 3.0
            - ds.trajectory_true
                .interpolate(r.time_s)
                .unwrap()
                .translation
                .x;
        xs.push(dist);
        ys.push(acc);
    }
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let slope = sxy / sxx;
    let expect = 4.0 * std::f64::consts::PI / wavelength_m(915e6);
    assert!(
        (slope - expect).abs() / expect < 1e-4,
        "slope {slope} vs {expect}"
    );
}

#[test]
fn no_reads_beyond_the_link_budget_range() {
    let mut sc = bench_scenario(vec![], 200);
    sc.config.fading_sigma_db = 2.0;
    let lambda = wavelength_m(915e6);
    let lb = sc.config.link;
    let r_max = lb.max_range_m(lambda) * 10f64.powf(3.0 * 2.0 / 20.0);
    let inside = lb.max_range_m(lambda) * 0.5;
    let mut tags = vec![[inside, 0.0, 0.0]];
    for k in 0..5 {
        tags.push([r_max * (1.01 + 0.2 * k as f64), 0.3 * k as f64, 0.0]);
    }
    sc = bench_scenario(tags, 200);
    sc.config.fading_sigma_db = 2.0;
    let ds = simulate(&sc, 5, &mut |_| {}).unwrap();
    let per = ds.reads.reads_per_tag();
    assert!(per[0] >= 190, "tag well inside range read {} / 200", per[0]);
    assert!(
        per[1..].iter().all(|&n| n == 0),
        "reads beyond range: {per:?}"
    );
}

#[test]
fn per_channel_offsets_are_constant_per_channel() {
    let mut sc = bench_scenario(vec![[1.5, 0.2, 0.1]], 400);
    sc.config.channel_plan = ChannelPlan::Fcc;
    sc.config.dwell_s = 0.01;
    let ds = simulate(&sc, 9, &mut |_| {}).unwrap();
    let mut by_ch: std::collections::BTreeMap<u64, Vec<f64>> = Default::default();
    for r in &ds.reads.reads {
        by_ch
            .entry(r.frequency_hz.unwrap() as u64)
            .or_default()
            .push(r.phase_rad.unwrap());
    }
    assert!(by_ch.len() >= 20, "only {} channels visited", by_ch.len());
    let mut firsts = vec![];
    for (f, v) in &by_ch {
        let spread =
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread < 1e-9, "channel {f} Hz: phase spread {spread}");
        firsts.push(v[0]);
    }
    // Offsets differ between channels (random per channel).
    let distinct = firsts
        .windows(2)
        .filter(|w| (w[0] - w[1]).abs() > 1e-3)
        .count();
    assert!(distinct > firsts.len() / 2);
}

#[test]
fn rounds_grow_with_tags_in_the_field() {
    let dur_per_round = |n: usize| {
        let tags = (0..n)
            .map(|i| [1.0, -0.3 + 0.6 * i as f64 / n as f64, 0.0])
            .collect();
        let sc = bench_scenario(tags, 50);
        let ds = simulate(&sc, 2, &mut |_| {}).unwrap();
        ds.stats.duration_s / ds.stats.rounds as f64
    };
    let (a, b) = (dur_per_round(2), dur_per_round(64));
    assert!(b > 10.0 * a, "round length {a} s for 2 tags, {b} s for 64");
}

#[test]
fn collisions_lose_replies_with_one_frame() {
    let tags = (0..50)
        .map(|i| [1.0, -0.3 + 0.6 * i as f64 / 50.0, 0.0])
        .collect();
    let mut sc = bench_scenario(tags, 40);
    sc.config.gen2.frames_per_round = 1;
    let ds = simulate(&sc, 4, &mut |_| {}).unwrap();
    let per_round = ds.stats.reads as f64 / ds.stats.rounds as f64;
    // Slotted ALOHA with N = 64 slots and n = 50 tags: n (1 - 1/N)^(n-1) ~ 23 singletons.
    let expect = 50.0 * (1.0f64 - 1.0 / 64.0).powi(49);
    assert!(
        (per_round - expect).abs() < 3.0,
        "{per_round} reads per round, expected about {expect}"
    );
    assert!(ds.stats.lost_to_collisions > 0);
}

#[test]
fn same_seed_same_data_any_thread_count() {
    let sc = preset("retail-rack", 11).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| simulate(&sc, 11, &mut |_| {}).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.reads, b.reads);
    assert_eq!(a.trajectory_est, b.trajectory_est);
    let c = simulate(&preset("retail-rack", 12).unwrap(), 12, &mut |_| {}).unwrap();
    assert_ne!(a.reads.reads.len(), 0);
    assert_ne!(a.reads, c.reads);
}

#[test]
fn estimated_trajectory_departs_from_truth_by_the_configured_noise() {
    let sc = preset("retail-rack", 1).unwrap();
    let ds = simulate(&sc, 1, &mut |_| {}).unwrap();
    let errs: Vec<f64> = ds
        .trajectory_true
        .poses()
        .iter()
        .zip(ds.trajectory_est.poses())
        .map(|(a, b)| (a.translation.vector - b.translation.vector).norm())
        .collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    // White 1 cm per axis (1.7 cm in 3D) plus a 4 mm/sqrt(s) walk over 120 s.
    assert!(rms > 0.015 && rms < 0.15, "rms {rms}");
}

#[test]
fn presets_have_what_their_papers_describe() {
    let rr = preset("retail-rack", 1).unwrap();
    assert_eq!(rr.scene.tags.len(), 40);
    let sm = preset("shelf-markers", 1).unwrap();
    assert_eq!((sm.scene.tags.len(), sm.scene.markers.len()), (36, 6));
    assert!((sm.config.phase_period_rad - std::f64::consts::PI).abs() < 1e-12);
    let st = preset("store", 1).unwrap();
    assert!(st.scene.tags.len() >= 10_000);
    assert!(st.scene.fixtures.len() >= 20);
    let cal = preset("rack-calibration", 1).unwrap();
    // Every cell centre lies on the 10 cm lattice offset by 5 cm.
    for t in cal.scene.tags.iter().take(500) {
        for c in t.position {
            let f = ((c - 0.05) / 0.1).round() * 0.1 + 0.05;
            assert!((c - f).abs() < 1e-9);
        }
    }
    // The calibration antenna sits at (0, 0, 1) looking along +x.
    let wa = rr_antenna(&cal);
    assert!((wa.translation.vector - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
    assert!((wa.rotation * Vector3::z() - Vector3::x()).norm() < 1e-9);
    let _ = Point3::<f64>::origin();
}

fn rr_antenna(sc: &Scenario) -> Isometry3<f64> {
    sc.motion.pose(0.0) * sc.device_from_antenna
}

#[test]
fn one_tag_segments_record_presence_windows() {
    let mut sc = bench_scenario(vec![[1.0, 0.0, 0.0], [1.2, 0.1, 0.0]], 0);
    sc.segments = vec![
        Segment {
            tags: TagSet::One(0),
            end: SegmentEnd::Rounds(20),
        },
        Segment {
            tags: TagSet::One(1),
            end: SegmentEnd::Rounds(20),
        },
    ];
    let ds = simulate(&sc, 1, &mut |_| {}).unwrap();
    let [a0, a1] = ds.truth[0].present_s.unwrap();
    let [b0, b1] = ds.truth[1].present_s.unwrap();
    assert_eq!(a0, 0.0);
    assert!(a1 > a0 && (b0 - a1).abs() < 1e-12 && b1 > b0);
    for r in &ds.reads.reads {
        let [lo, hi] = ds.truth[r.tag.0 as usize].present_s.unwrap();
        assert!(r.time_s >= lo - 1e-6 && r.time_s <= hi + 1e-6);
    }
    let per = ds.reads.reads_per_tag();
    assert!(per[0] >= 18 && per[1] >= 18, "{per:?}");
    assert_eq!(ds.stats.rounds, 40);
}
