//! The RSSI-ranging weighted-centroid baseline.
//!
//! Each read gives a range by inverting the free-space backscatter link
//! budget (`tagtwin_rf::link`) at boresight gain, `d = lambda / (4 pi) ·
//! 10^(-(P_rx - P_tx + 2 L_c + 2 L_pol + L_bs - 2 G_r - 2 G_t) / 40)`, and votes for the
//! point at that range along the antenna's boresight. Votes are weighted
//! by received power in milliwatts, so close, strong reads dominate. The
//! sigma per axis is the weighted spread of the votes (or the beam term
//! below, the larger) and, in quadrature, the range bias a wrong link budget gives every vote alike: a budget off
//! by `e` dB scales every range by `10^(e/40)`, so a budget known to
//! [`RssiCentroid::link_sigma_db`] puts `d̄ · ln 10 / 40 · σ_dB` along the
//! mean boresight (`d̄` the weighted mean range); and across the mean
//! boresight the offset a tag can keep from it in every read, anywhere in
//! the beam: `d̄ · tan(θ/2) / √3` (uniform over the half-power cone of
//! beamwidth `θ`), weighted per axis by `1 − b̄_a²`, where it is larger
//! than the votes' spread (which does not show a tag off the boresight in
//! every read, below a walker's sweep, say). Floored at 5 cm, and with
//! fewer than [`RssiCentroid::min_reads`] reads at a read range (flagged).
//!
//! It is a baseline, not a method to trust: it ignores off-boresight reads
//! (it puts them on the boresight) and multipath.

use nalgebra::{Point3, Vector3};
use tagtwin_core::{TagEstimate, wavelength_m};
use tagtwin_rf::LinkBudget;

use crate::{Localizer, ScanEvidence, TagEvidence};

/// Settings of the centroid baseline.
#[derive(Clone, Debug, PartialEq)]
pub struct RssiCentroid {
    /// Link budget terms not in device.toml (cable, polarization and
    /// backscatter losses, tag gain); power and reader gain come from the
    /// device file and the reads.
    pub link: LinkBudget,
    /// Ranges are clamped to this interval, metres.
    pub range_clamp_m: (f64, f64),
    /// Range used for reads without RSSI, metres.
    pub default_range_m: f64,
    /// One-sigma uncertainty of the link budget as a whole, dB (chip and
    /// reader sensitivities, cable, polarization and backscatter losses of
    /// a reader and tags not calibrated together). Default 4 dB: UHF chip
    /// sensitivities alone span about -24 to -15 dBm across current and
    /// older generations (Impinj Monza/M700, NXP UCODE datasheets).
    pub link_sigma_db: f64,
    /// Fewer reads than this are too few for the spread of the votes to
    /// mean anything: the row is flagged (`WeakEvidence`) and its sigma is
    /// at least `default_range_m / √3` per axis (a tag anywhere within a
    /// read range of the votes). Default 3.
    pub min_reads: usize,
}

impl Default for RssiCentroid {
    fn default() -> Self {
        RssiCentroid {
            link: LinkBudget::default(),
            range_clamp_m: (0.1, 10.0),
            default_range_m: 1.0,
            link_sigma_db: 4.0,
            min_reads: 3,
        }
    }
}

impl RssiCentroid {
    /// Range implied by an RSSI at boresight, metres.
    pub fn range_m(&self, rssi_dbm: f64, tx_power_dbm: f64, gain_dbi: f64, freq_hz: f64) -> f64 {
        let lb = &self.link;
        let path_gain_x2 = rssi_dbm - tx_power_dbm
            + 2.0 * lb.cable_loss_db
            + 2.0 * lb.polarization_loss_db
            + lb.backscatter_loss_db
            - 2.0 * gain_dbi
            - 2.0 * lb.tag_antenna.gain_dbi;
        let d =
            wavelength_m(freq_hz) / (4.0 * std::f64::consts::PI) * 10f64.powf(-path_gain_x2 / 40.0);
        d.clamp(self.range_clamp_m.0, self.range_clamp_m.1)
    }
}

impl Localizer for RssiCentroid {
    fn name(&self) -> &str {
        "centroid"
    }

    fn localize(&self, obs: &TagEvidence<'_>, scan: &ScanEvidence<'_>) -> TagEstimate {
        if obs.reads.is_empty() {
            return crate::no_reads_row(obs, self.name());
        }
        let device = scan.device;
        let mut sw = 0.0;
        let mut sum = Vector3::zeros();
        let mut sum2 = Vector3::zeros();
        let mut bore = Vector3::zeros();
        let mut range = 0.0;
        let mut half_beam = 0.0;
        for (r, wa) in &obs.reads {
            let gain = device.antenna(r.antenna).map_or(6.0, |a| a.gain_dbi);
            let tx = r.tx_power_dbm.unwrap_or(device.reader.tx_power_dbm);
            let f = r.frequency_hz.unwrap_or(device.reader.frequency_hz);
            let (d, w) = match r.rssi_dbm {
                Some(rssi) => (self.range_m(rssi, tx, gain, f), 10f64.powf(rssi / 10.0)),
                None => (self.default_range_m, 1.0),
            };
            let p = wa * Point3::new(0.0, 0.0, d);
            bore += (wa.rotation * Vector3::z()) * w;
            half_beam += w * device
                .antenna(r.antenna)
                .map_or(70.0, |a| a.beamwidth_deg)
                .to_radians()
                .min(3.0)
                / 2.0;
            range += d * w;
            sw += w;
            sum += p.coords * w;
            sum2 += p.coords.component_mul(&p.coords) * w;
        }
        if !(sw > 0.0 && sw.is_finite()) {
            return TagEstimate::unlocalized(
                obs.epc.clone(),
                obs.reads.len(),
                self.name(),
                tagtwin_core::Flag::NoUsableReads,
            );
        }
        let mean = sum / sw;
        let var = (sum2 / sw - mean.component_mul(&mean)).map(|v| v.max(0.0));
        let bias = (range / sw) * std::f64::consts::LN_10 / 40.0 * self.link_sigma_db.max(0.0);
        let b = bore.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
        let along = b * bias;
        let cross = (range / sw) * (half_beam / sw).tan() / 3f64.sqrt();
        let across = b.map(|v| cross * cross * (1.0 - v * v).max(0.0));
        let mut sigma =
            (var.sup(&across) + along.component_mul(&along)).map(|v| v.sqrt().max(0.05));
        let mut flags = Vec::new();
        if obs.reads.len() < self.min_reads {
            let floor = self.default_range_m / 3f64.sqrt();
            sigma = sigma.map(|v| v.max(floor));
            flags.push(tagtwin_core::Flag::WeakEvidence {
                reads: obs.reads.len(),
            });
        }
        TagEstimate {
            epc: obs.epc.clone(),
            position: Some(mean),
            sigma: Some(sigma),
            n_reads: obs.reads.len(),
            method: self.name().to_string(),
            flags,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_inverts_the_free_space_link_budget() {
        let m = RssiCentroid::default();
        let mut lb = m.link;
        lb.tx_power_dbm = 27.0;
        lb.reader_antenna.gain_dbi = 6.0;
        let lambda = wavelength_m(915e6);
        for d in [0.5, 1.0, 3.0] {
            let rssi = lb.received_power_dbm_free_space(d, lambda, 0.0, 0.0);
            assert!((m.range_m(rssi, 27.0, 6.0, 915e6) - d).abs() < 1e-9);
        }
    }
}
