//! Bearings in the device frame `D`: the angle convention of `pan_rad` /
//! `tilt_rad` (docs/FORMATS.md), direction `(cos e cos a, cos e sin a, sin e)`.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use tagtwin_core::Antenna;

/// Below this horizontal component a direction points along the pan axis
/// (`z` of `D`) and its azimuth is undefined.
pub(crate) const MIN_HORIZONTAL: f64 = 1e-9;

/// The boresight (+z of the antenna frame) in `D` with the pan/tilt unit at
/// `(pan_rad, tilt_rad)`: `R_DA(pan, tilt) · z`, `R_DA = Rz(pan) Ry(-tilt) R0`.
pub fn boresight_in_device(antenna: &Antenna, pan_rad: f64, tilt_rad: f64) -> Vector3<f64> {
    antenna.device_from_antenna_at(pan_rad, tilt_rad).rotation * Vector3::z()
}

/// Azimuth and elevation (radians) of a direction in `D`:
/// `az = atan2(y, x)`, `el = atan2(z, hypot(x, y))`. `None` for a zero
/// vector or one along the pan axis (azimuth undefined).
pub fn bearing_of(direction_in_device: &Vector3<f64>) -> Option<(f64, f64)> {
    let h = direction_in_device.x.hypot(direction_in_device.y);
    let n = direction_in_device.norm();
    if n.is_nan() || n <= 0.0 || h <= MIN_HORIZONTAL * n {
        return None;
    }
    Some((
        direction_in_device.y.atan2(direction_in_device.x),
        direction_in_device.z.atan2(h),
    ))
}

/// The unit direction in `D` of a bearing: `(cos e cos a, cos e sin a, sin e)`.
pub fn direction_of(azimuth_rad: f64, elevation_rad: f64) -> Vector3<f64> {
    let (se, ce) = elevation_rad.sin_cos();
    let (sa, ca) = azimuth_rad.sin_cos();
    Vector3::new(ce * ca, ce * sa, se)
}

/// `a` moved by whole turns into `[centre - pi, centre + pi)`.
pub fn wrap_near(a: f64, centre: f64) -> f64 {
    let d = a - centre;
    if (-PI..PI).contains(&d) {
        return a;
    }
    centre + ((d + PI).rem_euclid(TAU) - PI)
}

/// The centre of a set of angles for unwrapping: the direction opposite
/// the middle of the largest circular gap between them, so that
/// `wrap_near(a, centre)` lays the angles out contiguously (a scan from
/// 170 to 190 degrees stays one interval). `0` for an empty set.
pub fn unwrap_centre(angles: &[f64]) -> f64 {
    let mut a: Vec<f64> = angles
        .iter()
        .filter(|x| x.is_finite())
        .map(|x| x.rem_euclid(TAU))
        .collect();
    if a.is_empty() {
        return 0.0;
    }
    a.sort_by(f64::total_cmp);
    // Gap after a[i] (to a[i + 1], the last one wrapping to a[0] + 2 pi).
    let mut best = (TAU + a[0] - a[a.len() - 1], a.len() - 1);
    for i in 0..a.len() - 1 {
        let g = a[i + 1] - a[i];
        if g > best.0 {
            best = (g, i);
        }
    }
    let gap_mid = a[best.1] + best.0 / 2.0;
    wrap_near(gap_mid + PI, 0.0)
}

/// Largest circular gap between the angles, radians (`2 pi` for one angle
/// or none).
pub(crate) fn largest_gap(angles: &[f64]) -> f64 {
    let mut a: Vec<f64> = angles.iter().map(|x| x.rem_euclid(TAU)).collect();
    if a.len() < 2 {
        return TAU;
    }
    a.sort_by(f64::total_cmp);
    let mut g = TAU + a[0] - a[a.len() - 1];
    for w in a.windows(2) {
        g = g.max(w[1] - w[0]);
    }
    g
}

/// Sorted distinct values (closer than `tol` merge into the first).
pub(crate) fn distinct_sorted(values: &[f64], tol: f64) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::with_capacity(v.len());
    for x in v {
        if out.last().is_none_or(|l| x - l > tol) {
            out.push(x);
        }
    }
    out
}

/// Median spacing of sorted distinct values (`None` for fewer than two).
pub(crate) fn median_spacing(sorted: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = sorted.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn bearing_round_trip() {
        let (a, e) = (2.5, -0.4);
        let (a2, e2) = bearing_of(&direction_of(a, e)).unwrap();
        assert_relative_eq!(a2, a, epsilon = 1e-12);
        assert_relative_eq!(e2, e, epsilon = 1e-12);
        assert!(bearing_of(&Vector3::z()).is_none());
    }

    #[test]
    fn unwrap_keeps_a_scan_across_pi_contiguous() {
        let deg = PI / 180.0;
        let pans: Vec<f64> = (170..=190)
            .map(|d| wrap_near(d as f64 * deg, 0.0))
            .collect();
        let c = unwrap_centre(&pans);
        let w: Vec<f64> = pans.iter().map(|p| wrap_near(*p, c)).collect();
        let (lo, hi) = w
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(*x), h.max(*x)));
        assert_relative_eq!(hi - lo, 20.0 * deg, epsilon = 1e-9);
        assert_relative_eq!(largest_gap(&pans), 340.0 * deg, epsilon = 1e-9);
    }
}
