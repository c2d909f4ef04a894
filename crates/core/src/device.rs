//! The reader and its antennas (device.toml): phase conventions, default
//! carrier and power, clock offset, and each antenna's pose `T_DA`.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::trajectory::Pose;

/// How the reader's phase relates to distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PhaseSign {
    /// Phase grows with distance: `+4·pi·d/lambda`.
    #[default]
    Positive,
    /// Phase shrinks with distance: `-4·pi·d/lambda`.
    Negative,
    /// Unknown: an estimator picks the sign that explains the data.
    Auto,
}

impl PhaseSign {
    /// `+1.0` or `-1.0`; `None` for [`PhaseSign::Auto`].
    pub fn factor(self) -> Option<f64> {
        match self {
            PhaseSign::Positive => Some(1.0),
            PhaseSign::Negative => Some(-1.0),
            PhaseSign::Auto => None,
        }
    }
}

/// The `[reader]` table of device.toml.
#[derive(Clone, Debug, PartialEq)]
pub struct ReaderConfig {
    /// Period the reported phase is wrapped to: 2·pi, or pi for readers with
    /// pi ambiguity.
    pub phase_period_rad: f64,
    /// Phase sign convention.
    pub phase_sign: PhaseSign,
    /// Carrier used when reads carry no frequency, Hz.
    pub frequency_hz: f64,
    /// Transmit power used when reads carry no power, dBm.
    pub tx_power_dbm: f64,
    /// Added to read times to reach the trajectory clock, seconds.
    pub time_offset_s: f64,
    /// The reader's phase offset per channel, where known (`[[phase_offset]]`
    /// tables): shared by every tag of a scan, so a phase localizer that
    /// knows them has one unknown offset per tag instead of one per
    /// channel. Empty: unknown.
    pub phase_offsets: Vec<PhaseOffset>,
}

/// The reader's phase offset on one channel (antenna port and carrier):
/// `phi = s · 4π d / λ + offset + (the tag's own constant)`, in the
/// reader's phase units (radians of its period). Offsets are defined up to
/// one constant shared by all channels (it moves into the tags' constants).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseOffset {
    /// Antenna port.
    pub port: u32,
    /// Carrier, Hz (matched to reads within 1 kHz).
    pub frequency_hz: f64,
    /// Offset, rad.
    pub offset_rad: f64,
    /// Its one-sigma uncertainty, rad, when estimated.
    pub sigma_rad: Option<f64>,
}

impl PhaseOffset {
    /// The carrier rounded to 1 kHz: the key channels are matched on.
    pub fn khz(&self) -> i64 {
        (self.frequency_hz / 1e3).round() as i64
    }
}

impl ReaderConfig {
    /// The known phase offset of the channel `(port, carrier in kHz)`.
    pub fn phase_offset(&self, port: u32, khz: i64) -> Option<&PhaseOffset> {
        self.phase_offsets
            .iter()
            .find(|o| o.port == port && o.khz() == khz)
    }
}

impl Default for ReaderConfig {
    fn default() -> Self {
        ReaderConfig {
            phase_period_rad: std::f64::consts::TAU,
            phase_sign: PhaseSign::Positive,
            frequency_hz: 915.0e6,
            tx_power_dbm: 30.0,
            time_offset_s: 0.0,
            phase_offsets: Vec::new(),
        }
    }
}

/// One antenna port (`[[antenna]]` in device.toml).
#[derive(Clone, Debug, PartialEq)]
pub struct Antenna {
    /// Port number, as in reads.csv's `antenna` column.
    pub port: u32,
    /// `T_DA`: the antenna frame (origin at the phase centre, +z boresight)
    /// in the device frame. For a pan/tilt antenna, its pose at pan = tilt = 0.
    pub device_from_antenna: Pose,
    /// Boresight gain, dBi.
    pub gain_dbi: f64,
    /// Half-power beamwidth of a circular patch, degrees.
    pub beamwidth_deg: f64,
}

impl Default for Antenna {
    fn default() -> Self {
        Antenna {
            port: 1,
            device_from_antenna: Isometry3::identity(),
            gain_dbi: 6.0,
            beamwidth_deg: 70.0,
        }
    }
}

impl Antenna {
    /// `T_DA` with the pan/tilt unit turned: `R_DA = Rz(pan) · Ry(-tilt) · R0`
    /// about the antenna origin (docs/FORMATS.md).
    pub fn device_from_antenna_at(&self, pan_rad: f64, tilt_rad: f64) -> Pose {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pan_rad)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -tilt_rad);
        let mut t = self.device_from_antenna;
        t.rotation = turn * t.rotation;
        t
    }
}

/// A reader with its antennas (device.toml).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Device {
    /// Reader-wide settings.
    pub reader: ReaderConfig,
    /// Antenna ports.
    pub antennas: Vec<Antenna>,
}

impl Device {
    /// The antenna on `port`, if the device has it.
    pub fn antenna(&self, port: u32) -> Option<&Antenna> {
        self.antennas.iter().find(|a| a.port == port)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Point3, Translation3};
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn pan_tilt_convention() {
        // Rest pose: boresight (+z of A) along +x of D: R0 = Ry(+90 deg).
        let ant = Antenna {
            device_from_antenna: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 1.0),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2),
            ),
            ..Antenna::default()
        };
        let (p, t) = (0.3f64, 0.2f64);
        let bore = ant.device_from_antenna_at(p, t).rotation * Vector3::z();
        let expect = Vector3::new(t.cos() * p.cos(), t.cos() * p.sin(), t.sin());
        assert_relative_eq!(bore, expect, epsilon = 1e-12);
        // The origin does not move.
        let o = ant.device_from_antenna_at(p, t) * Point3::origin();
        assert_relative_eq!(o.coords, Vector3::new(0.0, 0.0, 1.0), epsilon = 1e-12);
    }
}
