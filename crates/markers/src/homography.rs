//! Plane-to-plane homographies from four point pairs.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// A 3x3 homography `x' ~ H x` between two planes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(pub Matrix3<f64>);

impl Homography {
    /// The homography taking `from[i]` to `to[i]` (`h33 = 1`); `None` when
    /// the points are degenerate (three collinear).
    pub fn from_4(from: &[[f64; 2]; 4], to: &[[f64; 2]; 4]) -> Option<Self> {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SVector::<f64, 8>::zeros();
        for i in 0..4 {
            let [x, y] = from[i];
            let [u, v] = to[i];
            let r = 2 * i;
            a.row_mut(r)
                .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
            a.row_mut(r + 1)
                .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
            b[r] = u;
            b[r + 1] = v;
        }
        let h = a.lu().solve(&b)?;
        let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
        m.iter().all(|v| v.is_finite()).then_some(Homography(m))
    }

    /// Map a point.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let q = self.0 * Vector3::new(p[0], p[1], 1.0);
        [q.x / q.z, q.y / q.z]
    }

    /// The inverse mapping (`None` if singular).
    pub fn inverse(&self) -> Option<Self> {
        self.0.try_inverse().map(Homography)
    }
}
