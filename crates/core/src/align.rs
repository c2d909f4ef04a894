//! Aligning reads to antenna poses: each read gets `T_WA` at its time, from
//! the trajectory (`T_WD(t + time_offset) · T_DA(pan, tilt)`) or from the
//! per-read antenna position. Reads that cannot be placed are counted by
//! reason, never silently dropped.

use nalgebra::{Isometry3, Translation3};

use crate::device::Device;
use crate::read::ReadLog;
use crate::trajectory::{Pose, Trajectory};

/// Options for [`align_reads`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignOptions {
    /// A read between two poses further apart than this (seconds) is in a
    /// tracking gap and is not placed.
    pub max_gap_s: f64,
}

impl Default for AlignOptions {
    fn default() -> Self {
        AlignOptions { max_gap_s: 1.0 }
    }
}

/// A read placed in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignedRead {
    /// Index of the read in [`ReadLog::reads`].
    pub read: usize,
    /// `T_WA`: the antenna frame in the world at the read.
    pub world_from_antenna: Pose,
}

/// Reads that could not be placed, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DropCounts {
    /// Before the trajectory's first pose.
    pub before_trajectory: usize,
    /// After the trajectory's last pose.
    pub after_trajectory: usize,
    /// In a gap longer than `max_gap_s`.
    pub in_gap: usize,
    /// Antenna port not in the device file.
    pub unknown_antenna: usize,
    /// Non-finite time.
    pub non_finite: usize,
    /// Neither a trajectory nor a per-read antenna position.
    pub no_pose_source: usize,
}

impl DropCounts {
    /// All dropped reads.
    pub fn total(&self) -> usize {
        self.before_trajectory
            + self.after_trajectory
            + self.in_gap
            + self.unknown_antenna
            + self.non_finite
            + self.no_pose_source
    }

    /// `(reason, count)` pairs with a non-zero count, for reports.
    pub fn nonzero(&self) -> Vec<(&'static str, usize)> {
        [
            ("before the trajectory", self.before_trajectory),
            ("after the trajectory", self.after_trajectory),
            ("in a trajectory gap", self.in_gap),
            ("unknown antenna port", self.unknown_antenna),
            ("non-finite time", self.non_finite),
            ("no pose source", self.no_pose_source),
        ]
        .into_iter()
        .filter(|(_, n)| *n > 0)
        .collect()
    }
}

/// The result of [`align_reads`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Alignment {
    /// Placed reads, in log order.
    pub reads: Vec<AlignedRead>,
    /// What was dropped and why.
    pub dropped: DropCounts,
}

/// Place every read of `log` in the world.
///
/// A read with `antenna_in_world` needs no trajectory: its antenna frame is
/// that position with the orientation `R_DA(pan, tilt)` of its port, i.e. the
/// device frame is taken as parallel to the world. Otherwise the device pose
/// is interpolated at `time_s + device.reader.time_offset_s` and composed with
/// the port's `T_DA(pan, tilt)`.
pub fn align_reads(
    log: &ReadLog,
    trajectory: Option<&Trajectory>,
    device: &Device,
    opts: &AlignOptions,
) -> Alignment {
    let mut out = Alignment {
        reads: Vec::with_capacity(log.reads.len()),
        dropped: DropCounts::default(),
    };
    let span = trajectory.and_then(|t| t.span_s());
    let offset = device.reader.time_offset_s;
    // Antenna lookup: ports are few; cache the last one.
    let mut last_port = u32::MAX;
    let mut last_ant = None;
    for (i, r) in log.reads.iter().enumerate() {
        if r.antenna != last_port {
            last_port = r.antenna;
            last_ant = device.antenna(r.antenna);
        }
        let Some(ant) = last_ant else {
            out.dropped.unknown_antenna += 1;
            continue;
        };
        let device_from_antenna = match (r.pan_rad, r.tilt_rad) {
            (None, None) => ant.device_from_antenna,
            (p, t) => ant.device_from_antenna_at(p.unwrap_or(0.0), t.unwrap_or(0.0)),
        };
        if let Some(p) = r.antenna_in_world {
            let world_from_antenna = Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                device_from_antenna.rotation,
            );
            out.reads.push(AlignedRead {
                read: i,
                world_from_antenna,
            });
            continue;
        }
        let (Some(traj), Some((t0, t1))) = (trajectory, span) else {
            out.dropped.no_pose_source += 1;
            continue;
        };
        let t = r.time_s + offset;
        if !t.is_finite() {
            out.dropped.non_finite += 1;
            continue;
        }
        if t < t0 {
            out.dropped.before_trajectory += 1;
            continue;
        }
        if t > t1 {
            out.dropped.after_trajectory += 1;
            continue;
        }
        let world_from_device = if traj.len() == 1 {
            traj.poses()[0]
        } else {
            let Some(seg) = traj.segment(t) else {
                out.dropped.non_finite += 1;
                continue;
            };
            let ts = traj.times_s();
            if ts[seg + 1] - ts[seg] > opts.max_gap_s {
                out.dropped.in_gap += 1;
                continue;
            }
            traj.interpolate_in(seg, t)
        };
        out.reads.push(AlignedRead {
            read: i,
            world_from_antenna: world_from_device * device_from_antenna,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::Antenna;
    use crate::epc::Epc;
    use crate::read::{Read, TagId};
    use approx::assert_relative_eq;
    use nalgebra::{Point3, UnitQuaternion, Vector3};
    use std::f64::consts::FRAC_PI_2;

    fn device() -> Device {
        let mut d = Device::default();
        d.antennas.push(Antenna {
            port: 1,
            device_from_antenna: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.05),
                UnitQuaternion::identity(),
            ),
            ..Antenna::default()
        });
        d.reader.time_offset_s = 0.5;
        d
    }

    #[test]
    fn composes_world_device_antenna_by_hand() {
        // T_WD at t=1: translate (1,2,3), rotate +90 deg about z.
        let wd = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2),
        );
        let traj = Trajectory::new(vec![0.0, 1.0], vec![wd, wd]).unwrap();
        let mut d = device();
        d.antennas[0].device_from_antenna = Isometry3::from_parts(
            Translation3::new(0.1, 0.0, 0.05),
            UnitQuaternion::identity(),
        );
        let mut log = ReadLog::new();
        let e: Epc = "01".parse().unwrap();
        log.push(&e, Read::new(0.5, TagId(0)));
        let a = align_reads(&log, Some(&traj), &d, &AlignOptions::default());
        assert_eq!(a.reads.len(), 1);
        // Antenna origin: (1,2,3) + Rz90 * (0.1, 0, 0.05) = (1, 2.1, 3.05).
        let o = a.reads[0].world_from_antenna * Point3::origin();
        assert_relative_eq!(o.coords, Vector3::new(1.0, 2.1, 3.05), epsilon = 1e-12);
        // A point 1 m along antenna +x lands along world +y.
        let p = a.reads[0].world_from_antenna * Point3::new(1.0, 0.0, 0.0);
        assert_relative_eq!(p.coords, Vector3::new(1.0, 3.1, 3.05), epsilon = 1e-12);
    }

    #[test]
    fn counts_every_drop_reason() {
        let p = Isometry3::identity();
        let traj = Trajectory::new(vec![0.0, 1.0, 5.0, 6.0], vec![p, p, p, p]).unwrap();
        let d = device();
        let mut log = ReadLog::new();
        let e: Epc = "01".parse().unwrap();
        // offset 0.5: times -1 (before), 0.0 (ok at 0.5), 2.0 (gap), 7.0 (after)
        for t in [-1.0, 0.0, 2.0, 7.0, f64::NAN] {
            log.push(&e, Read::new(t, TagId(0)));
        }
        let mut r = Read::new(0.2, TagId(0));
        r.antenna = 9;
        log.push(&e, r);
        let a = align_reads(&log, Some(&traj), &d, &AlignOptions::default());
        assert_eq!(a.reads.len(), 1);
        assert_eq!(a.reads[0].read, 1);
        let dr = a.dropped;
        assert_eq!(
            (dr.before_trajectory, dr.in_gap, dr.after_trajectory),
            (1, 1, 1)
        );
        assert_eq!((dr.non_finite, dr.unknown_antenna), (1, 1));
        assert_eq!(dr.total(), 5);
        // Without a trajectory nothing can be placed.
        let a = align_reads(&log, None, &d, &AlignOptions::default());
        assert_eq!(a.dropped.no_pose_source, 5);
    }

    #[test]
    fn per_read_antenna_position_needs_no_trajectory() {
        let d = device();
        let mut log = ReadLog::new();
        let e: Epc = "01".parse().unwrap();
        let mut r = Read::new(123.0, TagId(0));
        r.antenna_in_world = Some([0.5, 0.0, 0.0]);
        log.push(&e, r);
        let a = align_reads(&log, None, &d, &AlignOptions::default());
        assert_eq!(a.reads.len(), 1);
        let o = a.reads[0].world_from_antenna * Point3::origin();
        assert_relative_eq!(o.coords, Vector3::new(0.5, 0.0, 0.0));
    }
}
