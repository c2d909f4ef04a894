//! The ATE of every stage of a pipeline (raw observations, window
//! estimates, filtered and smoothed states) against one reference, without
//! alignment, as `tagtwin track --truth` reports it ([`track_stage_ates`]
//! for a [`tagtwin_track::Track`]).

use tagtwin_core::{Pose, Trajectory};
use tagtwin_track::{StateSample, Track};

use super::{AlignMode, PoseErrorStats, TrajEvalConfig, TrajEvalError, ape_translation};

/// The ATE of one stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageAte {
    /// The stage's name, e.g. "raw" or "smoothed".
    pub name: String,
    /// Translation error statistics, metres.
    pub translation_m: PoseErrorStats,
    /// Root mean square rotation error, degrees.
    pub rotation_rmse_deg: f64,
}

/// The root mean square of the rotation angle between paired poses,
/// degrees (0 for no pairs).
pub fn rotation_rmse_deg(reference: &[Pose], estimate: &[Pose]) -> f64 {
    let n = reference.len().max(1) as f64;
    let sse: f64 = reference
        .iter()
        .zip(estimate)
        .map(|(r, e)| r.rotation.angle_to(&e.rotation).to_degrees().powi(2))
        .sum();
    (sse / n).sqrt()
}

/// The ATE of poses at scattered times (per observation, per window)
/// against `reference` interpolated at those times; poses outside the
/// reference's span are left out. `None` when no pose can be compared.
pub fn stage_ate_scattered(
    name: &str,
    poses: impl IntoIterator<Item = (f64, Pose)>,
    reference: &Trajectory,
) -> Option<StageAte> {
    let (reference_poses, estimate): (Vec<Pose>, Vec<Pose>) = poses
        .into_iter()
        .filter_map(|(t, p)| reference.interpolate(t).map(|r| (r, p)))
        .unzip();
    let errors = ape_translation(&reference_poses, &estimate);
    Some(StageAte {
        name: name.to_string(),
        translation_m: PoseErrorStats::of(&errors)?,
        rotation_rmse_deg: rotation_rmse_deg(&reference_poses, &estimate),
    })
}

/// The ATE of a stage's trajectory, associated with `reference` by
/// timestamp as evo does (default settings, no alignment).
pub fn stage_ate_trajectory(
    name: &str,
    estimate: &Trajectory,
    reference: &Trajectory,
) -> Result<StageAte, TrajEvalError> {
    let cfg = TrajEvalConfig {
        align: AlignMode::None,
        rpe: None,
        ..TrajEvalConfig::default()
    };
    let ev = super::evaluate_trajectories(reference, estimate, &cfg)?;
    Ok(StageAte {
        name: name.to_string(),
        translation_m: ev.ape_translation_m,
        rotation_rmse_deg: rotation_rmse_deg(&ev.reference, &ev.estimate),
    })
}

/// The ATE of every stage of a marker track against `reference`: "raw"
/// (the accepted per-observation poses) and "windows" (the k-means
/// estimates) at their scattered times, when any can be compared; then the
/// "filtered" and "smoothed" trajectories, associated as evo does.
pub fn track_stage_ates(
    track: &Track,
    reference: &Trajectory,
) -> Result<Vec<StageAte>, TrajEvalError> {
    let states = |stage: &'static str, states: &[StateSample]| {
        let est = Trajectory::new(
            states.iter().map(|s| s.time_s).collect(),
            states.iter().map(|s| s.world_from_device).collect(),
        )
        .map_err(|source| TrajEvalError::NotATrajectory { stage, source })?;
        stage_ate_trajectory(stage, &est, reference)
    };
    let mut rows = Vec::new();
    rows.extend(stage_ate_scattered(
        "raw",
        track.accepted().map(|r| (r.time_s, r.world_from_device)),
        reference,
    ));
    rows.extend(stage_ate_scattered(
        "windows",
        track
            .windows
            .iter()
            .map(|w| (w.time_s, w.world_from_device)),
        reference,
    ));
    rows.push(states("filtered", &track.filtered)?);
    rows.push(states("smoothed", &track.smoothed)?);
    Ok(rows)
}

/// What a marker track made of `input` (its name, e.g. the observations
/// file): frames, observations accepted and rejected by reason, window
/// estimates, the trajectory's span and the gaps longer than `max_gap_s`
/// it did not bridge; three lines, no newline at the end.
pub fn track_summary(track: &Track, input: &str, max_gap_s: f64) -> String {
    let (seen, accepted, counts) = track.screened.totals();
    let frames = track.screened.diagnostics.len();
    let blind = track
        .screened
        .diagnostics
        .iter()
        .filter(|d| d.seen == 0)
        .count();
    let (t0, t1) = track.trajectory.span_s().unwrap_or((0.0, 0.0));
    let gaps = if track.gaps.is_empty() {
        format!("gaps longer than {max_gap_s} s: none")
    } else {
        let list: Vec<String> = track
            .gaps
            .iter()
            .map(|g| format!("{:.3}..{:.3} s", g.start_s, g.end_s))
            .collect();
        format!(
            "gaps longer than {max_gap_s} s (not bridged): {}: {}",
            track.gaps.len(),
            list.join(", ")
        )
    };
    format!(
        "tracked {input}: {frames} frames ({blind} with no marker), {seen} observations: {accepted} accepted, {} rejected ({counts})\n  {} window estimates; trajectory: {} poses over {t0:.3}..{t1:.3} s ({:.3} s)\n  {gaps}",
        seen - accepted,
        track.windows.len(),
        track.trajectory.len(),
        t1 - t0
    )
}

/// The stages as a table under `heading` (one line, without its newline):
/// poses, rmse, mean, median and max of the translation error, and the
/// rotation rmse.
pub fn stage_ate_table(heading: &str, rows: &[StageAte]) -> String {
    let mut s = format!("{heading}\n");
    s.push_str(&format!(
        "{:<10} {:>6} {:>9} {:>9} {:>9} {:>9} {:>12}\n",
        "stage", "poses", "rmse", "mean", "median", "max", "rot_rmse"
    ));
    for r in rows {
        let t = r.translation_m;
        s.push_str(&format!(
            "{:<10} {:>6} {:>8.4}m {:>8.4}m {:>8.4}m {:>8.4}m {:>9.3}deg\n",
            r.name, t.n, t.rmse, t.mean, t.median, t.max, r.rotation_rmse_deg
        ));
    }
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    use super::*;

    fn line(n: usize, dy: f64, yaw_rad: f64) -> Trajectory {
        let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
        let poses = times
            .iter()
            .map(|&t| {
                Pose::from_parts(
                    Translation3::new(t, dy, 0.0),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad),
                )
            })
            .collect();
        Trajectory::new(times, poses).unwrap()
    }

    #[test]
    fn a_shifted_and_turned_stage_has_that_error() {
        let truth = line(11, 0.0, 0.0);
        let est = line(11, 0.02, 1f64.to_radians());
        let row = stage_ate_trajectory("smoothed", &est, &truth).unwrap();
        assert_eq!(row.translation_m.n, 11);
        assert!((row.translation_m.rmse - 0.02).abs() < 1e-12);
        assert!((row.rotation_rmse_deg - 1.0).abs() < 1e-9);
        // Scattered poses between the reference's stamps are compared with
        // the interpolated reference; one outside its span is left out.
        let scattered = [
            (0.05, est.poses()[0]),
            (0.55, est.poses()[5]),
            (9.0, est.poses()[0]),
        ];
        let raw = stage_ate_scattered("raw", scattered, &truth).unwrap();
        assert_eq!(raw.translation_m.n, 2);
        assert!(stage_ate_scattered("raw", [], &truth).is_none());
        let table = stage_ate_table("ATE:", &[raw, row]);
        assert_eq!(table.lines().count(), 4, "{table}");
        assert!(table.contains("smoothed       11"), "{table}");
    }
}
