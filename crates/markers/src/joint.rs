//! One camera pose per frame from the corners of every mapped marker in
//! view (joint planar PnP), with a robust loss, per-marker outlier
//! rejection and the pose's covariance.
//!
//! **Unknowns.** `T_CW` (camera from world), perturbed on the left:
//! `R ← exp([ω]ₓ) R`, `t ← t + v`, `δ = [ω; v]`.
//!
//! **Residuals.** For marker `i` (known `T_WMᵢ`, side `sᵢ`) and corner `k`
//! (`X_k` = `(∓sᵢ/2, ±sᵢ/2, 0)` in OpenCV's order) seen at pixel `u_ik`:
//! `r_ik = π(T_CW T_WMᵢ X_k) − u_ik ∈ R²`, with `π` the full camera model
//! (OpenCV distortion included), stacked over every corner of every marker.
//!
//! **Corner precision.** `σᵢ = σ₀ √(L_ref / Lᵢ)`, `Lᵢ` the marker's
//! shortest image side in pixels: a corner is the intersection of two
//! edge-line fits whose error falls as the square root of the edge length,
//! so small and grazing (foreshortened) markers count less, smoothly,
//! instead of being cut by one threshold.
//!
//! **Robust loss.** Huber on the normalised corner error `eᵢₖ = |r_ik| / σᵢ`:
//! `ρ(e) = e²/2` for `e ≤ c`, `c e − c²/2` beyond, minimised by
//! Levenberg–Marquardt with iteratively reweighted normal equations
//! `(JᵀWJ + μ diag(JᵀWJ)) δ = −JᵀW r`, `W = diag(wᵢₖ / σᵢ²)`,
//! `wᵢₖ = min(1, c / eᵢₖ)` (numerical `J = ∂r/∂δ`).
//!
//! **Outliers.** A marker whose corner RMS under the joint pose exceeds
//! [`JointConfig::max_marker_rms_px`] (and `4 σᵢ`) disagrees with the
//! others: the worst such marker is dropped and the pose solved again.
//!
//! **Start.** Every planar solution of every marker gives a candidate
//! `T_CW = T_CMᵢ T_WMᵢ⁻¹`; the candidates are scored by the robust cost of
//! *all* corners, and LM starts from the best two distinct ones. A mirrored
//! solution of one marker reprojects the others' corners far off, so the
//! joint pose resolves the planar ambiguity whenever two markers are seen.
//!
//! **Covariance.** `Σ_δ = (JᵀWJ)⁻¹ max(1, χ²/ν)` at the solution (the
//! weights above, so `σᵢ` sets the scale; `χ² ≈ 2 Σρ`, `ν = 8n − 6`
//! degrees of freedom, so residuals larger than the model widen it).
//! The LM runs from the best three distinct starts; a second local
//! minimum more than 2 degrees away is returned as the alternative (the
//! planar ambiguity of the whole target, as for coplanar markers seen
//! small), for [`crate::resolve`] to decide. The camera centre in the world,
//! `c = −Rᵀ t`, has `∂c/∂δ = [−Rᵀ[t]ₓ, −Rᵀ]`, so `Σ_c = J_c Σ_δ J_cᵀ`;
//! the orientation `R_WC = Rᵀ` becomes `Rᵀ exp(−[ω]ₓ)`, a rotation by
//! `−ω` about axes of `C`, so its covariance in `C` is `Σ_ω` itself.

use nalgebra::{Matrix6, Point3, Translation3, UnitQuaternion, Vector3, Vector6};
use serde::Deserialize;
use tagtwin_core::{Camera, Pose};

/// Settings of the joint pose and of the planar ambiguity's resolution
/// (the `[detect.frame_pose]` table of `tagtwin track --config`).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointConfig {
    /// How the frames' poses are formed.
    pub mode: FramePoseMode,
    /// `σ₀`: corner precision of a marker whose shortest side is
    /// `reference_side_px`, pixels. Default 0.25 (blurred, noisy corners;
    /// sharp renders are nearer 0.1).
    pub corner_sigma_px: f64,
    /// `L_ref`, pixels. Default 50.
    pub reference_side_px: f64,
    /// Huber threshold `c`, in units of `σᵢ`. Default 3.
    pub huber_sigmas: f64,
    /// A marker whose corner RMS under the joint pose is above this (and
    /// above `4 σᵢ`) is rejected as disagreeing, pixels. Default 2.
    pub max_marker_rms_px: f64,
    /// A lone marker's planar solutions are told apart by reprojection
    /// when the worse one's RMS error is this many times the better one's
    /// (and above `2 σᵢ`). Default 3.
    pub ambiguity_ratio: f64,
    /// The two solutions of a lone marker closer than this in rotation are
    /// one (no ambiguity to resolve), degrees. Default 3.
    pub same_solution_deg: f64,
    /// A predicted pose older than this is not used, s. Default 0.5.
    pub max_prediction_age_s: f64,
    /// A lone marker's solution is chosen by the prediction when it is
    /// within this rotation of the predicted pose, degrees. Default 15.
    pub prediction_gate_deg: f64,
    /// ... and the other solution is at least this much further, degrees.
    /// Default 6.
    pub prediction_margin_deg: f64,
    /// Frame poses whose camera position is less certain than this (one
    /// sigma, the largest axis, from the covariance) are not passed on, m;
    /// the others reach the Kalman filter weighed by that covariance.
    /// Default 0.15.
    pub max_position_sigma_m: f64,
    /// What becomes of markers whose ids the map lacks
    /// ([`crate::selfmap`]). Default [`UnmappedMarkers::Map`].
    pub unmapped: UnmappedMarkers,
    /// Frames whose pose from the map's markers is certain to this (the
    /// largest position sigma) are the anchors an unmapped marker is
    /// triangulated from, m. Default 0.01.
    pub anchor_sigma_m: f64,
    /// An unmapped marker is mapped when at least this many anchors saw
    /// it. Default 10.
    pub min_anchor_views: usize,
}

/// What becomes of the markers whose ids are not in the map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnmappedMarkers {
    /// Mapped from the frames whose poses the map's markers fix well, then
    /// used beside the map's markers ([`crate::selfmap`]). The default.
    #[default]
    Map,
    /// Not used.
    Ignore,
}

impl Default for JointConfig {
    fn default() -> Self {
        JointConfig {
            mode: FramePoseMode::Joint,
            corner_sigma_px: 0.25,
            reference_side_px: 50.0,
            huber_sigmas: 3.0,
            max_marker_rms_px: 2.0,
            ambiguity_ratio: 3.0,
            same_solution_deg: 3.0,
            max_prediction_age_s: 0.5,
            prediction_gate_deg: 15.0,
            prediction_margin_deg: 6.0,
            max_position_sigma_m: 0.15,
            unmapped: UnmappedMarkers::Map,
            anchor_sigma_m: 0.01,
            min_anchor_views: 10,
        }
    }
}

impl JointConfig {
    /// Check the values, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("corner_sigma_px", self.corner_sigma_px),
            ("reference_side_px", self.reference_side_px),
            ("huber_sigmas", self.huber_sigmas),
            ("max_marker_rms_px", self.max_marker_rms_px),
            ("ambiguity_ratio", self.ambiguity_ratio),
            ("same_solution_deg", self.same_solution_deg),
            ("max_prediction_age_s", self.max_prediction_age_s),
            ("prediction_gate_deg", self.prediction_gate_deg),
            ("prediction_margin_deg", self.prediction_margin_deg),
            ("max_position_sigma_m", self.max_position_sigma_m),
            ("anchor_sigma_m", self.anchor_sigma_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "detect.frame_pose.{name} must be a finite number > 0, got {v}"
                ));
            }
        }
        if self.min_anchor_views < 2 {
            return Err(format!(
                "detect.frame_pose.min_anchor_views must be at least 2, got {}",
                self.min_anchor_views
            ));
        }
        Ok(())
    }
}

/// How a frame's observations are formed from its markers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FramePoseMode {
    /// One pose per frame from every mapped marker's corners, the planar
    /// ambiguity resolved (the default).
    #[default]
    Joint,
    /// Every marker's own best planar solution, as detected (no joint
    /// solve, no ambiguity resolution).
    PerMarker,
}

/// One mapped marker seen in a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerView {
    /// Marker id.
    pub id: u32,
    /// Its image corners, OpenCV's order, pixels.
    pub corners: [[f64; 2]; 4],
    /// Printed side, m.
    pub size_m: f64,
    /// `T_WM` from the map.
    pub world_from_marker: Pose,
    /// Its planar solutions `T_CM` with their RMS errors, best first.
    pub solutions: Vec<(Pose, f64)>,
    /// The error of `world_from_marker` as a corner sigma in this view,
    /// pixels (0 for the map's markers; [`crate::selfmap`] for the others).
    pub map_sigma_px: f64,
}

impl MarkerView {
    /// Shortest image side, pixels.
    pub fn shortest_side_px(&self) -> f64 {
        (0..4)
            .map(|k| {
                let (a, b) = (self.corners[k], self.corners[(k + 1) % 4]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// `σᵢ` of the module doc, pixels (with `map_sigma_px` added in
    /// quadrature).
    pub fn corner_sigma_px(&self, cfg: &JointConfig) -> f64 {
        let side = self.shortest_side_px().max(1.0);
        let s = cfg.corner_sigma_px * (cfg.reference_side_px / side).sqrt();
        s.hypot(self.map_sigma_px)
    }

    fn object(&self) -> [Point3<f64>; 4] {
        let h = self.size_m / 2.0;
        [[-h, h], [h, h], [h, -h], [-h, -h]]
            .map(|[x, y]| self.world_from_marker * Point3::new(x, y, 0.0))
    }
}

/// A frame's camera pose from one or more markers.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPose {
    /// `T_CW`.
    pub camera_from_world: Pose,
    /// `Σ_δ` of the module doc (`δ = [ω; v]`, left perturbation of `T_CW`).
    pub covariance: Matrix6<f64>,
    /// RMS corner error of the markers used, pixels.
    pub rms_px: f64,
    /// Ids of the markers used.
    pub used: Vec<u32>,
    /// Ids of the markers rejected as disagreeing with the others.
    pub rejected: Vec<u32>,
    /// Another local minimum of the same markers (`T_CW`, RMS pixels), more
    /// than 2 degrees away: the planar ambiguity, when the target is small.
    pub alternative: Option<(Pose, f64)>,
}

impl JointPose {
    /// `T_WC`.
    pub fn world_from_camera(&self) -> Pose {
        self.camera_from_world.inverse()
    }

    /// Covariance of the camera centre `c = −Rᵀ t` in `W`, m²
    /// (`Σ_c = J_c Σ_δ J_cᵀ` of the module doc).
    pub fn position_covariance_m2(&self) -> nalgebra::Matrix3<f64> {
        let r = self
            .camera_from_world
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let t = self.camera_from_world.translation.vector;
        let mut jc = nalgebra::Matrix3x6::zeros();
        jc.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-r.transpose() * t.cross_matrix()));
        jc.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r.transpose()));
        let s = jc * self.covariance * jc.transpose();
        (s + s.transpose()) * 0.5
    }

    /// One-sigma position of the camera centre per axis of `W`, m.
    pub fn position_sigma_m(&self) -> Vector3<f64> {
        let s = self.position_covariance_m2();
        Vector3::new(s[(0, 0)].sqrt(), s[(1, 1)].sqrt(), s[(2, 2)].sqrt())
    }

    /// One-sigma orientation per axis of `C`, radians.
    pub fn rotation_sigma_rad(&self) -> Vector3<f64> {
        let s = &self.covariance;
        Vector3::new(s[(0, 0)].sqrt(), s[(1, 1)].sqrt(), s[(2, 2)].sqrt())
    }
}

fn perturb(p: &Pose, d: &Vector6<f64>) -> Pose {
    Pose::from_parts(
        Translation3::from(p.translation.vector + Vector3::new(d[3], d[4], d[5])),
        UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])) * p.rotation,
    )
}

/// The stacked problem of one frame.
struct Problem<'a> {
    views: &'a [&'a MarkerView],
    objects: Vec<[Point3<f64>; 4]>,
    sigmas: Vec<f64>,
    camera: &'a Camera,
    huber: f64,
}

impl Problem<'_> {
    /// Residuals (2 per corner), `None` if a corner is behind the camera.
    fn residuals(&self, cw: &Pose, out: &mut Vec<f64>) -> Option<()> {
        out.clear();
        for (v, obj) in self.views.iter().zip(&self.objects) {
            for (o, c) in obj.iter().zip(&v.corners) {
                let p = self.camera.project(&(cw * o))?;
                out.push(p.x - c[0]);
                out.push(p.y - c[1]);
            }
        }
        Some(())
    }

    /// Huber weight of each corner and the robust cost.
    fn weights(&self, r: &[f64], w: &mut Vec<f64>) -> f64 {
        w.clear();
        let mut cost = 0.0;
        for (c, pair) in r.chunks_exact(2).enumerate() {
            let s = self.sigmas[c / 4];
            let e = (pair[0] * pair[0] + pair[1] * pair[1]).sqrt() / s;
            if e <= self.huber {
                cost += 0.5 * e * e;
                w.push(1.0);
            } else {
                cost += self.huber * e - 0.5 * self.huber * self.huber;
                w.push(self.huber / e);
            }
        }
        cost
    }

    fn cost(&self, cw: &Pose) -> Option<f64> {
        let mut r = Vec::new();
        let mut w = Vec::new();
        self.residuals(cw, &mut r)?;
        Some(self.weights(&r, &mut w))
    }

    /// `JᵀWJ` and `JᵀW r` at `cw`.
    fn normal_equations(
        &self,
        cw: &Pose,
        r: &[f64],
        w: &[f64],
    ) -> Option<(Matrix6<f64>, Vector6<f64>)> {
        let mut jac = vec![[0.0; 6]; r.len()];
        let mut rp = Vec::with_capacity(r.len());
        let scale = cw.translation.vector.norm().max(0.1);
        for k in 0..6 {
            let eps = if k < 3 { 1e-7 } else { 1e-7 * scale };
            let mut d = Vector6::zeros();
            d[k] = eps;
            self.residuals(&perturb(cw, &d), &mut rp)?;
            for i in 0..r.len() {
                jac[i][k] = (rp[i] - r[i]) / eps;
            }
        }
        let mut jtj = Matrix6::zeros();
        let mut jtr = Vector6::zeros();
        for i in 0..r.len() {
            let c = i / 2;
            let wi = w[c] / self.sigmas[c / 4].powi(2);
            for a in 0..6 {
                jtr[a] += wi * jac[i][a] * r[i];
                for b in a..6 {
                    jtj[(a, b)] += wi * jac[i][a] * jac[i][b];
                }
            }
        }
        for a in 0..6 {
            for b in 0..a {
                jtj[(a, b)] = jtj[(b, a)];
            }
        }
        Some((jtj, jtr))
    }

    /// Levenberg–Marquardt with IRLS Huber weights from `start`; the pose,
    /// its robust cost and `JᵀWJ` there.
    fn solve(&self, start: Pose) -> Option<(Pose, f64, Matrix6<f64>)> {
        let mut cw = start;
        let mut r = Vec::new();
        let mut w = Vec::new();
        self.residuals(&cw, &mut r)?;
        let mut cost = self.weights(&r, &mut w);
        let mut mu = 1e-3;
        let mut rc = Vec::new();
        let mut wc = Vec::new();
        for _ in 0..40 {
            let (jtj, jtr) = self.normal_equations(&cw, &r, &w)?;
            let mut improved = false;
            for _ in 0..8 {
                let mut damped = jtj;
                for a in 0..6 {
                    damped[(a, a)] += mu * jtj[(a, a)].max(1e-9);
                }
                let Some(step) = damped.cholesky().map(|c| c.solve(&(-jtr))) else {
                    mu *= 10.0;
                    continue;
                };
                let cand = perturb(&cw, &step);
                if self.residuals(&cand, &mut rc).is_some() {
                    let cc = self.weights(&rc, &mut wc);
                    if cc < cost {
                        let small = cost - cc < 1e-10 * cost.max(1e-12);
                        cw = cand;
                        std::mem::swap(&mut r, &mut rc);
                        std::mem::swap(&mut w, &mut wc);
                        cost = cc;
                        mu = (mu * 0.3).max(1e-10);
                        improved = !small;
                        break;
                    }
                }
                mu *= 10.0;
            }
            if !improved {
                break;
            }
        }
        let (jtj, _) = self.normal_equations(&cw, &r, &w)?;
        Some((cw, cost, jtj))
    }

    /// RMS corner error of view `i` under `cw`, pixels.
    fn marker_rms(&self, cw: &Pose, i: usize) -> Option<f64> {
        let mut s = 0.0;
        for (o, c) in self.objects[i].iter().zip(&self.views[i].corners) {
            let p = self.camera.project(&(cw * o))?;
            s += (p.x - c[0]).powi(2) + (p.y - c[1]).powi(2);
        }
        Some((s / 4.0).sqrt())
    }
}

/// The candidate `T_CW` of every planar solution of every view.
fn candidates(views: &[&MarkerView]) -> Vec<Pose> {
    views
        .iter()
        .flat_map(|v| {
            v.solutions
                .iter()
                .map(|(cm, _)| cm * v.world_from_marker.inverse())
        })
        .collect()
}

/// The joint pose of `views` (at least one), started from every planar
/// solution (and `extra` starts, e.g. a predicted pose); markers that
/// disagree with the others are dropped. `None` when no start gives a
/// pose with every used corner in front of the camera.
pub fn solve_joint(
    views: &[MarkerView],
    camera: &Camera,
    cfg: &JointConfig,
    extra: &[Pose],
) -> Option<JointPose> {
    solve(views, camera, cfg, extra, true)
}

/// The joint pose of `views` refined from `start` (`T_CW`) only, with the
/// same outlier rejection.
pub fn refine_joint(
    views: &[MarkerView],
    camera: &Camera,
    cfg: &JointConfig,
    start: &Pose,
) -> Option<JointPose> {
    solve(views, camera, cfg, std::slice::from_ref(start), false)
}

fn solve(
    views: &[MarkerView],
    camera: &Camera,
    cfg: &JointConfig,
    extra: &[Pose],
    from_solutions: bool,
) -> Option<JointPose> {
    let mut active: Vec<&MarkerView> = views.iter().collect();
    let mut rejected = Vec::new();
    loop {
        if active.is_empty() {
            return None;
        }
        let problem = Problem {
            views: &active,
            objects: active.iter().map(|v| v.object()).collect(),
            sigmas: active.iter().map(|v| v.corner_sigma_px(cfg)).collect(),
            camera,
            huber: cfg.huber_sigmas,
        };
        let own = if from_solutions {
            candidates(&active)
        } else {
            Vec::new()
        };
        let mut starts: Vec<(Pose, f64)> = own
            .into_iter()
            .chain(extra.iter().copied())
            .filter_map(|p| problem.cost(&p).map(|c| (p, c)))
            .collect();
        starts.sort_by(|a, b| a.1.total_cmp(&b.1));
        let mut picked: Vec<Pose> = Vec::new();
        for (p, _) in &starts {
            if picked
                .iter()
                .all(|q| q.rotation.angle_to(&p.rotation).to_degrees() > 2.0)
            {
                picked.push(*p);
            }
            if picked.len() == 3 {
                break;
            }
        }
        let mut minima: Vec<(Pose, f64, Matrix6<f64>)> = picked
            .into_iter()
            .filter_map(|p| problem.solve(p))
            .collect();
        minima.sort_by(|a, b| a.1.total_cmp(&b.1));
        let &(cw, cost, jtj) = minima.first()?;
        // The marker that disagrees most, if any does.
        let worst = (0..active.len())
            .filter_map(|i| problem.marker_rms(&cw, i).map(|e| (i, e)))
            .filter(|&(i, e)| e > cfg.max_marker_rms_px && e > 4.0 * problem.sigmas[i])
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = worst
            && active.len() > 1
        {
            rejected.push(active[i].id);
            active.remove(i);
            continue;
        }
        let rms = |cw: &Pose| {
            let sq: f64 = (0..active.len())
                .filter_map(|i| problem.marker_rms(cw, i))
                .map(|e| e * e)
                .sum();
            (sq / active.len() as f64).sqrt()
        };
        // The other local minimum (the planar ambiguity of the whole
        // target when the markers are few, small or coplanar).
        let alternative = minima
            .iter()
            .skip(1)
            .find(|m| m.0.rotation.angle_to(&cw.rotation).to_degrees() > 2.0)
            .map(|m| (m.0, rms(&m.0)));
        // Σ = (JᵀWJ)⁻¹, scaled up by the residuals when they exceed the
        // model (χ² / dof > 1; the robust cost is about χ² / 2).
        let dof = (8 * active.len()).saturating_sub(6).max(1) as f64;
        let scale = (2.0 * cost / dof).max(1.0);
        let covariance = jtj.try_inverse()? * scale;
        return Some(JointPose {
            camera_from_world: cw,
            covariance: (covariance + covariance.transpose()) * 0.5,
            rms_px: rms(&cw),
            used: active.iter().map(|v| v.id).collect(),
            rejected,
            alternative,
        });
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::pose::estimate_pose;

    fn camera() -> Camera {
        Camera {
            width: 960,
            height: 540,
            fx: 700.0,
            fy: 700.0,
            cx: 480.0,
            cy: 270.0,
            distortion: [0.05, -0.1, 0.0, 0.0, 0.0],
            device_from_camera: Pose::identity(),
            dictionary: None,
        }
    }

    /// Markers on the plane y = 0 facing -y, the camera 1.5 m in front.
    fn scene() -> (Pose, Vec<(u32, Pose)>) {
        let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let markers = [(0, -0.4, 0.0), (1, 0.4, 0.0), (2, 0.0, 0.3), (3, 0.3, -0.3)]
            .map(|(id, x, z)| (id, Pose::from_parts(Translation3::new(x, 0.0, z), face)))
            .to_vec();
        let world_from_camera = Pose::face_towards(
            &Point3::new(0.3, -1.5, 0.1),
            &Point3::new(0.0, 0.0, 0.0),
            &-Vector3::z(),
        );
        (world_from_camera.inverse(), markers)
    }

    fn view(cam: &Camera, cw: &Pose, id: u32, wm: Pose, shift: [f64; 2]) -> MarkerView {
        let mut v = MarkerView {
            id,
            corners: [[0.0; 2]; 4],
            size_m: 0.1,
            world_from_marker: wm,
            solutions: vec![],
            map_sigma_px: 0.0,
        };
        let obj = v.object();
        for (c, o) in v.corners.iter_mut().zip(&obj) {
            let p = cam.project(&(cw * o)).unwrap();
            *c = [p.x + shift[0], p.y + shift[1]];
        }
        let mp = estimate_pose(&v.corners, 0.1, cam).unwrap();
        v.solutions
            .push((mp.camera_from_marker, mp.reprojection_error_px));
        v.solutions.extend(mp.alternative);
        v
    }

    #[test]
    fn noise_free_markers_give_the_pose_exactly_and_an_outlier_is_rejected() {
        let cam = camera();
        let (cw, markers) = scene();
        let mut views: Vec<MarkerView> = markers
            .iter()
            .map(|(id, wm)| view(&cam, &cw, *id, *wm, [0.0, 0.0]))
            .collect();
        let cfg = JointConfig {
            corner_sigma_px: 0.1,
            ..JointConfig::default()
        };
        let j = solve_joint(&views, &cam, &cfg, &[]).unwrap();
        let dt = (j.camera_from_world.translation.vector - cw.translation.vector).norm();
        assert!(dt < 1e-6 && j.rms_px < 1e-6, "{dt} {}", j.rms_px);
        assert_eq!(j.used, vec![0, 1, 2, 3]);
        // Millimetres for four 10 cm markers 1.5 m away at 0.1 px (depth
        // is the worst axis).
        let s = j.position_sigma_m();
        assert!(s.iter().all(|v| *v > 0.0 && *v < 0.005), "{s}");
        // A marker moved 8 px in the image disagrees and is dropped.
        views[2] = view(&cam, &cw, 2, markers[2].1, [8.0, -3.0]);
        let j = solve_joint(&views, &cam, &cfg, &[]).unwrap();
        assert_eq!(j.rejected, vec![2]);
        let dt = (j.camera_from_world.translation.vector - cw.translation.vector).norm();
        assert!(dt < 1e-6, "{dt}");
    }

    #[test]
    fn the_joint_pose_ignores_a_mirrored_best_solution() {
        let cam = camera();
        let (cw, markers) = scene();
        let mut views: Vec<MarkerView> = markers
            .iter()
            .take(2)
            .map(|(id, wm)| view(&cam, &cw, *id, *wm, [0.0, 0.0]))
            .collect();
        // Marker 0 reports only a badly wrong "best" solution.
        let wrong = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.6);
        let cm = views[0].solutions[0].0;
        views[0].solutions = vec![(Pose::from_parts(cm.translation, wrong * cm.rotation), 0.1)];
        let j = solve_joint(&views, &cam, &JointConfig::default(), &[]).unwrap();
        let dr = j
            .camera_from_world
            .rotation
            .angle_to(&cw.rotation)
            .to_degrees();
        assert!(dr < 1e-4, "{dr}");
        assert!(j.rejected.is_empty());
    }
}
