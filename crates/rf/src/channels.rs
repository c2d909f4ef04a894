//! Frequency-hopping channel plans.

use serde::{Deserialize, Serialize};

/// The set of carriers a reader hops over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChannelPlan {
    /// FCC Part 15 (US): 50 channels, 902.75-927.25 MHz in 500 kHz steps.
    Fcc,
    /// ETSI EN 302 208 (EU): 4 high-power channels, 865.7-867.5 MHz.
    Etsi,
    /// A fixed list of carriers, Hz.
    Custom(Vec<f64>),
}

impl ChannelPlan {
    /// Carrier frequencies, Hz, ascending.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        match self {
            ChannelPlan::Fcc => (0..50).map(|i| 902.75e6 + 0.5e6 * i as f64).collect(),
            ChannelPlan::Etsi => vec![865.7e6, 866.3e6, 866.9e6, 867.5e6],
            ChannelPlan::Custom(f) => {
                let mut f = f.clone();
                f.sort_by(f64::total_cmp);
                f
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans() {
        let f = ChannelPlan::Fcc.frequencies_hz();
        assert_eq!(f.len(), 50);
        assert!((f[49] - 927.25e6).abs() < 1.0);
        assert_eq!(ChannelPlan::Etsi.frequencies_hz().len(), 4);
    }
}
