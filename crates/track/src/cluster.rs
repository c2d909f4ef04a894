//! k-means on 3-D points (k-means++ seeding, Lloyd iterations) and the mean
//! of a set of rotations, the two reductions of a time window (II-B).

use nalgebra::{Matrix4, SymmetricEigen, UnitQuaternion, Vector3};
use rand::{Rng, RngExt};

/// The result of [`kmeans`].
#[derive(Clone, Debug, PartialEq)]
pub struct KMeans {
    /// Cluster centres (at most `k`; fewer when there are fewer distinct
    /// points).
    pub centres: Vec<Vector3<f64>>,
    /// Cluster of each point.
    pub labels: Vec<usize>,
    /// Points per cluster.
    pub sizes: Vec<usize>,
    /// Sum of squared distances of each cluster's points to its centre, m².
    pub sse: Vec<f64>,
    /// Lloyd iterations run.
    pub iterations: usize,
}

impl KMeans {
    /// The most populated cluster; ties go to the one with the smaller sum
    /// of squared distances, then to the lower index. `None` without points.
    pub fn largest(&self) -> Option<usize> {
        (0..self.sizes.len())
            .filter(|&c| self.sizes[c] > 0)
            .min_by(|&a, &b| {
                self.sizes[b]
                    .cmp(&self.sizes[a])
                    .then(self.sse[a].total_cmp(&self.sse[b]))
                    .then(a.cmp(&b))
            })
    }
}

fn nearest(p: &Vector3<f64>, centres: &[Vector3<f64>]) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (c, m) in centres.iter().enumerate() {
        let d = (p - m).norm_squared();
        if d < best.1 {
            best = (c, d);
        }
    }
    best
}

/// k-means of `points` into at most `k` clusters: k-means++ seeding (the
/// first centre uniformly, each next one with probability proportional to
/// the squared distance to the nearest centre chosen so far), then Lloyd
/// iterations until no label changes or `max_iterations`. A cluster that
/// loses all its points keeps its centre and stays empty.
///
/// Deterministic for a given `rng` state: the same seed gives the same
/// clusters. Ties in distance go to the lower centre index.
pub fn kmeans(
    points: &[Vector3<f64>],
    k: usize,
    max_iterations: usize,
    rng: &mut impl Rng,
) -> KMeans {
    let n = points.len();
    let mut centres: Vec<Vector3<f64>> = Vec::with_capacity(k);
    if n > 0 && k > 0 {
        centres.push(points[rng.random_range(0..n)]);
        let mut d2: Vec<f64> = points
            .iter()
            .map(|p| (p - centres[0]).norm_squared())
            .collect();
        while centres.len() < k {
            let total: f64 = d2.iter().sum();
            if !(total.is_finite() && total > 0.0) {
                break; // every point sits on a centre already
            }
            let mut u = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, &d) in d2.iter().enumerate() {
                if u < d {
                    pick = i;
                    break;
                }
                u -= d;
            }
            if d2[pick] == 0.0 {
                // Rounding at the very end of the sum: take the farthest.
                pick = (0..n).max_by(|&a, &b| d2[a].total_cmp(&d2[b])).unwrap_or(0);
            }
            let c = points[pick];
            centres.push(c);
            for (d, p) in d2.iter_mut().zip(points) {
                *d = d.min((p - c).norm_squared());
            }
        }
    }
    let m = centres.len();
    let mut labels: Vec<usize> = points.iter().map(|p| nearest(p, &centres).0).collect();
    let mut iterations = 0;
    while iterations < max_iterations && m > 0 {
        iterations += 1;
        let mut sums = vec![Vector3::zeros(); m];
        let mut counts = vec![0usize; m];
        for (p, &l) in points.iter().zip(&labels) {
            sums[l] += p;
            counts[l] += 1;
        }
        for c in 0..m {
            if counts[c] > 0 {
                centres[c] = sums[c] / counts[c] as f64;
            }
        }
        let mut changed = false;
        for (p, l) in points.iter().zip(labels.iter_mut()) {
            let (c, _) = nearest(p, &centres);
            if c != *l {
                *l = c;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // Final centres are the means of the final labels.
    let mut sums = vec![Vector3::zeros(); m];
    let mut sizes = vec![0usize; m];
    for (p, &l) in points.iter().zip(&labels) {
        sums[l] += p;
        sizes[l] += 1;
    }
    for c in 0..m {
        if sizes[c] > 0 {
            centres[c] = sums[c] / sizes[c] as f64;
        }
    }
    let mut sse = vec![0.0; m];
    for (p, &l) in points.iter().zip(&labels) {
        sse[l] += (p - centres[l]).norm_squared();
    }
    KMeans {
        centres,
        labels,
        sizes,
        sse,
        iterations,
    }
}

/// The mean rotation of `rotations`: the unit quaternion maximising
/// `Σ (qᵢ · q)²`, i.e. the principal eigenvector of `Σ qᵢ qᵢᵀ` (Markley et
/// al., "Averaging quaternions", 2007). Blind to the sign of each `qᵢ`; the
/// result is the chordal L2 mean. Returned with the sign nearest the first
/// input. `None` for an empty slice.
pub fn mean_rotation(rotations: &[UnitQuaternion<f64>]) -> Option<UnitQuaternion<f64>> {
    let first = rotations.first()?;
    if rotations.len() == 1 {
        return Some(*first);
    }
    let mut m = Matrix4::zeros();
    for q in rotations {
        m += q.coords * q.coords.transpose();
    }
    let eig = SymmetricEigen::new(m);
    let imax = eig.eigenvalues.imax();
    let mut v = eig.eigenvectors.column(imax).into_owned();
    if v.dot(&first.coords) < 0.0 {
        v = -v;
    }
    let norm = v.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Some(*first);
    }
    Some(UnitQuaternion::new_normalize(nalgebra::Quaternion::from(v)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn blobs() -> Vec<Vector3<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut pts = Vec::new();
        for _ in 0..20 {
            pts.push(Vector3::new(
                rng.random_range(-0.01..0.01),
                rng.random_range(-0.01..0.01),
                0.0,
            ));
        }
        for _ in 0..6 {
            pts.push(Vector3::new(1.0 + rng.random_range(-0.01..0.01), 0.0, 0.0));
        }
        pts.push(Vector3::new(0.0, 5.0, 0.0));
        pts
    }

    #[test]
    fn finds_the_populated_cluster_and_ignores_outliers() {
        let pts = blobs();
        for seed in 0..20 {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let km = kmeans(&pts, 3, 100, &mut rng);
            let c = km.largest().unwrap();
            assert_eq!(km.sizes[c], 20, "seed {seed}: {:?}", km.sizes);
            assert!(km.centres[c].norm() < 0.01);
            assert_eq!(km.sizes.iter().sum::<usize>(), pts.len());
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let pts = blobs();
        let a = kmeans(&pts, 2, 100, &mut Xoshiro256PlusPlus::seed_from_u64(11));
        let b = kmeans(&pts, 2, 100, &mut Xoshiro256PlusPlus::seed_from_u64(11));
        assert_eq!(a, b);
    }

    #[test]
    fn degenerate_inputs() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
        let km = kmeans(&[], 3, 10, &mut rng);
        assert!(km.centres.is_empty() && km.largest().is_none());
        // Identical points: one centre, not three.
        let same = vec![Vector3::new(1.0, 2.0, 3.0); 5];
        let km = kmeans(&same, 3, 10, &mut rng);
        assert_eq!(km.sizes, vec![5]);
        // Fewer points than k.
        let two = vec![Vector3::zeros(), Vector3::x()];
        let km = kmeans(&two, 3, 10, &mut rng);
        assert_eq!(km.sizes, vec![1, 1]);
        assert!(km.largest().is_some());
    }

    #[test]
    fn mean_rotation_of_symmetric_spread_and_signs() {
        let base = UnitQuaternion::from_euler_angles(0.3, -0.2, 2.0);
        let d = 0.2;
        let qs: Vec<_> = [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()]
            .iter()
            .map(|a| base * UnitQuaternion::from_scaled_axis(a * d))
            .collect();
        let m = mean_rotation(&qs).unwrap();
        assert!(m.angle_to(&base) < 1e-9);
        // Flipping the sign of some quaternions changes nothing.
        let flipped: Vec<_> = qs
            .iter()
            .enumerate()
            .map(|(i, q)| {
                if i % 2 == 0 {
                    UnitQuaternion::new_unchecked(-q.into_inner())
                } else {
                    *q
                }
            })
            .collect();
        assert!(mean_rotation(&flipped).unwrap().angle_to(&base) < 1e-9);
        assert!(mean_rotation(&[]).is_none());
    }
}
