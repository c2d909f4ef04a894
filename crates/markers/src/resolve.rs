//! The planar ambiguity resolved frame by frame, in time order: one camera
//! pose per frame ([`crate::joint`]), or none, never a mirrored one.
//!
//! - **Two or more mapped markers**: the joint pose
//!   ([`crate::joint::solve_joint`]); a mirrored solution of one marker
//!   reprojects the others' corners far off, so it is never the start that
//!   wins, and a marker that still disagrees is rejected.
//! - **A lone marker** has two planar solutions. They are one when they
//!   differ by less than `same_solution_deg`. Otherwise the *prediction*
//!   (the last two accepted poses extrapolated at constant velocity, or the
//!   last one, if not older than `max_prediction_age_s`) decides when one
//!   solution is within `prediction_gate_deg` of it and the other at least
//!   `prediction_margin_deg` further; if the reprojection errors clearly
//!   prefer the other one (`ambiguity_ratio`), the frame is dropped as a
//!   conflict. Without a discriminating prediction, the reprojection error
//!   decides when it is clear; otherwise the observation is dropped as
//!   ambiguous.

use nalgebra::UnitQuaternion;
use tagtwin_core::{Camera, Pose};

use crate::joint::{JointConfig, JointPose, MarkerView, solve_joint};

/// How a lone marker's solution was chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoneChoice {
    /// Its two solutions are one (seen nearly head-on), or it has one.
    Unambiguous,
    /// The other solution's reprojection error is clearly larger.
    ByReprojection,
    /// The solution consistent with the predicted pose.
    ByPrediction,
}

/// Why a frame with mapped markers gives no pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dropped {
    /// A lone marker whose two solutions neither the reprojection error
    /// nor the prediction tells apart.
    Ambiguous,
    /// The prediction and the reprojection error prefer different
    /// solutions.
    Conflict,
    /// No start gave a pose (corners behind the camera, singular fit).
    NoSolution,
}

/// What became of one frame's mapped markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FramePose {
    /// No mapped marker in view.
    NoMarker,
    /// A joint pose of this many markers (at least two agreeing).
    Joint(usize),
    /// A lone marker's pose.
    Lone(LoneChoice),
    /// No pose.
    Dropped(Dropped),
}

impl FramePose {
    /// A short name for tables and CSV (`joint`, `lone-unambiguous`,
    /// `lone-by-reprojection`, `lone-by-prediction`, `dropped-ambiguous`,
    /// `dropped-conflict`, `dropped-no-solution`, `no-marker`).
    pub fn name(&self) -> &'static str {
        match self {
            FramePose::NoMarker => "no-marker",
            FramePose::Joint(_) => "joint",
            FramePose::Lone(LoneChoice::Unambiguous) => "lone-unambiguous",
            FramePose::Lone(LoneChoice::ByReprojection) => "lone-by-reprojection",
            FramePose::Lone(LoneChoice::ByPrediction) => "lone-by-prediction",
            FramePose::Dropped(Dropped::Ambiguous) => "dropped-ambiguous",
            FramePose::Dropped(Dropped::Conflict) => "dropped-conflict",
            FramePose::Dropped(Dropped::NoSolution) => "dropped-no-solution",
        }
    }
}

/// One frame's result.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedFrame {
    /// The pose, when there is one.
    pub pose: Option<JointPose>,
    /// How it was formed, or why there is none.
    pub outcome: FramePose,
}

/// The pose predicted at `t` from the accepted `(time, T_WC)` history.
fn predict(history: &[(f64, Pose)], t: f64, max_age_s: f64) -> Option<Pose> {
    let &(t1, p1) = history.last()?;
    if (t - t1).abs() > max_age_s {
        return None;
    }
    match history.len().checked_sub(2).map(|i| history[i]) {
        Some((t0, p0)) if t1 - t0 > 1e-6 && t - t0 <= 2.0 * max_age_s => {
            let s = (t - t1) / (t1 - t0);
            let dv = p1.translation.vector - p0.translation.vector;
            let dq = p1.rotation * p0.rotation.inverse();
            let turn = UnitQuaternion::from_scaled_axis(dq.scaled_axis() * s);
            Some(Pose::from_parts(
                (p1.translation.vector + dv * s).into(),
                turn * p1.rotation,
            ))
        }
        _ => Some(p1),
    }
}

fn lone(
    view: &MarkerView,
    camera: &Camera,
    cfg: &JointConfig,
    predicted: Option<&Pose>,
) -> ResolvedFrame {
    let wc: Vec<Pose> = view
        .solutions
        .iter()
        .map(|(cm, _)| view.world_from_marker * cm.inverse())
        .collect();
    let errors: Vec<f64> = view.solutions.iter().map(|s| s.1).collect();
    let solve = |k: usize, choice: LoneChoice| {
        let one = MarkerView {
            solutions: vec![view.solutions[k]],
            ..view.clone()
        };
        match solve_joint(std::slice::from_ref(&one), camera, cfg, &[]) {
            Some(p) => ResolvedFrame {
                pose: Some(p),
                outcome: FramePose::Lone(choice),
            },
            None => dropped(Dropped::NoSolution),
        }
    };
    if wc.is_empty() {
        return dropped(Dropped::NoSolution);
    }
    if wc.len() == 1 || wc[0].rotation.angle_to(&wc[1].rotation).to_degrees() < cfg.same_solution_deg
    {
        return solve(0, LoneChoice::Unambiguous);
    }
    let sigma = view.corner_sigma_px(cfg);
    // Index of the solution the reprojection error clearly prefers.
    let by_error = if errors[1] > cfg.ambiguity_ratio * errors[0] && errors[1] > 2.0 * sigma {
        Some(0)
    } else if errors[0] > cfg.ambiguity_ratio * errors[1] && errors[0] > 2.0 * sigma {
        Some(1)
    } else {
        None
    };
    if let Some(p) = predicted {
        let d: Vec<f64> = wc
            .iter()
            .map(|w| w.rotation.angle_to(&p.rotation).to_degrees())
            .collect();
        let (near, far) = if d[0] <= d[1] { (0, 1) } else { (1, 0) };
        if d[near] <= cfg.prediction_gate_deg && d[far] - d[near] >= cfg.prediction_margin_deg {
            if by_error == Some(far) {
                return dropped(Dropped::Conflict);
            }
            return solve(near, LoneChoice::ByPrediction);
        }
    }
    match by_error {
        Some(k) => solve(k, LoneChoice::ByReprojection),
        None => dropped(Dropped::Ambiguous),
    }
}

fn dropped(why: Dropped) -> ResolvedFrame {
    ResolvedFrame {
        pose: None,
        outcome: FramePose::Dropped(why),
    }
}

/// One frame: the joint pose of its mapped markers, or a lone marker's
/// resolved pose, given the pose `predicted` for its time.
pub fn resolve_frame(
    views: &[MarkerView],
    camera: &Camera,
    cfg: &JointConfig,
    predicted: Option<&Pose>,
) -> ResolvedFrame {
    match views {
        [] => ResolvedFrame {
            pose: None,
            outcome: FramePose::NoMarker,
        },
        [one] => lone(one, camera, cfg, predicted),
        _ => match solve_joint(views, camera, cfg, &[]) {
            Some(p) if p.used.len() >= 2 => {
                let n = p.used.len();
                ResolvedFrame {
                    pose: Some(p),
                    outcome: FramePose::Joint(n),
                }
            }
            // Only one marker agreed with itself: treat it as lone.
            Some(p) => match views.iter().find(|v| p.used.first() == Some(&v.id)) {
                Some(v) => {
                    let mut r = lone(v, camera, cfg, predicted);
                    if let Some(q) = r.pose.as_mut() {
                        q.rejected = p.rejected;
                    }
                    r
                }
                None => dropped(Dropped::NoSolution),
            },
            None => dropped(Dropped::NoSolution),
        },
    }
}

/// Every frame `(time_s, mapped markers)`, in time order (the input may be
/// in any order; the result is in the input's).
pub fn resolve_frames(
    frames: &[(f64, Vec<MarkerView>)],
    camera: &Camera,
    cfg: &JointConfig,
) -> Vec<ResolvedFrame> {
    let mut order: Vec<usize> = (0..frames.len()).collect();
    order.sort_by(|&a, &b| frames[a].0.total_cmp(&frames[b].0));
    let mut out: Vec<Option<ResolvedFrame>> = vec![None; frames.len()];
    let mut history: Vec<(f64, Pose)> = Vec::new();
    for i in order {
        let (t, views) = &frames[i];
        let predicted = predict(&history, *t, cfg.max_prediction_age_s);
        let r = resolve_frame(views, camera, cfg, predicted.as_ref());
        if let Some(p) = &r.pose {
            history.push((*t, p.world_from_camera()));
            if history.len() > 2 {
                history.remove(0);
            }
        }
        out[i] = Some(r);
    }
    out.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::{Point3, Translation3, Vector3};

    #[test]
    fn a_lone_ambiguous_marker_follows_the_prediction_or_is_dropped() {
        let cam = Camera {
            width: 960,
            height: 540,
            fx: 700.0,
            fy: 700.0,
            cx: 480.0,
            cy: 270.0,
            distortion: [0.0; 5],
            device_from_camera: Pose::identity(),
            dictionary: None,
        };
        let face =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let wm = Pose::from_parts(Translation3::new(0.0, 0.0, 0.0), face);
        let wc = Pose::face_towards(
            &Point3::new(1.0, -2.0, 0.2),
            &Point3::new(0.0, 0.0, 0.0),
            &-Vector3::z(),
        );
        let cw = wc.inverse();
        let h = 0.05;
        let mut corners = [[0.0; 2]; 4];
        for (k, [x, y]) in [[-h, h], [h, h], [h, -h], [-h, -h]].iter().enumerate() {
            let p = cam.project(&(cw * wm * Point3::new(*x, *y, 0.0))).unwrap();
            corners[k] = [p.x, p.y];
        }
        let mp = crate::pose::estimate_pose(&corners, 0.1, &cam).unwrap();
        let (alt, _) = mp.alternative.unwrap();
        // Both solutions fit equally well (as under noise); the mirrored
        // one listed first.
        let view = MarkerView {
            id: 0,
            corners,
            size_m: 0.1,
            world_from_marker: wm,
            solutions: vec![(alt, 0.2), (mp.camera_from_marker, 0.2)],
        };
        let cfg = JointConfig::default();
        let r = resolve_frame(std::slice::from_ref(&view), &cam, &cfg, None);
        assert_eq!(r.outcome, FramePose::Dropped(Dropped::Ambiguous));
        let near = Pose::from_parts(
            wc.translation,
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.05) * wc.rotation,
        );
        let r = resolve_frame(std::slice::from_ref(&view), &cam, &cfg, Some(&near));
        assert_eq!(r.outcome, FramePose::Lone(LoneChoice::ByPrediction));
        let got = r.pose.unwrap().world_from_camera();
        assert!(got.rotation.angle_to(&wc.rotation).to_degrees() < 0.01);
    }

    #[test]
    fn the_prediction_extrapolates_at_constant_velocity() {
        let p = |x: f64, a: f64| {
            Pose::from_parts(
                Translation3::new(x, 0.0, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a),
            )
        };
        let h = [(0.0, p(0.0, 0.0)), (0.1, p(0.1, 0.1))];
        let q = predict(&h, 0.2, 0.5).unwrap();
        assert!((q.translation.vector.x - 0.2).abs() < 1e-12);
        assert!((q.rotation.angle() - 0.2).abs() < 1e-12);
        assert!(predict(&h, 0.7, 0.5).is_none());
    }
}
