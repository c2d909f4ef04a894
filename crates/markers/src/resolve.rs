//! The planar ambiguity resolved frame by frame, in time order: one camera
//! pose per frame ([`crate::joint`]), or none, never a mirrored one.
//!
//! - The joint pose of the frame's mapped markers
//!   ([`crate::joint::solve_joint`], one marker or many, started from every
//!   planar solution and the predicted pose); a mirrored solution of one
//!   marker reprojects the others' corners far off, so it never wins, and
//!   a marker that still disagrees is rejected.
//! - Few, small or coplanar markers (always a lone one) can leave two local
//!   minima, the planar ambiguity of the whole target. They are one when
//!   they differ by less than `same_solution_deg`. Otherwise the
//!   *prediction* (the last two accepted poses extrapolated at constant
//!   velocity, or the last one, if not older than `max_prediction_age_s`)
//!   decides when one minimum is within `prediction_gate_deg` of it and the
//!   other at least `prediction_margin_deg` further; if the reprojection
//!   errors clearly prefer the other one (`ambiguity_ratio`), the frame is
//!   dropped as a conflict. Without a discriminating prediction, the
//!   reprojection error decides when it is clear; otherwise the frame is
//!   dropped as ambiguous.
//! - A pose less certain than `max_position_sigma_m` (the covariance's
//!   largest position sigma) is dropped: the smoother bridges the frame.

use nalgebra::UnitQuaternion;
use tagtwin_core::{Camera, Pose};

use crate::joint::{JointConfig, JointPose, MarkerView, refine_joint, solve_joint};

/// How a frame's pose was chosen among the local minima of its markers'
/// reprojection error (the planar ambiguity).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// One minimum (or two closer than `same_solution_deg`).
    Unambiguous,
    /// The other minimum's reprojection error is clearly larger.
    ByReprojection,
    /// The minimum consistent with the predicted pose.
    ByPrediction,
}

/// Why a frame with mapped markers gives no pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dropped {
    /// Two minima that neither the reprojection error nor the prediction
    /// tells apart.
    Ambiguous,
    /// The prediction and the reprojection error prefer different minima.
    Conflict,
    /// The pose is less certain than `max_position_sigma_m`.
    Uncertain,
    /// No start gave a pose (corners behind the camera, singular fit).
    NoSolution,
}

/// What became of one frame's mapped markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FramePose {
    /// No mapped marker in view.
    NoMarker,
    /// A joint pose of this many agreeing markers (two or more).
    Joint(usize, Choice),
    /// A lone marker's pose.
    Lone(Choice),
    /// No pose.
    Dropped(Dropped),
}

impl FramePose {
    /// A short name for tables and CSV (`joint`, `joint-by-prediction`,
    /// `lone-by-reprojection`, `dropped-ambiguous`, `no-marker`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            FramePose::NoMarker => "no-marker",
            FramePose::Joint(_, Choice::Unambiguous) => "joint",
            FramePose::Joint(_, Choice::ByReprojection) => "joint-by-reprojection",
            FramePose::Joint(_, Choice::ByPrediction) => "joint-by-prediction",
            FramePose::Lone(Choice::Unambiguous) => "lone-unambiguous",
            FramePose::Lone(Choice::ByReprojection) => "lone-by-reprojection",
            FramePose::Lone(Choice::ByPrediction) => "lone-by-prediction",
            FramePose::Dropped(Dropped::Ambiguous) => "dropped-ambiguous",
            FramePose::Dropped(Dropped::Conflict) => "dropped-conflict",
            FramePose::Dropped(Dropped::Uncertain) => "dropped-uncertain",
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

fn dropped(why: Dropped) -> ResolvedFrame {
    ResolvedFrame {
        pose: None,
        outcome: FramePose::Dropped(why),
    }
}

fn accept(p: JointPose, choice: Choice, cfg: &JointConfig) -> ResolvedFrame {
    if p.position_sigma_m().max() > cfg.max_position_sigma_m {
        return dropped(Dropped::Uncertain);
    }
    let n = p.used.len();
    ResolvedFrame {
        pose: Some(p),
        outcome: if n >= 2 {
            FramePose::Joint(n, choice)
        } else {
            FramePose::Lone(choice)
        },
    }
}

/// One frame: the joint pose of its mapped markers (one or more), its
/// planar ambiguity resolved, given the pose `predicted` for its time
/// (`T_WC`).
pub fn resolve_frame(
    views: &[MarkerView],
    camera: &Camera,
    cfg: &JointConfig,
    predicted: Option<&Pose>,
) -> ResolvedFrame {
    if views.is_empty() {
        return ResolvedFrame {
            pose: None,
            outcome: FramePose::NoMarker,
        };
    }
    let extra: Vec<Pose> = predicted.map(|p| p.inverse()).into_iter().collect();
    let Some(best) = solve_joint(views, camera, cfg, &extra) else {
        return dropped(Dropped::NoSolution);
    };
    let Some((alt, alt_rms)) = best.alternative else {
        return accept(best, Choice::Unambiguous, cfg);
    };
    let cw = best.camera_from_world;
    if alt.rotation.angle_to(&cw.rotation).to_degrees() < cfg.same_solution_deg {
        return accept(best, Choice::Unambiguous, cfg);
    }
    let sigma = views
        .iter()
        .filter(|v| best.used.contains(&v.id))
        .map(|v| v.corner_sigma_px(cfg))
        .fold(f64::INFINITY, f64::min);
    let clear = alt_rms > cfg.ambiguity_ratio * best.rms_px && alt_rms > 2.0 * sigma;
    if let Some(p) = predicted {
        let d_best = cw.inverse().rotation.angle_to(&p.rotation).to_degrees();
        let d_alt = alt.inverse().rotation.angle_to(&p.rotation).to_degrees();
        if d_best <= cfg.prediction_gate_deg && d_alt - d_best >= cfg.prediction_margin_deg {
            return accept(best, Choice::ByPrediction, cfg);
        }
        if d_alt <= cfg.prediction_gate_deg && d_best - d_alt >= cfg.prediction_margin_deg {
            if clear {
                return dropped(Dropped::Conflict);
            }
            let used: Vec<MarkerView> = views
                .iter()
                .filter(|v| best.used.contains(&v.id))
                .cloned()
                .collect();
            return match refine_joint(&used, camera, cfg, &alt) {
                Some(mut q) => {
                    q.rejected = best.rejected.clone();
                    accept(q, Choice::ByPrediction, cfg)
                }
                None => dropped(Dropped::NoSolution),
            };
        }
    }
    if clear {
        accept(best, Choice::ByReprojection, cfg)
    } else {
        dropped(Dropped::Ambiguous)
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
        let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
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
            map_sigma_px: 0.0,
        };
        // (The ambiguity, not the covariance gate, is under test.)
        let cfg = JointConfig {
            max_position_sigma_m: 1.0,
            ..JointConfig::default()
        };
        // Without a prediction: the true pose (when the mirrored minimum
        // reprojects clearly worse) or nothing, never the mirrored one.
        let r = resolve_frame(std::slice::from_ref(&view), &cam, &cfg, None);
        match &r.pose {
            Some(p) => {
                assert_eq!(r.outcome, FramePose::Lone(Choice::ByReprojection));
                let got = p.world_from_camera();
                assert!(got.rotation.angle_to(&wc.rotation).to_degrees() < 0.01);
            }
            None => assert_eq!(r.outcome, FramePose::Dropped(Dropped::Ambiguous)),
        }
        let near = Pose::from_parts(
            wc.translation,
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.05) * wc.rotation,
        );
        let r = resolve_frame(std::slice::from_ref(&view), &cam, &cfg, Some(&near));
        assert_eq!(r.outcome, FramePose::Lone(Choice::ByPrediction));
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
