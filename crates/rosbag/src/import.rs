//! `import ros`: one pass over a log, collecting what the options ask for
//! (poses of a topic, a TF chain, reads, camera frames and info), then every
//! output written into the folder all or nothing (`tagtwin_io::write_dir`).

use std::collections::BTreeMap;
use std::path::Path;

use tagtwin_core::{Camera, Frame, ReadLog};

use crate::bag::{Bag, Connection, Cut};
use crate::error::BagError;
use crate::known::{
    self, CameraImage, CameraInfo, IMAGE_TYPES, POSE_TYPES, Pose7, PoseType, StampNs, stamp_s,
};
use crate::reads::{ReadsDecoder, ReadsMap};
use crate::tf::TfTree;
use crate::wire::WireError;

/// What to take out of a log.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// Poses of this topic into `trajectory.tum`.
    pub pose_topic: Option<String>,
    /// The TF chain `(parent, child)` into `trajectory.tum`.
    pub tf: Option<(String, String)>,
    /// Reads of this topic, mapped by `reads_map`, into `reads.csv`.
    pub reads_topic: Option<String>,
    /// How the reads topic's fields map onto reads.csv's columns.
    pub reads_map: Option<ReadsMap>,
    /// Camera images into `frames/` with `frames/frames.csv`.
    pub image_topic: Option<String>,
    /// CameraInfo into `camera.toml`.
    pub camera_info_topic: Option<String>,
    /// What a log cut short gives.
    pub on_cut: OnCut,
}

/// What an import does with a log cut short (or a chunk that ends early).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OnCut {
    /// Import what came before the cut and report the cut in
    /// [`Imported::cut`] (the CLI's warning).
    #[default]
    Keep,
    /// Fail with [`BagError::Truncated`]: nothing is written.
    Fail,
}

/// Poses with their stamps, sorted, one per stamp.
#[derive(Clone, Debug, Default)]
pub struct Poses {
    /// `(stamp, x y z qx qy qz qw)`.
    pub rows: Vec<(StampNs, Pose7)>,
    /// The covariance of each row, when the messages carry one.
    pub covariance: Option<Vec<[f64; 36]>>,
    /// Messages whose stamp repeated an earlier one (the first kept).
    pub duplicate_stamps: usize,
    /// Messages whose quaternion is more than 1e-2 from unit norm.
    pub bad_quaternions: usize,
    /// TF: stamps of the chain's driving link outside another dynamic link's span.
    pub outside_span: usize,
    /// TF: the chain's links, for the summary.
    pub chain: Option<String>,
}

/// What an import found and wrote.
#[derive(Clone, Debug, Default)]
pub struct Imported {
    /// Every connection of the log.
    pub connections: Vec<Connection>,
    /// Where the log was cut short, if it was (everything before was imported).
    pub cut: Option<Cut>,
    /// Bytes scanned.
    pub bytes: u64,
    /// The trajectory, with `pose_topic` or `tf`.
    pub poses: Option<Poses>,
    /// The reads.
    pub reads: Option<ReadLog>,
    /// Frames written.
    pub frames: Option<Vec<Frame>>,
    /// Image messages skipped (an encoding that is no 8-bit image), by encoding.
    pub frames_skipped: BTreeMap<String, usize>,
    /// The camera, from the first CameraInfo.
    pub camera: Option<Camera>,
    /// The camera's pose on the device, when the device frame
    /// ([`Imported::camera_device`]) reaches the CameraInfo's frame through
    /// static TF links (else camera.toml's `T_DC` is the identity).
    pub camera_pose: Option<CameraPose>,
    /// The device frame `T_DC` was sought from: `--tf`'s child, else the
    /// pose topic's `child_frame_id` (Odometry, TransformStamped); `None`
    /// when neither names one (PoseStamped has no child frame).
    pub camera_device: Option<String>,
    /// The first CameraInfo's frame.
    pub camera_frame: Option<String>,
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
}

/// `T_DC` from the TF tree: the device frame to the camera frame.
#[derive(Clone, Debug)]
pub struct CameraPose {
    /// `device_from_camera`.
    pub device_from_camera: tagtwin_core::trajectory::Pose,
    /// The links composed, e.g. `base_link -> camera_optical (static)`.
    pub chain: String,
}

/// `T_device_camera` when every link from `device` to `camera_frame` is
/// static (a moving camera mount has no single camera.toml pose).
fn camera_on_device(tf: &TfTree, device: &str, camera_frame: &str) -> Option<CameraPose> {
    let camera_frame = camera_frame.strip_prefix('/').unwrap_or(camera_frame);
    if camera_frame.is_empty() || camera_frame == device {
        return None;
    }
    let path = tf.path(device, camera_frame)?;
    if path.iter().any(|(k, _)| tf.links[k].is_dynamic()) {
        return None;
    }
    let device_from_camera = tf.compose(&path, 0)?;
    let chain = path
        .iter()
        .map(|((a, b), fwd)| {
            if *fwd {
                format!("{a} -> {b} (static)")
            } else {
                format!("{b} <- {a} (static, inverted)")
            }
        })
        .collect::<Vec<_>>()
        .join(", ");
    Some(CameraPose {
        device_from_camera,
        chain,
    })
}

/// The listing of topics with their types, for errors and `inspect`.
pub fn topic_listing(connections: &[Connection]) -> String {
    let mut seen = BTreeMap::new();
    for c in connections {
        seen.entry(c.topic.clone())
            .or_insert_with(|| c.type_name.clone());
    }
    if seen.is_empty() {
        return "  (no topics)".into();
    }
    seen.iter()
        .map(|(t, ty)| format!("  {t} ({ty})"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn decode_err(bag: &Bag, c: &Connection, index: u64, e: WireError) -> BagError {
    BagError::Decode {
        file: bag.path.display().to_string(),
        topic: c.topic.clone(),
        type_name: c.type_name.clone(),
        index,
        message: e.to_string(),
    }
}

fn quaternion_ok(p: &Pose7) -> bool {
    let n = (p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6]).sqrt();
    (n - 1.0).abs() <= 1e-2
}

/// Sort by stamp and keep the first message of each stamp.
fn finish_poses(mut raw: Vec<(StampNs, Pose7, Option<[f64; 36]>)>, with_cov: bool) -> Poses {
    raw.sort_by_key(|r| r.0);
    let mut p = Poses::default();
    let mut cov = Vec::new();
    for (t, pose, c) in raw {
        if p.rows.last().is_some_and(|l| l.0 == t) {
            p.duplicate_stamps += 1;
            continue;
        }
        if !quaternion_ok(&pose) {
            p.bad_quaternions += 1;
            continue;
        }
        p.rows.push((t, pose));
        if let Some(c) = c {
            cov.push(c);
        }
    }
    if with_cov {
        p.covariance = Some(cov);
    }
    p
}

/// Read everything `opts` asks for from `bag` (no files written).
/// Images go to `frames_dir` as they arrive when it is given.
pub fn collect(
    bag: &Bag,
    opts: &ImportOptions,
    frames_dir: Option<&Path>,
) -> Result<Imported, BagError> {
    let file = bag.path.display().to_string();
    if opts.pose_topic.is_some() && opts.tf.is_some() {
        return Err(BagError::Usage(
            "--pose-topic and --tf both write trajectory.tum: give one of them".into(),
        ));
    }
    if opts.reads_topic.is_some() != opts.reads_map.is_some() {
        return Err(BagError::Usage(
            "--reads-topic and --reads-map go together: give both".into(),
        ));
    }
    let mut raw_poses: Vec<(StampNs, Pose7, Option<[f64; 36]>)> = Vec::new();
    let mut pose_type: Option<PoseType> = None;
    // The device frame of the pose topic (its first child_frame_id).
    let mut pose_child: Option<String> = None;
    let mut tf = TfTree::default();
    let mut counts: Vec<u64> = Vec::new();
    let mut reads_dec: Option<ReadsDecoder> = None;
    let mut reads = ReadLog::new();
    let mut frames: Vec<Frame> = Vec::new();
    let mut skipped: BTreeMap<String, usize> = BTreeMap::new();
    let mut camera: Option<CameraInfo> = None;
    let mut on = |ci: usize, c: &Connection, log_ns: u64, data: &[u8]| -> Result<(), BagError> {
        if counts.len() <= ci {
            counts.resize(ci + 1, 0);
        }
        let index = counts[ci];
        counts[ci] += 1;
        let topic = c.topic.as_str();
        if opts.pose_topic.as_deref() == Some(topic) {
            let pt = match pose_type {
                Some(t) => t,
                None => {
                    let t =
                        PoseType::of(&c.type_name).ok_or_else(|| BagError::UnsupportedType {
                            file: file.clone(),
                            topic: topic.into(),
                            type_name: c.type_name.clone(),
                            purpose: "--pose-topic",
                            supported: POSE_TYPES.into(),
                        })?;
                    pose_type = Some(t);
                    t
                }
            };
            let m = pt
                .decode(data, c.encoding)
                .map_err(|e| decode_err(bag, c, index, e))?;
            if pose_child.is_none() {
                pose_child = m.child_frame_id.clone();
            }
            raw_poses.push((m.header.stamp_ns, m.pose, m.covariance.map(|b| *b)));
        }
        // TF for `--tf`, and for the camera's T_DC (static links) when a
        // CameraInfo is asked for; a TF message that does not decode is an
        // error only for `--tf`.
        if (opts.tf.is_some() || opts.camera_info_topic.is_some())
            && (topic == "/tf" || topic == "/tf_static" || topic == "tf")
            && known::is_tf_message(&c.type_name)
        {
            match known::decode_tf(data, c.encoding) {
                Ok(links) => {
                    for l in links {
                        tf.add(l, topic == "/tf_static");
                    }
                }
                Err(e) if opts.tf.is_some() => return Err(decode_err(bag, c, index, e)),
                Err(_) => {}
            }
        }
        if opts.reads_topic.as_deref() == Some(topic) {
            if reads_dec.is_none() {
                let map = opts
                    .reads_map
                    .as_ref()
                    .ok_or_else(|| BagError::Usage("--reads-topic needs --reads-map".into()))?;
                reads_dec = Some(ReadsDecoder::new(&file, c, map)?);
            }
            if let Some(d) = &reads_dec {
                d.decode(data, log_ns, &mut reads)
                    .map_err(|e| decode_err(bag, c, index, e))?;
            }
        }
        if opts.image_topic.as_deref() == Some(topic) {
            let img = known::decode_image(&c.type_name, data, c.encoding).ok_or_else(|| {
                BagError::UnsupportedType {
                    file: file.clone(),
                    topic: topic.into(),
                    type_name: c.type_name.clone(),
                    purpose: "--image-topic",
                    supported: IMAGE_TYPES.into(),
                }
            })?;
            let img = img.map_err(|e| decode_err(bag, c, index, e))?;
            if let Some(dir) = frames_dir {
                match crate::images::write_frame(dir, frames.len(), &img)? {
                    Ok(name) => {
                        let stamp = match &img {
                            CameraImage::Raw { header, .. }
                            | CameraImage::Compressed { header, .. } => header.stamp_ns,
                        };
                        frames.push(Frame {
                            time_s: stamp_s(stamp),
                            file: name,
                            depth_file: None,
                        });
                    }
                    Err(enc) => *skipped.entry(enc).or_default() += 1,
                }
            }
        }
        if opts.camera_info_topic.as_deref() == Some(topic) && camera.is_none() {
            if !known::is_camera_info(&c.type_name) {
                return Err(BagError::UnsupportedType {
                    file: file.clone(),
                    topic: topic.into(),
                    type_name: c.type_name.clone(),
                    purpose: "--camera-info-topic",
                    supported: "sensor_msgs/CameraInfo".into(),
                });
            }
            camera = Some(
                known::decode_camera_info(data, c.encoding)
                    .map_err(|e| decode_err(bag, c, index, e))?,
            );
        }
        Ok(())
    };
    let end = bag.scan(&mut on)?;
    if let (OnCut::Fail, Some(cut)) = (opts.on_cut, &end.cut) {
        return Err(BagError::Truncated {
            file: file.clone(),
            offset: cut.offset,
            what: cut.what.clone(),
        });
    }
    let has = |t: &str| end.connections.iter().any(|c| c.topic == t);
    for t in [
        &opts.pose_topic,
        &opts.reads_topic,
        &opts.image_topic,
        &opts.camera_info_topic,
    ]
    .into_iter()
    .flatten()
    {
        if !has(t) {
            return Err(BagError::NoTopic {
                file: file.clone(),
                topic: t.clone(),
                listing: topic_listing(&end.connections),
            });
        }
    }
    let mut out = Imported {
        connections: end.connections.clone(),
        cut: end.cut.clone(),
        bytes: end.bytes,
        ..Imported::default()
    };
    if opts.pose_topic.is_some() {
        let with_cov = matches!(
            pose_type,
            Some(PoseType::PoseWithCovarianceStamped | PoseType::Odometry)
        );
        out.poses = Some(finish_poses(raw_poses, with_cov));
    }
    if let Some((parent, child)) = &opts.tf {
        tf.finish();
        let chain = tf.chain(parent, child).ok_or_else(|| BagError::NoTfPath {
            file: file.clone(),
            parent: parent.clone(),
            child: child.clone(),
            tree: tf.describe_for(&[parent, child]),
        })?;
        let raw = chain
            .poses
            .iter()
            .map(|(t, p)| {
                let q = p.rotation.quaternion();
                let v = p.translation.vector;
                (*t, [v.x, v.y, v.z, q.i, q.j, q.k, q.w], None)
            })
            .collect();
        let mut p = finish_poses(raw, false);
        p.outside_span = chain.skipped;
        p.chain = Some(
            chain
                .path
                .iter()
                .map(|((a, b), fwd)| {
                    let kind = if tf.links[&(a.clone(), b.clone())].is_dynamic() {
                        "dynamic"
                    } else {
                        "static"
                    };
                    if *fwd {
                        format!("{a} -> {b} ({kind})")
                    } else {
                        format!("{b} <- {a} ({kind}, inverted)")
                    }
                })
                .collect::<Vec<_>>()
                .join(", "),
        );
        out.poses = Some(p);
    }
    if opts.reads_topic.is_some() {
        reads.sort_by_time();
        out.reads = Some(reads);
    }
    if opts.image_topic.is_some() {
        out.frames = Some(frames);
        out.frames_skipped = skipped;
    }
    if let Some(ci) = camera {
        let mut cam = crate::images::camera_from_info(&file, &ci)?;
        let device = match &opts.tf {
            Some((_, child)) => Some(child.clone()),
            None => pose_child
                .map(|c| c.strip_prefix('/').unwrap_or(&c).to_string())
                .filter(|c| !c.is_empty()),
        };
        if let Some(device) = &device {
            tf.finish();
            out.camera_pose = camera_on_device(&tf, device, &ci.header.frame_id);
            if let Some(p) = &out.camera_pose {
                cam.device_from_camera = p.device_from_camera;
            }
        }
        out.camera_device = device;
        out.camera_frame = Some(ci.header.frame_id.clone());
        out.camera = Some(cam);
    }
    Ok(out)
}

/// Import into `out_dir`: read, then write every output all or nothing.
pub fn import(bag: &Bag, opts: &ImportOptions, out_dir: &Path) -> Result<Imported, BagError> {
    tagtwin_io::write_dir(
        out_dir,
        &["frames"],
        |stage| -> Result<Imported, BagError> {
            let frames_dir = stage.join("frames");
            if opts.image_topic.is_some() {
                tagtwin_io::create_dir_all(&frames_dir)?;
            }
            let mut imp = collect(bag, opts, Some(&frames_dir))?;
            crate::write::write_outputs(stage, &mut imp)?;
            Ok(imp)
        },
    )
}
