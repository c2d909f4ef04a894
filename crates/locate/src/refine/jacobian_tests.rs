//! The refine model's derivatives against central finite differences, per
//! block (lever arm, clock, channel offsets, knots, tag position, tag
//! constant), per read and for the whole cost with its priors: a wrong
//! Jacobian makes Levenberg-Marquardt's predicted decrease disagree with
//! the actual one, which stalls its tail.
#![allow(clippy::unwrap_used)]

use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3, Vector4};
use tagtwin_core::Trajectory;

use super::problem::{Obs, Priors, Problem, Smooth, State, linearize, smooth_trajectory, wrap};

/// A rotating, curving 8 s walk sampled every 0.1 s, two ports, two
/// carriers each, three tags, reads in the middle of the trajectory's
/// segments and away from the knots (every function of the model is
/// smooth there, so the differences are exact to rounding).
fn problem_and_state(trajectory: &Trajectory) -> (Problem<'_>, State) {
    let antennas = [
        Isometry3::from_parts(
            Translation3::new(0.10, 0.05, 0.20),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        ),
        Isometry3::from_parts(
            Translation3::new(-0.08, 0.12, 0.15),
            UnitQuaternion::from_euler_angles(-0.2, 0.1, 1.2),
        ),
    ];
    let mut obs = Vec::new();
    for i in 0..60 {
        let t = 0.55 + 0.1 * i as f64;
        let port = i % 2;
        obs.push(Obs::new(
            i % 3,
            2 * port + (i / 2) % 2,
            port,
            t,
            (0.37 * i as f64).rem_euclid(std::f64::consts::TAU),
            antennas[port],
        ));
    }
    let mut by_tag = vec![Vec::new(); 3];
    for (i, o) in obs.iter().enumerate() {
        by_tag[o.tag].push(i);
    }
    let n_knots = 14;
    let mut p = Problem {
        obs,
        by_tag,
        trajectory,
        smooth: Smooth::new(&smooth_trajectory(trajectory, 0.3)),
        time_offset_s: 0.0,
        sign: -1.0,
        k: vec![38.0, 38.4, 37.6, 38.9],
        n_ports: 2,
        knot_t0: 0.3,
        knot_dt: 0.5,
        n_knots,
        sigma2: 0.2,
        tag_scale: Vec::new(),
    };
    p.place_reads();
    let s = State {
        lever: vec![
            Vector3::new(0.01, -0.02, 0.005),
            Vector3::new(-0.01, 0.0, 0.02),
        ],
        clock_s: 0.0021,
        offsets: vec![0.3, -1.0, 2.0, 0.1],
        knots: (0..n_knots)
            .map(|k| {
                let k = k as f64;
                Vector3::new(0.01 * (0.7 * k).sin(), 0.02 * (0.3 * k).cos(), 0.005 * k)
            })
            .collect(),
        tags: vec![
            Vector3::new(1.0, 1.5, 0.8),
            Vector3::new(2.5, 1.2, 1.4),
            Vector3::new(3.0, -1.0, 0.3),
        ],
        consts: vec![0.5, -2.0, 1.0],
    };
    (p, s)
}

fn walk() -> Trajectory {
    let times: Vec<f64> = (0..=80).map(|i| 0.1 * i as f64).collect();
    let poses = times
        .iter()
        .map(|&t| {
            Isometry3::from_parts(
                Translation3::new(0.5 * t, 0.3 * (0.7 * t).sin(), 1.0 + 0.1 * t.cos()),
                UnitQuaternion::from_euler_angles(
                    0.1 * (0.9 * t).sin(),
                    0.2 * (0.4 * t).cos(),
                    0.3 * (0.5 * t).sin(),
                ),
            )
        })
        .collect();
    Trajectory::new(times, poses).unwrap()
}

/// Unit step along global `i`, or along unknown `q` of tag `t`.
fn moved(
    p: &Problem<'_>,
    s: &State,
    global: Option<usize>,
    tag: Option<(usize, usize)>,
    h: f64,
) -> State {
    let mut dg = DVector::zeros(p.n_globals());
    let mut dt = vec![Vector4::zeros(); s.tags.len()];
    if let Some(i) = global {
        dg[i] = h;
    }
    if let Some((t, q)) = tag {
        dt[t][q] = h;
    }
    p.apply(s, &dg, &dt)
}

/// The block a global index belongs to, for the messages.
fn block_of(p: &Problem<'_>, i: usize) -> &'static str {
    if i < p.i_clock() {
        "lever"
    } else if i == p.i_clock() {
        "clock"
    } else if i < p.i_knot(0) {
        "offset"
    } else {
        "knot"
    }
}

#[test]
fn read_jacobian_matches_finite_differences_per_block() {
    let traj = walk();
    let (p, s) = problem_and_state(&traj);
    let ng = p.n_globals();
    let h = 1e-6;
    let mut checked = [0usize; 6];
    for o in &p.obs {
        let (r, jt, jg) = p.linearize_read(&s, o);
        assert!((r - p.residual(&s, o)).abs() < 1e-12);
        for i in 0..ng {
            let analytic: f64 = jg.iter().filter(|e| e.0 == i).map(|e| e.1).sum();
            let up = p.residual(&moved(&p, &s, Some(i), None, h), o);
            let dn = p.residual(&moved(&p, &s, Some(i), None, -h), o);
            let fd = wrap(up - dn) / (2.0 * h);
            // The clock's derivative is the antenna velocity by a central
            // difference over ±5 ms (slerp is not linear in time): 1e-4.
            let tol = if i == p.i_clock() { 1e-4 } else { 1e-6 } * fd.abs().max(1.0);
            assert!(
                (analytic - fd).abs() < tol,
                "{} unknown {i}, read at {} s: analytic {analytic}, finite difference {fd}",
                block_of(&p, i),
                o.time_s
            );
            if fd != 0.0 {
                let b = match block_of(&p, i) {
                    "lever" => 0,
                    "clock" => 1,
                    "offset" => 2,
                    _ => 3,
                };
                checked[b] += 1;
            }
        }
        for q in 0..4 {
            let up = p.residual(&moved(&p, &s, None, Some((o.tag, q)), h), o);
            let dn = p.residual(&moved(&p, &s, None, Some((o.tag, q)), -h), o);
            let fd = wrap(up - dn) / (2.0 * h);
            assert!(
                (jt[q] - fd).abs() < 1e-6 * fd.abs().max(1.0),
                "tag unknown {q}, read at {} s: analytic {}, finite difference {fd}",
                o.time_s,
                jt[q]
            );
            checked[4 + usize::from(q == 3)] += 1;
        }
    }
    // Every block was exercised by nonzero derivatives.
    assert!(checked.iter().all(|&c| c > 0), "{checked:?}");
}

#[test]
fn cost_gradient_with_priors_matches_finite_differences() {
    let traj = walk();
    let (p, s) = problem_and_state(&traj);
    let ng = p.n_globals();
    let mut pin = DVector::zeros(ng);
    pin[0] = 0.6;
    pin[1] = 0.8;
    let pri = Priors {
        diag: (0..ng).map(|i| 10.0 + i as f64).collect(),
        mean: (0..ng).map(|i| 0.001 * i as f64).collect(),
        random_walk: 500.0,
        pins: vec![(1e3, pin, 0.004)],
        tag_weight: 2.0,
        tag_mean: s
            .tags
            .iter()
            .map(|x| x + Vector3::new(0.01, -0.02, 0.03))
            .collect(),
    };
    let lin = linearize(&p, &s, &pri);
    let (bg, bt) = lin.gradient();
    let h = 1e-6;
    for i in 0..ng {
        let fd = (p.cost(&moved(&p, &s, Some(i), None, h), &pri)
            - p.cost(&moved(&p, &s, Some(i), None, -h), &pri))
            / (2.0 * h);
        let tol = if i == p.i_clock() { 1e-4 } else { 1e-5 } * fd.abs().max(1.0);
        assert!(
            (-bg[i] - fd).abs() < tol,
            "{} unknown {i}: analytic {}, finite difference {fd}",
            block_of(&p, i),
            -bg[i]
        );
    }
    for (t, b) in bt.iter().enumerate() {
        for q in 0..4 {
            let fd = (p.cost(&moved(&p, &s, None, Some((t, q)), h), &pri)
                - p.cost(&moved(&p, &s, None, Some((t, q)), -h), &pri))
                / (2.0 * h);
            assert!(
                (-b[q] - fd).abs() < 1e-5 * fd.abs().max(1.0),
                "tag {t} unknown {q}: analytic {}, finite difference {fd}",
                -b[q]
            );
        }
    }
}
