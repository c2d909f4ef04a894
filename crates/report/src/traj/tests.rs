//! Tests of the trajectory evaluation, against evo's figures.

use super::*;
use nalgebra::{Translation3, Unit};

fn traj(times: &[f64], poses: Vec<Pose>) -> Trajectory {
    Trajectory::new(times.to_vec(), poses).unwrap()
}

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose::translation(x, y, z)
}

/// A wiggly 3D curve with changing orientation (not planar).
fn curve(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|k| {
            let s = k as f64 * 0.1;
            let t = Translation3::new(
                s.cos() * 2.0,
                (1.3 * s).sin(),
                0.3 * s + 0.2 * (3.0 * s).sin(),
            );
            let r = UnitQuaternion::from_euler_angles(0.1 * s, -0.2 * s, 0.3 * s.sin());
            Pose::from_parts(t, r)
        })
        .collect()
}

fn known_transform() -> (Matrix3<f64>, Vector3<f64>) {
    let axis = Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
    let r = Rotation3::from_axis_angle(&axis, 1.1);
    (*r.matrix(), Vector3::new(4.0, -2.5, 0.75))
}

#[test]
fn umeyama_recovers_a_known_se3_exactly() {
    let truth = curve(200);
    let (r, t) = known_transform();
    // est = T⁻¹ · truth, so the alignment est -> truth is T.
    let a_true = Alignment {
        mode: AlignMode::Se3,
        rotation: r,
        translation_m: t,
        scale: 1.0,
        n_pairs: 0,
    };
    let from: Vec<Vector3<f64>> = truth
        .iter()
        .map(|p| r.transpose() * (p.translation.vector - t))
        .collect();
    let to: Vec<Vector3<f64>> = truth.iter().map(|p| p.translation.vector).collect();
    let a = umeyama(&from, &to, AlignMode::Se3).unwrap();
    assert!((a.rotation - r).abs().max() < 1e-9, "{}", a.rotation - r);
    assert!((a.translation_m - t).abs().max() < 1e-9);
    assert_eq!(a.scale, 1.0);
    // Applying it maps the points back.
    for (x, y) in from.iter().zip(&to) {
        let p = a.apply(&Pose::from_parts((*x).into(), UnitQuaternion::identity()));
        assert!((p.translation.vector - y).norm() < 1e-9);
        let q = a_true.apply(&Pose::from_parts((*x).into(), UnitQuaternion::identity()));
        assert!((q.translation.vector - y).norm() < 1e-9);
    }
}

#[test]
fn umeyama_recovers_a_known_sim3_exactly() {
    let truth = curve(150);
    let (r, t) = known_transform();
    let s = 0.37;
    let from: Vec<Vector3<f64>> = truth
        .iter()
        .map(|p| r.transpose() * (p.translation.vector - t) / s)
        .collect();
    let to: Vec<Vector3<f64>> = truth.iter().map(|p| p.translation.vector).collect();
    let a = umeyama(&from, &to, AlignMode::Sim3).unwrap();
    assert!((a.rotation - r).abs().max() < 1e-9);
    assert!((a.translation_m - t).abs().max() < 1e-9);
    assert!((a.scale - s).abs() < 1e-9, "scale {}", a.scale);
    // SE(3) on the same points gets the scale wrong, so it cannot be exact.
    let b = umeyama(&from, &to, AlignMode::Se3).unwrap();
    assert!((b.translation_m - t).norm() > 1e-3);
}

#[test]
fn umeyama_handles_a_reflection_and_planar_points() {
    // Planar points (z = 0) and a rotation of 180 degrees about z: the
    // covariance has rank 2, the determinant test picks a rotation.
    let from: Vec<Vector3<f64>> = (0..20)
        .map(|k| Vector3::new(k as f64 * 0.1, (k as f64 * 0.7).sin(), 0.0))
        .collect();
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let to: Vec<Vector3<f64>> = from.iter().map(|x| rz * x).collect();
    let a = umeyama(&from, &to, AlignMode::Se3).unwrap();
    assert!((a.rotation.determinant() - 1.0).abs() < 1e-12);
    assert!((a.rotation - rz.matrix()).abs().max() < 1e-9);
}

#[test]
fn umeyama_needs_three_points_and_a_plane() {
    let p = |x: f64| Vector3::new(x, 2.0 * x, 0.0);
    let e = umeyama(&[p(0.0), p(1.0)], &[p(0.0), p(1.0)], AlignMode::Se3).unwrap_err();
    assert_eq!(
        e,
        TrajEvalError::TooFewForAlignment {
            mode: AlignMode::Se3,
            n: 2
        }
    );
    assert!(e.to_string().contains("at least 3"), "{e}");
    let line = [p(0.0), p(1.0), p(2.0), p(3.0)];
    let e = umeyama(&line, &line, AlignMode::Sim3).unwrap_err();
    assert!(matches!(e, TrajEvalError::Degenerate { n: 4, .. }), "{e}");
}

#[test]
fn ate_of_a_trajectory_against_itself_is_zero() {
    let times: Vec<f64> = (0..120).map(|k| 100.0 + k as f64 * 0.033).collect();
    let t = traj(&times, curve(120));
    for align in [AlignMode::None, AlignMode::Se3, AlignMode::Sim3] {
        let cfg = TrajEvalConfig {
            align,
            rpe: Some(RpeConfig {
                delta: RpeDelta::Metres(0.5),
                ..RpeConfig::default()
            }),
            ..TrajEvalConfig::default()
        };
        let ev = evaluate_trajectories(&t, &t, &cfg).unwrap();
        assert_eq!(ev.association.n_pairs, 120);
        assert!(
            ev.ape_translation_m.max < 1e-9,
            "{align:?}: {:?}",
            ev.ape_translation_m
        );
        let rpe = ev.rpe.unwrap();
        assert!(rpe.translation_m.n > 0);
        assert!(rpe.translation_m.max < 1e-9);
        if let Some(a) = ev.alignment {
            assert!((a.rotation - Matrix3::identity()).abs().max() < 1e-9);
            assert!(a.translation_m.norm() < 1e-9 && (a.scale - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn se3_alignment_removes_a_rigid_offset_of_the_estimate() {
    let times: Vec<f64> = (0..100).map(|k| k as f64 * 0.1).collect();
    let truth = curve(100);
    let (r, t) = known_transform();
    let iso = Pose::from_parts(t.into(), UnitQuaternion::from_matrix(&r));
    let est: Vec<Pose> = truth.iter().map(|p| iso * p).collect();
    let (gt, est) = (traj(&times, truth), traj(&times, est));
    let none = evaluate_trajectories(&gt, &est, &TrajEvalConfig::default()).unwrap();
    assert!(none.ape_translation_m.rmse > 1.0);
    // RPE is invariant under a rigid transform of the whole estimate.
    assert!(none.rpe.as_ref().unwrap().translation_m.max < 1e-9);
    let cfg = TrajEvalConfig {
        align: AlignMode::Se3,
        ..TrajEvalConfig::default()
    };
    let se3 = evaluate_trajectories(&gt, &est, &cfg).unwrap();
    assert!(se3.ape_translation_m.max < 1e-9);
}

#[test]
fn association_is_nearest_within_max_diff_from_the_sparser_side() {
    // Reference at 100 Hz, estimate at irregular times.
    let rt: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
    let gt = traj(&rt, rt.iter().map(|&t| at(t, 0.0, 0.0)).collect());
    let et = [0.0031, 0.0049, 0.2, 0.5051, 0.90, 5.0];
    let est = traj(&et, et.iter().map(|&t| at(t, 1.0, 0.0)).collect());
    let a = associate(&gt, &est, 0.01, 0.0).unwrap();
    // 0.0031 -> 0.00, 0.0049 -> 0.00 (shared, as in evo), 0.2 -> 0.20,
    // 0.5051 -> 0.51, 0.9 -> 0.90; 5.0 has nothing within 0.01 s.
    assert_eq!(a.pairs, vec![(0, 0), (0, 1), (20, 2), (51, 3), (90, 4)]);
    assert!((a.max_abs_dt_s - 0.0049).abs() < 1e-12);
    // A tighter max diff drops the far ones.
    let b = associate(&gt, &est, 0.004, 0.0).unwrap();
    assert_eq!(b.pairs, vec![(0, 0), (20, 2), (90, 4)]);
    // The offset moves the estimate's clock.
    let c = associate(&gt, &est, 0.001, 0.1).unwrap();
    assert_eq!(c.pairs, vec![(30, 2)]);
    // When the reference is the sparser, it is the one walked.
    let d = associate(&est, &gt, 0.004, 0.0).unwrap();
    assert_eq!(d.pairs, vec![(0, 0), (2, 20), (4, 90)]);
    // Exactly halfway: numpy's argmin takes the first.
    let e = traj(&[0.015], vec![at(0.0, 0.0, 0.0)]);
    let f = associate(&gt, &e, 0.01, 0.0).unwrap();
    let tie = (rt[1] - 0.015f64).abs() <= (rt[2] - 0.015f64).abs();
    assert_eq!(f.pairs, vec![(if tie { 1 } else { 2 }, 0)]);
}

#[test]
fn no_timestamps_within_max_diff_is_a_clear_error() {
    let gt = traj(&[0.0, 1.0, 2.0], vec![at(0.0, 0.0, 0.0); 3]);
    let est = traj(&[10.0, 11.0], vec![at(0.0, 0.0, 0.0); 2]);
    let e = associate(&gt, &est, 0.01, 0.0).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("no timestamps within max-diff"), "{msg}");
    assert!(
        msg.contains("0.01 s") && msg.contains("--max-diff-s"),
        "{msg}"
    );
    assert!(associate(&gt, &est, -1.0, 0.0).is_err());
    assert!(associate(&gt, &est, f64::NAN, 0.0).is_err());
}

#[test]
fn path_pairs_follow_evo() {
    // Poses every 0.25 m along x (exact in binary); 3.25 m of path.
    let poses: Vec<Pose> = (0..14).map(|k| at(k as f64 * 0.25, 0.0, 0.0)).collect();
    let p = rpe_pairs(&poses, RpeDelta::Metres(1.0), RpePairs::Consecutive, 0.1).unwrap();
    assert_eq!(p, vec![(0, 4), (4, 8), (8, 12)]);
    // A pair ends where the path first reaches the delta.
    let p = rpe_pairs(&poses, RpeDelta::Metres(1.1), RpePairs::Consecutive, 0.1).unwrap();
    assert_eq!(p, vec![(0, 5), (5, 10)]);
    let p = rpe_pairs(&poses, RpeDelta::Metres(3.25), RpePairs::Consecutive, 0.1).unwrap();
    assert_eq!(p, vec![(0, 13)]);
    let f = rpe_pairs(&poses, RpeDelta::Frames(5), RpePairs::Consecutive, 0.1).unwrap();
    assert_eq!(f, vec![(0, 5), (5, 10)]);
    let fa = rpe_pairs(&poses, RpeDelta::Frames(12), RpePairs::All, 0.1).unwrap();
    assert_eq!(fa, vec![(0, 12), (1, 13)]);
    let pa = rpe_pairs(&poses, RpeDelta::Metres(3.0), RpePairs::All, 0.1).unwrap();
    // Within the 10 % tolerance: 2.75 m from pose 2 to the last pose.
    assert_eq!(pa, vec![(0, 12), (1, 13), (2, 13)]);
    // A delta longer than the path gives no pair.
    let e = rpe_pairs(&poses, RpeDelta::Metres(3.5), RpePairs::Consecutive, 0.1).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("3.2500 m long") && msg.contains("3.5 m"),
        "{msg}"
    );
    let e = rpe_pairs(&poses, RpeDelta::Metres(10.0), RpePairs::All, 0.1).unwrap_err();
    assert!(matches!(e, TrajEvalError::NoRpePairs { .. }));
    let e = rpe_pairs(&poses, RpeDelta::Frames(14), RpePairs::Consecutive, 0.1).unwrap_err();
    assert!(e.to_string().contains("needs 15"), "{e}");
}

#[test]
fn rpe_of_a_stretched_line_is_the_stretch() {
    // Identity orientations, the estimate 10 % too long along x.
    let times: Vec<f64> = (0..41).map(|k| k as f64).collect();
    let gt = traj(
        &times,
        (0..41).map(|k| at(k as f64 * 0.25, 0.0, 0.0)).collect(),
    );
    let est = traj(
        &times,
        (0..41).map(|k| at(k as f64 * 0.275, 0.0, 0.0)).collect(),
    );
    let cfg = TrajEvalConfig {
        rpe: Some(RpeConfig {
            delta: RpeDelta::Frames(4),
            ..RpeConfig::default()
        }),
        ..TrajEvalConfig::default()
    };
    let ev = evaluate_trajectories(&gt, &est, &cfg).unwrap();
    let r = ev.rpe.unwrap();
    assert_eq!(r.translation_m.n, 10);
    assert!((r.translation_m.mean - 0.1).abs() < 1e-12);
    assert!(r.translation_m.std < 1e-12);
    // Collinear positions leave the rotation undetermined.
    let cfg = TrajEvalConfig {
        align: AlignMode::Sim3,
        ..cfg
    };
    assert!(matches!(
        evaluate_trajectories(&gt, &est, &cfg),
        Err(TrajEvalError::Degenerate { .. })
    ));
}

#[test]
fn sim3_alignment_removes_a_scale_error_and_se3_does_not() {
    // The estimate is the truth with all positions 10 % larger: the
    // RPE of a pair is 0.1 times its chord.
    let times: Vec<f64> = (0..80).map(|k| k as f64 * 0.1).collect();
    let truth = curve(80);
    let est: Vec<Pose> = truth
        .iter()
        .map(|p| Pose::from_parts((1.1 * p.translation.vector).into(), p.rotation))
        .collect();
    let chords: Vec<f64> = truth
        .windows(2)
        .map(|w| 0.1 * (w[1].translation.vector - w[0].translation.vector).norm())
        .collect();
    let (gt, est) = (traj(&times, truth), traj(&times, est));
    let ev = evaluate_trajectories(&gt, &est, &TrajEvalConfig::default()).unwrap();
    let r = ev.rpe.unwrap();
    assert_eq!(r.errors_m.len(), 79);
    for (e, c) in r.errors_m.iter().zip(&chords) {
        assert!((e - c).abs() < 1e-12, "{e} vs {c}");
    }
    let sim3 = TrajEvalConfig {
        align: AlignMode::Sim3,
        ..TrajEvalConfig::default()
    };
    let ev = evaluate_trajectories(&gt, &est, &sim3).unwrap();
    assert!(ev.ape_translation_m.max < 1e-9);
    assert!(ev.rpe.unwrap().translation_m.max < 1e-9);
    assert!((ev.alignment.unwrap().scale - 1.0 / 1.1).abs() < 1e-9);
    let se3 = TrajEvalConfig {
        align: AlignMode::Se3,
        ..TrajEvalConfig::default()
    };
    let ev = evaluate_trajectories(&gt, &est, &se3).unwrap();
    assert!(ev.ape_translation_m.rmse > 1e-3);
    assert!(ev.rpe.unwrap().translation_m.mean > 1e-3);
}

#[test]
fn statistics_are_numpy_style() {
    let s = PoseErrorStats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    assert_eq!(s.n, 4);
    assert!((s.mean - 2.5).abs() < 1e-15);
    assert!((s.median - 2.5).abs() < 1e-15);
    assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
    assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
    assert_eq!((s.min, s.max, s.sse), (1.0, 4.0, 30.0));
    assert!(PoseErrorStats::of(&[]).is_none());
}

#[test]
fn delta_parses_metres_and_frames() {
    assert_eq!("1m".parse::<RpeDelta>(), Ok(RpeDelta::Metres(1.0)));
    assert_eq!("0.5 m".parse::<RpeDelta>(), Ok(RpeDelta::Metres(0.5)));
    assert_eq!("10f".parse::<RpeDelta>(), Ok(RpeDelta::Frames(10)));
    for bad in ["1", "m", "-1m", "0m", "0f", "1.5f", "1 s", "nanm"] {
        let e = bad.parse::<RpeDelta>().unwrap_err();
        assert!(!e.is_empty(), "{bad}");
    }
}

#[test]
fn table_and_json_show_the_figures() {
    let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
    let gt = traj(&times, curve(50));
    let est = traj(
        &times,
        curve(50)
            .iter()
            .map(|p| Pose::translation(0.01, 0.0, 0.0) * p)
            .collect(),
    );
    let cfg = TrajEvalConfig {
        align: AlignMode::Sim3,
        ..TrajEvalConfig::default()
    };
    let ev = evaluate_trajectories(&gt, &est, &cfg).unwrap();
    let t = ev.table();
    assert!(t.contains("APE") && t.contains("RPE (delta 1 frame") && t.contains("Sim(3)"));
    assert!(
        t.contains("rmse") && t.contains("median") && t.contains("Sim(3) Umeyama"),
        "{t}"
    );
    let j: serde_json::Value = serde_json::to_value(&ev).unwrap();
    assert_eq!(j["alignment"]["mode"], "sim3");
    assert_eq!(j["rpe"]["delta"]["unit"], "frames");
    assert_eq!(j["ape_translation_m"]["n"], 50);
    assert!(j["alignment"]["rotation"][2][2].as_f64().unwrap() > 0.99);
}
