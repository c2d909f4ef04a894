//! The message types this crate decodes without a definition: poses
//! (geometry_msgs PoseStamped, PoseWithCovarianceStamped, TransformStamped,
//! nav_msgs Odometry), TF (tf2_msgs TFMessage), camera images
//! (sensor_msgs Image, CompressedImage) and CameraInfo; field layouts from
//! the ROS message definitions (common_msgs, ROS 1 noetic and ROS 2 alike,
//! except `std_msgs/Header`, which has a `uint32 seq` before the stamp in
//! ROS 1 only, and the stamp, `time` in ROS 1 and `builtin_interfaces/Time`
//! (int32 sec, uint32 nanosec) in ROS 2).

use crate::wire::{Cursor, Encoding, WireError};

/// `geometry_msgs/msg/PoseStamped` -> `geometry_msgs/PoseStamped`.
pub fn base_type(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

/// A header stamp, nanoseconds since the epoch (or since the log's zero).
pub type StampNs = i64;

/// Seconds of a stamp as `sec.nnnnnnnnn`, exact.
pub fn stamp_text(t: StampNs) -> String {
    let sign = if t < 0 { "-" } else { "" };
    let a = t.unsigned_abs();
    format!("{sign}{}.{:09}", a / 1_000_000_000, a % 1_000_000_000)
}

/// A stamp in seconds: the f64 nearest to `t / 1e9`, the value parsing
/// [`stamp_text`] gives (so a stamp written as `sec.nnnnnnnnn` into a TUM
/// file and one written as `time_s` into reads.csv read back equal). About
/// 0.2 us resolution at today's epoch.
pub fn stamp_s(t: StampNs) -> f64 {
    const EXACT: i64 = 1 << 53;
    if (-EXACT..=EXACT).contains(&t) {
        // t is exact as f64, and one IEEE division rounds correctly.
        t as f64 / 1e9
    } else {
        stamp_text(t).parse().unwrap_or(t as f64 / 1e9)
    }
}

/// `std_msgs/Header` without its ROS 1 `seq`.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// Stamp.
    pub stamp_ns: StampNs,
    /// Frame id.
    pub frame_id: String,
}

/// Read a `std_msgs/Header`.
pub fn header(c: &mut Cursor<'_>) -> Result<Header, WireError> {
    if !c.is_cdr() {
        c.u32()?; // seq
    }
    let stamp_ns = time(c)?;
    let frame_id = c.string()?.to_string();
    Ok(Header { stamp_ns, frame_id })
}

/// Read a ROS 1 `time` or a ROS 2 `builtin_interfaces/Time`.
pub fn time(c: &mut Cursor<'_>) -> Result<StampNs, WireError> {
    let sec = if c.is_cdr() {
        c.i32()? as i64
    } else {
        c.u32()? as i64
    };
    let nsec = c.u32()? as i64;
    Ok(sec * 1_000_000_000 + nsec)
}

/// Position and orientation: `x y z qx qy qz qw` (the TUM order).
pub type Pose7 = [f64; 7];

/// A pose from a message.
#[derive(Clone, Debug, PartialEq)]
pub struct StampedPose {
    /// Its header.
    pub header: Header,
    /// The child frame (TransformStamped, Odometry).
    pub child_frame_id: Option<String>,
    /// The pose.
    pub pose: Pose7,
    /// Row-major 6x6 covariance over (x, y, z, rotation about x, y, z), when
    /// the message has one.
    pub covariance: Option<Box<[f64; 36]>>,
}

/// The pose message types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseType {
    /// geometry_msgs/PoseStamped.
    PoseStamped,
    /// geometry_msgs/PoseWithCovarianceStamped.
    PoseWithCovarianceStamped,
    /// geometry_msgs/TransformStamped.
    TransformStamped,
    /// nav_msgs/Odometry.
    Odometry,
}

/// The pose types, as a list for messages.
pub const POSE_TYPES: &str = "geometry_msgs/PoseStamped, geometry_msgs/PoseWithCovarianceStamped, geometry_msgs/TransformStamped, nav_msgs/Odometry (ROS 1 or ROS 2 names)";

impl PoseType {
    /// The pose type of a message type name, if it is one.
    pub fn of(type_name: &str) -> Option<PoseType> {
        Some(match base_type(type_name).as_str() {
            "geometry_msgs/PoseStamped" => PoseType::PoseStamped,
            "geometry_msgs/PoseWithCovarianceStamped" => PoseType::PoseWithCovarianceStamped,
            "geometry_msgs/TransformStamped" => PoseType::TransformStamped,
            "nav_msgs/Odometry" => PoseType::Odometry,
            _ => return None,
        })
    }

    /// Decode one message.
    pub fn decode(self, data: &[u8], encoding: Encoding) -> Result<StampedPose, WireError> {
        let mut c = Cursor::new(data, encoding)?;
        let header = header(&mut c)?;
        let (child_frame_id, pose, covariance) = match self {
            PoseType::PoseStamped => (None, c.f64s::<7>()?, None),
            PoseType::PoseWithCovarianceStamped => {
                let p = c.f64s::<7>()?;
                (None, p, Some(Box::new(c.f64s::<36>()?)))
            }
            PoseType::TransformStamped => {
                let child = c.string()?.to_string();
                (Some(child), c.f64s::<7>()?, None)
            }
            PoseType::Odometry => {
                let child = c.string()?.to_string();
                let p = c.f64s::<7>()?;
                (Some(child), p, Some(Box::new(c.f64s::<36>()?)))
            }
        };
        Ok(StampedPose {
            header,
            child_frame_id,
            pose,
            covariance,
        })
    }
}

/// Whether a type is `tf2_msgs/TFMessage` (or ROS 1's `tf/tfMessage`).
pub fn is_tf_message(type_name: &str) -> bool {
    matches!(
        base_type(type_name).as_str(),
        "tf2_msgs/TFMessage" | "tf/tfMessage"
    )
}

/// One link of a TF message.
#[derive(Clone, Debug, PartialEq)]
pub struct TfLink {
    /// Stamp.
    pub stamp_ns: StampNs,
    /// Parent frame (`header.frame_id`), without a leading `/`.
    pub parent: String,
    /// Child frame, without a leading `/`.
    pub child: String,
    /// `T_parent_child`: `x y z qx qy qz qw`.
    pub transform: Pose7,
}

fn frame(s: &str) -> String {
    s.strip_prefix('/').unwrap_or(s).to_string()
}

/// Decode a TFMessage.
pub fn decode_tf(data: &[u8], encoding: Encoding) -> Result<Vec<TfLink>, WireError> {
    let mut c = Cursor::new(data, encoding)?;
    let n = c.seq_len()?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let h = header(&mut c)?;
        let child = frame(c.string()?);
        out.push(TfLink {
            stamp_ns: h.stamp_ns,
            parent: frame(&h.frame_id),
            child,
            transform: c.f64s::<7>()?,
        });
    }
    Ok(out)
}

/// A camera image from sensor_msgs Image or CompressedImage.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraImage {
    /// Raw pixels.
    Raw {
        /// Header.
        header: Header,
        /// Rows.
        height: u32,
        /// Columns.
        width: u32,
        /// `mono8`, `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono16`, `16UC1`, ...
        encoding: String,
        /// Big-endian pixel data.
        is_bigendian: bool,
        /// Bytes per row.
        step: u32,
        /// The pixels.
        data: Vec<u8>,
    },
    /// An encoded image (`jpeg`, `png`, possibly with a prefix like `rgb8; jpeg compressed bgr8`).
    Compressed {
        /// Header.
        header: Header,
        /// The format string.
        format: String,
        /// The encoded bytes.
        data: Vec<u8>,
    },
}

/// The image types.
pub const IMAGE_TYPES: &str = "sensor_msgs/Image, sensor_msgs/CompressedImage";

/// Decode an image message of type `type_name`; `None` if it is no image type.
pub fn decode_image(
    type_name: &str,
    data: &[u8],
    encoding: Encoding,
) -> Option<Result<CameraImage, WireError>> {
    let run = |compressed: bool| -> Result<CameraImage, WireError> {
        let mut c = Cursor::new(data, encoding)?;
        let header = header(&mut c)?;
        if compressed {
            let format = c.string()?.to_string();
            let n = c.seq_len()?;
            return Ok(CameraImage::Compressed {
                header,
                format,
                data: c.bytes(n)?.to_vec(),
            });
        }
        let height = c.u32()?;
        let width = c.u32()?;
        let enc = c.string()?.to_string();
        let is_bigendian = c.u8()? != 0;
        let step = c.u32()?;
        let n = c.seq_len()?;
        Ok(CameraImage::Raw {
            header,
            height,
            width,
            encoding: enc,
            is_bigendian,
            step,
            data: c.bytes(n)?.to_vec(),
        })
    };
    match base_type(type_name).as_str() {
        "sensor_msgs/Image" => Some(run(false)),
        "sensor_msgs/CompressedImage" => Some(run(true)),
        _ => None,
    }
}

/// sensor_msgs/CameraInfo: size, distortion model and coefficients, `K`.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`, ...
    pub distortion_model: String,
    /// `D`.
    pub d: Vec<f64>,
    /// `K`, row-major 3x3.
    pub k: [f64; 9],
}

/// Whether a type is sensor_msgs/CameraInfo.
pub fn is_camera_info(type_name: &str) -> bool {
    base_type(type_name) == "sensor_msgs/CameraInfo"
}

/// Decode a CameraInfo.
pub fn decode_camera_info(data: &[u8], encoding: Encoding) -> Result<CameraInfo, WireError> {
    let mut c = Cursor::new(data, encoding)?;
    let header = header(&mut c)?;
    let height = c.u32()?;
    let width = c.u32()?;
    let distortion_model = c.string()?.to_string();
    let n = c.u32()? as usize;
    if n > c.remaining() / 8 {
        return Err(WireError {
            offset: c.offset(),
            what: format!("{n} distortion coefficients do not fit in the message"),
        });
    }
    let mut d = Vec::with_capacity(n);
    for _ in 0..n {
        d.push(c.f64()?);
    }
    let k = c.f64s::<9>()?;
    Ok(CameraInfo {
        header,
        height,
        width,
        distortion_model,
        d,
        k,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamp_s_is_the_nearest_double_to_the_stamp_text() {
        for t in [
            0,
            1,
            33_333_333,
            12_345_678_901,
            -1_500_000_001,
            (1 << 53) - 1,
            1 << 53,
            (1 << 53) + 7,
            1_700_000_000_123_456_789,
            1_502_792_570_283_404_827,
        ] {
            let want: f64 = stamp_text(t).parse().expect("a decimal");
            assert_eq!(stamp_s(t), want, "{t}");
        }
    }
}
