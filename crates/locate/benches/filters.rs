//! Turner et al. Table I on the simulated retail rack: time per tag of the
//! particle filter and of the grid filter, one thread, with the read model
//! calibrated from the simulated `rack-calibration` recording.
//! `cargo bench -p tagtwin-locate --bench filters`.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use tagtwin_core::{AlignOptions, TagId};
use tagtwin_locate::bayes::{BayesMethod, GridConfig, PfConfig};
use tagtwin_locate::bayes_driver::{BayesOptions, localize_tag, prepare};
use tagtwin_locate::empirical::{CalibrationOptions, calibrate};
use tagtwin_locate::rounds::{RoundSource, round_table};

fn filters(c: &mut Criterion) {
    let cal_sc = tagtwin_sim::preset("rack-calibration", 1).unwrap();
    let cal = tagtwin_sim::simulate(&cal_sc, 1, &mut |_| {}).unwrap();
    let model = calibrate(
        &cal.reads,
        Some(&cal.trajectory_true),
        &cal.device,
        &cal.truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    let sc = tagtwin_sim::preset("retail-rack", 1).unwrap();
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap();
    let table = round_table(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        RoundSource::default(),
        &AlignOptions::default(),
    );
    let mut g = c.benchmark_group("retail_rack_per_tag");
    g.sample_size(10);
    for (name, method) in [
        ("pf", BayesMethod::Pf(PfConfig::default())),
        ("grid", BayesMethod::Grid(GridConfig::default())),
    ] {
        let opts = BayesOptions::new(method);
        let prep = prepare(&model, &table, &opts);
        g.bench_function(name, |b| {
            let mut i = 0u32;
            b.iter(|| {
                let t = TagId(i % 40);
                i += 1;
                localize_tag(&ds.reads.epcs[t.0 as usize], t, &table, &prep, &opts)
            });
        });
    }
    g.finish();
}

criterion_group!(benches, filters);
criterion_main!(benches);
