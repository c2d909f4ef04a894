//! The uncertainty colour scale shared by the GLB markers and the viewer:
//! green (tight) through yellow to red (loose), linear in RGB between the
//! stops of ColorBrewer's RdYlGn (reversed).

const STOPS: [[f64; 3]; 5] = [
    [0.102, 0.596, 0.314],
    [0.569, 0.812, 0.376],
    [0.996, 0.878, 0.545],
    [0.988, 0.553, 0.349],
    [0.843, 0.188, 0.153],
];

/// RGB in 0..1 for `t` in 0..1 (clamped; NaN maps to the loose end).
pub fn uncertainty(t: f64) -> [f64; 3] {
    let t = if t.is_nan() { 1.0 } else { t };
    tagtwin_core::colourmap::interpolate(&STOPS, t)
}

/// The stops, for the viewer's legend.
pub fn stops() -> &'static [[f64; 3]] {
    &STOPS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_middle_are_the_stops() {
        assert_eq!(uncertainty(0.0), STOPS[0]);
        assert_eq!(uncertainty(1.0), STOPS[4]);
        assert_eq!(uncertainty(0.5), STOPS[2]);
        assert_eq!(uncertainty(f64::NAN), STOPS[4]);
        assert_eq!(uncertainty(-3.0), STOPS[0]);
    }
}
