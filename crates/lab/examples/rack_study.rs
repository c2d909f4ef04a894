//! Study the Bayesian filters on the simulated retail rack:
//! `cargo run --release -p tagtwin-lab --example rack_study -- [seed] [particles]`.
use std::time::Instant;

use tagtwin_core::{AlignOptions, TagId};
use tagtwin_locate::analytic::AnalyticModel;
use tagtwin_locate::bayes::{BayesMethod, GridConfig, PfConfig};
use tagtwin_locate::bayes_driver::{BayesOptions, localize_tag, prepare};
use tagtwin_locate::rounds::{RoundSource, round_table};
use tagtwin_locate::steps::{default_region, tag_steps};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let particles: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(512);
    let sc = tagtwin_sim::preset("retail-rack", seed).expect("preset");
    let ds = tagtwin_sim::simulate(&sc, seed, &mut |_| {}).expect("sim");
    let table = round_table(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        RoundSource::default(),
        &AlignOptions::default(),
    );
    println!(
        "rounds {} (seen {})",
        table.rounds.len(),
        table.rounds.iter().filter(|r| r.seen).count()
    );
    let model: Box<dyn tagtwin_locate::model::ReadModel> = if std::env::var_os("ANALYTIC").is_some()
    {
        Box::new(AnalyticModel::from_device(&ds.device))
    } else {
        let cal_sc = tagtwin_sim::preset("rack-calibration", seed).expect("preset");
        let cal = tagtwin_sim::simulate(&cal_sc, seed, &mut |_| {}).expect("sim");
        Box::new(
            tagtwin_locate::empirical::calibrate(
                &cal.reads,
                Some(&cal.trajectory_true),
                &cal.device,
                &cal.truth,
                &Default::default(),
            )
            .expect("calibrate"),
        )
    };
    let model = model.as_ref();
    let t = Instant::now();
    let mut opts0 = BayesOptions::new(BayesMethod::Pf(PfConfig {
        particles,
        ..PfConfig::default()
    }));
    let env0 = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    opts0.steps.merge_position_m = env0("MERGE_M", 0.2);
    opts0.steps.merge_angle_deg = env0("MERGE_DEG", 20.0);
    let prep = prepare(model, &table, &opts0);
    println!(
        "prepare {:.3} s, range {:.2} m",
        t.elapsed().as_secs_f64(),
        prep.range_m
    );
    for l in &prep.luts {
        println!("lut cells {} extent {:?}", l.len(), l.extent());
    }
    let r0 = default_region(&table, TagId(0), prep.range_m, 0.1, None).expect("region");
    let st = tag_steps(&prep.bins, &table, TagId(0), &r0, prep.range_m);
    println!(
        "tag 0: region size {:?}, steps {}, rounds {}, reads {}",
        r0.size().as_slice(),
        st.steps.len(),
        st.rounds,
        st.reads
    );
    for (name, method) in [
        (
            "pf",
            BayesMethod::Pf(PfConfig {
                particles,
                jitter_h: std::env::var("JITTER")
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.6),
                order: if std::env::var("TIMEORDER").is_ok() {
                    tagtwin_locate::bayes::StepOrder::Time
                } else {
                    tagtwin_locate::bayes::StepOrder::Interleaved
                },
                ..PfConfig::default()
            }),
        ),
        ("grid", BayesMethod::Grid(GridConfig::default())),
    ] {
        for rssi in [false, true] {
            let mut o = BayesOptions::new(method);
            let env = |k: &str, d: f64| {
                std::env::var(k)
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(d)
            };
            o.steps.merge_position_m = env("MERGE_M", 0.1);
            o.temper = env("TEMPER", 0.02);
            o.steps.merge_angle_deg = env("MERGE_DEG", 10.0);
            o.use_rssi = rssi;
            o.seed = seed;
            let t = Instant::now();
            let mut errs = vec![];
            let mut within = 0;
            for (i, truth) in ds.truth.iter().enumerate() {
                let e = localize_tag(&ds.reads.epcs[i], TagId(i as u32), &table, &prep, &o);
                if let (Some(p), Some(sg)) = (e.position, e.sigma) {
                    errs.push((p - truth.position).norm());
                    let m = (p - truth.position).component_div(&sg).norm();
                    if m <= 2.8 {
                        within += 1;
                    }
                }
            }
            let per = t.elapsed().as_secs_f64() / ds.truth.len() as f64;
            let steps: usize = (0..ds.truth.len())
                .map(|i| {
                    tagtwin_locate::bayes_driver::tag_evidence(TagId(i as u32), &table, &prep, &o)
                        .map_or(0, |e| e.0.steps.len())
                })
                .sum();
            println!("  mean steps per tag {}", steps / ds.truth.len());
            if let Ok((_, r)) =
                tagtwin_locate::bayes_driver::tag_evidence(TagId(5), &table, &prep, &o)
            {
                println!("  tag 5 region size {:?}", r.size().as_slice());
            }
            let mean = errs.iter().sum::<f64>() / errs.len() as f64;
            let max = errs.iter().copied().fold(0.0, f64::max);
            println!(
                "{name:<5} rssi={rssi:<5} mean {mean:.3} m max {max:.3} m  {:.2} ms/tag (1 thread), {within}/{} within the 95% ellipsoid",
                per * 1e3,
                errs.len()
            );
        }
    }
}
