//! A little-endian CDR serializer (the layout [`crate::wire`] reads), for
//! writing ROS 2 messages into test fixtures, benches and examples.

/// A CDR message being written.
#[derive(Clone, Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        CdrWriter::new()
    }
}

impl CdrWriter {
    /// An empty message (the `00 01 00 00` little-endian encapsulation header).
    pub fn new() -> Self {
        CdrWriter {
            buf: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// A `uint32` (also sequence lengths).
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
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

    /// A string (length with the NUL, bytes, NUL).
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `std_msgs/Header` at `stamp_ns`.
    pub fn header(&mut self, stamp_ns: i64, frame_id: &str) -> &mut Self {
        self.i32(stamp_ns.div_euclid(1_000_000_000) as i32);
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
    let mut w = CdrWriter::new();
    w.u32(links.len() as u32);
    for (t, p, c, v) in links {
        w.header(*t, p).string(c).f64s(v);
    }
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
