//! The analytic read model: the link budget of `tagtwin-rf` with a random
//! tag orientation and log-normal fading, for readers without a
//! calibration.
//!
//! A tag is read in a round when both links close:
//! `P_fwd + F >= S_chip` and `P_rx + 2F >= S_reader`, with the fade
//! `F ~ N(0, sigma_f^2)` dB shared by both directions. So
//! `p = eta * E_u[ Phi( min((P_fwd(u) - S_chip) / sigma_f, (P_rx(u) - S_reader) / (2 sigma_f)) ) ]`,
//! averaged over the tag's orientation: for a dipole pointing uniformly at
//! random, the cosine `u` of its angle to the line of sight is uniform, so
//! the average is a 1-D quadrature over `u` in `[0, 1]`. `eta` is the share
//! of powered tags actually singulated per round (Gen2 collisions and
//! decode errors). The reader's gain pattern and power come from
//! device.toml; the rest of the budget from [`LinkBudget`]. Multipath is
//! not modelled: it is what the fading term stands in for.

use nalgebra::Point3;
use tagtwin_core::{Device, wavelength_m};
use tagtwin_rf::LinkBudget;
use tagtwin_rf::link::fspl_db;

use crate::model::ReadModel;

/// The analytic link-budget read model.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalyticModel {
    /// Link budget (the tx power in it is replaced by each query's).
    pub link: LinkBudget,
    /// Carrier, Hz.
    pub frequency_hz: f64,
    /// Fading, dB, one sigma.
    pub fading_sigma_db: f64,
    /// Share of powered tags read per round.
    pub efficiency: f64,
    /// RSSI measurement noise, dB.
    pub rssi_noise_db: f64,
}

/// Gauss-Legendre nodes and weights on [0, 1] (8 points).
#[allow(clippy::excessive_precision)]
const GL_U: [f64; 8] = [
    0.019_855_071_751_231_8,
    0.101_666_761_293_186_6,
    0.237_233_795_041_835_5,
    0.408_282_678_752_175_1,
    0.591_717_321_247_824_9,
    0.762_766_204_958_164_5,
    0.898_333_238_706_813_4,
    0.980_144_928_248_768_2,
];
#[allow(clippy::excessive_precision)]
const GL_W: [f64; 8] = [
    0.050_614_268_145_188_1,
    0.111_190_517_226_687_2,
    0.156_853_322_938_943_6,
    0.181_341_891_689_180_9,
    0.181_341_891_689_180_9,
    0.156_853_322_938_943_6,
    0.111_190_517_226_687_2,
    0.050_614_268_145_188_1,
];

/// Standard normal CDF (Abramowitz & Stegun 7.1.26 erfc, |error| < 1.5e-7).
pub fn norm_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erfc = poly * (-z * z).exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

impl AnalyticModel {
    /// The model of `device`'s port-1 antenna (or the first), with the
    /// default link budget, 2 dB fading and full efficiency.
    pub fn from_device(device: &Device) -> Self {
        let mut link = LinkBudget {
            tx_power_dbm: device.reader.tx_power_dbm,
            ..LinkBudget::default()
        };
        if let Some(a) = device.antenna(1).or(device.antennas.first()) {
            link.reader_antenna.gain_dbi = a.gain_dbi;
            link.reader_antenna.beamwidth_deg = a.beamwidth_deg;
        }
        AnalyticModel {
            link,
            frequency_hz: device.reader.frequency_hz,
            fading_sigma_db: 2.0,
            efficiency: 1.0,
            rssi_noise_db: 1.0,
        }
    }

    /// `(p_read, rssi mean, rssi sd)` at `p_a`.
    fn eval(&self, p_a: &Point3<f64>, tx: f64) -> (f64, f64, f64) {
        let lb = LinkBudget {
            tx_power_dbm: tx,
            ..self.link
        };
        let d = p_a.coords.norm().max(0.02);
        let cos_t = p_a.z / d;
        let lambda = wavelength_m(self.frequency_hz);
        let g = lb.reader_antenna.gain_dbi(cos_t) - fspl_db(d, lambda);
        let s = self.fading_sigma_db.max(1e-3);
        let (mut p, mut m1, mut m2) = (0.0, 0.0, 0.0);
        for (u, w) in GL_U.iter().zip(GL_W) {
            let gain = g + lb.tag_antenna.gain_dbi(*u);
            let fwd = lb.forward_power_from_gain_dbm(gain);
            let rx = lb.received_power_from_gain_dbm(gain);
            let z = ((fwd - lb.chip_sensitivity_dbm) / s)
                .min((rx - lb.reader_sensitivity_dbm) / (2.0 * s));
            let pu = w * norm_cdf(z);
            p += pu;
            m1 += pu * rx;
            m2 += pu * rx * rx;
        }
        let (mu, sd) = if p > 1e-12 {
            let mu = m1 / p;
            let var =
                (m2 / p - mu * mu).max(0.0) + self.rssi_noise_db.powi(2) + (2.0 * s).powi(2) / 4.0;
            (mu, var.sqrt())
        } else {
            (lb.reader_sensitivity_dbm, 3.0)
        };
        ((p * self.efficiency).clamp(0.0, 1.0), mu, sd)
    }
}

impl ReadModel for AnalyticModel {
    fn p_read(&self, p_a: &Point3<f64>, tx_power_dbm: f64) -> f64 {
        self.eval(p_a, tx_power_dbm).0
    }

    fn rssi(&self, p_a: &Point3<f64>, tx_power_dbm: f64) -> Option<(f64, f64)> {
        let (_, mu, sd) = self.eval(p_a, tx_power_dbm);
        Some((mu, sd))
    }

    fn max_range_m(&self, tx_power_dbm: f64) -> f64 {
        // p falls monotonically with distance on boresight, the best direction.
        let (mut lo, mut hi) = (0.05, 200.0);
        if self.eval(&Point3::new(0.0, 0.0, hi), tx_power_dbm).0 >= 1e-3 {
            return hi;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.eval(&Point3::new(0.0, 0.0, mid), tx_power_dbm).0 >= 1e-3 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }

    fn describe(&self) -> String {
        format!(
            "analytic link budget (reader {:.1} dBi / {:.0} deg, chip {:.1} dBm, fading {:.1} dB)",
            self.link.reader_antenna.gain_dbi,
            self.link.reader_antenna.beamwidth_deg,
            self.link.chip_sensitivity_dbm,
            self.fading_sigma_db
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdf_and_range() {
        assert!((norm_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((norm_cdf(1.0) - 0.841_344_746).abs() < 1e-6);
        assert!((norm_cdf(-2.0) - 0.022_750_132).abs() < 1e-6);
        let mut d = Device::default();
        d.antennas.push(tagtwin_core::Antenna::default());
        d.reader.tx_power_dbm = 12.0;
        let m = AnalyticModel::from_device(&d);
        let r = m.max_range_m(12.0);
        assert!(r > 1.0 && r < 10.0, "range {r}");
        assert!(m.p_read(&Point3::new(0.0, 0.0, 0.3), 12.0) > 0.9);
        assert!(m.p_read(&Point3::new(0.0, 0.0, r * 1.01), 12.0) < 1e-3);
        // Behind is weaker than in front.
        assert!(
            m.p_read(&Point3::new(0.0, 0.0, -1.0), 12.0)
                < m.p_read(&Point3::new(0.0, 0.0, 1.0), 12.0)
        );
        // More power, more range.
        assert!(m.max_range_m(20.0) > r);
    }
}
