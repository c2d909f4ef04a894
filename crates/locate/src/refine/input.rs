//! The errors of [`super::run`] and the input checks that raise them
//! before anything is computed.

use tagtwin_core::{Device, ReadLog, Trajectory};

/// Why a refinement could not run.
#[derive(Debug, thiserror::Error)]
pub enum RefineError {
    /// `--solve` named something unknown.
    #[error(
        "--solve: unknown block {name:?}; known: lever, clock, offsets, trajectory, tags (or all)"
    )]
    UnknownBlock {
        /// The name given.
        name: String,
    },
    /// No read carries phase.
    #[error(
        "no read carries phase: refine fits the phase of the tags; record phase (Impinj: enable phase reporting) or use localize"
    )]
    NoPhase,
    /// The phase sign is `auto`.
    #[error(
        "phase_sign is \"auto\" in the device file: give the sign (localize --method sar with phase_sign = \"auto\" reports which one fits)"
    )]
    PhaseSignAuto,
    /// The trajectory covers too few of the reads.
    #[error(
        "the trajectory ({traj_t0:.3}..{traj_t1:.3} s) covers {covered} of {total} phase reads ({read_t0:.3}..{read_t1:.3} s with time_offset_s): check that the trajectory belongs to this log and the clock offset"
    )]
    TrajectoryMissesReads {
        /// Phase reads inside the trajectory's span.
        covered: usize,
        /// Phase reads placed by the trajectory.
        total: usize,
        /// The trajectory's span, s.
        traj_t0: f64,
        /// The trajectory's span, s.
        traj_t1: f64,
        /// The reads' span on the trajectory clock, s.
        read_t0: f64,
        /// The reads' span on the trajectory clock, s.
        read_t1: f64,
    },
    /// Two ports have the same `T_DA`.
    #[error(
        "ports {a} and {b} share one antenna pose in the device file: a lever arm per port is not separable; give each port its own translation/rotation (or drop the duplicate)"
    )]
    SharedAntennaPose {
        /// First port.
        a: u32,
        /// Second port.
        b: u32,
    },
    /// Too few tags have coherent phase at the start.
    #[error(
        "only {usable} tag(s) have coherent phase at the sar start (need {needed}): nothing to calibrate against"
    )]
    TooFewTags {
        /// Tags that qualified.
        usable: usize,
        /// Tags needed.
        needed: usize,
    },
    /// The reduced system could not be solved.
    #[error("the adjustment's normal equations are singular ({0})")]
    Singular(&'static str),
    /// No trajectory or device antenna to place reads with.
    #[error("{0}")]
    Setup(String),
}

/// The input checks of [`super::sar_start`] and [`super::refine`].
pub(crate) fn check_inputs(
    log: &ReadLog,
    trajectory: &Trajectory,
    device: &Device,
) -> Result<(), RefineError> {
    if device.reader.phase_sign.factor().is_none() {
        return Err(RefineError::PhaseSignAuto);
    }
    for (i, a) in device.antennas.iter().enumerate() {
        for b in &device.antennas[i + 1..] {
            let dt = (a.device_from_antenna.translation.vector
                - b.device_from_antenna.translation.vector)
                .norm();
            let dr = a
                .device_from_antenna
                .rotation
                .angle_to(&b.device_from_antenna.rotation);
            if dt < 1e-6 && dr < 1e-6 {
                return Err(RefineError::SharedAntennaPose {
                    a: a.port,
                    b: b.port,
                });
            }
        }
    }
    let phase: Vec<f64> = log
        .reads
        .iter()
        .filter(|r| r.phase_rad.is_some_and(f64::is_finite) && r.antenna_in_world.is_none())
        .map(|r| r.time_s + device.reader.time_offset_s)
        .collect();
    if phase.is_empty() {
        return Err(RefineError::NoPhase);
    }
    let Some((t0, t1)) = trajectory.span_s() else {
        return Err(RefineError::Setup("the trajectory is empty".into()));
    };
    let covered = phase.iter().filter(|t| (t0..=t1).contains(*t)).count();
    if 2 * covered < phase.len() {
        let (lo, hi) = phase
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                (a.min(*t), b.max(*t))
            });
        return Err(RefineError::TrajectoryMissesReads {
            covered,
            total: phase.len(),
            traj_t0: t0,
            traj_t1: t1,
            read_t0: lo,
            read_t1: hi,
        });
    }
    Ok(())
}
