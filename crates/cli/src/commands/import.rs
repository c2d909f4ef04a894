//! `tagtwin import`.

use std::path::PathBuf;

use anyhow::Result;
use tagtwin_io::adapters::{adarf, impinj};

/// Flags of `import`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Export kind: `impinj` (sllurp/Impinj CSV: raw 0..4095 phase, FCC
    /// channel index, EPC as b'...'; a file or a folder of them), `adarf`
    /// (an AdaRF experiment folder of N.csv.gz with ground_truth.csv), `ros`
    /// (a ROS 1 .bag, a ROS 2 bag folder or an .mcap: poses, TF chains,
    /// reads, camera frames) or `euroc` (EuRoC / ASL ground-truth CSV).
    #[arg(value_enum)]
    pub kind: Kind,
    /// The file or folder to import.
    pub input: PathBuf,
    /// Output folder: reads.csv, device.toml (and truth.csv for adarf).
    #[arg(long)]
    pub out: PathBuf,
    /// First carrier of the Impinj channel table, Hz.
    #[arg(long, default_value_t = 902.75e6)]
    pub first_channel_hz: f64,
    /// Step between Impinj channels, Hz.
    #[arg(long, default_value_t = 0.5e6)]
    pub channel_step_hz: f64,
    /// Channels in the Impinj hop table (FCC: 50); a larger
    /// channel_index is an error.
    #[arg(long, default_value_t = 50)]
    pub channels: u32,
    /// ros: the pose topic (PoseStamped, PoseWithCovarianceStamped,
    /// TransformStamped, Odometry) written as trajectory.tum.
    #[arg(long)]
    pub pose_topic: Option<String>,
    /// ros: the TF chain PARENT:CHILD composed from /tf and /tf_static,
    /// written as trajectory.tum.
    #[arg(long, value_parser = parse_tf)]
    pub tf: Option<(String, String)>,
    /// ros: a topic of RFID reads (any message type the log defines).
    #[arg(long)]
    pub reads_topic: Option<String>,
    /// ros: which field fills which reads.csv column, e.g.
    /// `epc=epc,rssi_dbm=rssi,antenna=antenna_port` (`tags[].epc` for one
    /// read per array element).
    #[arg(long)]
    pub reads_map: Option<tagtwin_rosbag::ReadsMap>,
    /// ros: camera images (sensor_msgs Image / CompressedImage) into
    /// frames/ with frames.csv.
    #[arg(long)]
    pub image_topic: Option<String>,
    /// ros: sensor_msgs CameraInfo into camera.toml.
    #[arg(long)]
    pub camera_info_topic: Option<String>,
    /// ros: a log cut short (or a chunk that ends early) is an error and
    /// nothing is written, instead of importing what came before the cut
    /// with a warning.
    #[arg(long)]
    pub strict: bool,
}

fn parse_tf(s: &str) -> Result<(String, String), String> {
    match s.split_once(':') {
        Some((p, c)) if !p.trim().is_empty() && !c.trim().is_empty() => {
            Ok((p.trim().to_string(), c.trim().to_string()))
        }
        _ => Err(format!("'{s}' is not PARENT:CHILD (e.g. odom:base_link)")),
    }
}

/// What is being imported.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Kind {
    /// sllurp / Impinj R420 CSV export.
    Impinj,
    /// AdaRF rail-scan experiment folder.
    Adarf,
    /// A ROS 1 bag, ROS 2 bag folder or MCAP file.
    Ros,
    /// EuRoC / ASL ground-truth CSV.
    Euroc,
}

/// Run `import`.
pub fn run(a: Args) -> Result<()> {
    if matches!(a.kind, Kind::Ros) {
        return run_ros(a);
    }
    super::prepare_out_dir(&a.out)?;
    let j = |n: &str| a.out.join(n);
    match a.kind {
        Kind::Impinj => {
            let opts = impinj::ImpinjOptions {
                first_channel_hz: a.first_channel_hz,
                channel_step_hz: a.channel_step_hz,
                channels: a.channels,
            };
            let imp = if a.input.is_dir() {
                impinj::import_impinj_dir(&a.input, &opts)?
            } else {
                impinj::import_impinj_file(&a.input, &opts)?
            };
            tagtwin_io::write_reads_file(j("reads.csv"), &imp.log)?;
            tagtwin_io::write_device_file(j("device.toml"), &imp.device)?;
            outln!(
                "imported {} reads of {} tags from {} file(s) into {}",
                imp.log.reads.len(),
                imp.log.epcs.len(),
                imp.files.len(),
                a.out.display()
            );
            outln!(
                "  note: the device file lists the antenna ports seen at the origin; set their poses before localizing"
            );
        }
        Kind::Ros => unreachable!("handled above"),
        Kind::Euroc => {
            let traj = tagtwin_rosbag::euroc::read_euroc_file(&a.input)?;
            tagtwin_io::write_tum_file(j("trajectory.tum"), &traj)?;
            outln!(
                "imported {} poses from {} into {}",
                traj.len(),
                a.input.display(),
                j("trajectory.tum").display()
            );
        }
        Kind::Adarf => {
            let imp = adarf::import_adarf_dir(&a.input)?;
            tagtwin_io::write_reads_file(j("reads.csv"), &imp.log)?;
            tagtwin_io::write_device_file(j("device.toml"), &imp.device)?;
            tagtwin_io::write_truth_file(j("truth.csv"), &imp.truth)?;
            outln!(
                "imported {} reads of {} tags ({} in the truth) from {} aperture files into {}",
                imp.log.reads.len(),
                imp.log.epcs.len(),
                imp.truth.len(),
                imp.files.len(),
                a.out.display()
            );
        }
    }
    Ok(())
}

/// `import ros`: the library reads and writes; this prints what it did.
fn run_ros(a: Args) -> Result<()> {
    let opts = tagtwin_rosbag::ImportOptions {
        pose_topic: a.pose_topic,
        tf: a.tf,
        reads_topic: a.reads_topic,
        reads_map: a.reads_map,
        image_topic: a.image_topic,
        camera_info_topic: a.camera_info_topic,
        on_cut: if a.strict {
            tagtwin_rosbag::OnCut::Fail
        } else {
            tagtwin_rosbag::OnCut::Keep
        },
    };
    if opts.pose_topic.is_none()
        && opts.tf.is_none()
        && opts.reads_topic.is_none()
        && opts.image_topic.is_none()
        && opts.camera_info_topic.is_none()
    {
        anyhow::bail!(
            "import ros needs at least one of --pose-topic, --tf, --reads-topic, --image-topic, --camera-info-topic. Fix: run `tagtwin inspect {}` to see its topics and TF tree",
            a.input.display()
        );
    }
    let bag = tagtwin_rosbag::Bag::open(&a.input)?;
    let imp = tagtwin_rosbag::import(&bag, &opts, &a.out)?;
    outln!(
        "{}: {} ({} bytes) -> {}",
        a.input.display(),
        bag.container,
        imp.bytes,
        a.out.display()
    );
    if let Some(p) = &imp.poses {
        let src = opts
            .pose_topic
            .clone()
            .or(p.chain.clone().map(|c| format!("TF {c}")))
            .unwrap_or_default();
        outln!("  trajectory.tum: {} poses from {src}", p.rows.len());
        if p.covariance.is_some() {
            outln!("  trajectory_covariance.csv: the covariance of each pose");
        }
        if p.duplicate_stamps + p.bad_quaternions + p.outside_span > 0 {
            outln!(
                "  skipped: {} repeated stamp(s), {} non-unit quaternion(s), {} stamp(s) outside a dynamic link's span",
                p.duplicate_stamps,
                p.bad_quaternions,
                p.outside_span
            );
        }
    }
    if let Some(r) = &imp.reads {
        outln!(
            "  reads.csv: {} reads of {} tags",
            r.reads.len(),
            r.epcs.len()
        );
    }
    if let Some(f) = &imp.frames {
        outln!("  frames/: {} images + frames.csv", f.len());
        for (enc, n) in &imp.frames_skipped {
            outln!("  skipped {n} image(s) encoded {enc} (not an 8-bit image)");
        }
    }
    if imp.camera.is_some() {
        match &imp.camera_pose {
            Some(p) => outln!(
                "  camera.toml: from the first CameraInfo, T_DC from TF {}",
                p.chain
            ),
            None => {
                let frame = imp.camera_frame.as_deref().unwrap_or("");
                let why = match &imp.camera_device {
                    Some(d) => format!(
                        "no static TF path from the device frame '{d}' to the camera's frame '{frame}'"
                    ),
                    None => "no device frame: give --tf PARENT:DEVICE, or a pose topic whose messages name a child frame (Odometry, TransformStamped)".to_string(),
                };
                outln!(
                    "  camera.toml: from the first CameraInfo (T_DC set to identity: {why}; set the camera's pose on the device)"
                )
            }
        }
    }
    if let Some(c) = &imp.cut {
        eprintln!(
            "warning: {} is cut short at byte {}: {}; the messages before the cut were imported",
            a.input.display(),
            c.offset,
            c.what
        );
    }
    Ok(())
}
