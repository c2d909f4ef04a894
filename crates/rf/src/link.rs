//! The monostatic backscatter link budget (Friis, forward and reverse).
//!
//! Forward (reader to tag):
//! `P_tag = P_tx - L_cable + G_r(theta) + G_t(psi) - L_pol - FSPL(d)`;
//! the tag answers when `P_tag >= chip sensitivity`.
//! Reverse (tag to reader, same path back):
//! `P_rx = P_tx - 2 L_cable + 2 G_r + 2 G_t - 2 L_pol - 2 FSPL(d) - L_backscatter`;
//! the reader decodes when `P_rx >= reader sensitivity`.
//! `FSPL(d) = 20 log10(4 pi d / lambda)`.
//! (Nikitin & Rao, "Theory and measurement of backscattering from RFID
//! tags", IEEE APM 2006; Dobkin, *The RF in RFID*, ch. 3.)

use serde::{Deserialize, Serialize};

use crate::pattern::{DipolePattern, PatchPattern};

/// Free-space path loss, dB: `20 log10(4 pi d / lambda)`.
pub fn fspl_db(distance_m: f64, wavelength_m: f64) -> f64 {
    20.0 * (4.0 * std::f64::consts::PI * distance_m / wavelength_m).log10()
}

/// Every term of the link budget, each a knob.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkBudget {
    /// Reader conducted transmit power, dBm.
    pub tx_power_dbm: f64,
    /// Cable and connector loss between reader and antenna, dB (each way).
    pub cable_loss_db: f64,
    /// Reader antenna pattern.
    pub reader_antenna: PatchPattern,
    /// Tag antenna pattern.
    pub tag_antenna: DipolePattern,
    /// Circular (reader) to linear (tag) polarization mismatch, dB each way;
    /// 3 dB for an ideal circular antenna.
    pub polarization_loss_db: f64,
    /// Minimum power at the tag chip to wake up and answer, dBm (Impinj
    /// Monza R6: -22.1 dBm; Monza 4: -17.4 dBm).
    pub chip_sensitivity_dbm: f64,
    /// Weakest reply the reader decodes, dBm (Impinj R420: -84 dBm).
    pub reader_sensitivity_dbm: f64,
    /// Loss of the tag's modulated backscatter relative to the incident
    /// power, dB (differential radar cross-section; 5-10 dB typical).
    pub backscatter_loss_db: f64,
}

impl Default for LinkBudget {
    fn default() -> Self {
        LinkBudget {
            tx_power_dbm: 30.0,
            cable_loss_db: 1.0,
            reader_antenna: PatchPattern::default(),
            tag_antenna: DipolePattern::default(),
            polarization_loss_db: 3.0,
            chip_sensitivity_dbm: -22.0,
            reader_sensitivity_dbm: -84.0,
            backscatter_loss_db: 6.0,
        }
    }
}

impl LinkBudget {
    /// Forward power at the tag in free space, dBm, at `distance_m` with the
    /// given reader and tag gains relative to their peaks (dB, <= 0).
    pub fn forward_power_dbm_free_space(
        &self,
        distance_m: f64,
        wavelength_m: f64,
        reader_rel_db: f64,
        tag_rel_db: f64,
    ) -> f64 {
        self.forward_power_from_gain_dbm(
            self.reader_antenna.gain_dbi + reader_rel_db + self.tag_antenna.gain_dbi + tag_rel_db
                - fspl_db(distance_m, wavelength_m),
        )
    }

    /// Forward power at the tag, dBm, from the one-way channel gain in dB
    /// (antenna gains included, path loss subtracted: `20 log10 |h|`).
    pub fn forward_power_from_gain_dbm(&self, channel_gain_db: f64) -> f64 {
        self.tx_power_dbm - self.cable_loss_db - self.polarization_loss_db + channel_gain_db
    }

    /// Power received back at the reader, dBm, from the one-way channel gain
    /// in dB (the reverse path is the same channel).
    pub fn received_power_from_gain_dbm(&self, channel_gain_db: f64) -> f64 {
        self.tx_power_dbm - 2.0 * self.cable_loss_db - 2.0 * self.polarization_loss_db
            + 2.0 * channel_gain_db
            - self.backscatter_loss_db
    }

    /// Received power in free space, dBm (Friis round trip).
    pub fn received_power_dbm_free_space(
        &self,
        distance_m: f64,
        wavelength_m: f64,
        reader_rel_db: f64,
        tag_rel_db: f64,
    ) -> f64 {
        self.received_power_from_gain_dbm(
            self.reader_antenna.gain_dbi + reader_rel_db + self.tag_antenna.gain_dbi + tag_rel_db
                - fspl_db(distance_m, wavelength_m),
        )
    }

    /// Free-space distance at which the forward link just powers the tag,
    /// metres, for the given relative gains (dB, <= 0).
    pub fn forward_range_m(&self, wavelength_m: f64, reader_rel_db: f64, tag_rel_db: f64) -> f64 {
        let margin =
            self.forward_power_dbm_free_space(1.0, wavelength_m, reader_rel_db, tag_rel_db)
                - self.chip_sensitivity_dbm;
        10f64.powf(margin / 20.0)
    }

    /// Free-space distance at which the reverse link just reaches the
    /// reader's sensitivity, metres.
    pub fn reverse_range_m(&self, wavelength_m: f64, reader_rel_db: f64, tag_rel_db: f64) -> f64 {
        let margin =
            self.received_power_dbm_free_space(1.0, wavelength_m, reader_rel_db, tag_rel_db)
                - self.reader_sensitivity_dbm;
        10f64.powf(margin / 40.0)
    }

    /// The range of a read in free space at peak gains: the smaller of the
    /// forward and reverse ranges, metres.
    pub fn max_range_m(&self, wavelength_m: f64) -> f64 {
        self.forward_range_m(wavelength_m, 0.0, 0.0)
            .min(self.reverse_range_m(wavelength_m, 0.0, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friis_round_trip_closed_form() {
        let lb = LinkBudget::default();
        let lambda = tagtwin_core::wavelength_m(915e6);
        for d in [0.5, 1.0, 2.0, 4.0] {
            let fwd = lb.forward_power_dbm_free_space(d, lambda, 0.0, 0.0);
            let pr = lb.received_power_dbm_free_space(d, lambda, 0.0, 0.0);
            // P_rx = P_tx G_r^2 G_t^2 (lambda / 4 pi d)^4 / (L_c^2 L_pol^2 L_bs).
            let lin = 1e-3
                * 10f64.powf(30.0 / 10.0)
                * 10f64.powf(2.0 * 6.0 / 10.0)
                * 10f64.powf(2.0 * 2.0 / 10.0)
                * (lambda / (4.0 * std::f64::consts::PI * d)).powi(4)
                / 10f64.powf((2.0 + 6.0 + 6.0) / 10.0);
            assert!((pr - 10.0 * (lin / 1e-3).log10()).abs() < 1e-9);
            assert!((fwd - (30.0 - 1.0 - 3.0 + 8.0 - fspl_db(d, lambda))).abs() < 1e-12);
        }
        let r = lb.forward_range_m(lambda, 0.0, 0.0);
        assert!((lb.forward_power_dbm_free_space(r, lambda, 0.0, 0.0) + 22.0).abs() < 1e-9);
        let rr = lb.reverse_range_m(lambda, 0.0, 0.0);
        assert!((lb.received_power_dbm_free_space(rr, lambda, 0.0, 0.0) + 84.0).abs() < 1e-9);
    }
}
