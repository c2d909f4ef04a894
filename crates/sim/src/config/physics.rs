//! The RF physics the estimators do not model: link constants drawn per
//! scan, angle-dependent reflection, second-order bounces and diffuse
//! scatter.

use serde::{Deserialize, Serialize};
use tagtwin_rf::LinkBudget;

/// Whether the link constants of a scan are the configured ones or drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkDraw {
    /// The configured [`LinkBudget`] and `fading_sigma_db`, exactly (the
    /// values the estimators assume): for tests of exact recovery.
    Nominal,
    /// Drawn once per scan, uniformly within [`LinkRanges`], keyed by the
    /// seed: real tags, readers and operators are not the datasheet's.
    Drawn,
}

/// The physical ranges the link constants of a scan are drawn from, each
/// `[low, high]` (uniform). Absolute values unless named as an offset to
/// the configured one. The same seed gives the same draws in every
/// scenario (the same reader and tags).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkRanges {
    /// Tag read sensitivity, dBm. Chip datasheets: NXP UCODE 8 -23 dBm,
    /// Impinj Monza R6 -22.1 dBm, Monza 4 -17.4 dBm, Alien Higgs-3 -18 dBm;
    /// the upper end allows for an inlay detuned by the item it is on.
    /// Default `[-23, -15]`.
    pub chip_sensitivity_dbm: [f64; 2],
    /// Reader receive sensitivity, dBm: Impinj R420 -84 dBm at best
    /// (datasheet); handheld and self-jammer-limited readers -70 dBm
    /// (Nikitin & Rao 2006; Dobkin, *The RF in RFID*, ch. 3). Default
    /// `[-84, -70]`.
    pub reader_sensitivity_dbm: [f64; 2],
    /// Circular-to-linear polarization loss, dB each way: 3 dB for an
    /// ideal circular antenna; an axial ratio of up to 3 dB (patch
    /// datasheets, e.g. Laird S9028PCL: < 2 dB) gives 1.8 to 4.8 dB
    /// depending on the tag's roll. Default `[1.8, 4.8]`.
    pub polarization_loss_db: [f64; 2],
    /// Backscatter (differential RCS) loss, dB: 5-10 dB (Nikitin & Rao,
    /// IEEE APM 2006). Default `[5, 10]`.
    pub backscatter_loss_db: [f64; 2],
    /// Extra loss each way added to the configured cable loss, dB: a worn
    /// cable or connector, the operator's hand and body, the goods around
    /// the tags. Default `[0, 4]`.
    pub extra_loss_db: [f64; 2],
    /// Offset of the true conducted power from the set one, dB (readers
    /// specify +-1 dB, e.g. Impinj R420). The reads still report the set
    /// power. Default `[-1, 1]`.
    pub tx_power_offset_db: [f64; 2],
    /// Factor on the configured slow-fading sigma (people and clutter
    /// moving: the presets' 2 dB becomes 1 dB, a quiet lab, to 4 dB, a busy
    /// store; a configured 0, no fading, stays 0). Default `[0.5, 2]`.
    pub fading_sigma_scale: [f64; 2],
}

impl Default for LinkRanges {
    fn default() -> Self {
        LinkRanges {
            chip_sensitivity_dbm: [-23.0, -15.0],
            reader_sensitivity_dbm: [-84.0, -70.0],
            polarization_loss_db: [1.8, 4.8],
            backscatter_loss_db: [5.0, 10.0],
            extra_loss_db: [0.0, 4.0],
            tx_power_offset_db: [-1.0, 1.0],
            fading_sigma_scale: [0.5, 2.0],
        }
    }
}

impl LinkRanges {
    fn named(&self) -> [(&'static str, [f64; 2]); 7] {
        [
            ("chip_sensitivity_dbm", self.chip_sensitivity_dbm),
            ("reader_sensitivity_dbm", self.reader_sensitivity_dbm),
            ("polarization_loss_db", self.polarization_loss_db),
            ("backscatter_loss_db", self.backscatter_loss_db),
            ("extra_loss_db", self.extra_loss_db),
            ("tx_power_offset_db", self.tx_power_offset_db),
            ("fading_sigma_scale", self.fading_sigma_scale),
        ]
    }

    pub(super) fn validate(&self) -> Result<(), String> {
        for (name, [lo, hi]) in self.named() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!(
                    "link_constants.ranges.{name} must be [low, high] with low <= high, got [{lo}, {hi}]"
                ));
            }
        }
        let [lo, _] = self.fading_sigma_scale;
        if lo < 0.0 {
            return Err("link_constants.ranges.fading_sigma_scale must not be negative".into());
        }
        Ok(())
    }
}

/// The link constants of a scan: nominal, or drawn per scan.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConstants {
    /// Nominal or drawn. Default nominal; the presets draw.
    pub draw: LinkDraw,
    /// The ranges drawn from.
    pub ranges: LinkRanges,
}

impl Default for LinkConstants {
    fn default() -> Self {
        LinkConstants {
            draw: LinkDraw::Nominal,
            ranges: LinkRanges::default(),
        }
    }
}

/// The link constants a scan was simulated with: ground truth, written
/// into the dataset's scene.json as `link`. Reading them is an oracle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkTruth {
    /// Nominal or drawn.
    pub draw: LinkDraw,
    /// The link budget in effect: the true conducted power, the cable loss
    /// with the extra loss in it, the drawn sensitivities and losses.
    pub link: LinkBudget,
    /// The extra loss each way included in `link.cable_loss_db`, dB.
    pub extra_loss_db: f64,
    /// The true conducted power minus the set (reported) one, dB.
    pub tx_power_offset_db: f64,
    /// The slow-fading sigma in effect, dB.
    pub fading_sigma_db: f64,
}

impl LinkConstants {
    /// The link constants of a scan with `seed`: the configured `link` and
    /// `fading_sigma_db` when nominal; otherwise each constant drawn
    /// uniformly within its range, keyed by (seed, stream, constant).
    pub fn resolve(&self, link: &LinkBudget, fading_sigma_db: f64, seed: u64) -> LinkTruth {
        match self.draw {
            LinkDraw::Nominal => LinkTruth {
                draw: LinkDraw::Nominal,
                link: *link,
                extra_loss_db: 0.0,
                tx_power_offset_db: 0.0,
                fading_sigma_db,
            },
            LinkDraw::Drawn => {
                let r = &self.ranges;
                let draw = |i: u64, [lo, hi]: [f64; 2]| {
                    lo + (hi - lo) * crate::noise::uniform(crate::noise::key(seed, &[0x11c0, i]))
                };
                let extra = draw(4, r.extra_loss_db);
                let dtx = draw(5, r.tx_power_offset_db);
                LinkTruth {
                    draw: LinkDraw::Drawn,
                    link: LinkBudget {
                        tx_power_dbm: link.tx_power_dbm + dtx,
                        cable_loss_db: link.cable_loss_db + extra,
                        chip_sensitivity_dbm: draw(0, r.chip_sensitivity_dbm),
                        reader_sensitivity_dbm: draw(1, r.reader_sensitivity_dbm),
                        polarization_loss_db: draw(2, r.polarization_loss_db),
                        backscatter_loss_db: draw(3, r.backscatter_loss_db),
                        ..*link
                    },
                    extra_loss_db: extra,
                    tx_power_offset_db: dtx,
                    fading_sigma_db: fading_sigma_db * draw(6, r.fading_sigma_scale),
                }
            }
        }
    }
}

/// How a reflector's amplitude reflection coefficient depends on the angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReflectionModel {
    /// Each reflector's `coefficient` at every angle (what the estimators
    /// assume).
    Constant,
    /// Fresnel (TE) coefficients of a smooth lossy half-space
    /// ([`tagtwin_rf::scatter::fresnel_te`]): see [`Reflection`].
    Fresnel,
}

/// Angle-dependent reflection. With [`ReflectionModel::Fresnel`], a
/// reflector whose stated `|coefficient|` is at least `metal_above` is
/// metal (conductivity `metal_conductivity_s_per_m`, its coefficient
/// scaled by the stated magnitude: a painted, perforated panel reflects
/// less than a perfect plate, about equally at every angle); any other is
/// a dielectric whose real permittivity gives the stated coefficient at
/// normal incidence, `eps' = ((1 + |c|) / (1 - |c|))^2`, with conductivity
/// `dielectric_conductivity_s_per_m`. The presets' -0.4 floor becomes
/// eps' = 5.4 (ITU-R P.2040-1 concrete: 5.24), their -0.3 walls 3.4
/// (plasterboard 2.73, brick 3.75), -0.5 and -0.6 shelf boards with goods
/// 9 and 16. Such a reflector reflects more weakly than stated at
/// normal incidence once lossy, and approaches -1 at grazing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Reflection {
    /// Constant or Fresnel. Default constant; the presets use Fresnel.
    pub model: ReflectionModel,
    /// Stated magnitudes from this up are metal. Default 0.7.
    pub metal_above: f64,
    /// Conductivity of metal, S/m (ITU-R P.2040-1, Table 3: 1e7).
    pub metal_conductivity_s_per_m: f64,
    /// Conductivity of the dielectrics, S/m (ITU-R P.2040-1, Table 3:
    /// concrete 0.0462 f_GHz^0.7822, about 0.043 at 915 MHz). Default 0.04.
    pub dielectric_conductivity_s_per_m: f64,
}

impl Default for Reflection {
    fn default() -> Self {
        Reflection {
            model: ReflectionModel::Constant,
            metal_above: 0.7,
            metal_conductivity_s_per_m: 1e7,
            dielectric_conductivity_s_per_m: 0.04,
        }
    }
}

/// Which image sources the multipath has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MultipathOrder {
    /// The direct path and one bounce off each reflector (what the
    /// estimators model).
    First,
    /// Also two bounces, off one reflector and then another (the image
    /// of an image), each specular point checked on its panel.
    Second,
}

/// Diffuse scatter not in the scene's planes (goods, people, clutter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiffuseModel {
    /// None.
    Off,
    /// A Rician diffuse component: see [`Diffuse`].
    Rician,
}

/// A diffuse component added to the one-way channel: `h = h_specular +
/// |h_direct| / sqrt(K) z`, `z` complex normal with `E|z|^2 = 1` (clamped
/// at `|z| <= 3`), so the diffuse power is `1/K` of the direct path's.
/// `z` is keyed by (seed, tag, band of `coherence_bandwidth_hz`) and a grid
/// of `coherence_m` over the antenna's position, trilinearly blended
/// (renormalised to unit power), so it changes smoothly as the reader moves
/// and is the same whenever it comes back. Indoor line-of-sight K factors
/// at UHF are mostly 6-12 dB; rms delay spreads of 20-50 ns give
/// coherence bandwidths of a few MHz; the field decorrelates over about
/// half a wavelength (Jakes: J0 first zero at 0.38 lambda).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Diffuse {
    /// Off or Rician. Default off; the presets use Rician.
    pub model: DiffuseModel,
    /// Rician K factor, dB (direct over diffuse power). Default 10.
    pub k_factor_db: f64,
    /// Grid spacing of the diffuse field over the antenna position, m.
    /// Default 0.16 (half a wavelength at 915 MHz).
    pub coherence_m: f64,
    /// Frequencies within one band of this width share the diffuse field,
    /// Hz. Default 5e6.
    pub coherence_bandwidth_hz: f64,
}

impl Default for Diffuse {
    fn default() -> Self {
        Diffuse {
            model: DiffuseModel::Off,
            k_factor_db: 10.0,
            coherence_m: 0.16,
            coherence_bandwidth_hz: 5e6,
        }
    }
}
