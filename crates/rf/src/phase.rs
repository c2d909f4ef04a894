//! The reader's phase: `sign · 4·pi·d/lambda + channel offset + tag offset`,
//! wrapped to the reader's period and quantized like a 12-bit reader.

use std::f64::consts::PI;

/// Wrap `x` into `[0, period)`.
pub fn wrap(x: f64, period: f64) -> f64 {
    let r = x.rem_euclid(period);
    if r >= period { 0.0 } else { r }
}

/// Wrap `x` into `[-period/2, period/2)`.
pub fn wrap_signed(x: f64, period: f64) -> f64 {
    wrap(x + period / 2.0, period) - period / 2.0
}

/// Round a phase in `[0, period)` to `bits`-bit steps of `period / 2^bits`,
/// as readers report it (Impinj: 12 bits).
pub fn quantize(x: f64, period: f64, bits: u32) -> f64 {
    let steps = f64::from(1u32 << bits.min(24));
    let k = (x / period * steps).round().rem_euclid(steps);
    k * period / steps
}

/// The round-trip propagation phase of a line-of-sight path, `4·pi·d/lambda`.
pub fn round_trip_phase_rad(distance_m: f64, wavelength_m: f64) -> f64 {
    4.0 * PI * distance_m / wavelength_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn wrapping_and_quantization() {
        assert!((wrap(-0.5, TAU) - (TAU - 0.5)).abs() < 1e-12);
        assert!((wrap(7.0, PI) - (7.0 - 2.0 * PI)).abs() < 1e-12);
        assert!((wrap_signed(3.5, TAU) - (3.5 - TAU)).abs() < 1e-12);
        let step = TAU / 4096.0;
        let q = quantize(1.0, TAU, 12);
        assert!((q - 1.0).abs() <= step / 2.0 + 1e-15);
        assert!((q / step - (q / step).round()).abs() < 1e-9);
        assert_eq!(quantize(TAU - 1e-6, TAU, 12), 0.0);
    }
}
