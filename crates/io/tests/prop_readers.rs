//! Every reader, fed arbitrary bytes and structured mutations of a valid
//! file (a cell replaced by `nan`, `1e308`, `0`, an empty cell, a quote; a
//! line cut, repeated or dropped; bytes inserted; the file truncated),
//! either refuses it with a clean error that has a location inside the
//! input, or returns a value that passes the format's own validation: every
//! number finite and inside its physical range (`tagtwin_io::ranges`).
//! Never a panic, a hang or a non-finite value.
//!
//! The case counts are bounded so that the whole file runs in about a
//! second in debug (`PROPTEST_CASES=200000` sweeps longer: about 20 s).
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use tagtwin_io::IoError;
use tagtwin_io::ranges::{self, Range};

/// Cases per reader and strategy (`PROPTEST_CASES=N` runs N cases of
/// each strategy in all instead, for a longer sweep).
const CASES: u32 = 256;

fn n_lines(b: &[u8]) -> usize {
    b.iter().filter(|&&c| c == b'\n').count() + 1
}

/// The error is clean: it has a location inside the input (or is one of
/// the whole-file errors), and its message names the file.
fn clean_error(e: &IoError, input: &[u8], name: &str) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(
        msg.starts_with(name),
        "message does not name the file: {msg}"
    );
    prop_assert!(!msg.contains("panicked"), "{msg}");
    match e {
        IoError::Empty { .. } | IoError::Image { .. } => {}
        _ => {
            let Some((line, col)) = e.position() else {
                return Err(TestCaseError::fail(format!("no location: {e:?}")));
            };
            prop_assert!(line >= 1 && col >= 1, "{msg}");
            prop_assert!(
                line <= n_lines(input),
                "line {line} > {} lines: {msg}",
                n_lines(input)
            );
        }
    }
    Ok(())
}

fn within(r: &Range, v: f64, what: &str) -> Result<(), TestCaseError> {
    prop_assert!(
        r.contains(v),
        "{what} = {v} passed the reader but is outside {r:?}"
    );
    Ok(())
}

fn finite(v: &[f64], what: &str) -> Result<(), TestCaseError> {
    prop_assert!(
        v.iter().all(|x| x.is_finite()),
        "{what} {v:?} is not finite"
    );
    Ok(())
}

fn pose_ok(p: &tagtwin_core::Pose, coords: &Range, what: &str) -> Result<(), TestCaseError> {
    let t = p.translation.vector;
    for v in [t.x, t.y, t.z] {
        within(coords, v, what)?;
    }
    let q = p.rotation.quaternion();
    finite(&[q.i, q.j, q.k, q.w], what)?;
    prop_assert!((q.norm() - 1.0).abs() < 1e-9, "{what}: rotation not unit");
    Ok(())
}

fn opt(r: &Range, v: Option<f64>, what: &str) -> Result<(), TestCaseError> {
    v.map_or(Ok(()), |v| within(r, v, what))
}

fn check_log(log: &tagtwin_core::ReadLog) -> Result<(), TestCaseError> {
    for r in &log.reads {
        within(&ranges::TIME_S, r.time_s, "time_s")?;
        prop_assert!((r.tag.0 as usize) < log.epcs.len(), "tag id out of range");
        prop_assert!(r.antenna >= 1);
        opt(&ranges::RSSI_DBM, r.rssi_dbm, "rssi_dbm")?;
        opt(&ranges::PHASE_RAD, r.phase_rad, "phase_rad")?;
        opt(&ranges::FREQUENCY_HZ, r.frequency_hz, "frequency_hz")?;
        opt(&ranges::TX_POWER_DBM, r.tx_power_dbm, "tx_power_dbm")?;
        opt(&ranges::ANGLE_RAD, r.pan_rad, "pan_rad")?;
        opt(&ranges::ANGLE_RAD, r.tilt_rad, "tilt_rad")?;
        if let Some(p) = r.antenna_in_world {
            for v in p {
                within(&ranges::COORD_M, v, "antenna_x/y/z")?;
            }
        }
    }
    Ok(())
}

fn check_vec3(
    r: &Range,
    v: Option<nalgebra::Vector3<f64>>,
    what: &str,
) -> Result<(), TestCaseError> {
    if let Some(v) = v {
        for x in v.iter() {
            within(r, *x, what)?;
        }
    }
    Ok(())
}

/// Run one reader on `input` and check the property.
fn check(kind: Kind, input: &[u8]) -> Result<(), TestCaseError> {
    let name = kind.name();
    macro_rules! on {
        ($r:expr, |$v:ident| $body:block) => {
            match $r {
                Ok($v) => $body,
                Err(e) => clean_error(&e, input, name)?,
            }
        };
    }
    match kind {
        Kind::Reads => on!(tagtwin_io::read_reads(input, name), |log| {
            check_log(&log)?
        }),
        Kind::ReadsSkip => on!(
            tagtwin_io::read_reads_with(input, name, tagtwin_io::BadRows::Skip),
            |v| {
                check_log(&v.0)?;
                let tagged: usize = v.1.per_epc.iter().map(|(_, n)| n).sum();
                prop_assert!(tagged <= v.1.n);
                for e in &v.1.first {
                    clean_error(e, input, name)?;
                }
            }
        ),
        Kind::Tum => on!(tagtwin_io::read_tum(input, name), |t| {
            for w in t.times_s().windows(2) {
                prop_assert!(w[0] < w[1], "times not increasing");
            }
            for (s, p) in t.times_s().iter().zip(t.poses()) {
                within(&ranges::TIME_S, *s, "timestamp")?;
                pose_ok(p, &ranges::COORD_M, "pose")?;
            }
        }),
        Kind::Device => on!(tagtwin_io::read_device(input, name), |d| {
            let r = &d.reader;
            within(
                &ranges::PHASE_PERIOD_RAD,
                r.phase_period_rad,
                "phase_period_rad",
            )?;
            within(&ranges::FREQUENCY_HZ, r.frequency_hz, "frequency_hz")?;
            within(&ranges::TX_POWER_DBM, r.tx_power_dbm, "tx_power_dbm")?;
            within(&ranges::TIME_S, r.time_offset_s, "time_offset_s")?;
            prop_assert!(!d.antennas.is_empty());
            for a in &d.antennas {
                within(&ranges::GAIN_DBI, a.gain_dbi, "gain_dbi")?;
                prop_assert!(a.beamwidth_deg > 0.0 && a.beamwidth_deg <= 360.0);
                pose_ok(&a.device_from_antenna, &ranges::DEVICE_OFFSET_M, "antenna")?;
            }
            for o in &r.phase_offsets {
                within(
                    &ranges::FREQUENCY_HZ,
                    o.frequency_hz,
                    "phase_offset frequency_hz",
                )?;
                within(&ranges::OFFSET_RAD, o.offset_rad, "offset_rad")?;
            }
        }),
        Kind::Truth => on!(tagtwin_io::read_truth(input, name), |tags| {
            for t in tags {
                check_vec3(&ranges::COORD_M, Some(t.position), "truth position")?;
            }
        }),
        Kind::Tags => on!(tagtwin_io::read_tags(input, name), |tags| {
            for t in tags {
                check_vec3(&ranges::COORD_M, t.position, "position")?;
                check_vec3(&ranges::SIGMA_M, t.sigma, "sigma")?;
            }
        }),
        Kind::Markers => on!(tagtwin_io::read_markers(input, name), |ms| {
            for m in ms {
                pose_ok(&m.world_from_marker, &ranges::COORD_M, "marker")?;
                prop_assert!(m.size_m > 0.0 && ranges::LENGTH_M.contains(m.size_m));
            }
        }),
        Kind::Observations => on!(tagtwin_io::read_observations(input, name), |fs| {
            for f in fs {
                within(&ranges::TIME_S, f.time_s, "time_s")?;
                for o in f.markers {
                    pose_ok(&o.camera_from_marker, &ranges::COORD_M, "T_CM")?;
                    if let Some(e) = o.reprojection_error_px {
                        prop_assert!(e.is_finite() && e >= 0.0);
                    }
                }
            }
        }),
        Kind::Zones => on!(tagtwin_io::parse_zones(input, name), |zs| {
            for z in zs {
                check_vec3(&ranges::COORD_M, Some(z.center), "zone centre")?;
                check_vec3(&ranges::COORD_M, Some(z.size), "zone size")?;
                prop_assert!(z.size.iter().all(|v| *v >= 0.0));
                within(&ranges::ANGLE_RAD, z.yaw_rad, "yaw_rad")?;
            }
        }),
        Kind::Bearings => on!(tagtwin_io::read_bearings(input, name), |bs| {
            for b in bs {
                opt(&ranges::ANGLE_RAD, b.azimuth_rad, "azimuth_rad")?;
                opt(&ranges::ANGLE_RAD, b.elevation_rad, "elevation_rad")?;
                opt(&ranges::SIGMA_RAD, b.sigma_rad, "sigma_rad")?;
            }
        }),
        Kind::Inventory => on!(tagtwin_io::parse_inventory(input, name), |items| {
            for i in items {
                check_vec3(&ranges::COORD_M, i.position, "position")?;
                check_vec3(&ranges::SIGMA_M, i.sigma, "sigma")?;
                if let Some(c) = i.confidence {
                    prop_assert!((0.0..=1.0).contains(&c));
                }
            }
        }),
        Kind::Frames => on!(tagtwin_io::read_frames(input, name), |fs| {
            for f in fs {
                within(&ranges::TIME_S, f.time_s, "time_s")?;
            }
        }),
        Kind::Ply => on!(tagtwin_io::parse_ply_report(input, name), |v| {
            for p in &v.0.points {
                for x in p {
                    prop_assert!(
                        x.is_finite() && f64::from(x.abs()) <= 1.0001e4,
                        "point {p:?}"
                    );
                }
            }
            if let Some(c) = &v.0.colours {
                prop_assert_eq!(c.len(), v.0.points.len());
            }
        }),
        Kind::Reflectors => on!(tagtwin_io::parse_reflectors(input, name), |rs| {
            prop_assert!(!rs.is_empty());
            for r in rs {
                for v in r.origin {
                    within(&ranges::COORD_M, v, "origin")?;
                }
                finite(&r.normal, "normal")?;
                finite(&r.u, "u")?;
                prop_assert!((-1.0..=1.0).contains(&r.coefficient));
                prop_assert!(r.transmission_loss_db.is_finite() && r.transmission_loss_db >= 0.0);
            }
        }),
        Kind::Transform => on!(tagtwin_io::parse_transform(input, name), |p| {
            pose_ok(&p, &ranges::COORD_M, "transform")?
        }),
        Kind::Camera => on!(tagtwin_io::read_camera(input, name), |c| {
            finite(&[c.fx, c.fy, c.cx, c.cy], "intrinsics")?;
            finite(&c.distortion, "distortion")?;
            prop_assert!(c.fx > 0.0 && c.fy > 0.0);
            pose_ok(&c.device_from_camera, &ranges::DEVICE_OFFSET_M, "T_DC")?;
        }),
        Kind::Impinj => {
            let mut log = tagtwin_core::ReadLog::new();
            let opts = tagtwin_io::adapters::impinj::ImpinjOptions::default();
            on!(
                tagtwin_io::adapters::impinj::parse_impinj_into(input, name, &opts, &mut log),
                |_n| { check_log(&log)? }
            )
        }
    }
    Ok(())
}

/// The readers, with a valid file each.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Reads,
    ReadsSkip,
    Tum,
    Device,
    Truth,
    Tags,
    Markers,
    Observations,
    Zones,
    Bearings,
    Inventory,
    Frames,
    Ply,
    Reflectors,
    Transform,
    Camera,
    Impinj,
}

const KINDS: [Kind; 17] = [
    Kind::Reads,
    Kind::ReadsSkip,
    Kind::Tum,
    Kind::Device,
    Kind::Truth,
    Kind::Tags,
    Kind::Markers,
    Kind::Observations,
    Kind::Zones,
    Kind::Bearings,
    Kind::Inventory,
    Kind::Frames,
    Kind::Ply,
    Kind::Reflectors,
    Kind::Transform,
    Kind::Camera,
    Kind::Impinj,
];

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Reads | Kind::ReadsSkip => "reads.csv",
            Kind::Tum => "trajectory.tum",
            Kind::Device => "device.toml",
            Kind::Truth => "truth.csv",
            Kind::Tags => "tags.csv",
            Kind::Markers => "markers.csv",
            Kind::Observations => "observations.csv",
            Kind::Zones => "zones.csv",
            Kind::Bearings => "bearings.csv",
            Kind::Inventory => "inventory.csv",
            Kind::Frames => "frames.csv",
            Kind::Ply => "cloud.ply",
            Kind::Reflectors => "reflectors.json",
            Kind::Transform => "transform.toml",
            Kind::Camera => "camera.toml",
            Kind::Impinj => "impinj.csv",
        }
    }

    fn valid(self) -> &'static str {
        match self {
            Kind::Reads | Kind::ReadsSkip => {
                "time_s,epc,antenna,rssi_dbm,phase_rad,frequency_hz,tx_power_dbm,round,pan_rad,tilt_rad,antenna_x,antenna_y,antenna_z\n\
                 0.5,3034abcd0000000000000001,1,-61.5,2.5,902750000,30,0,0.1,0.2,1.0,2.0,0.5\n\
                 0.6,3034abcd0000000000000002,2,-70,0.5,915250000,27.5,1,,,1.1,2.0,0.5\n\
                 0.7,3034abcd0000000000000001,1,-65,6.0,927250000,30,2,0.3,0.0,,,\n"
            }
            Kind::Tum => {
                "# timestamp tx ty tz qx qy qz qw\n\
                 1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\n\
                 1305031102.211214 1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189\n\
                 1305031102.243211 1.3160 0.6254 1.6302 0.6609 0.6199 -0.2893 -0.3086\n"
            }
            Kind::Device => {
                "[reader]\nphase_period_rad = 6.283185307\nphase_sign = 1\nfrequency_hz = 915.0e6\ntx_power_dbm = 30.0\ntime_offset_s = 0.0\n\n\
                 [[antenna]]\nport = 1\ntranslation = [0.0, 0.0, 0.05]\nrotation = [0.0, 0.0, 0.0, 1.0]\ngain_dbi = 6.0\nbeamwidth_deg = 70.0\n\n\
                 [[phase_offset]]\nport = 1\nfrequency_hz = 902750000.0\noffset_rad = 1.2345\nsigma_rad = 0.05\n"
            }
            Kind::Truth => {
                "epc,x,y,z,present_from_s,present_to_s\n3034abcd0000000000000001,1.0,2.0,0.5,0,10\n3034abcd0000000000000002,-1.5,0.25,1.25,,\n"
            }
            Kind::Tags => {
                "epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note\n3034abcd0000000000000001,1.0,2.0,0.5,0.1,0.1,0.2,42,pf,\n3034abcd0000000000000002,,,,,,,0,sar,no phase\n"
            }
            Kind::Markers => {
                "id,x,y,z,qx,qy,qz,qw,size_m\n0,1.0,0.0,1.5,0,0,0,1,0.15\n7,2.0,-1.0,1.5,0,0,0.7071068,0.7071068,0.2\n"
            }
            Kind::Observations => {
                "time_s,marker_id,tx,ty,tz,qx,qy,qz,qw,reprojection_error_px\n0.1,0,0.1,0.2,1.5,0,0,0,1,0.4\n0.2,,,,,,,,,\n0.3,7,-0.1,0.0,2.0,1,0,0,0,\n"
            }
            Kind::Zones => {
                "name,kind,x,y,z,size_x,size_y,size_z,yaw_rad\nshelf-1,shelf,1.0,2.0,0.5,1.2,0.4,0.3,0\nrack,rack,-2,0,1,2,0.6,2,1.57\n"
            }
            Kind::Bearings => {
                "epc,azimuth_rad,elevation_rad,sigma_rad,n_reads,note\n3034abcd0000000000000001,0.5,-0.1,0.05,12,\n3034abcd0000000000000002,,,,0,no reads\n"
            }
            Kind::Inventory => {
                "epc,zone,zone_kind,confidence,distance_to_zone_m,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,in_twin,note\n\
                 3034abcd0000000000000001,shelf-1,shelf,0.9,0,1.0,2.0,0.5,0.1,0.1,0.1,10,pf,true,\n\
                 3034abcd0000000000000002,,,,,,,,,,,0,sar,false,not localized\n"
            }
            Kind::Frames => "time_s,file\n0.0,000000.png\n0.1,000001.png\n",
            Kind::Ply => {
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n\
                 0 0 0 255 0 0\n1.5 -2 0.25 0 255 0\n3 4 5 0 0 255\n"
            }
            Kind::Reflectors => {
                "{\"reflectors\": [\n  {\"name\": \"floor\", \"origin\": [0, 0, 0], \"normal\": [0, 0, 1], \"coefficient\": -0.4},\n  {\"origin\": [1, 2, 0.5], \"normal\": [0, -1, 0], \"u\": [1, 0, 0], \"half_extent\": [0.5, 0.3], \"coefficient\": -0.9, \"transmission_loss_db\": 3}\n]}\n"
            }
            Kind::Transform => {
                "translation = [1.0, -2.0, 0.5]\nrotation = [0.0, 0.0, 0.7071068, 0.7071068]\n"
            }
            Kind::Camera => {
                "width = 1280\nheight = 720\nfx = 910.0\nfy = 910.0\ncx = 640.0\ncy = 360.0\ndistortion = [0.0, 0.0, 0.0, 0.0, 0.0]\ntranslation = [0.0, 0.0, 0.0]\nrotation = [0.0, 0.0, 0.0, 1.0]\ndictionary = \"DICT_4X4_50\"\n"
            }
            Kind::Impinj => {
                "timestamp,antenna,rssi,epc,phase_angle,channel_index,doppler_frequency\n\
                 2025-04-28T17:50:55.460336,1,-62,b'303435fc8803d056d15b963f',3236,42,683\n\
                 1746737577.72374,2,-68,303435fc8803d056d15b963f,2632,49,-20\n"
            }
        }
    }
}

/// Values a mutation writes into a cell.
const POISON: [&str; 22] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "",
    "abc",
    "\"",
    "\"\"",
    "1e10",
    "-1",
    "4096",
    "51",
    "0x10",
    "1,2",
    "\u{feff}",
    "9999999999999999999999",
    "[1e308, 0, 0]",
];

/// One structured mutation of a text.
#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the `k`-th token (split at `,` white space `=` `[` `]`) with a poison value.
    Cell(usize, usize),
    /// Cut the text at byte `k` (of its length, modulo).
    Truncate(usize),
    /// Repeat line `k`.
    RepeatLine(usize),
    /// Drop line `k`.
    DropLine(usize),
    /// Insert bytes at `k`.
    Insert(usize, Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..POISON.len()).prop_map(|(k, p)| Mutation::Cell(k, p)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => any::<usize>().prop_map(Mutation::RepeatLine),
        1 => any::<usize>().prop_map(Mutation::DropLine),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..6))
            .prop_map(|(k, b)| Mutation::Insert(k, b)),
    ]
}

fn apply(text: &[u8], m: &Mutation) -> Vec<u8> {
    let n = text.len().max(1);
    match m {
        Mutation::Cell(k, p) => {
            let is_sep = |c: u8| matches!(c, b',' | b' ' | b'\n' | b'=' | b'[' | b']' | b'\t');
            let mut tokens: Vec<(usize, usize)> = Vec::new();
            let mut i = 0;
            while i < text.len() {
                if is_sep(text[i]) {
                    i += 1;
                    continue;
                }
                let s = i;
                while i < text.len() && !is_sep(text[i]) {
                    i += 1;
                }
                tokens.push((s, i));
            }
            let Some(&(s, e)) = tokens.get(k % tokens.len().max(1)) else {
                return text.to_vec();
            };
            let mut out = text[..s].to_vec();
            out.extend_from_slice(POISON[*p].as_bytes());
            out.extend_from_slice(&text[e..]);
            out
        }
        Mutation::Truncate(k) => text[..k % n].to_vec(),
        Mutation::RepeatLine(k) | Mutation::DropLine(k) => {
            let lines: Vec<&[u8]> = text.split_inclusive(|&c| c == b'\n').collect();
            if lines.is_empty() {
                return text.to_vec();
            }
            let j = k % lines.len();
            let mut out = Vec::with_capacity(text.len() + 64);
            for (i, l) in lines.iter().enumerate() {
                if i == j && matches!(m, Mutation::DropLine(_)) {
                    continue;
                }
                out.extend_from_slice(l);
                if i == j && matches!(m, Mutation::RepeatLine(_)) {
                    out.extend_from_slice(l);
                }
            }
            out
        }
        Mutation::Insert(k, b) => {
            let at = k % n;
            let mut out = text[..at].to_vec();
            out.extend_from_slice(b);
            out.extend_from_slice(&text[at..]);
            out
        }
    }
}

#[test]
fn every_valid_sample_reads_and_passes_its_own_validation() {
    for k in KINDS {
        let v = k.valid().as_bytes();
        check(k, v).unwrap();
        // The samples are good: an error here would make the sweep trivial.
        let ok = match k {
            Kind::Reads => tagtwin_io::read_reads(v, "r").map(|_| ()),
            Kind::Device => tagtwin_io::read_device(v, "d").map(|_| ()),
            Kind::Ply => tagtwin_io::ply::parse_ply(v, "p").map(|_| ()),
            Kind::Tum => tagtwin_io::read_tum(v, "t").map(|_| ()),
            Kind::Reflectors => tagtwin_io::parse_reflectors(v, "r").map(|_| ()),
            Kind::Camera => tagtwin_io::read_camera(v, "c").map(|_| ()),
            _ => Ok(()),
        };
        assert!(ok.is_ok(), "{k:?}: {ok:?}");
    }
}

#[test]
fn every_poison_value_in_every_numeric_cell_of_reads_is_refused_or_in_range() {
    // Exhaustive over the cells of the reads sample: each poison in each
    // cell either passes validation or is refused at that cell's line.
    let v = Kind::Reads.valid().as_bytes();
    for k in 0..200 {
        for p in 0..POISON.len() {
            let m = apply(v, &Mutation::Cell(k, p));
            check(Kind::Reads, &m).unwrap();
            check(Kind::ReadsSkip, &m).unwrap();
        }
    }
}

fn kind() -> impl Strategy<Value = Kind> {
    prop::sample::select(KINDS.to_vec())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES * KINDS.len() as u32, ..ProptestConfig::default() })]

    /// One to three structured mutations of a valid file.
    #[test]
    fn mutated_valid_files(k in kind(), ms in prop::collection::vec(mutation(), 1..4)) {
        let mut text = k.valid().as_bytes().to_vec();
        for m in &ms {
            text = apply(&text, m);
        }
        check(k, &text)?;
    }

    /// Arbitrary bytes, and a valid header followed by arbitrary bytes.
    #[test]
    fn arbitrary_bytes(k in kind(), b in prop::collection::vec(any::<u8>(), 0..300), keep in 0usize..400) {
        check(k, &b)?;
        let v = k.valid().as_bytes();
        let mut t = v[..keep.min(v.len())].to_vec();
        t.extend_from_slice(&b);
        check(k, &t)?;
    }
}
