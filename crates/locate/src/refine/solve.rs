//! Levenberg-Marquardt on [`Problem`]: Marquardt damping `D = diag(H)`
//! over every unknown, the gain ratio `ρ = (actual decrease) / (predicted
//! decrease)` driving the damping (Nielsen's update: on an accepted step
//! `λ ← λ · max(1/3, 1 − (2ρ − 1)³)`, on a rejected one `λ ← λ ν`,
//! `ν ← 2ν`), one linearization per accepted state (a rejected step only
//! damps and eliminates again), and a relative-cost stopping rule.

use nalgebra::{DVector, Vector4};

use super::problem::{Priors, Problem, State, linearize};
use super::{RefineConfig, Round, Stop};

/// Damping of the first trial step.
const LAMBDA0: f64 = 1e-3;
/// A gain ratio above which the step is lengthened ([`extend`]).
const EXTEND_RHO: f64 = 1.25;
/// Most doublings of one step.
const EXTEND_MAX: usize = 5;

/// Damping above which no step lowering the cost is to be found.
const LAMBDA_MAX: f64 = 1e10;

/// Minimize the cost of `p` from `s`; the final state and how it went.
pub(crate) fn minimize(
    p: &Problem<'_>,
    mut s: State,
    pri: &Priors,
    cfg: &RefineConfig,
) -> (State, Round) {
    let cost0 = p.cost(&s, pri);
    let mut cost = cost0;
    let mut lambda = LAMBDA0;
    let mut nu = 2.0;
    let mut iterations = 0;
    let mut accepted = 0;
    let mut lin = linearize(p, &s, pri);
    let stop = loop {
        if iterations >= cfg.max_iterations {
            break Stop::MaxIterations;
        }
        iterations += 1;
        let red = lin.reduce(lambda);
        let trial = red.step().map(|(dg, dt)| {
            let predicted = red.predicted(&dg, &dt);
            let next = p.apply(&s, &dg, &dt);
            let c = p.cost(&next, pri);
            (next, c, predicted, (dg, dt))
        });
        match trial {
            Some((next, c, predicted, step)) if c.is_finite() && c < cost && predicted > 0.0 => {
                let rho = (cost - c) / predicted;
                let (next, c) = if rho > EXTEND_RHO {
                    extend(p, &s, pri, &step, next, c)
                } else {
                    (next, c)
                };
                let rel = (cost - c) / cost.abs().max(1e-300);
                s = next;
                cost = c;
                accepted += 1;
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                lambda = lambda.max(1e-12);
                nu = 2.0;
                if rel < cfg.relative_tolerance {
                    break Stop::RelativeCost;
                }
                lin = linearize(p, &s, pri);
            }
            ref t => {
                // The model itself promises less than the tolerance: the
                // rejection is rounding at the minimum, not a bad step.
                if t.as_ref()
                    .is_some_and(|x| x.2 < cfg.relative_tolerance * cost.abs())
                {
                    break Stop::RelativeCost;
                }
                lambda *= nu;
                nu *= 2.0;
                if lambda > LAMBDA_MAX {
                    break Stop::NoDecrease;
                }
            }
        }
    };
    let round = Round {
        tags: p.by_tag.len(),
        reads: p.obs.len(),
        iterations,
        accepted,
        stop,
        cost: [cost0, cost],
    };
    (s, round)
}

/// Lengthen an accepted step whose gain ratio says the model overstates
/// the curvature along it (`ρ > EXTEND_RHO`: a quadratic whose curvature
/// is `m` times overstated gives `ρ = 2 − 1/m`): double it from `s` while
/// the cost keeps falling, at most [`EXTEND_MAX`] times (cost evaluations
/// only, no linearization). Along a weakly determined direction, where
/// reads with `cos r < 0` take curvature away that Gauss-Newton's
/// `max(cos r, 0)` keeps, plain LM crept with `ρ ≈ 1.9` (retail-rack seed
/// 2: 50 steps, each about a tenth of the way).
fn extend(
    p: &Problem<'_>,
    s: &State,
    pri: &Priors,
    (dg, dt): &(DVector<f64>, Vec<Vector4<f64>>),
    mut best: State,
    mut best_cost: f64,
) -> (State, f64) {
    let mut alpha = 1.0;
    for _ in 0..EXTEND_MAX {
        alpha *= 2.0;
        let dt_a: Vec<_> = dt.iter().map(|d| d * alpha).collect();
        let next = p.apply(s, &(dg * alpha), &dt_a);
        let c = p.cost(&next, pri);
        if !(c.is_finite() && c < best_cost) {
            break;
        }
        best = next;
        best_cost = c;
    }
    (best, best_cost)
}
