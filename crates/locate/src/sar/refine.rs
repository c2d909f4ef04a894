//! Step 3 of [`super`]: Levenberg-Marquardt over the position and the
//! offsets (one per offset group: per channel, or one for the channels
//! whose reader offsets are known) on the wrapped phase residuals, with a
//! robust loss.

use nalgebra::{Matrix3, Vector3};

use super::{ReadSet, SarConfig, wrap};
use crate::steps::Region;

/// The loss on a wrapped phase residual `r` (scaled phase, rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhaseLoss {
    /// `2 (1 − cos r)`: the negative log-likelihood of von Mises phase
    /// noise, so the optimum is the hologram's maximum; bounded (a read
    /// half a cycle off costs 4, like a 2 rad Gaussian residual) and smooth
    /// across the wrap. IRLS weight `sin r / r`.
    VonMises,
    /// Huber with this threshold, rad: quadratic, then linear.
    Huber(f64),
}

impl PhaseLoss {
    /// The IRLS weight at `r`.
    pub(super) fn weight(self, r: f64) -> f64 {
        match self {
            PhaseLoss::VonMises => {
                if r.abs() < 1e-6 {
                    1.0
                } else {
                    (r.sin() / r).max(0.0)
                }
            }
            PhaseLoss::Huber(delta) => huber(r, delta).0,
        }
    }

    /// The loss at `r`.
    pub(super) fn value(self, r: f64) -> f64 {
        match self {
            PhaseLoss::VonMises => 2.0 * (1.0 - r.cos()),
            PhaseLoss::Huber(delta) => huber(r, delta).1,
        }
    }
}

/// Huber weight (IRLS) and loss.
fn huber(r: f64, delta: f64) -> (f64, f64) {
    let a = r.abs();
    if a <= delta {
        (1.0, 0.5 * r * r)
    } else {
        (delta / a, delta * (a - 0.5 * delta))
    }
}

/// Outcome of the refinement.
pub(super) struct Fit {
    pub(super) position: Vector3<f64>,
    /// Offsets `c_g` per offset group, rad.
    pub(super) offsets: Vec<f64>,
    pub(super) sigma: Option<Vector3<f64>>,
}

/// Normal equations of the refinement at `(x, c)`, with the per-group
/// offsets kept apart for a Schur complement: every read touches the free
/// position axes and one offset.
pub(super) struct Normal {
    axx: Matrix3<f64>,
    gx: Vector3<f64>,
    pub(super) axc: Vec<Vector3<f64>>,
    pub(super) acc: Vec<f64>,
    gc: Vec<f64>,
    pub(super) wr2: f64,
}

impl Normal {
    pub(super) fn build(
        set: &ReadSet,
        s: f64,
        x: &Vector3<f64>,
        c: &[f64],
        mask: &Vector3<f64>,
        loss: PhaseLoss,
    ) -> Normal {
        Flat::new(set, s).normal(x, c, mask, loss, &mut Scratch::default())
    }

    /// Position block of the Schur complement, damped by `mu`; fixed axes
    /// get an identity row so their step is zero.
    pub(super) fn reduced(
        &self,
        mu: f64,
        mask: &Vector3<f64>,
    ) -> (Matrix3<f64>, Vector3<f64>, Vec<f64>) {
        let mut m = self.axx;
        for a in 0..3 {
            m[(a, a)] += mu * self.axx[(a, a)] + 1e-12;
        }
        let acc: Vec<f64> = self.acc.iter().map(|v| v * (1.0 + mu) + 1e-12).collect();
        let mut rhs = -self.gx;
        for ((axc, gc), a) in self.axc.iter().zip(&self.gc).zip(&acc) {
            m -= axc * axc.transpose() / *a;
            rhs += axc * (gc / a);
        }
        for a in 0..3 {
            if mask[a] == 0.0 {
                for b in 0..3 {
                    m[(a, b)] = 0.0;
                    m[(b, a)] = 0.0;
                }
                m[(a, a)] = 1.0;
                rhs[a] = 0.0;
            }
        }
        (m, rhs, acc)
    }
}

/// The reads of a [`ReadSet`] as flat per-read arrays for the
/// refinement's inner loops: every per-read quantity (range, wrapped
/// residual, its sine and cosine, the loss, the IRLS weight, the Jacobian)
/// is computed over contiguous `f64` slices in loops without calls, which
/// the compiler vectorizes, with [`sin_cos_pi`] instead of libm (which
/// cannot be vectorized and was a fifth of a store run); the sums per
/// offset group follow in a second, scalar pass. The loops run through
/// [`pulp::Arch::dispatch`] like [`super::batch`]: the same IEEE operations
/// lane by lane on every instruction set, so the same result.
pub(super) struct Flat {
    px: Vec<f64>,
    py: Vec<f64>,
    pz: Vec<f64>,
    phase: Vec<f64>,
    w: Vec<f64>,
    /// `s · k` of the read's channel.
    sk: Vec<f64>,
    /// The read's offset group.
    g: Vec<usize>,
    n_groups: usize,
}

/// Per-read buffers of [`Flat`], reused between calls.
#[derive(Default)]
pub(super) struct Scratch {
    cg: Vec<f64>,
    d: Vec<f64>,
    res: Vec<f64>,
    val: Vec<f64>,
    wt: Vec<f64>,
    jx: Vec<f64>,
    jy: Vec<f64>,
    jz: Vec<f64>,
}

impl Flat {
    pub(super) fn new(set: &ReadSet, s: f64) -> Flat {
        let n = set.len();
        let mut f = Flat {
            px: Vec::with_capacity(n),
            py: Vec::with_capacity(n),
            pz: Vec::with_capacity(n),
            phase: Vec::with_capacity(n),
            w: Vec::with_capacity(n),
            sk: Vec::with_capacity(n),
            g: Vec::with_capacity(n),
            n_groups: set.n_groups,
        };
        for (ch, r) in set.ranges.iter().enumerate() {
            for i in r.clone() {
                f.px.push(set.pos[i].x);
                f.py.push(set.pos[i].y);
                f.pz.push(set.pos[i].z);
                f.phase.push(set.phase[i]);
                f.w.push(set.w[i]);
                f.sk.push(s * set.k[ch]);
                f.g.push(set.group[ch]);
            }
        }
        f
    }

    /// Ranges `d` and wrapped residuals `res` at `(x, c)` into `sc`.
    fn residuals(&self, x: &Vector3<f64>, c: &[f64], sc: &mut Scratch) {
        let n = self.phase.len();
        sc.cg.clear();
        sc.cg.extend(self.g.iter().map(|&g| c[g]));
        sc.d.resize(n, 0.0);
        sc.res.resize(n, 0.0);
        let (xx, xy, xz) = (x.x, x.y, x.z);
        pulp::Arch::new().dispatch(Residuals {
            f: self,
            x: [xx, xy, xz],
            cg: &sc.cg,
            d: &mut sc.d,
            res: &mut sc.res,
        });
    }

    /// `Σ w ρ(r)`, the refinement's cost.
    pub(super) fn cost(
        &self,
        x: &Vector3<f64>,
        c: &[f64],
        loss: PhaseLoss,
        sc: &mut Scratch,
    ) -> f64 {
        self.residuals(x, c, sc);
        match loss {
            PhaseLoss::VonMises => {
                sc.val.resize(self.phase.len(), 0.0);
                pulp::Arch::new().dispatch(VonMisesCost {
                    res: &sc.res,
                    w: &self.w,
                    out: &mut sc.val,
                });
                sc.val.iter().sum()
            }
            PhaseLoss::Huber(_) => sc
                .res
                .iter()
                .zip(&self.w)
                .map(|(r, w)| w * loss.value(*r))
                .sum(),
        }
    }

    /// The normal equations at `(x, c)` ([`Normal`]).
    pub(super) fn normal(
        &self,
        x: &Vector3<f64>,
        c: &[f64],
        mask: &Vector3<f64>,
        loss: PhaseLoss,
        sc: &mut Scratch,
    ) -> Normal {
        self.residuals(x, c, sc);
        let n = self.phase.len();
        sc.wt.resize(n, 0.0);
        sc.jx.resize(n, 0.0);
        sc.jy.resize(n, 0.0);
        sc.jz.resize(n, 0.0);
        match loss {
            PhaseLoss::VonMises => pulp::Arch::new().dispatch(VonMisesWeight {
                res: &sc.res,
                w: &self.w,
                out: &mut sc.wt,
            }),
            PhaseLoss::Huber(delta) => {
                for ((o, r), w) in sc.wt.iter_mut().zip(&sc.res).zip(&self.w) {
                    *o = huber(*r, delta).0 * w;
                }
            }
        }
        pulp::Arch::new().dispatch(Jacobian {
            f: self,
            x: [x.x, x.y, x.z],
            mask: [mask.x, mask.y, mask.z],
            d: &sc.d,
            jx: &mut sc.jx,
            jy: &mut sc.jy,
            jz: &mut sc.jz,
        });
        let mut out = Normal {
            axx: Matrix3::zeros(),
            gx: Vector3::zeros(),
            axc: vec![Vector3::zeros(); self.n_groups],
            acc: vec![0.0; self.n_groups],
            gc: vec![0.0; self.n_groups],
            wr2: 0.0,
        };
        let (mut sxx, mut sxy, mut sxz, mut syy, mut syz, mut szz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut gx, mut gy, mut gz) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (w, r) = (sc.wt[i], sc.res[i]);
            let (a, b, e) = (sc.jx[i], sc.jy[i], sc.jz[i]);
            let (wa, wb, we) = (w * a, w * b, w * e);
            sxx += wa * a;
            sxy += wa * b;
            sxz += wa * e;
            syy += wb * b;
            syz += wb * e;
            szz += we * e;
            gx += wa * r;
            gy += wb * r;
            gz += we * r;
            out.wr2 += w * r * r;
            let g = self.g[i];
            out.axc[g] -= Vector3::new(wa, wb, we);
            out.acc[g] += w;
            out.gc[g] -= w * r;
        }
        out.axx = Matrix3::new(sxx, sxy, sxz, sxy, syy, syz, sxz, syz, szz);
        out.gx = Vector3::new(gx, gy, gz);
        out
    }
}

/// [`Flat::residuals`]'s loop, for [`pulp::Arch::dispatch`].
struct Residuals<'a> {
    f: &'a Flat,
    x: [f64; 3],
    cg: &'a [f64],
    d: &'a mut [f64],
    res: &'a mut [f64],
}

impl pulp::WithSimd for Residuals<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let f = self.f;
        let [x, y, z] = self.x;
        for i in 0..self.d.len().min(f.px.len()) {
            let (dx, dy, dz) = (x - f.px[i], y - f.py[i], z - f.pz[i]);
            let d = (dx * dx + dy * dy + dz * dz).sqrt();
            self.d[i] = d;
            self.res[i] = wrap(f.phase[i] - f.sk[i] * d - self.cg[i]);
        }
    }
}

/// The von Mises loss `w · 2 (1 − cos r)` per read.
struct VonMisesCost<'a> {
    res: &'a [f64],
    w: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for VonMisesCost<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for ((o, r), w) in self.out.iter_mut().zip(self.res).zip(self.w) {
            *o = w * 2.0 * (1.0 - sin_cos_pi(*r).1);
        }
    }
}

/// The von Mises IRLS weight `w · sin r / r` (1 at `r → 0`, never below
/// 0) per read.
struct VonMisesWeight<'a> {
    res: &'a [f64],
    w: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for VonMisesWeight<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for ((o, r), w) in self.out.iter_mut().zip(self.res).zip(self.w) {
            let sn = sin_cos_pi(*r).0;
            let v = if r.abs() < 1e-6 { 1.0 } else { sn / r };
            *o = w * v.max(0.0);
        }
    }
}

/// The position Jacobian `(x − p) · (−s k / d)`, masked, per read.
struct Jacobian<'a> {
    f: &'a Flat,
    x: [f64; 3],
    mask: [f64; 3],
    d: &'a [f64],
    jx: &'a mut [f64],
    jy: &'a mut [f64],
    jz: &'a mut [f64],
}

impl pulp::WithSimd for Jacobian<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let f = self.f;
        let [x, y, z] = self.x;
        let [mx, my, mz] = self.mask;
        for i in 0..self.d.len().min(f.px.len()) {
            let q = -f.sk[i] / self.d[i].max(1e-9);
            self.jx[i] = (x - f.px[i]) * q * mx;
            self.jy[i] = (y - f.py[i]) * q * my;
            self.jz[i] = (z - f.pz[i]) * q * mz;
        }
    }
}

/// `(sin a, cos a)` for `a` in `[−π, π]` to about `2e-16`, without a call:
/// the Taylor series of the half angle `h = a / 2` (to `h²¹` and `h²⁰`,
/// whose remainders at `|h| = π/2` are `1.3e-18` and `1.9e-17`, in Horner
/// form), then `sin a = 2 sin h cos h`, `cos a = 1 − 2 sin² h`.
#[inline(always)]
pub(super) fn sin_cos_pi(a: f64) -> (f64, f64) {
    // 1/n! with alternating signs.
    const S: [f64; 10] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 355_687_428_096_000.0,
        -1.0 / 121_645_100_408_832_000.0,
        1.0 / 51_090_942_171_709_440_000.0,
    ];
    const C: [f64; 10] = [
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0,
        -1.0 / 6_402_373_705_728_000.0,
        1.0 / 2_432_902_008_176_640_000.0,
    ];
    let h = 0.5 * a;
    let z = h * h;
    let mut ps = S[9];
    let mut pc = C[9];
    for k in (0..9).rev() {
        ps = ps * z + S[k];
        pc = pc * z + C[k];
    }
    let sh = h + h * z * ps;
    let ch = 1.0 + z * pc;
    (2.0 * sh * ch, 1.0 - 2.0 * sh * sh)
}

/// 1 on the free axes, 0 on the fixed ones (a Jacobian mask).
pub(super) fn axis_mask(free: [bool; 3]) -> Vector3<f64> {
    Vector3::from_fn(|a, _| if free[a] { 1.0 } else { 0.0 })
}

/// Levenberg-Marquardt with IRLS on the robust loss (module doc, step 3).
pub(super) fn refine(
    set: &ReadSet,
    s: f64,
    start: Vector3<f64>,
    free: [bool; 3],
    region: &Region,
    cfg: &SarConfig,
) -> Fit {
    let mask = axis_mask(free);
    let nc = set.n_groups;
    let mut x = start;
    let mut c = set.offsets(s, &x);
    let loss = cfg.loss;
    let flat = Flat::new(set, s);
    let mut scratch = Scratch::default();
    let mut cost = |x: &Vector3<f64>, c: &[f64]| flat.cost(x, c, loss, &mut scratch);

    let mut mu = 1e-3;
    let mut current = cost(&x, &c);
    for _ in 0..cfg.max_iterations {
        let n = flat.normal(&x, &c, &mask, loss, &mut Scratch::default());
        let mut improved = false;
        for _ in 0..12 {
            let (m, rhs, acc) = n.reduced(mu, &mask);
            let Some(dx) = m.lu().solve(&rhs) else {
                mu *= 10.0;
                continue;
            };
            let xn = region.clamp(&(x + dx));
            let cn: Vec<f64> = (0..nc)
                .map(|f| wrap(c[f] + (-n.gc[f] - n.axc[f].dot(&dx)) / acc[f]))
                .collect();
            let new = cost(&xn, &cn);
            if new.is_finite() && new <= current {
                let moved = (xn - x).norm();
                let gain = current - new;
                x = xn;
                c = cn;
                current = new;
                mu = (mu / 3.0).max(1e-12);
                improved = moved > 1e-10 || gain > 1e-12 * current.max(1e-300);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Fit {
        position: x,
        offsets: c,
        sigma: None,
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{PI, TAU};

    use super::*;

    #[test]
    fn sin_cos_pi_is_libm_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for i in -100_000..=100_000 {
            let a = PI * f64::from(i) / 100_000.0;
            let (s, c) = sin_cos_pi(a);
            let (se, ce) = a.sin_cos();
            worst = worst.max((s - se).abs()).max((c - ce).abs());
        }
        assert!(worst < 1e-15, "{worst:e}");
    }

    #[test]
    fn flat_normal_equations_are_the_read_by_read_sums() {
        // A ring of antennas, three channels with their own offsets.
        let mut set = ReadSet::default();
        for f in 0..3u8 {
            let start = set.len();
            for i in 0..40 {
                let t = f64::from(i) * 0.157 + f64::from(f);
                set.pos
                    .push(Vector3::new(t.cos(), t.sin(), 0.1 * f64::from(f)));
                set.bore.push(Vector3::z());
                set.phase.push((f64::from(i) * 0.77).rem_euclid(TAU));
                set.w.push(0.5 + 0.01 * f64::from(i));
            }
            set.total_w += set.w[start..].iter().sum::<f64>();
            set.ranges.push(start..set.len());
            set.k.push(38.0 + f64::from(f));
            set.group.push(usize::from(f));
        }
        set.n_groups = 3;
        let x = Vector3::new(0.2, -0.1, 0.4);
        let c = [0.3, -2.0, 1.1];
        let mask = Vector3::new(1.0, 1.0, 0.0);
        for loss in [PhaseLoss::VonMises, PhaseLoss::Huber(0.5)] {
            let flat = Flat::new(&set, -1.0);
            let n = flat.normal(&x, &c, &mask, loss, &mut Scratch::default());
            let cost = flat.cost(&x, &c, loss, &mut Scratch::default());
            // Read by read, with libm.
            let (mut axx, mut gx, mut wr2, mut want) =
                (Matrix3::zeros(), Vector3::zeros(), 0.0, 0.0);
            let mut acc = [0.0; 3];
            for (f, r) in set.ranges.iter().enumerate() {
                for i in r.clone() {
                    let v = x - set.pos[i];
                    let d = v.norm();
                    let res = wrap(set.phase[i] - -set.k[f] * d - c[f]);
                    let w = loss.weight(res) * set.w[i];
                    let j = (v * (set.k[f] / d)).component_mul(&mask);
                    axx += (w * j) * j.transpose();
                    gx += (w * res) * j;
                    wr2 += w * res * res;
                    acc[f] += w;
                    want += set.w[i] * loss.value(res);
                }
            }
            assert!((n.axx - axx).norm() <= 1e-12 * axx.norm(), "{loss:?}");
            assert!((n.gx - gx).norm() <= 1e-12 * gx.norm().max(1.0), "{loss:?}");
            assert!((n.wr2 - wr2).abs() <= 1e-12 * wr2, "{loss:?}");
            assert!(
                n.acc
                    .iter()
                    .zip(&acc)
                    .all(|(a, b)| (a - b).abs() <= 1e-12 * b)
            );
            assert!(
                (cost - want).abs() <= 1e-12 * want,
                "{loss:?}: {cost} vs {want}"
            );
        }
    }

    #[test]
    fn huber_is_quadratic_then_linear() {
        let (w, l) = huber(0.2, 0.5);
        assert!((w - 1.0).abs() < 1e-15 && (l - 0.02).abs() < 1e-15);
        let (w, l) = huber(2.0, 0.5);
        assert!((w - 0.25).abs() < 1e-12 && (l - 0.875).abs() < 1e-12);
    }
}
