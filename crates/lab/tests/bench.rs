//! The bench end to end on a small case: rows per (scenario, method), one
//! score per seed, deterministic, oracle rows named and flagged.

use tagtwin_lab::bench::{BenchConfig, BenchMethod, Knobs, run};

#[test]
fn bench_scores_every_seed_and_is_deterministic() {
    let cfg = BenchConfig {
        scenarios: vec!["shelf-markers".into()],
        methods: vec![
            BenchMethod::parse("centroid").unwrap(),
            BenchMethod::parse("centroid@true-poses").unwrap(),
        ],
        seeds: vec![1, 2],
        knobs: Knobs::default(),
    };
    let mut calls = 0;
    let a = run(&cfg, &mut |done, total, _| {
        calls += 1;
        assert!(done <= total && total == 4);
    })
    .unwrap();
    assert_eq!(calls, 4);
    assert_eq!(a.rows.len(), 2);
    let plain = &a.rows[0];
    assert!(!plain.oracle && plain.name == "centroid");
    assert_eq!(plain.runs.len(), 2);
    for r in &plain.runs {
        assert_eq!(r.tags, 36);
        // The RSSI centroid on the shelf lands within a metre on average
        // (0.50 m measured over seeds 1-2), never at the millimetre.
        assert!(r.mean_3d_m > 0.1 && r.mean_3d_m < 1.0, "{}", r.mean_3d_m);
        assert!((0.0..=1.0).contains(&r.inside_95));
        assert!(r.max_3d_m >= r.p90_3d_m && r.p90_3d_m >= r.median_3d_m);
    }
    let m = plain.mean_3d_m;
    let want = (plain.runs[0].mean_3d_m + plain.runs[1].mean_3d_m) / 2.0;
    assert!((m.mean - want).abs() < 1e-12 && m.sd >= 0.0);
    let oracle = &a.rows[1];
    assert!(oracle.oracle && oracle.name == "centroid@true-poses (oracle)");
    // The same seeds give the same errors.
    let b = run(&cfg, &mut |_, _, _| {}).unwrap();
    for (x, y) in a.rows.iter().zip(&b.rows) {
        let ex: Vec<f64> = x.runs.iter().map(|r| r.mean_3d_m).collect();
        let ey: Vec<f64> = y.runs.iter().map(|r| r.mean_3d_m).collect();
        assert_eq!(ex, ey);
    }
    // The pooled evaluation has every row's tags under its own label.
    let pooled = a.pooled();
    assert_eq!(pooled.methods().len(), 2);
    assert_eq!(pooled.tags.len(), plain.errors.len() + oracle.errors.len());
}

#[test]
fn unknown_scenarios_and_methods_are_refused() {
    let cfg = BenchConfig {
        scenarios: vec!["no-such-scene".into()],
        methods: vec![BenchMethod::parse("centroid").unwrap()],
        seeds: vec![1],
        knobs: Knobs::default(),
    };
    let e = run(&cfg, &mut |_, _, _| {}).unwrap_err().to_string();
    assert!(
        e.contains("unknown scenario 'no-such-scene'") && e.contains("retail-rack"),
        "{e}"
    );
    let e = BenchMethod::parse("sar+rssi").unwrap_err().to_string();
    assert!(e.contains("unknown method 'sar+rssi'"), "{e}");
}
