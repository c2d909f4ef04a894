//! Accuracy on the simulated retail rack with the read model calibrated
//! from the simulated calibration recording (Turner et al.'s protocol):
//! the target is a mean 3D error of at most 0.35 m with binary
//! reads, and better with RSSI.
#![allow(clippy::unwrap_used)]

use tagtwin_core::AlignOptions;
use tagtwin_locate::bayes::{BayesMethod, PfConfig};
use tagtwin_locate::bayes_driver::{BayesOptions, localize_bayes, prepare};
use tagtwin_locate::empirical::{CalibrationOptions, calibrate};
use tagtwin_locate::rounds::{RoundSource, round_table};

#[test]
fn calibrated_particle_filter_meets_the_paper_on_the_simulated_rack() {
    // Turner et al.'s setup under the physics the read model can learn
    // (the configured link, first-order constant multipath): the paper's
    // figure is the estimator's; `tagtwin bench` measures the presets.
    let mut cal_sc = tagtwin_sim::preset("rack-calibration", 1).unwrap();
    cal_sc.config = cal_sc.config.with_modelled_physics_only();
    let cal = tagtwin_sim::simulate(&cal_sc, 1, &mut |_| {}).unwrap();
    let model = calibrate(
        &cal.reads,
        Some(&cal.trajectory_true),
        &cal.device,
        &cal.truth,
        &CalibrationOptions::default(),
    )
    .unwrap();
    let mut sc = tagtwin_sim::preset("retail-rack", 1).unwrap();
    sc.config = sc.config.with_modelled_physics_only();
    let ds = tagtwin_sim::simulate(&sc, 1, &mut |_| {}).unwrap();
    let table = round_table(
        &ds.reads,
        Some(&ds.trajectory_est),
        &ds.device,
        RoundSource::default(),
        &AlignOptions::default(),
    );
    let mean_error = |use_rssi: bool| {
        let mut o = BayesOptions::new(BayesMethod::Pf(PfConfig::default()));
        o.use_rssi = use_rssi;
        let prep = prepare(&model, &table, &o);
        let rows = localize_bayes(&ds.reads, &table, &prep, &o, &|| {});
        let errs: Vec<f64> = rows
            .iter()
            .zip(&ds.truth)
            .map(|(r, t)| (r.position.unwrap() - t.position).norm())
            .collect();
        assert_eq!(errs.len(), 40);
        errs.iter().sum::<f64>() / errs.len() as f64
    };
    let binary = mean_error(false);
    let rssi = mean_error(true);
    assert!(
        binary <= 0.35,
        "binary reads: mean 3D error {binary:.3} m > 0.35 m"
    );
    assert!(
        rssi < binary,
        "RSSI {rssi:.3} m is not better than binary {binary:.3} m"
    );
}
