//! Success rates of repeated trials with their confidence intervals.

use serde::Serialize;

/// `k` successes out of `n` trials with a Wilson score interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rate {
    /// Successes.
    pub successes: usize,
    /// Trials.
    pub trials: usize,
    /// `successes / trials` (0 when there are no trials).
    pub rate: f64,
    /// Lower end of the 95 % Wilson score interval.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// z of a two-sided 95 % normal interval.
pub const Z95: f64 = 1.959_963_984_540_054;

impl Rate {
    /// The rate and its 95 % Wilson score interval (Wilson 1927; better
    /// than the normal approximation near 0 and 1 and for small n).
    pub fn new(successes: usize, trials: usize) -> Self {
        let n = trials as f64;
        if trials == 0 {
            return Rate {
                successes,
                trials,
                rate: 0.0,
                lo: 0.0,
                hi: 1.0,
            };
        }
        let p = successes as f64 / n;
        let z2 = Z95 * Z95;
        let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
        let half = Z95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
        Rate {
            successes,
            trials,
            rate: p,
            lo: (centre - half).max(0.0),
            hi: (centre + half).min(1.0),
        }
    }

    /// "17/18 (94.4 %, 95 % CI 74.2-99.0 %)".
    pub fn describe(&self) -> String {
        format!(
            "{}/{} ({:.1} %, 95 % CI {:.1}-{:.1} %)",
            self.successes,
            self.trials,
            100.0 * self.rate,
            100.0 * self.lo,
            100.0 * self.hi
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_hand_computed_values() {
        // 17 of 18: centre (0.9444 + 0.1067) / 1.2134 = 0.8663, half 0.1241.
        let r = Rate::new(17, 18);
        assert!((r.lo - 0.7424).abs() < 5e-4, "{r:?}");
        assert!((r.hi - 0.9901).abs() < 5e-4, "{r:?}");
        // 0 of 10 and 10 of 10 stay inside [0, 1] and are not degenerate.
        let z = Rate::new(0, 10);
        assert_eq!(z.lo, 0.0);
        assert!((z.hi - 0.2775).abs() < 5e-4, "{z:?}");
        let a = Rate::new(10, 10);
        assert!(
            (a.lo - 0.7225).abs() < 5e-4 && (a.hi - 1.0).abs() < 1e-12,
            "{a:?}"
        );
        assert_eq!(Rate::new(0, 0).hi, 1.0);
        assert_eq!(r.describe(), "17/18 (94.4 %, 95 % CI 74.2-99.0 %)");
    }
}
