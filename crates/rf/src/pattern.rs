//! Gain patterns: the reader's circular patch and the tag's dipole.

use serde::{Deserialize, Serialize};

/// A circular patch antenna: `G(theta) = G0 · cos^n(theta)` in front, with
/// `n` set so the gain is half (-3 dB) at half the beamwidth, and a flat back
/// lobe `front_to_back_db` below boresight (the floor also applies in front,
/// so the pattern never drops below the back-lobe level).
///
/// The cos^n model is the usual closed form for a patch's main lobe (e.g.
/// Balanis, *Antenna Theory*, ch. 14); a front-to-back ratio of 15-25 dB is
/// typical of reader patches.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchPattern {
    /// Boresight gain, dBi.
    pub gain_dbi: f64,
    /// Half-power beamwidth, degrees.
    pub beamwidth_deg: f64,
    /// Boresight gain minus back-lobe gain, dB.
    pub front_to_back_db: f64,
}

impl Default for PatchPattern {
    fn default() -> Self {
        PatchPattern {
            gain_dbi: 6.0,
            beamwidth_deg: 70.0,
            front_to_back_db: 20.0,
        }
    }
}

impl PatchPattern {
    /// The exponent `n` of `cos^n` that gives -3 dB at half the beamwidth.
    pub fn exponent(&self) -> f64 {
        let half = (self.beamwidth_deg.clamp(1.0, 179.0) / 2.0).to_radians();
        0.5f64.ln() / half.cos().ln()
    }

    /// Gain in dBi at `cos_theta`, the cosine of the angle off boresight.
    pub fn gain_dbi(&self, cos_theta: f64) -> f64 {
        self.gain_dbi + 10.0 * self.relative(cos_theta).log10()
    }

    /// Linear gain relative to boresight, in `(0, 1]`.
    pub fn relative(&self, cos_theta: f64) -> f64 {
        let floor = 10f64.powf(-self.front_to_back_db / 10.0);
        if cos_theta <= 0.0 {
            return floor;
        }
        cos_theta.min(1.0).powf(self.exponent()).max(floor)
    }
}

/// A tag's half-wave dipole: `G(psi) = G0 · [cos(pi/2 · cos psi) / sin psi]^2`
/// with `psi` the angle between the dipole axis and the direction, floored
/// at `null_floor_db` below the peak (real tags and their mounting never
/// reach a perfect null).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DipolePattern {
    /// Peak gain broadside to the dipole, dBi (2.15 for an ideal half-wave
    /// dipole; commercial inlays are 0-2 dBi).
    pub gain_dbi: f64,
    /// Depth of the null along the axis, dB below the peak.
    pub null_floor_db: f64,
}

impl Default for DipolePattern {
    fn default() -> Self {
        DipolePattern {
            gain_dbi: 2.0,
            null_floor_db: 20.0,
        }
    }
}

impl DipolePattern {
    /// Linear gain relative to the peak at `cos_psi`, the cosine of the angle
    /// between the dipole axis and the direction.
    pub fn relative(&self, cos_psi: f64) -> f64 {
        let c = cos_psi.clamp(-1.0, 1.0);
        let s2 = 1.0 - c * c;
        let floor = 10f64.powf(-self.null_floor_db / 10.0);
        if s2 < 1e-12 {
            return floor;
        }
        let num = (std::f64::consts::FRAC_PI_2 * c).cos();
        (num * num / s2).max(floor)
    }

    /// Gain in dBi at `cos_psi`.
    pub fn gain_dbi(&self, cos_psi: f64) -> f64 {
        self.gain_dbi + 10.0 * self.relative(cos_psi).log10()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patch_half_power_at_half_beamwidth() {
        let p = PatchPattern::default();
        assert!((p.gain_dbi(1.0) - 6.0).abs() < 1e-12);
        let c = 35f64.to_radians().cos();
        assert!((p.gain_dbi(c) - (6.0 + 10.0 * 0.5f64.log10())).abs() < 1e-9);
        assert!((p.gain_dbi(-1.0) - (6.0 - 20.0)).abs() < 1e-12);
        assert!((p.gain_dbi(0.0) - (6.0 - 20.0)).abs() < 1e-12);
    }

    #[test]
    fn dipole_broadside_peak_and_null() {
        let d = DipolePattern::default();
        assert!((d.gain_dbi(0.0) - 2.0).abs() < 1e-12);
        assert!((d.gain_dbi(1.0) - (2.0 - 20.0)).abs() < 1e-12);
        // 60 deg off the axis: [cos(pi/4)/sin(60)]^2 = 0.5/0.75 = 2/3.
        assert!((d.relative(0.5) - 2.0 / 3.0).abs() < 1e-12);
    }
}
