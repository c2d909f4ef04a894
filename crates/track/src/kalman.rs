//! The constant-velocity Kalman filter (eqs. 1-7) and the Rauch-Tung-Striebel
//! smoother (eqs. 8-9), written once for positions and for orientations.
//!
//! The state of a step is a 3-vector `r` and its rate `ṙ` (eq. 1), with
//! `F = [I dt·I; 0 I]` (eq. 6) and `H = [I 0]` (eq. 7). `r` lives in a local
//! chart around a reference value of the step: for positions the chart is
//! `p = ref + r`, exact and linear; for orientations it is
//! `R = ref · exp(r)`, the rotation vector relative to a running reference.
//! After each prediction the reference moves to the predicted value
//! (`ref_k = ref_{k-1} ⊞ r⁻`), so `r` stays near zero, where the rotation
//! vector is nearly linear and never wraps; the state and covariance are
//! carried over by the right Jacobian of SO(3). The measurement is the
//! rotation vector of the measured orientation relative to that reference
//! (an innovation, under π for any plausible step). For positions the same
//! re-basing is an exact change of origin, so one code path serves both: a
//! linear Kalman filter for positions, a multiplicative (error-state) one for
//! orientations.
//!
//! The process noise is the continuous white-acceleration model with
//! spectral density `q`: `Q = q [dt³/3 I, dt²/2 I; dt²/2 I, dt I]`; the paper
//! leaves `Q` open. The measurement noise is `R = σ² I`, or each
//! measurement's own covariance (a joint PnP's, [`filter_smooth_cov`]).

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};

type V6 = Vector6<f64>;
type M6 = Matrix6<f64>;

/// A space the filter runs in, through a local chart `value = reference ⊞ r`.
pub(crate) trait Chart: Copy {
    /// `self ⊞ r`.
    fn plus(&self, r: &Vector3<f64>) -> Self;
    /// `r` with `reference ⊞ r = self`.
    fn minus(&self, reference: &Self) -> Vector3<f64>;
    /// `∂(a ⊞ (r + δ)) ⊟ (a ⊞ r) / ∂δ`: identity for vectors, the right
    /// Jacobian of SO(3) for rotations.
    fn jacobian(r: &Vector3<f64>) -> Matrix3<f64>;
}

impl Chart for Vector3<f64> {
    fn plus(&self, r: &Vector3<f64>) -> Self {
        self + r
    }
    fn minus(&self, reference: &Self) -> Vector3<f64> {
        self - reference
    }
    fn jacobian(_: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::identity()
    }
}

impl Chart for UnitQuaternion<f64> {
    fn plus(&self, r: &Vector3<f64>) -> Self {
        self * UnitQuaternion::from_scaled_axis(*r)
    }
    fn minus(&self, reference: &Self) -> Vector3<f64> {
        (reference.inverse() * self).scaled_axis()
    }
    fn jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
        right_jacobian(r)
    }
}

/// The right Jacobian of SO(3): `exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ)`.
pub(crate) fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = phi.cross_matrix();
    if theta < 1e-5 {
        return Matrix3::identity() - k * 0.5 + k * k / 6.0;
    }
    let t2 = theta * theta;
    Matrix3::identity() - k * ((1.0 - theta.cos()) / t2)
        + k * k * ((theta - theta.sin()) / (t2 * theta))
}

/// Eq. 6.
pub(crate) fn transition(dt: f64) -> M6 {
    let mut f = M6::identity();
    for i in 0..3 {
        f[(i, i + 3)] = dt;
    }
    f
}

/// White-acceleration process noise over `dt` for spectral density `psd`.
pub(crate) fn process_noise(dt: f64, psd: f64) -> M6 {
    let mut q = M6::zeros();
    for i in 0..3 {
        q[(i, i)] = psd * dt.powi(3) / 3.0;
        q[(i, i + 3)] = psd * dt.powi(2) / 2.0;
        q[(i + 3, i)] = psd * dt.powi(2) / 2.0;
        q[(i + 3, i + 3)] = psd * dt;
    }
    q
}

/// Eqs. 2-4 with `H = [I 0]` and the measurement covariance `r`,
/// covariance in Joseph form (stays symmetric positive definite).
fn update(x: &V6, p: &M6, z: &Vector3<f64>, r: &Matrix3<f64>) -> (V6, M6) {
    let r = *r;
    let s = p.fixed_view::<3, 3>(0, 0) + r;
    let Some(s_inv) = s.try_inverse() else {
        return (*x, *p);
    };
    let innovation = z - x.fixed_rows::<3>(0);
    let k = p.fixed_view::<6, 3>(0, 0) * s_inv;
    let x_new = x + k * innovation;
    let mut kh = M6::zeros();
    kh.fixed_view_mut::<6, 3>(0, 0).copy_from(&k);
    let i_kh = M6::identity() - kh;
    let p_new = i_kh * p * i_kh.transpose() + k * r * k.transpose();
    (x_new, (p_new + p_new.transpose()) * 0.5)
}

fn block_diag(j: &Matrix3<f64>) -> M6 {
    let mut m = M6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(j);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(j);
    m
}

/// The filter's settings for one space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Noise {
    /// White-acceleration spectral density `q`.
    pub psd: f64,
    /// Measurement variance `σ²` per axis.
    pub measurement_var: f64,
    /// Variance of the initial rate per axis.
    pub initial_rate_var: f64,
}

/// One step's estimate: the value, its rate in the step's chart (for
/// positions the velocity; for rotations about the body angular velocity)
/// and the 6x6 covariance of `[r, ṙ]` in that chart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Estimate<S> {
    pub value: S,
    pub rate: Vector3<f64>,
    pub covariance: M6,
}

/// `(filtered, smoothed)` estimates, one per step.
pub(crate) type FilteredAndSmoothed<S> = (Vec<Estimate<S>>, Vec<Estimate<S>>);

/// Forward filter and RTS smoother over `times` (strictly increasing) with
/// measurements `zs` (the first must be present), each with `noise`'s
/// variance. Returns `(filtered, smoothed)`, one estimate per time, or
/// `None` when the inputs do not fit.
#[cfg(test)]
pub(crate) fn filter_smooth<S: Chart>(
    times: &[f64],
    zs: &[Option<S>],
    noise: &Noise,
) -> Option<FilteredAndSmoothed<S>> {
    let zs: Vec<Option<(S, Matrix3<f64>)>> = zs
        .iter()
        .map(|z| z.map(|z| (z, Matrix3::identity() * noise.measurement_var)))
        .collect();
    filter_smooth_cov(times, &zs, noise)
}

/// [`filter_smooth`] with each measurement's own covariance `R` (the
/// first one's is the initial state's).
pub(crate) fn filter_smooth_cov<S: Chart>(
    times: &[f64],
    zs: &[Option<(S, Matrix3<f64>)>],
    noise: &Noise,
) -> Option<FilteredAndSmoothed<S>> {
    let n = times.len();
    if n == 0 || zs.len() != n {
        return None;
    }
    let (z0, var0) = zs[0]?;
    // Per step: reference, prior [in the previous step's chart], posterior
    // [in this step's chart].
    let mut refs: Vec<S> = Vec::with_capacity(n);
    let mut priors: Vec<(V6, M6)> = Vec::with_capacity(n);
    let mut posts: Vec<(V6, M6)> = Vec::with_capacity(n);
    let mut p0 = M6::zeros();
    p0.fixed_view_mut::<3, 3>(0, 0).copy_from(&var0);
    for i in 0..3 {
        p0[(i + 3, i + 3)] = noise.initial_rate_var;
    }

    refs.push(z0);
    priors.push((V6::zeros(), p0));
    posts.push((V6::zeros(), p0));
    for k in 1..n {
        let dt = times[k] - times[k - 1];
        let f = transition(dt);
        let (x, v) = posts[k - 1];
        // Eq. 5 and the prediction F ŝ of eq. 3.
        let x_prior = f * x;
        let p_prior = f * v * f.transpose() + process_noise(dt, noise.psd);
        priors.push((x_prior, p_prior));
        // Move the chart's origin to the prediction.
        let r = x_prior.fixed_rows::<3>(0).into_owned();
        let reference = refs[k - 1].plus(&r);
        let m = block_diag(&S::jacobian(&r));
        let mut x_k = V6::zeros();
        x_k.fixed_rows_mut::<3>(3)
            .copy_from(&(S::jacobian(&r) * x_prior.fixed_rows::<3>(3)));
        let mut p_k = m * p_prior * m.transpose();
        if let Some((z, r)) = zs[k] {
            (x_k, p_k) = update(&x_k, &p_k, &z.minus(&reference), &r);
        }
        refs.push(reference);
        posts.push((x_k, p_k));
    }
    let estimate = |k: usize, (x, p): (V6, M6)| Estimate {
        value: refs[k].plus(&x.fixed_rows::<3>(0).into_owned()),
        rate: x.fixed_rows::<3>(3).into_owned(),
        covariance: p,
    };
    let filtered: Vec<Estimate<S>> = (0..n).map(|k| estimate(k, posts[k])).collect();
    // Eqs. 8-9, with the smoothed covariance P*_k = V_k + C (P*_{k+1} - P⁻_{k+1}) Cᵀ.
    let mut smooth: Vec<(V6, M6)> = posts.clone();
    for k in (0..n.saturating_sub(1)).rev() {
        let (x, v) = posts[k];
        let (x_prior, p_prior) = priors[k + 1];
        // Step k+1's smoothed state in step k's chart.
        let (xs, ps) = smooth[k + 1];
        let rs = xs.fixed_rows::<3>(0).into_owned();
        let value = refs[k + 1].plus(&rs);
        let r = value.minus(&refs[k]);
        let j = S::jacobian(&r)
            .try_inverse()
            .unwrap_or_else(Matrix3::identity)
            * S::jacobian(&rs);
        let mut xs_k = V6::zeros();
        xs_k.fixed_rows_mut::<3>(0).copy_from(&r);
        xs_k.fixed_rows_mut::<3>(3)
            .copy_from(&(j * xs.fixed_rows::<3>(3)));
        let m = block_diag(&j);
        let ps_k = m * ps * m.transpose();
        let dt = times[k + 1] - times[k];
        let f = transition(dt);
        // C_k = V_k Fᵀ P⁻_{k+1}⁻¹  (eq. 8), via Cholesky: Cᵀ = P⁻⁻¹ F V.
        let c = match p_prior.cholesky() {
            Some(ch) => ch.solve(&(f * v)).transpose(),
            None => M6::zeros(),
        };
        let x_s = x + c * (xs_k - x_prior);
        let p_s = v + c * (ps_k - p_prior) * c.transpose();
        smooth[k] = (x_s, (p_s + p_s.transpose()) * 0.5);
    }
    let smoothed = (0..n).map(|k| estimate(k, smooth[k])).collect();
    Some((filtered, smoothed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn hand_computed_first_update() {
        // Two measurements 1 s apart, no process noise, velocity prior
        // variance 1, measurement variance 1: prior at t=1 has position
        // variance 1 + 1 = 2 (eq. 5), gain 2/3 on position and 1/3 on
        // velocity (eq. 2).
        let noise = Noise {
            psd: 0.0,
            measurement_var: 1.0,
            initial_rate_var: 1.0,
        };
        let zs = [Some(Vector3::zeros()), Some(Vector3::new(3.0, 0.0, 0.0))];
        let (f, s) = filter_smooth(&[0.0, 1.0], &zs, &noise).unwrap();
        assert!((f[1].value.x - 2.0).abs() < 1e-12);
        assert!((f[1].rate.x - 1.0).abs() < 1e-12);
        // The smoother's last state is the filter's.
        assert_eq!(f[1], s[1]);
        // With no process noise the smoothed states lie on one line.
        let slope = s[1].value.x - s[0].value.x;
        assert!((slope - s[0].rate.x).abs() < 1e-9, "{:?}", s);
    }

    #[test]
    fn constant_velocity_recovered_exactly_without_noise() {
        let times: Vec<f64> = (0..50)
            .map(|i| 0.1 * i as f64 + 0.01 * (i % 3) as f64)
            .collect();
        let v = Vector3::new(0.3, -0.2, 0.1);
        let zs: Vec<_> = times
            .iter()
            .enumerate()
            .map(|(i, t)| (i % 4 != 2).then(|| Vector3::new(1.0, 2.0, 3.0) + v * *t))
            .collect();
        let noise = Noise {
            psd: 0.1,
            measurement_var: 1e-4,
            initial_rate_var: 1.0,
        };
        let (_, s) = filter_smooth(&times, &zs, &noise).unwrap();
        for (e, t) in s.iter().zip(&times) {
            assert!((e.value - (Vector3::new(1.0, 2.0, 3.0) + v * *t)).norm() < 2e-3);
        }
        assert!((s[25].rate - v).norm() < 1e-2);
    }

    fn rms(e: &[f64]) -> f64 {
        (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
    }

    #[test]
    fn rotation_smoothing_beats_raw_through_full_turns() {
        // Yaw spinning at 1.5 rad/s for 10 s (more than two full turns), with a
        // wobble, measured at 10 Hz with 2 deg of noise per axis.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let noise_dist = Normal::new(0.0, 2f64.to_radians()).unwrap();
        let truth = |t: f64| UnitQuaternion::from_euler_angles(0.2 * (0.7 * t).sin(), 0.1, 1.5 * t);
        let times: Vec<f64> = (0..100).map(|i| 0.1 * i as f64).collect();
        let zs: Vec<_> = times
            .iter()
            .map(|&t| {
                let d = Vector3::from_fn(|_, _| noise_dist.sample(&mut rng));
                Some(truth(t) * UnitQuaternion::from_scaled_axis(d))
            })
            .collect();
        let noise = Noise {
            psd: 0.05,
            measurement_var: 2f64.to_radians().powi(2),
            initial_rate_var: 4.0,
        };
        let (f, s) = filter_smooth(&times, &zs, &noise).unwrap();
        let err = |est: &dyn Fn(usize) -> UnitQuaternion<f64>| -> f64 {
            let e: Vec<f64> = (10..90)
                .map(|i| est(i).angle_to(&truth(times[i])))
                .collect();
            rms(&e).to_degrees()
        };
        let raw = err(&|i| zs[i].unwrap());
        let filt = err(&|i| f[i].value);
        let smooth = err(&|i| s[i].value);
        assert!(
            smooth < 0.6 * raw && smooth < filt,
            "raw {raw} filt {filt} smooth {smooth}"
        );
        // The rate in the chart is the body rate: about 1.5 rad/s total.
        assert!((s[50].rate.norm() - 1.5).abs() < 0.1, "{}", s[50].rate);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let phi = Vector3::new(0.4, -1.1, 0.7);
        let j = right_jacobian(&phi);
        let base = UnitQuaternion::from_scaled_axis(phi);
        for a in 0..3 {
            let mut d = Vector3::zeros();
            d[a] = 1e-6;
            let moved = UnitQuaternion::from_scaled_axis(phi + d);
            let col = (base.inverse() * moved).scaled_axis() / 1e-6;
            assert!((col - j.column(a)).norm() < 1e-5);
        }
        assert!((right_jacobian(&Vector3::zeros()) - Matrix3::identity()).norm() < 1e-15);
    }

    #[test]
    fn needs_a_first_measurement() {
        let noise = Noise {
            psd: 1.0,
            measurement_var: 1.0,
            initial_rate_var: 1.0,
        };
        assert!(filter_smooth::<Vector3<f64>>(&[0.0], &[None], &noise).is_none());
        assert!(filter_smooth::<Vector3<f64>>(&[], &[], &noise).is_none());
    }
}
