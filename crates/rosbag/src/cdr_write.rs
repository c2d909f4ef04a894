//! A message serializer for both wire encodings [`crate::wire`] reads:
//! little-endian CDR (ROS 2; aligned, strings counting their NUL) and ROS 1
//! serialization (packed; strings without a NUL; `std_msgs/Header` with its
//! `seq`), for writing messages into test fixtures, benches and examples.

use crate::wire::Encoding;

/// A message being written.
#[derive(Clone, Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
    encoding: Encoding,
}

impl Default for CdrWriter {
    fn default() -> Self {
        CdrWriter::new()
    }
}

impl CdrWriter {
    /// An empty CDR message (the `00 01 00 00` little-endian encapsulation header).
    pub fn new() -> Self {
        CdrWriter {
            buf: vec![0, 1, 0, 0],
            encoding: Encoding::Cdr,
        }
    }

    /// An empty message in `encoding`.
    pub fn with_encoding(encoding: Encoding) -> Self {
        match encoding {
            Encoding::Cdr => CdrWriter::new(),
            Encoding::Ros1 => CdrWriter {
                buf: Vec::new(),
                encoding,
            },
        }
    }

    fn align(&mut self, n: usize) {
        if self.encoding == Encoding::Ros1 {
            return;
        }
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// A `uint16`.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `uint32` (also sequence lengths).
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `uint64`.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// Several `float64`s.
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        for x in v {
            self.f64(*x);
        }
        self
    }

    /// A `uint8[]` (its `u32` length, then the bytes).
    pub fn bytes(&mut self, v: &[u8]) -> &mut Self {
        self.u32(v.len() as u32);
        self.buf.extend_from_slice(v);
        self
    }

    /// A string (CDR: length with the NUL, bytes, NUL; ROS 1: length, bytes).
    pub fn string(&mut self, s: &str) -> &mut Self {
        if self.encoding == Encoding::Ros1 {
            return self.bytes(s.as_bytes());
        }
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `std_msgs/Header` at `stamp_ns` (ROS 1: `seq` 0 first).
    pub fn header(&mut self, stamp_ns: i64, frame_id: &str) -> &mut Self {
        if self.encoding == Encoding::Ros1 {
            self.u32(0);
            self.u32(stamp_ns.div_euclid(1_000_000_000) as u32);
        } else {
            self.i32(stamp_ns.div_euclid(1_000_000_000) as i32);
        }
        self.u32(stamp_ns.rem_euclid(1_000_000_000) as u32);
        self.string(frame_id)
    }

    /// The bytes.
    pub fn finish(&self) -> Vec<u8> {
        self.buf.clone()
    }
}

/// A `tf2_msgs/msg/TFMessage` of `(stamp, parent, child, x y z qx qy qz qw)`.
pub fn tf_message(links: &[(i64, &str, &str, [f64; 7])]) -> Vec<u8> {
    tf_message_in(Encoding::Cdr, links)
}

/// A TFMessage in `encoding`.
pub fn tf_message_in(encoding: Encoding, links: &[(i64, &str, &str, [f64; 7])]) -> Vec<u8> {
    let mut w = CdrWriter::with_encoding(encoding);
    w.u32(links.len() as u32);
    for (t, p, c, v) in links {
        w.header(*t, p).string(c).f64s(v);
    }
    w.finish()
}

/// A `geometry_msgs/PoseStamped` in `encoding` (`x y z qx qy qz qw`).
pub fn pose_stamped(encoding: Encoding, stamp_ns: i64, frame: &str, pose: [f64; 7]) -> Vec<u8> {
    let mut w = CdrWriter::with_encoding(encoding);
    w.header(stamp_ns, frame).f64s(&pose);
    w.finish()
}

/// A `sensor_msgs/Image` in `encoding`: `pixels` are `height` rows of
/// `step` bytes in the image encoding `image_encoding` (`mono8`, `rgb8`, ...).
pub struct ImageMsg<'a> {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// Header frame id.
    pub frame: &'a str,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// The image encoding (`mono8`, `rgb8`, `bgr8`, `mono16`, ...).
    pub image_encoding: &'a str,
    /// Whether multi-byte pixels are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixel bytes.
    pub pixels: &'a [u8],
}

/// Serialize a [`ImageMsg`] as a sensor_msgs/Image in `encoding`.
pub fn image(encoding: Encoding, m: &ImageMsg<'_>) -> Vec<u8> {
    let mut w = CdrWriter::with_encoding(encoding);
    w.header(m.stamp_ns, m.frame)
        .u32(m.height)
        .u32(m.width)
        .string(m.image_encoding)
        .u8(u8::from(m.is_bigendian))
        .u32(m.step)
        .bytes(m.pixels);
    w.finish()
}

/// A `sensor_msgs/CompressedImage` in `encoding` (`format`: `jpeg`, `png`, ...).
pub fn compressed_image(
    encoding: Encoding,
    stamp_ns: i64,
    frame: &str,
    format: &str,
    data: &[u8],
) -> Vec<u8> {
    let mut w = CdrWriter::with_encoding(encoding);
    w.header(stamp_ns, frame).string(format).bytes(data);
    w.finish()
}

/// A `sensor_msgs/CameraInfo` in `encoding`: size, distortion model, `D`
/// and `K` (row-major); `R` identity, `P` = `[K | 0]`, no binning, full ROI.
pub fn camera_info(
    encoding: Encoding,
    stamp_ns: i64,
    frame: &str,
    (width, height): (u32, u32),
    distortion_model: &str,
    d: &[f64],
    k: [f64; 9],
) -> Vec<u8> {
    let mut w = CdrWriter::with_encoding(encoding);
    w.header(stamp_ns, frame)
        .u32(height)
        .u32(width)
        .string(distortion_model)
        .u32(d.len() as u32)
        .f64s(d)
        .f64s(&k)
        .f64s(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
        .f64s(&[
            k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0,
        ])
        .u32(0)
        .u32(0)
        .u32(0)
        .u32(0)
        .u32(0)
        .u32(0)
        .u8(0);
    w.finish()
}
/// A `nav_msgs/msg/Odometry` (twist zero).
pub fn odometry(
    stamp_ns: i64,
    frame: &str,
    child: &str,
    pose: [f64; 7],
    cov: &[f64; 36],
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(stamp_ns, frame)
        .string(child)
        .f64s(&pose)
        .f64s(cov)
        .f64s(&[0.0; 6])
        .f64s(&[0.0; 36]);
    w.finish()
}

/// The ros2msg definition of tf2_msgs/msg/TFMessage, as rosbag2 writes it.
pub const TF_MESSAGE_DEF: &str = "geometry_msgs/TransformStamped[] transforms\n\
================================================================================\n\
MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n\
================================================================================\n\
MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
