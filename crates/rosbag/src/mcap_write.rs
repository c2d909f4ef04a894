//! A small MCAP writer over the `mcap` crate, laid out as rosbag2 writes
//! its files (`ros2` profile, `ros2msg` schemas, CDR channels, chunked),
//! for tests, benches and examples; and the TF + odometry file of the
//! speed figures.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// How an MCAP's chunks are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum McapCompression {
    /// No chunk compression.
    None,
    /// Zstandard.
    Zstd,
    /// LZ4 frames.
    Lz4,
}

/// Whether the file ends with a summary section (schemas, channels,
/// statistics, chunk indexes) and message indexes after each chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum McapSummary {
    /// Everything rosbag2 writes.
    Full,
    /// Data section only: a reader must go front to back.
    None,
}

/// One channel of a file being written.
#[derive(Clone, Debug)]
pub struct McapChannel {
    /// Topic.
    pub topic: String,
    /// Schema name, e.g. `geometry_msgs/msg/PoseStamped`.
    pub type_name: String,
    /// Its `ros2msg` definition (may be empty for the well-known types).
    pub definition: String,
}

/// Serialize an MCAP: `messages` are `(channel index, log time ns, CDR
/// data)` in time order; chunks close at `chunk_bytes`.
pub fn write_mcap<W: Write + Seek>(
    w: W,
    channels: &[McapChannel],
    messages: &[(usize, u64, Vec<u8>)],
    compression: McapCompression,
    summary: McapSummary,
    chunk_bytes: u64,
) -> Result<(), mcap::McapError> {
    let mut opts = mcap::WriteOptions::new()
        .compression(match compression {
            McapCompression::None => None,
            McapCompression::Zstd => Some(mcap::Compression::Zstd),
            McapCompression::Lz4 => Some(mcap::Compression::Lz4),
        })
        .chunk_size(Some(chunk_bytes))
        .profile("ros2");
    if summary == McapSummary::None {
        opts = opts
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_message_indexes(false)
            .emit_chunk_indexes(false);
    }
    let mut out = opts.create(w)?;
    let none = BTreeMap::new();
    let mut ids = Vec::with_capacity(channels.len());
    let mut schemas: BTreeMap<(String, String), u16> = BTreeMap::new();
    for c in channels {
        let key = (c.type_name.clone(), c.definition.clone());
        let s = match schemas.get(&key) {
            Some(&s) => s,
            None => {
                let s = out.add_schema(&c.type_name, "ros2msg", c.definition.as_bytes())?;
                schemas.insert(key, s);
                s
            }
        };
        ids.push(out.add_channel(s, &c.topic, "cdr", &none)?);
    }
    for (seq, (c, t, data)) in messages.iter().enumerate() {
        let Some(&channel_id) = ids.get(*c) else {
            return Err(mcap::McapError::UnknownChannel(seq as u32, *c as u16));
        };
        let h = mcap::records::MessageHeader {
            channel_id,
            sequence: seq as u32,
            log_time: *t,
            publish_time: *t,
        };
        out.write_to_known_channel(&h, data)?;
    }
    out.finish()?;
    Ok(())
}

/// The speed figures' file: `/tf` (odom -> base_link, 100 Hz) and `/odom`
/// (nav_msgs Odometry with covariance, 50 Hz), values with noise in every
/// mantissa so zstd cannot shrink them away, zstd chunks of 4 MiB, with a
/// summary, until about `file_bytes` are on disk (the compressed size is
/// checked after every 4 MiB of messages). Returns the message count.
pub fn write_tf_odometry<W: Write + Seek>(w: W, file_bytes: u64) -> Result<u64, mcap::McapError> {
    use crate::cdr_write::{TF_MESSAGE_DEF, odometry, tf_message};
    let written = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let mut out = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(4 << 20))
        .profile("ros2")
        .create(CountingWriter {
            inner: w,
            bytes: written.clone(),
        })?;
    let none = BTreeMap::new();
    let s = out.add_schema(
        "tf2_msgs/msg/TFMessage",
        "ros2msg",
        TF_MESSAGE_DEF.as_bytes(),
    )?;
    let tf = out.add_channel(s, "/tf", "cdr", &none)?;
    let s = out.add_schema("nav_msgs/msg/Odometry", "ros2msg", b"")?;
    let od = out.add_channel(s, "/odom", "cdr", &none)?;
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut noise = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let (mut k, mut seq) = (0i64, 0u32);
    loop {
        if k % 20_000 == 0 && written.get() >= file_bytes {
            break;
        }
        let t = 1_700_000_000_000_000_000 + k * 10_000_000;
        let a = k as f64 * 1e-3;
        let pose = [
            a.cos() + noise(),
            a.sin() + noise(),
            noise(),
            0.0,
            0.0,
            noise(),
            1.0,
        ];
        let data = tf_message(&[(t, "odom", "base_link", pose)]);
        seq += 1;
        let h = |ch, seq| mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: t as u64,
            publish_time: t as u64,
        };
        out.write_to_known_channel(&h(tf, seq), &data)?;
        if k % 2 == 0 {
            let mut cov = [0.0; 36];
            for c in &mut cov {
                *c = noise();
            }
            let data = odometry(t, "odom", "base_link", pose, &cov);
            seq += 1;
            out.write_to_known_channel(&h(od, seq), &data)?;
        }
        k += 1;
    }
    out.finish()?;
    Ok(seq as u64)
}

/// Counts the bytes written through it (the file size so far).
struct CountingWriter<W> {
    inner: W,
    bytes: std::rc::Rc<std::cell::Cell<u64>>,
}

impl<W: Write> Write for CountingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes.set(self.bytes.get() + n as u64);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for CountingWriter<W> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}
