//! Step 6 of [`super`]: the multipath of known reflectors.
//!
//! A point source explains the phase of the direct path only. Next to metal
//! shelf boards and back panels every read also carries the specular
//! reflections off them, and the coherent sum pulls the hologram's maximum
//! off the tag by up to tens of cm (the estimate slides toward the mirror
//! images). When the user knows the planes (from the twin's fixtures, a
//! floor plan, or `simulate`'s scene.json), the model becomes the
//! image-source channel of `tagtwin_rf::multipath`:
//!
//! ```text
//! h_i(x) = Σ_p Γ_p sqrt(g(dep_p) · t(arr_p)) / L_p · exp(−j 2π L_p / λ_f)
//! phi_i  = s · (−arg h_i(x)²) + c_f     (scaled to a 2π period)
//! ```
//!
//! over the direct path (`Γ = 1`) and one specular path per reflector
//! whose specular point lies on its panel, with the reflector's amplitude
//! coefficient `Γ_p`, the panels' transmission losses, and the reader
//! antenna's patch pattern `g` (from device.toml's gain and beamwidth) at
//! each path's departure, and the tag's half-wave dipole pattern `t` at
//! its arrival (the tag's axis is unknown: fitted, or `t = 1` for an
//! isotropic tag, [`super::SarConfig::fit_tag_axis`]). For a lone direct
//! path this is the point-source model exactly. The per-channel offsets are maximised out as in the hologram,
//! so the score is the hologram of this model,
//! `H_scene(x) = Σ_f |Σ_i w_i exp(j(phi_i − s·(−arg h_i(x)²)))| / Σ w`.
//!
//! It is maximised in a box of [`super::SarConfig::reflector_search_m`]
//! around the point-source estimate: a grid of 4 cm cells (11 points per
//! free axis in the default box) on
//! a few hundred reads, then a compass search from the best grid peaks
//! on about a thousand reads down to 0.1 mm, then Gauss-Newton on every
//! read (Jacobian by central differences, offsets eliminated) with each
//! step kept only when it raises `H_scene`. With the axis fit, the tag
//! starts isotropic; the best of 48 axes over a hemisphere at the position
//! found (when it beats the isotropic tag) is kept, the grid and compass
//! search rerun with it and the axis chosen again; then a local compass
//! search and the axis once more before the final Gauss-Newton. The model is not smooth
//! everywhere (a specular point leaves its panel), so the global part is
//! derivative-free and the local part is guarded by the score.

use std::ops::Deref;

use nalgebra::{Complex, Matrix3, Point3, Vector3};
use tagtwin_rf::{
    Aabb, DipolePattern, PatchPattern, Reflector, cull_into, rays_into, rays_into_culled,
};

use super::ReadSet;
use crate::steps::Region;

/// Cell of the coarse grid, m (11 points per axis over the default 0.4 m
/// box).
const GRID_CELL_M: f64 = 0.04;
/// Reads (over all channels) of the coarse stage and of the compass search.
const COARSE_READS: usize = 160;
const FINE_READS: usize = 960;
/// Grid peaks the compass search starts from.
const STARTS: usize = 3;
/// Smallest compass step, m.
const MIN_STEP_M: f64 = 1e-4;
/// Most Gauss-Newton iterations of the final polish.
const POLISH_ITERATIONS: usize = 8;
/// Margin of the culling box beyond the search box, m: the compass
/// search and the polish may step a little past the box (a position
/// outside the culling box is computed over every plane).
const CULL_PAD_M: f64 = 0.1;
/// Dipole axes tried (a hemisphere: an axis and its opposite are the same).
const AXES: usize = 48;
/// Rounds of position search and axis fit.
const ROUNDS: usize = 2;
/// The tag's antenna: a half-wave dipole floored 20 dB under its peak
/// (`DipolePattern::default()`, what the simulator's tags have too).
const TAG: DipolePattern = DipolePattern {
    gain_dbi: 2.0,
    null_floor_db: 20.0,
};

/// Half the number of grid cells per axis for a box of half size `search_m`
/// (at least one), and the cell that spans it exactly.
fn grid(search_m: f64) -> (i32, f64) {
    let half = ((search_m / GRID_CELL_M).round() as i32).clamp(1, 50);
    (half, search_m / f64::from(half))
}

/// `n` axes spread evenly over the upper hemisphere (a Fibonacci spiral).
fn axes(n: usize) -> impl Iterator<Item = Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n).map(move |i| {
        let z = 1.0 - (i as f64 + 0.5) / n as f64;
        let r = (1.0 - z * z).sqrt();
        let phi = golden * i as f64;
        Vector3::new(r * phi.cos(), r * phi.sin(), z)
    })
}

/// The scene around one tag.
pub(super) struct SceneModel<'a> {
    /// Reflectors that can matter for this tag.
    pub reflectors: Vec<Reflector>,
    /// The reader antenna's pattern per channel.
    pub patterns: &'a [PatchPattern],
    /// Scale of the phase to a 2π period (`2π / period`).
    pub scale: f64,
    /// The tag's dipole axis, once fitted (`None`: an isotropic tag).
    pub tag_axis: Option<Vector3<f64>>,
    /// Visit per read only the planes that can matter inside the search
    /// box (`tagtwin_rf::cull`; the same result, bit for bit). Off: every
    /// plane for every read, the reference the tests compare with.
    pub cull_planes: bool,
}

/// The reflectors that can matter for a tag near `x`: every unbounded
/// plane (a floor, a wall: large, so their reflection reaches everywhere)
/// and every panel whose rectangle comes within `reach_m` of `x` (farther
/// panels add paths too long and weak to move the estimate).
pub(super) fn nearby(reflectors: &[Reflector], x: &Vector3<f64>, reach_m: f64) -> Vec<Reflector> {
    let p = Point3::from(*x);
    reflectors
        .iter()
        .filter(|r| match r.half_extent {
            None => true,
            Some([hu, hv]) => {
                let n = Vector3::from(r.normal);
                let u = Vector3::from(r.u);
                let v = n.cross(&u);
                let d = p - Point3::from(r.origin);
                let du = (d.dot(&u).abs() - hu).max(0.0);
                let dv = (d.dot(&v).abs() - hv).max(0.0);
                let dn = d.dot(&n);
                (du * du + dv * dv + dn * dn).sqrt() <= reach_m
            }
        })
        .cloned()
        .collect()
}

/// A [`ReadSet`] with, per read, the reflectors that can matter for a tag
/// inside a box (`tagtwin_rf::cull`): the hologram then visits a few
/// planes per read instead of all of them, and gives the same bits.
pub(super) struct Culled<'s> {
    set: &'s ReadSet,
    /// Positions the lists hold for.
    tags: Aabb,
    /// Per read: its ranges in `specular` and `blocking`.
    spans: Vec<[u32; 4]>,
    specular: Vec<u32>,
    blocking: Vec<u32>,
}

impl Deref for Culled<'_> {
    type Target = ReadSet;
    fn deref(&self) -> &ReadSet {
        self.set
    }
}

impl<'s> Culled<'s> {
    /// The lists of every read of `set` for a tag inside `tags`.
    pub(super) fn new(set: &'s ReadSet, reflectors: &[Reflector], tags: Aabb) -> Culled<'s> {
        let mut out = Culled {
            set,
            tags,
            spans: Vec::with_capacity(set.len()),
            specular: Vec::new(),
            blocking: Vec::new(),
        };
        let (mut sp, mut bl) = (Vec::new(), Vec::new());
        for p in &set.pos {
            cull_into(&Point3::from(*p), &tags, reflectors, &mut sp, &mut bl);
            let (s0, b0) = (out.specular.len() as u32, out.blocking.len() as u32);
            out.specular.extend_from_slice(&sp);
            out.blocking.extend_from_slice(&bl);
            out.spans
                .push([s0, out.specular.len() as u32, b0, out.blocking.len() as u32]);
        }
        out
    }

    /// No lists: every position is computed over every plane.
    pub(super) fn all(set: &'s ReadSet) -> Culled<'s> {
        Culled {
            set,
            tags: Aabb {
                lo: Point3::from(Vector3::repeat(f64::INFINITY)),
                hi: Point3::from(Vector3::repeat(f64::NEG_INFINITY)),
            },
            spans: Vec::new(),
            specular: Vec::new(),
            blocking: Vec::new(),
        }
    }

    /// Planes kept per read, on average (the cost of one evaluation).
    #[cfg(test)]
    pub(super) fn mean_kept(&self) -> f64 {
        (self.specular.len() + self.blocking.len()) as f64 / self.spans.len().max(1) as f64
    }
}

impl SceneModel<'_> {
    /// The model's scaled phase (before the sign and the offset) of a read
    /// from antenna `p` with boresight `bore` on channel `f`, tag at `x`.
    fn phase(
        &self,
        set: &Culled,
        f: usize,
        i: usize,
        x: &Point3<f64>,
        buf: &mut Vec<tagtwin_rf::Ray>,
    ) -> f64 {
        // set.k is the scaled round-trip wavenumber, scale · 4π / λ.
        let k1 = set.k[f] / (2.0 * self.scale);
        let (p, bore) = (Point3::from(set.pos[i]), &set.bore[i]);
        if set.tags.contains(x) {
            let [s0, s1, b0, b1] = set.spans[i].map(|v| v as usize);
            let (sp, bl) = (&set.specular[s0..s1], &set.blocking[b0..b1]);
            rays_into_culled(&p, x, &self.reflectors, sp, bl, buf);
        } else {
            rays_into(&p, x, &self.reflectors, buf);
        }
        let pat = &self.patterns[f.min(self.patterns.len().saturating_sub(1))];
        let mut h = Complex::new(0.0, 0.0);
        for r in buf.iter() {
            let mut g = pat.relative(bore.dot(&r.departure));
            if let Some(axis) = &self.tag_axis {
                g *= TAG.relative(axis.dot(&r.arrival));
            }
            let g = g.sqrt();
            h += Complex::from_polar(r.coefficient * g / r.length_m, -k1 * r.length_m);
        }
        // −arg(h²) scaled; for the direct path alone this is k · d.
        -2.0 * self.scale * h.arg()
    }

    /// `H_scene(x)` of the module doc with sign `s`.
    pub(super) fn hologram(&self, set: &Culled, s: f64, x: &Vector3<f64>) -> f64 {
        let xp = Point3::from(*x);
        let mut buf = Vec::with_capacity(1 + self.reflectors.len());
        let mut total = 0.0;
        for (f, r) in set.ranges.iter().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for i in r.clone() {
                let m = s * self.phase(set, f, i, &xp, &mut buf);
                let (sn, cs) = (set.phase[i] - m).sin_cos();
                re += set.w[i] * cs;
                im += set.w[i] * sn;
            }
            total += re.hypot(im);
        }
        total / set.total_w.max(1e-300)
    }

    /// The maximum of `H_scene` in the box of half size `search_m` around
    /// `x0` (within `region`, fixed axes kept): `(position, H_scene)`.
    pub(super) fn search(
        &self,
        set: &ReadSet,
        s: f64,
        x0: &Vector3<f64>,
        free: [bool; 3],
        region: &Region,
        search_m: f64,
        fit_axis: bool,
    ) -> (Vector3<f64>, f64) {
        let per = |n: usize| (n / set.ranges.len().max(1)).max(4);
        let (coarse, fine) = (
            set.subsample(per(COARSE_READS)),
            set.subsample(per(FINE_READS)),
        );
        let tags = Aabb::around(&Point3::from(*x0), search_m + CULL_PAD_M);
        let cull = |s| match self.cull_planes {
            true => Culled::new(s, &self.reflectors, tags),
            false => Culled::all(s),
        };
        let (coarse, fine, set) = (cull(&coarse), cull(&fine), cull(set));
        let set = &set;
        let best = self.grid_and_compass(&coarse, &fine, s, x0, free, region, search_m);
        if !fit_axis {
            return self.polish(set, s, best.0, free, region);
        }
        // The tag's dipole axis: it weighs each path by the tag's gain in
        // the direction the path arrives from. Fitted on a set of axes at
        // the position found, then the position again with it.
        let iso = self.hologram(&fine, s, &best.0);
        let mut pick: Option<(Vector3<f64>, f64)> = None;
        for axis in axes(AXES) {
            let m = self.with_axis(axis);
            let h = m.hologram(&fine, s, &best.0);
            if h > pick.map_or(iso, |p| p.1) {
                pick = Some((axis, h));
            }
        }
        let Some((axis, _)) = pick else {
            // Gauss-Newton on every read from there: the compass search
            // stalls in narrow diagonal ridges a fraction of a mm short of
            // the top.
            return self.polish(set, s, best.0, free, region);
        };
        // Alternate: the whole search with the axis, the axis again there.
        let mut axis = axis;
        let mut x = best.0;
        let (_, cell) = grid(search_m);
        for round in 0..ROUNDS {
            let m = self.with_axis(axis);
            // The grid once; later rounds only move locally.
            x = if round == 0 {
                m.grid_and_compass(&coarse, &fine, s, x0, free, region, search_m)
                    .0
            } else {
                m.compass(&fine, s, x, free, region, cell / 4.0).0
            };
            let mut h = m.hologram(&fine, s, &x);
            for a in axes(AXES) {
                let ha = self.with_axis(a).hologram(&fine, s, &x);
                if ha > h {
                    (axis, h) = (a, ha);
                }
            }
        }
        self.with_axis(axis).polish(set, s, x, free, region)
    }

    /// Grid of [`GRID_CELL_M`] cells over the box on `coarse`, then
    /// a compass search on `fine` from `x0` and the best grid peaks.
    #[allow(clippy::too_many_arguments)]
    fn grid_and_compass(
        &self,
        coarse: &Culled,
        fine: &Culled,
        s: f64,
        x0: &Vector3<f64>,
        free: [bool; 3],
        region: &Region,
        search_m: f64,
    ) -> (Vector3<f64>, f64) {
        let (half, cell) = grid(search_m);
        let span = |a: usize| if free[a] { -half..=half } else { 0..=0 };
        let mut grid: Vec<(f64, Vector3<f64>)> = Vec::new();
        for i in span(0) {
            for j in span(1) {
                for k in span(2) {
                    let d = Vector3::new(f64::from(i), f64::from(j), f64::from(k)) * cell;
                    let x = region.clamp(&(x0 + d));
                    if grid.iter().any(|(_, q)| (q - x).norm() < 1e-9) {
                        continue;
                    }
                    grid.push((self.hologram(coarse, s, &x), x));
                }
            }
        }
        grid.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut starts: Vec<Vector3<f64>> = vec![*x0];
        for (_, x) in &grid {
            if starts.len() > STARTS {
                break;
            }
            if starts.iter().all(|q| (q - x).norm() > 1.5 * cell) {
                starts.push(*x);
            }
        }
        let mut best = (*x0, f64::NEG_INFINITY);
        for x in starts {
            let r = self.compass(fine, s, x, free, region, cell / 2.0);
            if r.1 > best.1 {
                best = r;
            }
        }
        best
    }

    /// This model with the tag's dipole along `axis`.
    fn with_axis(&self, axis: Vector3<f64>) -> SceneModel<'_> {
        SceneModel {
            reflectors: self.reflectors.clone(),
            patterns: self.patterns,
            scale: self.scale,
            tag_axis: Some(axis),
            cull_planes: self.cull_planes,
        }
    }

    /// Gauss-Newton on the wrapped residuals `phi_i − s·psi_i(x) − c_f`
    /// (offsets at their closed-form optimum, eliminated by a Schur
    /// complement; Jacobian by central differences), a step kept only when
    /// it raises `H_scene`: `(position, H_scene)`.
    fn polish(
        &self,
        set: &Culled,
        s: f64,
        mut x: Vector3<f64>,
        free: [bool; 3],
        region: &Region,
    ) -> (Vector3<f64>, f64) {
        const H: f64 = 1e-5;
        let mut h = self.hologram(set, s, &x);
        let mut buf = Vec::with_capacity(1 + self.reflectors.len());
        for _ in 0..POLISH_ITERATIONS {
            let xp = Point3::from(x);
            let mut a = Matrix3::zeros();
            let mut g = Vector3::zeros();
            for (f, r) in set.ranges.iter().enumerate() {
                // Residuals, Jacobians, and the channel's offset.
                let mut rows = Vec::with_capacity(r.len());
                let (mut re, mut im) = (0.0, 0.0);
                for i in r.clone() {
                    let psi = s * self.phase(set, f, i, &xp, &mut buf);
                    let mut jac = Vector3::zeros();
                    for ax in (0..3).filter(|ax| free[*ax]) {
                        let mut lo = xp;
                        let mut hi = xp;
                        lo[ax] -= H;
                        hi[ax] += H;
                        let d = super::wrap(
                            self.phase(set, f, i, &hi, &mut buf)
                                - self.phase(set, f, i, &lo, &mut buf),
                        );
                        jac[ax] = -s * d / (2.0 * H);
                    }
                    let (sn, cs) = (set.phase[i] - psi).sin_cos();
                    re += set.w[i] * cs;
                    im += set.w[i] * sn;
                    rows.push((set.phase[i] - psi, jac, set.w[i]));
                }
                let c = im.atan2(re);
                let (mut wg, mut wr, mut ww) = (Vector3::zeros(), 0.0, 0.0);
                for (v, jac, w) in rows {
                    let res = super::wrap(v - c);
                    a += (w * jac) * jac.transpose();
                    g += (w * res) * jac;
                    wg += w * jac;
                    wr += w * res;
                    ww += w;
                }
                if ww > 0.0 {
                    a -= wg * wg.transpose() / ww;
                    g -= wg * (wr / ww);
                }
            }
            for ax in (0..3).filter(|ax| !free[*ax]) {
                for b in 0..3 {
                    a[(ax, b)] = 0.0;
                    a[(b, ax)] = 0.0;
                }
                a[(ax, ax)] = 1.0;
                g[ax] = 0.0;
            }
            for d in 0..3 {
                a[(d, d)] += 1e-9 * (1.0 + a[(d, d)]);
            }
            let Some(step) = a.lu().solve(&(-g)) else {
                break;
            };
            // Shrink the step until it raises the score.
            let mut t = 1.0;
            let mut moved = false;
            while t > 1e-3 {
                let y = region.clamp(&(x + step * t));
                let hy = self.hologram(set, s, &y);
                if hy > h {
                    moved = (y - x).norm() > 1e-7;
                    (x, h) = (y, hy);
                    break;
                }
                t /= 4.0;
            }
            if !moved {
                break;
            }
        }
        (x, h)
    }

    /// Compass (coordinate pattern) search from `x` with first step `step`.
    fn compass(
        &self,
        set: &Culled,
        s: f64,
        mut x: Vector3<f64>,
        free: [bool; 3],
        region: &Region,
        mut step: f64,
    ) -> (Vector3<f64>, f64) {
        let mut h = self.hologram(set, s, &x);
        while step >= MIN_STEP_M {
            let mut moved = false;
            for a in (0..3).filter(|a| free[*a]) {
                for sign in [1.0, -1.0] {
                    let mut y = x;
                    y[a] += sign * step;
                    let y = region.clamp(&y);
                    if (y - x).norm() < 1e-12 {
                        continue;
                    }
                    let hy = self.hologram(set, s, &y);
                    if hy > h {
                        (x, h, moved) = (y, hy, true);
                        break;
                    }
                }
            }
            if !moved {
                step /= 2.0;
            }
        }
        (x, h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag_pattern_is_the_rf_default_and_axes_cover_the_hemisphere() {
        assert_eq!(TAG, DipolePattern::default());
        let a: Vec<Vector3<f64>> = axes(AXES).collect();
        assert!(
            a.iter()
                .all(|v| (v.norm() - 1.0).abs() < 1e-12 && v.z > 0.0)
        );
        // Every direction of the hemisphere is within 20 degrees of an axis
        // (up to sign: a dipole's pattern is the same both ways).
        for i in 0..200 {
            let v = axes(200).nth(i).unwrap();
            let best = a.iter().map(|q| q.dot(&v).abs()).fold(0.0, f64::max);
            assert!(best > 20f64.to_radians().cos(), "{v:?}: {best}");
        }
    }

    /// Shelving around a tag at the origin's aisle: bays of 1.2 m along x
    /// in rows 2.4 m apart, each bay five two-sided boards with a 6 dB
    /// loss, a back panel and a divider, over a floor; `n` planes in all.
    fn store(n: usize) -> Vec<Reflector> {
        let panel =
            |o: [f64; 3], normal: [f64; 3], u: [f64; 3], half: [f64; 2], loss: f64| Reflector {
                name: String::new(),
                origin: o,
                normal,
                u,
                half_extent: Some(half),
                coefficient: -0.8,
                transmission_loss_db: loss,
            };
        let mut out = vec![Reflector::floor(0.0, -0.4)];
        'bays: for k in 0usize.. {
            // Bays ordered outward: x index -k/2.., rows alternating sides.
            let i = if k % 2 == 0 {
                (k / 2) as f64
            } else {
                -((k / 2 + 1) as f64)
            };
            for row in [0.0, -1.0, 1.0] {
                let y = 1.2 + 2.4 * row;
                let x = 1.2 * (i % 9.0);
                let yb = y + 2.4 * (i / 9.0).trunc();
                for z in [0.3, 0.7, 1.1, 1.5, 1.9] {
                    for nz in [1.0, -1.0] {
                        out.push(panel(
                            [x, yb + 0.2, z],
                            [0.0, 0.0, nz],
                            [1.0, 0.0, 0.0],
                            [0.6, 0.2],
                            6.0,
                        ));
                    }
                }
                out.push(panel(
                    [x, yb + 0.4, 1.1],
                    [0.0, -1.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [0.6, 1.1],
                    0.0,
                ));
                out.push(panel(
                    [x + 0.6, yb + 0.2, 1.1],
                    [-1.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.2, 1.1],
                    3.0,
                ));
                if out.len() >= n {
                    break 'bays;
                }
            }
        }
        out.truncate(n);
        out
    }

    /// A sweep of the aisle at y = 0 past a tag on the first shelf, four
    /// channels, phase from the image-source model at the tag (offset 0).
    fn sweep(model: &SceneModel, tag: &Vector3<f64>) -> ReadSet {
        let mut set = ReadSet {
            n_groups: 4,
            group: (0..4).collect(),
            ..ReadSet::default()
        };
        for f in 0..4 {
            let lambda = 0.33 - 0.005 * f as f64;
            set.k
                .push(model.scale * 4.0 * std::f64::consts::PI / lambda);
            let start = set.pos.len();
            for j in 0..40 {
                let t = j as f64 / 39.0;
                set.pos.push(Vector3::new(
                    -1.0 + 2.0 * t,
                    0.0,
                    1.0 + 0.15 * (6.0 * t + f as f64).sin(),
                ));
                set.bore.push(Vector3::y());
                set.w.push(1.0);
            }
            set.ranges.push(start..set.pos.len());
        }
        set.total_w = set.w.len() as f64;
        let all = Culled::all(&set);
        let mut buf = Vec::new();
        let phase: Vec<f64> = (0..4)
            .flat_map(|f| set.ranges[f].clone().map(move |i| (f, i)))
            .map(|(f, i)| model.phase(&all, f, i, &Point3::from(*tag), &mut buf))
            .collect();
        set.phase = phase;
        set
    }

    #[test]
    fn culling_the_planes_gives_the_same_search_result() {
        let patterns = [PatchPattern::default()];
        let tag = Vector3::new(0.1, 1.05, 0.95);
        let region = Region::from_array([-3.0, 0.3, 0.0, 3.0, 2.0, 2.5]);
        for n in [20, 300] {
            let model = |cull_planes| SceneModel {
                reflectors: store(n),
                patterns: &patterns,
                scale: 1.0,
                tag_axis: None,
                cull_planes,
            };
            let set = sweep(&model(false), &tag);
            let x0 = tag + Vector3::new(0.03, -0.02, 0.01);
            let free = [true, true, false];
            let run = |cull| model(cull).search(&set, 1.0, &x0, free, &region, 0.08, false);
            let (full, culled) = (run(false), run(true));
            assert!(
                (full.0 - culled.0).norm() <= 1e-12,
                "{n} planes: {full:?} vs {culled:?}"
            );
            assert!(
                (full.1 - culled.1).abs() <= 1e-12,
                "{n} planes: {full:?} vs {culled:?}"
            );
            // And it is a real search: the noise-free tag is found.
            assert!(
                (culled.0 - tag).xy().norm() < 2e-3,
                "{n} planes: {culled:?}"
            );
            let box_ = Aabb::around(&Point3::from(x0), 0.08 + CULL_PAD_M);
            let kept = Culled::new(&set, &model(true).reflectors, box_).mean_kept();
            if n == 300 {
                assert!(kept < 0.2 * n as f64, "{kept} of {n} planes kept per read");
            }
        }
    }

    #[test]
    fn grid_cells_stay_near_4_cm() {
        assert_eq!(grid(0.2), (5, 0.04));
        let (h, c) = grid(0.01);
        assert_eq!(h, 1);
        assert!((c - 0.01).abs() < 1e-15);
        let (h, c) = grid(0.43);
        assert_eq!(h, 11);
        assert!((c * 11.0 - 0.43).abs() < 1e-12);
    }
}
