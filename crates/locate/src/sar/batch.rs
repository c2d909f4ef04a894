//! The coarse hologram of step 4 of [`super`] over many points at once.
//!
//! [`ReadSet::hologram_fast`] walks the reads once per point, in `f64`,
//! with a `hypot` (a libm call) per channel. The grid searches evaluate it
//! at tens of thousands of points, so here the reads are laid out once as
//! `f32` arrays (positions relative to an origin near the points, so the
//! ranges keep their precision) and every read is applied to a block of
//! [`BLOCK`] points in a loop without branches or calls, which the compiler
//! vectorizes (baseline SSE2: four lanes). The arithmetic is that of
//! `hologram_fast`: the same polynomial `sin_cos` after the same reduction
//! to `[−π, π]`, in single precision; the ranges are computed to about
//! 1 µm and the phase to about `3e-5` rad, so `H` agrees with
//! `hologram_fast` to about `1e-5` (checked by a test below).
//!
//! The loops over points are run through [`pulp::Arch::dispatch`]
//! ([`Kernel::eval_points`]): the same code,
//! compiled a second time with AVX2 and FMA enabled and chosen at run time
//! when the CPU has them, so it vectorizes eight lanes wide instead of
//! four. The operations are the same IEEE single-precision ones lane by
//! lane (no fused multiply-add is formed: Rust does not contract `a * b + c`),
//! so both paths give bit-identical values (a test below compares them).

use nalgebra::Vector3;

use super::ReadSet;

/// Points evaluated together.
pub(super) const BLOCK: usize = 64;

/// One group of reads that share an unknown phase offset (a channel, or
/// the channels whose reader offsets are known): `H` sums the magnitudes
/// of the groups' coherent sums.
#[derive(Clone, Debug)]
struct Group {
    start: usize,
    end: usize,
}

/// The reads of a [`ReadSet`] for [`Kernel::eval`], with sign `s`.
#[derive(Clone, Debug)]
pub(super) struct Kernel {
    /// Origin of the `f32` coordinates, world frame, m.
    origin: Vector3<f64>,
    px: Vec<f32>,
    py: Vec<f32>,
    pz: Vec<f32>,
    phase: Vec<f32>,
    w: Vec<f32>,
    /// `s · k` per read, rad/m.
    sk: Vec<f32>,
    groups: Vec<Group>,
    inv_total_w: f32,
}

impl Kernel {
    /// Lay out `set`'s reads for sign `s`, with coordinates relative to
    /// `origin` (a point near those to be evaluated).
    pub(super) fn new(set: &ReadSet, s: f64, origin: Vector3<f64>) -> Kernel {
        let n = set.len();
        let mut k = Kernel {
            origin,
            px: Vec::with_capacity(n),
            py: Vec::with_capacity(n),
            pz: Vec::with_capacity(n),
            phase: Vec::with_capacity(n),
            w: Vec::with_capacity(n),
            sk: Vec::with_capacity(n),
            groups: Vec::with_capacity(set.ranges.len()),
            inv_total_w: (1.0 / set.total_w.max(1e-300)) as f32,
        };
        // An offset group is a contiguous run of channels.
        for (_, chans) in set.groups() {
            let start = k.phase.len();
            for f in chans {
                for i in set.ranges[f].clone() {
                    let p = set.pos[i] - origin;
                    k.px.push(p.x as f32);
                    k.py.push(p.y as f32);
                    k.pz.push(p.z as f32);
                    k.phase.push(set.phase[i] as f32);
                    k.w.push(set.w[i] as f32);
                    k.sk.push((s * set.k[f]) as f32);
                }
            }
            if k.phase.len() > start {
                k.groups.push(Group {
                    start,
                    end: k.phase.len(),
                });
            }
        }
        k
    }

    /// Coordinates of `p` as [`Kernel::eval`] takes them.
    pub(super) fn local(&self, p: &Vector3<f64>) -> [f32; 3] {
        let v = p - self.origin;
        [v.x as f32, v.y as f32, v.z as f32]
    }

    /// `H` at the points `(x[j], y[j], z[j])` (from [`Kernel::local`]) into
    /// `out[j]`, for up to [`BLOCK`] points; unused lanes are ignored.
    #[inline(always)]
    pub(super) fn eval(
        &self,
        x: &[f32; BLOCK],
        y: &[f32; BLOCK],
        z: &[f32; BLOCK],
        out: &mut [f32; BLOCK],
    ) {
        let mut total = [0f32; BLOCK];
        for g in &self.groups {
            let mut re = [0f32; BLOCK];
            let mut im = [0f32; BLOCK];
            for i in g.start..g.end {
                let (px, py, pz) = (self.px[i], self.py[i], self.pz[i]);
                let (ph, sk, w) = (self.phase[i], self.sk[i], self.w[i]);
                for j in 0..BLOCK {
                    let (dx, dy, dz) = (x[j] - px, y[j] - py, z[j] - pz);
                    let d = (dx * dx + dy * dy + dz * dz).sqrt();
                    let (sn, cs) = sin_cos_f32(ph - sk * d);
                    re[j] += w * cs;
                    im[j] += w * sn;
                }
            }
            for j in 0..BLOCK {
                total[j] += (re[j] * re[j] + im[j] * im[j]).sqrt();
            }
        }
        for j in 0..BLOCK {
            out[j] = total[j] * self.inv_total_w;
        }
    }

    /// `H` at every point of `points` (world frame), in order.
    pub(super) fn eval_points(&self, points: &[Vector3<f64>]) -> Vec<f64> {
        pulp::Arch::new().dispatch(Points {
            kernel: self,
            points,
        })
    }

    /// [`Kernel::eval_points`] on the build's baseline instruction set (no
    /// run-time dispatch): the reference of the dispatch test.
    #[cfg(test)]
    fn eval_points_baseline(&self, points: &[Vector3<f64>]) -> Vec<f64> {
        self.eval_points_inline(points)
    }

    #[inline(always)]
    fn eval_points_inline(&self, points: &[Vector3<f64>]) -> Vec<f64> {
        let mut out = Vec::with_capacity(points.len());
        let (mut x, mut y, mut z) = ([0f32; BLOCK], [0f32; BLOCK], [0f32; BLOCK]);
        let mut h = [0f32; BLOCK];
        for chunk in points.chunks(BLOCK) {
            for (j, p) in chunk.iter().enumerate() {
                [x[j], y[j], z[j]] = self.local(p);
            }
            self.eval(&x, &y, &z, &mut h);
            out.extend(h[..chunk.len()].iter().map(|v| f64::from(*v)));
        }
        out
    }
}

/// [`Kernel::eval_points`]'s work, for [`pulp::Arch::dispatch`]: `with_simd`
/// is inlined into a function compiled for the instruction set chosen at
/// run time, and so is everything it calls (all `#[inline(always)]`).
struct Points<'a> {
    kernel: &'a Kernel,
    points: &'a [Vector3<f64>],
}

impl pulp::WithSimd for Points<'_> {
    type Output = Vec<f64>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Vec<f64> {
        self.kernel.eval_points_inline(self.points)
    }
}

/// `(sin a, cos a)` as `hologram_fast`'s `fast_sin_cos`, in `f32`: reduce
/// to `[−π, π]` (round to nearest by the 1.5·2^23 trick, exact for
/// `|a| < 2^21` rad), Taylor series at `a / 2` (to `h⁹` and `h⁸`, in
/// Horner form), double angle.
#[inline(always)]
fn sin_cos_f32(a: f32) -> (f32, f32) {
    const MAGIC: f32 = 12_582_912.0;
    const TAU: f32 = std::f32::consts::TAU;
    const S3: f32 = -1.0 / 6.0;
    const S5: f32 = 1.0 / 120.0;
    const S7: f32 = -1.0 / 5040.0;
    const S9: f32 = 1.0 / 362_880.0;
    const C2: f32 = -0.5;
    const C4: f32 = 1.0 / 24.0;
    const C6: f32 = -1.0 / 720.0;
    const C8: f32 = 1.0 / 40_320.0;
    let turns = (a * (1.0 / TAU) + MAGIC) - MAGIC;
    let t = a - TAU * turns;
    let h = 0.5 * t;
    let h2 = h * h;
    let sh = h * (1.0 + h2 * (S3 + h2 * (S5 + h2 * (S7 + h2 * S9))));
    let ch = 1.0 + h2 * (C2 + h2 * (C4 + h2 * (C6 + h2 * C8)));
    (2.0 * sh * ch, 1.0 - 2.0 * sh * sh)
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{PI, TAU};

    use super::*;

    /// Antennas on two rings around a tag, 8 channels with their own
    /// offsets, phase with a little deterministic noise.
    fn ring_set() -> ReadSet {
        let tag = Vector3::new(0.3, -0.2, 1.1);
        let mut set = ReadSet::default();
        for f in 0..8 {
            let lambda = tagtwin_core::wavelength_m(902.75e6 + 3e6 * f64::from(f));
            let k = 4.0 * PI / lambda;
            let start = set.len();
            for i in 0..40 {
                let a = TAU * f64::from(i) / 40.0 + 0.07 * f64::from(f);
                let p = Vector3::new(1.4 * a.cos(), 1.2 * a.sin(), 0.6 + 0.5 * f64::from(i % 2));
                set.pos.push(p);
                set.bore.push((tag - p).normalize());
                let noise = 0.1 * (13.0 * f64::from(i) + 7.0 * f64::from(f)).sin();
                set.phase
                    .push((k * (tag - p).norm() + 0.9 * f64::from(f) + noise).rem_euclid(TAU));
                let w = 1.0 + 0.5 * f64::from(i % 3);
                set.w.push(w);
                set.total_w += w;
            }
            set.ranges.push(start..set.len());
            set.k.push(k);
        }
        set.group = (0..8).collect();
        set.n_groups = 8;
        set
    }

    #[test]
    fn kernel_agrees_with_hologram_fast() {
        let per_channel = ring_set();
        // Channels sharing offsets (known reader offsets): groups of
        // several channels.
        let mut shared = ring_set();
        shared.group = vec![0, 0, 0, 0, 1, 1, 2, 3];
        shared.n_groups = 4;
        let origin = Vector3::new(-2.0, -2.0, -0.5);
        for (set, s) in [
            (&per_channel, 1.0),
            (&per_channel, -1.0),
            (&shared, 1.0),
            (&shared, -1.0),
        ] {
            let kernel = Kernel::new(set, s, origin);
            // Points over a 4 x 4 x 2.5 m box, and the tag's neighbourhood.
            let mut points: Vec<Vector3<f64>> = (0..700)
                .map(|i| {
                    let u = |m: f64| (f64::from(i) * m).fract();
                    origin + Vector3::new(4.0 * u(0.618), 4.0 * u(0.414), 2.5 * u(0.732))
                })
                .collect();
            points.extend((0..100).map(|i| {
                Vector3::new(0.3, -0.2, 1.1) + Vector3::repeat(0.001 * f64::from(i - 50))
            }));
            let batched = kernel.eval_points(&points);
            let mut worst: f64 = 0.0;
            for (p, b) in points.iter().zip(&batched) {
                worst = worst.max((set.hologram_fast(s, p) - b).abs());
            }
            assert!(worst < 2e-5, "sign {s}: largest difference {worst:.2e}");
            if set.n_groups < 8 {
                // Channels with different offsets in one group: no peak to
                // check, only the agreement above.
                continue;
            }
            let peak = kernel.eval_points(&[Vector3::new(0.3, -0.2, 1.1)])[0];
            assert!(
                if s > 0.0 { peak > 0.95 } else { peak < 0.9 },
                "{s}: {peak}"
            );
        }
    }

    #[test]
    fn dispatched_kernel_is_bit_identical_to_baseline() {
        let set = ring_set();
        let origin = Vector3::new(-2.0, -2.0, -0.5);
        for s in [1.0, -1.0] {
            let kernel = Kernel::new(&set, s, origin);
            let points: Vec<Vector3<f64>> = (0..333)
                .map(|i| {
                    let u = |m: f64| (f64::from(i) * m).fract();
                    origin + Vector3::new(4.0 * u(0.618), 4.0 * u(0.414), 2.5 * u(0.732))
                })
                .collect();
            let (a, b) = (
                kernel.eval_points(&points),
                kernel.eval_points_baseline(&points),
            );
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
    }

    #[test]
    fn sin_cos_f32_is_close() {
        for i in -30000..30000 {
            let a = i as f32 * 0.01;
            let (s, c) = sin_cos_f32(a);
            let (se, ce) = f64::from(a).sin_cos();
            assert!(
                (f64::from(s) - se).abs() < 1e-4 && (f64::from(c) - ce).abs() < 1e-4,
                "{a}"
            );
        }
    }
}
