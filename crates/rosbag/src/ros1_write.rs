//! A small ROS 1 bag writer (format 2.0, chunked, with the index section
//! rosbag writes: index data after each chunk, then connection and chunk
//! info records), for tests, examples and `simulate`-style fixtures.

use std::io::Write;

use crate::ros1::op;

/// How the chunks are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ros1Compression {
    /// Uncompressed.
    None,
    /// bzip2.
    Bz2,
    /// LZ4 frame format.
    Lz4,
}

impl Ros1Compression {
    fn name(self) -> &'static str {
        match self {
            Ros1Compression::None => "none",
            Ros1Compression::Bz2 => "bz2",
            Ros1Compression::Lz4 => "lz4",
        }
    }
}

/// One connection of a bag being written.
#[derive(Clone, Debug)]
pub struct Ros1Connection {
    /// Topic.
    pub topic: String,
    /// Type, e.g. `geometry_msgs/PoseStamped`.
    pub type_name: String,
    /// The full message definition (with its dependencies).
    pub definition: String,
}

/// A chunk's position, first and last time, and (connection, count) pairs.
type ChunkInfo = (u64, u64, u64, Vec<(u32, u32)>);

fn field(out: &mut Vec<u8>, name: &str, value: &[u8]) {
    out.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
    out.extend_from_slice(name.as_bytes());
    out.push(b'=');
    out.extend_from_slice(value);
}

fn record(out: &mut Vec<u8>, header: &[u8], data: &[u8]) {
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

fn time_bytes(t_ns: u64) -> [u8; 8] {
    let mut b = [0u8; 8];
    b[..4].copy_from_slice(&((t_ns / 1_000_000_000) as u32).to_le_bytes());
    b[4..].copy_from_slice(&((t_ns % 1_000_000_000) as u32).to_le_bytes());
    b
}

fn connection_record(out: &mut Vec<u8>, id: u32, c: &Ros1Connection) {
    let mut h = Vec::new();
    field(&mut h, "op", &[op::CONNECTION]);
    field(&mut h, "conn", &id.to_le_bytes());
    field(&mut h, "topic", c.topic.as_bytes());
    let mut d = Vec::new();
    field(&mut d, "topic", c.topic.as_bytes());
    field(&mut d, "type", c.type_name.as_bytes());
    field(&mut d, "md5sum", b"*");
    field(&mut d, "message_definition", c.definition.as_bytes());
    record(out, &h, &d);
}

/// Serialize a bag: `messages` are `(connection index, log time ns, data)`
/// in time order, `chunk_bytes` the uncompressed size at which a chunk is
/// closed.
pub fn write_ros1_bag(
    w: &mut impl Write,
    connections: &[Ros1Connection],
    messages: &[(usize, u64, Vec<u8>)],
    compression: Ros1Compression,
    chunk_bytes: usize,
) -> std::io::Result<()> {
    let mut out = b"#ROSBAG V2.0\n".to_vec();
    let header_at = out.len();
    out.resize(header_at + 4096, b' ');
    let mut declared = vec![false; connections.len()];
    let mut chunk_infos: Vec<ChunkInfo> = Vec::new();
    let mut i = 0;
    while i < messages.len() {
        let mut inner = Vec::new();
        let mut index: Vec<Vec<(u64, u32)>> = vec![Vec::new(); connections.len()];
        let (t0, mut t1) = (messages[i].1, messages[i].1);
        while i < messages.len() && (inner.len() < chunk_bytes || inner.is_empty()) {
            let (c, t, data) = &messages[i];
            if !declared[*c] {
                connection_record(&mut inner, *c as u32, &connections[*c]);
                declared[*c] = true;
            }
            index[*c].push((*t, inner.len() as u32));
            let mut h = Vec::new();
            field(&mut h, "op", &[op::MSG_DATA]);
            field(&mut h, "conn", &(*c as u32).to_le_bytes());
            field(&mut h, "time", &time_bytes(*t));
            record(&mut inner, &h, data);
            t1 = t1.max(*t);
            i += 1;
        }
        let packed = match compression {
            Ros1Compression::None => inner.clone(),
            Ros1Compression::Bz2 => {
                let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
                e.write_all(&inner)?;
                e.finish()?
            }
            Ros1Compression::Lz4 => {
                let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
                e.write_all(&inner)?;
                e.finish().map_err(std::io::Error::other)?
            }
        };
        let chunk_pos = out.len() as u64;
        let mut h = Vec::new();
        field(&mut h, "op", &[op::CHUNK]);
        field(&mut h, "compression", compression.name().as_bytes());
        field(&mut h, "size", &(inner.len() as u32).to_le_bytes());
        record(&mut out, &h, &packed);
        let mut counts = Vec::new();
        for (c, entries) in index.iter().enumerate() {
            if entries.is_empty() {
                continue;
            }
            let mut h = Vec::new();
            field(&mut h, "op", &[op::INDEX_DATA]);
            field(&mut h, "ver", &1u32.to_le_bytes());
            field(&mut h, "conn", &(c as u32).to_le_bytes());
            field(&mut h, "count", &(entries.len() as u32).to_le_bytes());
            let mut d = Vec::new();
            for (t, off) in entries {
                d.extend_from_slice(&time_bytes(*t));
                d.extend_from_slice(&off.to_le_bytes());
            }
            record(&mut out, &h, &d);
            counts.push((c as u32, entries.len() as u32));
        }
        chunk_infos.push((chunk_pos, t0, t1, counts));
    }
    let index_pos = out.len() as u64;
    for (c, conn) in connections.iter().enumerate() {
        connection_record(&mut out, c as u32, conn);
    }
    for (pos, t0, t1, counts) in &chunk_infos {
        let mut h = Vec::new();
        field(&mut h, "op", &[op::CHUNK_INFO]);
        field(&mut h, "ver", &1u32.to_le_bytes());
        field(&mut h, "chunk_pos", &pos.to_le_bytes());
        field(&mut h, "start_time", &time_bytes(*t0));
        field(&mut h, "end_time", &time_bytes(*t1));
        field(&mut h, "count", &(counts.len() as u32).to_le_bytes());
        let mut d = Vec::new();
        for (c, n) in counts {
            d.extend_from_slice(&c.to_le_bytes());
            d.extend_from_slice(&n.to_le_bytes());
        }
        record(&mut out, &h, &d);
    }
    let mut h = Vec::new();
    field(&mut h, "op", &[op::BAG_HEADER]);
    field(&mut h, "index_pos", &index_pos.to_le_bytes());
    field(
        &mut h,
        "conn_count",
        &(connections.len() as u32).to_le_bytes(),
    );
    field(
        &mut h,
        "chunk_count",
        &(chunk_infos.len() as u32).to_le_bytes(),
    );
    let pad = 4096 - 8 - h.len();
    let mut rec = Vec::new();
    record(&mut rec, &h, &vec![b' '; pad]);
    out[header_at..header_at + 4096].copy_from_slice(&rec);
    w.write_all(&out)
}
