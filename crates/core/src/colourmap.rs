//! Colour maps shared by every picture tagtwin draws (plots, heatmaps,
//! RSSI images), so the same value has the same colour everywhere.

/// Viridis at `t` in `[0, 1]` (clamped; NaN and infinities map to the low
/// end), linear between 9 samples of the matplotlib map, as 8-bit RGB.
///
/// ```
/// use tagtwin_core::colourmap::viridis;
/// assert_eq!(viridis(0.0), [68, 1, 84]);
/// assert_eq!(viridis(1.0), [253, 231, 37]);
/// ```
pub fn viridis(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() { t } else { 0.0 };
    interpolate(&STOPS, t).map(|c| c.round() as u8)
}

/// The colour at `t` in `[0, 1]` (clamped; NaN gives the first stop) of the
/// scale that runs linearly (in RGB) through `stops`, evenly spaced, first
/// at 0 and last at 1. The channels are in whatever unit the stops are.
///
/// # Panics
/// When `stops` holds fewer than two colours.
///
/// ```
/// use tagtwin_core::colourmap::interpolate;
/// let grey = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];
/// assert_eq!(interpolate(&grey, 0.25), [0.25, 0.25, 0.25]);
/// ```
pub fn interpolate(stops: &[[f64; 3]], t: f64) -> [f64; 3] {
    assert!(stops.len() >= 2, "a colour scale needs two stops");
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    std::array::from_fn(|c| stops[i][c] + f * (stops[i + 1][c] - stops[i][c]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_hits_its_samples_and_clamps() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(0.5), [33, 144, 141]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(f64::INFINITY), viridis(0.0));
        // Halfway between the first two samples.
        assert_eq!(viridis(0.0625), [70, 23, 103]);
    }

    #[test]
    fn interpolate_runs_through_the_stops() {
        let stops = [[0.0, 10.0, 0.0], [1.0, 20.0, 0.0], [3.0, 0.0, 1.0]];
        assert_eq!(interpolate(&stops, 0.0), stops[0]);
        assert_eq!(interpolate(&stops, 0.5), stops[1]);
        assert_eq!(interpolate(&stops, 1.0), stops[2]);
        assert_eq!(interpolate(&stops, 0.75), [2.0, 10.0, 0.5]);
        assert_eq!(interpolate(&stops, 2.0), stops[2]);
        assert_eq!(interpolate(&stops, f64::NAN), stops[0]);
    }
}
