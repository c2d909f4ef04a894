//! The least-squares problem of [`super::refine`]: the reads, the state,
//! the residual and its Jacobian, and one damped Gauss-Newton step with the
//! tags eliminated by the Schur complement.
//!
//! # Layout
//!
//! The global unknowns `g` are, in order: the lever-arm correction of each
//! port (3 per port, device frame, m), the clock correction (s), the
//! per-channel offsets (scaled rad), and the trajectory correction knots (3
//! per knot, world frame, m). Each tag has 4 unknowns of its own: its
//! position (world, m) and its phase constant (scaled rad). A read touches
//! its tag's 4 and at most 11 globals (its port's lever arm, the clock, its
//! channel, the two knots around it), so the normal equations are a block
//! arrow: a 4×4 block per tag, a dense global block, and per tag a 4×m
//! coupling over the m globals its reads touch. Each tag is eliminated
//! (`S = H_gg − Σ_t H_gt H_tt⁻¹ H_tg`) in parallel over the tags; the
//! reduced system is dense and solved by Cholesky (blocked, `dense.rs`).

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix4, Vector3, Vector4};
use rayon::prelude::*;
use tagtwin_core::Trajectory;

pub(crate) use crate::sar::wrap;

/// One read with phase, as the problem uses it.
#[derive(Clone, Debug)]
pub(crate) struct Obs {
    /// Index of the tag among the problem's tags.
    pub tag: usize,
    /// Index of the channel.
    pub ch: usize,
    /// Index of the port among the device's antennas.
    pub port: usize,
    /// Read time on the reader clock, s (before any offset).
    pub time_s: f64,
    /// Phase scaled to a 2π period, rad.
    pub phase: f64,
    /// The antenna in the device frame at the read (pan/tilt applied),
    /// before the lever-arm correction.
    pub device_from_antenna: Isometry3<f64>,
    /// The device pose at the read on the problem's clock
    /// (`time_s + time_offset_s`, no correction), set by
    /// [`Problem::place_reads`]: rotation and translation.
    pub pose: (Matrix3<f64>, Vector3<f64>),
    /// Where the read falls on the smoothed trajectory there
    /// ([`Smooth::at`]).
    pub smooth: (usize, f64),
}

/// The smoothed trajectory ([`smooth_trajectory`]) as the clock
/// correction evaluates it, many times per read: per pose its rotation
/// matrix and position, and an antenna point interpolated as the chord
/// between the poses' images of it (no slerp: over the 33 ms between poses
/// of a 30 Hz tracker the two differ by under a micrometre for a lever arm
/// of 20 cm, and the chord's derivatives are exact for the model it is).
pub(crate) struct Smooth {
    times: Vec<f64>,
    rot: Vec<Matrix3<f64>>,
    pos: Vec<Vector3<f64>>,
}

impl Smooth {
    pub fn new(traj: &Trajectory) -> Self {
        Smooth {
            times: traj.times_s().to_vec(),
            rot: traj
                .poses()
                .iter()
                .map(|p| p.rotation.to_rotation_matrix().into_inner())
                .collect(),
            pos: traj.poses().iter().map(|p| p.translation.vector).collect(),
        }
    }

    /// Segment and weight of the later pose at `t`, clamped to the span.
    pub fn at(&self, t: f64) -> (usize, f64) {
        let n = self.times.len();
        if n < 2 {
            return (0, 0.0);
        }
        let i = self
            .times
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(n - 2);
        let (ta, tb) = (self.times[i], self.times[i + 1]);
        (i, ((t - ta) / (tb - ta)).clamp(0.0, 1.0))
    }

    /// The rotation at `(i, w)`, interpolated as the chord (the derivative
    /// of [`Smooth::point`] by `local`).
    pub fn rotation(&self, (i, w): (usize, f64)) -> Matrix3<f64> {
        match self.rot.get(i + 1) {
            Some(r1) => self.rot[i] * (1.0 - w) + r1 * w,
            None => self.rot.first().copied().unwrap_or_else(Matrix3::identity),
        }
    }

    /// `local` (device frame) in the world at `(i, w)`.
    pub fn point(&self, (i, w): (usize, f64), local: &Vector3<f64>) -> Vector3<f64> {
        match self.rot.get(i + 1) {
            Some(r1) => {
                (self.rot[i] * local + self.pos[i]) * (1.0 - w) + (r1 * local + self.pos[i + 1]) * w
            }
            None => match self.rot.first() {
                Some(r0) => r0 * local + self.pos[0],
                None => *local,
            },
        }
    }
}

impl Obs {
    /// A read whose poses [`Problem::place_reads`] fills in.
    pub fn new(
        tag: usize,
        ch: usize,
        port: usize,
        time_s: f64,
        phase: f64,
        device_from_antenna: Isometry3<f64>,
    ) -> Self {
        Obs {
            tag,
            ch,
            port,
            time_s,
            phase,
            device_from_antenna,
            pose: (Matrix3::identity(), Vector3::zeros()),
            smooth: (0, 0.0),
        }
    }
}

/// The unknowns.
#[derive(Clone, Debug)]
pub(crate) struct State {
    /// Lever-arm correction per port, device frame, m.
    pub lever: Vec<Vector3<f64>>,
    /// Clock correction, s (added to the device's `time_offset_s`).
    pub clock_s: f64,
    /// Offset per channel, scaled rad.
    pub offsets: Vec<f64>,
    /// Trajectory correction knots, world frame, m.
    pub knots: Vec<Vector3<f64>>,
    /// Tag positions, world frame, m.
    pub tags: Vec<Vector3<f64>>,
    /// Tag phase constants, scaled rad.
    pub consts: Vec<f64>,
}

/// Fixed data of the problem: reads, trajectory, channels, knot times.
pub(crate) struct Problem<'a> {
    pub obs: Vec<Obs>,
    /// Per tag, the indices of its reads in `obs`.
    pub by_tag: Vec<Vec<usize>>,
    pub trajectory: &'a Trajectory,
    /// The trajectory smoothed over [`super::RefineConfig::clock_smoothing_s`]
    /// ([`smooth_trajectory`]): a clock correction moves a read along it
    /// (module doc of [`super`], "Clock").
    pub smooth: Smooth,
    /// The device's clock offset the correction is added to, s.
    pub time_offset_s: f64,
    /// Phase sign factor.
    pub sign: f64,
    /// Scaled wavenumber per channel, rad/m.
    pub k: Vec<f64>,
    pub n_ports: usize,
    /// Time of the first knot, s (trajectory clock) and the spacing.
    pub knot_t0: f64,
    pub knot_dt: f64,
    pub n_knots: usize,
    /// Phase noise variance used to weigh the data against the priors.
    pub sigma2: f64,
    /// Per tag, the factor on its reads' weight (1 over its reads'
    /// variance inflation, [`super::variance_inflation`]; empty: 1).
    pub tag_scale: Vec<f64>,
}

/// A Gaussian prior on the globals: `½ (g − m)ᵀ W (g − m)` plus the random
/// walk between knots, which couples neighbours.
#[derive(Clone, Debug)]
pub(crate) struct Priors {
    /// Diagonal weights per global, 1/σ².
    pub diag: Vec<f64>,
    /// Prior means per global (in the increment parametrization: the value
    /// of the global the prior pulls to).
    pub mean: Vec<f64>,
    /// Weight 1/σ² of the step between consecutive knots (per axis).
    pub random_walk: f64,
    /// Extra rank-one pins `(w, v, m)`: `½ w (vᵀg − m)²` (unobservable
    /// directions fixed at their start value).
    pub pins: Vec<(f64, DVector<f64>, f64)>,
    /// Weight 1/σ² holding each tag position (pins it when tags are not
    /// solved; tiny otherwise).
    pub tag_weight: f64,
    /// Start tag positions the tag prior pulls to.
    pub tag_mean: Vec<Vector3<f64>>,
}

impl<'a> Problem<'a> {
    /// Number of globals.
    pub fn n_globals(&self) -> usize {
        3 * self.n_ports + 1 + self.k.len() + 3 * self.n_knots
    }
    pub fn i_lever(&self, port: usize) -> usize {
        3 * port
    }
    pub fn i_clock(&self) -> usize {
        3 * self.n_ports
    }
    pub fn i_offset(&self, ch: usize) -> usize {
        3 * self.n_ports + 1 + ch
    }
    pub fn i_knot(&self, k: usize) -> usize {
        3 * self.n_ports + 1 + self.k.len() + 3 * k
    }

    /// Knot interval and weight of the later knot at trajectory time `t`.
    pub fn knot_at(&self, t: f64) -> (usize, f64) {
        if self.n_knots < 2 {
            return (0, 0.0);
        }
        let u = ((t - self.knot_t0) / self.knot_dt).clamp(0.0, (self.n_knots - 1) as f64);
        let k = (u.floor() as usize).min(self.n_knots - 2);
        (k, u - k as f64)
    }

    /// The trajectory correction at trajectory time `t`.
    pub fn correction(&self, s: &State, t: f64) -> Vector3<f64> {
        if self.n_knots == 0 {
            return Vector3::zeros();
        }
        if self.n_knots == 1 {
            return s.knots[0];
        }
        let (k, w) = self.knot_at(t);
        s.knots[k] * (1.0 - w) + s.knots[k + 1] * w
    }

    /// The device pose of `traj` at time `t`, clamped to its span.
    fn pose_of(traj: &Trajectory, t: f64) -> Isometry3<f64> {
        let (t0, t1) = traj.span_s().unwrap_or((t, t));
        let t = t.clamp(t0, t1);
        traj.interpolate(t).unwrap_or_else(|| traj.poses()[0])
    }

    /// Fill in every read's poses ([`Obs::pose`], [`Obs::smooth`]) at
    /// its time on the problem's clock.
    pub fn place_reads(&mut self) {
        let (traj, smooth, dt) = (self.trajectory, &self.smooth, self.time_offset_s);
        for o in &mut self.obs {
            let t = o.time_s + dt;
            let pose = Self::pose_of(traj, t);
            o.pose = (
                pose.rotation.to_rotation_matrix().into_inner(),
                pose.translation.vector,
            );
            o.smooth = smooth.at(t);
        }
    }

    /// The antenna's motion with the clock: the smoothed trajectory at
    /// `t` applied to `local`, plus the correction.
    fn moved(&self, s: &State, local: &Vector3<f64>, t: f64) -> Vector3<f64> {
        self.smooth.point(self.smooth.at(t), local) + self.correction(s, t)
    }

    /// Antenna phase centre of read `o` in the world,
    /// `p = T(t₀) l − T̃(t₀) l + T̃(t₀ + Δτ) l + q(t₀ + Δτ)` (`T` the
    /// trajectory, `T̃` the smoothed one, `l` the lever arm with its
    /// correction, `t₀` the read's time on the device clock), with its
    /// derivatives: by the clock (the smoothed antenna velocity plus the
    /// correction's) and by the lever-arm correction (a 3×3 matrix, `R(t₀)`
    /// plus the smoothed rotation's change), and the correction's time.
    pub fn antenna(
        &self,
        s: &State,
        o: &Obs,
    ) -> (Vector3<f64>, Vector3<f64>, nalgebra::Matrix3<f64>, f64) {
        let t = o.time_s + self.time_offset_s + s.clock_s;
        let local = o.device_from_antenna.translation.vector + s.lever[o.port];
        let now = self.smooth.at(t);
        let p = o.pose.0 * local + o.pose.1 - self.smooth.point(o.smooth, &local)
            + self.smooth.point(now, &local)
            + self.correction(s, t);
        let h = 0.005;
        let v = (self.moved(s, &local, t + h) - self.moved(s, &local, t - h)) / (2.0 * h);
        let dl = o.pose.0 - self.smooth.rotation(o.smooth) + self.smooth.rotation(now);
        (p, v, dl, t)
    }

    /// Antenna phase centre of read `o` in the world (no derivatives).
    pub fn antenna_position(&self, s: &State, o: &Obs) -> Vector3<f64> {
        let t = o.time_s + self.time_offset_s + s.clock_s;
        let local = o.device_from_antenna.translation.vector + s.lever[o.port];
        o.pose.0 * local + o.pose.1 - self.smooth.point(o.smooth, &local) + self.moved(s, &local, t)
    }

    /// The factor on tag `t`'s reads' weight ([`Problem::tag_scale`]).
    pub fn scale_of(&self, t: usize) -> f64 {
        self.tag_scale.get(t).copied().unwrap_or(1.0)
    }

    /// Wrapped residual of read `o`: `φ' − s k |x − p| − c − a`.
    pub fn residual(&self, s: &State, o: &Obs) -> f64 {
        let p = self.antenna_position(s, o);
        let d = (s.tags[o.tag] - p).norm();
        wrap(o.phase - self.sign * self.k[o.ch] * d - s.offsets[o.ch] - s.consts[o.tag])
    }

    /// The robust data cost `Σ (1 − cos r) / σ²` plus the priors: per tag
    /// in parallel, summed in tag order (the same bits on any thread count,
    /// so the step acceptance is deterministic).
    pub fn cost(&self, s: &State, pri: &Priors) -> f64 {
        let per_tag: Vec<f64> = self
            .by_tag
            .par_iter()
            .enumerate()
            .map(|(t, reads)| {
                self.scale_of(t)
                    * reads
                        .iter()
                        .map(|&i| 1.0 - self.residual(s, &self.obs[i]).cos())
                        .sum::<f64>()
            })
            .collect();
        per_tag.iter().sum::<f64>() / self.sigma2 + prior_cost(self, s, pri)
    }

    /// The globals of a state as one vector.
    pub fn globals(&self, s: &State) -> DVector<f64> {
        let mut g = DVector::zeros(self.n_globals());
        for (j, l) in s.lever.iter().enumerate() {
            g.fixed_rows_mut::<3>(self.i_lever(j)).copy_from(l);
        }
        g[self.i_clock()] = s.clock_s;
        for (f, c) in s.offsets.iter().enumerate() {
            g[self.i_offset(f)] = *c;
        }
        for (k, q) in s.knots.iter().enumerate() {
            g.fixed_rows_mut::<3>(self.i_knot(k)).copy_from(q);
        }
        g
    }

    /// A state with its globals moved by `dg` and its tags by `dt`.
    pub fn apply(&self, s: &State, dg: &DVector<f64>, dt: &[Vector4<f64>]) -> State {
        let mut n = s.clone();
        for j in 0..self.n_ports {
            n.lever[j] += dg.fixed_rows::<3>(self.i_lever(j));
        }
        n.clock_s += dg[self.i_clock()];
        for f in 0..self.k.len() {
            n.offsets[f] += dg[self.i_offset(f)];
        }
        for k in 0..self.n_knots {
            n.knots[k] += dg.fixed_rows::<3>(self.i_knot(k));
        }
        for (t, d) in dt.iter().enumerate() {
            n.tags[t] += d.fixed_rows::<3>(0);
            n.consts[t] += d[3];
        }
        n
    }

    /// Per read: the residual, the tag Jacobian (position, constant) and the
    /// global Jacobian as `(index, value)` pairs.
    pub(super) fn linearize_read(&self, s: &State, o: &Obs) -> Linear {
        let (p, v, dl, t) = self.antenna(s, o);
        let diff = s.tags[o.tag] - p;
        let d = diff.norm().max(1e-9);
        let u = diff / d;
        let sk = self.sign * self.k[o.ch];
        let r = wrap(o.phase - sk * d - s.offsets[o.ch] - s.consts[o.tag]);
        // dr/dx = −s k u; dr/dp = +s k u.
        let jx = -sk * u;
        let jt = Vector4::new(jx.x, jx.y, jx.z, -1.0);
        let dp = sk * u;
        let mut jg = [(0usize, 0.0f64); 11];
        let jl = dl.transpose() * dp;
        let il = self.i_lever(o.port);
        for a in 0..3 {
            jg[a] = (il + a, jl[a]);
        }
        jg[3] = (self.i_clock(), dp.dot(&v));
        jg[4] = (self.i_offset(o.ch), -1.0);
        if self.n_knots > 0 {
            let (k, w) = if self.n_knots == 1 {
                (0, 0.0)
            } else {
                self.knot_at(t)
            };
            let i0 = self.i_knot(k);
            let i1 = if self.n_knots == 1 {
                i0
            } else {
                self.i_knot(k + 1)
            };
            for a in 0..3 {
                jg[5 + a] = (i0 + a, dp[a] * (1.0 - w));
                jg[8 + a] = (i1 + a, dp[a] * w);
            }
        } else {
            for e in &mut jg[5..] {
                *e = (il, 0.0);
            }
        }
        (r, jt, jg)
    }
}

/// One read linearized: residual, tag Jacobian, global Jacobian entries.
pub(super) type Linear = (f64, Vector4<f64>, [(usize, f64); 11]);

/// The prior part of the cost.
fn prior_cost(p: &Problem<'_>, s: &State, pri: &Priors) -> f64 {
    let g = p.globals(s);
    let mut c = 0.0;
    for i in 0..g.len() {
        c += 0.5 * pri.diag[i] * (g[i] - pri.mean[i]).powi(2);
    }
    for k in 1..p.n_knots {
        c += 0.5 * pri.random_walk * (s.knots[k] - s.knots[k - 1]).norm_squared();
    }
    for (w, v, m) in &pri.pins {
        c += 0.5 * w * (v.dot(&g) - m).powi(2);
    }
    for (x, m) in s.tags.iter().zip(&pri.tag_mean) {
        c += 0.5 * pri.tag_weight * (x - m).norm_squared();
    }
    c
}

/// Tags whose blocks are built in parallel at once before they are summed
/// into the dense global matrix (in tag order): bounds the memory of the
/// per-tag `m×m` blocks.
const TAG_CHUNK: usize = 16;

/// One tag's normal equations at the linearization point (with its
/// position prior, no damping).
struct TagLin {
    /// The globals the tag's reads touch, ascending.
    cols: Vec<usize>,
    /// `H_tt`.
    htt: Matrix4<f64>,
    /// `H_tg` over `cols`, 4×m.
    htg: DMatrix<f64>,
    /// `−∂cost/∂tag`.
    bt: Vector4<f64>,
    /// `Σ w r²` over the tag's reads, the weights of `H_tt` (over `σ²`).
    wr2: f64,
}

/// The Gauss-Newton (IRLS) normal equations at a state: the dense global
/// block with the priors, and per tag its own block and coupling. Built
/// once per accepted state; [`Linearized::reduce`] damps and eliminates
/// the tags for each trial damping without linearizing again.
pub(crate) struct Linearized {
    /// `H_gg` (data and priors), undamped.
    hgg: DMatrix<f64>,
    /// `−∂cost/∂g`.
    bg: DVector<f64>,
    tags: Vec<TagLin>,
}

/// One tag's block of [`Linearized`] and its `H_gg` and `b_g` parts over
/// its columns.
fn tag_normal(
    p: &Problem<'_>,
    s: &State,
    pri: &Priors,
    t: usize,
) -> (TagLin, DMatrix<f64>, DVector<f64>) {
    let reads = &p.by_tag[t];
    let lin: Vec<Linear> = reads
        .iter()
        .map(|&i| p.linearize_read(s, &p.obs[i]))
        .collect();
    let mut cols: Vec<usize> = lin
        .iter()
        .flat_map(|(_, _, jg)| jg.iter().filter(|e| e.1 != 0.0).map(|e| e.0))
        .collect();
    cols.sort_unstable();
    cols.dedup();
    let m = cols.len();
    let mut htt = Matrix4::zeros();
    let mut bt = Vector4::zeros();
    let mut htg = DMatrix::zeros(4, m);
    let mut hgg = DMatrix::zeros(m, m);
    let mut bg = DVector::zeros(m);
    let mut lj: Vec<(usize, f64)> = Vec::with_capacity(11);
    let mut wr2 = 0.0;
    for (r, jt, jg) in &lin {
        // The von Mises cost 1 − cos r: gradient sin r, curvature cos r
        // (Gauss-Newton in r), clamped at zero for reads past a quarter
        // turn, which then pull by their gradient only; over σ².
        let gr = r.sin() * p.scale_of(t) / p.sigma2;
        let w = r.cos().max(0.0) * p.scale_of(t) / p.sigma2;
        htt += w * jt * jt.transpose();
        bt -= gr * jt;
        wr2 += w * r * r;
        lj.clear();
        lj.extend(
            jg.iter()
                .filter(|e| e.1 != 0.0)
                .map(|(g, v)| (cols.binary_search(g).unwrap_or(0), *v)),
        );
        for &(a, va) in &lj {
            bg[a] -= gr * va;
            for q in 0..4 {
                htg[(q, a)] += w * jt[q] * va;
            }
            for &(b, vb) in &lj {
                hgg[(a, b)] += w * va * vb;
            }
        }
    }
    // Tag prior (position only).
    let dx = s.tags[t] - pri.tag_mean[t];
    for q in 0..3 {
        htt[(q, q)] += pri.tag_weight;
        bt[q] -= pri.tag_weight * dx[q];
    }
    (
        TagLin {
            cols,
            htt,
            htg,
            bt,
            wr2,
        },
        hgg,
        bg,
    )
}

/// Linearize at `s`: per tag in parallel (chunks of [`TAG_CHUNK`]), summed
/// into the global block in tag order (deterministic).
pub(crate) fn linearize(p: &Problem<'_>, s: &State, pri: &Priors) -> Linearized {
    let n = p.n_globals();
    let mut hgg = DMatrix::zeros(n, n);
    let mut bg = DVector::zeros(n);
    let mut tags = Vec::with_capacity(p.by_tag.len());
    let ids: Vec<usize> = (0..p.by_tag.len()).collect();
    for chunk in ids.chunks(TAG_CHUNK) {
        let parts: Vec<_> = chunk
            .par_iter()
            .map(|&t| tag_normal(p, s, pri, t))
            .collect();
        for (tl, h, b) in parts {
            scatter_add(&mut hgg, &mut bg, &tl.cols, &h, &b, 1.0);
            tags.push(tl);
        }
    }
    add_priors(p, s, pri, &mut hgg, &mut bg);
    Linearized { hgg, bg, tags }
}

/// `H[cols, cols] += f h`, `b[cols] += f v`.
fn scatter_add(
    hm: &mut DMatrix<f64>,
    b: &mut DVector<f64>,
    cols: &[usize],
    h: &DMatrix<f64>,
    v: &DVector<f64>,
    f: f64,
) {
    for (c, &gc) in cols.iter().enumerate() {
        b[gc] += f * v[c];
        let src = h.column(c);
        let mut dst = hm.column_mut(gc);
        for (a, &ga) in cols.iter().enumerate() {
            dst[ga] += f * src[a];
        }
    }
}

/// Add the priors' Hessian and gradient to the global block.
fn add_priors(
    p: &Problem<'_>,
    s: &State,
    pri: &Priors,
    h: &mut DMatrix<f64>,
    b: &mut DVector<f64>,
) {
    let g = p.globals(s);
    for i in 0..g.len() {
        h[(i, i)] += pri.diag[i];
        b[i] -= pri.diag[i] * (g[i] - pri.mean[i]);
    }
    for k in 1..p.n_knots {
        let (i0, i1) = (p.i_knot(k - 1), p.i_knot(k));
        let d = s.knots[k] - s.knots[k - 1];
        for a in 0..3 {
            let w = pri.random_walk;
            h[(i0 + a, i0 + a)] += w;
            h[(i1 + a, i1 + a)] += w;
            h[(i0 + a, i1 + a)] -= w;
            h[(i1 + a, i0 + a)] -= w;
            b[i1 + a] -= w * d[a];
            b[i0 + a] += w * d[a];
        }
    }
    for (w, v, m) in &pri.pins {
        let r = v.dot(&g) - m;
        h.ger(*w, v, v, 1.0);
        *b -= *w * r * v;
    }
}

/// One tag eliminated at a damping: `H_tt⁻¹` (damped) for the back
/// substitution.
struct TagBlock {
    htt_inv: Matrix4<f64>,
}

/// The linearized system with the tags eliminated at one damping `λ`
/// (Marquardt: `D = diag(H)` over every unknown, tags and globals).
pub(crate) struct Reduced<'l> {
    lin: &'l Linearized,
    lambda: f64,
    /// `S = H_gg + λ D_g − Σ_t H_gt (H_tt + λ D_t)⁻¹ H_tg`.
    pub s: DMatrix<f64>,
    /// `b_g − Σ_t H_gt (H_tt + λ D_t)⁻¹ b_t`.
    pub b: DVector<f64>,
    blocks: Vec<TagBlock>,
}

impl Linearized {
    /// `−∂cost/∂g` and per tag `−∂cost/∂tag` (the finite-difference tests).
    #[cfg(test)]
    pub fn gradient(&self) -> (DVector<f64>, Vec<Vector4<f64>>) {
        (self.bg.clone(), self.tags.iter().map(|t| t.bt).collect())
    }

    /// Damp by `lambda` and eliminate every tag (Schur complement), per tag
    /// in parallel, summed in tag order.
    pub fn reduce(&self, lambda: f64) -> Reduced<'_> {
        let n = self.bg.len();
        let mut sm = self.hgg.clone();
        for i in 0..n {
            sm[(i, i)] += lambda * self.hgg[(i, i)] + 1e-12;
        }
        let mut b = self.bg.clone();
        let mut blocks = Vec::with_capacity(self.tags.len());
        for chunk in self.tags.chunks(TAG_CHUNK) {
            let parts: Vec<_> = chunk
                .par_iter()
                .map(|tl| {
                    let mut htt = tl.htt;
                    for q in 0..4 {
                        htt[(q, q)] += lambda * tl.htt[(q, q)] + 1e-12;
                    }
                    let htt_inv = htt.try_inverse().unwrap_or_else(Matrix4::zeros);
                    let k = tl.htg.transpose() * htt_inv; // m×4
                    let s_t = &k * &tl.htg;
                    let b_t = &k * tl.bt;
                    (TagBlock { htt_inv }, s_t, b_t)
                })
                .collect();
            for ((blk, s_t, b_t), tl) in parts.into_iter().zip(chunk) {
                scatter_add(&mut sm, &mut b, &tl.cols, &s_t, &b_t, -1.0);
                blocks.push(blk);
            }
        }
        Reduced {
            lin: self,
            lambda,
            s: sm,
            b,
            blocks,
        }
    }
}

impl Reduced<'_> {
    /// Solve the reduced system and back-substitute the tags:
    /// `S Δg = b`, `Δt = (H_tt + λ D_t)⁻¹ (b_t − H_tg Δg)`. `None` when `S`
    /// is not positive definite.
    pub fn step(&self) -> Option<(DVector<f64>, Vec<Vector4<f64>>)> {
        let dg = super::dense::cholesky(self.s.clone())?.solve(&self.b);
        let dt = self
            .blocks
            .iter()
            .zip(&self.lin.tags)
            .map(|(blk, tl)| {
                let sub = DVector::from_iterator(tl.cols.len(), tl.cols.iter().map(|&g| dg[g]));
                blk.htt_inv * (tl.bt - &tl.htg * sub)
            })
            .collect();
        Some((dg, dt))
    }

    /// The decrease of the quadratic model over the step `(Δg, Δt)` of
    /// this damping: `½ Δᵀ b + ½ λ Δᵀ D Δ` (exact for the damped system
    /// `(H + λ D) Δ = b`), the denominator of the gain ratio.
    pub fn predicted(&self, dg: &DVector<f64>, dt: &[Vector4<f64>]) -> f64 {
        let lin = self.lin;
        let mut bd = dg.dot(&lin.bg);
        let mut dd = 0.0;
        for (i, d) in dg.iter().enumerate() {
            dd += lin.hgg[(i, i)] * d * d;
        }
        for (tl, d) in lin.tags.iter().zip(dt) {
            bd += tl.bt.dot(d);
            for q in 0..4 {
                dd += tl.htt[(q, q)] * d[q] * d[q];
            }
        }
        0.5 * bd + 0.5 * self.lambda * dd
    }

    /// Covariance of the globals (`S⁻¹`) and each tag's position sigma, or
    /// `None` when `S` is singular. Meant for `λ = 0`. Per axis the larger
    /// of the joint covariance's (`H_tt⁻¹ + H_tt⁻¹ H_tg S⁻¹ H_gt H_tt⁻¹`,
    /// position block) and the tag's residuals counted as a single look,
    /// `(H_tt⁻¹)_aa Σ w r²` (as sar's sigma, `sar::sigma`): the joint
    /// covariance takes every read as independent, but multipath and the
    /// trajectory's error left after the correction make residuals that
    /// persist over the aperture and bias the tag like one observation
    /// (without this term, 65 % and 55 % of the tags of retail-rack seeds
    /// 1 and 2 lay inside their 95 % ellipsoids).
    pub fn covariances(&self) -> Option<(DMatrix<f64>, Vec<Vector3<f64>>)> {
        let cov = super::dense::inverse(&super::dense::cholesky(self.s.clone())?);
        let tags = self
            .blocks
            .iter()
            .zip(&self.lin.tags)
            .map(|(blk, tl)| {
                let m = tl.cols.len();
                let sub = DMatrix::from_fn(m, m, |a, c| cov[(tl.cols[a], tl.cols[c])]);
                let k = blk.htt_inv * &tl.htg; // 4×m
                let full = blk.htt_inv + &k * sub * k.transpose();
                let look = tl.wr2.max(0.0);
                Vector3::from_fn(|a, _| {
                    full[(a, a)].max(blk.htt_inv[(a, a)] * look).max(0.0).sqrt()
                })
            })
            .collect();
        Some((cov, tags))
    }
}

/// `traj` with every pose replaced by the mean over the poses within
/// `window_s / 2` of it on both sides (a centred boxcar, narrowed at the
/// ends to stay centred): the mean position, and the normalized sum of the
/// quaternions (sign-aligned to the centre's), which for the small spreads
/// of a window is the rotation average. A tracker's white noise makes the
/// velocity of the raw piecewise-linear trajectory mostly noise (1 cm per
/// pose at 30 Hz: 0.4 m/s per axis between poses); the clock correction
/// moves reads along this one instead.
pub(crate) fn smooth_trajectory(traj: &Trajectory, window_s: f64) -> Trajectory {
    let t = traj.times_s();
    let poses = traj.poses();
    let n = t.len();
    if n < 3 || window_s.is_nan() || window_s <= 0.0 {
        return traj.clone();
    }
    let half = 0.5 * window_s;
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let w = half.min(t[i] - t[0]).min(t[n - 1] - t[i]);
        while t[lo] < t[i] - w - 1e-12 {
            lo += 1;
        }
        while lo > 0 && t[lo - 1] >= t[i] - w - 1e-12 {
            lo -= 1;
        }
        hi = hi.max(i);
        while hi + 1 < n && t[hi + 1] <= t[i] + w + 1e-12 {
            hi += 1;
        }
        while hi > i && t[hi] > t[i] + w + 1e-12 {
            hi -= 1;
        }
        let q0 = poses[i].rotation.coords;
        let mut pos = Vector3::zeros();
        let mut q = nalgebra::Vector4::zeros();
        for p in &poses[lo..=hi] {
            pos += p.translation.vector;
            let c = p.rotation.coords;
            q += if c.dot(&q0) < 0.0 { -c } else { c };
        }
        let m = (hi - lo + 1) as f64;
        let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(q / m));
        out.push(Isometry3::from_parts(
            nalgebra::Translation3::from(pos / m),
            rot,
        ));
    }
    Trajectory::new(t.to_vec(), out).unwrap_or_else(|_| traj.clone())
}
