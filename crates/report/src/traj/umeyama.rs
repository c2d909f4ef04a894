//! Umeyama alignment, SE(3) or Sim(3) (evo/core/geometry.py).

use super::*;

/// A similarity transform `x -> scale · rotation · x + translation` that
/// maps the estimate onto the reference.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Alignment {
    /// SE(3) or Sim(3).
    pub mode: AlignMode,
    /// The rotation, row-major.
    #[serde(serialize_with = "ser_matrix3")]
    pub rotation: Matrix3<f64>,
    /// The translation, metres.
    #[serde(serialize_with = "ser_vector3")]
    pub translation_m: Vector3<f64>,
    /// The scale (1 for SE(3)).
    pub scale: f64,
    /// Pose pairs it was estimated from.
    pub n_pairs: usize,
}

fn ser_matrix3<S: serde::Serializer>(m: &Matrix3<f64>, s: S) -> Result<S::Ok, S::Error> {
    let rows: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
    serde::Serialize::serialize(&rows, s)
}

fn ser_vector3<S: serde::Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[v.x, v.y, v.z], s)
}

impl Alignment {
    /// Apply to a pose as evo's `PosePath3D.align` does: scale the
    /// position, then left-multiply by `(rotation, translation)`, so the
    /// position becomes `R·(s·t) + t_a` and the orientation `R·R_p`.
    pub fn apply(&self, pose: &Pose) -> Pose {
        let r =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        let t = self.rotation * (self.scale * pose.translation.vector) + self.translation_m;
        Pose::from_parts(t.into(), r * pose.rotation)
    }

    /// The rotation as an axis (unit) and angle in degrees; `None` for the
    /// identity.
    pub fn axis_angle_deg(&self) -> Option<([f64; 3], f64)> {
        let r = Rotation3::from_matrix_unchecked(self.rotation);
        r.axis_angle()
            .map(|(a, ang)| ([a.x, a.y, a.z], ang.to_degrees()))
    }
}

/// The least-squares similarity that maps the points `from` onto `to`
/// (Umeyama, IEEE PAMI 1991), as evo's `umeyama_alignment` computes it
/// (evo/core/geometry.py): centroids (eq. 34-35), the variance of `from`
/// (eq. 36), the covariance `1/n Σ (y-ȳ)(x-x̄)ᵀ` (eq. 38), its SVD
/// `U D Vᵀ`, `S = diag(1, 1, ±1)` for a proper rotation (eq. 43),
/// `R = U S Vᵀ` (eq. 40), `c = tr(D S) / σ²ₓ` with scale (eq. 42), else 1,
/// and `t = ȳ - c R x̄` (eq. 41).
///
/// Fails with fewer than [`MIN_POSES_FOR_ALIGNMENT`] points, or when fewer
/// than two singular values exceed machine epsilon (evo's rank test).
pub fn umeyama(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    mode: AlignMode,
) -> Result<Alignment, TrajEvalError> {
    let n = from.len().min(to.len());
    if from.len() != to.len() {
        return Err(TrajEvalError::InvalidConfig(format!(
            "Umeyama alignment needs as many points in both sets, not {} and {}",
            from.len(),
            to.len()
        )));
    }
    if mode == AlignMode::None {
        return Ok(Alignment {
            mode,
            rotation: Matrix3::identity(),
            translation_m: Vector3::zeros(),
            scale: 1.0,
            n_pairs: n,
        });
    }
    if n < MIN_POSES_FOR_ALIGNMENT {
        return Err(TrajEvalError::TooFewForAlignment { mode, n });
    }
    let nf = n as f64;
    let mean_x = from.iter().sum::<Vector3<f64>>() / nf;
    let mean_y = to.iter().sum::<Vector3<f64>>() / nf;
    let sigma_x = from
        .iter()
        .map(|x| (x - mean_x).norm_squared())
        .sum::<f64>()
        / nf;
    let mut outer = Matrix3::<f64>::zeros();
    for (x, y) in from.iter().zip(to) {
        outer += (y - mean_y) * (x - mean_x).transpose();
    }
    let cov = outer / nf;
    // The general (Golub-Kahan) SVD, as LAPACK's; nalgebra's fixed-size
    // 3x3 SVD goes through the eigenvectors of CᵀC, which loses precision.
    let svd = DMatrix::from_column_slice(3, 3, cov.as_slice()).svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(TrajEvalError::Degenerate { mode, n });
    };
    let d = svd.singular_values;
    if d.iter().filter(|s| **s > f64::EPSILON).count() < 2 {
        return Err(TrajEvalError::Degenerate { mode, n });
    }
    let u = Matrix3::from_fn(|r, c| u[(r, c)]);
    let v_t = Matrix3::from_fn(|r, c| v_t[(r, c)]);
    // Singular values come sorted in descending order: flip the last.
    let mut s = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        s.z = -1.0;
    }
    let rotation = u * Matrix3::from_diagonal(&s) * v_t;
    let scale = if mode == AlignMode::Sim3 {
        (d[0] * s.x + d[1] * s.y + d[2] * s.z) / sigma_x
    } else {
        1.0
    };
    let translation_m = mean_y - scale * (rotation * mean_x);
    Ok(Alignment {
        mode,
        rotation,
        translation_m,
        scale,
        n_pairs: n,
    })
}
