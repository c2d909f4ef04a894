//! The physical range of every number a reader takes in, in one place
//! (docs/FORMATS.md, "Physical ranges").
//!
//! A value outside its range is not a measurement (a `1e308` RSSI, a 0 Hz
//! carrier, a marker 1e308 m away): every reader refuses it at its file,
//! line and column, with the range and a fix, before any estimator sees
//! it. The ranges are generous (a real rig is far inside them); they are
//! there to catch corruption and unit mistakes (milliseconds for seconds,
//! kHz for Hz), not to judge a setup.
//!
//! ```
//! use tagtwin_io::ranges::{FREQUENCY_HZ, RSSI_DBM};
//!
//! assert!(FREQUENCY_HZ.contains(915e6));
//! assert!(!FREQUENCY_HZ.contains(0.0));
//! assert!(!RSSI_DBM.contains(f64::NAN));
//! assert_eq!(
//!     RSSI_DBM.check(1e308).unwrap_err(),
//!     "1e308 dBm is outside the range of an RSSI, -120..0 dBm"
//! );
//! ```

/// The range of one kind of field: finite and within `min..=max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// What the value is, for messages ("a carrier frequency").
    pub what: &'static str,
    /// Smallest value allowed.
    pub min: f64,
    /// Largest value allowed.
    pub max: f64,
    /// Unit, for messages.
    pub unit: &'static str,
    /// How to fix a value outside it.
    pub hint: &'static str,
}

impl Range {
    /// Whether `v` is finite and inside the range.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && v >= self.min && v <= self.max
    }

    /// `v` when [`Range::contains`] it, else a message saying what the
    /// range is.
    pub fn check(&self, v: f64) -> Result<f64, String> {
        if self.contains(v) {
            return Ok(v);
        }
        let (what, unit) = (self.what, self.unit);
        let (lo, hi) = (num(self.min), num(self.max));
        let v = num(v);
        if v.parse::<f64>().is_ok_and(f64::is_finite) {
            Err(format!(
                "{v} {unit} is outside the range of {what}, {lo}..{hi} {unit}"
            ))
        } else {
            Err(format!(
                "{v} is not a finite number ({what} must be within {lo}..{hi} {unit})"
            ))
        }
    }
}

/// A number as messages show it: `{}` for ordinary magnitudes, `{:e}` for
/// huge or tiny ones.
fn num(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A carrier frequency: UHF RFID is 860-960 MHz; 100 MHz..10 GHz covers
/// every band a backscatter reader uses (HF excluded: no phase ranging).
pub const FREQUENCY_HZ: Range = Range {
    what: "a carrier frequency",
    min: 100e6,
    max: 10e9,
    unit: "Hz",
    hint: "write the carrier in hertz, e.g. 915e6 (not MHz or kHz), or leave the cell empty",
};

/// A reader's transmit (conducted) power.
pub const TX_POWER_DBM: Range = Range {
    what: "a transmit power",
    min: -40.0,
    max: 50.0,
    unit: "dBm",
    hint: "write the reader's transmit power in dBm, e.g. 30 (1 W)",
};

/// An antenna's gain.
pub const GAIN_DBI: Range = Range {
    what: "an antenna gain",
    min: -40.0,
    max: 40.0,
    unit: "dBi",
    hint: "write the antenna's gain in dBi, e.g. 6 for a patch",
};

/// A received signal strength (a passive tag's backscatter at the reader).
pub const RSSI_DBM: Range = Range {
    what: "an RSSI",
    min: -120.0,
    max: 0.0,
    unit: "dBm",
    hint: "write the received signal strength in dBm, e.g. -61.5, or leave the cell empty",
};

/// A reported phase (wrapped to the reader's period, or close to it).
pub const PHASE_RAD: Range = Range {
    what: "a reported phase",
    min: -100.0,
    max: 100.0,
    unit: "rad",
    hint: "write the phase in radians, e.g. 2.6 (raw reader units must be converted), or leave the cell empty",
};

/// A time on the read or trajectory clock (seconds; epoch seconds are
/// about 1.7e9).
pub const TIME_S: Range = Range {
    what: "a time",
    min: -1e10,
    max: 1e10,
    unit: "s",
    hint: "write the time in seconds (epoch seconds or from the start), not milliseconds or microseconds",
};

/// A position in the world or map frame.
pub const COORD_M: Range = Range {
    what: "a coordinate",
    min: -1e4,
    max: 1e4,
    unit: "m",
    hint: "write the coordinate in metres, within 10 km of the frame's origin (move the origin near the site)",
};

/// An offset inside the device (an antenna or camera on the reader).
pub const DEVICE_OFFSET_M: Range = Range {
    what: "an offset in the device frame",
    min: -100.0,
    max: 100.0,
    unit: "m",
    hint: "write the antenna's position on the device in metres, e.g. [0.0, 0.0, 0.05]",
};

/// A pan or tilt angle of an actuated antenna.
pub const ANGLE_RAD: Range = Range {
    what: "a pan/tilt angle",
    min: -4.0 * std::f64::consts::PI,
    max: 4.0 * std::f64::consts::PI,
    unit: "rad",
    hint: "write the angle in radians (not degrees), e.g. 0.35",
};

/// A phase period (2π, or π for readers with a π ambiguity).
pub const PHASE_PERIOD_RAD: Range = Range {
    what: "a phase period",
    min: 1e-3,
    max: 4.0 * std::f64::consts::PI,
    unit: "rad",
    hint: "write 6.283185307 (2*pi) or 3.14159 (pi)",
};

/// A phase offset or its sigma, in radians.
pub const OFFSET_RAD: Range = Range {
    what: "a phase offset",
    min: -100.0,
    max: 100.0,
    unit: "rad",
    hint: "write the offset in the reader's phase units (radians), e.g. 1.2345",
};

/// A one-sigma position uncertainty (tags.csv, inventory).
pub const SIGMA_M: Range = Range {
    what: "a position sigma",
    min: 0.0,
    max: 1e4,
    unit: "m",
    hint: "write a non-negative one-sigma uncertainty in metres, e.g. 0.12, or leave the cell empty",
};

/// A one-sigma angular uncertainty (bearings.csv).
pub const SIGMA_RAD: Range = Range {
    what: "an angular sigma",
    min: 0.0,
    max: 4.0 * std::f64::consts::PI,
    unit: "rad",
    hint: "write a non-negative one-sigma uncertainty in radians, e.g. 0.05, or leave the cell empty",
};

/// A length: a marker's side, a zone's extent.
pub const LENGTH_M: Range = Range {
    what: "a length",
    min: 0.0,
    max: 1e4,
    unit: "m",
    hint: "write a non-negative length in metres, e.g. 0.15",
};

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_range_takes_its_typical_value_and_refuses_absurd_ones() {
        for (r, ok) in [
            (FREQUENCY_HZ, 902.75e6),
            (TX_POWER_DBM, 30.0),
            (GAIN_DBI, 6.0),
            (RSSI_DBM, -61.5),
            (PHASE_RAD, std::f64::consts::TAU),
            (TIME_S, 1_746_737_577.7),
            (COORD_M, -12.5),
            (DEVICE_OFFSET_M, 0.05),
            (ANGLE_RAD, -1.2),
            (PHASE_PERIOD_RAD, std::f64::consts::PI),
            (OFFSET_RAD, 1.2),
            (SIGMA_M, 0.0),
            (SIGMA_RAD, 0.05),
            (LENGTH_M, 0.15),
        ] {
            assert_eq!(r.check(ok), Ok(ok), "{}", r.what);
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308] {
                let e = r.check(bad).unwrap_err();
                assert!(e.contains(r.what), "{e}");
            }
        }
        assert!(!FREQUENCY_HZ.contains(0.0));
        assert!(!SIGMA_M.contains(-0.1));
        assert!(!TIME_S.contains(1.7e12), "epoch milliseconds");
        assert_eq!(
            FREQUENCY_HZ.check(0.0).unwrap_err(),
            "0 Hz is outside the range of a carrier frequency, 1e8..1e10 Hz"
        );
        assert_eq!(
            GAIN_DBI.check(f64::NAN).unwrap_err(),
            "NaN is not a finite number (an antenna gain must be within -40..40 dBi)"
        );
    }
}
