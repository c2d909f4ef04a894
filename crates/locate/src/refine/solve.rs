//! Levenberg-Marquardt on [`Problem`]: Marquardt damping `D = diag(H)`
//! over every unknown, the gain ratio `ρ = (actual decrease) / (predicted
//! decrease)` driving the damping (Nielsen's update: on an accepted step
//! `λ ← λ · max(1/3, 1 − (2ρ − 1)³)`, on a rejected one `λ ← λ ν`,
//! `ν ← 2ν`), one linearization per accepted state (a rejected step only
//! damps and eliminates again), and a relative-cost stopping rule.

use super::problem::{Priors, Problem, State, linearize};
use super::{RefineConfig, Round, Stop};

/// Damping of the first trial step.
const LAMBDA0: f64 = 1e-3;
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
            (next, c, predicted)
        });
        match trial {
            Some((next, c, predicted)) if c.is_finite() && c < cost && predicted > 0.0 => {
                let rho = (cost - c) / predicted;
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
