//! model.json (`tagtwin calibrate`'s output, `localize --model`'s input)
//! in the property suite of issue 19 (the other readers are in
//! `crates/io/tests/prop_readers.rs`): fed arbitrary bytes and structured
//! mutations of a valid model (a number replaced by `nan`, `1e308`, `-1`,
//! `0`, a huge count; the file cut; bytes inserted), `from_json` either
//! refuses it with an error that names the file (and, for a syntax error,
//! a line and column inside the input), or returns a model whose every
//! number is finite and in range. Never a panic.
//! About a second in debug; `PROPTEST_CASES=N` runs N cases per strategy.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use tagtwin_locate::empirical::{EmpiricalModel, FORMAT_VERSION, PowerLevelModel};

const NAME: &str = "model.json";

/// A valid two-level model of 2 x 2 x 1 cells.
fn valid() -> String {
    let level = |tx: f64| PowerLevelModel {
        tx_power_dbm: tx,
        origin: [-0.2, -0.2, 0.0],
        dims: [2, 2, 1],
        p: vec![0.5, 0.25, 0.0, 1.0],
        n: vec![4, 4, 0, 2],
        k: vec![2, 1, 0, 2],
        rssi_mean: vec![-61.5, -70.0, f32::NAN, -55.0],
        logistic: [2.0, -1.5, 0.8, 0.3, -0.1],
        rssi_fit: Some([-40.0, -20.0, 3.0, 1.0]),
        rssi_sd: 2.5,
        trials: 10,
        reads: 5,
    };
    EmpiricalModel {
        version: FORMAT_VERSION,
        cell_m: 0.2,
        source: "prop".into(),
        levels: vec![level(27.0), level(30.0)],
    }
    .to_json_string()
}

/// The property: a clean error, or a model in range.
fn check(input: &[u8]) -> Result<(), TestCaseError> {
    match EmpiricalModel::from_json(input, NAME) {
        Err(e) => {
            prop_assert!(e.starts_with("model.json"), "{e}");
            if e.contains("not a valid model file") {
                // model.json:LINE:COL: with the line inside the input.
                let mut it = e.split(':').skip(1);
                let line: usize = it.next().unwrap().parse().unwrap();
                let col: usize = it.next().unwrap().parse().unwrap();
                let lines = input.split(|b| *b == b'\n').count();
                prop_assert!(
                    line >= 1 && line <= lines.max(1) && col <= input.len() + 1,
                    "{e}"
                );
            }
        }
        Ok(m) => {
            prop_assert!(
                m.cell_m.is_finite() && m.cell_m > 0.0 && m.cell_m <= 10.0,
                "cell_m {}",
                m.cell_m
            );
            for l in &m.levels {
                prop_assert!(
                    (-40.0..=50.0).contains(&l.tx_power_dbm),
                    "tx {}",
                    l.tx_power_dbm
                );
                prop_assert!(
                    l.origin.iter().all(|v| v.is_finite() && v.abs() <= 1e4),
                    "{:?}",
                    l.origin
                );
                prop_assert!(l.p.iter().all(|v| (0.0..=1.0).contains(v)));
                prop_assert!(
                    l.rssi_mean
                        .iter()
                        .all(|v| v.is_nan() || (-200.0..=50.0).contains(v)),
                    "{:?}",
                    l.rssi_mean
                );
                prop_assert!(
                    l.logistic.iter().all(|v| v.is_finite() && v.abs() <= 1e4),
                    "{:?}",
                    l.logistic
                );
                prop_assert!(
                    l.rssi_fit
                        .is_none_or(|c| c.iter().all(|v| v.is_finite() && v.abs() <= 1e4))
                );
                prop_assert!(l.rssi_sd.is_finite() && (0.0..=100.0).contains(&l.rssi_sd));
                // What the estimators compute from it is finite.
                let q = [0.3, 0.1, 0.05];
                prop_assert!(l.p_at(m.cell_m, &q).is_finite());
                prop_assert!(l.rssi_at(m.cell_m, &q).is_none_or(f64::is_finite));
            }
        }
    }
    Ok(())
}

const POISON: [&str; 14] = [
    "NaN",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-1",
    "-0.5",
    "2",
    "4294967296",
    "1e10",
    "null",
    "\"x\"",
    "[]",
    "99999999999",
];

/// Replace the `k`-th number of `text` (modulo their count) by `poison`.
fn poison_number(text: &str, k: usize, poison: &str) -> String {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c == b'-' || c.is_ascii_digit() {
            let s = i;
            i += 1;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || b".eE+-".contains(&bytes[i])) {
                i += 1;
            }
            spans.push((s, i));
        } else {
            i += 1;
        }
    }
    let (s, e) = spans[k % spans.len()];
    format!("{}{poison}{}", &text[..s], &text[e..])
}

#[test]
fn the_valid_model_reads_and_every_poisoned_number_is_refused_or_in_range() {
    let v = valid();
    check(v.as_bytes()).unwrap();
    assert!(EmpiricalModel::from_json(v.as_bytes(), NAME).is_ok());
    let numbers = (0..10_000).take_while(|k| *k < v.len()).count();
    for k in 0..numbers.min(200) {
        for p in POISON {
            check(poison_number(&v, k, p).as_bytes()).unwrap();
        }
    }
    // With a byte-order mark, and empty.
    check(format!("\u{feff}{v}").as_bytes()).unwrap();
    assert!(
        EmpiricalModel::from_json(b"  \n", NAME)
            .unwrap_err()
            .contains("the file is empty")
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_models(k in any::<usize>(), p in 0..POISON.len(), cut in any::<usize>(), ins in prop::collection::vec(any::<u8>(), 0..4), at in any::<usize>()) {
        let v = poison_number(&valid(), k, POISON[p]);
        let mut b = v.into_bytes();
        let at = at % (b.len() + 1);
        b.splice(at..at, ins);
        if cut % 4 == 0 {
            b.truncate(cut % (b.len() + 1));
        }
        check(&b)?;
    }

    #[test]
    fn arbitrary_bytes(b in prop::collection::vec(any::<u8>(), 0..300)) {
        check(&b)?;
    }
}
