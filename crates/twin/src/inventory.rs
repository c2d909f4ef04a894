//! The inventory: each tag filed under the zone (shelf, rack, fixture) it
//! most probably sits on, with the probability as its confidence.
//!
//! A tag's estimate is read as a Gaussian with the per-axis sigmas of
//! tags.csv. The confidence for a zone is the Gaussian's mass inside the
//! zone's box grown by a margin (items stick out of shelves), computed per
//! box axis with the sigmas rotated into the box frame (the off-diagonal
//! terms a yawed box brings are dropped: exact for unyawed boxes and for
//! equal x/y sigmas). The zone with the highest mass wins; when no zone
//! holds at least [`MIN_CONFIDENCE`] (5 %) of it, the nearest zone within the
//! maximum distance is taken, with its (low) mass as the confidence, and
//! beyond that the tag has no zone.

use nalgebra::Vector3;
use tagtwin_core::Zone;

/// Below this mass a zone is not "holding" a tag.
pub const MIN_CONFIDENCE: f64 = 0.05;

/// How tags are filed under zones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZoneRule {
    /// Growth of each box on every side before the mass is taken, m.
    pub margin_m: f64,
    /// A tag further than this from every box has no zone, m.
    pub max_distance_m: f64,
}

impl Default for ZoneRule {
    fn default() -> Self {
        ZoneRule {
            margin_m: 0.05,
            max_distance_m: 0.5,
        }
    }
}

/// The zone a tag was filed under.
#[derive(Clone, Debug, PartialEq)]
pub struct Assignment {
    /// Index into the zone list.
    pub zone: usize,
    /// Probability mass of the tag's Gaussian inside the (grown) box, 0..1.
    pub confidence: f64,
    /// Distance from the estimate to the (ungrown) box, m; 0 inside.
    pub distance_m: f64,
}

/// The standard normal CDF, from erf by Abramowitz & Stegun 7.1.26
/// (absolute error below 1.5e-7).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2))
}

fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    s * (1.0 - poly * (-x * x).exp())
}

/// Mass of `N(position, diag(sigma²))` inside `zone` grown by `margin_m`.
/// A zero sigma on an axis is a point on that axis (0 or 1).
pub fn mass_in_zone(
    zone: &Zone,
    position: &Vector3<f64>,
    sigma: &Vector3<f64>,
    margin_m: f64,
) -> f64 {
    let local = zone.to_local(position);
    let r = zone.world_from_zone();
    let cov_w = Vector3::new(sigma.x * sigma.x, sigma.y * sigma.y, sigma.z * sigma.z);
    let mut mass = 1.0;
    for i in 0..3 {
        // Variance along box axis i: sum_k R_ki^2 sigma_k^2.
        let axis = r.matrix().column(i);
        let var: f64 = (0..3).map(|k| axis[k] * axis[k] * cov_w[k]).sum();
        let h = 0.5 * zone.size[i] + margin_m;
        let d = local[i];
        let p = if var <= 0.0 {
            if d.abs() <= h { 1.0 } else { 0.0 }
        } else {
            let s = var.sqrt();
            (normal_cdf((h - d) / s) - normal_cdf((-h - d) / s)).max(0.0)
        };
        mass *= p;
        if mass == 0.0 {
            break;
        }
    }
    mass
}

/// File one tag. `sigma` `None` is read as a point estimate.
pub fn assign(
    zones: &[Zone],
    position: &Vector3<f64>,
    sigma: Option<&Vector3<f64>>,
    rule: &ZoneRule,
) -> Option<Assignment> {
    let zero = Vector3::zeros();
    let sigma = sigma.unwrap_or(&zero);
    let mut best: Option<Assignment> = None;
    let mut nearest: Option<Assignment> = None;
    for (k, z) in zones.iter().enumerate() {
        let distance_m = z.distance(position);
        let confidence = mass_in_zone(z, position, sigma, rule.margin_m);
        let a = Assignment {
            zone: k,
            confidence,
            distance_m,
        };
        if confidence >= MIN_CONFIDENCE
            && best.as_ref().is_none_or(|b| {
                confidence > b.confidence
                    || (confidence == b.confidence && distance_m < b.distance_m)
            })
        {
            best = Some(a.clone());
        }
        if distance_m <= rule.max_distance_m
            && nearest.as_ref().is_none_or(|b| distance_m < b.distance_m)
        {
            nearest = Some(a);
        }
    }
    best.or(nearest)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn shelf(name: &str, x: f64) -> Zone {
        Zone {
            name: name.into(),
            kind: "shelf".into(),
            center: Vector3::new(x, 0.0, 1.0),
            size: Vector3::new(1.0, 0.4, 2.0),
            yaw_rad: 0.0,
        }
    }

    #[test]
    fn normal_cdf_matches_tabulated_values() {
        assert_relative_eq!(normal_cdf(0.0), 0.5, epsilon = 1e-9);
        assert_relative_eq!(normal_cdf(1.0), 0.841_344_746, epsilon = 2e-7);
        assert_relative_eq!(normal_cdf(-1.96), 0.024_997_895, epsilon = 2e-7);
        assert_relative_eq!(normal_cdf(3.0), 0.998_650_102, epsilon = 2e-7);
    }

    #[test]
    fn mass_hand_computed() {
        let z = shelf("a", 0.0);
        // At the centre with sigma 0.1 along y only: half-depth 0.2 = 2 sigma
        // each way: 0.9545.
        let m = mass_in_zone(
            &z,
            &Vector3::new(0.0, 0.0, 1.0),
            &Vector3::new(0.0, 0.1, 0.0),
            0.0,
        );
        assert_relative_eq!(m, 0.954_499_7, epsilon = 1e-6);
        // On the front face: half the mass along y.
        let m = mass_in_zone(
            &z,
            &Vector3::new(0.0, 0.2, 1.0),
            &Vector3::new(0.0, 0.1, 0.0),
            0.0,
        );
        assert_relative_eq!(m, normal_cdf(0.0) - normal_cdf(-4.0), epsilon = 1e-6);
        // Point estimates: inside 1, outside 0, the margin counts.
        assert_eq!(
            mass_in_zone(&z, &Vector3::new(0.0, 0.22, 1.0), &Vector3::zeros(), 0.0),
            0.0
        );
        assert_eq!(
            mass_in_zone(&z, &Vector3::new(0.0, 0.22, 1.0), &Vector3::zeros(), 0.05),
            1.0
        );
    }

    #[test]
    fn yawed_box_uses_sigma_along_its_own_axes() {
        let mut z = shelf("a", 0.0);
        z.yaw_rad = std::f64::consts::FRAC_PI_2;
        // Box depth 0.4 now runs along world x; a sigma along world x is the
        // box's depth sigma.
        let m = mass_in_zone(
            &z,
            &Vector3::new(0.0, 0.0, 1.0),
            &Vector3::new(0.1, 0.0, 0.0),
            0.0,
        );
        assert_relative_eq!(m, 0.954_499_7, epsilon = 1e-6);
    }

    #[test]
    fn picks_the_zone_with_the_most_mass_then_the_nearest() {
        let zones = [shelf("left", 0.0), shelf("right", 1.0)];
        let rule = ZoneRule::default();
        // Just right of the gap between them, wide sigma: right holds more.
        let a = assign(
            &zones,
            &Vector3::new(0.55, 0.0, 1.0),
            Some(&Vector3::new(0.3, 0.05, 0.05)),
            &rule,
        )
        .unwrap();
        assert_eq!(a.zone, 1);
        assert!(a.confidence > 0.5 && a.confidence < 0.95, "{a:?}");
        // 0.4 m in front of the left shelf with a tight sigma: no mass
        // anywhere, nearest within 0.5 m.
        let a = assign(
            &zones,
            &Vector3::new(0.0, 0.6, 1.0),
            Some(&Vector3::new(0.01, 0.01, 0.01)),
            &rule,
        )
        .unwrap();
        assert_eq!(a.zone, 0);
        assert!(a.confidence < MIN_CONFIDENCE);
        assert_relative_eq!(a.distance_m, 0.4, epsilon = 1e-12);
        // 2 m away: no zone.
        assert!(assign(&zones, &Vector3::new(0.0, 2.2, 1.0), None, &rule).is_none());
        assert!(assign(&[], &Vector3::zeros(), None, &rule).is_none());
    }
}
