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
    /// tracking gap and is not placed, unless the gap is static (below).
    pub max_gap_s: f64,
    /// A gap whose two end poses lie within this distance of each other
    /// (and within [`AlignOptions::static_rotation_deg`]) is static: the
    /// device stood still, nothing was missed, and a read inside it gets
    /// that (constant) pose. Metres.
    pub static_position_m: f64,
    /// Rotation between the end poses of a static gap, at most, degrees.
    pub static_rotation_deg: f64,
}

impl Default for AlignOptions {
    fn default() -> Self {
        AlignOptions {
            max_gap_s: 1.0,
            static_position_m: 1e-3,
            static_rotation_deg: 0.1,
        }
    }
}

/// What lies between two consecutive poses of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentKind {
    /// Poses at most [`AlignOptions::max_gap_s`] apart: interpolated.
    Tracked,
    /// Further apart in time, but the end poses agree
    /// ([`AlignOptions::static_position_m`], `static_rotation_deg`): the
    /// device stood still, so the gap is bridged with that pose.
    StaticGap,
    /// Further apart in time and the device moved: not placed.
    Gap,
}

impl AlignOptions {
    /// Whether segment `i` of `traj` (between poses `i` and `i + 1`) is
    /// tracked, a static gap or a gap.
    pub fn segment_kind(&self, traj: &Trajectory, i: usize) -> SegmentKind {
        let (ts, poses) = (traj.times_s(), traj.poses());
        if ts[i + 1] - ts[i] <= self.max_gap_s {
            return SegmentKind::Tracked;
        }
        let (a, b) = (&poses[i], &poses[i + 1]);
        let moved_m = (b.translation.vector - a.translation.vector).norm();
        let turned_deg = a.rotation.angle_to(&b.rotation).to_degrees();
        if moved_m <= self.static_position_m && turned_deg <= self.static_rotation_deg {
            SegmentKind::StaticGap
        } else {
            SegmentKind::Gap
        }
    }
}

/// `traj` with every static gap ([`SegmentKind::StaticGap`]) filled with
/// poses interpolated between its ends at most `max_gap_s / 2` apart, so
/// that code testing only the time gap places reads in it; and the number
/// of gaps filled. None when there is no static gap.
pub fn bridge_static_gaps(traj: &Trajectory, opts: &AlignOptions) -> Option<(Trajectory, usize)> {
    if !(opts.max_gap_s.is_finite() && opts.max_gap_s > 0.0) {
        return None;
    }
    let n = traj.len();
    let statics: Vec<usize> = (0..n.saturating_sub(1))
        .filter(|&i| opts.segment_kind(traj, i) == SegmentKind::StaticGap)
        .collect();
    if statics.is_empty() {
        return None;
    }
    let (ts, poses) = (traj.times_s(), traj.poses());
    let (mut times, mut out) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut next = statics.iter().peekable();
    for i in 0..n {
        times.push(ts[i]);
        out.push(poses[i]);
        if next.next_if(|&&s| s == i).is_some() {
            let steps = ((ts[i + 1] - ts[i]) / (0.5 * opts.max_gap_s))
                .ceil()
                .max(1.0) as usize;
            for k in 1..steps {
                let t = ts[i] + (ts[i + 1] - ts[i]) * k as f64 / steps as f64;
                times.push(t);
                out.push(traj.interpolate_in(i, t));
            }
        }
    }
    Trajectory::new(times, out).ok().map(|t| (t, statics.len()))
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
    /// In a gap longer than `max_gap_s` across which the device moved.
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
    /// Static gaps ([`SegmentKind::StaticGap`]) that held at least one
    /// placed read: the device stood still through them.
    pub bridged_static_gaps: usize,
    /// Reads placed inside those gaps.
    pub reads_in_static_gaps: usize,
    /// The reads (indices into the log) dropped in a trajectory gap
    /// (`dropped.in_gap` of them), so each tag's row can say so.
    pub in_gap: Vec<usize>,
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
        bridged_static_gaps: 0,
        reads_in_static_gaps: 0,
        in_gap: Vec::new(),
    };
    let mut bridged = std::collections::BTreeSet::new();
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
            match opts.segment_kind(traj, seg) {
                SegmentKind::Tracked => {}
                SegmentKind::StaticGap => {
                    bridged.insert(seg);
                    out.reads_in_static_gaps += 1;
                }
                SegmentKind::Gap => {
                    out.dropped.in_gap += 1;
                    out.in_gap.push(i);
                    continue;
                }
            }
            traj.interpolate_in(seg, t)
        };
        out.reads.push(AlignedRead {
            read: i,
            world_from_antenna: world_from_device * device_from_antenna,
        });
    }
    out.bridged_static_gaps = bridged.len();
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
        // The device moves 0.1 m across the gap 1..5 s: a real gap.
        let p = Isometry3::identity();
        let q = Isometry3::translation(0.1, 0.0, 0.0);
        let traj = Trajectory::new(vec![0.0, 1.0, 5.0, 6.0], vec![p, p, q, q]).unwrap();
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

    #[test]
    fn a_gap_where_the_device_stood_still_is_bridged() {
        // Poses 30 s apart, the device still (within 0.5 mm and 0.05 deg).
        let p = Isometry3::identity();
        let q = Isometry3::from_parts(
            Translation3::new(0.0005, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.05_f64.to_radians()),
        );
        let traj = Trajectory::new(vec![0.0, 30.0], vec![p, q]).unwrap();
        let d = device();
        let mut log = ReadLog::new();
        let e: Epc = "01".parse().unwrap();
        for t in [1.0, 10.0, 20.0] {
            log.push(&e, Read::new(t, TagId(0)));
        }
        let opts = AlignOptions::default();
        assert_eq!(opts.segment_kind(&traj, 0), SegmentKind::StaticGap);
        let a = align_reads(&log, Some(&traj), &d, &opts);
        assert_eq!(a.reads.len(), 3);
        assert_eq!((a.bridged_static_gaps, a.reads_in_static_gaps), (1, 3));
        assert_eq!(a.dropped.total(), 0);
        // The filled trajectory has no gap left and the same poses.
        let (filled, n) = bridge_static_gaps(&traj, &opts).unwrap();
        assert_eq!(n, 1);
        assert!(filled.gaps(opts.max_gap_s).is_empty());
        let at = |tr: &Trajectory, t: f64| tr.interpolate(t).unwrap().translation.vector;
        assert_relative_eq!(at(&filled, 12.3), at(&traj, 12.3), epsilon = 1e-12);
        // A tighter tolerance makes the same gap a real one.
        let strict = AlignOptions {
            static_position_m: 1e-4,
            ..opts
        };
        let a = align_reads(&log, Some(&traj), &d, &strict);
        assert_eq!((a.reads.len(), a.dropped.in_gap), (0, 3));
        assert!(bridge_static_gaps(&traj, &strict).is_none());
    }

    #[test]
    fn a_gap_across_which_the_device_moved_still_drops_its_reads() {
        let p = Isometry3::identity();
        let turned = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0_f64.to_radians()),
        );
        for q in [Isometry3::translation(0.01, 0.0, 0.0), turned] {
            let traj = Trajectory::new(vec![0.0, 1.0, 31.0, 32.0], vec![p, p, q, q]).unwrap();
            let mut log = ReadLog::new();
            let e: Epc = "01".parse().unwrap();
            for t in [0.2, 10.0, 20.0, 31.0] {
                log.push(&e, Read::new(t, TagId(0)));
            }
            let opts = AlignOptions::default();
            assert_eq!(opts.segment_kind(&traj, 1), SegmentKind::Gap);
            let a = align_reads(&log, Some(&traj), &device(), &opts);
            assert_eq!((a.reads.len(), a.dropped.in_gap), (2, 2));
            assert_eq!(a.bridged_static_gaps, 0);
            assert!(bridge_static_gaps(&traj, &opts).is_none());
        }
    }
}
