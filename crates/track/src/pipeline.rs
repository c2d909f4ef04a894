//! The whole pipeline: screening, windows, Kalman filter and RTS smoother,
//! and the trajectory with its gaps.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use tagtwin_core::{Pose, Trajectory};

use crate::error::TrackError;
use crate::kalman::{Estimate, Noise, filter_smooth_cov};
use crate::observe::{
    FrameObservations, MarkerMap, QualityConfig, RawEstimate, Screened, screen_frames,
};
use crate::window::{WindowConfig, WindowEstimate, window_estimates};

/// The Kalman filter's noise model (II-C). The paper leaves `Q` and `R`
/// open; `Q` here is the white-acceleration model (see [`crate::kalman`]).
/// The defaults suit a handheld sweep at walking pace measured at 30 Hz
/// from markers 0.5-2 m away.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanConfig {
    /// Spectral density of the white acceleration of the position, m²/s³
    /// (the acceleration's standard deviation over 1 s is its square root).
    /// Default 0.5.
    pub position_psd_m2_s3: f64,

    /// `σ` of a window's position estimate per axis, m (`R = σ² I`).
    /// Default 0.01.
    pub position_sigma_m: f64,
    /// Spectral density of the white angular acceleration, rad²/s³.
    /// Default 1.0.
    pub rotation_psd_rad2_s3: f64,
    /// `σ` of a window's orientation per axis, degrees. Default 1.
    pub rotation_sigma_deg: f64,
    /// `σ` of the initial velocity per axis, m/s. Default 1.
    pub initial_speed_sigma_m_s: f64,
    /// `σ` of the initial angular rate per axis, degrees/s. Default 90.
    pub initial_turn_rate_sigma_deg_s: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        KalmanConfig {
            position_psd_m2_s3: 0.5,
            position_sigma_m: 0.01,
            rotation_psd_rad2_s3: 1.0,
            rotation_sigma_deg: 1.0,
            initial_speed_sigma_m_s: 1.0,
            initial_turn_rate_sigma_deg_s: 90.0,
        }
    }
}

impl KalmanConfig {
    /// Check the settings, naming the field that is wrong.
    pub fn validate(&self) -> Result<(), TrackError> {
        let fields = [
            ("kalman.position_psd_m2_s3", self.position_psd_m2_s3),
            ("kalman.position_sigma_m", self.position_sigma_m),
            ("kalman.rotation_psd_rad2_s3", self.rotation_psd_rad2_s3),
            ("kalman.rotation_sigma_deg", self.rotation_sigma_deg),
            (
                "kalman.initial_speed_sigma_m_s",
                self.initial_speed_sigma_m_s,
            ),
            (
                "kalman.initial_turn_rate_sigma_deg_s",
                self.initial_turn_rate_sigma_deg_s,
            ),
        ];
        for (field, value) in fields {
            if !(value.is_finite() && value > 0.0) {
                return Err(TrackError::InvalidConfig {
                    field,
                    value,
                    expected: "a finite number > 0",
                });
            }
        }
        Ok(())
    }

    fn position_noise(&self) -> Noise {
        Noise {
            psd: self.position_psd_m2_s3,
            measurement_var: self.position_sigma_m.powi(2),
            initial_rate_var: self.initial_speed_sigma_m_s.powi(2),
        }
    }

    fn rotation_noise(&self) -> Noise {
        Noise {
            psd: self.rotation_psd_rad2_s3,
            measurement_var: self.rotation_sigma_deg.to_radians().powi(2),
            initial_rate_var: self.initial_turn_rate_sigma_deg_s.to_radians().powi(2),
        }
    }
}

/// Where the output trajectory has poses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutputTimes {
    /// At every frame time within the covered spans (the filter predicts
    /// through frames without a window estimate and the smoother corrects
    /// them), plus the window estimates' times. The default.
    #[default]
    Frames,
    /// At the window estimates' times only (the paper's `PK_j`).
    Windows,
}

/// Every setting of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackConfig {
    /// The quality filters (II-B).
    pub quality: QualityConfig,
    /// The windows and their k-means (II-B).
    pub windows: WindowConfig,
    /// The Kalman filter and smoother (II-C).
    pub kalman: KalmanConfig,
    /// Longer stretches without accepted observations or window estimates
    /// are gaps: not bridged, reported, and the filter restarts after them,
    /// s. Use the same value as `AlignOptions::max_gap_s` (`--max-gap-s`)
    /// so that reads in a gap are not placed. Must exceed `windows.step_s`.
    /// Default 1.0.
    pub max_gap_s: f64,
    /// Where the trajectory has poses. Default at the frames.
    pub output: OutputTimes,
    /// What the Kalman filter takes: window estimates or the frames'
    /// own poses. Default [`Estimates::Auto`].
    pub estimates: Estimates,
}

/// The estimates the Kalman filter and smoother take.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimates {
    /// [`Estimates::Frames`] when every accepted observation carries a
    /// covariance (one pose per frame from a joint PnP, which has already
    /// rejected the outliers and resolved the planar ambiguity), else
    /// [`Estimates::Windows`]. The default.
    #[default]
    Auto,
    /// The paper's windows (II-B): overlapping windows reduced by
    /// k-means to their largest cluster, for per-marker poses with
    /// outliers and flipped solutions.
    Windows,
    /// One estimate per frame: the mean of its accepted observations,
    /// with the covariance `Σ Σᵢ / n²` when each has one, so every frame's
    /// pose is weighed by its own covariance.
    Frames,
}

impl Default for TrackConfig {
    fn default() -> Self {
        TrackConfig {
            quality: QualityConfig::default(),
            windows: WindowConfig::default(),
            kalman: KalmanConfig::default(),
            max_gap_s: 1.0,
            output: OutputTimes::Frames,
            estimates: Estimates::Auto,
        }
    }
}

impl TrackConfig {
    /// Check every setting, naming the field that is wrong.
    pub fn validate(&self) -> Result<(), TrackError> {
        self.quality.validate()?;
        self.windows.validate()?;
        self.kalman.validate()?;
        if !(self.max_gap_s.is_finite() && self.max_gap_s > self.windows.step_s) {
            return Err(TrackError::InvalidConfig {
                field: "max_gap_s",
                value: self.max_gap_s,
                expected: "a finite number of seconds greater than windows.step_s",
            });
        }
        Ok(())
    }
}

/// A stretch of time with no estimate, not bridged by the trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gap {
    /// The last pose before the gap, s.
    pub start_s: f64,
    /// The first pose after it, s.
    pub end_s: f64,
}

/// The filter's or smoother's state at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateSample {
    /// Time, s.
    pub time_s: f64,
    /// `T_WD`.
    pub world_from_device: Pose,
    /// Velocity of the device in `W`, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Angular velocity of the device in `D` (body rate), rad/s.
    pub angular_velocity_rad_s: Vector3<f64>,
    /// One-sigma position uncertainty per axis of `W`, m.
    pub position_sigma_m: Vector3<f64>,
    /// One-sigma orientation uncertainty per axis of `D`, degrees.
    pub rotation_sigma_deg: Vector3<f64>,
    /// True when a window estimate was used at this step.
    pub measured: bool,
}

/// Steps closer than this are one step, s.
pub(crate) const STEP_MERGE_S: f64 = 1e-6;

/// The filtered and smoothed states of [`smooth`], and the gaps between the
/// spans they cover.
#[derive(Clone, Debug, PartialEq)]
pub struct Smoothing {
    /// The forward Kalman filter's states (eqs. 2-5), one per step.
    pub filtered: Vec<StateSample>,
    /// The RTS smoother's states (eqs. 8-9, the paper's `PK_j`), one per
    /// step, at the same times.
    pub smoothed: Vec<StateSample>,
    /// Gaps between covered spans, in time order.
    pub gaps: Vec<Gap>,
}

/// `c` with its eigenvalues floored at 1 mm² (a covariance from a
/// detector can be near singular along a well-fixed direction).
fn floor_covariance(c: Matrix3<f64>) -> Matrix3<f64> {
    let e = nalgebra::SymmetricEigen::new((c + c.transpose()) * 0.5);
    let d = e.eigenvalues.map(|v| v.max(1e-6));
    e.eigenvectors * Matrix3::from_diagonal(&d) * e.eigenvectors.transpose()
}

fn sample(
    time_s: f64,
    p: &Estimate<Vector3<f64>>,
    r: &Estimate<UnitQuaternion<f64>>,
    measured: bool,
) -> StateSample {
    let sig = |e: &nalgebra::Matrix6<f64>| {
        Vector3::new(e[(0, 0)].sqrt(), e[(1, 1)].sqrt(), e[(2, 2)].sqrt())
    };
    StateSample {
        time_s,
        world_from_device: Isometry3::from_parts(Translation3::from(p.value), r.value),
        velocity_m_s: p.rate,
        angular_velocity_rad_s: r.rate,
        position_sigma_m: sig(&p.covariance),
        rotation_sigma_deg: sig(&r.covariance).map(f64::to_degrees),
        measured,
    }
}

/// Kalman filter and RTS smoother over window estimates (in any order;
/// [`window_estimates`] gives them sorted). Window estimates further apart than
/// `cfg.max_gap_s` start a new span with a fresh filter; each span runs
/// from its first window estimate to its last. With
/// [`OutputTimes::Frames`], the steps are the window times and every
/// `frame_times` entry within a span.
pub fn smooth(windows: &[WindowEstimate], frame_times: &[f64], cfg: &TrackConfig) -> Smoothing {
    let mut frames: Vec<f64> = frame_times
        .iter()
        .copied()
        .filter(|t| t.is_finite())
        .collect();
    frames.sort_by(f64::total_cmp);
    let mut out = Smoothing {
        filtered: Vec::new(),
        smoothed: Vec::new(),
        gaps: Vec::new(),
    };
    let mut windows: Vec<&WindowEstimate> =
        windows.iter().filter(|w| w.time_s.is_finite()).collect();
    windows.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    // Each span's steps and measurements.
    let mut spans: Vec<SpanInput> = Vec::new();
    let mut s0 = 0;
    while s0 < windows.len() {
        let mut s1 = s0 + 1;
        while s1 < windows.len() && windows[s1].time_s - windows[s1 - 1].time_s <= cfg.max_gap_s {
            s1 += 1;
        }
        spans.push(span_input(&windows[s0..s1], &frames, cfg));
        s0 = s1;
    }
    let position_noise = cfg.kalman.position_noise();
    for sp in &spans {
        let times = &sp.times;
        let pos = filter_smooth_cov(times, &sp.zp, &position_noise);
        let rot = filter_smooth_cov(times, &sp.zr, &cfg.kalman.rotation_noise());
        if let (Some((pf, ps)), Some((rf, rs))) = (pos, rot) {
            if let Some(last) = out.smoothed.last() {
                out.gaps.push(Gap {
                    start_s: last.time_s,
                    end_s: times[0],
                });
            }
            for k in 0..times.len() {
                let measured = sp.zp[k].is_some();
                out.filtered
                    .push(sample(times[k], &pf[k], &rf[k], measured));
                out.smoothed
                    .push(sample(times[k], &ps[k], &rs[k], measured));
            }
        }
    }
    out
}

/// [`Estimates::Frames`]: one estimate per frame with accepted
/// observations, sorted by time.
fn frame_estimates(raw: &[RawEstimate]) -> Vec<WindowEstimate> {
    let mut by_frame: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (i, r) in raw.iter().enumerate() {
        if r.accepted() && r.time_s.is_finite() {
            by_frame.entry(r.frame_index).or_default().push(i);
        }
    }
    let mut out: Vec<WindowEstimate> = by_frame
        .into_values()
        .filter_map(|members| {
            let n = members.len() as f64;
            let centre = members
                .iter()
                .map(|&i| raw[i].world_from_device.translation.vector)
                .sum::<Vector3<f64>>()
                / n;
            let rotations: Vec<UnitQuaternion<f64>> = members
                .iter()
                .map(|&i| raw[i].world_from_device.rotation)
                .collect();
            let rotation = crate::cluster::mean_rotation(&rotations)?;
            let spread_m = (members
                .iter()
                .map(|&i| (raw[i].world_from_device.translation.vector - centre).norm_squared())
                .sum::<f64>()
                / n)
                .sqrt();
            let position_covariance_m2 = members
                .iter()
                .map(|&i| raw[i].position_covariance_m2)
                .sum::<Option<Matrix3<f64>>>()
                .map(|c| c / (n * n));
            let t = raw[members[0]].time_s;
            Some(WindowEstimate {
                start_s: t,
                end_s: t,
                time_s: t,
                world_from_device: Isometry3::from_parts(Translation3::from(centre), rotation),
                observations: members.len(),
                cluster_sizes: vec![members.len()],
                members,
                spread_m,
                position_covariance_m2,
            })
        })
        .collect();
    out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    out.dedup_by(|later, earlier| later.time_s - earlier.time_s < STEP_MERGE_S);
    out
}

/// One span's steps and its window estimates' measurements.
struct SpanInput {
    times: Vec<f64>,
    zp: Vec<Option<(Vector3<f64>, Matrix3<f64>)>>,
    zr: Vec<Option<(UnitQuaternion<f64>, Matrix3<f64>)>>,
}

fn span_input(span: &[&WindowEstimate], frames: &[f64], cfg: &TrackConfig) -> SpanInput {
    let (a, b) = (span[0].time_s, span[span.len() - 1].time_s);
    // Steps: window times and frame times; a frame within 1 us of a
    // window time is that window's step.
    let mut all: Vec<(f64, Option<usize>)> = span
        .iter()
        .enumerate()
        .map(|(i, w)| (w.time_s, Some(i)))
        .collect();
    if cfg.output == OutputTimes::Frames {
        let f0 = frames.partition_point(|&t| t < a);
        let f1 = frames.partition_point(|&t| t <= b);
        all.extend(frames[f0..f1].iter().map(|&t| (t, None)));
    }
    all.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut steps: Vec<(f64, Option<usize>)> = Vec::with_capacity(all.len());
    for s in all {
        match steps.last_mut() {
            Some(last) if s.0 - last.0 < STEP_MERGE_S => {
                if last.1.is_none() && s.1.is_some() {
                    *last = s;
                }
            }
            _ => steps.push(s),
        }
    }
    // A window with a covariance is weighed by it (its eigenvalues
    // floored at 1 mm²), the others by `position_sigma_m`.
    let default_cov = Matrix3::identity() * cfg.kalman.position_sigma_m.powi(2);
    let rot_cov = Matrix3::identity() * cfg.kalman.rotation_sigma_deg.to_radians().powi(2);
    SpanInput {
        times: steps.iter().map(|s| s.0).collect(),
        zp: steps
            .iter()
            .map(|s| {
                s.1.map(|i| {
                    let cov = span[i]
                        .position_covariance_m2
                        .map_or(default_cov, floor_covariance);
                    (span[i].world_from_device.translation.vector, cov)
                })
            })
            .collect(),
        zr: steps
            .iter()
            .map(|s| s.1.map(|i| (span[i].world_from_device.rotation, rot_cov)))
            .collect(),
    }
}

/// Everything [`track`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// The smoothed device trajectory `T_WD`, only over the spans with
    /// estimates; consecutive poses across a gap are more than
    /// `max_gap_s` apart, so `trajectory.gaps(max_gap_s)` lists the same
    /// gaps as [`Track::gaps`].
    pub trajectory: Trajectory,
    /// Gaps not bridged by the trajectory.
    pub gaps: Vec<Gap>,
    /// Every per-observation device pose (`Pg`, accepted or not) and the
    /// per-frame diagnostics.
    pub screened: Screened,
    /// The window estimates (`Pw_j`).
    pub windows: Vec<WindowEstimate>,
    /// The forward filter's states at the trajectory's times.
    pub filtered: Vec<StateSample>,
    /// The smoother's states at the trajectory's times (`PK_j`).
    pub smoothed: Vec<StateSample>,
}

impl Track {
    /// The accepted per-observation estimates.
    pub fn accepted(&self) -> impl Iterator<Item = &RawEstimate> {
        self.screened.raw.iter().filter(|r| r.accepted())
    }
}

/// The device trajectory from per-frame marker observations: screen every
/// observation ([`screen_frames`]), reduce overlapping windows by k-means
/// ([`window_estimates`]), then filter and smooth ([`smooth`]).
///
/// `device_from_camera` is the camera's `T_DC` (`Camera::device_from_camera`).
/// Errors say what was wrong: no frames, no marker seen in any frame, every
/// observation rejected (with the count per reason), no window with enough
/// observations, invalid input or settings. For the diagnostics table of a
/// run that fails, call [`screen_frames`] directly.
pub fn track(
    frames: &[FrameObservations],
    markers: &MarkerMap,
    device_from_camera: &Pose,
    cfg: &TrackConfig,
) -> Result<Track, TrackError> {
    track_with_sigmas(frames, &[], markers, device_from_camera, cfg)
}

/// [`track`] with the one-sigma device position of each frame's pose
/// (`sigmas[k]` for `frames[k]`, per axis of `W`, m): [`track_with_covariances`]
/// with diagonal covariances.
pub fn track_with_sigmas(
    frames: &[FrameObservations],
    sigmas: &[Option<Vector3<f64>>],
    markers: &MarkerMap,
    device_from_camera: &Pose,
    cfg: &TrackConfig,
) -> Result<Track, TrackError> {
    let covs: Vec<Option<Matrix3<f64>>> = sigmas
        .iter()
        .map(|s| s.map(|s| Matrix3::from_diagonal(&s.component_mul(&s))))
        .collect();
    track_with_covariances(frames, &covs, markers, device_from_camera, cfg)
}

/// [`track`] with the covariance of the device position of each frame's
/// pose (`covariances[k]` for `frames[k]`, in `W`, m²; e.g. from a joint
/// multi-marker PnP, `markers::JointPose::position_covariance_m2`): every
/// mapped observation of the frame carries it, a window's centre gets
/// `Σ Σᵢ / n²`, and the Kalman filter uses that as its `R` instead of
/// `kalman.position_sigma_m`. Frames beyond `covariances` (or `None`) use
/// `kalman.position_sigma_m`.
pub fn track_with_covariances(
    frames: &[FrameObservations],
    covariances: &[Option<Matrix3<f64>>],
    markers: &MarkerMap,
    device_from_camera: &Pose,
    cfg: &TrackConfig,
) -> Result<Track, TrackError> {
    cfg.validate()?;
    if frames.is_empty() {
        return Err(TrackError::NoFrames);
    }
    let mut screened = screen_frames(frames, markers, device_from_camera, &cfg.quality)?;
    for r in &mut screened.raw {
        r.position_covariance_m2 = covariances.get(r.frame_index).copied().flatten();
    }
    let (seen, accepted, counts) = screened.totals();
    if seen == 0 {
        return Err(TrackError::NoObservations {
            frames: frames.len(),
        });
    }
    if accepted == 0 {
        return Err(TrackError::AllRejected {
            observations: seen,
            counts,
        });
    }
    let per_frame = match cfg.estimates {
        Estimates::Windows => false,
        Estimates::Frames => true,
        Estimates::Auto => screened
            .raw
            .iter()
            .filter(|r| r.accepted())
            .all(|r| r.position_covariance_m2.is_some()),
    };
    let windows = if per_frame {
        frame_estimates(&screened.raw)
    } else {
        window_estimates(&screened.raw, &cfg.windows, cfg.max_gap_s)?
    };
    if windows.is_empty() {
        return Err(TrackError::NoWindowEstimates {
            accepted,
            min_observations: cfg.windows.min_observations,
        });
    }
    let frame_times: Vec<f64> = screened.diagnostics.iter().map(|d| d.time_s).collect();
    let Smoothing {
        filtered,
        smoothed,
        gaps,
    } = smooth(&windows, &frame_times, cfg);
    let trajectory = Trajectory::new(
        smoothed.iter().map(|s| s.time_s).collect(),
        smoothed.iter().map(|s| s.world_from_device).collect(),
    )?;
    Ok(Track {
        trajectory,
        gaps,
        screened,
        windows,
        filtered,
        smoothed,
    })
}
