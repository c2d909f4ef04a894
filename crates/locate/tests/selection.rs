//! The pipeline over a selection of a scan's tags (an EPC shard): every
//! selected tag gets the row it gets in the whole scan, whatever the
//! method, once the scan-level quantities are fixed.
#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tagtwin_core::{
    Antenna, Device, Epc, Flag, Read, ReadLog, TagEstimate, TagId, Trajectory, align_reads,
};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::pipeline::{self, Efficiency, NoProgress};
use tagtwin_locate::{EpcShard, Method, PipelineConfig, ScanEvidence};

/// A walk past 24 tags along x at y = -1 (antenna facing +y), 200 rounds;
/// tag `i` sits at x = 0.2 i - 2.3 and is read in the rounds whose antenna
/// passes within 1 m of it (the even ones with phase).
fn scan() -> (ReadLog, Trajectory, Device) {
    let times: Vec<f64> = (0..=200).map(|i| i as f64 * 0.1).collect();
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
    let poses = times
        .iter()
        .map(|t| Isometry3::from_parts(Translation3::new(-3.0 + 0.3 * t, -1.0, 1.0), rot))
        .collect();
    let traj = Trajectory::new(times, poses).unwrap();
    let mut log = ReadLog::new();
    let epcs: Vec<Epc> = (0..24)
        .map(|i| format!("3034{i:08x}").parse().unwrap())
        .collect();
    for round in 0..195u64 {
        let t = round as f64 * 0.1 + 0.05;
        let x = -3.0 + 0.3 * t;
        for (i, epc) in epcs.iter().enumerate() {
            let tag_x = 0.2 * i as f64 - 2.3;
            let d = (tag_x - x).abs();
            if d > 1.0 || (round + i as u64).is_multiple_of(3) {
                continue;
            }
            let mut r = Read::new(t, TagId(0));
            r.round = Some(round);
            r.rssi_dbm = Some(-50.0 - 10.0 * d);
            if i % 2 == 0 {
                r.phase_rad = Some(
                    (4.0 * std::f64::consts::PI * (1.0 + d * d).sqrt() / 0.3276)
                        .rem_euclid(std::f64::consts::TAU),
                );
            }
            log.push(epc, r);
        }
    }
    // Low power: a small model table, so the test stays quick.
    let device = Device {
        antennas: vec![Antenna {
            gain_dbi: 4.0,
            beamwidth_deg: 80.0,
            ..Antenna::default()
        }],
        reader: tagtwin_core::ReaderConfig {
            tx_power_dbm: 12.0,
            ..Default::default()
        },
    };
    (log, traj, device)
}

fn rows_of(
    scan: &ScanEvidence<'_>,
    method: Method,
    efficiency: Efficiency,
    model: &AnalyticModel,
) -> Vec<TagEstimate> {
    let mut cfg = PipelineConfig::with_method(method);
    cfg.bayes.efficiency = efficiency;
    cfg.bayes.particles = 64;
    // auto's pf fallback, so its shards share the scan-level efficiency too
    // (the default centroid fallback has no scan-level quantity).
    cfg.fallback = pipeline::Fallback::Pf;
    pipeline::run(scan, model, &cfg, &NoProgress).rows
}

#[test]
fn shards_give_the_rows_of_the_whole_scan() {
    let (log, traj, device) = scan();
    let al = align_reads(&log, Some(&traj), &device, &Default::default());
    let model = AnalyticModel::from_device(&device);
    let whole = ScanEvidence::new(&log, Some(&traj), &device, &al);
    for method in [Method::Centroid, Method::Pf, Method::Auto] {
        let want = rows_of(&whole, method, Efficiency::Fixed(0.8), &model);
        assert_eq!(want.len(), 24);
        if method == Method::Auto {
            // Both of auto's paths run: tags with phase go through sar (a
            // sar row that fails its checks goes to pf, saying why), the
            // others straight to pf.
            let after_sar = want
                .iter()
                .filter(|r| r.flags.iter().any(|f| matches!(f, Flag::SarFailed(_))))
                .count();
            assert!(after_sar > 0 && after_sar < want.len(), "{want:?}");
        }
        let mut got: Vec<TagEstimate> = Vec::new();
        for k in 1..=3 {
            let shard = EpcShard::new(k, 3).unwrap();
            let part =
                ScanEvidence::new(&log, Some(&traj), &device, &al).with_tags(|e| shard.contains(e));
            let rows = rows_of(&part, method, Efficiency::Fixed(0.8), &model);
            assert_eq!(rows.len(), part.n_selected());
            assert!(rows.iter().all(|r| shard.contains(&r.epc)));
            got.extend(rows);
        }
        got.sort_by(|a, b| a.epc.cmp(&b.epc));
        let mut want = want;
        want.sort_by(|a, b| a.epc.cmp(&b.epc));
        assert_eq!(got, want, "{method:?}");
    }
}

#[test]
fn an_efficiency_estimated_on_a_selection_still_gives_a_row_per_selected_tag() {
    let (log, traj, device) = scan();
    let al = align_reads(&log, Some(&traj), &device, &Default::default());
    let model = AnalyticModel::from_device(&device);
    let keep: Vec<Epc> = log.epcs.iter().step_by(2).cloned().collect();
    let part = ScanEvidence::new(&log, Some(&traj), &device, &al).with_tags(|e| keep.contains(e));
    for method in [Method::Pf, Method::Auto] {
        let rows = rows_of(&part, method, Efficiency::Auto, &model);
        let epcs: Vec<Epc> = rows.iter().map(|r| r.epc.clone()).collect();
        assert_eq!(epcs, keep, "{method:?}: the selected tags, in tag order");
        assert!(rows.iter().all(|r| r.position.is_some()), "{rows:?}");
    }
}
