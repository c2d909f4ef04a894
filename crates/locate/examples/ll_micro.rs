//! Time the step log-likelihood in isolation.
use std::time::Instant;
use tagtwin_core::AlignOptions;
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::bayes::step_ll;
use tagtwin_locate::rounds::{RoundSource, round_table};
use tagtwin_locate::turner::{BayesOptions, prepare, tag_evidence};

fn main() {
    let sc = tagtwin_sim::preset("retail-rack", 1).expect("preset");
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).expect("sim");
    let table = round_table(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        RoundSource::default(),
        &AlignOptions::default(),
    );
    let model = AnalyticModel::from_device(&ds.device);
    let o = BayesOptions::new(tagtwin_locate::bayes::BayesMethod::Grid(Default::default()));
    let prep = prepare(&model, &table, &o);
    let (ts, region) = tag_evidence(tagtwin_core::TagId(5), &table, &prep, &o).expect("ev");
    let n = 512;
    let pts: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let f = i as f64 / n as f64;
            let s = region.size();
            [
                (region.min.x + f * s.x) as f32,
                (region.min.y + (f * 7.0).fract() * s.y) as f32,
                (region.min.z + (f * 13.0).fract() * s.z) as f32,
            ]
        })
        .collect();
    let t = Instant::now();
    let mut acc = 0f32;
    for s in &ts.steps {
        for p in &pts {
            acc += step_ll(s, &prep.luts, *p, false);
        }
    }
    let e = t.elapsed().as_secs_f64();
    println!(
        "{} evals in {:.3} ms: {:.2} ns/eval ({acc})",
        ts.steps.len() * n,
        e * 1e3,
        e * 1e9 / (ts.steps.len() * n) as f64
    );
}
